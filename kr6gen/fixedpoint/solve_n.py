"""Fixed-point joint velocities of an arm with n != 3 joints (3 x n position Jacobian).

kr6gen.fixedpoint.solve lowers the square case (n = 3); this module serves every
other n from 1 to 7 with the float variants' solution (kr6gen.derive.linalg):

    n > 3:  qd = J^+ v = J^T (J J^T)^-1 v    (the minimum-norm solution)
    n < 3:  qd = J^+ v = (J^T J)^-1 J^T v    (the least-squares solution)

where J is regular enough, and else the damped least-squares solution with the
DAMPED flag, with the float variants' damping law lambda^2 = w lambda_max^2 (1 - r^2),
r = sigma / sigma_d.  One solver serves both (kr6gen.fixedpoint.dls.make_dls_n: Givens
QR, lambda = 0 on the regular branch), so both are backward stable; J comes from the
jacobian block, lowered with the range analysis (its formats and error bounds).

The regular test.  The float variants test sigma = sqrt(det G / |adj G|_F) (G = J J^T
for n > 3, J^T J for n < 3); the fixed variant, as for n = 3 (2 |det J| >= sigma_d
|J|_F^2), tests a lower bound of sigma_min(J) with |J|_F in the denominator, from the
factor R of the QR of J itself (first pass, lambda = 0; R has J's singular values, up
to the QR's backward error), with m = min(n, 3):

    sigma = (m - 1)^((m - 1) / 2) prod_j R_jj / |R|_F^(m - 1)   (m = 1: sigma = |J|)

a lower bound of sigma_min since the product of the m - 1 other singular values is at
most (|R|_F^2 / (m - 1))^((m - 1) / 2) (AM-GM) and prod_j R_jj = sqrt(det G); for
m = 3 it is the n = 3 test 2 |det| / |.|_F^2 on R.  Evaluated in Q1.30 with a margin
on the safe side, it proves sigma_min(J) >= s = sigma_d (1 - tiny) - |E| where it holds
(kr6gen.fixedpoint.dls.regular_bound_n), and the regular result carries the bound of
that function (the QR's backward error through Wedin's perturbation bound of J^+).
kr6gen.fixedpoint.dls.sigma_fixed states the same sigma from J's singular values
(the checks' oracle of the DAMPED flag).
"""

from __future__ import annotations

import math

import numpy as np

from ..kernels import Arg, Kernel
from .analysis import FixedPointError, Lowering
from .dls import GIVENS_C, ROTT_C, affine_bound_n, make_dls_n, regular_bound_n
from .elementary import TRIG_F, SinCos
from .expr import FxArg, FxKernel, block_vars, clamp_lines, make_inputs, out_format, \
    prune, read_inputs, recount, stmt_lines
from .solve import Ops, V, _arr_name, block_as_temps, jacobian_lowered, lower_named


def v_domain_n(k: Kernel, n: int, intervals: dict, sc: SinCos) -> list[tuple[float, float]]:
    """Interval bound of v = J(q) qd over the (q, qd) domain, J 3 x n (exact values)."""
    blk = k.blocks["jac"]
    args = [Arg("q", n, ""), Arg("qd", n, "")]
    used, angles = block_vars(blk)
    used |= {f"qd[{i}]" for i in range(n)}
    _, vals, nbox, _ = make_inputs(args, intervals, angles, used)
    low = Lowering("joint_velocity (v domain)", vals, sc.bound, TRIG_F, sc.name, nbox)
    low.lower_temps(block_as_temps(blk, _arr_name))
    o = Ops(low)
    out = []
    for i in range(3):
        e = ("const", 0.0)
        for j in range(n):
            e = o.add(e, o.mul(V(f"J_{n * i + j}"), V(f"qd[{j}]")))
        v = lower_named(low, f"v{i}", e)
        out.append((float(np.min(v.lo)), float(np.max(v.hi))))
    return out


def lower_joint_velocity_n(k: Kernel, intervals: dict, sc: SinCos) -> FxKernel:
    """The fixed-point joint_velocity of an n-joint arm, n != 3 (module docstring)."""
    ins = [a for a in k.args if not a.out]
    out_arg = next(a for a in k.args if a.out)
    n = out_arg.size
    if n == 3:
        raise ValueError("n = 3: kr6gen.fixedpoint.solve.lower_joint_velocity")
    m = min(n, 3)
    blk = k.blocks["jac"]
    used, angles = block_vars(blk)
    used |= {f"v[{i}]" for i in range(3)}
    fxargs, vals, nbox, _ = make_inputs(ins, intervals, angles, used)
    _, J0 = jacobian_lowered(k, vals, nbox, sc, None)
    fJ = out_format(J0)
    low, _ = jacobian_lowered(k, vals, nbox, sc, fJ)
    va = next(a for a in fxargs if a.name == "v")
    vmax = [max(abs(lo), abs(hi)) for lo, hi in zip(va.lo, va.hi)]
    jmax = [float(np.max(J0[f"J[{i}]"].mag + J0[f"J[{i}]"].err)) for i in range(3 * n)]
    sd = k.consts["SIGMA_D"]
    dls = make_dls_n(k.name, n, fJ, va.f, vmax, jmax, sd, k.consts["LAMBDA_MAX"], None)
    f = dls.xf
    xmax = dls.xmax
    J_err = [float(np.max(low.env[f"J[{i}]"].err)) for i in range(3 * n)]
    eJ = math.sqrt(sum(e * e for e in J_err))
    try:
        bound, s_reg = regular_bound_n(dls, n, eJ)
    except FixedPointError as e:
        raise FixedPointError(f"kernel {k.name}: {e}") from None
    E = dls.parts["sigma_eff"] - s_reg
    A, B = affine_bound_n(dls.parts, n, E, s_reg)
    oa = FxArg(out_arg.name, n, True, f, out_arg.doc, [-xmax] * n, [xmax] * n,
               bounds=[bound] * n)
    hstmts, live = prune(low.stmts, set())
    head = ["int st = KR6X_OK;", f"int32_t J[{3 * n}];"] + \
        clamp_lines(fxargs, read_inputs(used, live | {"v_0", "v_1", "v_2"})) + \
        stmt_lines(hstmts)
    body = head + [
        "{",
        "    const int32_t vv[3] = {v_0, v_1, v_2};",
        f"    if ({dls.name}(J, vv, w, qd) == 0) {{",
        "        return st;",
        "    }",
        "}",
        "return st | KR6X_DAMPED;"]
    weighted = ["/* kr6x_joint_velocity with the damped branch's weight w in Q1.30 (the kernel: "
                "w = 1) */",
                f"static int kr6x_joint_velocity_w_(const int32_t q[{n}], const int32_t v[3], "
                f"int32_t w, int32_t qd[{n}])", "{"] + ["    " + x for x in body] + ["}"]
    lines = ["return kr6x_joint_velocity_w_(q, v, 1073741824, qd);"]
    kind = "minimum-norm" if n > 3 else "least-squares"
    how = ("Givens QR of [J^T; lambda I] = Q [R; 0], R^T z = v, qd = (Q [z; 0])_1..n"
           if n > 3 else "Givens QR of [J; lambda I] and back substitution")
    sig = {1: "sigma = |J|", 2: "sigma = R_00 R_11 / |R|_F",
           3: "sigma = 2 R_00 R_11 R_22 / |R|_F^2"}[m]
    doc = [f"Joint velocities that move the end frame's origin at v ({kind}: J is 3 x {n}).",
           f"One solver, {how},",
           f"serves both branches. First with lambda = 0: the regular test {sig} >= sigma_d",
           f"(sigma_d = {sd:g} m/rad) on its R, a lower bound of sigma_min(J) (R has J's singular",
           "values), computed in Q1.30 with a margin on the safe side. Where it holds, the",
           f"regular {kind} qd = J^+ v; sigma_min(J) >= {s_reg:.6g} is proven there and the bound",
           "below is on |qd - J^+ v|_2 (the QR's backward error and Wedin's perturbation",
           "bound of J^+: kr6gen.fixedpoint.dls.regular_bound_n), for every v:",
           f"|qd - J^+ v|_2 <= {A:.4g} |v|_2 + {B:.4g} (its value at the v box's largest |v|_2 "
           f"= {dls.parts['V2']:.4g} below). Otherwise the damped",
           f"least-squares solution, lambda^2 = lambda_max^2 (1 - (sigma/sigma_d)^2), lambda_max = "
           f"{k.consts['LAMBDA_MAX']:g},",
           "with the DAMPED flag: no accuracy claim; |qd_i| <= "
           f"{xmax:.4g} always (each component is",
           "saturated there). The damped solution itself obeys it: |qd| <= |v| /",
           f"sqrt(sigma_min(J)^2 + lambda^2), and sigma_min(J)^2 + lambda^2 >= {dls.P:.4g} "
           "(m/rad)^2 =",
           "min(lambda_max, sigma_d)^2."]
    notes = [f"regular branch: sigma_min(J) >= {s_reg:.6g}"]
    fk = FxKernel(k.name, k.brief, doc, fxargs + [oa], lines, recount(hstmts),
                  ["OK", "CLAMPED", "DAMPED"], vals=low.vals, notes=notes)
    fk.statics = GIVENS_C.rstrip("\n").split("\n") + [""] + \
        (ROTT_C.rstrip("\n").split("\n") + [""] if n > 3 else []) + dls.lines + [""] + weighted
    fk.extra["bounds_title"] = ("error bound on the regular branch (status without DAMPED), "
                                "|qd - J^+ v|_2 (each component):")
    fk.extra = {**fk.extra, "fJ": fJ, "dls": dls, "regular": True, "n": n, "m": m,
                "bound": bound, "s_reg": s_reg, "J_err": J_err,
                # |J~ + E - J|_F: the QR's backward error with J's rounding (regular_bound_n)
                "E": E, "affine": (A, B),
                "lam2_f": dls.parts["formats"]["lambda2"]}
    return fk
