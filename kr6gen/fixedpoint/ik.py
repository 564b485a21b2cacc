"""Fixed-point closed-form inverse kinematics (templates/fixed/ik.c.j2) and its error bound.

The kernel follows the float variants' law-of-cosines form (docs/PAPER.md section 2)
with integer arithmetic sized from the workspace box (the interval bound of the
forward kinematics over the joint limits, which encloses every reachable
target): rho = sqrt(x^2 + y^2) correctly rounded from the exact int64 sum,
X = +-rho - L2 and Z = z - L1 at 2^-30, r2 = X^2 + Z^2 exact (uint64, 2^-60),
the reach test on r2, cos t2 from r2 - L3^2 - L4^2 (2^-31) times 1/(2 L3 L4)
(Q1.30), sin t2 = sqrt(1 - cos^2 t2) correctly rounded, t1 = atan2(Z k1 - X k2,
X k1 + Z k2) with the two int64 arguments brought to one scale with the top
bits used, t2 = atan2(s2, c2), then the angle wrapping of the float variants.

Error bound (angles on the circle, i.e. modulo 2 pi: the representative that
the wrapping picks can differ by one turn when two lie equally near q_prev)
on the sub-domain S: the target is reachable with |sin t2| >= S_MIN (away from
the stretched and the folded arm) and rho > POS_RES + 2^-31 (not on the base
axis).  With e = 2^-31 (half a unit at 2^-30):

    e_X <= 2 e (rho rounded, L2 quantised), e_Z <= e (L1)
    e_r2 <= 2 R (e_X + e_Z) + e_X^2 + e_Z^2,    R = |(X, Z)| <= L3 + L4
    e_c2 <= INV~ (e_r2 + e_SUMSQ + 2^-32) + 2 L3 L4 |INV~ - INV| + 2^-31
    e_s2 <= 2^-31 + e_c2 (2 |c2| + e_c2) / (s + sqrt(s^2 - e_c2 (2 + e_c2))), s = S_MIN
    e_k1 <= e_L3 + L4 e_c2 + e_L4 + 2^-31,  e_k2 <= L4 e_s2 + e_L4 + 2^-31
    the vector (X1, Y1) = M(k) (X, Z) has |M(k)| = |k| = R, so |(X1, Y1)| = R^2 and
    |d(X1, Y1)| <= |e_k| (R + |e_XZ|) + R |e_XZ|; the angle of a vector v moved by d
    changes by at most asin(|d|/|v|) <= rho/sqrt(1 - rho^2), rho = |d|/|v|; R >= R_MIN
    (from |sin t2| >= S_MIN) gives the worst case; the common-scale rounding adds
    2^-30.5 relative.
    t0: E_atan2 (exact inputs) + K0 e_2pi;  t1, t2: E_atan2 + the angle change above
    + e_alpha (or e_beta) + K e_2pi, with e_2pi <= 2^-30 the error of 2 pi at 2^-29 and
    K the most turns the wrapping can add (from the limits and the format's range);
    all at 2^-29, then one rounding to the joint-angle format (2^-(fa+1) if fa < 29).

The angles q_prev and q are in the joint-angle format of every kernel
(kr6gen.fixedpoint.expr.angle_format, Q2.29 for the KR 6, Q3.28 once a limit passes
4 rad); the IK computes at 2^-29 in int64 and converts exactly (q_prev, the limits)
or rounds once (q).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..kernels import Kernel
from .analysis import FixedPointError, quantize
from .elementary import Atan2
from .expr import FxArg

S_MIN = 0.05  # |sin t2| >= S_MIN: the claimed sub-domain
POS_RES = 1e-8  # m: the base-axis and shoulder-axis tests, and the boundary band
RHO_MARGIN = 2.0 ** -10  # m (about 1 mm): beyond L2 + L3 + L4 + this from the base axis, E_UNREACHABLE at once


@dataclass
class IkInfo:
    consts: dict
    bounds: list[float]
    parts: dict
    pbox: list[tuple[float, float]]


def _q(c: float, f: int) -> tuple[int, float]:
    return quantize(c, f)


def _asin_bound(r: float) -> float:
    if r >= 1:
        return math.pi
    return r / math.sqrt(1 - r * r)


def analyse_ik(k: Kernel, pbox, qlim, at: Atan2, fa: int = 29) -> IkInfo:
    """The IK's constants and its bounds on S. pbox: the workspace box [m]; qlim: the
    joint limits as integers of the joint-angle format Q(31-fa).fa (fa <= 29)."""
    if not 0 <= fa <= 29:
        raise FixedPointError(f"kernel ik: joint-angle format Q{31 - fa}.{fa} cannot hold "
                              f"a full turn")
    c = k.consts
    L1, L2, L3, L4 = c["L1"], c["L2"], c["L3"], c["L4"]
    e = 2.0 ** -31
    consts = {}
    L1i, eL1 = _q(L1, 30)
    L2i, eL2 = _q(L2, 30)
    L3i, eL3 = _q(L3, 30)
    L4i, eL4 = _q(L4, 30)
    SUMi, eSUM = _q(c["SUMSQ"], 60)
    INVi, eINVq = _q(c["INV2L3L4"], 30)
    INVq = INVi * 2.0 ** -30
    # p box at Q2.29
    P = []
    for lo, hi in pbox:
        P.append((math.ceil(lo * 2 ** 29), math.floor(hi * 2 ** 29)))
    xm = max(abs(P[0][0]), abs(P[0][1])) * 2.0 ** -29
    ym = max(abs(P[1][0]), abs(P[1][1])) * 2.0 ** -29
    zl, zh = P[2][0] * 2.0 ** -29, P[2][1] * 2.0 ** -29
    # a target farther than L2 + L3 + L4 from the base axis is out of reach in both
    # families (|X| = rho -+ L2 > L3 + L4): the kernel returns E_UNREACHABLE before
    # X, so |X| is bounded by the reach, not by the p box's corner (which, for an
    # upper arm of 1 m, would need more than the 64 bits of X^2)
    RHOi = math.floor((L2 + L3 + L4 + RHO_MARGIN) * 2 ** 30)
    rho_max = min(math.hypot(xm, ym), RHOi * 2.0 ** -30)
    Xm = rho_max + L2 + 2 * e
    Zm = max(abs(zl - L1), abs(zh - L1)) + e
    checks = {"x^2+y^2": (xm ** 2 + ym ** 2) * 2 ** 60 < 2 ** 64,
              "X^2": Xm ** 2 * 2 ** 60 < 2 ** 63, "Z^2": Zm ** 2 * 2 ** 60 < 2 ** 63,
              "r2": (Xm ** 2 + Zm ** 2) * 2 ** 60 < 2 ** 64}
    bad = [n for n, ok in checks.items() if not ok]
    if bad:
        raise FixedPointError(f"kernel ik: the workspace box needs more than 64 bits at {bad}")
    band = c["REACH_BAND"] * POS_RES
    two = 2 * L3 * L4
    r2_hi = math.floor((c["SUMSQ"] + two * (1 + band)) * 2 ** 60)
    r2_lo = math.ceil((c["SUMSQ"] - two * (1 + band)) * 2 ** 60)
    if not (two * (1 + band) < 1 and r2_hi < 2 ** 62):
        # cos t2's numerator r2 - L3^2 - L4^2 is held below 1 m^2 (2^-31) and r2 below
        # 4 m^2 (2^-60 in uint64): an arm with 2 L3 L4 >= 1 m^2 or a reach of 2 m or
        # more needs wider formats than this kernel's
        raise FixedPointError(
            f"kernel ik: 2 L3 L4 = {two:.4g} m^2 (must be < 1) and (L3 + L4)^2 = "
            f"{(L3 + L4) ** 2:.4g} m^2 (must be < 4; either fails it): the arm is too long for the IK's "
            f"Q2.29 positions and 64-bit squares")
    pi29 = _q(math.pi, 29)[0]
    tp29, e2pi = _q(2 * math.pi, 29)
    ALPHAi, eA = _q(c["ALPHA"], 29)
    BETAi, eB = _q(c["BETA"], 29)
    s = 29 - fa  # the angles are computed at 2^-29, returned at 2^-fa
    amax = (2 ** 31 - 1) * 2 ** s  # |angle| <= A_MAX 2^-29 fits the format after rounding
    consts.update({
        "L1": f"INT64_C({L1i})", "L2": f"INT64_C({L2i})", "L3": str(L3i), "L4": str(L4i),
        "SUMSQ": f"INT64_C({SUMi})", "INV2L3L4": str(INVi), "ONE": "1073741824",
        "BAND": str(max(1, math.ceil(band * 2 ** 30))),
        "POS_RES": f"INT64_C({math.floor(POS_RES * 2 ** 30)})",
        "POS_RES2": str(math.floor(POS_RES ** 2 * 2 ** 60)),
        "RHO_MAX": f"INT64_C({RHOi})",
        "R2_HI": str(r2_hi), "R2_LO": str(r2_lo),
        "PI": f"INT64_C({pi29})", "TWO_PI": f"INT64_C({tp29})",
        "ALPHA": f"INT64_C({ALPHAi})", "BETA": f"INT64_C({BETAi})",
        "MID1": f"INT64_C({_q(c['MID1'], 29)[0]})", "MID2": f"INT64_C({_q(c['MID2'], 29)[0]})",
        "PX_LO": f"({P[0][0]})", "PX_HI": str(P[0][1]), "PY_LO": f"({P[1][0]})",
        "PY_HI": str(P[1][1]), "PZ_LO": f"({P[2][0]})" if P[2][0] < 0 else str(P[2][0]),
        "PZ_HI": str(P[2][1]),
        "QNAME": f"Q{31 - fa}.{fa}", "OUT_SHIFT": str(s), "A_MAX": f"INT64_C({amax})",
        "QP_TO_29": "(int64_t)@" if s == 0 else f"(int64_t)@ * {2 ** s}",
    })
    for i, (lo, hi) in enumerate(qlim):
        consts[f"Q{i}_LO"] = f"({lo})" if lo < 0 else str(lo)
        consts[f"Q{i}_HI"] = str(hi)
        consts[f"W{i}_LO"] = f"(INT64_C({lo * 2 ** s}))" if lo < 0 else f"INT64_C({lo * 2 ** s})"
        consts[f"W{i}_HI"] = f"(INT64_C({hi * 2 ** s}))" if hi < 0 else f"INT64_C({hi * 2 ** s})"
    for i in (1, 2):  # the wrap's references lie within the limits (at 2^-29)
        mid = _q(c[f"MID{i}"], 29)[0]
        lo, hi = qlim[i]
        if not lo * 2 ** s <= mid <= hi * 2 ** s:
            raise FixedPointError(f"kernel ik: the mid-range reference of q[{i}] lies outside "
                                  f"its limits")
    # the net number of turns the wrap adds: from an angle within pi + |offset| of 0 to
    # one within the limits, or (on LIMITS) within pi of a reference in the limits or
    # within the format's range
    lim = max(max(abs(lo), abs(hi)) for lo, hi in qlim) * 2.0 ** -fa
    a_final = max(lim + math.pi + 2.0 ** -20, amax * 2.0 ** -29)
    tp = tp29 * 2.0 ** -29
    turns = [math.floor((a_final + math.pi + abs(off)) / tp) for off in
             (0.0, ALPHAi * 2.0 ** -29, BETAi * 2.0 ** -29)]
    rnd = 2.0 ** -(fa + 1) if s > 0 else 0.0  # the angles' final rounding to Q.fa
    # -- the bound on S ------------------------------------------------------------
    sm = S_MIN
    R_max = L3 + L4
    R_min = math.sqrt(L3 ** 2 + L4 ** 2 - two * math.sqrt(1 - sm * sm))
    eX = e + eL2
    eZ = eL1
    er2 = 2 * R_max * (eX + eZ) + eX ** 2 + eZ ** 2
    ec2 = INVq * (er2 + eSUM + 2.0 ** -32) + two * abs(INVq - c["INV2L3L4"]) + 2.0 ** -31
    disc = sm * sm - ec2 * (2 + ec2)
    if disc <= 0:
        raise FixedPointError("kernel ik: S_MIN too small for the cos t2 error")
    es2 = 2.0 ** -31 + ec2 * (2 + ec2) / (sm + math.sqrt(disc))
    ek1 = eL3 + L4 * ec2 + eL4 + 2.0 ** -31
    ek2 = L4 * es2 + eL4 + 2.0 ** -31
    ek = math.hypot(ek1, ek2)
    eXZ = math.hypot(eX, eZ)
    rho1 = (ek * (R_min + eXZ) + R_min * eXZ) / R_min ** 2 + 2.0 ** -30.5
    ang1 = _asin_bound(rho1)
    ang2 = _asin_bound(math.hypot(ec2, es2))
    E = at.bound
    up = 1 + 2.0 ** -40
    b0 = (E + turns[0] * e2pi + rnd) * up
    b1 = (E + ang1 + eA + turns[1] * e2pi + rnd) * up
    b2 = (E + ang2 + eB + turns[2] * e2pi + rnd) * up
    parts = {"e_c2": ec2, "e_s2": es2, "R_min": R_min, "angle_t1": ang1, "angle_t2": ang2,
             "atan2": E, "S_MIN": S_MIN, "POS_RES": POS_RES, "band": band, "turns": turns,
             "rounding": rnd, "fa": fa}
    return IkInfo(consts, [b0, b1, b2], parts, [(lo * 2.0 ** -29, hi * 2.0 ** -29)
                                                for lo, hi in P])


def ik_args(k: Kernel, info: IkInfo, qlim, fa: int = 29) -> list[FxArg]:
    p = FxArg("p", 3, False, 29, k.args[0].doc, [lo for lo, _ in info.pbox],
              [hi for _, hi in info.pbox], [math.ceil(lo * 2 ** 29) for lo, _ in info.pbox],
              [math.floor(hi * 2 ** 29) for _, hi in info.pbox])
    qp = FxArg("q_prev", 3, False, fa, k.args[1].doc, [lo * 2.0 ** -fa for lo, _ in qlim],
               [hi * 2.0 ** -fa for _, hi in qlim], [lo for lo, _ in qlim],
               [hi for _, hi in qlim])
    br = FxArg("branch", 1, False, 0, k.args[2].doc, [0], [3], ctype="int", pointer=False)
    amax = (2 ** 31 - 1) * 2.0 ** -fa
    q = FxArg("q", 3, True, fa, k.args[3].doc, [-amax] * 3, [amax] * 3, bounds=info.bounds)
    return [p, qp, br, q]
