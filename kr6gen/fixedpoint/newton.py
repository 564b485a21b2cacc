"""Fixed-point Newton inverse kinematics (eq. 7, docs/PAPER.md section 3): kr6x_ik_newton.

The kernel (templates/fixed/ik_newton.c.j2) is a loop over two kernels whose
formats and bounds are already proven over the joint limits:

    p~ = kr6x_fk_position(x)          |p~_i - p_i(x)| <= e_i (its header bounds)
    qd = kr6x_joint_velocity(x, v)    J(x)^-1 v, or the damped least-squares step
                                      (its weighted form: w = min(1, |f|^2 / f_damp^2))

Iterates are clamped to the joint limits after every step, so x never leaves
the domain over which both kernels were range-analysed (no new range analysis
is needed, and no input of the loop is ever saturated by them); the target is
saturated to the workspace box (the interval bound of fk_position over the joint
limits, in fk_position's output format), q_init to the joint limits, tol to >= 0
and max_iter to >= 0 (CLAMPED).

Formats: the angles x, q_init, q in the joint-angle format Q.fa of every kernel;
target, tol and the residual f in fk_position's output format Q.fp; v in
joint_velocity's Q.fv, its result qd in Q.fqd. Integer sizes, checked below at
generation (FixedPointError otherwise):
  f_i = p~_i - t_i, in Q.ff: ff = fp, or fp - d for an arm whose positions use all 31
      bits (40 m: the difference of two positions of the workspace needs one more), then
      rounded once (rsh by d) and the guarantee charges it (sqrt(3) 2^(d-1) units);
      |f_i| < 2^31, so f_i^2 < 2^62 and r2 = |f|^2 (exact, uint64, 2^-2ff) < 3 2^62 <
      2^64; the test is r2 <= (tol >> d)^2, tol^2 < 2^62.
  v = f 2^e (block scaling: e in [E_MIN, E_MAX] the largest with |v_i| <= V_CAP,
      V_CAP the v box's smallest half-width, so joint_velocity never saturates v and
      the step keeps its full relative precision whatever |f|): v_i = f_i 2^e exactly
      (e >= 0) or rounded (e < 0; E_MIN is such that even the largest |f| fits).
  dq = qd 2^(SH - e), SH = fa - fqd - ff + fv (the scalings of f, v and qd undone):
      if max|qd| 2^(SH-e) > MAX_STEP every component is scaled by MAX_STEP /
      max|qd| (exact rounded int64 division, |qd_i| MAX_STEP < 2^62), else dq =
      qd 2^(SH-e) (exact product or rounded shift); so |dq_i| <= MAX_STEP.
  x - dq: int64, then clamped to the joint limits (int32).

Any n from 1 to 7 (templates/fixed/ik_newton_n.c.j2 for n != 3): the iterate x and q
have n entries, the residual f and v three; qd = kr6x_joint_velocity's J^+ v
(kr6gen.fixedpoint.solve_n: the minimum-norm step for n > 3, the least-squares step
for n < 3, or the damped one). A component of v whose box is [0, 0] (a row of J that
vanishes over the whole domain: a planar arm's z) is left out of V_CAP; joint_velocity
saturates that v_i to 0, which its step does not read (J^T v ignores it).

Guarantee (a posteriori, no claim on the path): the kernel returns OK only when
the computed residual satisfies r2 <= tol^2 exactly (integers), i.e.
|p~(q) - t| <= tol, so |FK(q) - t| <= tol + |e|_2 with e the fk_position bounds.
Convergence itself (quadratic from a warm start on regular targets, the
iteration count) is measured by tests/test_fixed_newton.py, not proven.
"""

from __future__ import annotations

import math

from ..kernels import Kernel
from .analysis import Counts, FixedPointError, quantize
from .expr import FxArg, FxKernel


def _lit(n: int) -> str:
    return f"({n})" if n < 0 else str(n)


def _i64(n: int) -> str:
    return f"(INT64_C({n}))" if n < 0 else f"INT64_C({n})"


def lower_ik_newton(k: Kernel, fkp: FxKernel, jv: FxKernel, max_iterations: int) -> FxKernel:
    qa = next(a for a in fkp.args if a.name == "q")
    po = next(a for a in fkp.args if a.out)
    jq = next(a for a in jv.args if a.name == "q")
    jva = next(a for a in jv.args if a.name == "v")
    jqd = next(a for a in jv.args if a.out)
    if (jq.f, jq.lo_int, jq.hi_int) != (qa.f, qa.lo_int, qa.hi_int):
        raise FixedPointError("kernel ik_newton: fk_position and joint_velocity domains differ")
    fa, fp, fv, fqd = qa.f, po.f, jva.f, jqd.f
    # the workspace box: fk_position's proven output range, at its own format
    P = [(math.ceil(lo * 2 ** fp), math.floor(hi * 2 ** fp)) for lo, hi in zip(po.lo, po.hi)]
    # |f_i| = |p~_i - t_i|: p~_i within fk_position's range (rounded outwards), t_i in P
    fmax = [max(abs(math.floor(po.lo[i] * 2 ** fp) - P[i][1]),
                abs(math.ceil(po.hi[i] * 2 ** fp) - P[i][0])) + 2 for i in range(3)]
    # a component whose box is [0, 0] is a row of J that vanishes over the whole domain (a
    # planar arm's z): joint_velocity saturates its v_i to 0, which its step ignores anyway
    # (J^T v does not read it); the cap holds for the others
    live = [(lo, hi) for lo, hi in zip(jva.lo_int, jva.hi_int) if (lo, hi) != (0, 0)]
    vcap = min(min(-lo, hi) for lo, hi in live) if live else 0
    if vcap < 2:
        raise FixedPointError("kernel ik_newton: joint_velocity's v box holds no step")
    # the residual in Q.ff, ff = fp - d: the largest ff at which every |f_i| (the difference
    # of two positions of the workspace, up to twice its size) and |f|^2 fit (d > 0 for an
    # arm of 40 m: its positions use all 31 bits)
    d = 0
    while max(fmax) / 2 ** d + 1 >= 2 ** 31 or sum((f / 2 ** d + 1) ** 2 for f in fmax) >= 2 ** 64:
        d += 1
    fmax = [math.ceil(f / 2 ** d) + 1 for f in fmax]
    ff = fp - d
    fm = max(fmax)
    e_min = 0
    while fm * 2.0 ** e_min + 1 > vcap:  # the largest residual still fits the cap
        e_min -= 1
    e_max = math.floor(math.log2(vcap))  # |f| >= 1 unit: v = f 2^e <= V_CAP
    while 2 ** e_max > vcap:
        e_max -= 1
    SH = fa - fqd - ff + fv
    s_lo, s_hi = SH - e_max, SH - e_min  # dq = qd 2^S, S in [s_lo, s_hi]
    ms, ems = quantize(k.consts["MAX_STEP"], fa)
    checks = {
        "f fits int32": fm < 2 ** 31,
        "r2 < 2^64": sum(f * f for f in fmax) < 2 ** 64,
        "v scaling": e_min >= -62 and e_max <= 30 and e_min <= e_max,
        "step shift": -62 <= s_lo and s_hi <= 62,
        "cap compare": (s_lo >= 0 or ms * 2 ** -s_lo < 2 ** 62),
        "cap product": (2 ** 31) * ms < 2 ** 62,
        "max step fits": 0 < ms < 2 ** 31,
    }
    bad = [n for n, ok in checks.items() if not ok]
    if bad:
        raise FixedPointError(f"kernel ik_newton: integer sizes out of range: {bad} (q "
                              f"{qa.qname}, p {po.qname}, v {jva.qname}, qd {jqd.qname})")
    # fk_position's bounds, and the residual's rounding to Q.ff: |f| <= 2^d |f'| + sqrt(3) 2^(d-1)
    # units of 2^-fp, and the test |f'| <= tol >> d
    # the damping's weight w = min(1, |f|^2 / f_damp^2), as in the f64 and f32 variants:
    # f_damp^2 at 2^-2ff is FD2_M 2^FD2_S with FD2_M < 2^32
    fd2 = math.floor(2.0 ** (2 * ff) / k.consts["INV_F_DAMP2"])
    fd2_s = max(0, fd2.bit_length() - 32)
    fd2_m = fd2 >> fd2_s
    E = (math.sqrt(sum(b * b for b in po.bounds)) +
         (math.sqrt(3) * 2.0 ** (d - 1 - fp) if d > 0 else 0.0)) * (1 + 2.0 ** -40)
    consts = {"PX_LO": _lit(P[0][0]), "PX_HI": _lit(P[0][1]), "PY_LO": _lit(P[1][0]),
              "PY_HI": _lit(P[1][1]), "PZ_LO": _lit(P[2][0]), "PZ_HI": _lit(P[2][1]),
              "MAX_STEP": str(ms), "V_CAP": str(vcap), "E_MIN": str(e_min),
              "E_MAX": str(e_max), "SH": str(SH), "QNAME": qa.qname, "PNAME": po.qname,
              "VNAME": jva.qname, "QDNAME": jqd.qname, "FP2": str(2 * ff), "RSH": str(d),
              "FNAME": f"Q{31 - ff}.{ff}", "FD2_M": f"UINT64_C({fd2_m})",
              "E_NEG": e_min < 0, "S_POS": s_lo >= 0, "S_NEG": s_hi < 0,
              "FD2_S": str(min(fd2_s, 63))}
    nq = qa.size
    for i in range(nq):
        consts[f"Q{i}_LO"] = _lit(qa.lo_int[i])
        consts[f"Q{i}_HI"] = _lit(qa.hi_int[i])
    if nq != 3:  # templates/fixed/ik_newton_n.c.j2: the joint vectors' size and limits
        consts["N"] = str(nq)
        consts["Q_LO"] = ", ".join(_lit(x) for x in qa.lo_int)
        consts["Q_HI"] = ", ".join(_lit(x) for x in qa.hi_int)
    fc, jc = fkp.counts, jv.counts
    per = Counts(fc.mul + jc.mul, fc.add + jc.add, fc.shift + jc.shift, fc.sincos + jc.sincos,
                 fc.div + jc.div)
    cost = (f"per iteration one kr6x_fk_position and one kr6x_joint_velocity: {per.text()}, "
            "plus about 40 integer ops of residual, scaling and step cap; "
            "one more kr6x_fk_position at the end")
    ns = k.consts
    res = 2.0 ** -fp
    doc = [
        f"Iterates x <- x - J^-1 f, f = p(x) - target (eq. 7), from q_init, x in {qa.qname}.",
        "Each step is kr6x_joint_velocity(x, v) at v = f 2^e (block scaling: the largest",
        "e with v inside joint_velocity's v box, so v is never saturated and the step",
        "keeps its relative precision), then dq = qd 2^-e: J^-1 f where the regular test",
        f"2 |det J| >= sigma_d |J|_F^2 holds (sigma_d = {ns['SIGMA_D']:g} m/rad), else the",
        f"damped least-squares step (lambda_max = {ns['LAMBDA_MAX']:g}; as in the f64 and f32",
        "variants the damping fades with the residual, lambda^2 times w = min(1, |f|^2 /",
        f"f_damp^2), f_damp = {1 / math.sqrt(ns['INV_F_DAMP2']):g} m, and falls back to w = 1 "
        "where a pivot of the",
        "damped solve falls below its floor). The step is capped",
        f"(all components scaled) at {math.degrees(ms * 2.0 ** -fa):.4g} deg per joint, and every",
        "iterate is clamped to the joint limits (the domain over which fk_position and",
        "joint_velocity are range-analysed: no overflow is possible for any input).",
        "Stops when the computed |p~(x) - target| <= tol (exact integer test on the",
        "squared norm); after max_iter steps returns the best iterate with",
        "KR6X_E_NOT_CONVERGED and *iterations = max_iter. target is saturated to the",
        "workspace box (fk_position's proven output range), q_init to the joint limits,",
        "tol and max_iter to >= 0: the CLAMPED flag is OR-ed into a success",
        "(E_NOT_CONVERGED is returned alone).",
        "q is always within the joint limits; *iterations = number of steps taken;",
        "iterations may be NULL (the count is then not written).",
        f"Guarantee: on a success |FK(q) - target| <= tol + {E:.3e} m, the Euclidean norm",
        "of kr6x_fk_position's bounds (FK(q) the exact real value, target and tol the",
        f"saturated ones). tol below ~{max(E, res):.0e} m may not be reachable (the position",
        f"resolution is 2^-{fp} m, the angle resolution 2^-{fa} rad).",
    ]
    if nq != 3:  # a 3 x n J: the pseudo-inverse step and the Gram form of the test
        kind = "minimum-norm" if nq > 3 else "least-squares"
        doc[0] = (f"Iterates x <- x - J^+ f, f = p(x) - target (eq. 7), from q_init, x in "
                  f"{qa.qname}.")
        doc[3] = (f"keeps its relative precision), then dq = qd 2^-e: the {kind} J^+ f "
                  f"where the regular test")
        doc[4] = (f"of kr6x_joint_velocity holds (sigma_d = {ns['SIGMA_D']:g} m/rad), "
                  "else the")
    lo_q = [a * 2.0 ** -fa for a in qa.lo_int]
    hi_q = [a * 2.0 ** -fa for a in qa.hi_int]
    args = [
        FxArg("target", 3, False, fp, k.args[0].doc, [lo * 2.0 ** -fp for lo, _ in P],
              [hi * 2.0 ** -fp for _, hi in P], [lo for lo, _ in P], [hi for _, hi in P]),
        FxArg("q_init", nq, False, fa, k.args[1].doc, lo_q, hi_q, list(qa.lo_int),
              list(qa.hi_int)),
        FxArg("tol", 1, False, fp, k.args[2].doc, [0.0], [(2 ** 31 - 1) * 2.0 ** -fp], [0],
              [2 ** 31 - 1], pointer=False),
        FxArg("max_iter", 1, False, 0, k.args[3].doc + f" (>= 0; model: "
              f"{max_iterations})", [0], [2 ** 31 - 1], ctype="int",
              pointer=False),
        FxArg("q", nq, True, fa, k.args[4].doc + ", within the joint limits", lo_q, hi_q),
        FxArg("iterations", 1, True, 0, k.args[5].doc, [0], [2 ** 31 - 1], ctype="intp"),
    ]
    fk = FxKernel(k.name, k.brief, doc, args, [], per,
                  ["OK", "CLAMPED", "E_NOT_CONVERGED"],
                  template="ik_newton.c.j2" if nq == 3 else "ik_newton_n.c.j2")
    fk.extra = {"consts": consts, "guarantee": E, "cost": cost, "max_step": ms,
                "pbox": [(lo * 2.0 ** -fp, hi * 2.0 ** -fp) for lo, hi in P],
                "bounds_title": f"guarantee on success: |FK(q) - target| <= tol + {E:.3e} m "
                                "(no per-component bound)"}
    return fk
