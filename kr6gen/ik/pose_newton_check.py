"""`kr6gen check` of ik_pose_newton (kr6gen.ik.pose_newton): warm starts 2 deg
(2 mm) off random configurations inside the limits, in the compiled variant.

A solve passes when its status is OK or LIMITS and the pose of its q, in
double by the interpreter's un-CSE'd fk_pose, is within what the kernel
promises plus what separates the kernel's view from the reference's:

  position  |p(q) - p_t| <= 1.01 (tol_p + B_p + e_t + E_p)
  rotation  theta(R(q) R_t^T) <= 1.01 (tol_r + 3 B_R + 4 u + 3 sqrt(3) e_u + 3 E_R + 8 u_64)

B_p, B_R: the fk_pose kernel's running error bounds at q in the variant (the
2-norm over p's entries; the largest over R's: theta moves by at most 3 B_R
when each entry of R moves by B_R, kr6gen.ik.pose_newton.rotation_floor, 4 u
the rounding of E = R R_t^T and of its skew part); e_t, e_u: the target's
rounding to the variant's type (0 in f64; u |p_t| and u per entry of R_t in
f32); E_p, E_R: the reference's own running bounds in double, and 8 u_64 the
rounding of its angle.  The factor 1.01 covers the bounds' own rounding.

Where the weighted Jacobian's sigma_min is below 2 sigma_d the steps are damped
(slow near the singularity by design): E_NOT_CONVERGED is allowed there, and a
success must still meet the bounds.  Every returned q must be finite.
"""

from __future__ import annotations

import math

import numpy as np

from ..codegen.variants import VARIANTS
from ..kernels import STATUS, KernelSet
from ..verify import cases
from ..verify.bounds import evaluate_block
from ..verify.check import Row, _interp, _perturb
from ..verify.interp import call
from .pose_newton import KERNEL, length_scale, pose_tolerances, rotation_error

NOT_CONVERGED = next(value for name, value, _ in STATUS if name == "E_NOT_CONVERGED")


def solve(ck, pose, q0, tol_p, tol_r, max_iter):
    """(status, q, iterations) from the compiled kernel of CKernels ck."""
    q = ck.ffi.new(f"{ck.v.ctype}[{len(q0)}]")
    it = ck.ffi.new("int *")
    st = ck.fn(KERNEL)(ck.arr(pose), ck.arr(q0), float(tol_p), float(tol_r), int(max_iter), q, it)
    return st, np.array(list(q)), it[0]


def weighted_sigma_min(J6: np.ndarray, L: float) -> float:
    A = np.array(J6, float).reshape(6, -1).copy()
    A[3:] *= L
    return float(np.linalg.svd(A, compute_uv=False)[-1])


def check_pose_newton(ck, ks: KernelSet, n: int) -> Row:
    v, m = ck.v, ks.model
    fk = next(k for k in ks.kernels if k.name == "fk_pose")
    fki, plain = _interp(ks, "fk_pose"), fk.spec.block()
    tol_p, tol_r = pose_tolerances(m, v, fk)  # the header's recommended values
    L = length_scale(m)
    rng = np.random.default_rng(7)
    qs = cases.joint_samples(m, n, seed=17)
    Js = call(_interp(ks, "geometric_jacobian"), qs)
    damped = np.array([weighted_sigma_min(J, L) < 2.0 * m.newton.sigma_damping for J in Js])
    T_ref = call(fki, qs)
    f64 = VARIANTS["f64"]

    def bounds(block, q, variant, dtype):
        env = {f"q[{i}]": np.asarray([q[i]], dtype) for i in range(m.n)}
        b = evaluate_block(block, variant, env, dtype=dtype)
        e = np.array([float(np.max(b[f"T[{i}]"][1])) for i in range(12)])
        return math.sqrt(float(np.sum(e[[3, 7, 11]] ** 2))), float(np.max(e[[0, 1, 2, 4, 5, 6, 8, 9, 10]]))

    worst, worst_ratio, bad, conv, its = 0.0, 0.0, 0, 0, []
    for q, near_singular, Tt in zip(qs, damped, T_ref):
        q0 = _perturb(m, q, rng)
        st, qc, it = solve(ck, Tt, q0, tol_p, tol_r, m.newton.max_iterations)
        if not np.all(np.isfinite(qc)):
            bad += 1
            continue
        if near_singular and st == NOT_CONVERGED:
            continue
        its.append(it)
        Tc = call(fki, np.asarray([qc], float))[0].reshape(3, 4)
        Tt3 = np.asarray(Tt).reshape(3, 4)
        ep = float(np.linalg.norm(Tc[:, 3] - Tt3[:, 3]))
        er = rotation_error(Tc[:, :3], Tt3[:, :3])
        Bp, BR = bounds(fk.block, qc, v, np.float64 if v.name == "f64" else v.np_dtype)
        Ep, ER = bounds(plain, qc, f64, np.float64)
        e_t = 0.0 if v.name == "f64" else v.u * float(np.linalg.norm(Tt3[:, 3]))
        e_u = 0.0 if v.name == "f64" else v.u
        allowed_p = 1.01 * (tol_p + Bp + e_t + Ep)
        allowed_r = 1.01 * (tol_r + 3 * BR + 4 * v.u + 3 * math.sqrt(3) * e_u + 3 * ER + 8 * f64.u)
        ratio = max(ep / allowed_p, er / allowed_r)
        worst, worst_ratio = max(worst, ep), max(worst_ratio, ratio)
        if st in (0, 4):
            conv += 1
        if st not in (0, 4) or not ratio <= 1.0:
            bad += 1
    mean_it = float(np.mean(its)) if its else 0.0
    return Row(v.name, KERNEL, n, worst,
               f"{conv}/{n} converged (mean {mean_it:.2f} steps), |dp| <= {tol_p:g} m and "
               f"theta <= {tol_r:g} rad + the FK's rounding bounds (E_NOT_CONVERGED allowed "
               f"where sigma_min(A) < 2 sigma_d: {int(damped.sum())} samples)", bad == 0,
               worst_ratio)
