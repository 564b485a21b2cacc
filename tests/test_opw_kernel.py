"""The closed-form six-axis IK's C kernels (templates/ik_opw.c.j2, rendered by
kr6gen/ik/opw.py, f64 and f32) through cffi: round trips on the six-axis KR 6
and random arms of the family, the edge poses with their statuses, the
nearest-solution kernel, the kernel's atan2, the reference in Python and in
mpmath, and py-opw-kinematics side by side.  The full counts (100,000
configurations per model and variant): python -m kr6gen.ik.opw_check."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kr6gen.codegen.variants import F32, F64
from kr6gen.ik import opw
from kr6gen.ik import opw_check as oc

S = opw.STATUS
TWO_PI = 2 * math.pi


@pytest.fixture(scope="module")
def kr6():
    ch, lo, hi, vm = oc.kr6_6axis()
    return {v.name: oc.Kernel(ch, lo, hi, vm, v) for v in (F64, F32)}


def _wrapped(a, b) -> float:
    d = np.asarray(a) - np.asarray(b)
    return float(np.max(np.abs(d - TWO_PI * np.round(d / TWO_PI))))


def test_round_trip_kr6_f64(kr6):
    """3,000 configurations uniform in the limits: the generating q is the
    solution with its label within 1e-9 rad wherever it is away from the
    singularities (opw_check's AWAY), every returned solution's FK within
    opw.fk_bound, no NaN anywhere."""
    r = oc.round_trip(kr6["f64"], 3000, seed=11)
    assert r["nan"] == 0 and r["label_missing"] == 0
    assert r["away"] >= 2900 and r["recovered"] == r["away"]
    assert r["solutions"] > 3000 and r["within_bound"] == r["solutions"]


def test_round_trip_kr6_f32(kr6):
    """f32: every configuration inside the limits gets its labelled solution
    (status >= 0), every returned solution within its FK bound, no NaN."""
    r = oc.round_trip(kr6["f32"], 1500, seed=12)
    assert r["nan"] == 0 and r["label_missing"] == 0
    assert r["within_bound"] == r["solutions"]


@pytest.mark.parametrize("seed", [2, 3])
def test_round_trip_random_arms(seed):
    """Random arms of the family (random placement and tool frame), f64."""
    rng = np.random.default_rng(seed)
    ch, _ = oc.random_member(rng)
    lo, hi, vm = oc.random_limits(rng)
    K = oc.Kernel(ch, lo, hi, vm, F64)
    r = oc.round_trip(K, 600, seed=seed)
    assert r["nan"] == 0 and r["label_missing"] == 0
    assert r["recovered"] == r["away"] and r["away"] >= 550
    assert r["within_bound"] == r["solutions"]


def test_c_kernel_is_the_python_reference(kr6):
    """The C kernel and opw.OPWSolver agree: statuses exactly, angles within
    1e-12 rad modulo 2 pi (an angle half a turn from q_prev is a tie the two
    may break differently); and the mpmath reference at 50 digits is within
    1e-12 rad of the f64 kernel where the arm is well conditioned."""
    K = kr6["f64"]
    ref = opw.OPWSolver(K.params, K.lo, K.hi, K.vm, K.res)
    mp = opw.OPWSolver(K.params, K.lo, K.hi, K.vm, K.res, exact=True)
    rng = np.random.default_rng(5)
    for t in range(300):
        q = rng.uniform(K.lo, K.hi)
        T = K.fk(q)
        qp = q + rng.normal(0, 0.05, 6)
        n, qs, st = K.all(T[:3, :3], T[:3, 3], qp)
        sol = ref.solve(T[:3, :3].ravel(), T[:3, 3], qp)
        assert st == sol.status and n == sol.count
        for i in range(8):
            assert _wrapped(qs[i], sol.q[i]) <= 1e-12
        if t < 10 and min(opw.conditioning(K.params, q).values()) > 1e-2:
            m = mp.solve(T[:3, :3].ravel(), T[:3, 3], qp)
            assert m.status == st
            for i in range(8):
                if st[i] >= 0:
                    assert _wrapped(qs[i], [float(x) for x in m.q[i]]) <= 1e-12


def _pose(K, q):
    T = K.fk(q)
    return T[:3, :3].copy(), T[:3, 3].copy()


def _check_fk(K, q_sol, R, p, status, extra_pos=0.0):
    T2 = K.fk(q_sol)
    T1 = np.eye(4)
    T1[:3, :3], T1[:3, 3] = R, p
    dp, dr = oc.fk_errors(T1, T2)
    bp, br = opw.fk_bound(K.params, K.variant, status, K.res)
    assert dp <= bp + extra_pos and dr <= br, (dp, bp, dr, br)


@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_edge_wrist_singular_at_zero(kr6, variant):
    """t5 = 0 (q5 = 0 on the KR 6): every solution flagged WRIST_SINGULAR,
    q4 and q6 the split of q4 + q6 nearest q_prev within the limits (the
    smallest max(|dq4| / vmax4, |dq6| / vmax6) over the line, checked on a
    fine grid of it), and the FK within its bound."""
    K = kr6[variant]
    q = np.array([0.3, -0.5, 0.9, 1.1, 0.0, -0.4])
    R, p = _pose(K, q)
    qp = q + np.array([0.01, -0.01, 0.01, 0.3, 0.02, -0.2])
    n, qs, st = K.all(R, p, qp)
    lab = opw.label(K.params, q) & 3
    assert st[lab] & S["WRIST_SINGULAR"] and st[lab] >= 0
    assert np.all(np.isfinite(qs))
    for i in range(8):
        if st[i] >= 0:
            _check_fk(K, qs[i], R, p, st[i])
    # q4 + q6 is what the pose fixes (sigma4 = sigma6 = +1 and o4 = o6 = 0 on the KR 6)
    s46 = q[3] + q[5]
    assert _wrapped(qs[lab][3] + qs[lab][5], s46) <= (1e-12 if variant == "f64" else 1e-5)
    w4, w6 = 1 / K.vm[3], 1 / K.vm[5]
    cost = max(w4 * abs(qs[lab][3] - qp[3]), w6 * abs(qs[lab][5] - qp[5]))
    # every line q4 + q6 = s46 + 2 pi k that crosses the limits' box, on a grid of
    # q4: no grid point is nearer than the kernel's split, up to the rounding of
    # the kernel's cost (8 units of the variant's u of the angles it adds, times
    # the larger weight)
    kmin = math.ceil((K.lo[3] + K.lo[5] - s46) / TWO_PI)
    kmax = math.floor((K.hi[3] + K.hi[5] - s46) / TWO_PI)
    assert kmax - kmin >= 2
    u = 2.0 ** -53 if variant == "f64" else 2.0 ** -24
    slack = 8 * u * (abs(s46) + TWO_PI * max(abs(kmin), abs(kmax)) + np.abs(qp).max()) * max(w4, w6)
    for k in range(kmin, kmax + 1):
        for x in np.linspace(K.lo[3], K.hi[3], 4001):
            y = s46 + TWO_PI * k - x
            if K.lo[5] <= y <= K.hi[5]:
                assert max(w4 * abs(x - qp[3]), w6 * abs(y - qp[5])) >= cost - slack


def test_edge_wrist_singular_at_pi(kr6):
    """t5 = +-pi: q4 - q6 is what the pose fixes; both wrist labels get the
    split; on the KR 6 q5 = pi lies outside A5's +-130 deg (LIMITS)."""
    K = kr6["f64"]
    q = np.array([0.3, -0.5, 0.9, 1.1, math.pi, -0.4])
    R, p = _pose(K, q)
    n, qs, st = K.all(R, p, q)
    lab = opw.label(K.params, [q[0], q[1], q[2], 0, 0.5, 0]) & 3
    assert st[lab] & S["WRIST_SINGULAR"] and st[lab] & S["LIMITS"]
    assert _wrapped(qs[lab][3] - qs[lab][5], q[3] - q[5]) <= 1e-12
    _check_fk(K, qs[lab], R, p, st[lab])


def test_edge_shoulder_singular_keeps_q1(kr6):
    """The wrist centre on joint 1's axis (b = 0 on the KR 6): BASE_AXIS, q1 is
    q_prev's, the FK within its bound."""
    K = kr6["f64"]
    P = K.params
    t2 = -0.6  # OPW angle; solve a1 + c2 sin t2 + k sin(t23 + phi3) = 0 for t23
    phi3 = math.atan2(P.a2, P.c3)
    t23 = math.asin(-(P.a1 + P.c2 * math.sin(t2)) / P.k) - phi3
    th = [0.0, t2, t23 - t2, 0.4, 0.8, 0.2]
    q = [P.signs[j] * (th[j] - P.offsets[j]) for j in range(6)]
    R, p = _pose(K, q)
    qp = np.array(q) + np.array([0.7, 0.01, 0.01, 0.01, 0.01, 0.01])
    n, qs, st = K.all(R, p, qp)
    assert all(s & S["BASE_AXIS"] for s in st if s >= 0) and n > 0
    for i in range(8):
        if st[i] >= 0:
            assert _wrapped(qs[i][0], qp[0]) <= 1e-12 or _wrapped(qs[i][0], qp[0] + math.pi) <= 1e-12
            _check_fk(K, qs[i], R, p, st[i])


@pytest.mark.parametrize("beta, name", [(0.0, "stretched"), (math.pi, "folded")])
def test_edge_elbow_boundary(kr6, beta, name):
    """Stretched and folded elbow: BOUNDARY, both elbows the same posture, the
    FK within its bound; pushed 1e-12 m out of reach (below the position
    resolution) still BOUNDARY, and out by 4 times the position resolution
    E_UNREACHABLE on that side, q = q_prev."""
    K = kr6["f64"]
    P = K.params
    phi3 = math.atan2(P.a2, P.c3)
    th = [0.2, 0.3, beta - phi3, 0.4, 0.8, 0.2]
    q = [P.signs[j] * (th[j] - P.offsets[j]) for j in range(6)]
    R, p = _pose(K, q)
    n, qs, st = K.all(R, p, q)
    assert st[0] >= 0 and st[0] & S["BOUNDARY"] and st[1] & S["BOUNDARY"]
    _check_fk(K, qs[0], R, p, st[0])
    # the direction from joint 2's axis to the wrist centre, in the base frame
    W = p - P.c4 * R[:, 2]
    J2 = np.array([P.a1 * math.cos(th[0]), P.a1 * math.sin(th[0]), P.c1])
    u = (W - J2) / np.linalg.norm(W - J2)
    out = 1.0 if beta == 0 else -1.0  # stretched: outwards; folded: inwards
    for d, expect in ((1e-12, "boundary"), (4 * K.res.pos, "unreachable")):
        n, qs, st = K.all(R, p + out * d * u, q)
        if expect == "boundary":
            assert st[0] >= 0 and st[0] & S["BOUNDARY"]
            _check_fk(K, qs[0], R, p + out * d * u, st[0], extra_pos=d)
        else:
            assert st[0] == st[1] == S["E_UNREACHABLE"]
            assert np.array_equal(qs[0], q) and np.array_equal(qs[1], q)


@pytest.fixture(scope="module")
def equal_arms():
    """Two arms whose forearm k = hypot(a2, c3) equals the upper arm c2, so the
    folded elbow puts the wrist centre on joint 2's axis: a2 = 0, c3 = c2, and
    a2, c3, c2 = 0.3, 0.4, 0.5 (k = c2 to within an ulp); every joint +-350 deg."""
    rng = np.random.default_rng(7)
    lo, hi = np.radians([-350.0] * 6), np.radians([350.0] * 6)
    arms = []
    for a2, c3, c2 in (("0", "1/2", "1/2"), ("3/10", "2/5", "1/2")):
        ch = oc.member({"a1": "1/10", "b": "0", "c1": "1/2", "c2": c2, "a2": a2, "c3": c3,
                        "c4": "1/10"}, rng, placement=True)
        arms.append({v.name: oc.Kernel(ch, lo, hi, np.radians([150.0] * 6), v)
                     for v in (F64, F32)})
    return arms


@pytest.mark.parametrize("variant", ["f64", "f32"])
@pytest.mark.parametrize("arm", [0, 1])
def test_edge_folded_elbow_with_equal_arms(equal_arms, arm, variant):
    """c2 = k, the elbow folded by delta from pi, delta from 0 to 1e-2 rad:
    where cos beta is near -1, c2 + k cos beta and sin beta cancel, and the
    kernel takes them from D (the wrist centre's squared distance from joint 2)
    instead. The generating configuration's label is returned (status >= 0) and
    every returned solution's FK lies within opw.fk_bound: before, delta = 3e-9
    came back OK with the pose 0.12 m off."""
    K = equal_arms[arm][variant]
    P = K.params
    assert abs(P.k - P.c2) <= 1e-15
    phi3 = math.atan2(P.a2, P.c3)
    for delta in (0.0, 1e-9, 3e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2):
        for sgn in (1, -1):
            th = [0.2, 0.3, math.pi - phi3 + sgn * delta, 0.4, 0.8, 0.2]
            q = [P.signs[j] * (th[j] - P.offsets[j]) for j in range(6)]
            R, p = _pose(K, q)
            n, qs, st = K.all(R, p, q)
            assert n > 0 and min(st[0], st[1]) >= 0, (delta, st)
            for i in range(8):
                if st[i] >= 0:
                    _check_fk(K, qs[i], R, p, st[i])


def _wrist_centre_opw(P, T):
    """The wrist centre in the closed form's base frame (B^-1 T E^-1, back by c4)."""
    To = np.linalg.inv(P.base) @ T @ np.linalg.inv(P.tool)
    return To[:3, 3] - P.c4 * To[:3, 2]


@pytest.mark.parametrize("variant", [F64, F32])
@pytest.mark.parametrize("b", ["1/100", "3/20"])
def test_edge_just_inside_the_shoulder_cylinder(variant, b):
    """An arm with a shoulder offset b != 0 (base and tool frames placed at
    random), the wrist centre on the cylinder of radius |b| about axis 1 and
    then moved towards the axis by up to 0.99 of the position resolution: every
    solution BOUNDARY, and its FK within its bound plus the move (the
    orientation within the bound alone). Before, t1's cosine and sine were
    scaled by |b| / rho there, and the orientation came back pos / |b| off."""
    rng = np.random.default_rng(2)
    ch = oc.member({"a1": "1/10", "b": b, "c1": "1/2", "c2": "3/5", "a2": "1/20", "c3": "11/20",
                    "c4": "1/10"}, rng, placement=True)
    hi = np.radians([185.0, 185, 185, 350, 185, 350])
    lo = -hi
    K = oc.Kernel(ch, lo, hi, np.radians([150.0, 150, 150, 300, 300, 600]), variant)
    P = K.params
    k, phi3 = P.k, math.atan2(P.a2, P.c3)
    # t2 with the wrist centre on the cylinder: a1 + c2 sin t2 + k sin(t2 + t3 + phi3) = 0
    t3 = 1.1
    A, Bc = P.c2 + k * math.cos(t3 + phi3), k * math.sin(t3 + phi3)
    t2 = math.asin(-P.a1 / math.hypot(A, Bc)) - math.atan2(Bc, A)
    th = [0.3, t2, t3, 0.4, 0.9, -0.7]
    q = [P.signs[j] * (th[j] - P.offsets[j]) for j in range(6)]
    T = K.fk(q)
    w = _wrist_centre_opw(P, T)
    rho = math.hypot(w[0], w[1])
    for frac in (0.0, 0.25, 0.5, 0.9, 0.99):
        delta = frac * K.res.pos
        d = -np.array([w[0], w[1], 0.0]) / rho * (rho - (abs(P.b) - delta))
        T2 = T.copy()
        T2[:3, 3] += P.base[:3, :3] @ d
        n, qs, st = K.all(T2[:3, :3], T2[:3, 3], q)
        assert n > 0 and all(x >= 0 and x & S["BOUNDARY"] for x in st), (frac, st)
        for i in range(8):
            _check_fk(K, qs[i], T2[:3, :3], T2[:3, 3], st[i], extra_pos=delta)


def test_the_wrist_singular_split_stays_inside_the_limits():
    """Asymmetric limits, q_prev on them or far outside, poses with t5 = 0 or
    pi: a solution returned without LIMITS lies inside the limits exactly (f64;
    the split is clamped after its rounding, which could otherwise put a q4 or
    q6 placed on a limit an ulp beyond it)."""
    rng = np.random.default_rng(9)
    ch = oc.member({"a1": "1/10", "b": "3/20", "c1": "1/2", "c2": "3/5", "a2": "1/20",
                    "c3": "11/20", "c4": "1/10"}, rng, placement=True)
    lo = np.radians([-350.0, -30, -200, -350, -10, -20])
    hi = np.radians([10.0, 170, 20, 5, 200, 340])
    K = oc.Kernel(ch, lo, hi, np.radians([150.0, 150, 150, 300, 300, 600]), F64)
    P = K.params
    singular = 0
    for trial in range(400):
        q = rng.uniform(lo, hi)
        t5 = rng.choice([0.0, math.pi, -math.pi])
        q[4] = P.signs[4] * (t5 - P.offsets[4])
        T = K.fk(q)
        if trial % 2 == 0:
            qp = np.where(rng.random(6) < 0.5, lo, hi)
        else:
            qp = q + rng.uniform(-40, 40, 6)
        n, qs, st = K.all(T[:3, :3], T[:3, 3], qp)
        for i in range(8):
            if st[i] >= 0 and not st[i] & S["LIMITS"]:
                singular += bool(st[i] & S["WRIST_SINGULAR"])
                inside = np.all(qs[i] >= lo) and np.all(qs[i] <= hi)
                assert inside, (trial, i, qs[i] - lo, hi - qs[i])
    assert singular > 100


@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_edge_non_finite_inputs(kr6, variant):
    """NaN or Inf in R, p or q_prev: E_INPUT, every output finite (q_prev, or
    0 where q_prev is not finite), from both kernels."""
    K = kr6[variant]
    q = np.array([0.3, -0.5, 0.9, 1.1, 0.6, -0.4])
    R, p = _pose(K, q)
    for bad in (math.nan, math.inf, -math.inf):
        for where in ("R", "p", "q"):
            R2, p2, q2 = R.copy(), p.copy(), q.copy()
            {"R": R2.ravel(), "p": p2, "q": q2}[where][1] = bad
            if where == "R":
                R2 = R2.reshape(3, 3)
            n, qs, st = K.all(R2, p2, q2)
            assert n == S["E_INPUT"] and st == [S["E_INPUT"]] * 8
            assert np.all(np.isfinite(qs))
            assert np.all(qs == (0.0 if where == "q" else K.variant.np_dtype(q2)))
            s1, q1 = K.nearest(R2, p2, q2)
            assert s1 == S["E_INPUT"] and np.all(np.isfinite(q1))


@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_edge_non_orthonormal_rotation(kr6, variant):
    """R off orthonormal by more than the tolerance (opw.resolution: 1e-9 in
    f64, 1e-5 in f32; max |(R^T R - I)_ij|): E_INPUT.  Within it: solved as
    given, the FK within its bound plus the non-orthonormality's share."""
    K = kr6[variant]
    q = np.array([0.3, -0.5, 0.9, 1.1, 0.6, -0.4])
    R, p = _pose(K, q)
    tol = K.res.ortho
    n, qs, st = K.all(R * (1 + 2 * tol), p, q)  # R^T R - I = 4 tol on the diagonal
    assert n == S["E_INPUT"] and np.all(qs == K.variant.np_dtype(q))
    Rs = R * (1 + tol / 4)
    n, qs, st = K.all(Rs, p, q)
    lab = opw.label(K.params, q)
    assert st[lab] >= 0
    err = float(np.max(np.abs(Rs.T @ Rs - np.eye(3))))
    T2 = K.fk(qs[lab])
    T1 = np.eye(4)
    T1[:3, :3], T1[:3, 3] = R, p
    dp, dr = oc.fk_errors(T1, T2)
    bp, br = opw.fk_bound(K.params, K.variant, st[lab], K.res, ortho_err=err)
    assert dp <= bp and dr <= br


@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_edge_reflection(kr6, variant):
    """An R with R^T R = I but det R = -1 (a column negated, so the wrist
    centre stays reachable): E_INPUT from both kernels, q = q_prev, not a
    wrist solved from a reflection (before: status OK, up to pi/2 off)."""
    K = kr6[variant]
    q = np.array([0.3, -0.5, 0.9, 1.1, 0.7, -0.4])
    R, p = _pose(K, q)
    for flip in ([-1.0, 1, 1], [1.0, -1, 1], [-1.0, -1, -1]):
        Rf = R @ np.diag(flip)
        n, qs, st = K.all(Rf, p, q)
        assert n == S["E_INPUT"] and st == [S["E_INPUT"]] * 8
        assert np.all(qs == K.variant.np_dtype(q))
        s, qn = K.nearest(Rf, p, q)
        assert s == S["E_INPUT"] and np.all(qn == K.variant.np_dtype(q))


def test_nearest_kernel(kr6):
    """ik_pose: the in-limit solution with the smallest max_j |dq_j| / vmax_j
    (ties by the sum of squares) among ik_pose_all's, with its status; where
    none exists, E_UNREACHABLE and q = q_prev."""
    K = kr6["f64"]
    rng = np.random.default_rng(8)
    for _ in range(200):
        q = rng.uniform(K.lo, K.hi)
        R, p = _pose(K, q)
        qp = q + rng.normal(0, 0.3, 6)
        n, qs, st = K.all(R, p, qp)
        s, q1 = K.nearest(R, p, qp)
        keys = [((st[i] & S["LIMITS"]) != 0,
                 max(abs(qs[i] - qp) / K.vm), float(np.sum(((qs[i] - qp) / K.vm) ** 2)))
                for i in range(8) if st[i] >= 0]
        best = min(range(len(keys)), key=lambda i: keys[i])
        idx = [i for i in range(8) if st[i] >= 0][best]
        assert s == st[idx] and np.array_equal(q1, qs[idx])
    R, p = _pose(K, [0.3, -0.5, 0.9, 1.1, 0.6, -0.4])
    qp = np.zeros(6)
    s, q1 = K.nearest(R, p + np.array([5.0, 0, 0]), qp)
    assert s == S["E_UNREACHABLE"] and np.array_equal(q1, qp)


def _atan2_lib(variant):
    """The kernel's atan2 (static in the source), with a public wrapper."""
    import tempfile
    from pathlib import Path

    from kr6gen.verify.build import build

    ch, lo, hi, vm = oc.kr6_6axis()
    files = opw.render_standalone(opw.detect(ch).params, lo, hi, vm, variant, "opw")
    T = variant.ctype
    files["opw.h"] = files["opw.h"].replace("#endif", f"void opw_atan2_test({T} y, {T} x, {T} *a);\n#endif")
    files["opw.c"] += f"\nvoid opw_atan2_test({T} y, {T} x, {T} *a)\n{{\n    *a = opw_opw_atan2_(y, x);\n}}\n"
    with tempfile.TemporaryDirectory() as d:
        for n, t in files.items():
            (Path(d) / n).write_text(t)
        return build(Path(d), "opw", std=variant.std)


@pytest.mark.parametrize("variant", [F64, F32])
def test_kernel_atan2_within_its_bound(variant):
    """|opw_atan2_(y, x) - atan2(y, x)| <= ATAN_ERR_U u (opw.py derives it),
    against mpmath at 40 digits on 8,000 random inputs of every quadrant and
    scale, the axes, the diagonals and the table's nodes."""
    import mpmath

    lib, ffi = _atan2_lib(variant)
    rng = np.random.default_rng(9)
    pts = list(zip(rng.normal(size=8000) * 10.0 ** rng.integers(-8, 8, 8000),
                   rng.normal(size=8000) * 10.0 ** rng.integers(-8, 8, 8000)))
    for j in range(33):
        t = j / 32
        pts += [(t, 1.0), (1.0, t), (-t, -1.0), (t * (1 + 1e-9), 1.0)]
    pts += [(0.0, 1.0), (0.0, -1.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 0.0), (1.0, 1.0)]
    worst = 0.0
    out = ffi.new(f"{variant.ctype} *")
    with mpmath.workdps(40):
        for y, x in pts:
            y, x = variant.round(y), variant.round(x)
            lib.opw_atan2_test(y, x, out)
            got = out[0]
            ref = mpmath.atan2(y, x) if (x, y) != (0.0, 0.0) else mpmath.mpf(0)
            e = abs(mpmath.mpf(got) - ref)
            e = min(e, abs(e - 2 * mpmath.pi))  # atan2(0, -1): +pi and -pi are one angle
            worst = max(worst, float(e) / variant.u)
    assert worst <= opw.ATAN_ERR_U, worst


def test_side_by_side_with_py_opw_kinematics(kr6):
    """py-opw-kinematics (the Rust crate rs-opw-kinematics behind it) on the
    same poses, with the parameters the detection derived (its offsets are
    -o, its flip_axes the joints with sigma = -1): every solution it finds is
    one of ours (modulo 2 pi, within 1e-9 rad), and where it gives NaN we
    return statuses, never NaN."""
    pk = pytest.importorskip("py_opw_kinematics")
    K = kr6["f64"]
    P = K.params
    km = pk.KinematicModel(a1=P.a1, a2=P.a2, b=P.b, c1=P.c1, c2=P.c2, c3=P.c3, c4=P.c4,
                           offsets=tuple(-o for o in P.offsets),
                           flip_axes=tuple(s < 0 for s in P.signs))
    rob = pk._internal.Robot(km, False)
    rng = np.random.default_rng(10)
    Q = rng.uniform(K.lo, K.hi, size=(400, 6))
    poses = K.fk.batch(Q).reshape(400, 16)
    joints = rob.reach(poses, None, None, 1)[0]
    theirs_nan = ours_unreachable = 0
    for t in range(400):
        T = poses[t].reshape(4, 4)
        n, qs, st = K.all(T[:3, :3], T[:3, 3], Q[t])
        assert np.all(np.isfinite(qs))
        ours_unreachable += sum(1 for x in st if x == S["E_UNREACHABLE"])
        for row in joints[t]:
            if np.any(np.isnan(row)):
                theirs_nan += 1
                continue
            assert min(_wrapped(row, qs[i]) for i in range(8) if st[i] >= 0) <= 1e-9
    # the back reach of most poses: NaN there, E_UNREACHABLE here, as many of each
    assert theirs_nan == ours_unreachable > 0


def test_the_textbook_closed_form_in_c_finds_only_our_solutions(kr6):
    """kr6gen/ik/opw_bench.py's TEXTBOOK (the paper's equations with libm's
    atan2, acos, sqrt, sin and cos, the benchmark's baseline) compiled into one
    program with the f64 kernel, on the benchmark's 256 poses: every row it does
    not return as NaN is one of the kernel's returned solutions (modulo 2 pi,
    within 1e-9 rad), so the baseline computes the same thing; some rows are NaN
    (the back reach of most poses)."""
    from kr6gen.ik import opw_bench as ob

    K = kr6["f64"]
    data, _ = ob._poses(K, np.random.default_rng(1))
    r = ob.textbook(K.params, K.lo, K.hi, K.vm, data, calls=16, rounds=4)
    assert 0 < r["textbook_finite_rows"] < r["textbook_rows"] == 8 * len(data)
    assert r["textbook_rows_matched"] == r["textbook_finite_rows"]


def _nearest_by_selection(K, qs, st, qp):
    """The nearest solution as the kernel documents it, chosen here from all 8:
    inside the limits first, then the smallest max_j |dq_j| / vmax_j, then the
    smallest sum of squares, then the lower label; (E_UNREACHABLE, q_prev) if none."""
    keys = []
    for i in range(8):
        if st[i] >= 0:
            d = np.abs(qs[i] - qp) / K.vm
            keys.append(((st[i] & S["LIMITS"]) != 0, float(np.max(d)), float(np.sum(d * d)), i))
    if not keys:
        return S["E_UNREACHABLE"], np.asarray(qp, dtype=float)
    i = min(keys)[3]
    return st[i], qs[i]


@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_nearest_kernel_pruning_loses_nothing(kr6, variant):
    """ik_pose skips the wrist of a branch whose arm joints alone are farther from
    q_prev than a solution already found.  Whatever it skips, it returns exactly
    the solution (status and bits) that the selection over ik_pose_all's 8 picks,
    on poses chosen to make the pruning matter: q_prev anywhere in the limits (the
    nearest branch is then not the generating one), q_prev outside the limits,
    wrist-singular poses, the stretched elbow (two identical solutions: the tie
    goes to the lower label) and poses out of reach."""
    K = kr6[variant]
    P = K.params
    rng = np.random.default_rng(21)
    phi3 = math.atan2(P.a2, P.c3)
    cases = []
    for t in range(240):
        q = rng.uniform(K.lo, K.hi)
        if t % 6 == 1:
            q[4] = 0.0  # wrist singular (theta5 = 0 on the KR 6)
        if t % 6 == 2:  # stretched elbow: theta3 = -phi3
            q[2] = P.signs[2] * (-phi3 - P.offsets[2])
        qp = rng.uniform(K.lo, K.hi) if t % 2 else q + rng.normal(0, 0.3, 6)
        if t % 6 == 3:
            qp = qp + rng.choice([-1, 1], 6) * rng.uniform(0, 8, 6)  # often outside the limits
        R, p = _pose(K, q)
        if t % 12 == 5:
            p = p + np.array([3.0, 0.0, 0.0])  # out of reach
        cases.append((R, p, qp))
    pruned = 0
    for R, p, qp in cases:
        n, qs, st = K.all(R, p, qp)
        s_ref, q_ref = _nearest_by_selection(K, qs, st, K.variant.np_dtype(qp))
        s, q1 = K.nearest(R, p, qp)
        assert s == s_ref and np.array_equal(q1, q_ref), (s, s_ref)
        pruned += sum(1 for x in st if x >= 0) > 2
    assert pruned > 100  # most poses have more than one reachable branch to prune


def test_c_kernel_is_the_python_reference_on_random_arms():
    """As test_c_kernel_is_the_python_reference, on a random arm of the family with
    b != 0 (the back shoulder's t1 computed by its own atan2, not as the front's +
    pi) and with q_prev far outside the limits (the 2 pi selection from a clamped
    q_prev), statuses exactly and angles within 1e-12 rad modulo 2 pi."""
    rng = np.random.default_rng(31)
    done = 0
    while done < 1:
        ch, par = oc.random_member(rng)
        if par["b"] == 0:
            continue
        lo, hi, vm = oc.random_limits(rng)
        K = oc.Kernel(ch, lo, hi, vm, F64)
        ref = opw.OPWSolver(K.params, K.lo, K.hi, K.vm, K.res)
        for t in range(200):
            q = rng.uniform(K.lo, K.hi)
            T = K.fk(q)
            qp = q + rng.normal(0, 0.05, 6) if t % 3 else q + rng.choice([-1, 1], 6) * 12.0
            n, qs, st = K.all(T[:3, :3], T[:3, 3], qp)
            sol = ref.solve(T[:3, :3].ravel(), T[:3, 3], qp)
            assert st == sol.status and n == sol.count
            for i in range(8):
                assert _wrapped(qs[i], sol.q[i]) <= 1e-12
        done += 1
