"""Validate the recursive Newton-Euler reference (tests/reference/rnea.py) itself,
from first principles, so that the Lagrange-Euler path can be tested against it.

What each test pins down:
  planar closed form   torques, D, K, P of a 3R planar arm vs hand-derived formulas
                       (frames "joint"/"link", payload, out-of-plane COMs and products)
  fk / axes            the chain product vs docs/PAPER.md section 1; joint frames on the axes
  frames, payload      J_F = T J_B T^T (docs/PAPER.md section 4) and J_link3 + J_payload
                       leave the dynamics unchanged
  energy               qd.(tau - c) = dK/dt; c = grad P; K = 1/2 qd^T D qd; D SPD;
                       h from Lagrange's equations with D's exact q-derivatives
                       (this last one sees the gyroscopic terms, which do no work)

Tolerances: EPS = 2^-52, float64 machine epsilon. "100 EPS * scale" bounds the rounding
of a computation of ~100 flops (gamma_n = n EPS, n <= 100) whose summed terms are
no larger than `scale`; finite-difference bounds are stated where they are used.
Each test prints the worst error and error / tolerance of its own checks (pytest -s).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kr6gen.inertia import LinkInertia, central_from_pseudo
from kr6gen.model import load_model, parse_model

try:
    from tests.reference import rnea
    from tests.reference.random_models import (body_toml, model_toml, random_central_inertia,
                                               random_model, random_model_toml)
except ImportError:  # tests/ itself on sys.path (pytest's rootdir-less "prepend" import)
    from reference import rnea
    from reference.random_models import (body_toml, model_toml, random_central_inertia,
                                         random_model, random_model_toml)

EPS = np.finfo(float).eps
SEEDS = range(8)
KR6 = load_model()
MODELS = [pytest.param(KR6, id="kr6")] + [
    pytest.param(random_model(s), id=f"random{s}") for s in SEEDS]


class Observed:
    """The checks of one test: each asserts error <= tolerance at once, and keeps its
    worst error and error / tolerance, printed when the test ends (pytest -s).  One
    per test (the `obs` fixture): no state is shared between tests."""

    def __init__(self):
        self.worst: dict[str, list[float]] = {}  # name: [worst error / tolerance, worst error]

    def check(self, name: str, err, tol):
        err, tol = np.asarray(err, float), np.asarray(tol, float)
        assert np.all(tol > 0), f"{name}: tolerance {tol} not positive"
        ratio = float(np.max(err / tol))
        worst = self.worst.setdefault(name, [0.0, 0.0])
        worst[:] = max(worst[0], ratio), max(worst[1], float(np.max(err)))
        assert ratio <= 1.0, \
            f"{name}: error {np.max(err):.3e} exceeds tolerance (ratio {ratio:.3g})"

    def record(self, name: str, err):
        """Keep a worst error for the printout without checking it (no tolerance)."""
        worst = self.worst.setdefault(name, [float("nan"), 0.0])
        worst[1] = max(worst[1], float(np.max(err)))

    def report(self) -> str:
        return "".join(f"\n  {k:27s} worst error {err:9.2e}   " + (
            "not checked" if np.isnan(ratio) else f"worst error / tolerance {ratio:.3g}")
            for k, (ratio, err) in sorted(self.worst.items()))


@pytest.fixture
def obs():
    """This test's checks; their worst errors are printed at its end (pytest -s)."""
    o = Observed()
    yield o
    assert o.worst, "the test made no check"
    print(o.report())


def _states(model, seed: int, count: int):
    """Random (q, qd, qdd) inside the model's joint ranges, speed and acceleration limits."""
    rng = np.random.default_rng(seed)
    vmax = np.array([j.max_speed for j in model.joints])
    amax = np.array([j.max_accel for j in model.joints])
    for _ in range(count):
        yield (rng.uniform(model.lower, model.upper), rng.uniform(-vmax, vmax),
               rng.uniform(-amax, amax))


def _bodies(model):
    """(mass, |com| in its frame, ||I_c||) of every link and the payload."""
    out = [central_from_pseudo(b.J) for b in model.links + (model.payload,) if b is not None]
    return [(m, np.linalg.norm(c), np.abs(Ic).max()) for m, c, Ic in out]


def _reach(model) -> float:
    """Upper bound on any distance between two chain frame origins."""
    return sum(abs(f.value) for f in model.chain if f.joint is None and f.kind[0] == "T")


def _mass_scale(model) -> float:
    """Bound on the terms summed in any entry of D: with rho <= reach + |c| the
    distance from a joint axis to a centre of mass, a part adds at most
    m rho^2 + 3 ||I|| (||I|| its largest entry)."""
    return sum(m * (_reach(model) + c) ** 2 + 3 * I for m, c, I in _bodies(model))


def _torque_scale(model, qd, qdd) -> float:
    """Bound on the terms summed in any RNEA torque: the D-term scale times
    |qdd|_1 + |qd|_1^2, plus m |g| rho per part for gravity."""
    acc = np.abs(qdd).sum() + np.abs(qd).sum() ** 2
    g = np.linalg.norm(model.gravity)
    return _mass_scale(model) * acc + sum(m * g * (_reach(model) + c)
                                          for m, c, _ in _bodies(model))


def _energy_scale(model) -> float:
    """Bound on the terms of P: |g| sum m |p_com|, |p_com| <= reach + |c|."""
    g = np.linalg.norm(model.gravity)
    return sum(m * g * (_reach(model) + c) for m, c, _ in _bodies(model))


# --------------------------------------------------------------------------
# (a) 3R planar arm: Rz(q1) Tx(l1) Rz(q2) Tx(l2) Rz(q3) Tx(l3), gravity (0, -g0, 0)

PLANAR_CHAIN = ["Rz(q1)", "Tx(l1)", "Rz(q2)", "Tx(l2)", "Rz(q3)", "Tx(l3)"]
G0 = 9.81


def planar_closed_form(l, m, r, I, q, qd, qdd):
    """Textbook Lagrangian of a planar 3R arm, link i of mass m_i with its centre of
    mass a distance r_i along the link from joint i, moment I_i about the normal
    through it; absolute angles phi_i = q1 + ... + qi; gravity -g0 along y.
    COM i is sum_{k<i} l_k u(phi_k) + r_i u(phi_i), so (Jv_j . Jv_k) sums
    l_a l_b cos(phi_a - phi_b) and D = D0 + A cos q2 + B cos q3 + C cos(q2 + q3):"""
    l1, l2, _ = l
    m1, m2, m3 = m
    r1, r2, r3 = r
    I1, I2, I3 = I
    d3 = I3 + m3 * r3 ** 2
    d2 = I2 + m2 * r2 ** 2 + m3 * l2 ** 2 + d3
    d1 = I1 + m1 * r1 ** 2 + (m2 + m3) * l1 ** 2 + d2
    D0 = np.array([[d1, d2, d3], [d2, d2, d3], [d3, d3, d3]])
    A = l1 * (m2 * r2 + m3 * l2) * np.array([[2, 1, 0], [1, 0, 0], [0, 0, 0]])
    B = m3 * l2 * r3 * np.array([[2, 2, 1], [2, 2, 1], [1, 1, 0]])
    C = m3 * l1 * r3 * np.array([[2, 1, 1], [1, 0, 0], [1, 0, 0]])
    c2, c3, c23 = np.cos(q[1]), np.cos(q[2]), np.cos(q[1] + q[2])
    s2, s3, s23 = np.sin(q[1]), np.sin(q[2]), np.sin(q[1] + q[2])
    D = D0 + A * c2 + B * c3 + C * c23
    dD = np.array([np.zeros((3, 3)), -A * s2 - C * s23, -B * s3 - C * s23])  # dD[k] = dD/dq_k
    # Christoffel: h_i = sum_jk (dD_ij/dq_k - 1/2 dD_jk/dq_i) qd_j qd_k
    h = np.einsum("kij,j,k->i", dD, qd, qd) - 0.5 * np.einsum("ijk,j,k->i", dD, qd, qd)
    phi = np.cumsum(q)
    w = np.array([m1 * r1 + (m2 + m3) * l1, m2 * r2 + m3 * l2, m3 * r3])  # P = g0 w.sin(phi)
    P = G0 * w @ np.sin(phi)
    c = G0 * np.cumsum((w * np.cos(phi))[::-1])[::-1]  # dP/dq_j = sum_{i>=j} g0 w_i cos phi_i
    return D @ qdd + h + c, D, 0.5 * qd @ D @ qd, P


def planar_case(seed: int, frames: str, payload: bool):
    """A random planar model and its closed-form parameters (l, m, r, Izz)."""
    rng = np.random.default_rng(100 + seed)
    l = rng.uniform(0.2, 1.0, 3)
    m = rng.uniform(1.0, 50.0, 3)
    r = rng.uniform(-0.2, 1.0, 3) * l  # COM along the link's x axis, from joint i
    links, Izz = [], []
    for i in range(3):
        Ic = random_central_inertia(rng, m[i])  # full tensor: only I_zz may matter
        frame = frames if frames != "mixed" else ("joint", "link", "joint")[i]
        x = r[i] if frame == "joint" else r[i] - l[i]  # link frame i = joint frame i Tx(l_i)
        com = [x, 0.0, rng.uniform(-0.3, 0.3)]  # out-of-plane offsets must not matter
        links.append(body_toml("links", f"link {i + 1}", frame, m[i], com, Ic))
        Izz.append(Ic[2, 2])
    pay = None
    if payload:  # rigid on link 3 at l3 + dp along its x axis: merge into one body
        mp, dp = rng.uniform(1.0, 20.0), rng.uniform(-0.1, 0.1)
        Ip = random_central_inertia(rng, mp)
        pay = body_toml("payload", "payload", "end", mp, [dp, 0.0, rng.uniform(-0.1, 0.1)], Ip)
        M = m[2] + mp
        R = (m[2] * r[2] + mp * (l[2] + dp)) / M
        Izz[2] += Ip[2, 2] + m[2] * (r[2] - R) ** 2 + mp * (l[2] + dp - R) ** 2
        m, r = np.array([m[0], m[1], M]), np.array([r[0], r[1], R])
    text = model_toml({"l1": l[0], "l2": l[1], "l3": l[2]}, PLANAR_CHAIN, links, pay,
                      gravity=(0.0, -G0, 0.0), limits_deg=((-180.0, 180.0),) * 3)
    return parse_model(text, f"<planar {seed}>"), (l, m, r, np.array(Izz))


@pytest.mark.parametrize("frames,payload", [("joint", False), ("link", False),
                                            ("mixed", True), ("link", True)])
@pytest.mark.parametrize("seed", range(3))
def test_planar_3r_closed_form(seed, frames, payload, obs):
    model, (l, m, r, Izz) = planar_case(seed, frames, payload)
    for q, qd, qdd in _states(model, seed, 20):
        tau, D, K, P = planar_closed_form(l, m, r, Izz, q, qd, qdd)
        # both sides round ~100 flops on terms bounded by the torque scale
        tol = 100 * EPS * _torque_scale(model, qd, qdd)
        obs.check("planar tau", np.abs(rnea.inverse_dynamics(model, q, qd, qdd) - tau), tol)
        obs.check("planar D", np.abs(rnea.mass_matrix(model, q) - D),
                 100 * EPS * _mass_scale(model))
        obs.check("planar K", abs(rnea.kinetic_energy(model, q, qd) - K),
                 100 * EPS * (0.5 * np.abs(qd) @ np.abs(D) @ np.abs(qd)))
        obs.check("planar P", abs(rnea.potential_energy(model, q) - P),
                 100 * EPS * _energy_scale(model))


# --------------------------------------------------------------------------
# (e) kinematics: the chain product and the joint frames


def test_elementary_factors(obs):
    """Rx, Ry, Rz(a) are right-handed rotations exp(a [e]x) (Rodrigues); Tx, Ty, Tz(d)
    translate by d e.  ~10 flops on unit-size entries: 10 EPS."""
    for k, axis in enumerate("xyz"):
        e = np.eye(3)[k]
        for a in (0.3, -2.0, np.pi / 2):
            obs.check("elementary factors", np.abs(rnea._factor("R" + axis, a)
                                                  - _rotation_about(e, np.zeros(3), a)),
                     10 * EPS)
        T = np.eye(4)
        T[:3, 3] = 0.7 * e
        assert np.array_equal(rnea._factor("T" + axis, 0.7), T)


def test_fk_kr6_closed_form(obs):
    L1, L2, L3, L4 = (KR6.lengths[k] for k in ("L1", "L2", "L3", "L4"))
    for q, _, _ in _states(KR6, 1, 200):
        T = rnea.fk(KR6, q)
        arm = L2 - L3 * np.sin(q[1]) + L4 * np.cos(q[1] + q[2])  # docs/PAPER.md section 1
        p = [np.cos(q[0]) * arm, np.sin(q[0]) * arm,
             L1 + L3 * np.cos(q[1]) + L4 * np.sin(q[1] + q[2])]
        # ~10 rounded products of unit-size rotations with lengths summing to the reach
        obs.check("fk position", np.abs(T[:3, 3] - p), 10 * EPS * _reach(KR6))
        # 5 rotations multiplied, each product ~3 roundings per entry, then R R^T
        obs.check("fk rotation", np.abs(T[:3, :3] @ T[:3, :3].T - np.eye(3)), 50 * EPS)
        assert np.all(T[3] == [0, 0, 0, 1])


def _rotation_about(z, p, angle):
    """Homogeneous rotation by angle about the line through p along unit z (Rodrigues)."""
    K = np.array([[0, -z[2], z[1]], [z[2], 0, -z[0]], [-z[1], z[0], 0]])
    R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    A = np.eye(4)
    A[:3, :3], A[:3, 3] = R, p - R @ p
    return A


@pytest.mark.parametrize("model", MODELS)
def test_joint_frames_lie_on_the_joint_axes(model, obs):
    """Turning joint j by s turns every later frame about (p_j, z_j), where p_j, z_j are
    the origin and z axis of joint frame j, and leaves the earlier frames alone."""
    for q, _, _ in _states(model, 2, 20):
        jf, lf = rnea.frames(model, q)
        for j in range(1, model.n):
            assert np.array_equal(jf[j], lf[j - 1] @ rnea._factor("Rz", q[j]))
        for j, s in zip(range(model.n), (0.7, -1.3, 2.9)):
            A = _rotation_about(jf[j][:3, 2], jf[j][:3, 3], s)
            jf2, lf2 = rnea.frames(model, q + s * np.eye(model.n)[j])
            for k in range(model.n):
                before = k < j
                for T, T2 in ((jf[k], jf2[k]), (lf[k], lf2[k])):
                    # ~20 flops on coordinates up to the reach
                    obs.check("frames on axes", np.abs(T2 - (T if before else A @ T)),
                             50 * EPS * (1 + _reach(model)))
                if before:
                    assert np.array_equal(jf[k], jf2[k])


# --------------------------------------------------------------------------
# frames and payload: rewriting the inertial data must not change the dynamics


def _move(inertia: LinkInertia, T: np.ndarray, frame: str) -> LinkInertia:
    J = T @ inertia.J @ T.T  # docs/PAPER.md section 4: J_F = T J_B T^T, T = F <- B
    return dataclasses.replace(inertia, frame=frame, pseudo=tuple(map(tuple, J.tolist())))


def _in_link_frames(model, q0):
    jf, lf = rnea.frames(model, q0)
    out = []
    for i, b in enumerate(model.links):
        out.append(b if b.frame == "link" else _move(b, np.linalg.inv(lf[i]) @ jf[i], "link"))
    return out


@pytest.mark.parametrize("model", MODELS)
def test_joint_and_link_frames_are_the_same_body(model, obs):
    q0 = np.array([0.3, -0.4, 1.1])  # frame i <- frame i' is constant; any q0 will do
    jf, lf = rnea.frames(model, q0)
    swapped = [_move(b, np.linalg.inv(lf[i]) @ jf[i], "link") if b.frame == "joint"
               else _move(b, np.linalg.inv(jf[i]) @ lf[i], "joint")
               for i, b in enumerate(model.links)]
    other = dataclasses.replace(model, links=tuple(swapped))
    for q, qd, qdd in _states(model, 3, 20):
        obs.check("joint vs link frame",
                 np.abs(rnea.inverse_dynamics(other, q, qd, qdd)
                        - rnea.inverse_dynamics(model, q, qd, qdd)),
                 100 * EPS * _torque_scale(model, qd, qdd))


@pytest.mark.parametrize("model", [m for m in MODELS if m.values[0].payload is not None])
def test_payload_is_part_of_the_last_link(model, obs):
    """The end frame is link frame n, so pseudo-inertias there simply add."""
    links = _in_link_frames(model, np.zeros(model.n))
    last = links[-1]
    J = last.J + model.payload.J
    links[-1] = dataclasses.replace(last, pseudo=tuple(map(tuple, J.tolist())))
    merged = dataclasses.replace(model, links=tuple(links), payload=None)
    for q, qd, qdd in _states(model, 4, 20):
        obs.check("payload merged",
                 np.abs(rnea.inverse_dynamics(merged, q, qd, qdd)
                        - rnea.inverse_dynamics(model, q, qd, qdd)),
                 100 * EPS * _torque_scale(model, qd, qdd))


# --------------------------------------------------------------------------
# (b) power balance along a smooth trajectory


@pytest.mark.parametrize("model", MODELS)
def test_power_balance(model, obs):
    """qd . (tau - c) = qd^T D qdd + qd . h = dK/dt (since qd . h = 1/2 qd^T Ddot qd).

    dK/dt by central differences, step dt = 1e-4 s.  Truncation: the central
    difference's error is (dt^2 / 6) K'''(xi), xi within dt of t.  K''' is estimated
    at every sample with the 5-point stencil at H = 2e-3 s (relative error
    (H w)^2 / 4 <= 0.04% for K's highest harmonic w <= 20 rad/s; its rounding,
    ~600 EPS K / H^3 <= 1e-2, is negligible against K''' ~ 1e3..1e5); their
    maximum M3 over the samples, times 1.1 for that and for the change of K'''
    over dt (<= dt w = 0.2%), bounds the truncation.  The observed error IS this
    leading term, so expect a worst ratio close to 1 / 1.1.  Rounding: K is a sum
    of positive terms, each ~50 flops, so |dK| <= 100 EPS K_max, divided by dt in
    the difference; the power rounds ~100 flops on qd . (|tau| + |c|)."""
    rng = np.random.default_rng(5)
    vmax = np.array([j.max_speed for j in model.joints])
    mid, half = (model.upper + model.lower) / 2, (model.upper - model.lower) / 2
    w = rng.uniform(1.0, 3.0, 3)
    amp = np.minimum(0.6 * half, 0.8 * vmax / w)
    ph = rng.uniform(0, 2 * np.pi, 3)
    traj = lambda t: (mid + amp * np.sin(w * t + ph), amp * w * np.cos(w * t + ph),
                      -amp * w ** 2 * np.sin(w * t + ph))
    K = lambda t: rnea.kinetic_energy(model, *traj(t)[:2])
    dt, H = 1e-4, 2e-3
    ts = np.linspace(0.0, 2.0, 41)
    k3 = np.array([(K(t + 2 * H) - 2 * K(t + H) + 2 * K(t - H) - K(t - 2 * H)) / (2 * H ** 3)
                   for t in ts])
    kmax = max(K(t) for t in ts)
    trunc = 1.1 * dt ** 2 / 6 * np.abs(k3).max()
    for t in ts:
        q, qd, qdd = traj(t)
        tau, c = rnea.inverse_dynamics(model, q, qd, qdd), rnea.gravity_torque(model, q)
        power = qd @ (tau - c)
        dK = (K(t + dt) - K(t - dt)) / (2 * dt)
        tol = trunc + 100 * EPS * (kmax / dt + np.abs(qd) @ (np.abs(tau) + np.abs(c)))
        obs.check("power balance", abs(power - dK), tol)
    assert np.abs(k3).max() > 0  # a moving arm: the test is not vacuous


# --------------------------------------------------------------------------
# (c) gravity torque = gradient of the potential energy


@pytest.mark.parametrize("model", MODELS)
def test_gravity_is_gradient_of_potential(model, obs):
    """Along q_j every centre of mass beyond joint j moves on a circle about axis j,
    so P(q + s e_j) = a + b cos s + c sin s EXACTLY and the central difference is
    (P(q + h e_j) - P(q - h e_j)) / 2 = dP/dq_j sin h: no truncation error at any h.
    h = 0.1 rad.  Rounding: P and c each round ~100 flops on terms bounded by the
    energy scale |g| sum m |p_com|; the difference divides P's by sin h."""
    h = 0.1
    tol = 100 * EPS * _energy_scale(model) * (1 + 1 / np.sin(h))
    for q, _, _ in _states(model, 6, 30):
        E = np.eye(model.n)
        grad = [(rnea.potential_energy(model, q + h * E[j])
                 - rnea.potential_energy(model, q - h * E[j])) / (2 * np.sin(h))
                for j in range(model.n)]
        obs.check("c = grad P", np.abs(rnea.gravity_torque(model, q) - grad), tol)


# --------------------------------------------------------------------------
# (d) mass matrix, kinetic energy, and h from Lagrange's equations


def _kinetic_scale(model, q, qd) -> float:
    """K without cancellation: sum over parts of 1/2 m (sum_i |qd_i| |c - p_i|)^2
    + 1/2 ||I||_2 |qd|_1^2 (i over the joints the part's body follows), the bound on
    the terms summed in qd^T D qd and in K."""
    jf, lf = rnea.frames(model, q)
    S = 0.0
    for b, body in enumerate(rnea._parts(model, jf, lf)):
        for m, c, I in body:
            v = sum(abs(qd[i]) * np.linalg.norm(c - jf[i][:3, 3]) for i in range(b + 1))
            S += 0.5 * (m * v ** 2 + np.linalg.norm(I, 2) * np.abs(qd[:b + 1]).sum() ** 2)
    return S


@pytest.mark.parametrize("model", MODELS)
def test_mass_matrix_spd_and_kinetic_energy(model, obs):
    """D symmetric (to the rounding of its RNEA columns, 100 EPS * mass scale) and
    positive definite (Cholesky).  1/2 qd^T D qd = K: both round ~100 flops on terms bounded by
    the no-cancellation scale S_K >= K, so |error| <= 100 EPS (K + S_K).  That is
    <= 1e-12 K while S_K <= 44 K; S_K reaches ~55 K where joint velocities nearly
    cancel, so 1e-12 relative is checked through this bound, not as a flat number."""
    for q, qd, _ in _states(model, 7, 30):
        D = rnea.mass_matrix(model, q)
        obs.check("D symmetric", np.abs(D - D.T), 100 * EPS * _mass_scale(model))
        np.linalg.cholesky(D)
        assert np.linalg.eigvalsh(D).min() > 0
        K = rnea.kinetic_energy(model, q, qd)
        err = abs(0.5 * qd @ D @ qd - K)
        obs.check("K = 1/2 qd D qd", err, 100 * EPS * (K + _kinetic_scale(model, q, qd)))
        obs.record("K = 1/2 qd D qd, relative", err / K)  # printed, to compare with 1e-12


@pytest.mark.parametrize("model", MODELS)
def test_coriolis_from_lagrange_equations(model, obs):
    """h_i = sum_jk (dD_ij/dq_k - 1/2 dD_jk/dq_i) qd_j qd_k.  This sees every part of h,
    also the gyroscopic w x I w that does no work (the power balance cannot see it).

    D(q + s e_k) is a trigonometric polynomial of degree <= 2 in s: every velocity
    beyond joint k is affine in the rotation about axis k, and D is quadratic in the
    velocities.  With d1 = (D(+s) - D(-s))/2 = b1 sin s + b2 sin 2s and
    d2 = (D(+2s) - D(-2s))/2 = b1 sin 2s + b2 sin 4s, dD/dq_k = b1 + 2 b2 exactly;
    s = 0.5 rad.  Rounding: each D entry within 100 EPS * mass scale, amplified by
    the solve's weights |w|_1 and (1 + 1/2) |qd|_1^2; h itself rounds at the torque
    scale."""
    s = 0.5
    M = np.array([[np.sin(s), np.sin(2 * s)], [np.sin(2 * s), np.sin(4 * s)]])
    wts = np.linalg.solve(M.T, [1.0, 2.0])  # dD/dq_k = wts . (d1, d2)
    E = np.eye(model.n)
    for q, qd, _ in _states(model, 8, 15):
        Dq = lambda k, a: rnea.mass_matrix(model, q + a * E[k])
        dD = np.array([wts[0] * (Dq(k, s) - Dq(k, -s)) / 2
                       + wts[1] * (Dq(k, 2 * s) - Dq(k, -2 * s)) / 2 for k in range(model.n)])
        h = np.einsum("kij,j,k->i", dD, qd, qd) - 0.5 * np.einsum("ijk,j,k->i", dD, qd, qd)
        tol = (100 * EPS * _mass_scale(model) * np.abs(wts).sum() * 1.5 * np.abs(qd).sum() ** 2
               + 100 * EPS * _torque_scale(model, qd, 0 * qd))
        obs.check("h from Lagrange", np.abs(rnea.coriolis(model, q, qd) - h), tol)


# --------------------------------------------------------------------------
# the random models themselves


def test_random_models_are_valid_and_reproducible():
    models = [random_model(s) for s in range(20)]  # parse_model validates every field
    assert random_model_toml(3) == random_model_toml(3)
    assert random_model_toml(3) != random_model_toml(4)
    for m in models:
        assert [f.text for f in m.chain] == [f.text for f in KR6.chain]
        assert all(1.0 <= b.mass <= 50.0 for b in m.links)
        for b in m.links + ((m.payload,) if m.payload else ()):
            mass, c, Ic = central_from_pseudo(b.J)
            w = np.linalg.eigvalsh(Ic)
            # decoding the pseudo-inertia rounds at 100 EPS m |c|^2 (a point payload: Ic = 0)
            tol = 100 * EPS * mass * (c @ c + 1)
            assert w[0] > -tol and w[0] + w[1] >= w[2] - tol
    assert {b.frame for m in models for b in m.links} == {"joint", "link"}
    assert any(m.payload is None for m in models) and any(m.payload for m in models)

