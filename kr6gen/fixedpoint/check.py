"""`kr6gen check` for the fixed-point variant: every generated kr6x_ kernel of a
compiled fixed/ against exact references (mpmath, 40 digits) at the exactly
represented inputs, within the error bounds its header states.

    expression kernels   in-domain samples and the domain's corners (domain_points),
                         |C 2^-f - exact| <= the per-output bound
    forward_dynamics     the same against the exact D^-1 (tau - h - c); status OK
    joint_velocity       regular samples (status OK) against the exact J^-1 v (J^+ v of a
                         3 x n J: minimum norm for n > 3, least squares for n < 3); damped
                         ones (near the singular configurations, v at its box's corners)
                         within the stated maximum |qd_i|
    ik                   targets on the sub-domain S the header names (|sin t2| >=
                         S_MIN, off the base axis), angles on the circle
    ik_newton            warm starts 2 deg off: on success |FK(q) - target| <=
                         tol + the stated guarantee E (FK in double, its rounding
                         charged: kr6gen.verify.ik_error)

The same references as tests/test_fixed*.py (kr6gen.fixedpoint.verify), on
fewer samples: a quick check of a regenerated model, not the full test suite.
"""

from __future__ import annotations

import math
from pathlib import Path

import mpmath
import numpy as np

from ..kernels import STATUS, KernelSet
from ..verify.check import Row
from .render import build_fixed
from .verify import (FixedLib, call_ik, call_kernel, circ, domain_points, fd_reference,
                     ik_points, ik_reference, jacobian_exact, jv_damped_points, jv_flag_expected,
                     jv_reference, measure, measure_solve, to_int)

def _bounds(fk) -> np.ndarray:
    return np.array(next(a for a in fk.args if a.out).bounds)


def _row(fk, n, err, b, ok, what) -> Row:
    """err <= b per output (an output whose bound is 0, a zero entry, must be exact).

    An output the header marks as a constant (an entry of D that no joint moves) has
    one error everywhere, its rounding to the output format, which its bound states
    exactly: its err/tol is 1 by construction. It must still meet its bound, but the
    err/tol column shows the worst of the other outputs, and the text says which
    constants attain theirs (`kr6gen check` would otherwise show 1.000 for D)."""
    err = np.asarray(err, float)
    ratio = np.where(b > 0, err / np.where(b > 0, b, 1.0), np.where(err > 0, math.inf, 0.0))
    oa = next(a for a in fk.args if a.out)
    const = np.array(oa.constant or [False] * len(ratio), bool)
    ok = bool(ok and float(np.max(ratio)) <= 1.0)
    worst = float(np.max(ratio[~const])) if (~const).any() else 0.0
    if const.any():
        names = ", ".join(f"{oa.name}[{i}]" for i in np.flatnonzero(const))
        what += (f"; err/tol over the others: {names} is a constant, whose error, its "
                 f"rounding to {oa.qname}, is its bound (ratio {float(np.max(ratio[const])):.3f})")
    return Row("fixed", fk.name, n, float(np.max(err)), what, ok, worst)


def _in_range(fk, got) -> bool:
    """Every output within the range its header states (rounded outwards to integers)."""
    oa = next(a for a in fk.args if a.out)
    lo = np.floor(np.array(oa.lo) * 2.0 ** oa.f)
    hi = np.ceil(np.array(oa.hi) * 2.0 ** oa.f)
    return bool(np.all((got >= lo) & (got <= hi)))


def check_fixed(ks: KernelSet, src: Path, n: int = 150, domain=None,
                corners: int = 64) -> tuple[list[Row], list[tuple]]:
    """(rows, skipped kernels with their reasons) for the fixed/ folder `src`, generated
    from ks over `domain` (default: the model's): n random points per kernel, at most
    `corners` corners of its domain, the singular configurations."""
    from ..verify.build import build

    fs = build_fixed(ks, domain)
    lib, ffi = build(src, prefix=ks.model.prefix, std="c99")
    flib = FixedLib(lib, ffi, fs)
    kmap = {k.name: k for k in ks.kernels}
    rows = []
    ranged = "; outputs in their stated ranges"
    for fk in fs.kernels:
        k = kmap[fk.name]
        if k.block is not None:
            pts = domain_points(ks, fk, n, corners=corners)  # in the domain: nothing saturated
            err, st, got = measure(k, fk, flib, pts)
            rows.append(_row(fk, len(pts[0]), err, _bounds(fk),
                             bool((st == 0).all()) and _in_range(fk, got),
                             "header's bound per output; status OK" + ranged))
        elif fk.name == "forward_dynamics":
            pts = domain_points(ks, fk, n, corners=corners)
            mx, st, got, _ = measure_solve(k, fk, flib, pts, fd_reference)
            rows.append(_row(fk, len(st), mx, _bounds(fk),
                             bool((st == 0).all()) and _in_range(fk, got),
                             "header's bound per output; status OK" + ranged))
        elif fk.name == "joint_velocity":
            rows.append(_check_jv(ks, k, fk, flib, n, corners))
        elif fk.name == "ik":
            rows.append(_check_ik(ks, k, fk, flib, n))
        elif fk.name == "ik_newton":
            rows.append(_check_newton(ks, fk, flib, n))
    return rows, list(fs.skipped)


def _check_jv(ks, k, fk, flib, n, corners=64) -> Row:
    """Regular samples against the exact J^-1 v within the stated bounds; and on damped
    ones, near the singular configurations with v at the corners of its box (where
    the damped solution is largest), |qd_i| within the stated maximum."""
    damped = next(v for n_, v, _ in STATUS if n_ == "DAMPED")
    oa = next(a for a in fk.args if a.out)
    dls = fk.extra["dls"]
    pts = domain_points(ks, fk, n, corners=corners)
    hard = jv_damped_points(ks, fk, 2 * n)
    pts = [np.vstack([a, b]) for a, b in zip(pts, hard)]
    if fk.extra["regular"]:
        mx, st, got, _ = measure_solve(k, fk, flib, pts, jv_reference)
        mx = np.maximum(mx, 0.0)  # no regular sample: no error measured
    else:
        got, st = call_kernel(flib, fk.name, pts, nout=oa.size)
        mx = np.zeros(oa.size)
    d = st == damped
    qmax = float(np.abs(got[d]).max()) * 2.0 ** -oa.f if d.any() else 0.0
    # a domain whose limits keep the arm off its singular postures may give no damped
    # sample: the count is in the row's text (the KR 6's check has hundreds)
    ok = bool(np.isin(st, (0, damped)).all() and _in_range(fk, got) and qmax <= dls.xmax)
    what = (f"|qd_i| <= {dls.xmax:.4g} rad/s on {int(d.sum())} damped samples (max "
            f"{qmax:.4g}); OK or DAMPED" + "; outputs in their stated ranges")
    if fk.extra.get("n", 3) != 3:
        # a 3 x n J: the DAMPED flag against the test's exact value (kr6gen.fixedpoint.dls.
        # sigma_fixed from the exact J's singular values), outside the computed test's margin
        flag_ok, n_sure = _jv_flags_n(k, fk, pts, st, damped)
        ok = ok and flag_ok
        what += f"; the DAMPED flag as the exact test on {n_sure} samples outside its margin"
    if not fk.extra["regular"]:
        return Row("fixed", fk.name, int(d.sum()), 0.0, "no regular branch: " + what, ok,
                   qmax / dls.xmax)
    if fk.extra.get("n", 3) == 3:
        ok = ok and (st == 0).sum() > len(st) // 4
    return _row(fk, int((st == 0).sum()), mx, _bounds(fk), ok,
                "header's bound per output (regular samples); " + what)


def _jv_flags_n(k, fk, pts, st, damped) -> tuple[bool, int]:
    """(every sample's status agrees with the exact regular test where the test's value
    is outside its margin (verify.jv_flag_expected), how many samples are outside it)."""
    ok, sure = True, 0
    for i in range(len(st)):
        J = np.array(jacobian_exact(k, fk, pts, i).tolist(), float)
        want = jv_flag_expected(fk, J, k.consts["SIGMA_D"])
        if want is None:
            continue
        sure += 1
        ok = ok and bool(st[i] & damped) == bool(want)
    return ok, sure


def _check_ik(ks, k, fk, flib, n) -> Row:
    from .ik import S_MIN

    pa, qo = next(a for a in fk.args if a.name == "p"), next(a for a in fk.args if a.out)
    P, Q, B = ik_points(ks, 3 * n, S_MIN, fq=qo.f)
    err, used, ok = np.zeros(3), 0, True
    for p, qp, br in zip(P, Q, B):
        st, q = call_ik(flib, p, qp, br)
        r = ik_reference(k, p, br)
        if r is None or st < 0:
            ok = False
            continue
        ref, s2 = r
        if s2 < S_MIN or not np.all((p >= pa.lo_int) & (p <= pa.hi_int)):
            continue
        used += 1
        for j in range(3):
            err[j] = max(err[j], circ(mpmath.ldexp(int(q[j]), -qo.f), ref[j]))
    return _row(fk, used, err, _bounds(fk), ok and used > 0,
                f"header's bound on |sin t2| >= {S_MIN:g}, angles on the circle")


def _check_newton(ks, fk, flib, n) -> Row:
    from ..verify import cases
    from ..verify.check import fk_reference

    ref = fk_reference(ks)  # the end position in double and its rounding bound
    E = fk.extra["guarantee"]
    ta, qa = (next(a for a in fk.args if a.name == n) for n in ("target", "q_init"))
    FP, FQ = 2.0 ** ta.f, 2.0 ** qa.f
    # 1e-6 m, or the guarantee's scale for a large arm (whose positions are coarser)
    tol = max(round(1e-6 * FP), math.ceil(2 * E * FP))
    tol_m = tol / FP
    lo, hi = np.array(qa.lo_int), np.array(qa.hi_int)
    rng = np.random.default_rng(13)
    nq = qa.size
    qs = cases.joint_samples(ks.model, n, seed=13)
    worst, dmax, n_ok, ok = 0.0, 0.0, 0, True
    fn = getattr(flib.lib, flib.fs.prefix + "ik_newton")
    for q in qs:
        p = to_int(ref(q)[0], ta.f)
        q0 = np.clip(to_int(q + np.radians(2.0) * rng.choice([-1.0, 1.0], size=nq), qa.f),
                     lo, hi)
        qo, it = flib.ffi.new(f"int32_t[{nq}]"), flib.ffi.new("int *")
        st = fn(flib.ffi.new("int32_t[3]", [int(v) for v in p]),
                flib.ffi.new(f"int32_t[{nq}]", [int(v) for v in q0]), tol,
                ks.model.newton.max_iterations, qo, it)
        if st != 0:
            continue  # only a success carries the guarantee
        n_ok += 1
        qd = np.array(list(qo), float) / FQ
        pd, e_ref = ref(qd)
        d = float(np.linalg.norm(pd - p / FP))
        slack = tol_m + E + e_ref
        worst, dmax = max(worst, d / slack), max(dmax, d)
        ok = ok and d <= slack
    return Row("fixed", fk.name, n_ok, dmax,
               f"on success |FK(q) - target| <= tol {tol_m:g} m + {E:.3e} m",
               ok and n_ok > n // 2, worst)


def run_fixed_check(ks: KernelSet, src: Path, print_row) -> int:
    """Print the fixed variant's rows; the number of failures."""
    rows, skipped = check_fixed(ks, src)
    for r in rows:
        print_row(r)
    for name, why in skipped:
        print(f"fixed   {name:18} not in this variant: {why}")
    return sum(not r.ok for r in rows)
