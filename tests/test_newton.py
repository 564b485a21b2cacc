"""Newton IK (eq. 7) with damping: convergence, iteration counts, failure modes."""

from __future__ import annotations

import math

import numpy as np

from kr6gen.symbolic.ik import fk_eq10
from kr6gen.verify import cases

SIGMA_REGULAR = 0.05  # m/rad: "regular" = smallest singular value of J at least this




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
        assert st == 0 and np.all(np.isfinite(qc))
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
        assert st == 0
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
        assert st == -3 and it == 30
        assert np.all(np.isfinite(q))
        gap = np.linalg.norm(fk_eq10(geo, geo.q_to_t(q)) - p)
        # the closest reachable point is 0.01 R away; damping stops within 0.1 mm of it
        assert abs(gap - 0.01 * geo.reach) < 1e-4
        assert np.abs(q - q0).max() < math.pi


def test_non_finite_input(c64):
    q0 = np.array([0.1, 0.2, 0.3])
    st, q, it = c64.ik_newton(np.array([math.nan, 0.0, 1.0]), q0, 1e-9, 30)
    assert st == -5 and it == 0 and np.array_equal(q, q0)


def test_float32_newton_to_1_micrometre(model, geo, c32):
    rng = np.random.default_rng(81)
    for q in cases.joint_samples(model, 500, seed=82):
        p = fk_eq10(geo, geo.q_to_t(q))
        q0 = q + math.radians(2.0) * rng.choice([-1.0, 1.0], size=3)
        st, qc, it = c32.ik_newton(np.float32(p), q0, 1e-6, 30)
        assert st == 0
        # the kernel saw |f| <= 1 um in float32; in exact arithmetic FK differs by at
        # most the f32 FK rounding bound (8.6e-7 m, stated in the header) and the target's rounding
        assert np.linalg.norm(fk_eq10(geo, geo.q_to_t(qc)) - p) < 1e-6 + 8.6e-7 + 2e-7


def test_non_finite_start_writes_zeros(c64):
    st, q, it = c64.ik_newton(np.array([0.5, 0.0, 1.0]), np.array([0.1, math.inf, 0.3]), 1e-9, 30)
    assert st == -5 and it == 0 and np.array_equal(q, np.zeros(3))


def test_negative_tol_or_max_iter_is_an_input_error(c64):
    q0 = np.array([0.1, 0.2, 0.3])
    for tol, max_iter in ((-1.0, 30), (-1e-3, 30), (1e-9, -1)):
        st, q, it = c64.ik_newton(np.array([0.9, 0.2, 1.1]), q0, tol, max_iter)
        assert st == -5 and it == 0 and np.array_equal(q, q0)
