"""Golden vectors of the pose Newton IK (ik_pose_newton) for the pure-C runner
(c_tests/runner.c, check_pose_newton), for arms of exactly six joints: there
the pose determines q locally, so a converged solve is held to its angles as
well as to its residual.  (For seven or more joints the solutions near q_init
form a manifold; the golden header leaves the kernel out for them, and
`kr6gen check` holds its residuals.)

Each case: the target pose per variant ([R | p] as fk_pose writes it; f64
the chain's exact FK of q_true rounded to double, f32 that rounded to
float: what each kernel receives), q_init (float32 numbers), the header's
recommended tol_p and tol_r per variant (kr6gen.ik.pose_newton
.pose_tolerances), max_iter the model's.  Mode 0, converged: status OK,
1 <= iterations <= max_iter and, with the runner's own FK in double,

  position |p(q) - p_t| <= pos_tol = 1.01 (tol_p + B_p + FK_ERROR)
  rotation theta(R_t^T R(q)) <= rot_tol = 1.01 (tol_r + 3 B_R + 4 u + 3 sqrt(3) e_u
                                              + 10 K_R 2^-53)
  angles   |q - q_true|_2 <= ang_tol = 2 |(pos_tol + e_p, L (rot_tol + e_u))|_2
                                       / sigma_min(A(q_true))

B_p, B_R: the fk_pose kernel's running error bounds at q_true in the variant
(the solution lies within ang_tol of q_true, where they differ by a relative
1e-6 at most, inside the factor 1.01); e_p, e_u: the target's rounding to the
variant (0 in f64; u |p_t| and u per entry of R_t in f32), which moves the
solution away from q_true; 10 K_R 2^-53 the runner's FK's orientation
rounding (kr6gen.golden.fk_table_error: 9.001 u per rotation factor); A = [J_v;
L J_w] the kernel's weighted Jacobian, L its length scale; the factor 2 covers
the second-order terms (|f| / sigma_min below 1e-6 here).  The q_true are
drawn where sigma_min(A) >= 2 sigma_d (no damping: a plain Newton run).
Mode 1, not converged (a target 2 m beyond the reach): E_NOT_CONVERGED,
iterations <= max_iter, finite q.  Mode 2, input error: E_INPUT, q == q_init,
iterations == 0; mode 3 (q_init not finite): E_INPUT, q == 0."""

from __future__ import annotations

import math

import numpy as np

from ..kernels import STATUS
from ..verify.bounds import evaluate_block
from . import opw
from .opw_golden import ExactFK, _f32
from .pose_newton import KERNEL, length_scale, pose_tolerances


def newton_cases(ks, variants, fk_error: float, n_random: int = 12, seed: int = 41) -> list[dict]:
    m = ks.model
    n = m.n
    fkk = next(k for k in ks.kernels if k.name == "fk_pose")
    L = length_scale(m)
    # each variant's tolerances as its type holds them (the f32 kernel takes floats)
    tols = [tuple(x if v.name == "f64" else _f32(x) for x in pose_tolerances(m, v, fkk))
            for v in variants]
    efk, nfk = ExactFK(ks.serial), opw.ChainFK(ks.serial)
    k_rot = sum(1 for f in m.chain if f.joint is not None or f.kind[0] == "R")
    rot_ref = 10.0 * k_rot * 2.0 ** -53
    rng = np.random.default_rng(seed)
    lo = np.array([j.lower for j in m.joints])
    hi = np.array([j.upper for j in m.joints])
    margin = 0.05 * (hi - lo)
    configs = []
    draws = 0
    while len(configs) < n_random and draws < 2000:
        draws += 1
        q = [_f32(x) for x in rng.uniform(lo + margin, hi - margin)]
        if np.linalg.svd(nfk.jacobian(q, L), compute_uv=False)[-1] < \
                2.0 * m.newton.sigma_damping:
            continue
        step = np.radians(2.0) * rng.choice([-1.0, 1.0], n)
        configs.append((f"2 deg warm start {len(configs) + 1}", q, [_f32(x) for x in np.array(q) + step],
                        0))
    if configs:
        q0, qi0 = configs[0][1], configs[0][2]
    else:  # no draw is regular enough for a plain Newton run: the input cases alone
        q0 = [_f32(x) for x in 0.5 * (lo + hi)]
        qi0 = [_f32(x + np.radians(2.0)) for x in q0]
    configs += [("target 2 m beyond the reach", q0, qi0, 1), ("pose[5] NaN", q0, qi0, 2),
                ("R scaled by 1.01 (not a rotation)", q0, qi0, 2),
                ("tol_p negative", q0, qi0, 2), ("q_init[1] -Inf", q0, qi0, 3)]
    cases = []
    for what, q, qi, mode in configs:
        T = efk(q)
        pose64 = [float(T[i, k]) for i in range(3) for k in range(4)]
        if what.startswith("target 2 m"):
            p = np.array(pose64)[[3, 7, 11]]
            p = p + 2.0 * p / np.linalg.norm(p)
            for i, x in zip((3, 7, 11), p):
                pose64[i] = float(x)
        if what.startswith("R scaled"):
            pose64 = [1.01 * x if i % 4 != 3 else x for i, x in enumerate(pose64)]
        poses = [pose64, [_f32(x) for x in pose64]]
        c = {"what": what, "q_init": list(qi), "pose": poses, "mode": mode,
             "tol_p": [t[0] for t in tols], "tol_r": [t[1] for t in tols],
             "max_iter": m.newton.max_iterations, "status": [], "q": list(q),
             "pos_tol": [], "rot_tol": [], "ang_tol": [], "poison": [0, 0, 0]}
        if what.startswith("pose[5]"):
            c["poison"] = [1, 5, 1]
        if what.startswith("q_init[1]"):
            c["poison"] = [2, 1, 3]
        if what.startswith("tol_p"):
            c["tol_p"] = [-t[0] for t in tols]
        codes = {name: value for name, value, _ in STATUS}
        for vi, v in enumerate(variants):
            c["status"].append(codes["OK"] if mode == 0 else codes["E_NOT_CONVERGED"]
                               if mode == 1 else codes["E_INPUT"])
            if mode != 0:
                c["pos_tol"].append(0.0)
                c["rot_tol"].append(0.0)
                c["ang_tol"].append(0.0)
                continue
            dtype = np.float64 if v.name == "f64" else v.np_dtype
            env = {f"q[{i}]": np.asarray([q[i]], dtype) for i in range(n)}
            b = evaluate_block(fkk.block, v, env, dtype=dtype)
            e = np.array([float(np.max(b[f"T[{i}]"][1])) for i in range(12)])
            Bp = math.sqrt(float(np.sum(e[[3, 7, 11]] ** 2)))
            BR = float(np.max(e[[0, 1, 2, 4, 5, 6, 8, 9, 10]]))
            eu = 0.0 if v.name == "f64" else v.u
            ep = 0.0 if v.name == "f64" else v.u * float(np.linalg.norm(
                np.array(pose64)[[3, 7, 11]]))
            pt = 1.01 * (tols[vi][0] + Bp + fk_error)
            rt = 1.01 * (tols[vi][1] + 3 * BR + 4 * v.u + 3 * math.sqrt(3) * eu + rot_ref)
            sm = float(np.linalg.svd(nfk.jacobian(q, L), compute_uv=False)[-1])
            c["pos_tol"].append(pt)
            c["rot_tol"].append(rt)
            c["ang_tol"].append(2.0 * math.hypot(pt + ep, L * (rt + eu)) / sm)
        cases.append(c)
    return cases


def table_lines(ks, variants, fk_error: float, low: str, G: str, lit, tarr, iarr, cstr,
                rows) -> list[str]:
    """The golden header's pose Newton table (C89)."""
    cases = newton_cases(ks, variants, fk_error)
    n = ks.model.n

    def arr(xs):
        return "{" + ", ".join(lit(x) for x in xs) + "}"

    body = []
    for c in cases:
        body.append("{" + ", ".join([
            "{" + ", ".join(arr(p) for p in c["pose"]) + "}", arr(c["q_init"]),
            arr(c["tol_p"]), arr(c["tol_r"]), str(c["max_iter"]), iarr(c["status"]),
            str(c["mode"]), arr(c["q"]), tarr(c["pos_tol"]), tarr(c["rot_tol"]),
            tarr(c["ang_tol"]), iarr(c["poison"]), cstr(c["what"])]) + "}")
    out = ["/* pose Newton IK (ik_pose_newton; kr6gen/ik/pose_newton_golden.py). pose, tol_p, "
           "tol_r, status and tolerances per variant; mode 0 converged: status, 1 <= "
           "iterations <= max_iter, FK residual <= pos_tol [m] and rot_tol [rad], "
           "|q - q_true|_2 <= ang_tol [rad]; 1 not converged: status, iterations <= "
           "max_iter, finite q; 2 input error: status, q == q_init, iterations == 0; "
           "3: status, q == 0 */",
           "typedef struct {"]
    for decl in ["double pose[2][12]", f"double q_init[{n}]", "double tol_p[2]",
                 "double tol_r[2]", "int max_iter", "int status[2]", "int mode",
                 f"double q[{n}]", "double pos_tol[2]", "double rot_tol[2]",
                 "double ang_tol[2]", "int poison[3]", "const char *what"]:
        out.append(f"    {decl};")
    out.append(f"}} {low}_pose_newton_case;")
    out.append(f"#define {G}_N_POSE_NEWTON {len(cases)}")
    out.append(f"static const {low}_pose_newton_case {low}_pose_newton_cases"
               f"[{G}_N_POSE_NEWTON] = {{")
    out.extend(rows(body))
    out.append("};")
    out.append("")
    assert KERNEL == "ik_pose_newton"
    return out
