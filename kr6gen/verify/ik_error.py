"""First-order error bounds of the closed-form IK kernel (templates/ik.c.j2) at
a regular target, and of the double-precision eq. (10) that measures its
residual: the tolerances of every IK round trip (tests, `kr6gen check`, the
golden vectors of c_tests/).

Notation: u is the variant's unit roundoff and L its libm accuracy in ulps
(FloatVariant); p = (x, y, z) the target as given to the kernel, t = (t0, t1,
t2) the exact solution on its branch; rho = hypot(x, y), X = +-rho - L2,
Z = z - L1, r = hypot(X, Z), c = cos t2, s = |sin t2|, g = 1 - |c|,
M = 1 / (2 L3 L4), and (k1, k2) = (L3 + L4 c, L4 sin t2), whose length is r
(the law of cosines). A = (L3 + L4)^2 on the stretched side (c >= 0, r^2 >=
L3^2 + L4^2: g = (A - r^2) M) and A = (L3 - L4)^2 on the folded side (g = (r^2
- A) M); D = L3 - L4. L1..L4 are the model's lengths (doubles; the float
variant holds them rounded to float, which moves its wrist centre by up to
the sum of those roundings). Every operation, sqrt included, rounds with
relative error at most u; atan, sin and cos are within L ulps; the kernel's
constants A, D and M are the exact values of the doubles L3, L4 rounded once
to a double and once more to the variant (2 u relative in all).

The kernel, step by step, and the absolute error each step adds (first order
in u):

    rho = sqrt(x x + y y)          2 u rho: the sum 2u relative, halved by the
                                   square root, plus its own u
    X = +-rho - L2, Z = z - L1     dX = 2 u rho + u |X| + e_p, dZ = u |Z| + e_p,
                                   e_p the target's own distance from FK(t)
    r2 = X X + Z Z                 dr2 = 2 (|X| dX + |Z| dZ) + 2 u r2
    g = +-(A - r2) M               dg = M (dr2 + 2 u A) + 4 u g: the constant (2 u A),
                                   the difference (u |A - r2| = u g / M), M (2 u) and the
                                   product (u); clamping g at 0 only moves it towards
                                   the exact value of a reachable target
    c2 = +-(1 - g)                 dc = dg + u |c|
    s2 = sqrt(g (2 - g))           ds2 = 2 u s + |c| dg / s: 2 - g, the product and the
                                   square root's own (u each, the first two halved), and
                                   d s / d g = |c| / s
    k1 = L3 + L4 c2 (stretched)    dk1 = L4 dc + u (L4 |c| + |k1|)
    k1 = D + L4 g (folded)         dk1 = L4 dg + 2 u |D| + u (L4 g + |k1|)
    k2 = L4 s2                     dk2 = L4 ds2 + u |k2|
    atan2_ (kr6_atan2_)            e_at = (2 L + 4.5) u: atan within L ulps of a value
                                   below pi/2 (2 L u), its quotient (u/2), the added
                                   pi or pi/2 (2 u for the constant, 2 u for the sum)
    wrap_ and the pi/2 offsets     e_w = 19 u: the offset constant (u) and the
                                   difference (2 u), and at most two 2 pi steps of
                                   8 u (the constant 2 pi, and the sum below 2 pi)
    t0 + pi (over the shoulder)    6 u: the constant (2 u) and a sum up to 2 pi (4 u)

The angles (what a round trip compares with the exact solution):

    t0: e_at + e_w + 6 u + e_p / rho; on the base axis (the kernel's rho <= its
        position resolution) t0 is q_prev's: 0 at rho = 0 (every t0 solves the
        target), no bound for 0 < rho
    t2: the direction of (c2, s2), (|c| ds2 + s dc) = dg / s + 3 u s |c|, plus
        e_at + e_w: acos amplifies g's error by 1 / s
    t1: atan2(A', B') with A' = Z k1 - X k2, B' = X k1 + Z k2, |(A', B')| = r^2:
        (dA' + dB') / r^2 + e_at + e_w, where dA', dB' carry the roundings of the
        products and sums (2 u of each term) and dX, dZ, dk1, dk2

These are first order in dg / s^2 as well: they are stated, with a factor
1.02 for the dropped terms, only where dg <= s^2 / 64; nearer the stretched
or folded arm the angles get no bound (inf). Since g is computed from the
nearer rim, dg stays a few u there (at the folded rim of an arm with L3 = L4,
dg ~ u r^2 M): the angles lose precision only as 1 / s, not as 1 / s^2.

The FK residual |FK(q) - p| (a backward error, which stays small where the
angles' errors grow as 1 / s): an error of g that t1 and t2 share moves the
wrist centre only along the ray through (X, Z), by L3 L4 dg / r (r^2 = A -+
2 L3 L4 g); the direction of (c2, s2) turns the forearm, and its length
n = |(c2, s2)| turns k, hence t1, by L3 L4 s |n - 1| / r^2; the rest moves it
by the length each angle turns:

    hypot(dX, dZ)                        where the kernel aims (e_p = 0: the
                                         residual is measured against p itself)
    + L3 L4 (M (2 u r2 + 2 u A) + 4 u g) / r   g's own roundings, radially
    + L3 L4 s (3 u s |c| + u c^2 + 2 u s^2) / r   (c2, s2): their direction
                                         (radially, d r / d t2 = L3 L4 s / r) and
                                         their length |n - 1| <= u c^2 + 2 u s^2
    + L4 u s |c|                         c2's rounding, which the folded side's k1
                                         (from g) does not share: turns k by at most
                                         L4 |L4 + L3 c| / r^2 <= L4 / r times it
    + L4 (e_at + e_w)                    t2's atan2 and wrap, forearm turning
    + r (dA' + dB') / r^2 + r (e_at + e_w)   t1's own roundings (dA', dB': the
                                         products, sums and k's roundings only)
    + rho (e_at + e_w + 6 u)             t0's, about the base axis
    + rho                                on the base axis (0 < rho <= the position
                                         resolution: the azimuth of p is ignored)
    + sum |fl(L_i) - L_i|                the float variant's lengths

None of these divides by s or rho, and L3 L4 s / r <= L3 (the law of sines):
the residual bound holds on the stretched and folded arm too, and near the A2
axis of an arm with L3 = L4 (where g = r^2 M: the terms in 1 / r are O(u r)).

`fk_eq10_error` bounds the rounding of eq. (10) in double (fk_eq10, the c_tests
runner's fk_ref) the same way; a test's tolerance is the sum of the two, times
1.01 for evaluating the bounds themselves in double.

Checked by tests/test_ik.py (10,000 round trips, f64 and f32) and
tests/test_ik_rims.py (targets a few resolutions from both rims, arms with a
wide hole and with none, |sin t2| down to 1e-7; exact references in mpmath).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..codegen.variants import FloatVariant, position_resolution
from ..symbolic.ik import IKGeometry


@dataclass(frozen=True)
class IKErrorBound:
    angles: tuple[float, float, float]  # |t_c - t| per joint [rad]
    residual: float  # |FK(q_c) - p| [m]

    @property
    def angle_norm(self) -> float:
        """Bound of the 2-norm of the angle error."""
        return math.sqrt(sum(a * a for a in self.angles))


def _plane(geo: IKGeometry, t) -> tuple[float, float, float]:
    """rho, X, Z of the target FK(t) (X < 0 past the base axis)."""
    t1, t2 = float(t[1]), float(t[2])
    X = geo.L3 * math.cos(t1) + geo.L4 * math.cos(t1 + t2)
    Z = geo.L3 * math.sin(t1) + geo.L4 * math.sin(t1 + t2)
    return abs(X + geo.L2), X, Z


def ik_error(geo: IKGeometry, t, v: FloatVariant, e_p: float = 0.0) -> IKErrorBound:
    """First-order bounds of the closed-form IK's errors in variant v for the
    target FK(t) (within e_p of it), t the exact solution (module docstring).
    Where the kernel's choice of side (r2 >= L3^2 + L4^2 in its arithmetic) could
    differ from the exact one, the larger of the two sides' bounds."""
    L3, L4 = geo.L3, geo.L4
    rho, X, Z = _plane(geo, t)
    r2 = X * X + Z * Z
    if r2 == 0.0:
        raise ValueError("ik_error: target on the A2 axis (X = Z = 0), the kernel's E_SHOULDER_AXIS")
    K = L3 * L3 + L4 * L4
    u = v.u
    dX, dZ = 2.0 * u * rho + u * abs(X) + e_p, u * abs(Z) + e_p
    dr2 = 2.0 * (abs(X) * dX + abs(Z) * dZ) + 2.0 * u * r2
    if abs(r2 - K) > 2.0 * (dr2 + 2.0 * u * K):
        return _ik_error_side(geo, t, v, e_p, r2 >= K)
    a, b = (_ik_error_side(geo, t, v, e_p, side) for side in (True, False))
    return IKErrorBound(tuple(max(x, y) for x, y in zip(a.angles, b.angles)),
                        max(a.residual, b.residual))


def _ik_error_side(geo: IKGeometry, t, v: FloatVariant, e_p: float,
                   stretched: bool) -> IKErrorBound:
    """ik_error with g computed from the stretched rim ((L3 + L4)^2 - r^2) or the
    folded one (r^2 - (L3 - L4)^2)."""
    u, L = v.u, v.libm_ulps
    L3, L4 = geo.L3, geo.L4
    rho, X, Z = _plane(geo, t)
    r2 = X * X + Z * Z
    r = math.sqrt(r2)
    c, s = math.cos(float(t[2])), abs(math.sin(float(t[2])))
    M = 1.0 / (2.0 * L3 * L4)
    k1, k2 = L3 + L4 * c, L4 * s
    A = (L3 + L4) ** 2 if stretched else (L3 - L4) ** 2
    g = 1.0 - abs(c)

    e_at = (2.0 * L + 4.5) * u
    e_w = 19.0 * u
    e_pi = 6.0 * u
    dX0, dZ0 = 2.0 * u * rho + u * abs(X), u * abs(Z)
    dg_own = M * (2.0 * u * r2 + 2.0 * u * A) + 4.0 * u * g
    # the residual: no division by s or rho, so it holds on the boundaries
    # (s = 0, g clamped, which only moves g towards the exact 0) and on the
    # base axis (t0 taken from q_prev: no atan2)
    if stretched:
        dk1_own = u * (L4 * abs(c) + abs(k1))
    else:
        dk1_own = 2.0 * u * abs(L3 - L4) + u * (L4 * g + abs(k1))
    dk2_own = u * abs(k2)
    own = (2.0 * u * (abs(Z) * abs(k1) + abs(X) * k2) + abs(Z) * dk1_own + abs(X) * dk2_own
           + 2.0 * u * (abs(X) * abs(k1) + abs(Z) * k2) + abs(X) * dk1_own + abs(Z) * dk2_own)
    base_axis = rho <= position_resolution(v, geo)
    lengths = 0.0 if v.name == "f64" else sum(
        abs(float(np.float32(x)) - x) for x in (geo.L1, geo.L2, geo.L3, geo.L4))
    res = (math.hypot(dX0, dZ0) + L3 * L4 * dg_own / r
           + L3 * L4 * s * (3.0 * u * s * abs(c) + u * c * c + 2.0 * u * s * s) / r
           + L4 * u * s * abs(c) + L4 * (e_at + e_w) + own / r + r * (e_at + e_w)
           + rho * (e_at + e_w + e_pi) + (rho if base_axis else 0.0) + lengths)

    dX, dZ = dX0 + e_p, dZ0 + e_p
    dg = M * 2.0 * (abs(X) * dX + abs(Z) * dZ) + dg_own
    if s == 0.0 or dg > s * s / 64.0:
        return IKErrorBound((math.inf,) * 3, res)  # t1 and t2: no first-order claim
    dc = dg + u * abs(c)
    ds2 = 2.0 * u * s + abs(c) * dg / s
    dk1 = dk1_own + (L4 * dc if stretched else L4 * dg)
    dk2 = dk2_own + L4 * ds2
    dA = 2.0 * u * (abs(Z) * abs(k1) + abs(X) * k2) + abs(Z) * dk1 + abs(k1) * dZ \
        + abs(X) * dk2 + k2 * dX
    dB = 2.0 * u * (abs(X) * abs(k1) + abs(Z) * k2) + abs(X) * dk1 + abs(k1) * dX \
        + abs(Z) * dk2 + k2 * dZ
    if rho == 0.0:
        a0 = 0.0  # every t0 solves a target on the base axis; the kernel keeps q_prev's
    elif base_axis:
        a0 = math.inf
    else:
        a0 = e_at + e_w + e_pi + e_p / rho
    a1 = 1.02 * (dA + dB) / r2 + e_at + e_w
    a2 = 1.02 * (dg / s + 3.0 * u * s * abs(c)) + e_at + e_w
    return IKErrorBound((a0, a1, a2), res)


def fk_eq10_error(geo: IKGeometry, t, u: float = 2.0 ** -53, libm_ulps: float = 1.0,
                  offsets: bool = True) -> float:
    """Bound of |fl(eq. 10) - eq. 10| [m] for joint angles q = t - (0, alpha, beta)
    evaluated in double as fk_eq10 and the c_tests runner's fk_ref do:
    t1 = q2 + alpha, t2' = q3 + beta (u |t| each, and u for a rounded alpha or
    beta when `offsets`), t1 + t2' (u |t1 + t2|), sin and cos within L ulps
    (L u, values below 1), then r = L2 + L3 cos t1 + L4 cos(t1 + t2) and
    z = L1 + L3 sin t1 + L4 sin(t1 + t2) (the products' and the sums' u), and
    x, y = r cos t0, r sin t0 (cos and product)."""
    t1, t2 = float(t[1]), float(t[2])
    t12 = t1 + t2
    e_off = u if offsets else 0.0
    d1 = u * abs(t1) + e_off
    d12 = d1 + u * abs(t2) + e_off + u * abs(t12)
    Lu = libm_ulps * u
    c1, s1, c12, s12 = math.cos(t1), math.sin(t1), math.cos(t12), math.sin(t12)
    R = geo.L2 + geo.L3 * c1 + geo.L4 * c12
    dr = (geo.L3 * (d1 + Lu) + geo.L4 * (d12 + Lu) + u * (geo.L3 * abs(c1) + geo.L4 * abs(c12))
          + u * (abs(geo.L2 + geo.L3 * c1) + abs(R)))
    dz = (geo.L3 * (d1 + Lu) + geo.L4 * (d12 + Lu) + u * (geo.L3 * abs(s1) + geo.L4 * abs(s12))
          + u * (abs(geo.L1 + geo.L3 * s1) + abs(geo.L1 + geo.L3 * s1 + geo.L4 * s12)))
    dxy = dr + abs(R) * (Lu + u) * 2.0 ** 0.5  # x and y together: |(cos, sin) t0| = 1
    return math.hypot(dxy, dz)


def residual_tolerance(geo: IKGeometry, t, v: FloatVariant) -> float:
    """Tolerance [m] of |fk_eq10(q_c) - p| for the IK's solution q_c (angles t) of an
    exact target p: the kernel's residual bound plus that of fk_eq10 in double,
    times 1.01. Evaluated at the computed rather than the exact solution it
    differs by O(u^2)."""
    return 1.01 * (ik_error(geo, t, v).residual + fk_eq10_error(geo, t))


def round_trip_tolerance(geo: IKGeometry, t, v: FloatVariant, target_in_v: bool) -> tuple:
    """(angle tolerance per joint [rad], FK residual tolerance [m]) of a round trip
    q -> p = fk_eq10(q) in double -> the variant's IK -> fk_eq10 in double.

    p carries fk_eq10's rounding e_p against FK(t), which moves the exact solution
    (charged to the angles, not to the residual, which is measured against p).
    With `target_in_v` False the variant receives p rounded to its type: that
    moves the target by up to u_v |p| more, charged to both."""
    e_fk = fk_eq10_error(geo, t)
    x = np.asarray(_target(geo, t))
    e_round = 0.0 if target_in_v else v.u * float(np.linalg.norm(x))
    b = ik_error(geo, t, v, e_p=e_fk + e_round)
    ang = tuple(1.01 * a for a in b.angles)
    res = 1.01 * (b.residual + e_round + e_fk)
    return ang, res


def _target(geo: IKGeometry, t):
    rho_signed = geo.L2 + geo.L3 * math.cos(t[1]) + geo.L4 * math.cos(t[1] + t[2])
    return (rho_signed * math.cos(t[0]), rho_signed * math.sin(t[0]),
            geo.L1 + geo.L3 * math.sin(t[1]) + geo.L4 * math.sin(t[1] + t[2]))
