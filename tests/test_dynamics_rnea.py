"""Lagrange-Euler (Fu, symbolic, generated) against the independent recursive
Newton-Euler code of tests/reference/rnea.py, on the KR 6 and on random
physically valid models (random lengths, masses, inertias, frames, payloads
and, for odd seeds, gravity directions).

Tolerance: |tau_LE - tau_RNEA| <= REL (|D qdd| + |h| + |c|) componentwise,
relative to the size of the terms summed, so no term can cancel it away: each
side computes every output in fewer than 2048 rounded operations on terms of
at most that size (the generated blocks take about 100; the reference's
recursion over 3 links, in 6-vectors and 3x3 matrices, fewer than 2048), so
each is within gamma_2048 = 2048 u / (1 - 2048 u) of the exact value relative
to that scale (Higham, Accuracy and Stability, Lemma 3.1), and REL = 2 gamma_2048
= 4.5e-13 bounds their difference."""

from __future__ import annotations

import numpy as np
import pytest

from kr6gen.codegen.variants import F64
from kr6gen.pipeline import build_kernels
from kr6gen.verify import cases
from kr6gen.verify.bounds import evaluate_block

from reference import rnea
from reference.random_models import random_model

U = 2.0 ** -53
REL = 2 * (2048 * U / (1 - 2048 * U))


def _env(q, qd=None, qdd=None):
    env = {f"q[{i}]": q[:, i] for i in range(3)}
    if qd is not None:
        env.update({f"qd[{i}]": qd[:, i] for i in range(3)})
    if qdd is not None:
        env.update({f"qdd[{i}]": qdd[:, i] for i in range(3)})
    return env


def _eval(ks, name, env, size):
    k = next(k for k in ks.kernels if k.name == name)
    out = evaluate_block(k.block, F64, env)
    target = next(a for a in k.args if a.out).name
    n = len(env["q[0]"])
    return np.stack([np.broadcast_to(out[f"{target}[{i}]"][0], (n,)) for i in range(size)], axis=1)


def _compare(model, ks, n, seed):
    q = cases.joint_samples(model, n, seed=seed)
    qd, qdd = cases.velocity_samples(model, n, seed=seed + 1)
    tau = _eval(ks, "inverse_dynamics", _env(q, qd, qdd), 3)
    D = _eval(ks, "mass_matrix", _env(q), 9).reshape(-1, 3, 3)
    h = _eval(ks, "coriolis", _env(q, qd), 3)
    c = _eval(ks, "gravity", _env(q), 3)
    E = _eval(ks, "energy", _env(q, qd), 2)
    worst = 0.0
    for i in range(n):
        ref = rnea.inverse_dynamics(model, q[i], qd[i], qdd[i])
        scale = np.abs(D[i] @ qdd[i]) + np.abs(h[i]) + np.abs(c[i])
        err = np.abs(tau[i] - ref)
        assert np.all(err <= REL * scale), (i, err / scale)
        worst = max(worst, float(np.max(err / scale)))
        Dr = rnea.mass_matrix(model, q[i])
        assert np.abs(D[i] - Dr).max() <= REL * np.abs(Dr).max()
        assert np.abs(c[i] - rnea.gravity_torque(model, q[i])).max() <= REL * np.abs(c[i]).max() + 1e-300 \
            or np.abs(c[i]).max() < 1e-300
        assert np.abs(h[i] - rnea.coriolis(model, q[i], qd[i])).max() <= REL * (np.abs(h[i]).max() + np.abs(D[i]).max() * np.dot(qd[i], qd[i]))
        K, P = rnea.kinetic_energy(model, q[i], qd[i]), rnea.potential_energy(model, q[i])
        assert abs(E[i, 0] - K) <= REL * (abs(K) + np.abs(D[i]).max() * np.dot(qd[i], qd[i]))
        assert abs(E[i, 1] - P) <= REL * (abs(P) + _potential_scale(model))
    return worst


def _potential_scale(model) -> float:
    """An upper bound of sum_i m_i |g| |r_i|, the size of the terms of the potential:
    every centre of mass lies within the sum of the model's lengths plus its own
    offset in its frame from the base origin."""
    reach = sum(abs(v) for v in model.lengths.values())
    g = float(np.linalg.norm(model.gravity))
    bodies = list(model.links) + ([model.payload] if model.payload else [])
    return sum(b.mass * g * (reach + float(np.linalg.norm(b.J[:3, 3])) / b.mass) for b in bodies)


def test_kr6_matches_rnea(model, ks):
    worst = _compare(model, ks, 300, 40)
    print(f"KR 6: max |tau_LE - tau_RNEA| / scale = {worst:.2e}")


# seed 0 mounts the arm on the floor, seed 1 draws a random gravity direction
# (tests/reference/random_models.py); random chains of every shape and joint type
# against Pinocchio: tests/test_arms.py
@pytest.mark.parametrize("seed", [0, 1])
def test_random_models_match_rnea(seed):
    m = random_model(seed)
    ks = build_kernels(m)
    worst = _compare(m, ks, 60, 100 + seed)
    print(f"random model {seed}: max rel {worst:.2e}")


def test_compiled_inverse_dynamics_matches_rnea(model, ks, c64):
    k = next(k for k in ks.kernels if k.name == "inverse_dynamics")
    q = cases.joint_samples(model, 200, seed=50)
    qd, qdd = cases.velocity_samples(model, 200, seed=51)
    tau = c64.expr(k, [q, qd, qdd])
    for i in range(len(q)):
        ref = rnea.inverse_dynamics(model, q[i], qd[i], qdd[i])
        D = rnea.mass_matrix(model, q[i])
        scale = np.abs(D @ qdd[i]) + np.abs(rnea.coriolis(model, q[i], qd[i])) + \
            np.abs(rnea.gravity_torque(model, q[i]))
        assert np.all(np.abs(tau[i] - ref) <= REL * scale)
