"""A Serial chain's derivations (kr6gen.derive) against Pinocchio: the tests'
shared comparison (tests/test_derive.py, tests/test_import_urdf.py,
tests/test_dh.py).

`derive_all` derives the kernels of a chain symbolically, `evaluate` rounds
each named intermediate to double, `references` computes the same
quantities with Pinocchio, `compare` holds them together at random states,
relative to the largest entry of the reference, within REL = 1e-12: the
derivations are exact (rational arithmetic) and the numeric evaluation
rounds each named intermediate to double, about 30 levels deep for 7 joints,
so the rounding error stays below 1e-13 of the entries' scale.

Pinocchio's q differs from the chain's for a joint without limits (URDF
continuous): Pinocchio keeps (cos q, sin q) there; `pin_q` converts."""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

from kr6gen.derive import recursive as rc
from kr6gen.derive.binder import Binder
from kr6gen.derive.serial import Serial

REL = 1e-12
KERNELS = ("tau", "c", "h", "D", "E", "fk", "J", "C")


def evaluate(ch: Serial, B: Binder, exprs, q, qd, qdd) -> np.ndarray:
    env = {}
    for j in range(ch.n):
        env[ch.q[j]], env[ch.qd[j]], env[ch.qdd[j]] = q[j], qd[j], qdd[j]
        env[ch.s[j]], env[ch.c[j]] = math.sin(q[j]), math.cos(q[j])
    for s, e in B.defs:
        env[s] = float(e.xreplace(env)) if e.free_symbols else float(e)
    return np.array([float(sp.sympify(e).xreplace(env)) for e in exprs])


def derive_all(ch: Serial, christoffel: bool = True) -> dict:
    """Each kernel's (Binder, expressions); the Christoffel symbols H (for C)
    only with christoffel=True (they cost most of the derivation)."""
    n = ch.n
    out = {}
    B = Binder(); out["tau"] = (B, rc.rnea(ch, B))
    B = Binder(); out["c"] = (B, rc.rnea(ch, B, qd=False, qdd=False))
    B = Binder(); out["h"] = (B, rc.rnea(ch, B, qdd=False, gravity=False))
    B = Binder(); D = rc.crba(ch, B); out["D"] = (B, list(D))
    B = Binder(); fr = rc.frames(ch, B); out["E"] = (B, list(rc.energies(ch, B, fr)))
    R, p = rc.end_pose(ch, B, fr)
    out["fk"] = (B, list(R) + p)
    Jv, Jw = rc.jacobian(ch, B, fr, p)
    out["J"] = (B, [Jv[j][i] for i in range(3) for j in range(n)]
                + [Jw[j][i] for i in range(3) for j in range(n)])
    if christoffel:
        B = Binder(); D = rc.crba(ch, B)
        dD = [rc.derivative_defs(ch, B, list(D), m, f"d{m + 1}_") for m in range(n)]
        out["H"] = (B, [(dD[m][i * n + k] + dD[k][i * n + m] - dD[i][k * n + m]) / 2
                        for i in range(n) for k in range(n) for m in range(n)])
    return out


def pin_q(model, q) -> np.ndarray:
    """Pinocchio's configuration vector for joint angles q (one per joint)."""
    out = np.zeros(model.nq)
    for i in range(1, model.njoints):
        jm = model.joints[i]
        v = q[jm.idx_v]
        if jm.nq == 2:  # unbounded revolute: (cos q, sin q)
            out[jm.idx_q:jm.idx_q + 2] = math.cos(v), math.sin(v)
        else:
            out[jm.idx_q] = v
    return out


def references(model, data, q, qd, qdd, frame: int | None = None) -> dict:
    """Pinocchio's values; FK and Jacobian those of `frame` (a frame id; default
    the last joint's frame)."""
    import pinocchio as pin

    n = model.nv
    qp = pin_q(model, q)
    ref = {"tau": pin.rnea(model, data, qp, qd, qdd).copy(),
           "c": pin.computeGeneralizedGravity(model, data, qp).copy()}
    ref["h"] = pin.rnea(model, data, qp, qd, np.zeros(n)) - ref["c"]
    M = pin.crba(model, data, qp)
    ref["D"] = (np.triu(M) + np.triu(M, 1).T).ravel()
    ref["E"] = np.array([pin.computeKineticEnergy(model, data, qp, qd),
                         pin.computePotentialEnergy(model, data, qp)])
    pin.forwardKinematics(model, data, qp)
    pin.computeJointJacobians(model, data, qp)
    if frame is None:
        oM = data.oMi[model.njoints - 1]
        J = pin.getJointJacobian(model, data, model.njoints - 1, pin.LOCAL_WORLD_ALIGNED)
    else:
        pin.updateFramePlacements(model, data)
        oM = data.oMf[frame]
        J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    ref["fk"] = np.concatenate([oM.rotation.ravel(), oM.translation])
    ref["J"] = J.ravel()
    ref["C"] = pin.computeCoriolisMatrix(model, data, qp, qd).copy()
    return ref


def compare(model, ch: Serial, samples: int, seed: int, frame: int | None = None,
            kernels=KERNELS, derived: dict | None = None, extra: dict | None = None,
            q_range: float = 3.0):
    """Each kernel in `kernels` of the chain against Pinocchio's `model` at
    `samples` random states: |got - ref| <= REL * scale + extra[kernel], with
    scale the largest |entry| of the reference (of |D| |qd| for C and
    |D| |qd|^2 for h, which can vanish) and `extra` an absolute allowance per
    kernel (a number or one per entry), 0 unless given."""
    data = model.createData()
    out = derived if derived is not None else derive_all(ch, christoffel="C" in kernels)
    rng = np.random.default_rng(seed)
    n = ch.n
    extra = extra or {}
    for _ in range(samples):
        q = rng.uniform(-q_range, q_range, n)
        qd, qdd = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
        ref = references(model, data, q, qd, qdd, frame)
        got = {k: evaluate(ch, B, e, q, qd, qdd) for k, (B, e) in out.items()
               if k in kernels or (k == "H" and "C" in kernels)}
        if "C" in kernels:
            H = got.pop("H").reshape(n, n, n)
            got["C"] = np.einsum("ikm,m->ik", H, qd).ravel()  # C = sum_m G_ikm qd_m
        dq = np.max(np.abs(qd))
        natural = {"C": np.max(np.abs(ref["D"])) * dq, "h": np.max(np.abs(ref["D"])) * dq * dq}
        for k in kernels:
            r = np.asarray(ref[k]).ravel()
            scale = max(np.max(np.abs(r)), natural.get(k, 0.0), 1e-300)
            err = np.abs(got[k] - r)
            tol = REL * scale + np.asarray(extra.get(k, 0.0))
            worst = int(np.argmax(err - tol))
            assert np.all(err <= tol), (f"{k}: error {err[worst]:.3e} above {np.ravel(tol * np.ones_like(err))[worst]:.3e} "
                                        f"(scale {scale:.3e}) at q = {q.tolist()}")
