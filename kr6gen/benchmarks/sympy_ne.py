"""Operation-count baseline: a plain symbolic Newton-Euler in SymPy, then sympy.cse.

What an engineer writes who derives an arm's dynamics symbolically without
kr6gen: the textbook recursive Newton-Euler algorithm (Luh, Walker and Paul;
Craig's "Introduction to Robotics", the outward and inward iterations of
section 6.5) in the link frames, with

* link frames: frame j right after joint j's motion, (j-1)T_j = C_j M_j(q_j),
  C_j the joint's placement and M_j its rotation about (translation along) its
  unit axis e_j; a revolute joint enters through s_j = sin q_j, c_j = cos q_j
  (Rodrigues' formula, so an axis along x, y or z gives the plain rotation);
* centre-of-mass inertias: body j's mass m_j, centre of mass c_j and inertia
  I_j about the centre of mass, in frame j;
* gravity as an acceleration -g of the base (dv_0 = -g);
* the arm's numbers substituted as SymPy Floats (the exact doubles), except
  those that are integers (0, 1, -1 of the rotations by quarter turns), which
  are Integers, so SymPy's automatic simplification drops the zeros;
* expressions nested as the recursion builds them, with no named
  intermediates (no Binder, no expand, no simplify),

    w_j   = R^T w_(j-1) + qd_j e_j
    dw_j  = R^T dw_(j-1) + (R^T w_(j-1)) x qd_j e_j + qdd_j e_j
    dv_j  = R^T (dv_(j-1) + dw_(j-1) x p + w_(j-1) x (w_(j-1) x p))
            (+ 2 w_j x qd_j e_j + qdd_j e_j for a prismatic joint)
    F_j   = m_j (dv_j + dw_j x c_j + w_j x (w_j x c_j)),  N_j = I_j dw_j + w_j x I_j w_j
    f_j   = R' f_(j+1) + F_j
    n_j   = N_j + R' n_(j+1) + c_j x F_j + p' x R' f_(j+1),  tau_j = e_j . n_j (e_j . f_j)

  (R, p the rotation and origin of (j-1)T_j, R', p' those of jT_(j+1)),
  then sympy.cse(outputs) (SymPy's defaults).

Three kernels: inverse dynamics tau(q, qd, qdd); the mass matrix D by
Newton-Euler with unit accelerations (column k = tau(q, 0, e_k) without
gravity; the upper triangle i <= k taken once, the lower one mirrored, as
kr6gen's D reuses the same temporaries); gravity c(q) = tau(q, 0, 0).

Operations are counted as kr6gen counts its own blocks (kr6gen.codegen.ir:
to_node then count: each + - * / once, negation free, x^2 one
multiplication, sin and cos of a joint once each where the expressions read
them).  The result is cached under bench/out/cache/sympy_ne/ (7 joints take
minutes), keyed by the arm's numbers, this file and SymPy's version.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np
import sympy as sp

KERNELS = ("inverse_dynamics", "mass_matrix", "gravity")


def _num(x: float):
    x = float(x)
    return sp.Integer(int(x)) if x == int(x) else sp.Float(x)


def _vec(v) -> list:
    return [_num(x) for x in v]


def _mat(M) -> sp.Matrix:
    return sp.Matrix(M.shape[0], M.shape[1], lambda a, b: _num(M[a, b]))


def _cross(a, b) -> list:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _mv(M, v) -> list:
    return [sum((M[i, k] * v[k] for k in range(3)), sp.Integer(0)) for i in range(3)]


def _mtv(M, v) -> list:
    return [sum((M[k, i] * v[k] for k in range(3)), sp.Integer(0)) for i in range(3)]


class Arm:
    """The arm's numbers (kr6gen.benchmarks.pin_model) as SymPy constants, its symbols."""

    def __init__(self, pm):
        n = len(pm.bodies)
        self.n = n
        self.q = sp.symbols(f"q1:{n + 1}", real=True)
        self.s = sp.symbols(f"s1:{n + 1}", real=True)
        self.c = sp.symbols(f"c1:{n + 1}", real=True)
        self.qd = sp.symbols(f"qd1:{n + 1}", real=True)
        self.qdd = sp.symbols(f"qdd1:{n + 1}", real=True)
        self.kind = [b.kind for b in pm.bodies]
        self.axis = [_vec(b.axis) for b in pm.bodies]
        self.CR = [_mat(b.placement[:3, :3]) for b in pm.bodies]
        self.Cp = [_vec(b.placement[:3, 3]) for b in pm.bodies]
        self.m = [_num(b.mass) for b in pm.bodies]
        self.com = [_vec(b.com) for b in pm.bodies]
        self.Ic = [_mat(b.inertia) for b in pm.bodies]
        self.g = _vec(pm.gravity)

    def link(self, j: int) -> tuple[sp.Matrix, list]:
        """(R, p) of (j-1)T_j = C_j M_j(q_j)."""
        e = self.axis[j]
        if self.kind[j] == "R":
            K = sp.Matrix([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]])
            M = sp.eye(3) + self.s[j] * K + (1 - self.c[j]) * (K * K)
            return self.CR[j] * M, list(self.Cp[j])
        t = _mv(self.CR[j], [x * self.q[j] for x in e])
        return self.CR[j], [self.Cp[j][i] + t[i] for i in range(3)]

    def rnea(self, qd, qdd, gravity: bool) -> list:
        n = self.n
        zero = [sp.Integer(0)] * 3
        w, dw = zero, zero
        dv = [-x for x in self.g] if gravity else zero
        L = [self.link(j) for j in range(n)]
        F, N = [], []
        for j in range(n):
            R, p = L[j]
            e = self.axis[j]
            wr, dwr = _mtv(R, w), _mtv(R, dw)
            dvr = _mtv(R, [dv[i] + _cross(dw, p)[i] + _cross(w, _cross(w, p))[i]
                           for i in range(3)])
            qe = [qd[j] * x for x in e]
            if self.kind[j] == "R":
                w_j = [wr[i] + qe[i] for i in range(3)]
                dw_j = [dwr[i] + _cross(wr, qe)[i] + qdd[j] * e[i] for i in range(3)]
                dv_j = dvr
            else:
                w_j, dw_j = wr, dwr
                dv_j = [dvr[i] + 2 * _cross(w_j, qe)[i] + qdd[j] * e[i] for i in range(3)]
            w, dw, dv = w_j, dw_j, dv_j
            c = self.com[j]
            dvc = [dv[i] + _cross(dw, c)[i] + _cross(w, _cross(w, c))[i] for i in range(3)]
            F.append([self.m[j] * x for x in dvc])
            Iw = _mv(self.Ic[j], w)
            N.append([_mv(self.Ic[j], dw)[i] + _cross(w, Iw)[i] for i in range(3)])
        tau = [sp.Integer(0)] * n
        f, nn = zero, zero
        for j in reversed(range(n)):
            if j + 1 < n:
                R1, p1 = L[j + 1]
                Rf, Rn = _mv(R1, f), _mv(R1, nn)
            else:
                p1, Rf, Rn = zero, zero, zero
            c = self.com[j]
            f_j = [Rf[i] + F[j][i] for i in range(3)]
            n_j = [N[j][i] + Rn[i] + _cross(c, F[j])[i] + _cross(p1, Rf)[i] for i in range(3)]
            f, nn = f_j, n_j
            e = self.axis[j]
            v = nn if self.kind[j] == "R" else f
            tau[j] = sum((e[i] * v[i] for i in range(3)), sp.Integer(0))
        return tau

    def outputs(self, kernel: str) -> list:
        n, zero = self.n, [sp.Integer(0)] * self.n
        if kernel == "inverse_dynamics":
            return self.rnea(self.qd, self.qdd, True)
        if kernel == "gravity":
            return self.rnea(zero, zero, True)
        if kernel == "mass_matrix":
            out = []
            for k in range(n):
                col = self.rnea(zero, [sp.Integer(int(i == k)) for i in range(n)], False)
                out += col[:k + 1]  # D_ik, i <= k
            return out
        raise ValueError(kernel)


def count_ops(exprs) -> dict:
    """kr6gen's operation count (kr6gen.codegen.ir) of a list of SymPy expressions,
    as dict (mul, add, div, trig, sqrt, total)."""
    from ..codegen.ir import OpCount, count, to_node

    total = OpCount()
    for e in exprs:
        names = {s: str(s) for s in e.free_symbols}
        total = total + count(to_node(e, names))
    return total


def derive(pm, kernel: str) -> dict:
    """One kernel's plain Newton-Euler and sympy.cse: op counts and times."""
    from ..codegen.ir import OpCount

    arm = Arm(pm)
    t0 = time.perf_counter()
    exprs = arm.outputs(kernel)
    t1 = time.perf_counter()
    repl, reduced = sp.cse(exprs)
    t2 = time.perf_counter()
    ops = count_ops([e for _, e in repl] + list(reduced))
    # the sin and cos of each revolute joint the result reads, once each
    used = set().union(*(sp.sympify(e).free_symbols for _, e in repl),
                       *(sp.sympify(e).free_symbols for e in reduced))
    calls = {"sin": sum(1 for s in arm.s if s in used), "cos": sum(1 for c in arm.c if c in used)}
    ops = ops + OpCount(calls=tuple((f, k) for f, k in calls.items() if k))
    return {"ops": ops.as_dict(), "outputs": len(exprs), "cse_temporaries": len(repl),
            "derive_seconds": t1 - t0, "cse_seconds": t2 - t1}


def cache_key(pm) -> str:
    h = hashlib.sha256()
    for b in pm.bodies:
        for a in (b.placement, b.com, b.inertia, b.axis):
            h.update(np.ascontiguousarray(a, dtype=float).tobytes())
        h.update(f"{b.mass!r} {b.kind}".encode())
    h.update(np.asarray(pm.gravity, float).tobytes())
    h.update(Path(__file__).read_bytes())
    h.update(sp.__version__.encode())
    return h.hexdigest()[:24]


def baseline(model, cache: Path, kernels=KERNELS, log=None, compute: bool = True) -> dict:
    """{"kernels": {kernel: derive(...)}, "cached": [...], "key"}; with
    compute=False a kernel not in the cache is listed under "missing"."""
    from .pin_model import pin_model

    pm = pin_model(model)
    key = cache_key(pm)
    d = cache / "sympy_ne"
    out = {"key": key, "kernels": {}, "cached": [], "missing": [],
           "sympy": sp.__version__}
    for k in kernels:
        f = d / f"{key}-{k}.json"
        if f.is_file():
            out["kernels"][k] = json.loads(f.read_text())
            out["cached"].append(k)
            continue
        if not compute:
            out["missing"].append(k)
            continue
        if log:
            log(f"  plain SymPy Newton-Euler + cse: {k} ({model.n} joints) ...")
        r = derive(pm, k)
        d.mkdir(parents=True, exist_ok=True)
        tmp = f.with_suffix(".tmp")
        tmp.write_text(json.dumps(r, indent=1) + "\n")
        tmp.replace(f)
        out["kernels"][k] = r
    return out
