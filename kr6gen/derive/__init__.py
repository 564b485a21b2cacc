"""Derivations for any serial chain: the chain (serial), named intermediates
(binder), recursive kinematics and dynamics (recursive), and linear solves as
IR blocks (linalg)."""
