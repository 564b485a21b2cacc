"""Fixed-point Newton IK, kr6x_ik_newton (issue 5, docs/PAPER.md section 3).

The claim under test is the header's guarantee: on a success |FK(q) - target| <= tol
+ E, E the Euclidean norm of kr6x_fk_position's proven bounds, FK(q) the exact real
value (mpmath, 40 digits, of the fk_position Block at the returned q). Convergence is
measured, not proven: from a warm start (2 deg off) every regular target (sigma_min(J)
>= 0.05 m/rad) reaches 1 um in at most 5 iterations; a target 1% outside the reach
gives E_NOT_CONVERGED with iterations == max_iter, q finite and in the joint limits,
the best iterate the stretched arm pointing at the target. Saturation (CLAMPED), the
iteration cap and a Cortex-M4F (QEMU) bit-exact replay are checked too.
"""

from __future__ import annotations

import math
import shutil
import os

import mpmath
import numpy as np
import pytest

from kr6gen.fixedpoint import fixed_bounds_table, fixed_files
from kr6gen.fixedpoint.verify import jacobian_f64, mp_eval
from kr6gen.symbolic.ik import fk_eq10
from kr6gen.verify import cases

from test_fixed import run_m4_golden  # noqa: E402  (tests/ is on sys.path)

F = 2.0 ** 29
SIGMA_REGULAR = 0.05


def fk_of(fs, name):
    return next(k for k in fs.kernels if k.name == name)


def newton(flib, target, q0, tol, max_iter):
    ffi = flib.ffi
    q = ffi.new("int32_t[3]")
    it = ffi.new("int *")
    st = flib.lib.kr6x_ik_newton(ffi.new("int32_t[3]", [int(v) for v in target]),
                                 ffi.new("int32_t[3]", [int(v) for v in q0]), int(tol),
                                 int(max_iter), q, it)
    return st, np.array(list(q), np.int64), it[0]


def fk_fixed(flib, q):
    p = flib.ffi.new("int32_t[3]")
    flib.lib.kr6x_fk_position(flib.ffi.new("int32_t[3]", [int(v) for v in q]), p)
    return np.array(list(p), np.int64)


def fk_exact(ks, q_int) -> list:
    """Exact FK (the fk_position Block, mpmath 40 digits) at q_int 2^-29."""
    mpmath.mp.dps = 40
    k = next(k for k in ks.kernels if k.name == "fk_position")
    env = {f"q[{j}]": mpmath.ldexp(int(q_int[j]), -29) for j in range(3)}
    v = mp_eval(k.block, env)
    return [v[t] for t, _ in k.block.outputs]


def dist(ks, q_int, t_int) -> float:
    p = fk_exact(ks, q_int)
    return float(mpmath.sqrt(sum((p[j] - mpmath.ldexp(int(t_int[j]), -29)) ** 2
                                 for j in range(3))))


def q_box(fs):
    qa = next(a for a in fk_of(fs, "ik_newton").args if a.name == "q_init")
    return np.array(qa.lo_int), np.array(qa.hi_int)


def warm_cases(ks, fs, n, seed):
    rng = np.random.default_rng(seed)
    qs = cases.joint_samples(ks.model, n, seed=seed + 1)
    lo, hi = q_box(fs)
    q = np.clip(np.round(qs * F), lo, hi)
    q0 = np.clip(q + np.round(math.radians(2.0) * F) * rng.choice([-1, 1], size=q.shape), lo, hi)
    p = np.round(fk_eq10(ks.geometry, ks.geometry.q_to_t(q / F)) * F)
    smin = np.linalg.svd(jacobian_f64(ks.geometry, q / F), compute_uv=False)[:, -1]
    return p.astype(np.int64), q0.astype(np.int64), smin


# -- the header and the guarantee's constant -------------------------------------------

def test_header_declares_newton_with_its_guarantee(src, fs, ks):
    h = (src / "kr6.h").read_text()
    assert "not in this variant: ik_newton" not in h
    fk = fk_of(fs, "ik_newton")
    E = fk.extra["guarantee"]
    eb = next(a for a in fk_of(fs, "fk_position").args if a.out).bounds
    assert E == pytest.approx(math.sqrt(sum(b * b for b in eb)), rel=1e-9) and 0 < E < 1e-7
    block = h[h.index("/* kr6x_ik_newton: "):]
    block = block[:block.index("*/")]
    assert f"|FK(q) - target| <= tol + {E:.3e} m" in block
    assert "returns KR6X_OK, KR6X_CLAMPED, KR6X_E_NOT_CONVERGED" in block
    assert "int kr6x_ik_newton(const int32_t target[3], const int32_t q_init[3], int32_t tol, " \
           "int max_iter, int32_t q[3], int *iterations);" in h
    rows = [r for r in fixed_bounds_table(ks) if r[0] == "ik_newton"]
    assert rows == [("ik_newton", "|FK(q) - target| - tol", "Q2.29", E)]


# -- convergence -----------------------------------------------------------------------

def test_warm_start_regular_targets_converge_to_1um(ks, fs, flib):
    P, Q0, smin = warm_cases(ks, fs, 1500, 77)
    tol = round(1e-6 * F)
    its, n_reg = [], 0
    for p, q0, s in zip(P, Q0, smin):
        st, q, it = newton(flib, p, q0, tol, 30)
        if s < SIGMA_REGULAR:
            assert st in (0, -3)
            continue
        n_reg += 1
        assert st == 0, (p, q0, st, it)
        assert 1 <= it <= 5, (p, q0, it)
        r = fk_fixed(flib, q) - p
        assert int(r @ r) <= tol * tol  # the stopping rule, re-checked
        its.append(it)
    assert n_reg > 1200
    h = np.bincount(its)
    assert np.median(its) <= 3
    print(f"fixed Newton to 1 um from 2 deg ({n_reg} regular targets): iterations "
          f"histogram {h.tolist()}")


@pytest.mark.parametrize("tol_m", [0.0, 2e-8, 1e-6])
def test_guarantee_on_success(ks, fs, flib, tol_m):
    """|FK(q) - target| <= tol + E (exact FK in mpmath) at every success, from warm and
    from cold starts (HOME-like and random q_init), regular and singular targets."""
    E = fk_of(fs, "ik_newton").extra["guarantee"]
    rng = np.random.default_rng(5)
    P, Q0, _ = warm_cases(ks, fs, 120, 91)
    lo, hi = q_box(fs)
    cold = rng.integers(lo, hi + 1, size=(60, 3))
    starts = np.vstack([Q0, cold])
    targets = np.vstack([P, P[:60]])
    tol = round(tol_m * F)
    worst, n_ok = 0.0, 0
    for p, q0 in zip(targets, starts):
        st, q, it = newton(flib, p, q0, tol, 30)
        assert st in (0, -3) and 0 <= it <= 30
        assert np.all((q >= lo) & (q <= hi))
        if st == -3:
            assert it == 30
            continue
        n_ok += 1
        d = dist(ks, q, p)
        assert d <= tol / F + E, (p, q0, d)
        worst = max(worst, d - tol / F)
    assert n_ok > 50  # observed: 97 at tol 0 (exact zero residual), ~170 above
    print(f"tol {tol_m:g} m: {n_ok} successes, max |FK - target| - tol = {worst:.3e} m "
          f"(guarantee {E:.3e})")


def test_one_percent_outside_reach_reports_non_convergence(ks, fs, flib):
    geo = ks.geometry
    lo, hi = q_box(fs)
    for t0, elev in [(0.3, 0.2), (-2.0, 1.0), (1.0, -0.4)]:
        R = 1.01 * geo.reach
        X, Z = R * math.cos(elev), R * math.sin(elev)
        p = np.round(np.array([(X + geo.L2) * math.cos(t0), (X + geo.L2) * math.sin(t0),
                               Z + geo.L1]) * F)
        q0 = np.round(np.array(geo.t_to_q([t0 + 0.05, elev + 0.05, -0.3])) * F)
        st, q, it = newton(flib, p, q0, 1, 30)
        assert st == -3 and it == 30  # E_NOT_CONVERGED, alone: p inside its box
        assert np.all((q >= lo) & (q <= hi))
        gap = float(np.linalg.norm(fk_eq10(geo, geo.q_to_t(q / F)) - p / F))
        # the nearest reachable point is 0.01 R away; the damped iteration stops near it
        assert abs(gap - 0.01 * geo.reach) < 1e-4, gap
        assert np.abs(q - q0).max() / F < math.pi


def test_singular_and_boundary_targets_never_garbage(ks, fs, flib):
    geo = ks.geometry
    lo, hi = q_box(fs)
    sing = np.clip(np.round(cases.singular_configs(ks.model, geo) * F), lo, hi).astype(np.int64)
    rng = np.random.default_rng(8)
    n_ok = 0
    for qs in sing:
        p = np.round(fk_eq10(geo, geo.q_to_t(qs / F)) * F)
        q0 = np.clip(qs + rng.integers(-2 ** 24, 2 ** 24, size=3), lo, hi)
        st, q, it = newton(flib, p, q0, round(1e-6 * F), 30)
        assert st in (0, -3) and np.all((q >= lo) & (q <= hi))
        assert it == 30 if st == -3 else it <= 30
        n_ok += st == 0
    print(f"singular configurations: {n_ok}/{len(sing)} reach 1 um in 30 iterations")


# -- statuses, saturation, the iteration cap -----------------------------------------

def test_saturation_and_cap(ks, fs, flib):
    P, Q0, smin = warm_cases(ks, fs, 40, 3)
    lo, hi = q_box(fs)
    ta = next(a for a in fk_of(fs, "ik_newton").args if a.name == "target")
    tlo, thi = np.array(ta.lo_int), np.array(ta.hi_int)
    tol = round(1e-6 * F)
    for p, q0, s in zip(P, Q0, smin):
        ref = newton(flib, p, q0, tol, 30)
        # exact start, huge tol: no step
        st, q, it = newton(flib, p, q0, 2 ** 31 - 1, 30)
        assert (st, it) == (0, 0) and (q == q0).all()
        # max_iter = 0 at a 2 deg offset: not converged, best = start
        st, q, it = newton(flib, p, q0, tol, 0)
        assert (st, it) == (-3, 0) and (q == q0).all()
        # negative max_iter saturates to 0: E_NOT_CONVERGED alone
        st, q, it = newton(flib, p, q0, tol, -5)
        assert (st, it) == (-3, 0) and (q == q0).all()
        # negative tol saturates to 0 (CLAMPED on success)
        st, q, it = newton(flib, p, q0, -7, 30)
        st0, q_0, it0 = newton(flib, p, q0, 0, 30)
        assert (st == (st0 | 16) if st0 == 0 else st == -3) and (q == q_0).all() and it == it0
        # q_init outside the limits: saturated, CLAMPED, the same result as from the limit
        far = q0.copy()
        far[1] = 2 ** 31 - 1
        st, q, it = newton(flib, p, far, tol, 30)
        st2, q2, it2 = newton(flib, p, np.minimum(far, hi), tol, 30)
        assert (q == q2).all() and it == it2
        assert st == (16 if st2 == 0 else -3)
        if s >= SIGMA_REGULAR:
            assert ref[0] == 0
    # target outside the box: saturated, CLAMPED, the results at the saturated target
    p = np.array([2 ** 31 - 1, -2 ** 31, 2 ** 31 - 1])
    st, q, it = newton(flib, p, Q0[0], tol, 30)
    st2, q2, it2 = newton(flib, np.clip(p, tlo, thi), Q0[0], tol, 30)
    assert (q == q2).all() and it == it2 and st == (st2 | 16 if st2 == 0 else -3)
    assert np.all((q >= lo) & (q <= hi))


# -- Cortex-M4F ---------------------------------------------------------------------------

def test_emulated_cortex_m4f_newton_bit_exact(ks, fs, flib, src, tmp_path):
    cc, qemu = shutil.which("arm-none-eabi-gcc"), shutil.which("qemu-system-arm")
    if cc is None or qemu is None:
        if os.environ.get("CI") == "true":
            pytest.fail("arm-none-eabi-gcc or qemu-system-arm missing on CI")
        pytest.skip("arm-none-eabi-gcc or qemu-system-arm not installed")
    P, Q0, _ = warm_cases(ks, fs, 24, 13)
    rng = np.random.default_rng(14)
    P = np.vstack([P, rng.integers(-2 ** 31, 2 ** 31, size=(4, 3))])
    Q0 = np.vstack([Q0, rng.integers(-2 ** 31, 2 ** 31, size=(4, 3))])
    tols = [round(1e-6 * F)] * 24 + [-1, 0, 5, 2 ** 20]
    res = [newton(flib, p, q0, t, 30) for p, q0, t in zip(P, Q0, tols)]
    lits = lambda v: ", ".join(f"{int(x)}" if x > -2 ** 31 else "INT32_MIN"  # noqa: E731
                               for x in np.ravel(v))
    n = len(res)
    body = f"""static const int32_t nt_p[{P.size}] = {{{lits(P)}}};
static const int32_t nt_q0[{Q0.size}] = {{{lits(Q0)}}};
static const int32_t nt_tol[{n}] = {{{lits(tols)}}};
static const int32_t nt_q[{3 * n}] = {{{lits(np.concatenate([r[1] for r in res]))}}};
static const int nt_st[{n}] = {{{lits([r[0] for r in res])}}};
static const int nt_it[{n}] = {{{lits([r[2] for r in res])}}};
int main(void)
{{
    int i, j, it, bad = 0;
    int32_t out[3];
    for (i = 0; i < {n}; ++i) {{
        bad += kr6x_ik_newton(nt_p + 3 * i, nt_q0 + 3 * i, nt_tol[i], 30, out, &it) != nt_st[i];
        bad += it != nt_it[i];
        for (j = 0; j < 3; ++j) {{
            bad += out[j] != nt_q[3 * i + j];
        }}
    }}
    m4_puts(bad == 0 ? "kr6x newton golden: all equal\\n" : "kr6x newton golden: MISMATCH\\n");
    return bad != 0;
}}"""
    run_m4_golden(tmp_path, src, body + "\n", "kr6x newton golden", cc, qemu)


def test_narrowed_domain_keeps_one_angle_format_and_the_newton_ik(ks):
    """A domain narrowed to |q| < 1 rad would fit Q0.31, but the joint angles keep one
    format that holds a full turn (the closed-form IK returns any angle on LIMITS):
    Q2.29, the same in every kernel that takes or returns angles, and the Newton IK,
    whose loop follows the domain's formats, is generated."""
    from kr6gen.fixedpoint import FixedDomain, build_fixed

    small = FixedDomain.from_model(ks.model).narrow(q=[(-0.5, 0.5), (-1.0, 0.0), (0.0, 1.0)])
    fsn = build_fixed(ks, small)
    assert "ik_newton" not in dict(fsn.skipped)
    angles = {(k.name, a.name): a.f for k in fsn.kernels for a in k.args
              if a.name in ("q", "q_prev", "q_init") and (a.name != "q" or not a.out
                                                           or k.name in ("ik", "ik_newton"))}
    assert set(angles.values()) == {29} and fsn.sincos.fa == 29, angles
    h = fixed_files(ks, small)["fixed/kr6.h"]
    assert "int kr6x_ik_newton(" in h and "#define KR6X_Q_FRAC (29)" in h


def test_iterations_may_be_null(ks, fs, flib, src):
    """kr6x_ik_newton with iterations = NULL (a caller that does not want the count):
    the header allows it, and the status and q are those of a call with a counter,
    on converging, non-converging and saturated calls (it crashed before)."""
    assert "iterations may be NULL" in (src / "kr6.h").read_text()
    P, Q0, _ = warm_cases(ks, fs, 6, 5)
    fn = getattr(flib.lib, "kr6x_ik_newton")
    tol = round(1e-6 * F)
    seen = set()
    for p, q0 in zip(P, Q0):
        for t, n in ((tol, 30), (tol, 1), (-5, 30)):  # 1 step: E_NOT_CONVERGED; tol < 0
            st, q, it = newton(flib, p, q0, t, n)
            out = flib.ffi.new("int32_t[3]")
            st_null = fn(flib.ffi.new("int32_t[3]", [int(v) for v in p]),
                         flib.ffi.new("int32_t[3]", [int(v) for v in q0]), t, n, out,
                         flib.ffi.NULL)
            assert st_null == st and list(out) == [int(v) for v in q], (p, q0, t, n)
            seen.add(st)
    assert len(seen) >= 2, seen  # a success and E_NOT_CONVERGED at least
