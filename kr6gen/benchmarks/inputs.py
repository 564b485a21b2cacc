"""The input sets every implementation is called with (the same for all).

BENCH_NIN sets per argument name, drawn once from a fixed seed:

    q, q_true         uniform within the joint limits
    qd, qdd           uniform within +-max speed, +-max acceleration
    tau               uniform in +-300 N m
    v                 uniform in +-1 m/s per axis
    p                 FK of q (reachable targets for the closed-form IK)
    payload           payloads of the model's [payload_range] (PayloadRange.samples)
    q_prev            q + uniform +-5 deg (IK continuity input)
    target, q_init    FK of well-conditioned q_true; q_true + 2 deg per joint with
                      random signs: the warm start of the Newton benchmark
    pose              the end frame's [R | p] (fk_pose's layout) at q_true: the pose
                      Newton's target from the same warm start
    anything else     uniform in [-1, 1], with a note

FK and the position Jacobian are evaluated numerically from the arm as
kr6gen.benchmarks.pin_model describes it (the joint placements of the exact
chain, rounded once to double), for any number of joints and any joint kind.

Scalars passed by value come from SCALARS (tol and tol_p 1 um: the Newton target
of the benchmark, tol_r 1 urad; the model's iteration cap; branch 0, elbow up).
"""

from __future__ import annotations

import math
import zlib

import numpy as np

from ..model import Model

NIN = 256
SEED = 20080601
NEWTON_TOL = 1e-6  # m: "to 1 micrometre"
WARM_START_DEG = 2.0


# a q_true draw is well conditioned when this bound on sigma_min(J) [m/rad] holds;
# draws stop after MAX_DRAWS (an arm that is seldom that well conditioned then
# takes its best-conditioned draws)
WELL_CONDITIONED = 0.05
MAX_DRAWS = 200 * NIN


def _motion(kind: str, axis: np.ndarray, q: float) -> np.ndarray:
    T = np.eye(4)
    if kind == "P":
        T[:3, 3] = axis * q
        return T
    x, y, z = axis
    c, s = math.cos(q), math.sin(q)
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    T[:3, :3] = np.eye(3) + s * K + (1.0 - c) * (K @ K)  # Rodrigues, |axis| = 1
    return T


def kinematics(model: Model):
    """(fk(q) -> end position, jac(q) -> 3 x n position Jacobian), numerically."""
    from .pin_model import pin_model

    pm = pin_model(model)

    def frames(q):
        T, out = np.eye(4), []
        for b, qj in zip(pm.bodies, q):
            T = T @ b.placement @ _motion(b.kind, b.axis, qj)
            out.append(T)
        return out, T @ pm.end

    def fk(q):
        return frames(q)[1][:3, 3].copy()

    def fk_pose(q):
        return frames(q)[1][:3, :4].ravel().copy()

    def jac(q):
        fr, E = frames(q)
        pe = E[:3, 3]
        cols = []
        for b, T in zip(pm.bodies, fr):
            z = T[:3, :3] @ b.axis
            cols.append(np.cross(z, pe - T[:3, 3]) if b.kind == "R" else z)
        return np.array(cols).T

    fk.pose = fk_pose
    return fk, jac


def conditioning(J: np.ndarray) -> float:
    """A lower bound on sigma_min of the 3 x n position Jacobian [m/rad]: 2 |det J| /
    |J|_F^2 for a 3 x 3 J (the bound the KR 6's benchmark has always drawn with),
    else sigma_min itself."""
    if J.shape == (3, 3):
        return 2 * abs(np.linalg.det(J)) / np.sum(J * J)
    return float(np.linalg.svd(J, compute_uv=False)[-1])


def make_inputs(model: Model) -> tuple[dict[str, np.ndarray], list[str]]:
    """{name: (NIN, size) array} and notes."""
    rng = np.random.default_rng(SEED)
    lo, hi = model.lower, model.upper
    n = model.n
    notes = []
    fk, jac = kinematics(model)
    q = rng.uniform(lo, hi, (NIN, n))
    qd = rng.uniform(-1, 1, (NIN, n)) * np.array([j.max_speed for j in model.joints])
    qdd = rng.uniform(-1, 1, (NIN, n)) * np.array([j.max_accel for j in model.joints])
    tau = rng.uniform(-300, 300, (NIN, n))
    v = rng.uniform(-1, 1, (NIN, 3))
    p = np.array([fk(x) for x in q])
    q_prev = q + rng.uniform(-1, 1, (NIN, n)) * math.radians(5)
    # Newton: well-conditioned targets, so every solve is a plain Newton run from
    # 2 deg off
    qt, rest, draws = [], [], 0
    while len(qt) < NIN and draws < MAX_DRAWS:
        x = rng.uniform(lo, hi)
        draws += 1
        kappa = conditioning(jac(x))
        if kappa >= WELL_CONDITIONED:
            qt.append(x)
        else:
            rest.append((-kappa, draws, x))
    if len(qt) < NIN:
        rest.sort(key=lambda r: r[:2])
        notes.append(f"Newton targets: {len(qt)} of {MAX_DRAWS} draws had sigma_min(J) >= "
                     f"{WELL_CONDITIONED} m/rad; the {NIN - len(qt)} best-conditioned of the "
                     f"others fill the {NIN} targets")
        qt += [x for _, _, x in rest[:NIN - len(qt)]]
    qt = np.array(qt)
    signs = rng.choice([-1.0, 1.0], (NIN, n))
    q_init = qt + signs * math.radians(WARM_START_DEG)
    target = np.array([fk(x) for x in qt])
    data = {"q": q, "qd": qd, "qdd": qdd, "tau": tau, "v": v, "p": p, "q_prev": q_prev,
            "q_true": qt, "q_init": q_init, "target": target,
            "pose": np.array([fk.pose(x) for x in qt]),
            # the closed-form pose IK's target orientation, of the same q as p
            "R": np.array([fk.pose(x) for x in q])[:, [0, 1, 2, 4, 5, 6, 8, 9, 10]]}
    if getattr(model, "payload_range", None) is not None:
        # the runtime payload kernels': payloads of the declared range
        data["payload"] = model.payload_range.samples(NIN)
    return data, notes


SCALARS = {"tol": NEWTON_TOL, "tol_p": NEWTON_TOL, "tol_r": 1e-6, "branch": 0}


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
