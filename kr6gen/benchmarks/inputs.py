"""The input sets every implementation is called with (the same for all).

BENCH_NIN sets per argument name, drawn once from a fixed seed:

    q, q_true         uniform within the joint limits
    qd, qdd           uniform within +-max speed, +-max acceleration
    tau               uniform in +-300 N m
    v                 uniform in +-1 m/s per axis
    p                 FK of q (reachable targets for the closed-form IK)
    q_prev            q + uniform +-5 deg (IK continuity input)
    target, q_init    FK of well-conditioned q_true; q_true + 2 deg per joint with
                      random signs: the warm start of the Newton benchmark
    anything else     uniform in [-1, 1], with a note

Scalars passed by value come from SCALARS (tol 1 um: the Newton target of the
benchmark; the model's iteration cap; branch 0, elbow up).
"""

from __future__ import annotations

import math
import zlib

import numpy as np
import sympy as sp

from ..model import Model
from ..symbolic import kinematics as kin
from ..symbolic.chain import Chain

NIN = 256
SEED = 20080601
NEWTON_TOL = 1e-6  # m: "to 1 micrometre"
WARM_START_DEG = 2.0


def _fk_funcs(model: Model):
    ch = Chain(model)
    subs = ch.trig_subs()
    p = kin.fk_position(ch)
    J = kin.jacobian(ch)
    fp = sp.lambdify([ch.q], [e.xreplace(subs) for e in p], "numpy")
    fj = sp.lambdify([ch.q], [[J[i, k].xreplace(subs) for k in range(3)] for i in range(3)],
                     "numpy")
    return (lambda q: np.array(fp(q), float)), (lambda q: np.array(fj(q), float))


def make_inputs(model: Model) -> tuple[dict[str, np.ndarray], list[str]]:
    """{name: (NIN, 3) array} and notes."""
    rng = np.random.default_rng(SEED)
    lo, hi = model.lower, model.upper
    n = model.n
    fk, jac = _fk_funcs(model)
    q = rng.uniform(lo, hi, (NIN, n))
    qd = rng.uniform(-1, 1, (NIN, n)) * np.array([j.max_speed for j in model.joints])
    qdd = rng.uniform(-1, 1, (NIN, n)) * np.array([j.max_accel for j in model.joints])
    tau = rng.uniform(-300, 300, (NIN, n))
    v = rng.uniform(-1, 1, (NIN, 3))
    p = np.array([fk(x) for x in q])
    q_prev = q + rng.uniform(-1, 1, (NIN, n)) * math.radians(5)
    # Newton: well-conditioned targets (sigma_min bound 2|det J|/|J|_F^2 >= 0.05 m/rad),
    # so every solve is a plain Newton run from 2 deg off
    qt = []
    while len(qt) < NIN:
        x = rng.uniform(lo, hi)
        J = jac(x)
        if 2 * abs(np.linalg.det(J)) / np.sum(J * J) >= 0.05:
            qt.append(x)
    qt = np.array(qt)
    signs = rng.choice([-1.0, 1.0], (NIN, n))
    q_init = qt + signs * math.radians(WARM_START_DEG)
    target = np.array([fk(x) for x in qt])
    data = {"q": q, "qd": qd, "qdd": qdd, "tau": tau, "v": v, "p": p, "q_prev": q_prev,
            "q_true": qt, "q_init": q_init, "target": target}
    return data, []


SCALARS = {"tol": NEWTON_TOL, "branch": 0}


def scalar_value(name: str, ctype: str, model: Model) -> str:
    if name == "max_iter":
        return str(model.newton.max_iterations)
    if name in SCALARS:
        v = SCALARS[name]
        return str(int(v)) if ctype == "int" else repr(float(v))
    return "0" if ctype == "int" else "0.0"


def extra_input(name: str, size: int) -> np.ndarray:
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    return rng.uniform(-1, 1, (NIN, size))
