"""Inverse kinematics solvers that a chain matches or not.

opw: six revolute joints with an ortho-parallel basis and a spherical wrist
(Brandstotter, Angerer and Hofbaur 2014): detection from a
kr6gen.derive.serial.Serial with a symbolic proof, the reference solution
(float and mpmath), and the C kernel's renderer (templates/ik_opw.c.j2)."""
