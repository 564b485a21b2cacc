"""Verification of the closed-form six-axis IK (kr6gen/ik/opw.py,
templates/ik_opw.c.j2): round trips, edge poses and the side by side with
py-opw-kinematics, for the six-axis KR 6 (kr6gen/robots/kr6_6axis.toml) and
random arms of the family, in f64 and f32.

    python -m kr6gen.ik.opw_check [--n 100000] [--arms 3] [--seed 1]

prints, per model and variant: configurations, how many had their generating
q recovered by the solution with its label (within 1e-9 rad in f64, 1e-3 rad
in f32) among those away from singularities, how many solutions were returned
and how many were within their FK bound (opw.fk_bound), and the worst ratio;
then the side by side.  The edge poses with their statuses, and a
representative subset of the round trips, are tests/test_opw_kernel.py's.

"Away from singularities": |sin beta| >= 1e-4 (elbow), |sin t5| >= 1e-4
(wrist) and r = sqrt(rho^2 - b^2) >= 1e-4 * size (shoulder), opw.conditioning."""

from __future__ import annotations

import argparse
import math
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import sympy as sp

from ..codegen.variants import F32, F64
from ..derive.serial import SBody, Serial, SJoint, hom, rot3
from . import opw
from .factors import serial_from_factors

MODEL = Path(__file__).resolve().parent.parent / "robots" / "kr6_6axis.toml"
AWAY = 1e-4
RECOVER = {"f64": 1e-9, "f32": 1e-3}


def kr6_6axis():
    """(Serial, lower, upper, vmax) of the draft model file (radians)."""
    d = tomllib.loads(MODEL.read_text())
    L = {k: v["value"] for k, v in d["lengths"].items()}
    ch = serial_from_factors(d["chain"]["factors"], L)
    lo = np.radians([j["lower_deg"] for j in d["joints"]])
    hi = np.radians([j["upper_deg"] for j in d["joints"]])
    vm = np.radians([j["max_speed_deg_s"] for j in d["joints"]])
    return ch, lo, hi, vm


# -- random members of the family, exact ---------------------------------------

def _circle(rng) -> tuple:
    """(cos, sin) of a random angle, a rational point of the unit circle."""
    t = sp.Rational(int(rng.integers(-40, 41)), int(rng.integers(1, 41)))
    return (1 - t * t) / (1 + t * t), 2 * t / (1 + t * t)


def _rotation(rng) -> sp.Matrix:
    """A random rotation with rational entries (from an integer quaternion)."""
    a, b, c, d = (int(x) for x in rng.integers(-9, 10, 4))
    if a == b == c == d == 0:
        a = 1
    n = sp.Integer(a * a + b * b + c * c + d * d)
    return sp.Matrix([[a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)],
                      [2 * (b * c + a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
                      [2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d]]) / n


def _signed_permutation(rng) -> sp.Matrix:
    while True:
        P = sp.zeros(3, 3)
        for i, k in enumerate(rng.permutation(3)):
            P[i, int(k)] = int(rng.choice([-1, 1]))
        if P.det() == 1:
            return P


def _len(rng, lo, hi, zero_p=0.0):
    if rng.random() < zero_p:
        return sp.Integer(0)
    return sp.Rational(int(rng.integers(int(lo * 1000), int(hi * 1000) + 1)), 1000)


def random_member(rng, placement: bool = True) -> tuple[Serial, dict]:
    """A random arm of the family as a Serial: random parameters (a1 and b
    sometimes 0), joint offsets, joint signs, each joint written about a random
    axis of a randomly turned frame, and (placement) a random rigid base
    placement and tool frame; and the parameters it was made from."""
    par = {"a1": _len(rng, -0.3, 0.4, 0.2), "b": _len(rng, -0.2, 0.2, 0.5),
           "c1": _len(rng, 0.2, 0.9), "c2": _len(rng, 0.3, 1.0), "a2": _len(rng, -0.2, 0.2, 0.3),
           "c3": _len(rng, 0.3, 1.0), "c4": _len(rng, 0.0, 0.25)}
    return member(par, rng, placement), par


def member(par: dict, rng, placement: bool = True) -> Serial:
    """The arm of the family with the seven parameters par (exact SymPy numbers
    or strings): random joint offsets and signs, each joint written about a
    random axis of a randomly turned frame, and (placement) a random rigid base
    placement and tool frame."""
    par = {k: sp.nsimplify(v) if isinstance(v, str) else v for k, v in par.items()}
    opw_axes = [2, 1, 1, 2, 1, 2]
    K = [hom(sp.eye(3), [par["a1"], par["b"], par["c1"]]), hom(sp.eye(3), [0, 0, par["c2"]]),
         hom(sp.eye(3), [par["a2"], 0, par["c3"]]), sp.eye(4), sp.eye(4), sp.eye(4)]
    if placement:
        B = hom(_rotation(rng), [_len(rng, -1, 1) for _ in range(3)])
        E = hom(_rotation(rng), [_len(rng, -0.1, 0.1) for _ in range(3)])
    else:
        B, E = sp.eye(4), sp.eye(4)
    joints, prev = [], sp.eye(4)
    for j in range(6):
        co, so = _circle(rng)
        Rj = rot3(opw_axes[j], co, so)
        P = _signed_permutation(rng)
        a = next(i for i in range(3) if P[opw_axes[j], i] != 0)
        sign = int(rng.choice([-1, 1]))
        Pm = hom(P, [0, 0, 0])
        C = prev * hom(Rj, [0, 0, 0]) * Pm
        if j == 0:
            C = B * C
        joints.append(SJoint("R", a, sign, sp.ImmutableMatrix(C)))
        prev = Pm.T * K[j]
    end = prev * hom(sp.eye(3), [0, 0, par["c4"]]) * E
    zero = SBody(sp.Integer(0), (sp.Integer(0),) * 3, sp.ImmutableMatrix(sp.zeros(3, 3)))
    return Serial(joints, [zero] * 6, sp.ImmutableMatrix(end), (0, 0, 0))


def random_limits(rng):
    """Joint limits of a random arm: +-(120..185) deg on 1, 2, 3, 5, +-350 on 4, 6."""
    w = np.radians([rng.uniform(120, 185) for _ in range(6)])
    w[3] = w[5] = math.radians(350)
    return -w, w, np.radians([150, 150, 150, 300, 300, 600])


# -- round trips -----------------------------------------------------------------

class Kernel:
    """A compiled standalone kernel of one arm and variant."""

    def __init__(self, ch: Serial, lo, hi, vm, variant):
        det = opw.detect(ch)
        if not det.ok:
            raise ValueError(str(det.refusal))
        self.ch, self.params, self.variant = ch, det.params, variant
        self.lo, self.hi, self.vm = lo, hi, vm
        self.lib, self.ffi = opw.build_standalone(det.params, lo, hi, vm, variant, "opw")
        self._bind("opw")

    @classmethod
    def of_library(cls, ch: Serial, params, lo, hi, vm, variant, lib, ffi, prefix: str):
        """The kernels of a generated model's compiled variant (prefix_ik_pose_all,
        prefix_ik_pose), as `kr6gen check` reaches them."""
        self = cls.__new__(cls)
        self.ch, self.params, self.variant = ch, params, variant
        self.lo, self.hi, self.vm = lo, hi, vm
        self.lib, self.ffi = lib, ffi
        self._bind(prefix)
        return self

    def _bind(self, prefix: str):
        self.T = self.variant.ctype
        self.fk = opw.ChainFK(self.ch)
        self.res = opw.resolution(self.variant, self.params)
        self._all = getattr(self.lib, f"{prefix}_ik_pose_all")
        self._nearest = getattr(self.lib, f"{prefix}_ik_pose")

    def all(self, R, p, q_prev):
        f, T = self.ffi, self.T
        q = f.new(f"{T}[48]")
        st = f.new("int[8]")
        n = self._all(f.new(f"{T}[9]", [float(x) for x in np.ravel(R)]),
                      f.new(f"{T}[3]", [float(x) for x in p]),
                      f.new(f"{T}[6]", [float(x) for x in q_prev]), q, st)
        return n, np.array(list(q)).reshape(8, 6), list(st)

    def nearest(self, R, p, q_prev):
        f, T = self.ffi, self.T
        q = f.new(f"{T}[6]")
        s = self._nearest(f.new(f"{T}[9]", [float(x) for x in np.ravel(R)]),
                           f.new(f"{T}[3]", [float(x) for x in p]),
                           f.new(f"{T}[6]", [float(x) for x in q_prev]), q)
        return s, np.array(list(q))


def fk_errors(T1: np.ndarray, T2: np.ndarray) -> tuple[float, float]:
    """(position [m], orientation [rad]) distance of two poses; the
    orientation as the angle of R1^T R2 (from its skew part, exact for small
    angles)."""
    dp = float(np.linalg.norm(T1[:3, 3] - T2[:3, 3]))
    M = T1[:3, :3].T @ T2[:3, :3]
    w = np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]]) / 2
    c = (np.trace(M) - 1) / 2
    return dp, float(math.atan2(np.linalg.norm(w), c))


def round_trip(K: Kernel, n: int, seed: int) -> dict:
    """n configurations uniform in the limits: the target FK(q) (double), the
    kernel with q_prev = q; counts."""
    rng = np.random.default_rng(seed)
    Q = rng.uniform(K.lo, K.hi, size=(n, 6))
    Ts = K.fk.batch(Q)
    out = {"configs": n, "away": 0, "recovered": 0, "label_status_ok": 0, "solutions": 0,
           "within_bound": 0, "worst_ratio": 0.0, "worst_dq_away": 0.0, "nan": 0,
           "label_missing": 0}
    tol = RECOVER[K.variant.name]
    qs_all, idx = [], []
    for t in range(n):
        q, T = Q[t], Ts[t]
        cnt, qs, st = K.all(T[:3, :3], T[:3, 3], q)
        lab = opw.label(K.params, q)
        if not np.all(np.isfinite(qs)):
            out["nan"] += 1
        if st[lab] >= 0:
            out["label_status_ok"] += 1
        else:
            out["label_missing"] += 1
        cond = opw.conditioning(K.params, q)
        if min(cond["elbow"], cond["wrist"], cond["shoulder"] / K.params.size) >= AWAY:
            out["away"] += 1
            dq = float(np.max(np.abs(qs[lab] - q)))
            out["worst_dq_away"] = max(out["worst_dq_away"], dq)
            if dq <= tol:
                out["recovered"] += 1
        for i in range(8):
            if st[i] >= 0:
                qs_all.append(qs[i])
                idx.append((t, st[i]))
    if qs_all:
        F = K.fk.batch(np.array(qs_all))
        for (t, s), T2 in zip(idx, F):
            dp, dr = fk_errors(Ts[t], T2)
            bp, br = opw.fk_bound(K.params, K.variant, s, K.res)
            out["solutions"] += 1
            ratio = max(dp / bp, dr / br)
            out["worst_ratio"] = max(out["worst_ratio"], ratio)
            if ratio <= 1:
                out["within_bound"] += 1
    return out


def side_by_side(K: Kernel, n: int, seed: int) -> dict | None:
    """py-opw-kinematics' Robot.reach (all 8 branches, no limits) and the f64
    kernel on the same n poses: their NaN rows, their rows that are one of
    our returned solutions (modulo 2 pi, 1e-9 rad), ours they lack, and poses
    where they return 8 NaN rows but we return solutions."""
    try:
        import py_opw_kinematics as pk
    except ImportError:
        return None
    P = K.params
    if not (P.base_identity and P.tool_identity):
        return None
    km = pk.KinematicModel(a1=P.a1, a2=P.a2, b=P.b, c1=P.c1, c2=P.c2, c3=P.c3, c4=P.c4,
                           offsets=tuple(-o for o in P.offsets),
                           flip_axes=tuple(s < 0 for s in P.signs))
    rob = pk._internal.Robot(km, False)
    rng = np.random.default_rng(seed)
    Q = rng.uniform(K.lo, K.hi, size=(n, 6))
    Ts = K.fk.batch(Q)
    joints = rob.reach(np.ascontiguousarray(Ts.reshape(n, 16)), None, None, 1)[0]
    out = {"poses": n, "their_rows": 8 * n, "their_nan_rows": 0, "their_rows_matched": 0,
           "ours_returned": 0, "ours_unmatched": 0, "their_all_nan_we_solve": 0, "our_nan": 0}
    for t in range(n):
        T = Ts[t]
        cnt, qs, st = K.all(T[:3, :3], T[:3, 3], Q[t])
        out["our_nan"] += int(not np.all(np.isfinite(qs)))
        ours = [qs[i] for i in range(8) if st[i] >= 0]
        out["ours_returned"] += len(ours)
        rows = [r for r in joints[t] if not np.any(np.isnan(r))]
        out["their_nan_rows"] += 8 - len(rows)
        if not rows and ours:
            out["their_all_nan_we_solve"] += 1

        def near(a, b):
            d = np.asarray(a) - np.asarray(b)
            return float(np.max(np.abs(d - 2 * math.pi * np.round(d / (2 * math.pi))))) <= 1e-9

        out["their_rows_matched"] += sum(1 for r in rows if any(near(r, o) for o in ours))
        out["ours_unmatched"] += sum(1 for o in ours if not any(near(r, o) for r in rows))
    return out


def arms(n_random: int, seed: int):
    """[(name, Serial, lo, hi, vm)]: the six-axis KR 6 and random arms."""
    ch, lo, hi, vm = kr6_6axis()
    out = [("KR 6 six-axis", ch, lo, hi, vm)]
    rng = np.random.default_rng(seed)
    for i in range(n_random):
        ch, _ = random_member(rng)
        lo, hi, vm = random_limits(rng)
        out.append((f"random arm {i + 1}", ch, lo, hi, vm))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m kr6gen.ik.opw_check",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=100000, help="configurations per model and variant")
    ap.add_argument("--arms", type=int, default=3, help="random arms of the family")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    print(f"round trips, {a.n} configurations uniform in the limits per model and variant")
    print("model | variant | away | recovered (away) | label solution returned | solutions | "
          "within FK bound | worst err/bound | worst |dq| away | NaN outputs | time")
    for name, ch, lo, hi, vm in arms(a.arms, a.seed):
        for v in (F64, F32):
            t0 = time.time()
            K = Kernel(ch, lo, hi, vm, v)
            r = round_trip(K, a.n, a.seed)
            print(f"{name} | {v.name} | {r['away']} | {r['recovered']} | {r['label_status_ok']} | "
                  f"{r['solutions']} | {r['within_bound']} | {r['worst_ratio']:.3g} | "
                  f"{r['worst_dq_away']:.3g} | {r['nan']} | {time.time() - t0:.0f} s", flush=True)
    ch, lo, hi, vm = kr6_6axis()
    sbs = side_by_side(Kernel(ch, lo, hi, vm, F64), a.n, a.seed + 7)
    if sbs is None:
        print("py-opw-kinematics not installed: no side by side (pip install py-opw-kinematics)")
    else:
        print("side by side with py-opw-kinematics (KR 6 six-axis, f64): " +
              ", ".join(f"{k} {v}" for k, v in sbs.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
