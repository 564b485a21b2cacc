"""Pose Newton inverse kinematics for arms with 6 or more joints: ik_pose_newton.

Damped least squares on the end frame's position and orientation (issue 18),
for any serial chain of n >= 6 joints (revolute or prismatic), in the f64 and
f32 variants.  The kernel (templates/ik_pose_newton.c.j2) iterates from q_init:

    f_p = p(q) - p_t                         position error [m]
    f_r = L log(R(q) R_t^T)                  orientation error: the rotation vector
                                             (axis times angle theta in [0, pi]) of
                                             R(q) R_t^T in the base frame, times L [m]
    A   = [J_v; L J_w]                       the geometric Jacobian (base frame) with
                                             its angular rows weighted by L
    dq  = A^T (A A^T + lambda^2 I)^-1 f      (6 x 6 L diag(d) L^T, kr6gen.derive.linalg):
                                             for n = 6 A^-1 f when lambda = 0, for n > 6
                                             the minimum-norm step
    q  <- q - a dq                           a <= 1 caps every joint's step

L is the arm's length scale, kernels.arm_size (the sum of the chain's
translations and of the prismatic joints' strokes): one radian of orientation
error weighs as much as L metres of position error, which makes A's singular
values commensurate and the merit |f|^2 = |f_p|^2 + L^2 theta^2 independent of
the units' choice.  The solution does not depend on L: the stopping rule tests
the two errors separately, |f_p| <= tol_p and theta <= tol_r.

Since R(q + dq) = exp([J_w dq]) R(q) to first order, log(R(q) R_t^T) is what
-J_w dq must cancel: the step is Newton's on the Lie group, and converges
quadratically where A has full row rank.  The rotation vector is exact for
every angle: from the skew part v = vee(E - E^T) / 2 = sin(theta) a and
cos(theta) = (tr E - 1) / 2 (theta = atan2(|v|, cos)), by v theta / |v| while
cos theta > 0, else with the axis from the symmetric part (E + E^T) / 2 -
cos(theta) I = (1 - cos theta) a a^T (its largest column, of norm at least
(1 - cos theta) / sqrt 3; the sign of a from v), so that at theta = pi the
error keeps its size instead of vanishing with sin theta.

Robustness, as the position Newton (kernels.newton_kernels, the model's
[ik_newton] constants): near a singularity (the lower bound sigma of
sigma_min(A) below sigma_d) lambda^2 = w lambda_max^2 (1 - (sigma /
sigma_d)^2), w = min(1, |f|^2 / f_damp^2) fading with the residual
(Levenberg-Marquardt, so the convergence stays quadratic); the step capped per
joint; the best iterate (smallest |f|) kept; a solution outside the joint
limits moved by 2 pi towards them and tested there; the statuses of
kernels.STATUS.

The sigma bound: with G = A A^T = L diag(d) L^T (6 x 6, positive definite)
and X = L^-1, G^-1 = X^T diag(1/d) X, and

    sigma_min(A)^2 = lambda_min(G) >= 1 / tr(G^-1) >= lambda_min(G) / 6,

tr(G^-1) = sum_k (1 + sum_{i<k} X_ki^2) / d_k from the solve's own factors
(ldl_measured): a bound within a factor sqrt 6 of sigma_min.

Fixed point: left out.  The rotation error needs atan2 of two quantities whose
ratio spans every value near theta = 0 and a square root of a sum of squares
at the quadratic convergence's small residuals, and the 6 x 6 Gram solve's
pivots have no positive lower bound the interval analysis could prove over the
domain (they vanish at the arm's singularities, which every 6-joint arm's
domain contains); the fixed-point variant states this in its notes.
"""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

from ..codegen.ir import Block, build_block
from ..derive import linalg
from ..derive.binder import Binder
from ..derive import recursive as rec
from ..kernels import Arg, Kernel, arm_size, array_names, newton_tol, q_arg

KERNEL = "ik_pose_newton"
TEMPLATE = "ik_pose_newton.c.j2"
MIN_JOINTS = 6
M = 6  # rows of the pose error

FIXED_POINT_REASON = (
    "the pose Newton's rotation error (atan2 and a square root at residuals down to "
    "the quadratic convergence's) and its 6 x 6 Gram solve, whose pivots vanish at the "
    "arm's singularities inside the domain, have no fixed-point format the range "
    "analysis can prove; the f64 and f32 variants serve it")

# E_INPUT when an entry of R_t R_t^T - I exceeds this (the target's rotation is
# used as given: a rotation rounded to the variant, or computed through a few
# products in it, is far inside; a matrix that is not a rotation, e.g. a
# column-major [R | p] or a scaled R, far outside)
ORTHO_TOL = {"f64": 1e-6, "f32": 1e-4}


def length_scale(model) -> float:
    """L [m]: the weight of the orientation error against the position error."""
    size = arm_size(model)
    return size if size > 0 else 1.0


def rotation_floor(model, v, fk_pose: Kernel | None) -> float:
    """The rounding floor of the rotation error theta the kernel computes [rad]: its
    R(q) is the fk_pose block's arithmetic (each entry within the block's running
    error bound b over the domain, kr6gen.verify.bounds), so E = R R_t^T is off by
    at most |dR|_F <= 3 b per entry's row and v by 3 b, plus the products' and
    differences' own rounding, 4 u: theta's floor is 3 b + 4 u; four times that is
    what the iteration is asked to see (the factor covers the iterate's own last
    step, as newton_tol's 4 ulp do)."""
    b = 0.0
    if fk_pose is not None and fk_pose.block is not None:
        from ..model import domain_box
        from ..verify.bounds import domain_bounds, expression_split

        bounds = domain_bounds(fk_pose.block, v, domain_box(model),
                               expression_split(fk_pose.block))
        b = max(bounds[f"T[{4 * i + j}]"] for i in range(3) for j in range(3))
    return 4.0 * (3.0 * b + 4.0 * v.u)


def pose_tolerances(model, v, fk_pose: Kernel | None) -> tuple[float, float]:
    """(tol_p [m], tol_r [rad]) recommended in variant v: tol_p the position Newton's
    (kernels.newton_tol), tol_r its equivalent tol_p / L, at least the rotation
    floor."""
    tp = newton_tol(model, v)
    return tp, max(tp / length_scale(model), rotation_floor(model, v, fk_pose))


def _blocks(model, d, L: float) -> dict[str, Block]:
    """"TJ": the pose (pk[0..11], fk_pose's layout) and the weighted Jacobian A =
    [J_v; L J_w] (Jk[6 n], the geometric_jacobian kernel's layout, its rows 3-5 times
    L) of the iterate, one CSE'd block from the
    same recursive frames (kernels.Derivation; x, sn, cs named as the position Newton
    names them); then the solve's blocks.  One block computes both every iteration,
    the Jacobian wasted on the last: the UR5's 153 operations against 106 for the
    pose and 128 for the Jacobian apart (4 poses and 3 Jacobians, a 2 deg warm
    start's usual run: 612 against 808)."""
    n = model.n
    sy = d.syms
    names = array_names(sy.q, "x")
    names.update({sy.s[j]: f"sn[{j}]" for j in sy.revolute_joints})
    names.update({sy.c[j]: f"cs[{j}]" for j in sy.revolute_joints})
    B = Binder()
    fr = rec.frames(d.ser, B)
    R, p = rec.end_pose(d.ser, B, fr)
    pe = B.vec(p, "pe")
    Jv, Jw = rec.jacobian(d.ser, B, fr, pe)
    outs = [(f"pk[{4 * i + j}]", R[i, j] if j < 3 else pe[i]) for i in range(3) for j in range(4)]
    outs += [(f"Jk[{n * i + k}]", Jv[k][i]) for i in range(3) for k in range(n)]
    wl = sp.Float(L, 17)
    outs += [(f"Jk[{n * (i + 3) + k}]", wl * Jw[k][i]) for i in range(3) for k in range(n)]
    return {"TJ": build_block(outs, names, defs=B.defs), **solve_blocks(n)}


def ldl_measured(A: list, b: list, x: list[str], tag: str) -> tuple[list, list, list, object]:
    """x = A^-1 b for a symmetric positive definite A (packed lower triangle, as
    kr6gen.derive.linalg.ldl_solve) by L diag(d) L^T with the pivots' reciprocals
    r_i = 1 / d_i (one division per pivot instead of one per entry of L: the
    divisions were the iteration's critical path), and tr(A^-1) from the same
    factors: with X = L^-1 (unit lower triangular, X_ij = -(l_ij + sum_{j<k<i}
    l_ik X_kj)), A^-1 = X^T diag(r) X and

        tr(A^-1) = sum_k r_k (1 + sum_{i<k} X_ki^2),

    so lambda_min(A) >= 1 / tr(A^-1) >= lambda_min(A) / m (m the size): a lower
    bound on sigma_min(J)^2 of A = J J^T within a factor m of it.  Returns
    (temporaries, outputs x, pivots d_i, tr(A^-1) node)."""
    m = len(b)
    temps = []

    def T(name, e):
        if e[0] in ("var", "const"):
            return e
        full = f"{tag}{name}"
        temps.append((full, e))
        return linalg.var(full)

    one = ("const", 1.0)
    d, r, Lf, W = [None] * m, [None] * m, {}, {}
    for i in range(m):
        for j in range(i):
            w = A[linalg.packed(i, j)]
            for k in range(j):
                w = linalg.sub(w, linalg.mul(Lf[i, k], W[j, k]))
            W[i, j] = T(f"w{i}{j}", w)
            Lf[i, j] = T(f"l{i}{j}", linalg.mul(W[i, j], r[j]))
        di = A[linalg.packed(i, i)]
        for k in range(i):
            di = linalg.sub(di, linalg.mul(W[i, k], Lf[i, k]))
        d[i] = T(f"d{i}", di)
        r[i] = T(f"r{i}", linalg.div(one, d[i]))
    y = [None] * m
    for i in range(m):
        yi = b[i]
        for k in range(i):
            yi = linalg.sub(yi, linalg.mul(Lf[i, k], y[k]))
        y[i] = T(f"y{i}", yi)
    xs = [None] * m
    for i in reversed(range(m)):
        xi = linalg.mul(y[i], r[i])
        for k in range(i + 1, m):
            xi = linalg.sub(xi, linalg.mul(Lf[k, i], xs[k]))
        xs[i] = T(f"x{i}", xi)
    X = {}
    for j in range(m):
        for i in range(j + 1, m):
            acc = Lf[i, j]
            for k in range(j + 1, i):
                acc = linalg.add(acc, linalg.mul(Lf[i, k], X[k, j]))
            X[i, j] = T(f"v{i}{j}", ("neg", acc))
    tr = linalg.ZERO
    for k in range(m):
        row = one
        for i in range(k):
            row = linalg.add(row, linalg.mul(X[k, i], X[k, i]))
        tr = linalg.add(tr, linalg.mul(r[k], row) if row != one else r[k])
    return temps, xs, d, tr


def solve_blocks(n: int) -> dict[str, Block]:
    """The step's blocks for the weighted 6 x n Jacobian A in Jk (row-major): "gram"
    writes G = A A^T (packed) and frob = tr G = |A|_F^2; "step" solves (G + lam2 I)
    y = f by L diag(d) L^T (ldl_measured) and writes dq = A^T y, the pivots
    piv[i], the diagonal pref[i] = G_ii + lam2 they are tested against, and
    tinv = tr((G + lam2 I)^-1)."""
    a = {(i, k): linalg.var(f"Jk[{n * i + k}]") for i in range(M) for k in range(n)}
    G = []
    for i in range(M):
        for j in range(i + 1):
            acc = linalg.ZERO
            for k in range(n):
                acc = linalg.add(acc, linalg.mul(a[i, k], a[j, k]))
            G.append(acc)
    frob = linalg.ZERO
    for i in range(M):
        frob = linalg.add(frob, linalg.var(f"G[{linalg.packed(i, i)}]"))
    gram = Block(temps=(), outputs=tuple([(f"G[{r}]", g) for r, g in enumerate(G)]
                                         + [("frob", frob)]))
    lam2 = linalg.var("lam2")
    Mx, T2 = [], []
    for i in range(M):
        for j in range(i + 1):
            g = linalg.var(f"G[{linalg.packed(i, j)}]")
            if i == j:
                T2.append((f"sm{i}", linalg.add(g, lam2)))
                g = linalg.var(f"sm{i}")
            Mx.append(g)
    temps, ys, d, tr = ldl_measured(Mx, [linalg.var(f"f[{i}]") for i in range(M)],
                                    [f"sy{i}" for i in range(M)], "sl_")
    outs = []
    for k in range(n):
        acc = linalg.ZERO
        for i in range(M):
            acc = linalg.add(acc, linalg.mul(a[i, k], ys[i]))
        outs.append((f"dq[{k}]", acc))
    outs += [(f"piv[{i}]", d[i]) for i in range(M)]
    outs += [(f"pref[{i}]", Mx[linalg.packed(i, i)]) for i in range(M)]
    outs.append(("tinv", tr))
    return {"gram": gram, "step": Block(temps=tuple(T2 + temps), outputs=tuple(outs))}


def pose_newton_kernels(model, d, kernels) -> list[Kernel]:
    """[ik_pose_newton] for a chain of 6 or more joints, else [].  `d`: the
    kernels.Derivation of the model; `kernels`: the kinematics kernels already
    built (fk_pose's block gives the rotation floor of the recommended tol_r)."""
    n = model.n
    if n < MIN_JOINTS:
        return []
    fk = next((k for k in kernels if k.name == "fk_pose"), None)
    L = length_scale(model)
    ns = model.newton
    consts = {"MAX_STEP": ns.max_step, "SIGMA_D2": ns.sigma_damping ** 2,
              "LAMBDA_MAX2": ns.lambda_max ** 2, "INV_F_DAMP2": 1.0 / ns.damping_residual ** 2,
              "WL": L, "ORTHO_TOL_F64": ORTHO_TOL["f64"], "ORTHO_TOL_F32": ORTHO_TOL["f32"]}
    if not all(j.revolute for j in model.joints):
        consts.update({"INV_MAX_STEP": 1.0 / ns.max_step, "INV_MAX_STEP_M": 1.0 / ns.max_step_m})
    for i, j in enumerate(model.joints):
        consts[f"LO{i}"], consts[f"HI{i}"] = j.lower, j.upper
    tol_cache: dict = {}

    def tols(v):
        if v.name not in tol_cache:
            tol_cache[v.name] = pose_tolerances(model, v, fk)
        return tol_cache[v.name]

    P = model.prefix.upper()
    doc = [
        "Damped least squares on the end frame's position and orientation, from q_init:",
        "  f_p = p(q) - p_t [m];  f_r = L log(R(q) R_t^T) [m], the rotation vector (axis",
        "  times the angle theta in [0, pi], base frame) of R(q) R_t^T, weighted by",
        f"  L = {L:.6g} m (the arm's size: one radian weighs as L metres);",
        "  A = [J_v; L J_w] (the geometric Jacobian, base frame);",
        "  q <- q - a A^T (A A^T + lambda^2 I)^-1 f  (6x6 L diag(d) L^T; the exact Newton step"
        + (" A^-1 f" if n == 6 else ", minimum norm,") + " when lambda = 0).",
        "The rotation vector is exact for every theta (the axis from the symmetric part",
        "of R(q) R_t^T beyond 90 deg), so the error never vanishes before theta does.",
        "Near singular A (sigma = 1 / sqrt(tr(G^-1)) < sigma_d, G = A A^T, a lower bound on",
        "sigma_min(A) within a factor sqrt 6, from the solve's factors) lambda^2 = w lambda_max^2 (1 -",
        "(sigma/sigma_d)^2), w = min(1, |f|^2 / f_damp^2) (the damping fades with the",
        f"residual); each joint's step is capped (the model's [ik_newton]: sigma_d = {ns.sigma_damping:g} m,",
        f"lambda_max = {ns.lambda_max:g} m, f_damp = {ns.damping_residual:g} m, "
        f"{math.degrees(ns.max_step):g} deg"
        + (f", {ns.max_step_m:g} m" if not all(j.revolute for j in model.joints) else "")
        + " per step).",
        "Stopping rule: |f_p| <= tol_p [m] and theta <= tol_r [rad], both computed in this",
        "variant's arithmetic with the fk_pose kernel's rounding; after max_iter",
        "iterations (or a non-finite residual) E_NOT_CONVERGED with the best iterate",
        "(smallest |f|^2 = |f_p|^2 + L^2 theta^2) in q.",
        "The iteration is unconstrained. A solution with an angle outside its joint limits",
        "has its angles moved by 2 pi towards the limits (into them where a representative",
        "lies there; else to the one nearest them) and the errors tested there, iterating",
        "on if needed; should that not converge within max_iter, the solution found first",
        "stands. An angle left outside its limits sets the LIMITS flag (status > 0, still",
        "success).",
        "*iterations = number of steps taken; iterations may be NULL. E_INPUT (q = q_init,",
        "or 0 when q_init is not finite; *iterations = 0) for a non-finite pose, tol_p or",
        "tol_r, tol_p < 0, tol_r < 0, max_iter < 0, or a pose whose R is not a rotation",
        f"(an entry of R R^T - I beyond {P}_IK_POSE_NEWTON_ORTHO_TOL, or det R < 0: a",
        "reflection). R is used as given: a",
        "rotation with rounding errors is served (theta is measured from the skew part",
        "and the trace, which see R's nearest rotation to first order).",
        "Never writes NaN or Inf."]
    k = Kernel(
        KERNEL, "ik", "pose Newton inverse kinematics (damped least squares, position and "
                      "orientation)",
        doc,
        [Arg("pose", 12, "target [R | p], 3x4 row-major as fk_pose writes it (R a rotation, "
                         "p in m)"),
         Arg("q_init", n, "initial joint positions [rad or m]"),
         Arg("tol_p", 1, "stopping rule: |p(q) - p_t| <= tol_p [m]", pointer=False),
         Arg("tol_r", 1, "stopping rule: angle of R(q) R_t^T <= tol_r [rad]", pointer=False),
         Arg("max_iter", 1, "iteration cap", ctype="int", pointer=False),
         Arg("q", n, "joint positions [rad or m]", out=True),
         Arg("iterations", 1, "steps taken", out=True, ctype="int")],
        returns_status=True, statuses=["OK", "LIMITS", "E_NOT_CONVERGED", "E_INPUT"],
        template=TEMPLATE, blocks=_blocks(model, d, L), consts=consts,
        defines={
            "IK_POSE_NEWTON_TOL_P": (lambda v: tols(v)[0], False,
                                     "recommended tol_p [m]: as IK_NEWTON_TOL"),
            "IK_POSE_NEWTON_TOL_R": (lambda v: tols(v)[1], False,
                                     "recommended tol_r [rad]: tol_p / L, at least 4 (3 b + 4 u), "
                                     "b the fk_pose bound on R's entries"),
            "IK_POSE_NEWTON_MAX_ITER": (lambda v: ns.max_iterations, True,
                                        "recommended max_iter (model file)"),
            "IK_POSE_NEWTON_LENGTH": (lambda v: L, False,
                                      "L [m], the orientation error's weight (arm size)"),
            "IK_POSE_NEWTON_ORTHO_TOL": (lambda v: ORTHO_TOL.get(v.name, ORTHO_TOL["f32"]),
                                         False, "largest |R R^T - I| entry accepted")})
    return [k]


# -- references (numpy), for the checks and the tests ------------------------------


def rotation_error(R: np.ndarray, Rt: np.ndarray) -> float:
    """The angle of R Rt^T [rad], in double (arccos-free: atan2 of the skew part's
    norm and the trace)."""
    E = R @ Rt.T
    v = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    return float(math.atan2(np.linalg.norm(v), 0.5 * (np.trace(E) - 1.0)))
