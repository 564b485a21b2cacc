"""Newton IK (eq. 7) with damping: convergence, iteration counts, failure modes."""

from __future__ import annotations

import math
import re

import numpy as np

from kr6gen.reporting.cvariant import status_names
from kr6gen.symbolic.ik import fk_eq10
from kr6gen.verify import cases
from kr6gen.verify.ik_error import fk_eq10_error

from conftest import GENERATED

SIGMA_REGULAR = 0.05  # m/rad: "regular" = smallest singular value of J at least this


def header(variant: str) -> str:
    """generated/<variant>/kr6.h: the header of the kernels c64 and c32 are built from."""
    return (GENERATED / variant / "kr6.h").read_text()


def status(variant: str, name: str) -> int:
    """A status code's value, as the variant's header #defines KR6_<name>."""
    values = {n: v for v, n in status_names(header(variant), "kr6_").items()}
    return values[name]


def stated_accuracy(variant: str, kernel: str, out: str) -> float:
    """The bound |out[i] - exact| <= b the header states for kr6_<kernel> (its
    'accuracy:' line in the kernel's own comment, parsed as tests/test_accuracy.py
    parses it)."""
    h = header(variant)
    start = h.index(f"/* kr6_{kernel}:")
    block = h[start:h.index("*/", start)]
    m = re.search(rf"accuracy: \|{out}\[i\] - exact\| <= ([0-9.e+-]+)", block)
    assert m, (variant, kernel)
    return float(m.group(1))


def test_warm_start_converges_in_5_iterations(model, ks, geo, c64):
    rng = np.random.default_rng(77)
    jk = next(k for k in ks.kernels if k.name == "jacobian")
    qs = cases.joint_samples(model, 3000, seed=78)
    J = c64.expr(jk, [qs]).reshape(-1, 3, 3)
    smin = np.linalg.svd(J, compute_uv=False)[:, -1]
    its, n_regular = [], 0
    for q, s in zip(qs, smin):
        p = fk_eq10(geo, geo.q_to_t(q))
        q0 = q + math.radians(2.0) * rng.choice([-1.0, 1.0], size=3)
        st, qc, it = c64.ik_newton(p, q0, 1e-6, 30)
        assert st == status("f64", "OK") and np.all(np.isfinite(qc))
        assert np.linalg.norm(fk_eq10(geo, geo.q_to_t(qc)) - p) < 1e-6 + 1e-12
        if s >= SIGMA_REGULAR:
            n_regular += 1
            assert it <= 5, (q, it)
        its.append(it)
    assert n_regular > 2500
    print(f"Newton to 1 um from 2 deg: iterations histogram {np.bincount(its).tolist()}")


def test_converges_to_1nm(model, geo, c64):
    rng = np.random.default_rng(79)
    its = []
    for q in cases.joint_samples(model, 1000, seed=80):
        p = fk_eq10(geo, geo.q_to_t(q))
        q0 = q + math.radians(2.0) * rng.choice([-1.0, 1.0], size=3)
        st, qc, it = c64.ik_newton(p, q0, 1e-9, 30)
        assert st == status("f64", "OK")
        assert np.linalg.norm(fk_eq10(geo, geo.q_to_t(qc)) - p) <= 1e-9
        its.append(it)
    print(f"Newton to 1 nm: iterations median {np.median(its)}, max {max(its)}")


def test_one_percent_outside_reach_reports_non_convergence(geo, c64):
    """No NaN, no wild jump: the best iterate is the stretched arm pointing at the
    target, 1% of the reach away from it."""
    for t0, elev in [(0.3, 0.2), (-2.0, 1.0), (1.0, -0.4)]:
        R = 1.01 * geo.reach
        X, Z = R * math.cos(elev), R * math.sin(elev)
        p = np.array([(X + geo.L2) * math.cos(t0), (X + geo.L2) * math.sin(t0), Z + geo.L1])
        q0 = geo.t_to_q([t0 + 0.05, elev + 0.05, -0.3])
        st, q, it = c64.ik_newton(p, q0, 1e-9, 30)
        assert st == status("f64", "E_NOT_CONVERGED") and it == 30
        assert np.all(np.isfinite(q))
        gap = np.linalg.norm(fk_eq10(geo, geo.q_to_t(q)) - p)
        # the closest reachable point is 0.01 R away; damping stops within 0.1 mm of it
        assert abs(gap - 0.01 * geo.reach) < 1e-4
        assert np.abs(q - q0).max() < math.pi


def test_non_finite_input(c64):
    q0 = np.array([0.1, 0.2, 0.3])
    st, q, it = c64.ik_newton(np.array([math.nan, 0.0, 1.0]), q0, 1e-9, 30)
    assert st == status("f64", "E_INPUT") and it == 0 and np.array_equal(q, q0)


def test_float32_newton_to_1_micrometre(model, geo, c32):
    """Converged, and |FK(q) - p| (exact FK, p the double target) within what the
    kernel's stopping rule leaves: its computed |f| <= tol, i.e. |p~(q) - p32| <=
    tol (1 + 4u) (f's subtractions, the squares' sum and tol * tol rounded in float,
    u = 2^-24); |FK(q) - p~(q)| <= sqrt(3) b, with b the per-component accuracy the
    f32 header states for kr6_fk_position (charged to the kernel's own FK
    evaluation, as kr6gen.verify.check and the golden vectors do); |p32 - p| the
    target's rounding to float (computed); and fk_eq10's own error in double
    (kr6gen.verify.ik_error). Times 1.01 for the rounding of this sum and of the
    double norms (relative 1e-16)."""
    b_fk = stated_accuracy("f32", "fk_position", "p")
    u = 2.0 ** -24
    tol = float(np.float32(1e-6))  # what the kernel receives (cffi rounds to float)
    rng = np.random.default_rng(81)
    worst = 0.0
    for q in cases.joint_samples(model, 500, seed=82):
        p = fk_eq10(geo, geo.q_to_t(q))
        p32 = np.float32(p)
        q0 = q + math.radians(2.0) * rng.choice([-1.0, 1.0], size=3)
        st, qc, it = c32.ik_newton(p32, q0, tol, 30)
        assert st == status("f32", "OK")
        t = geo.q_to_t(qc)
        allowed = 1.01 * (tol * (1 + 4 * u) + math.sqrt(3) * b_fk
                          + float(np.linalg.norm(p32.astype(float) - p)) + fk_eq10_error(geo, t))
        r = float(np.linalg.norm(fk_eq10(geo, t) - p))
        assert r <= allowed, (q, r, allowed)
        worst = max(worst, r / allowed)
    print(f"f32 Newton to 1 um: worst |FK(q) - p| / allowed {worst:.3g} "
          f"(stated fk_position bound {b_fk:.2g} m)")


def test_non_finite_start_writes_zeros(c64):
    st, q, it = c64.ik_newton(np.array([0.5, 0.0, 1.0]), np.array([0.1, math.inf, 0.3]), 1e-9, 30)
    assert st == status("f64", "E_INPUT") and it == 0 and np.array_equal(q, np.zeros(3))


def test_negative_tol_or_max_iter_is_an_input_error(c64):
    q0 = np.array([0.1, 0.2, 0.3])
    for tol, max_iter in ((-1.0, 30), (-1e-3, 30), (1e-9, -1)):
        st, q, it = c64.ik_newton(np.array([0.9, 0.2, 1.1]), q0, tol, max_iter)
        assert st == status("f64", "E_INPUT") and it == 0 and np.array_equal(q, q0)


def test_solution_moved_into_the_joint_limits_or_flagged(model, geo, c64, c32):
    """Newton's iteration is unconstrained. An angle it ends outside its joint
    limits is moved by 2 pi into them when a representative lies there (and the
    residual test holds on the moved angles); one without such a representative
    stays outside and is flagged LIMITS, a success (status > 0). Residuals
    against eq. (10) in double, whose own rounding fk_eq10_error bounds, at the
    target as the variant holds it."""
    lo = np.array([j.lower for j in model.joints])
    hi = np.array([j.upper for j in model.joints])
    q_in = np.array([-2.5067, 0.640822, 0.194594])  # q1 within its limits, near -pi
    q_out = np.array([0.3, 1.6946, 0.2])  # q2 past its upper limit; q2 - 2 pi past the lower
    assert np.all((q_in >= lo) & (q_in <= hi))
    assert q_out[1] > hi[1] and q_out[1] - 2 * math.pi < lo[1]

    def residual(p, qc):
        t = geo.q_to_t(qc)
        return float(np.linalg.norm(fk_eq10(geo, t) - p)) - fk_eq10_error(geo, t)

    for ck, variant, tol, dt in ((c64, "f64", 1e-9, np.float64), (c32, "f32", 1e-6, np.float32)):
        bound = math.sqrt(3) * stated_accuracy(variant, "fk_position", "p")
        # the start is the solution's 2 pi alias outside the limits: Newton stops there at once
        p = dt(fk_eq10(geo, geo.q_to_t(q_in))).astype(float)
        start = q_in + np.array([2 * math.pi, 0, 0])
        assert start[0] > hi[0]
        st, qc, _ = ck.ik_newton(p, start, tol, 30)
        assert st == status(variant, "OK"), (variant, st)
        assert np.all((qc >= lo) & (qc <= hi)), (variant, qc)
        assert abs(qc[0] - q_in[0]) < 1e-5, (variant, qc)
        assert residual(p, qc) <= tol + bound, variant
        # no representative of q2 within its limits: kept, flagged
        p = dt(fk_eq10(geo, geo.q_to_t(q_out))).astype(float)
        st, qc, _ = ck.ik_newton(p, q_out, tol, 30)
        assert st == status(variant, "LIMITS"), (variant, st)
        assert abs(qc[1] - q_out[1]) < 1e-5 and qc[1] > hi[1], (variant, qc)
        assert residual(p, qc) <= tol + bound, variant


def test_recommended_tol_follows_the_arm_however_its_lengths_are_written():
    """KR6_IK_NEWTON_TOL is at least 4 ulps of the arm's size in the variant (a
    float32 residual cannot be resolved below it), the size summed over the chain's
    translations whether named (Tx(L3)) or literal (Tx(40.0)): the same arm written
    both ways gets the same tolerance, and the KR 6 keeps the model file's."""
    from kr6gen.codegen.variants import VARIANTS
    from kr6gen.kernels import arm_size, newton_tol
    from kr6gen.model import builtin_model_path, load_model, parse_model

    text = builtin_model_path().read_text()
    named = text.replace("L3 = { value = 0.680,", "L3 = { value = 40.0,").replace(
        "L4 = { value = 0.6709135562797938,", "L4 = { value = 40.0,")
    literal = text.replace('"Tx(L3)"', '"Tx(40.0)"').replace('"Tx(L4)"', '"Tx(40.0)"')
    assert named != text and literal != text
    a, b = parse_model(named, "named.toml"), parse_model(literal, "literal.toml")
    assert arm_size(a) == arm_size(b) > 80.0
    f32 = VARIANTS["f32"]
    assert newton_tol(a, f32) == newton_tol(b, f32) == 4 * 2.0 ** -23 * 64  # ulp(80.9) = 2^6 2^-23
    kr6 = load_model()
    assert newton_tol(kr6, f32) == max(kr6.newton.tolerance, f32.pos_res) == 1e-6
    assert newton_tol(kr6, VARIANTS["f64"]) == kr6.newton.tolerance


def test_iterations_may_be_null(geo, c64, c32):
    """kr6_ik_newton with iterations = NULL (a caller that does not want the count)
    crashed; the header allows it now: the same status and q as with a counter, in
    both variants, on a converging, a non-converging and a refused call."""
    target = fk_eq10(geo, geo.q_to_t(np.array([0.4, -0.3, 1.1])))
    calls = [(target, [0.43, -0.33, 1.13], 1e-6, 30),  # converges
             (target * 3.0, [0.4, -0.3, 1.1], 1e-6, 30),  # beyond the reach
             (target, [0.4, -0.3, 1.1], -1.0, 30),  # tol < 0: E_INPUT
             ([math.nan, 0.0, 1.0], [0.4, -0.3, 1.1], 1e-6, 30)]  # E_INPUT
    for ck in (c64, c32):
        assert "iterations may be NULL" in header(ck.v.name)
        seen = set()
        for p, q0, tol, n in calls:
            st, q, it = ck.ik_newton(p, q0, tol, n)
            out = ck.ffi.new(f"{ck.v.ctype}[3]", [math.nan] * 3)
            st_null = ck.fn("ik_newton")(ck.arr(p), ck.arr(q0), tol, n, out, ck.ffi.NULL)
            assert st_null == st and np.array_equal(np.array(list(out)), q), (p, q0, tol)
            seen.add(st)
        assert seen == {status(ck.v.name, s) for s in ("OK", "E_NOT_CONVERGED", "E_INPUT")}
