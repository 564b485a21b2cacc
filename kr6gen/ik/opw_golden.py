"""Golden vectors of the six-axis closed form (ik_pose_all, ik_pose) for the
pure-C runner (c_tests/runner.c, check_pose).

Each case is a target pose per variant (f64: the pose in double; f32: the
same pose rounded to float, which the f32 kernel receives) and q_prev
(float32 numbers, exact in both variants).  The expected solutions, statuses
and count come from kr6gen.ik.opw.OPWSolver in mpmath at 50 digits with the
chain's exact parameters and the variant's bands, on the very target the
kernel receives.  The runner holds, per solution:

* its status equal to the expected one;
* E_UNREACHABLE: q == q_prev exactly;
* status >= 0: the FK residual (its own FK in double, fk_ref) within
  pos_tol [m] and rot_tol [rad]: 1.01 (the kernel's bound for that status,
  kr6gen.ik.opw.fk_bound, for the target's own distance from orthonormal,
  + the runner's FK rounding: KR6G_FK_ERROR for the position,
  10 K_R 2^-53 for the orientation, K_R the chain's rotation factors, as
  kr6gen.golden.fk_table_error derives it: 9.001 u per rotation);
* where the solution is regular (no flag but LIMITS) and sigma_min of the
  geometric Jacobian at the expected q is large enough that the bound below
  stays under 1e-3 rad: |q - q_expected|_2 <= ang_tol = 2 |e| / sigma_min(J),
  |e| = |(pos bound, rot bound)|: a first-order perturbation bound (the
  kernel's q reproduces the target within e; J's inverse maps that to the
  angles), the factor 2 covering the second-order terms, which are below
  |e| / sigma_min times 1e-3 there; a singular solution's angles are not
  compared (only its FK), since there they are not a function of the pose;

and for ik_pose, the expected nearest solution: ik_pose returns its status
and exactly ik_pose_all's angles of it, or of a solution of the same posture
(within SAME_POSTURE: elbow up and down coincide on a reach boundary, and
which of the two rounding makes nearer is not defined); E_UNREACHABLE and
q == q_prev when there is none.  Input errors: every status E_INPUT, q == q_prev (mode 1)
or q == 0 for a non-finite q_prev (mode 2)."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import sympy as sp

from . import opw

DPS = 50
ANG_MAX = 1e-3  # above this first-order bound the angles are not compared
# distinct solutions of one pose differ by far more than this; coincident ones (elbow
# up and down on a reach boundary) by their rounding only
SAME_POSTURE = 1e-3


def _mp_matrix(M) -> list:
    return [[mpmath.mpf(str(sp.N(M[i, k], DPS + 10))) for k in range(4)] for i in range(4)]


class ExactFK:
    """The chain's end frame at q in mpmath, from its exact constant transforms."""

    def __init__(self, ch):
        with mpmath.workdps(DPS):
            self.C = [_mp_matrix(J.C) for J in ch.joints]
            self.end = _mp_matrix(ch.end)
        self.ax = [(J.axis, J.sign) for J in ch.joints]

    def __call__(self, q) -> list:
        with mpmath.workdps(DPS):
            T = mpmath.eye(4)
            for j, (axis, sign) in enumerate(self.ax):
                x = mpmath.mpf(float(q[j]))
                c, s = mpmath.cos(x), sign * mpmath.sin(x)
                M = mpmath.eye(4)
                i, k = [(1, 2), (2, 0), (0, 1)][axis]
                M[i, i], M[i, k], M[k, i], M[k, k] = c, -s, s, c
                T = T * mpmath.matrix(self.C[j]) * M
            return T * mpmath.matrix(self.end)


def _ortho_err(R) -> float:
    R = np.asarray(R, float).reshape(3, 3)
    return float(np.max(np.abs(R.T @ R - np.eye(3))))


def _sigma_min(fk: opw.ChainFK, q) -> float:
    """sigma_min of the geometric Jacobian (rows: linear velocity [m], angular
    velocity) at q, by central differences of the chain's FK in double
    (opw.ChainFK.jacobian: a relative error near 1e-8, far below the factor 2 of
    ang_tol)."""
    return float(np.linalg.svd(fk.jacobian(q), compute_uv=False)[-1])


def _f32(x) -> float:
    return float(np.float32(x))


def _beside(q) -> list:
    """q_prev 0.01 rad beside q on every joint: a flipped wrist's q4 and q6 lie pi
    from the unflipped ones, so with q_prev = q both of their 2 pi representatives
    would be equally near q_prev and rounding would pick one; 0.01 rad off that tie,
    the kernel's choice is the exact one's."""
    return [_f32(x + 0.01) for x in q]


def special_configurations(params: opw.OPWParams, lo, hi) -> list[tuple[str, list]]:
    """(what, q) of the edge poses, q as float32 numbers inside the limits: the
    wrist singular (theta5 = 0), the wrist centre on joint 1's axis (shoulder
    singular: the arm's x = a1 + c2 sin t2 + k sin(t2 + t3 + phi3) = 0), the
    stretched elbow (t3 + phi3 = 0)."""
    sg, o = params.signs, params.offsets
    mid = [0.5 * (a + b) for a, b in zip(lo, hi)]

    def q_of(theta, j):  # the joint angle of theta_j
        return (theta - o[j]) * sg[j]

    out = []
    q = [_f32(x) for x in (0.3, mid[1] + 0.2, mid[2] - 0.1, 0.7, 0.0, -0.4)]
    q[4] = _f32(q_of(0.0, 4))
    out.append(("wrist singular (theta5 = 0)", q))
    # the stretched elbow: theta3 = -phi3
    phi3 = math.atan2(params.a2, params.c3)
    q = [_f32(x) for x in (-0.5, mid[1] - 0.3, q_of(-phi3, 2), 0.4, 0.6, 0.2)]
    out.append(("stretched elbow", q))
    # the shoulder singular: choose t2, solve sin(t2 + t3 + phi3) = -(a1 + c2 sin t2) / k
    for t2 in np.linspace(-1.2, 1.2, 49):
        s = -(params.a1 + params.c2 * math.sin(t2)) / params.k
        if abs(s) > 0.99:
            continue
        for t23 in (math.asin(s), math.pi - math.asin(s)):
            t3 = t23 - t2 - phi3
            q = [0.2, q_of(t2, 1), q_of(t3, 2), 0.5, 0.8, -0.3]
            q = [_f32(x) for x in q]
            if all(a <= x <= b for a, x, b in zip(lo, q, hi)):
                out.append(("wrist centre on joint 1's axis (shoulder singular)", q))
                break
        else:
            continue
        break
    return [(w, q) for w, q in out if all(a <= x <= b for a, x, b in zip(lo, q, hi))]


def pose_cases(ks, variants, fk_error: float, n_random: int = 20, seed: int = 19) -> list[dict]:
    """The golden cases of ks's closed form (ks.solved["ik_pose_all"]); variants:
    the (f64, f32) FloatVariants, in the golden header's order."""
    det = ks.solved["ik_pose_all"]
    P, m = det.params, ks.model
    lo = [j.lower for j in m.joints]
    hi = [j.upper for j in m.joints]
    vm = [j.max_speed for j in m.joints]
    efk, nfk = ExactFK(ks.serial), opw.ChainFK(ks.serial)
    k_rot = sum(1 for f in m.chain if f.joint is not None or f.kind[0] == "R")
    rot_ref = 10.0 * k_rot * 2.0 ** -53
    solvers = [opw.OPWSolver(P, lo, hi, vm, opw.resolution(v, P), exact=True, dps=DPS)
               for v in variants]
    rng = np.random.default_rng(seed)
    configs = []
    for i in range(n_random):
        # inside the limits by 2% of each range: no solution on a limit's edge
        q = [_f32(rng.uniform(a + 0.02 * (b - a), b - 0.02 * (b - a))) for a, b in zip(lo, hi)]
        configs.append((f"random configuration {i + 1}", q, _beside(q), None))
    for what, q in special_configurations(P, lo, hi):
        configs.append((what, q, _beside(q), None))
    q0 = configs[0][1]
    # q_prev 30 deg from the generating q on every joint: the 2 pi selection and the
    # nearest solution follow q_prev, not the pose's generator
    configs.append(("q_prev 30 deg away", q0, [_f32(x + math.radians(30)) for x in q0], None))
    configs.append(("target 2 m beyond the reach", q0, _beside(q0), "far"))
    configs.append(("p[1] NaN", q0, _beside(q0), "nan_p"))
    configs.append(("R scaled by 1.001 (not orthonormal)", q0, _beside(q0), "scaled"))
    configs.append(("q_prev[2] +Inf", q0, _beside(q0), "inf_qprev"))
    cases = []
    for what, q, qp, kind in configs:
        if what.startswith("wrist centre"):
            d = opw.conditioning(P, q)["shoulder"]
            what = f"wrist centre {d:.1e} m from joint 1's axis (shoulder singular)"
        with mpmath.workdps(DPS):
            T = efk(q)
            R_ex = [T[i, k] for i in range(3) for k in range(3)]
            p_ex = [T[i, 3] for i in range(3)]
        R64 = [float(x) for x in R_ex]
        p64 = [float(x) for x in p_ex]
        if kind == "far":
            d = np.array(p64) / np.linalg.norm(p64)
            p64 = [float(x) for x in np.array(p64) + 2.0 * d]
        if kind == "scaled":
            R64 = [1.001 * x for x in R64]
        targets = [(R64, p64), ([_f32(x) for x in R64], [_f32(x) for x in p64])]
        c = {"what": what, "q_prev": list(qp), "R": [], "p": [], "count": [], "status": [],
             "q": [], "ang_tol": [], "pos_tol": [], "rot_tol": [], "nearest": [], "nearest_status": [], "mode": 0,
             "poison": [0, 0, 0]}
        if kind == "nan_p":
            c["poison"], c["mode"] = [2, 1, 1], 1
        elif kind == "inf_qprev":
            c["poison"], c["mode"] = [3, 2, 2], 2
        elif kind == "scaled":
            c["mode"] = 1
        for vi, (v, (R, p)) in enumerate(zip(variants, targets)):
            c["R"].append(R)
            c["p"].append(p)
            if c["mode"] != 0:
                E = opw.STATUS["E_INPUT"]
                c["count"].append(E)
                c["status"].append([E] * 8)
                c["q"].append([[0.0] * 6 for _ in range(8)])
                c["ang_tol"].append([-1.0] * 8)
                c["pos_tol"].append([0.0] * 8)
                c["rot_tol"].append([0.0] * 8)
                c["nearest"].append(0)
                c["nearest_status"].append(E)
                continue
            S = solvers[vi]
            sol = S.solve(R, p, qp)
            qs = [[float(x) for x in sol.q[i]] for i in range(8)]
            oe = _ortho_err(R)
            angs, pts, rts = [], [], []
            for i in range(8):
                s = sol.status[i]
                if s < 0:
                    angs.append(-1.0)
                    pts.append(0.0)
                    rts.append(0.0)
                    continue
                bp, br = opw.fk_bound(P, v, s, opw.resolution(v, P), ortho_err=oe)
                pts.append(1.01 * (bp + fk_error))
                rts.append(1.01 * (br + rot_ref))
                regular = (s & ~opw.STATUS["LIMITS"]) == 0
                sm = _sigma_min(nfk, qs[i]) if regular else 0.0
                e = math.hypot(bp, br)
                angs.append(2.0 * e / sm if regular and sm > 0 and 2.0 * e / sm <= ANG_MAX
                            else -1.0)
            st_n, q_n = S.nearest(R, p, qp)
            near = 0
            if st_n != opw.STATUS["E_UNREACHABLE"]:
                # the nearest solution and those of the same posture: on a reach
                # boundary elbow up and down coincide (within the rounding, far below
                # SAME_POSTURE), and the kernel may pick either
                for i in range(8):
                    if sol.status[i] == st_n and max(abs(float(a - b)) for a, b in
                                                     zip(sol.q[i], q_n)) <= SAME_POSTURE:
                        near |= 1 << i
            c["count"].append(int(sol.count))
            c["status"].append([int(x) for x in sol.status])
            c["q"].append(qs)
            c["ang_tol"].append(angs)
            c["pos_tol"].append(pts)
            c["rot_tol"].append(rts)
            c["nearest"].append(near)
            c["nearest_status"].append(int(st_n))
        cases.append(c)
    return cases


def table_lines(ks, variants, fk_error: float, low: str, G: str, lit, tarr, iarr, cstr,
                rows) -> list[str]:
    """The golden header's pose table (C89), as kr6gen.golden.render writes its
    others; lit, tarr, iarr, cstr, rows: its printers."""
    cases = pose_cases(ks, variants, fk_error)

    def arr(xs):
        return "{" + ", ".join(lit(x) for x in xs) + "}"

    def tol_or_minus(xs):
        return "{" + ", ".join("-1.0" if x < 0 else tarr([x])[1:-1] for x in xs) + "}"

    def pair(f, per=arr):
        return "{" + ", ".join(per(x) for x in f) + "}"

    out = []
    body = []
    for c in cases:
        body.append("{" + ", ".join([
            pair(c["R"]), pair(c["p"]), arr(c["q_prev"]), iarr(c["count"]),
            pair(c["status"], iarr),
            "{" + ", ".join(pair(qv) for qv in c["q"]) + "}",
            pair(c["ang_tol"], tol_or_minus), pair(c["pos_tol"], tarr),
            pair(c["rot_tol"], tarr), iarr(c["nearest"]), iarr(c["nearest_status"]),
            str(c["mode"]),
            iarr(c["poison"]), cstr(c["what"])]) + "}")
    out.append("/* closed-form pose IK (ik_pose_all, ik_pose; kr6gen/ik/opw_golden.py). R, p, "
               "count, status, q, tolerances and nearest per variant; per solution: status; "
               "E_UNREACHABLE: q == q_prev; status >= 0: FK residual <= pos_tol [m] and "
               "rot_tol [rad], |q - q_exp|_2 <= ang_tol [rad] where ang_tol >= 0 (regular "
               "solutions); ik_pose: status nearest_status, exactly the angles of one of the solutions "
               "whose bit is set in nearest[v] (0: none, q == q_prev). mode 1: input error, every status E_INPUT, "
               "q == q_prev; mode 2: the same with q == 0 */")
    out.append("typedef struct {")
    for decl in ["double R[2][9]", "double p[2][3]", "double q_prev[6]", "int count[2]",
                 "int status[2][8]", "double q[2][8][6]", "double ang_tol[2][8]",
                 "double pos_tol[2][8]", "double rot_tol[2][8]", "int nearest[2]",
                 "int nearest_status[2]", "int mode",
                 "int poison[3]", "const char *what"]:
        out.append(f"    {decl};")
    out.append(f"}} {low}_pose_case;")
    out.append(f"#define {G}_N_POSE {len(cases)}")
    out.append(f"static const {low}_pose_case {low}_pose_cases[{G}_N_POSE] = {{")
    out.extend(rows(body))
    out.append("};")
    out.append("")
    return out
