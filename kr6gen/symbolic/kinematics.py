"""Forward kinematics and the position Jacobian (eqs. 2, 8, 10)."""

from __future__ import annotations

import sympy as sp

from .chain import Chain


def fk_pose(ch: Chain) -> sp.Matrix:
    """0A_n: the end frame's pose in the base frame, a 4x4 homogeneous matrix."""
    return ch.T0[-1]


def fk_position(ch: Chain) -> sp.Matrix:
    return fk_pose(ch)[:3, 3]


def jacobian(ch: Chain) -> sp.Matrix:
    """Position Jacobian dp/dq (eq. 8), 3 x n."""
    p = fk_position(ch)
    return sp.Matrix(3, ch.model.n, lambda i, k: ch.d(p[i], k + 1))


def eq10_position(L1, L2, L3, L4, t0, t1, t2) -> sp.Matrix:
    """Eq. (10) of the paper without the target (f = 0 form), typo corrected."""
    r = L2 + L3 * sp.cos(t1) + L4 * sp.cos(t1 + t2)
    return sp.Matrix([r * sp.cos(t0), r * sp.sin(t0),
                      L1 + L3 * sp.sin(t1) + L4 * sp.sin(t1 + t2)])
