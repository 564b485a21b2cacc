"""Derivations for any serial chain: the chain (serial), named intermediates
(binder), recursive kinematics and dynamics (recursive), the drive trains' rotor
inertia and friction (drive), and linear solves as IR blocks (linalg)."""
