"""The 3R closed-form inverse kinematics in mpmath: the reference of the IK kernels.

The law-of-cosines form of the kernels (docs/PAPER.md section 2, eqs. 3-6
corrected; templates/ik.c.j2, templates/fixed/ik.c.j2), for the wrist centre
p = (x, y, z) of the chain Rz(q1) Tz(L1) Tx(L2) Rx(pi/2) [Rz(alpha)] Rz(q2) Tx(L3)
[Rz(beta)] Rz(q3) Tx(L4) (kr6gen.symbolic.ik.match_chain):

    t0 = atan2(y, x) (+ pi over the shoulder, branch bit 1),  rho = |(x, y)|
    X = rho - L2 (over the shoulder -rho - L2),  Z = z - L1
    cos t2 = (X^2 + Z^2 - L3^2 - L4^2) / (2 L3 L4),
    sin t2 = +-sqrt(1 - cos^2 t2) (+ elbow down, branch bit 0)
    t1 = atan2(Z k1 - X k2, X k1 + Z k2),  k1 = L3 + L4 cos t2,  k2 = L4 sin t2
    t2 = atan2(sin t2, cos t2),  q = (t0, t1 - alpha, t2 - beta)

On the base axis (rho = 0) t0 is the caller's (the kernels keep q_prev's q1,
clamped into its limits) and X = x cos t0 + y sin t0 - L2.  Every operation at
`dps` digits; the angles are not wrapped into the joint limits (the golden
vectors wrap them as the kernel does, the fixed-point checks compare on the
circle).  Used by the golden vectors (kr6gen.golden, 50 digits) and the
fixed-point checks (kr6gen.fixedpoint.verify.ik_reference, 40 digits).
"""

from __future__ import annotations

from dataclasses import dataclass

import mpmath


@dataclass(frozen=True)
class ClosedForm3R:
    q: list  # [t0, t1 - alpha, t2 - beta] (mpf), before any wrapping
    c2: mpmath.mpf  # cos t2
    s2: mpmath.mpf  # sin t2, with the branch's sign
    base_axis: bool  # rho = 0: t0 is the caller's base_angle


def law_of_cosines_mp(p, geo, branch: int, dps: int, *, base_angle=0,
                      c2_constants=None) -> ClosedForm3R | None:
    """The closed form (module docstring) at the target p (three numbers mpmath
    takes exactly: mpf, int, float) with geo's L1..L4, alpha, beta
    (kr6gen.symbolic.ik.IKGeometry, doubles taken exactly), or None when the
    target is out of reach (|cos t2| > 1).

    c2_constants = (SUMSQ, INV2L3L4): cos t2 = (X^2 + Z^2 - SUMSQ) INV2L3L4 with
    the kernel's double constants L3^2 + L4^2 and 1 / (2 L3 L4) instead of L3 and
    L4 themselves: the fixed-point kernel's error bound (kr6gen.fixedpoint.ik) is
    stated against that form."""
    with mpmath.workdps(dps):
        x, y, z = p
        L1, L2, L3, L4 = (mpmath.mpf(v) for v in (geo.L1, geo.L2, geo.L3, geo.L4))
        rho = mpmath.sqrt(x * x + y * y)
        if rho == 0:
            t0 = mpmath.mpf(base_angle)
            X = x * mpmath.cos(t0) + y * mpmath.sin(t0) - L2
        elif branch & 2:
            t0 = mpmath.atan2(y, x) + mpmath.pi
            X = -rho - L2
        else:
            t0 = mpmath.atan2(y, x)
            X = rho - L2
        Z = z - L1
        if c2_constants is None:
            c2 = (X * X + Z * Z - L3 * L3 - L4 * L4) / (2 * L3 * L4)
        else:
            sumsq, inv = c2_constants
            c2 = (X * X + Z * Z - mpmath.mpf(sumsq)) * mpmath.mpf(inv)
        if abs(c2) > 1:
            return None
        s2 = mpmath.sqrt(1 - c2 * c2) * (1 if branch & 1 else -1)
        k1, k2 = L3 + L4 * c2, L4 * s2
        t1 = mpmath.atan2(Z * k1 - X * k2, X * k1 + Z * k2)
        t2 = mpmath.atan2(s2, c2)
        return ClosedForm3R([t0, t1 - mpmath.mpf(geo.alpha), t2 - mpmath.mpf(geo.beta)],
                            c2, s2, bool(rho == 0))
