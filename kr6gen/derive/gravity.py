"""Gravity torques of a serial chain by composite first moments.

With every speed and acceleration zero, Newton-Euler's inward pass carries,
for each joint, the force and the moment of all the bodies beyond it under
their weight.  Every point of the arm then has the same acceleration -g, so
that force is M_j a_j and that moment is H_j x a_j, where

    a_j = (j-1)R_j^T a_(j-1),  a_0 = -g          (-g in frame j)
    M_j = m_j + M_(j+1)                           (composite mass, a constant)
    H_j = mc_j + R_(j+1) H_(j+1) + M_(j+1) p_(j+1)

(H_j the composite first moment sum_(k >= j) m_k (c_k - o_j) of bodies j..n
about frame j's origin, in frame j; R_(j+1), p_(j+1) the rotation and origin
of frame j+1 in frame j, p depending on q_(j+1) for a prismatic joint; mc_j
body j's own first moment, kr6gen.derive.serial).  The torque of a revolute
joint is its axis's component of H_j x a_j, the force of a prismatic one
M_j times its axis's component of a_j.  This is the same quantity as
recursive.rnea(ch, B, qd=False, qdd=False), in fewer operations: one rotation
and one cross-product component per joint on the way in instead of two
rotations, two cross products and m_j a_j, and no dependence on q_j of
bodies whose centres of mass lie on the joint axes beyond (the UR5's wrist).
"""

from __future__ import annotations

import sympy as sp

from .binder import Binder
from .recursive import cross, mtv, mv
from .serial import Serial

ZERO = sp.Integer(0)


def gravity(ch: Serial, B: Binder, tag: str = "g") -> list:
    """Gravity torques (forces) c(q) of the chain, each joint's generalised force
    that holds the arm still in the chain's gravity (the sign of Newton-Euler's
    tau at zero speed and acceleration)."""
    n = ch.n
    a = [-g for g in ch.gravity]
    A, links = [], []
    for j in range(n):
        R, p = ch.link(j)
        a = B.vec(mtv(R, a), f"{tag}a{j + 1}")
        A.append(a)
        links.append((R, p))
    M, H = ZERO, [ZERO] * 3
    tau = [ZERO] * n
    for j in reversed(range(n)):
        b = ch.bodies[j]
        if j + 1 < n:
            R1, p1 = links[j + 1]
            RH = mv(R1, H)
            H = [b.mc[i] + RH[i] + M * p1[i] for i in range(3)]
        else:
            H = list(b.mc)
        M = M + b.m
        H = B.vec(H, f"{tag}H{j + 1}")
        J = ch.joints[j]
        if J.kind == "R":
            tau[j] = J.sign * cross(H, A[j])[J.axis]
        else:
            tau[j] = J.sign * M * A[j][J.axis]
    return tau
