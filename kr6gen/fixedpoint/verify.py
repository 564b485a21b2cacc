"""Checking the fixed-point variant: call it through cffi, evaluate an mpmath reference.

The reference of a kernel output is the exact real value of the kernel's
Block (the same op trees and double constants the bound is about) at the
exactly represented inputs int * 2^-f, evaluated in mpmath at 40 digits
(relative error ~1e-38, negligible against every bound here).
"""

from __future__ import annotations

import math


import mpmath
import numpy as np

from ..codegen.ir import Block, Node
from ..kernels import Kernel, KernelSet
from ..symbolic.ik import IKGeometry
from ..verify import cases
from ..verify.ik_exact import law_of_cosines_mp
from .expr import FxArg, FxKernel
from .render import FixedSet


def to_int(x: np.ndarray, f: int) -> np.ndarray:
    return np.round(np.asarray(x, float) * 2.0 ** f).astype(np.int64)


def mp_eval(b: Block, env: dict[str, mpmath.mpf]) -> dict[str, mpmath.mpf]:
    env = dict(env)
    fns = {"sin": mpmath.sin, "cos": mpmath.cos, "sqrt": mpmath.sqrt, "atan2": mpmath.atan2,
           "sign": mpmath.sign}

    def ev(n: Node):
        k = n[0]
        if k == "var":
            return env[n[1]]
        if k == "const":
            return mpmath.mpf(n[1])
        if k == "neg":
            return -ev(n[1])
        if k == "call":
            return fns[n[1]](*[ev(a) for a in n[2:]])
        a, b_ = ev(n[1]), ev(n[2])
        if k == "add":
            return a + b_
        if k == "sub":
            return a - b_
        if k == "mul":
            return a * b_
        return a / b_

    for name, n in b.temps:
        env[name] = ev(n)
    return {t: ev(n) for t, n in b.outputs}


class FixedLib:
    def __init__(self, lib, ffi, fs: FixedSet):
        self.lib, self.ffi, self.fs = lib, ffi, fs
        self.by_name = {k.name: k for k in fs.kernels}

    def call_expr(self, name: str, inputs: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """inputs: int arrays (N, size) per input arg; returns (outputs int (N, m), status)."""
        fk = self.by_name[name]
        out = next(a for a in fk.args if a.out)
        fn = getattr(self.lib, self.fs.prefix + name)
        n = inputs[0].shape[0]
        res = np.empty((n, out.size), np.int64)
        st = np.empty(n, np.int64)
        buf = self.ffi.new(f"int32_t[{out.size}]")
        for i in range(n):
            args = [self.ffi.new(f"int32_t[{a.shape[1]}]", [int(x) for x in a[i]])
                    for a in inputs]
            st[i] = fn(*args, buf)
            res[i] = list(buf)
        return res, st

    def sincos(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self.ffi.new("int32_t *")
        c = self.ffi.new("int32_t *")
        fn = getattr(self.lib, self.fs.sincos.name)
        out_s, out_c = np.empty(len(a), np.int64), np.empty(len(a), np.int64)
        for i, x in enumerate(a):
            fn(int(x), s, c)
            out_s[i], out_c[i] = s[0], c[0]
        return out_s, out_c


def in_args(fk: FxKernel) -> list[FxArg]:
    return [a for a in fk.args if not a.out]


def domain_points(ks: KernelSet, fk: FxKernel, n: int, seed: int = 20080630,
                  corners: int = 64) -> list[np.ndarray]:
    """Integer inputs: n random in the domain, the domain's corners (a fixed-seed
    subset of at most `corners` when there are more), and the singular
    configurations with random velocities."""
    m = ks.model
    rng = np.random.default_rng(seed)
    args = in_args(fk)
    sing = cases.singular_configs(m, ks.geometry)
    cols = []
    for a in args:
        lo, hi = np.array(a.lo_int), np.array(a.hi_int)
        r = rng.integers(lo, hi + 1, size=(n, a.size))
        cols.append(r)
    # corners of the whole box
    dims = sum(a.size for a in args)
    total = 2 ** dims
    picks = np.arange(total) if total <= corners else rng.choice(total, corners, replace=False)
    bits = ((picks[:, None] >> np.arange(dims)) & 1).astype(bool)
    off = 0
    for j, a in enumerate(args):
        lo, hi = np.array(a.lo_int), np.array(a.hi_int)
        c = np.where(bits[:, off:off + a.size], hi, lo)
        off += a.size
        cols[j] = np.vstack([cols[j], c])
    # singular configurations
    for j, a in enumerate(args):
        if a.name == "q":
            s = np.clip(to_int(sing, a.f), a.lo_int, a.hi_int)
        else:
            lo, hi = np.array(a.lo_int), np.array(a.hi_int)
            s = rng.integers(lo, hi + 1, size=(len(sing), a.size))
        cols[j] = np.vstack([cols[j], s])
    return cols


def measure(k: Kernel, fk: FxKernel, lib: FixedLib, inputs: list[np.ndarray]):
    """(max error per output, status array): |C * 2^-f - exact| in mpmath."""
    mpmath.mp.dps = 40
    got, st = lib.call_expr(k.name, inputs)
    args = in_args(fk)
    out = next(a for a in fk.args if a.out)
    targets = [t for t, _ in k.block.outputs]
    err = np.zeros(out.size)
    for i in range(got.shape[0]):
        env = {}
        for a, col in zip(args, inputs):
            for j in range(a.size):
                env[f"{a.name}[{j}]"] = mpmath.ldexp(int(col[i, j]), -a.f)
        vals = mp_eval(k.block, env)
        for j, t in enumerate(targets):
            e = float(abs(mpmath.ldexp(int(got[i, j]), -out.f) - vals[t]))
            if e > err[j]:
                err[j] = e
    return err, st, got


# -- procedural kernels ------------------------------------------------------------------

def call_kernel(lib: FixedLib, name: str, inputs: list[np.ndarray], nout: int = 3,
                scalars: list | None = None):
    """Call a kernel taking 3-vectors (and trailing by-value scalars) writing one 3-vector."""
    fn = getattr(lib.lib, lib.fs.prefix + name)
    n = inputs[0].shape[0]
    res = np.empty((n, nout), np.int64)
    st = np.empty(n, np.int64)
    buf = lib.ffi.new(f"int32_t[{nout}]")
    for i in range(n):
        args = [lib.ffi.new(f"int32_t[{a.shape[1]}]", [int(x) for x in a[i]]) for a in inputs]
        st[i] = fn(*args, *(scalars or []), buf)
        res[i] = list(buf)
    return res, st


def _env(fk: FxKernel, inputs, i):
    env = {}
    for a, col in zip(in_args(fk), inputs):
        for j in range(a.size):
            env[f"{a.name}[{j}]"] = mpmath.ldexp(int(col[i, j]), -a.f)
    return env


def fd_reference(k: Kernel, fk: FxKernel, inputs, i) -> list:
    """Exact D^-1 b of the block's D and b at the exactly represented inputs (mpmath)."""
    mpmath.mp.dps = 40
    vals = mp_eval(k.blocks["db"], _env(fk, inputs, i))
    n = next(a for a in fk.args if a.out).size
    D = mpmath.matrix([[vals[f"A[{max(r, c) * (max(r, c) + 1) // 2 + min(r, c)}]"]
                        for c in range(n)] for r in range(n)])
    b = mpmath.matrix([vals[f"b[{r}]"] for r in range(n)])
    return list(mpmath.lu_solve(D, b))


def jacobian_exact(k: Kernel, fk: FxKernel, inputs, i):
    """The block's 3 x n J at the exactly represented inputs (mpmath, 40 digits)."""
    mpmath.mp.dps = 40
    n = in_args(fk)[0].size
    vals = mp_eval(k.blocks["jac"], _env(fk, inputs, i))
    return mpmath.matrix([[vals[f"J[{n * r + c}]"] for c in range(n)] for r in range(3)])


def jv_reference(k: Kernel, fk: FxKernel, inputs, i) -> list:
    """The exact regular solution: J^-1 v (n = 3), the minimum-norm J^T (J J^T)^-1 v
    (n > 3), the least-squares (J^T J)^-1 J^T v (n < 3)."""
    J = jacobian_exact(k, fk, inputs, i)
    v = mpmath.matrix([mpmath.ldexp(int(inputs[1][i, j]), -in_args(fk)[1].f) for j in range(3)])
    if J.cols == 3:
        return list(mpmath.lu_solve(J, v))
    if J.cols > 3:
        return list(J.T * mpmath.lu_solve(J * J.T, v))
    return list(mpmath.lu_solve(J.T * J, J.T * v))


def measure_solve(k: Kernel, fk: FxKernel, lib: FixedLib, inputs, ref, ok_status=(0,)):
    """(max error per output over the samples whose status is in ok_status, statuses, outputs,
    errors per sample)."""
    out = next(a for a in fk.args if a.out)
    got, st = call_kernel(lib, k.name, inputs, nout=out.size)
    errs = np.full((got.shape[0], out.size), np.nan)
    for i in range(got.shape[0]):
        if st[i] not in ok_status:
            continue
        r = ref(k, fk, inputs, i)
        for j in range(out.size):
            errs[i, j] = float(abs(mpmath.ldexp(int(got[i, j]), -out.f) - r[j]))
    mx = np.nanmax(np.where(np.isnan(errs), -1, errs), axis=0)
    return mx, st, got, errs


def jacobian_f64(geo, q: np.ndarray) -> np.ndarray:
    """Position Jacobian (docs/PAPER.md section 1, eq. 10 angles) in double, (N, 3, 3)."""
    t = geo.q_to_t(q)
    t0, t1, t2 = t[:, 0], t[:, 1], t[:, 2]
    s0, c0, s1, c1 = np.sin(t0), np.cos(t0), np.sin(t1), np.cos(t1)
    s12, c12 = np.sin(t1 + t2), np.cos(t1 + t2)
    r = geo.L2 + geo.L3 * c1 + geo.L4 * c12
    a = geo.L3 * s1 + geo.L4 * s12
    z = np.zeros_like(t0)
    return np.stack([np.stack([-r * s0, -a * c0, -geo.L4 * s12 * c0], -1),
                     np.stack([r * c0, -a * s0, -geo.L4 * s12 * s0], -1),
                     np.stack([z, geo.L3 * c1 + geo.L4 * c12, geo.L4 * c12], -1)], 1)


def jv_hard_points(ks: KernelSet, fk: FxKernel, n: int, sigma_d: float, seed: int = 7):
    """Regular-branch inputs where the bound is approached: sigma = 2|det J|/|J|_F^2 just
    above sigma_d (t2 solved by bisection near the stretched and the folded arm, random q1,
    q2) and v along the smallest singular direction of J, as far as the v box allows."""
    geo = ks.geometry
    qa, va = in_args(fk)
    rng = np.random.default_rng(seed)
    lo, hi = np.array(qa.lo_int) * 2.0 ** -qa.f, np.array(qa.hi_int) * 2.0 ** -qa.f
    q = rng.uniform(lo, hi, size=(n, 3))
    want = sigma_d * (1 + rng.uniform(0.00002, 0.002, size=n))
    folded = rng.random(n) < 0.5
    side = rng.choice([-1.0, 1.0], size=n)

    def sig(t2):
        qq = q.copy()
        qq[:, 2] = t2 - geo.beta
        J = jacobian_f64(geo, qq)
        return 2 * np.abs(np.linalg.det(J)) / (J ** 2).sum(axis=(1, 2))

    a = np.zeros(n)  # offset from the singular t2 (sigma = 0) ...
    b = np.full(n, 0.3)  # ... to where sigma > want
    for _ in range(50):
        m = 0.5 * (a + b)
        t2 = np.where(folded, np.pi, 0.0) + side * m
        below = sig(t2) < want
        a = np.where(below, m, a)
        b = np.where(below, b, m)
    q[:, 2] = np.where(folded, np.pi, 0.0) + side * b - geo.beta
    # a third of the points near the base axis instead: t1 offset from r = 0
    nb = n // 3
    qb = rng.uniform(lo, hi, size=(nb, 3))
    t2 = geo.q_to_t(qb)[:, 2]
    K = np.abs(geo.L3 + geo.L4 * np.exp(1j * t2))
    phi = np.angle(geo.L3 + geo.L4 * np.exp(1j * t2))
    root = np.arccos(np.clip(-geo.L2 / K, -1, 1)) * rng.choice([-1.0, 1.0], size=nb) - phi
    sb = rng.choice([-1.0, 1.0], size=nb)

    def sig_b(t1):
        qq = qb.copy()
        qq[:, 1] = t1 - geo.alpha
        J = jacobian_f64(geo, qq)
        return 2 * np.abs(np.linalg.det(J)) / (J ** 2).sum(axis=(1, 2))

    a, b = np.zeros(nb), np.full(nb, 0.3)
    for _ in range(50):
        m = 0.5 * (a + b)
        below = sig_b(root + sb * m) < want[:nb]
        a = np.where(below, m, a)
        b = np.where(below, b, m)
    qb[:, 1] = np.angle(np.exp(1j * (root + sb * b))) - geo.alpha
    q = np.vstack([q, qb])
    ok = np.all((q >= lo) & (q <= hi), axis=1)
    q = q[ok]
    J = jacobian_f64(geo, q)
    vmax = np.array([min(abs(x), abs(y)) for x, y in zip(va.lo, va.hi)])
    qs, vs = [], []
    for qq, Ji in zip(q, J):
        Ji_inv = np.linalg.inv(Ji)
        for i in range(3):  # the v corner that maximises |qd_i|
            qs.append(qq)
            vs.append(np.sign(Ji_inv[i]) * vmax)
    qi = np.clip(to_int(np.array(qs), qa.f), qa.lo_int, qa.hi_int)
    vi = np.clip(to_int(np.array(vs), va.f), va.lo_int, va.hi_int)
    return [qi, vi]


def ik_reference(k: Kernel, p_int, branch: int) -> list:
    """Exact closed-form angles (eq. 2; kr6gen.verify.ik_exact, 40 digits, cos t2 from the
    kernel's constants SUMSQ and INV2L3L4 as its bound takes them) at the exactly
    represented target p_int 2^-29, and |sin t2|; None where the target is unreachable.
    Leaves mpmath at 40 digits, as this module's other references do."""
    mpmath.mp.dps = 40
    c = k.consts
    geo = IKGeometry(c["L1"], c["L2"], c["L3"], c["L4"], c["ALPHA"], c["BETA"])
    p = [mpmath.ldexp(int(v), -29) for v in p_int]
    r = law_of_cosines_mp(p, geo, branch, 40, c2_constants=(c["SUMSQ"], c["INV2L3L4"]))
    if r is None:
        return None
    return r.q, float(abs(r.s2))


def circ(a, b) -> float:
    """Distance of two angles on the circle."""
    d = mpmath.fmod(mpmath.mpf(a) - b, 2 * mpmath.pi)
    d = abs(d)
    return float(min(d, 2 * mpmath.pi - d))


def call_ik(lib: FixedLib, p, qp, branch):
    q = lib.ffi.new("int32_t[3]")
    st = getattr(lib.lib, lib.fs.prefix + "ik")(lib.ffi.new("int32_t[3]", [int(v) for v in p]),
                         lib.ffi.new("int32_t[3]", [int(v) for v in qp]), int(branch), q)
    return st, np.array(list(q), np.int64)


def ik_points(ks: KernelSet, n: int, s_min: float, seed: int = 31, fq: int = 29):
    """Targets from joint samples (their branch and q_prev = the sample), a third of them
    with |sin t2| just above s_min (near the stretched and the folded arm): p in Q2.29,
    q_prev in the joint-angle format Q(31-fq).fq."""
    from ..symbolic.ik import branch_of, fk_eq10

    geo = ks.geometry
    rng = np.random.default_rng(seed)
    q = cases.joint_samples(ks.model, n, seed=seed)
    m = n // 3
    t2 = np.arcsin(s_min * (1 + rng.uniform(1e-4, 0.05, m)))
    t2 = np.where(rng.random(m) < 0.5, t2, np.pi - t2) * rng.choice([-1.0, 1.0], m)
    q[:m, 2] = t2 - geo.beta
    q = np.clip(q, ks.model.lower, ks.model.upper)
    p = fk_eq10(geo, geo.q_to_t(q))
    br = np.array([branch_of(geo, qq) for qq in q])
    return to_int(p, 29), to_int(q, fq), br


def dls_reference(k: Kernel, fk: FxKernel, inputs, i) -> list:
    """The exact damped least-squares solution (J^T J + lambda^2 I)^-1 J^T v of the
    block's J at the exactly represented inputs, lambda^2 = lambda_max^2 (1 - r^2) with
    the exact r = min(1, 2 |det J| / (sigma_d |J|_F^2)) (mpmath, 40 digits)."""
    J = jacobian_exact(k, fk, inputs, i)
    v = mpmath.matrix([mpmath.ldexp(int(inputs[1][i, j]), -in_args(fk)[1].f) for j in range(3)])
    n = J.cols
    fro2 = sum(J[r, c] ** 2 for r in range(3) for c in range(n))
    sd = mpmath.mpf(k.consts["SIGMA_D"])
    if n == 3:
        r = min(mpmath.mpf(1), 2 * abs(mpmath.det(J)) / (sd * fro2))
        r2 = r * r
    else:  # kr6gen.fixedpoint.solve_n: r^2 = c det G / (sigma_d^2 |J|_F^(2(m-1)))
        G = J * J.T if n > 3 else J.T * J
        m = G.rows
        c = (m - 1) ** (m - 1) if m > 1 else 1
        r2 = min(mpmath.mpf(1), c * mpmath.det(G) / (sd * sd * fro2 ** (m - 1)))
    lam2 = mpmath.mpf(k.consts["LAMBDA_MAX"]) ** 2 * (1 - r2)
    if n > 3:
        return list(J.T * mpmath.lu_solve(J * J.T + lam2 * mpmath.eye(3), v))
    A = J.T * J + lam2 * mpmath.eye(n)
    return list(mpmath.lu_solve(A, J.T * v))


def jv_damped_points(ks: KernelSet, fk: FxKernel, n: int, seed: int = 17):
    """joint_velocity inputs where the damped solution is largest: the singular
    configurations moved by 10^U(-9, -1) rad (within the joint limits), v at a corner
    of its box (7 in 10) or anywhere in it."""
    qa, va = in_args(fk)
    rng = np.random.default_rng(seed)
    sing = cases.singular_configs(ks.model, ks.geometry)
    if not len(sing):  # no closed-form geometry: where sigma_min(J) is smallest
        from ..verify.check import _interp, call

        jac = _interp(ks, "jacobian")

        def sigma_min(q):
            J = call(jac, np.asarray([q], float))[0].reshape(3, -1)
            return float(np.linalg.svd(J, compute_uv=False)[-1])

        sing = np.array([q for q, _ in cases.near_singular(ks.model, sigma_min)])
    q = sing[rng.integers(0, len(sing), size=n)]
    q = q + rng.normal(0, 1, (n, qa.size)) * 10.0 ** rng.uniform(-9, -1, (n, 1))
    qi = np.clip(to_int(q, qa.f), qa.lo_int, qa.hi_int)
    lo, hi = np.array(va.lo_int), np.array(va.hi_int)
    vi = np.where(rng.random((n, 3)) < 0.5, lo, hi)
    vi = np.where(rng.random((n, 1)) < 0.3, rng.integers(lo, hi + 1, size=(n, 3)), vi)
    return [qi, vi]


def dls_error_bound(fk: FxKernel, vnorm) -> np.ndarray:
    """A bound on |qd~ - x| for joint_velocity's damped result qd~ against the exact damped
    least-squares solution x of the exact J, lambda^2 = lambda_max^2 (1 - r^2) with the
    exact r (vnorm: |v|_2 per sample).

    x is the least-squares solution of A x = b, A = [J; lambda I], b = [v; 0], with
    sigma_min(A)^2 >= P. The kernel solves instead [J~; lambda~ I] x = [v~; 0]:
      * lambda~^2 differs from lambda^2 by d2 <= lambda_max^2 2 dr + 3 2^-(f+1) (r from the
        computed det J and den: dr <= (2 e_det + e_den) / den_min + 2^-31, since 2|det| <=
        den on the damped branch; lambda^2's three roundings at 2^-f); x moves by at most
        |x| d2 / (P - d2) (d x / d lambda^2 = -(A^T A)^-1 x along the way);
      * J~ - J: the Frobenius norm e_J of the block's error bounds; the Givens QR's
        backward error: 9 rotations, each within 3 2^-30 of the column norms plus two
        units of the working formats, on A and on b; the back substitution's rounding
        (half a unit of x times the pivot, <= C_max). With e_A and e_b their sums, the
        identity x - x~ = (A^T A)^-1 [A^T (dA x~ - db) - dA^T r~] (r~ the perturbed
        residual, |r~| <= |b~|) gives |x~ - x| <= (e_A |x~| + e_b) / s + e_A |b| / s^2,
        s = sqrt(P - d2) a lower bound of sigma_min([J; lambda~ I]).
    |x~| <= the stated maximum XMAX (each component is saturated there)."""
    dls = fk.extra["dls"]
    P, C, xmax = dls.P, dls.parts["C_max"], dls.xmax
    fm = dls.parts["formats"]
    lm2 = dls.parts["lambda_max2"]
    dr = (2 * fk.extra["det_err"] + fk.extra["den_err"]) / fk.extra["den_lo"] + 2.0 ** -31
    d2 = lm2 * 2 * dr + 3 * 2.0 ** -(fm["lambda2"] + 1)
    if not d2 < P:
        return np.full(np.shape(vnorm), np.inf)
    s2 = P - d2
    eJ = math.sqrt(sum(e * e for e in fk.extra["J_err"]))
    AF = math.sqrt(3) * C  # |A|_F <= sqrt(sum of the squared column norms)
    eA = eJ + 9 * (3 * 2.0 ** -30 * AF + 2 * 2.0 ** -fm["W"])
    vn = np.asarray(vnorm, float)
    eb = 9 * (3 * 2.0 ** -30 * vn + 2 * 2.0 ** -fm["y"]) + math.sqrt(3) * C * 2.0 ** -(fm["x"] + 1)
    xn = math.sqrt(3) * xmax
    return xn * d2 / s2 + (eA * xn + eb) / math.sqrt(s2) + eA * vn / s2


def jv_flag_expected(fk: FxKernel, J, sigma_d: float) -> int | None:
    """joint_velocity's DAMPED flag (1) or not (0) that an n != 3 kernel must return at
    the exact 3 x n J by its regular test (kr6gen.fixedpoint.dls.sigma_fixed >= sigma_d,
    evaluated on the QR factor of J~ + E), or None within the test's margin: sigma_fixed
    moves by at most (m |E| / sigma_min + (m - 1) |E| / |J|_F) relatively under the
    perturbation E (each singular value by |E|, |J|_F by |E|), and the Q1.30 test's own
    margin (8 units and 5 of rounding against sigma_d / |R|_F, plus the rounding of
    sigma_d) is 14 2^-30 |J|_F / sigma_d relatively; 2^-20 more for the reference's own
    rounding of J and its singular values."""
    from .dls import sigma_fixed

    J = np.asarray(J, float).reshape(3, -1)
    sv = np.linalg.svd(J, compute_uv=False)
    m = len(sv)
    E = fk.extra["E"]
    fro = float(np.linalg.norm(J))
    if sv[-1] <= 2 * E:
        return 1 if sigma_fixed(sv) + (m + 1) * E < sigma_d else None
    delta = m * E / sv[-1] + (m - 1) * E / max(fro, 1e-300) + \
        14 * 2.0 ** -30 * fro / sigma_d + (1 - fk.extra["dls"].parts["sigma_eff"] / sigma_d) + \
        2.0 ** -20
    r = sigma_fixed(sv) / sigma_d
    if r >= 1 + delta:
        return 0
    if r <= 1 - delta:
        return 1
    return None
