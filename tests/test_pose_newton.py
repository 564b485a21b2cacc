"""ik_pose_newton (kr6gen.ik.pose_newton) against Pinocchio, for the UR5 (6 joints,
the square step) and the Panda (7, the minimum-norm step), f64 and f32; and its
statuses: E_INPUT, an unreachable pose, a rotation error of exactly pi, singular
starts and targets.

The oracle is Pinocchio's forward kinematics of the arm built from the URDF by
its own parser (tests/arms.py): the pose of the returned q must be the target
within the stopping rule's tolerances plus the rounding that separates the
kernel's view of the errors from Pinocchio's (see `allowed`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from arms import arm  # noqa: E402
from reference.chain_compare import pin_q  # noqa: E402

from kr6gen.codegen.variants import VARIANTS  # noqa: E402
from kr6gen.ik.pose_newton import (KERNEL, length_scale, pose_newton_kernels,  # noqa: E402
                                   pose_tolerances, rotation_error)
from kr6gen.ik.pose_newton_check import solve, weighted_sigma_min  # noqa: E402
from kr6gen.kernels import STATUS  # noqa: E402
from kr6gen.verify.bounds import evaluate_block  # noqa: E402

CODE = {name: value for name, value, _ in STATUS}
OK, LIMITS, NOT_CONVERGED, E_INPUT = (CODE[s] for s in ("OK", "LIMITS", "E_NOT_CONVERGED",
                                                        "E_INPUT"))
U64 = 2.0 ** -53


class Oracle:
    def __init__(self, a):
        self.a = a
        self.pm, self.fid = a.pin
        self.pd = self.pm.createData()

    def pose(self, q):
        pin.framesForwardKinematics(self.pm, self.pd, pin_q(self.pm, q))
        M = self.pd.oMf[self.fid]
        return M.rotation.copy(), M.translation.copy()

    def target(self, q) -> np.ndarray:
        R, p = self.pose(q)
        return np.hstack([R, p[:, None]]).ravel()

    def sigma(self, q) -> float:
        """sigma_min of the weighted Jacobian [J_v; L J_w] (base-frame axes)."""
        J = pin.computeFrameJacobian(self.pm, self.pd, pin_q(self.pm, q), self.fid,
                                     pin.LOCAL_WORLD_ALIGNED)
        cols = [self.pm.joints[i].idx_v for i in range(1, self.pm.njoints)]
        return weighted_sigma_min(J[:, cols], length_scale(self.a.model))


def allowed(a, v, q, target):
    """(position [m], rotation [rad]) the solution q may miss the target by, seen by
    Pinocchio: the recommended tolerances, the fk_pose block's running bounds at q
    in the variant (B_p the 2-norm over p, B_R the largest over R; theta moves by at
    most 3 B_R + 4 u, kr6gen.ik.pose_newton.rotation_floor), the target's rounding
    to float (u |p|, 3 sqrt(3) u on theta) and Pinocchio's own rounding: n
    compositions of 4 x 4 placements, each entry a 3-term dot product of entries
    at most 1 (R) or the arm size (p) with the joint's sin/cos, 6 u relative per
    composition: 6 n u (R entries, 3x that on theta) and 6 n u L (p)."""
    m = a.model
    fk = next(k for k in a.ks.kernels if k.name == "fk_pose")
    tol_p, tol_r = pose_tolerances(m, v, fk)
    dt = np.float64 if v.name == "f64" else v.np_dtype
    b = evaluate_block(fk.block, v, {f"q[{i}]": np.asarray([q[i]], dt) for i in range(m.n)},
                       dtype=dt)
    e = np.array([float(np.max(b[f"T[{i}]"][1])) for i in range(12)])
    Bp, BR = math.sqrt(float(np.sum(e[[3, 7, 11]] ** 2))), float(np.max(np.delete(e, [3, 7, 11])))
    L = length_scale(m)
    e_t = 0.0 if v.name == "f64" else v.u * float(np.linalg.norm(target[[3, 7, 11]]))
    e_u = 0.0 if v.name == "f64" else v.u
    pin_p, pin_r = 6 * m.n * U64 * L, 3 * 6 * m.n * U64
    return (1.01 * (tol_p + Bp + e_t + pin_p),
            1.01 * (tol_r + 3 * BR + 4 * v.u + 3 * math.sqrt(3) * e_u + pin_r + 8 * U64))


def misses(o, q, target):
    R, p = o.pose(q)
    Tt = np.asarray(target).reshape(3, 4)
    return float(np.linalg.norm(p - Tt[:, 3])), rotation_error(R, Tt[:, :3])


@pytest.mark.parametrize("variant", ["f64", "f32"])
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_warm_starts_against_pinocchio(name, variant):
    """100 random configurations inside the limits, started 2 deg off (random sign per
    joint): every solve converges (OK or LIMITS) within the bounds, except where the
    weighted Jacobian's sigma_min is below 2 sigma_d (damped by design, slow: there
    E_NOT_CONVERGED is allowed, with a finite best iterate); the iteration counts
    stay within the cap."""
    a = arm(name)
    m, v, ck = a.model, VARIANTS[variant], a.c(variant)
    o = Oracle(a)
    fk = next(k for k in a.ks.kernels if k.name == "fk_pose")
    tol_p, tol_r = pose_tolerances(m, v, fk)
    rng = np.random.default_rng(11)
    qs = rng.uniform(m.lower, m.upper, (100, m.n))
    regular, its = 0, []
    for qt in qs:
        target = o.target(qt)
        q0 = qt + math.radians(2.0) * rng.choice([-1.0, 1.0], m.n)
        st, q, it = solve(ck, target, q0, tol_p, tol_r, m.newton.max_iterations)
        assert np.all(np.isfinite(q)) and 0 <= it <= m.newton.max_iterations
        near_singular = o.sigma(qt) < 2.0 * m.newton.sigma_damping
        if near_singular and st == NOT_CONVERGED:
            continue
        regular += not near_singular
        assert st in (OK, LIMITS), (qt, st)
        dp, dr = misses(o, q, target)
        ap, ar = allowed(a, v, q, target)
        assert dp <= ap and dr <= ar, (qt, dp, ap, dr, ar)
        its.append(it)
    assert regular >= 50  # the samples exercise the regular step, not only the damped one
    # quadratic convergence from 2 deg: a handful of steps on average (UR5 3.6, Panda 3.4)
    assert np.mean(its) <= 6


def _pose_cases(name):
    a = arm(name)
    o = Oracle(a)
    m = a.model
    q = 0.5 * (np.asarray(m.lower) + np.asarray(m.upper)) + 0.3
    return a, o, m, q


def _kernel_misses(ck, q, target):
    """(|f_p|, theta) recomputed in double from the kernel's own fk_pose at q."""
    T = ck.ffi.new(f"{ck.v.ctype}[12]")
    ck.fn("fk_pose")(ck.arr(q), T)
    P = np.array(list(T)).reshape(3, 4)
    Tt = np.asarray(target, dtype=float).reshape(3, 4)
    return float(np.linalg.norm(P[:, 3] - Tt[:, 3])), rotation_error(P[:, :3], Tt[:, :3])


@pytest.mark.arm("ur5")
@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_success_meets_both_tolerances(variant):
    """OK or LIMITS means the returned q meets tol_p and tol_r, also for loose
    and unbalanced pairs, where an iterate can pass the test with a larger
    |f_p|^2 + L^2 theta^2 than an earlier one that failed it (before, the
    kernel returned that earlier one: 0.015 m against tol_p = 0.01). The test
    recomputes |f_p| and theta in double from the kernel's own fk_pose; the
    kernel computed them in its variant from the same numbers, which 16 units
    of the variant's roundoff (of |p| + 1 m, and in rad) cover."""
    a = arm("ur5")
    ck = a.c(variant)
    m = a.model
    u = VARIANTS[variant].u
    T = ck.ffi.new(f"{ck.v.ctype}[12]")
    qt = np.array([-0.45256517463170365, 5.223471106666844, -2.9938141452101226,
                   -5.696837614739605, -3.2502436141594258, 4.943084573477554])
    q0 = np.array([-0.46581920452172937, 5.039175393985158, -3.2039166176701817,
                   -5.223059237437656, -3.7274712745907554, 4.8556772164234845])
    cases = [(qt, q0, 1e-2, 0.3)]
    rng = np.random.default_rng(21)
    lo, hi = np.asarray(m.lower), np.asarray(m.upper)
    for i in range(600):
        q = rng.uniform(lo, hi)
        tp, tr = ((1e-2, 0.3), (5e-2, 4.0), (1e-3, 0.05))[i % 3]
        cases.append((q, q + rng.normal(0, 0.3, m.n), tp, tr))
    met = 0
    for q, qi, tp, tr in cases:
        ck.fn("fk_pose")(ck.arr(q), T)
        target = np.array(list(T))
        st, out, it = solve(ck, target, qi, tp, tr, 30)
        if st in (OK, LIMITS):
            met += 1
            dp, dr = _kernel_misses(ck, out, target)
            slack = 16 * u * (float(np.linalg.norm(target[[3, 7, 11]])) + 1.0)
            assert dp <= tp + slack and dr <= tr + 16 * u, (q, qi, tp, tr, dp, dr)
    assert met > 500


@pytest.mark.arm("ur5")  # the session's UR5 (tests/arms.py), in its group
@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_input_errors(variant):
    """E_INPUT: q = q_init (0 when q_init is not finite), *iterations = 0."""
    a, o, m, q = _pose_cases("ur5")
    ck = a.c(variant)
    T = o.target(q)
    q0 = q + 0.1
    cases = []
    for i in (0, 5, 7):  # R, R and p entries
        for bad in (math.nan, math.inf):
            t = T.copy()
            t[i] = bad
            cases.append((t, q0, 1e-6, 1e-6, 10))
    cases += [(T, q0, math.nan, 1e-6, 10), (T, q0, 1e-6, math.inf, 10), (T, q0, -1e-6, 1e-6, 10),
              (T, q0, 1e-6, -1e-6, 10), (T, q0, 1e-6, 1e-6, -1)]
    # not a rotation: scaled by 1.01, a column-major [R | p] read as row-major
    s = T.copy()
    s[[0, 1, 2, 4, 5, 6, 8, 9, 10]] *= 1.01
    cm = np.asarray(T).reshape(3, 4).T.ravel()
    cases += [(s, q0, 1e-6, 1e-6, 10), (cm, q0, 1e-6, 1e-6, 10)]
    # a reflection: R R^T = I exactly, det R = -1 (no rotation reaches it)
    refl = np.asarray(T, dtype=float).reshape(3, 4).copy()
    refl[:, :3] = -refl[:, :3]
    cases += [(refl.ravel(), q0, 1e-6, 1e-6, 10), (refl.ravel(), q, 1e-6, 3.2, 10)]
    for t, qi, tp, tr, mi in cases:
        st, out, it = solve(ck, t, qi, tp, tr, mi)
        assert st == E_INPUT and it == 0 and np.array_equal(out, np.asarray(qi, v_dtype(ck)))
    st, out, it = solve(ck, T, np.full(m.n, math.nan), 1e-6, 1e-6, 10)
    assert st == E_INPUT and it == 0 and np.all(out == 0.0)
    # a rotation rounded to 6 digits (|R R^T - I| ~ 1e-6) is served, not refused
    r6 = np.round(np.asarray(T), 6)
    st, _, _ = solve(ck, r6, q + math.radians(1.0), 1e-5, 1e-5, m.newton.max_iterations)
    assert st in (OK, LIMITS)


def v_dtype(ck):
    return np.float64 if ck.v.name == "f64" else np.float32


@pytest.mark.arm("ur5")  # the session's UR5 (tests/arms.py), in its group
@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_unreachable_pose(variant):
    """A target 3 arm sizes away: E_NOT_CONVERGED after max_iter steps, the best
    iterate (never worse than the start in the weighted residual) finite."""
    a, o, m, q = _pose_cases("ur5")
    ck = a.c(variant)
    T = o.target(q)
    T[[3, 7, 11]] = 3.0 * length_scale(m) * np.array([0.6, 0.0, 0.8])
    L = length_scale(m)

    def merit(qq):
        dp, dr = misses(o, qq, T)
        return dp * dp + (L * dr) ** 2

    st, out, it = solve(ck, T, q, 1e-6, 1e-6, 30)
    assert st == NOT_CONVERGED and it == 30 and np.all(np.isfinite(out))
    # the best iterate: its residual no larger than the start's (up to the variant's
    # rounding of the merit, relative 64 u)
    assert merit(out) <= merit(q) * (1 + 64 * ck.v.u)


@pytest.mark.arm("ur5")  # the session's UR5 (tests/arms.py), in its group
@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_rotation_by_pi(variant):
    """The target turned by exactly pi about the last joint's axis: the rotation
    vector keeps its size at theta = pi (the skew part alone would be 0 there and
    stall), so the iteration turns joint 6 by pi in capped steps and converges."""
    a, o, m, q = _pose_cases("ur5")
    ck, v = a.c(variant), VARIANTS[variant]
    qt = q.copy()
    qt[5] = q[5] + math.pi
    T = o.target(qt)
    R0, _ = o.pose(q)
    assert rotation_error(R0, T.reshape(3, 4)[:, :3]) > math.pi - 1e-6
    fk = next(k for k in a.ks.kernels if k.name == "fk_pose")
    tol_p, tol_r = pose_tolerances(m, v, fk)
    st, out, it = solve(ck, T, q, tol_p, tol_r, 30)
    assert st in (OK, LIMITS)
    # 20 deg steps at most: at least 9 for the half turn
    assert it >= math.ceil(180.0 / math.degrees(m.newton.max_step))
    dp, dr = misses(o, out, T)
    ap, ar = allowed(a, v, out, T)
    assert dp <= ap and dr <= ar


@pytest.mark.arm("ur5")  # the session's UR5 (tests/arms.py), in its group
@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_singular_starts_and_targets(variant):
    """Starts and targets at the UR5's singularities (the wrist at q5 = 0, axes 4
    and 6 parallel; the arm stretched at q3 = 0): finite outputs, statuses OK,
    LIMITS or E_NOT_CONVERGED, and a success meets the bounds.  A reachable target
    from a singular start converges (the damping moves it off)."""
    a, o, m, q = _pose_cases("ur5")
    ck, v = a.c(variant), VARIANTS[variant]
    fk = next(k for k in a.ks.kernels if k.name == "fk_pose")
    tol_p, tol_r = pose_tolerances(m, v, fk)
    wrist = q.copy()
    wrist[4] = 0.0
    stretched = q.copy()
    stretched[2] = 0.0
    both = np.zeros(m.n)
    rng = np.random.default_rng(3)
    for qt, q0 in [(q, wrist), (q, stretched), (q, both), (wrist, wrist + math.radians(2.0)),
                   (stretched, stretched + math.radians(2.0) * rng.choice([-1.0, 1.0], m.n)),
                   (wrist, wrist)]:
        T = o.target(qt)
        st, out, it = solve(ck, T, q0, tol_p, tol_r, m.newton.max_iterations)
        assert np.all(np.isfinite(out)) and st in (OK, LIMITS, NOT_CONVERGED)
        if st != NOT_CONVERGED:
            dp, dr = misses(o, out, T)
            ap, ar = allowed(a, v, out, T)
            assert dp <= ap and dr <= ar
        if np.array_equal(qt, q):  # a regular target from a singular start
            assert st in (OK, LIMITS), (q0, st)


@pytest.mark.arm("ur5")  # the session's UR5 (tests/arms.py), in its group
def test_zero_iterations_and_null_count():
    """max_iter = 0: no step; OK when q_init already meets the rule (then q = q_init),
    else E_NOT_CONVERGED with q = q_init.  iterations may be NULL."""
    a, o, m, q = _pose_cases("ur5")
    ck = a.c("f64")
    T = o.target(q)
    st, out, it = solve(ck, T, q, 1e-6, 1e-6, 0)
    assert st == OK and it == 0 and np.array_equal(out, q)
    st, out, it = solve(ck, T, q + 0.01, 1e-6, 1e-6, 0)
    assert st == NOT_CONVERGED and it == 0 and np.array_equal(out, q + 0.01)
    qo = ck.ffi.new(f"double[{m.n}]")
    st = ck.fn(KERNEL)(ck.arr(T), ck.arr(q + 0.01), 1e-9, 1e-9, 30, qo, ck.ffi.NULL)
    assert st in (OK, LIMITS)


def test_fewer_than_six_joints_get_no_pose_newton():
    """Chains of 1 to 5 joints: no ik_pose_newton (pipeline.build_kernels asks only for
    n >= 6); the built-in KR 6's generation is unchanged (tests/test_generate's
    `kr6gen generate --check` holds it)."""
    class Chain:
        n = 5
    assert pose_newton_kernels(Chain, None, []) == []


@pytest.mark.arm("ur5")  # the session's UR5 (tests/arms.py), in its group
def test_fixed_point_notes_the_reason():
    """The fixed-point variant leaves ik_pose_newton out and says why."""
    a = arm("ur5")
    fixed = "\n".join(t for p, t in a.files.items() if p.startswith("fixed/"))
    assert "ik_pose_newton" in fixed and "no fixed-point format" in fixed
