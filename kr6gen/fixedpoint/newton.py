"""Fixed-point Newton inverse kinematics (eq. 7, ERRATA.md section 3): kr6x_ik_newton.

The kernel (templates/fixed/ik_newton.c.j2) is a loop over two kernels whose
formats and bounds are already proven over the joint limits:

    p~ = kr6x_fk_position(x)          |p~_i - p_i(x)| <= e_i (its header bounds)
    qd = kr6x_joint_velocity(x, v)    J(x)^-1 v, or the damped least-squares step

Iterates are clamped to the joint limits after every step, so x never leaves
the domain over which both kernels were range-analysed (no new range analysis
is needed, and no input of the loop is ever saturated by them); the target is
saturated to the workspace box (the interval bound of the FK over the joint
limits, the p box of kr6x_ik), q_init to the joint limits, tol to >= 0 and
max_iter to >= 0 (CLAMPED).

Integer sizes, checked below at generation (FixedPointError otherwise):
  f_i = p~_i - t_i in Q2.29: |f_i| <= |p box| + |fk range| < 2^31, so f_i^2 < 2^62
      and r2 = |f|^2 (exact, uint64, 2^-58) < 3 2^62 < 2^64; tol^2 < 2^62.
  v = f 2^k (block scaling, k in [0, 31] the largest with max|f| 2^k <= 2 m, Q3.28):
      |v_i| <= 4 m/s inside joint_velocity's v box, so it never saturates v and
      the step keeps the full relative precision of joint_velocity whatever |f|.
  dq = qd 2^-k (Qm.f -> Q2.29, s = 29 - f: the KR 6's qd is Q10.21, s = 8): if
      max|qd| 2^(s-k) > MAX_STEP (compared in int64: max|qd| 2^s < 2^(31+s) <= 2^60,
      MAX_STEP 2^k < 2^62) every component is scaled by MAX_STEP / max|qd| (exact
      rounded int64 division, |qd_i| MAX_STEP < 2^62), else dq = qd 2^(s-k) (exact
      product or rounded shift); so |dq_i| <= MAX_STEP.
  x - dq: int64, then clamped to the joint limits (int32).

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

QF = 29  # Q2.29 for target, q_init, tol, q


def _lit(n: int) -> str:
    return f"({n})" if n < 0 else str(n)


def newton_unsupported(fkp: FxKernel, jv: FxKernel) -> str | None:
    """Why the loop cannot be generated for this domain (None: it can).

    The loop's integer sizes are written for the formats of the model's own domain
    (q, p Q2.29, v Q3.28; qd in its own format Qm.f, f <= 29, the shift QSHIFT =
    29 - f); a narrowed domain that changes them skips the kernel (with this
    reason in the header) rather than guess."""
    got = (next(a for a in fkp.args if a.name == "q").f, next(a for a in fkp.args if a.out).f,
           next(a for a in jv.args if a.name == "v").f)
    need = (QF, QF, 28)
    diffs = []
    if got != need:
        what = ("q (joint angles)", "p (wrist-centre positions)",
                "v (wrist-centre velocities, from the speed limits)")
        diffs = [f"{w} Q{31 - g}.{g} instead of Q{31 - n}.{n}"
                 for w, g, n in zip(what, got, need) if g != n]
    fq = next(a for a in jv.args if a.out).f
    if not 0 <= fq <= QF:
        diffs.append(f"qd (joint velocities of the solve) Q{31 - fq}.{fq}, outside Q31.0 .. Q2.29")
    if diffs:
        return (f"not generated for this domain: the loop's integer sizes are written for "
                f"q, p in Q2.29, v in Q3.28 and qd in Qm.f with f <= 29, and this model's "
                f"domain gives {'; '.join(diffs)}")
    return None


def lower_ik_newton(k: Kernel, fkp: FxKernel, jv: FxKernel, pbox,
                    max_iterations: int) -> FxKernel:
    qa = next(a for a in fkp.args if a.name == "q")
    if qa.f != QF:
        raise FixedPointError(f"kernel ik_newton: q format Q{31 - qa.f}.{qa.f}, expected Q2.29")
    po = next(a for a in fkp.args if a.out)
    jq = next(a for a in jv.args if a.name == "q")
    jva = next(a for a in jv.args if a.name == "v")
    jqd = next(a for a in jv.args if a.out)
    if (jq.lo_int, jq.hi_int) != (qa.lo_int, qa.hi_int):
        raise FixedPointError("kernel ik_newton: fk_position and joint_velocity domains differ")
    P = [(math.ceil(lo * 2 ** QF), math.floor(hi * 2 ** QF)) for lo, hi in pbox]
    # |f_i| = |p~_i - t_i| in integers at 2^-29
    fmax = [max(abs(math.floor((po.lo[i]) * 2 ** QF) - P[i][1]),
                abs(math.ceil(po.hi[i] * 2 ** QF) - P[i][0])) + 2 for i in range(3)]
    vcap = 2 ** 30  # |v_i| <= 4 m/s in Q3.28
    vbox = min(min(-lo, hi) for lo, hi in zip(jva.lo_int, jva.hi_int))
    ms, ems = quantize(k.consts["MAX_STEP"], QF)
    checks = {
        "f fits int32": max(fmax) < 2 ** 31,
        "r2 < 2^64": sum(f * f for f in fmax) < 2 ** 64,
        "v format Q3.28": jva.f == 28,
        "v inside the v box": vcap <= vbox,
        "qd format Qm.f, f <= 29": 0 <= jqd.f <= QF,
        "cap compare": (2 ** 31) * 2 ** (QF - jqd.f) < 2 ** 62 and ms * 2 ** 31 < 2 ** 62,
        "cap product": (2 ** 31) * ms < 2 ** 62,
        "max step fits": 0 < ms < 2 ** 31,
    }
    bad = [n for n, ok in checks.items() if not ok]
    if bad:
        raise FixedPointError(f"kernel ik_newton: integer sizes out of range: {bad}")
    E = math.sqrt(sum(b * b for b in po.bounds)) * (1 + 2.0 ** -40)
    consts = {"PX_LO": _lit(P[0][0]), "PX_HI": _lit(P[0][1]), "PY_LO": _lit(P[1][0]),
              "PY_HI": _lit(P[1][1]), "PZ_LO": _lit(P[2][0]), "PZ_HI": _lit(P[2][1]),
              "MAX_STEP": str(ms), "V_CAP": str(vcap), "QSHIFT": str(QF - jqd.f),
              "QPOW": str(2 ** (QF - jqd.f))}
    for i in range(3):
        consts[f"Q{i}_LO"] = _lit(qa.lo_int[i])
        consts[f"Q{i}_HI"] = _lit(qa.hi_int[i])
    fc, jc = fkp.counts, jv.counts
    per = Counts(fc.mul + jc.mul, fc.add + jc.add, fc.shift + jc.shift, fc.sincos + jc.sincos,
                 fc.div + jc.div)
    cost = (f"per iteration one kr6x_fk_position and one kr6x_joint_velocity: {per.text()}, "
            "plus about 40 integer ops of residual, scaling and step cap; "
            "one more kr6x_fk_position at the end")
    ns = k.consts
    doc = [
        "Iterates x <- x - J^-1 f, f = p(x) - target (eq. 7), from q_init, in Q2.29.",
        "Each step is kr6x_joint_velocity(x, v) at v = f 2^k (block scaling: the largest",
        "k in [0, 31] with max|f_i| 2^k <= 2 m, so v stays inside its box and the step",
        "keeps its relative precision), then dq = qd 2^-k: J^-1 f where the regular test",
        f"2 |det J| >= sigma_d |J|_F^2 holds (sigma_d = {ns['SIGMA_D']:g} m/rad), else the",
        f"damped least-squares step (lambda_max = {ns['LAMBDA_MAX']:g}; unlike the f64 and",
        "f32 variants the damping does not fade with the residual). The step is capped",
        f"(all components scaled) at {math.degrees(ms * 2.0 ** -QF):.4g} deg per joint, and every",
        "iterate is clamped to the joint limits (the domain over which fk_position and",
        "joint_velocity are range-analysed: no overflow is possible for any input).",
        "Stops when the computed |p~(x) - target| <= tol (exact integer test on the",
        "squared norm); after max_iter steps returns the best iterate with",
        "KR6X_E_NOT_CONVERGED and *iterations = max_iter. target is saturated to the",
        "p box of kr6x_ik, q_init to the joint limits, tol and max_iter to >= 0: the",
        "CLAMPED flag is OR-ed into a success (E_NOT_CONVERGED is returned alone).",
        "q is always within the joint limits; *iterations = number of steps taken.",
        f"Guarantee: on a success |FK(q) - target| <= tol + {E:.3e} m, the Euclidean norm",
        "of kr6x_fk_position's bounds (FK(q) the exact real value, target and tol the",
        "saturated ones). tol below ~1e-8 m may not be reachable (the position and",
        "angle resolution is 2^-29).",
    ]
    lo_q = [a * 2.0 ** -QF for a in qa.lo_int]
    hi_q = [a * 2.0 ** -QF for a in qa.hi_int]
    args = [
        FxArg("target", 3, False, QF, k.args[0].doc, [lo * 2.0 ** -QF for lo, _ in P],
              [hi * 2.0 ** -QF for _, hi in P], [lo for lo, _ in P], [hi for _, hi in P]),
        FxArg("q_init", 3, False, QF, k.args[1].doc, lo_q, hi_q, list(qa.lo_int),
              list(qa.hi_int)),
        FxArg("tol", 1, False, QF, k.args[2].doc, [0.0], [(2 ** 31 - 1) * 2.0 ** -QF], [0],
              [2 ** 31 - 1], pointer=False),
        FxArg("max_iter", 1, False, 0, k.args[3].doc + f" (>= 0; model: "
              f"{max_iterations})", [0], [2 ** 31 - 1], ctype="int",
              pointer=False),
        FxArg("q", 3, True, QF, k.args[4].doc + ", within the joint limits", lo_q, hi_q),
        FxArg("iterations", 1, True, 0, k.args[5].doc, [0], [2 ** 31 - 1], ctype="intp"),
    ]
    fk = FxKernel(k.name, k.brief, doc, args, [], per,
                  ["OK", "CLAMPED", "E_NOT_CONVERGED"], template="ik_newton.c.j2")
    fk.extra = {"consts": consts, "guarantee": E, "cost": cost, "max_step": ms,
                "bounds_title": f"guarantee on success: |FK(q) - target| <= tol + {E:.3e} m "
                                "(no per-component bound)"}
    return fk
