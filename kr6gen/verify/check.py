"""Compiled C against the interpreter, kernel by kernel, with derived tolerances.

Expression kernels: |C - CasADi| <= 1.01 (B_C + B_I) per output and sample,
where B_C is the running error bound (kr6gen.verify.bounds) of the CSE'd block
in the variant's precision and B_I that of the un-CSE'd block the CasADi
Function evaluates, in double; both bound the distance to the same exact real
value, so their sum bounds the difference.  The factor 1.01 covers the
rounding of the bound's own computation (relative 1e-16).

Procedural kernels (IK, Newton, solves) are checked by what they promise:
FK of the IK result against the target, statuses, and agreement with the
interpreter's formula on regular inputs (see each check for its tolerance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..codegen.variants import VARIANTS, FloatVariant
from ..kernels import STATUS, Kernel, KernelSet
from . import cases, damping
from .bounds import Evaluator, evaluate_block
from .interp import block_function, call


@dataclass
class Row:
    variant: str
    kernel: str
    samples: int
    max_err: float
    tol_text: str
    ok: bool
    worst_ratio: float  # max of err / tol (<= 1 passes)


class CKernels:
    """Calls into one compiled variant with numpy batches."""

    def __init__(self, lib, ffi, variant: FloatVariant, prefix: str):
        self.lib, self.ffi, self.v, self.prefix = lib, ffi, variant, prefix

    def fn(self, name):
        return getattr(self.lib, f"{self.prefix}_{name}")

    def arr(self, values):
        return self.ffi.new(f"{self.v.ctype}[{len(values)}]", [float(x) for x in values])

    def expr(self, k: Kernel, inputs: list[np.ndarray]) -> np.ndarray:
        """Run an expression kernel over a batch: inputs are (N, size) arrays."""
        outs = [a for a in k.args if a.out]
        assert len(outs) == 1
        f = self.fn(k.name)
        n = inputs[0].shape[0]
        res = np.empty((n, outs[0].size))
        buf = self.ffi.new(f"{self.v.ctype}[{outs[0].size}]")
        for i in range(n):
            f(*[self.arr(a[i]) for a in inputs], buf)
            res[i] = list(buf)
        return res

    def ik(self, p, q_prev, branch):
        q = self.ffi.new(f"{self.v.ctype}[3]")
        st = self.fn("ik")(self.arr(p), self.arr(q_prev), int(branch), q)
        return st, np.array(list(q))

    def ik_newton(self, target, q0, tol, max_iter):
        q = self.ffi.new(f"{self.v.ctype}[{len(q0)}]")
        it = self.ffi.new("int *")
        st = self.fn("ik_newton")(self.arr(target), self.arr(q0), tol, max_iter, q, it)
        return st, np.array(list(q)), it[0]


def expr_inputs(k: Kernel) -> list[tuple[str, int]]:
    return [(a.name, a.size) for a in k.args if not a.out]


def domain_inputs(ks: KernelSet, k: Kernel, n: int) -> list[np.ndarray]:
    m = ks.model
    q = np.vstack([cases.joint_samples(m, n), cases.singular_configs(m, ks.geometry)])
    qd, qdd = cases.velocity_samples(m, q.shape[0])
    pool = {"q": q, "qd": qd, "qdd": qdd}
    if m.payload_range is not None:  # the runtime payload kernels': payloads of the range
        pool["payload"] = m.payload_range.samples(q.shape[0])
    return [pool[name] for name, _ in expr_inputs(k)]


def check_expr(ck: CKernels, ks: KernelSet, k: Kernel, n: int) -> Row:
    """See the module docstring. Samples where the variant's values may reach its
    largest finite value (the running bound's peak, Evaluator.peak) are left out:
    the header states no bound where the domain overflows the type (a speed
    limit of 1e20 deg/s with a 1e6 kg link in float32); every other sample must be
    finite and within its tolerance."""
    v = ck.v
    ins = [v.np_dtype(a).astype(float) for a in domain_inputs(ks, k, n)]  # what the C sees
    got = ck.expr(k, ins)
    plain = k.spec.block()
    sizes = dict(expr_inputs(k))
    out_arg = next(a for a in k.args if a.out)
    f = block_function(k.name, plain, sizes, out_arg.name, out_arg.size)
    ref = call(f, *ins)
    env = {f"{name}[{i}]": a[:, i] for (name, size), a in zip(expr_inputs(k), ins)
           for i in range(size)}
    ec = Evaluator(v, env, np.float64 if v.name == "f64" else v.np_dtype)
    bc = ec.block(k.block)
    ei = Evaluator(VARIANTS["f64"], env, np.float64)
    bi = ei.block(plain)
    n_s = len(ins[0])
    over = np.broadcast_to((ec.peak >= v.max_value) | (ei.peak >= VARIANTS["f64"].max_value),
                           (n_s,))
    keep = ~over
    with np.errstate(over="ignore", invalid="ignore"):
        tol = np.stack([np.broadcast_to(1.01 * (bc[t][1] + bi[t][1]), (n_s,))
                        for t, _ in k.block.outputs], axis=1)[keep]
        err = np.abs(got - ref)[keep]
        ratio = np.where(tol > 0, err / np.where(tol > 0, tol, 1),
                         np.where(err > 0, np.inf, 0))
    ok = bool(np.isfinite(got[keep]).all() and np.isfinite(tol).all() and (err <= tol).all())
    text = f"running error bound (max {tol.max() if tol.size else 0.0:.2e})"
    if over.any():
        text += (f"; {int(over.sum())} of {n_s} samples may overflow {v.ctype} "
                 f"(no statement there), left out")
    return Row(v.name, k.name, int(keep.sum()), float(err.max()) if err.size else 0.0, text,
               ok, float(ratio.max()) if ratio.size else 0.0)


def check_ik(ck: CKernels, ks: KernelSet, n: int) -> Row:
    """Round trip: q -> FK (double) -> C IK with q's branch -> FK residual, within
    its first-order bound (kr6gen.verify.ik_error; the float variant receives the
    target rounded to float)."""
    from ..symbolic.ik import branch_of, fk_eq10
    from .ik_error import round_trip_tolerance

    geo, v = ks.geometry, ck.v
    qs = cases.joint_samples(ks.model, n, seed=11)
    worst, worst_ratio, worst_tol, bad = 0.0, 0.0, 0.0, 0
    for q in qs:
        t = geo.q_to_t(q)
        p = fk_eq10(geo, t)
        st, qc = ck.ik(p, q, branch_of(geo, q))
        _, res_tol = round_trip_tolerance(geo, t, v, target_in_v=v.name == "f64")
        r = np.linalg.norm(fk_eq10(geo, geo.q_to_t(qc)) - p)
        worst, worst_ratio = max(worst, r), max(worst_ratio, r / res_tol)
        worst_tol = max(worst_tol, res_tol)
        if st < 0 or not r <= res_tol:
            bad += 1
    return Row(v.name, "ik", n, worst, f"FK residual bound (max {worst_tol:.2e} m)", bad == 0,
               worst_ratio)


NOT_CONVERGED = next(value for name, value, _ in STATUS if name == "E_NOT_CONVERGED")


def _perturb(model, q, rng, deg: float = 2.0, mm: float = 2.0):
    """q moved by +-deg (revolute joints) or +-mm (prismatic), signs at random."""
    step = np.array([np.radians(deg) if j.revolute else mm * 1e-3 for j in model.joints])
    return q + step * rng.choice([-1.0, 1.0], size=len(q))


def fk_reference(ks: KernelSet):
    """q -> (p, bound): the end position in double and a bound on its rounding error:
    fk_eq10 and its bound (kr6gen.verify.ik_error) for the closed-form IK's shape,
    else the interpreter's un-CSE'd fk_position in double and its running bound."""
    geo, m = ks.geometry, ks.model
    if geo is not None:
        from ..symbolic.ik import fk_eq10
        from .ik_error import fk_eq10_error

        def ref(q):
            t = geo.q_to_t(q)
            return fk_eq10(geo, t), fk_eq10_error(geo, t)
        return ref
    fk = next(k for k in ks.kernels if k.name == "fk_position")
    fki, plain = _interp(ks, "fk_position"), fk.spec.block()

    def ref(q):
        p = call(fki, np.asarray([q], float))[0]
        e = evaluate_block(plain, VARIANTS["f64"], {f"q[{i}]": np.asarray([q[i]])
                                                   for i in range(m.n)})
        return p, math.sqrt(sum(float(np.max(e[t][1])) ** 2 for t, _ in plain.outputs))
    return ref


def check_newton(ck: CKernels, ks: KernelSet, n: int) -> Row:
    """Warm starts 2 deg (2 mm) off: converged, and the residual in double within
    tol plus what separates it from the residual the kernel saw: the kernel's FK
    rounding at the solution (the running bound of fk_position's block, as the
    golden vectors charge it), the target's rounding to the variant's type and
    the reference's own: fk_eq10 and its bound (kr6gen.verify.ik_error) for the
    closed-form IK's shape, else the interpreter's un-CSE'd fk_position in
    double and its running bound.  For n > 3 the solution is not unique: only
    the residual is held (as for every n)."""
    from ..kernels import newton_tol

    v, m = ck.v, ks.model
    fk = next(k for k in ks.kernels if k.name == "fk_position")
    rng = np.random.default_rng(5)
    qs = cases.joint_samples(m, n, seed=13)
    tol = newton_tol(m, v)  # the header's recommended KR6_IK_NEWTON_TOL
    ref = fk_reference(ks)
    # where the kernel's sigma bound is below 2 sigma_d the steps are damped (damped
    # least squares, slow near the singularity by design): there E_NOT_CONVERGED is
    # allowed, a success must still meet the residual bound
    Js = call(_interp(ks, "jacobian"), qs).reshape(-1, 3, m.n)
    damped = np.array([damping.sigma_bound(J, v.name) < 2.0 * m.newton.sigma_damping
                       for J in Js])
    worst, worst_ratio, bad = 0.0, 0.0, 0
    for q, near_singular in zip(qs, damped):
        p, _ = ref(q)
        q0 = _perturb(m, q, rng)
        st, qc, it = ck.ik_newton(p, q0, tol, m.newton.max_iterations)
        if near_singular and st == NOT_CONVERGED:
            continue
        pc, e_ref = ref(qc)
        r = np.linalg.norm(pc - p)
        env = {f"q[{i}]": np.asarray([qc[i]], v.np_dtype) for i in range(m.n)}
        b = evaluate_block(fk.block, v, env, dtype=np.float64 if v.name == "f64" else v.np_dtype)
        b_fk = math.sqrt(sum(float(np.max(b[t][1])) ** 2 for t, _ in fk.block.outputs))
        e_round = 0.0 if v.name == "f64" else v.u * float(np.linalg.norm(p))
        allowed = 1.01 * (tol + b_fk + e_round + e_ref)
        worst, worst_ratio = max(worst, r), max(worst_ratio, r / allowed)
        if st not in (0, 4) or not r <= allowed:  # OK, or OK with LIMITS
            bad += 1
    return Row(v.name, "ik_newton", n, worst,
               f"converged, residual <= {tol:g} m + the FK's rounding bounds (E_NOT_CONVERGED "
               f"allowed where sigma_min(J) < 2 sigma_d: {int(damped.sum())} samples)", bad == 0,
               worst_ratio)


def _interp(ks: KernelSet, name: str):
    """CasADi Function of an expression kernel's un-CSE'd block."""
    k = next(k for k in ks.kernels if k.name == name)
    out = next(a for a in k.args if a.out)
    return block_function(name, k.spec.block(), dict(expr_inputs(k)), out.name, out.size)


def check_forward_dynamics(ck: CKernels, ks: KernelSet, n: int) -> Row:
    """qdd from the C against the interpreter's D, h, c solved by LAPACK.

    Tolerance, per sample, from the perturbation bound of D x = b:
        |dx| <= (|dD| |x| + |db|) / sigma_min(D)
    where |dD|, |db| are the running error bounds of the kernel's own block that
    computes D and b = tau - h - c (its CSE'd 'db' block, evaluated at the same
    inputs, Frobenius and 2-norms), plus LDL^T's backward error 16 u |D| |x|
    (Higham Thm 10.5: gamma_(n+1) |L||D||L^T| <= n (n + 1) u |D| to first order, at
    least 16 u) and the final divisions; doubled, since the reference (double,
    LAPACK, un-CSE'd expressions) obeys a bound of the same form in double, at
    most the variant's."""
    m, v = ks.model, ck.v
    N = m.n
    nA = N * (N + 1) // 2
    k = next(k for k in ks.kernels if k.name == "forward_dynamics")
    q = np.vstack([cases.joint_samples(m, n, seed=21), cases.singular_configs(m, ks.geometry)])
    qd, qdd0 = cases.velocity_samples(m, len(q), seed=22)
    # h + c (+ the drives' friction): the inverse dynamics at qdd = 0
    tau = call(_interp(ks, "inverse_dynamics"), q, qd, qdd0)
    ins = [v.np_dtype(a).astype(float) for a in (q, qd, tau)]
    D = call(_interp(ks, "mass_matrix"), ins[0]).reshape(-1, N, N)
    hc = call(_interp(ks, "inverse_dynamics"), ins[0], ins[1], np.zeros_like(ins[1]))
    ref = np.linalg.solve(D, (ins[2] - hc)[..., None])[..., 0]
    env = {f"{name}[{i}]": a[:, i] for name, a in zip(("q", "qd", "tau"), ins) for i in range(N)}
    ev = Evaluator(v, env, np.float64 if v.name == "f64" else v.np_dtype)
    bd = ev.block(k.blocks["db"])
    nq = len(q)
    # where D, b or tau may reach the type's largest value the header states no bound
    # (solve_bounds): those samples are left out, as in check_expr
    with np.errstate(over="ignore", invalid="ignore"):
        over = np.broadcast_to(ev.peak >= v.max_value, (nq,)) \
            | ~np.all(np.isfinite(ins[2]) & (np.abs(ins[2]) < v.max_value), axis=1) \
            | ~np.all(np.isfinite(ref), axis=1)
    BA = np.stack([np.broadcast_to(bd[f"A[{r}]"][1], (nq,)) for r in range(nA)], axis=1)
    Bb = np.stack([np.broadcast_to(bd[f"b[{r}]"][1], (nq,)) for r in range(N)], axis=1)
    lower = [(i, j) for i in range(N) for j in range(i + 1)]
    f = ck.fn("forward_dynamics")
    out = ck.ffi.new(f"{v.ctype}[{N}]")
    c_ldl = max(16.0, 1.01 * N * (N + 1))
    worst, bad, err_max = 0.0, 0, 0.0
    u = v.u
    for i in range(nq):
        if over[i]:
            continue
        st = f(ck.arr(ins[0][i]), ck.arr(ins[1][i]), ck.arr(ins[2][i]), out)
        got = np.array(list(out))
        s = np.linalg.svd(D[i], compute_uv=False)
        dD = np.sqrt(sum((2 if r != cc else 1) * BA[i, j] ** 2 for j, (r, cc) in enumerate(lower)))
        x = np.linalg.norm(ref[i])
        tol = 2 * 1.01 * ((dD + c_ldl * u * s[0]) * x + np.linalg.norm(Bb[i]) + 4 * u * s[0] * x) \
            / s[-1]
        err = np.linalg.norm(got - ref[i])
        err_max = max(err_max, err)
        worst = max(worst, err / tol)
        if st != 0 or not err <= tol:
            bad += 1
    text = "perturbation bound of D x = b from the block's running bounds + LDL^T"
    if over.any():
        text += f"; {int(over.sum())} samples may overflow {v.ctype} (no statement there), left out"
    return Row(v.name, "forward_dynamics", int(nq - over.sum()), err_max, text, bad == 0, worst)


def check_joint_velocity(ck: CKernels, ks: KernelSet, n: int) -> Row:
    """Regular J: qd against LAPACK on the interpreter's J: J^-1 v (n = 3), the
    minimum-norm J^+ v (n > 3), the least-squares J^+ v (n < 3). Singular
    configurations: the DAMPED flag and a finite, bounded qd."""
    m, v = ks.model, ck.v
    N = m.n
    q = v.np_dtype(cases.joint_samples(m, n, seed=23)).astype(float)
    J = call(_interp(ks, "jacobian"), q).reshape(-1, 3, N)
    rng = np.random.default_rng(24)
    vel = v.np_dtype(rng.uniform(-1, 1, size=(len(q), 3))).astype(float)
    kj = next(k for k in ks.kernels if k.name == "joint_velocity")
    env = {f"q[{i}]": q[:, i] for i in range(N)}
    bj = evaluate_block(kj.blocks["jac"], v, env, dtype=np.float64 if v.name == "f64" else v.np_dtype)
    BJ = np.sqrt(sum(np.broadcast_to(bj[f"J[{r}]"][1], (len(q),)) ** 2 for r in range(3 * N)))
    f = ck.fn("joint_velocity")
    out = ck.ffi.new(f"{v.ctype}[{N}]")
    bad, worst, err_max = 0, 0.0, 0.0
    u = v.u
    sd = m.newton.sigma_damping
    for i in range(len(q)):
        st = f(ck.arr(q[i]), ck.arr(vel[i]), out)
        got = np.array(list(out))
        s = np.linalg.svd(J[i], compute_uv=False)
        if damping.sigma_bound(J[i], v.name) < sd * 1.01:  # the kernel's test
            ok = st in (0, 8) and np.all(np.isfinite(got))  # damped region
        else:
            kappa = s[0] / s[-1]
            if N == 3:
                ref = np.linalg.solve(J[i], vel[i])
                # perturbation of J x = v: |dx| <= |dJ|_F |x| / sigma_min, dJ the running
                # bound of the kernel's own J block; plus the adjugate solve's rounding,
                # cofactors, determinant and products: <= 16 u kappa(J) |x| (8 roundings
                # on any path, doubled); doubled for the reference's own error in double
                xn = np.linalg.norm(ref)
                tol = 2 * 1.01 * (BJ[i] * xn / s[-1] + 16 * u * kappa * xn)
            else:
                ref = np.linalg.lstsq(J[i], vel[i], rcond=None)[0]  # minimum norm or LS
                xn = np.linalg.norm(ref)
                rn = np.linalg.norm(J[i] @ ref - vel[i])
                # Wedin's bound for J^+ v under dJ: |dx| <= |dJ| (2 |x| / sigma + |r| /
                # sigma^2) to first order; the normal equations G = J J^T (or J^T J)
                # and their adjugate solve add (n + 16) u kappa(J)^2 |x| (G formed with
                # n-term sums, kappa(G) = kappa(J)^2); doubled for the reference
                tol = 2 * 1.01 * (BJ[i] * (2 * xn / s[-1] + rn / s[-1] ** 2)
                                  + (N + 16) * u * kappa ** 2 * xn)
            err = np.linalg.norm(got - ref)
            err_max = max(err_max, err)
            worst = max(worst, err / tol)
            ok = st == 0 and err <= tol
        bad += not ok
    for qs in cases.singular_configs(m, ks.geometry):
        st = f(ck.arr(qs), ck.arr([0.1, 0.0, 0.0]), out)
        got = np.array(list(out))
        bad += not (st == 8 and np.all(np.isfinite(got)))
    return Row(v.name, "joint_velocity", len(q), err_max,
               "perturbation bound from J's running bound + the solve's rounding (regular); "
               "DAMPED, finite (singular)", bad == 0, worst)


def _opw_kernel(ck: CKernels, ks: KernelSet):
    from ..ik import opw_check

    m = ks.model
    return opw_check.Kernel.of_library(
        ks.serial, ks.solved["ik_pose_all"].params, [j.lower for j in m.joints],
        [j.upper for j in m.joints], [j.max_speed for j in m.joints], ck.v, ck.lib, ck.ffi,
        m.prefix)


def check_ik_pose_all(ck: CKernels, ks: KernelSet, n: int) -> Row:
    """Round trip: q uniform in the limits -> the chain's FK in double (numpy,
    kr6gen.ik.opw.ChainFK) -> every solution with q_prev = q.  Holds: no NaN; the
    solution labelled as q is returned (status >= 0); away from the elbow, wrist
    and shoulder singularities (1e-4) it is q within 1e-9 rad (f64; f32: 1e-3);
    every returned solution's FK is within the kernel's bound for its status
    (kr6gen.ik.opw.fk_bound)."""
    from ..ik import opw_check

    K = _opw_kernel(ck, ks)
    r = opw_check.round_trip(K, n, seed=31)
    ok = (r["nan"] == 0 and r["label_missing"] == 0 and r["within_bound"] == r["solutions"]
          and (ck.v.name != "f64" or r["recovered"] == r["away"]))
    return Row(ck.v.name, "ik_pose_all", n, r["worst_dq_away"],
               f"labelled solution returned {r['label_status_ok']}/{n}, recovered "
               f"{r['recovered']}/{r['away']} away from singularities (within "
               f"{opw_check.RECOVER[ck.v.name]:g} rad), {r['within_bound']}/{r['solutions']} "
               f"solutions within their FK bound", ok, r["worst_ratio"])


def check_ik_pose(ck: CKernels, ks: KernelSet, n: int) -> Row:
    """The nearest solution: with q_prev = q (q uniform in the limits) it is one of
    ik_pose_all's solutions, inside the limits, with ik_pose_all's status, and
    no farther from q_prev (max_j |q_j - q_prev_j| / vmax_j) than any other of them
    inside the limits; away from singularities it is q itself (as above)."""
    from ..ik import opw, opw_check

    K = _opw_kernel(ck, ks)
    rng = np.random.default_rng(37)
    Q = rng.uniform(K.lo, K.hi, size=(n, 6))
    Ts = K.fk.batch(Q)
    w = 1.0 / np.asarray(K.vm)
    tol = opw_check.RECOVER[ck.v.name]
    bad, worst = 0, 0.0
    for q, T in zip(Q, Ts):
        cnt, qs, st = K.all(T[:3, :3], T[:3, 3], q)
        s, qn = K.nearest(T[:3, :3], T[:3, 3], q)
        inside = [i for i in range(8) if st[i] >= 0 and not st[i] & opw.STATUS["LIMITS"]]
        match = [i for i in inside if np.array_equal(qs[i], qn)]
        d = float(np.max(w * np.abs(qn - q)))
        closest = min((float(np.max(w * np.abs(qs[i] - q))) for i in inside), default=None)
        cond = opw.conditioning(K.params, q)
        away = min(cond["elbow"], cond["wrist"], cond["shoulder"] / K.params.size) >= \
            opw_check.AWAY
        dq = float(np.max(np.abs(qn - q)))
        if away:
            worst = max(worst, dq)
        if not (match and s == st[match[0]] and d <= closest and (not away or dq <= tol)):
            bad += 1
    return Row(ck.v.name, "ik_pose", n, worst,
               f"one of ik_pose_all's in-limit solutions, the nearest; q recovered within "
               f"{tol:g} rad away from singularities", bad == 0, worst / tol)
