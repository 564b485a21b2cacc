"""Closed-form inverse kinematics of the 3R arm of eq. (2) (docs/PAPER.md section 2).

The closed form needs the chain's shape, so it is matched first:

    Rz(q1) Tz(L1) Tx(L2) Rx(pi/2) [Rz(alpha)] Rz(q2) Tx(L3) [Rz(beta)] Rz(q3) Tx(L4)

which eq. (2) is with alpha = +pi/2, beta = -pi/2.  In the arm plane the
elevation angles of eq. (10) are t1 = q2 + alpha, t2 = q3 + beta, t0 = q1;
with X = rho - L2, Z = z - L1 (rho = sqrt(x^2 + y^2)):

    cos t2 = (X^2 + Z^2 - L3^2 - L4^2) / (2 L3 L4)
    sin t2 = -sqrt(1 - cos^2 t2) (elbow up) or +sqrt(...) (elbow down)
    t1 = atan2(Z, X) - atan2(L4 sin t2, L3 + L4 cos t2)
       = atan2(Z (L3 + L4 c2) - X L4 s2, X (L3 + L4 c2) + Z L4 s2)

The last line folds the two atan2 into one.  The over-the-shoulder family
uses t0 + pi and X = -rho - L2.

The paper's quadratic method of eqs. (3)-(6), corrected (b = 4 Z L4 d, ending
in atan2), is kept here as `ik_quadratic` for comparison: it divides by X and
loses accuracy near X = 0, which the law-of-cosines form does not, and it
costs more; the kernel therefore uses the law-of-cosines form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model import Model


class ChainShapeError(ValueError):
    pass


@dataclass(frozen=True)
class IKGeometry:
    L1: float
    L2: float
    L3: float
    L4: float
    alpha: float  # t1 = q2 + alpha
    beta: float  # t2 = q3 + beta

    @property
    def reach(self) -> float:
        return self.L3 + self.L4

    def q_to_t(self, q):
        q = np.asarray(q, float)
        return q + np.array([0.0, self.alpha, self.beta])[: q.shape[-1]]

    def t_to_q(self, t):
        t = np.asarray(t, float)
        return t - np.array([0.0, self.alpha, self.beta])[: t.shape[-1]]


def match_chain(model: Model) -> IKGeometry:
    """The geometric parameters of the closed form, or ChainShapeError."""
    f = list(model.chain)
    shape = ("Rz(q1) Tz(L1) Tx(L2) Rx(pi/2) [Rz(alpha)] Rz(q2) Tx(L3) [Rz(beta)] "
             "Rz(q3) Tx(L4)")
    try:
        i = 0

        def take(kind, joint=None):
            nonlocal i
            g = f[i]
            # a joint enters positively: Rz(-q2) turns the other way, which the
            # closed form's angles do not (write such an axis with axis_sign = -1)
            if g.kind != kind or g.joint != joint or (joint is not None and g.sign != 1):
                raise IndexError
            i += 1
            return g

        def optional_rz():
            nonlocal i
            if i < len(f) and f[i].kind == "Rz" and f[i].joint is None:
                i += 1
                return f[i - 1].value
            return 0.0

        take("Rz", 0)
        L1 = take("Tz").value
        L2 = take("Tx").value
        rx = take("Rx").value
        if abs(rx - math.pi / 2) > 1e-12:
            raise IndexError
        alpha = optional_rz()
        take("Rz", 1)
        L3 = take("Tx").value
        beta = optional_rz()
        take("Rz", 2)
        L4 = take("Tx").value
        if i != len(f):
            raise IndexError
        if min(L3, L4) <= 0:
            raise ChainShapeError(f"the closed-form IK needs L3 > 0 and L4 > 0 (the law of "
                                  f"cosines divides by 2 L3 L4), got L3 = {L3}, L4 = {L4}")
    except IndexError:
        raise ChainShapeError(f"the closed-form IK needs a chain of the shape {shape}") from None
    return IKGeometry(L1, L2, L3, L4, alpha, beta)


def fk_eq10(g: IKGeometry, t) -> np.ndarray:
    """Eq. (10) (typo corrected), vectorised over the leading axes of t."""
    t = np.asarray(t, float)
    t0, t1, t2 = t[..., 0], t[..., 1], t[..., 2]
    r = g.L2 + g.L3 * np.cos(t1) + g.L4 * np.cos(t1 + t2)
    return np.stack([r * np.cos(t0), r * np.sin(t0),
                     g.L1 + g.L3 * np.sin(t1) + g.L4 * np.sin(t1 + t2)], axis=-1)


def branch_of(g: IKGeometry, q) -> int:
    """The IK branch (bit 0: elbow down, bit 1: over the shoulder) that yields q."""
    t = g.q_to_t(q)
    elbow_down = math.sin(t[2]) > 0
    r = g.L2 + g.L3 * math.cos(t[1]) + g.L4 * math.cos(t[1] + t[2])
    return int(elbow_down) | (2 if r < 0 else 0)


def ik_quadratic(g: IKGeometry, p, elbow_down: bool = False):
    """The paper's quadratic method, eqs. (3)-(6) corrected (front family).

    Returns q, or None where the method fails (negative discriminant, X = 0)."""
    x, y, z = p
    t0 = math.atan2(y, x)
    X = math.hypot(x, y) - g.L2
    Z = z - g.L1
    D = g.L4**2 - g.L3**2 - X**2 - Z**2
    A = 4 * X**2 * g.L3**2 + 4 * Z**2 * g.L3**2
    B = 4 * Z * g.L3 * D
    C = D**2 - 4 * X**2 * g.L3**2
    d = g.L3**2 - g.L4**2 - X**2 - Z**2
    a = 4 * X**2 * g.L4**2 + 4 * Z**2 * g.L4**2
    b = 4 * Z * g.L4 * d  # eq. (6) prints 4 Z L4 D: wrong
    c = d**2 - 4 * X**2 * g.L4**2
    disc1, disc2 = B * B - 4 * A * C, b * b - 4 * a * c
    if disc1 < 0 or disc2 < 0 or A == 0 or X == 0:
        return None
    sg = -1.0 if elbow_down else 1.0  # (+ in eq. 3, - in eq. 5) is elbow up
    s1 = (-B + sg * math.sqrt(disc1)) / (2 * A)
    c1 = -(D + 2 * g.L3 * Z * s1) / (2 * g.L3 * X)
    t1 = math.atan2(s1, c1)
    s12 = (-b - sg * math.sqrt(disc2)) / (2 * a)
    c12 = -(d + 2 * g.L4 * Z * s12) / (2 * g.L4 * X)
    t2 = math.atan2(s12, c12) - t1
    t2 = math.atan2(math.sin(t2), math.cos(t2))
    return g.t_to_q([t0, t1, t2])


def ik_cosines(g: IKGeometry, p, branch: int = 0):
    """Law-of-cosines form in double precision (reference for the kernel's math).

    Returns eq. (2) angles q (not wrapped into joint limits) or None if unreachable."""
    x, y, z = p
    back = bool(branch & 2)
    rho = math.hypot(x, y)
    t0 = math.atan2(y, x) + (math.pi if back else 0.0)
    X = (-rho if back else rho) - g.L2
    Z = z - g.L1
    c2 = (X * X + Z * Z - g.L3**2 - g.L4**2) / (2 * g.L3 * g.L4)
    if abs(c2) > 1:
        return None
    s2 = math.sqrt(1 - c2 * c2) * (1.0 if branch & 1 else -1.0)
    k1, k2 = g.L3 + g.L4 * c2, g.L4 * s2
    t1 = math.atan2(Z * k1 - X * k2, X * k1 + Z * k2)
    return g.t_to_q([t0, t1, math.atan2(s2, c2)])
