"""Fixed-point joint velocities of an arm with n != 3 joints (3 x n position Jacobian).

kr6gen.fixedpoint.solve lowers the square case (n = 3); this module serves every
other n from 1 to 7 with the float variants' solution (kr6gen.derive.linalg):
with m = min(n, 3) and the m x m Gram matrix G (J J^T for n > 3, J^T J for n < 3),

    n > 3:  qd = J^T adj(G) v / det G    (the minimum-norm solution)
    n < 3:  qd = adj(G) J^T v / det G    (the least-squares solution)

where J is regular enough, and else the damped least-squares solution with the
DAMPED flag, with the float variants' damping law lambda^2 = w lambda_max^2 (1 - r^2),
r = sigma / sigma_d.  One solver serves both (kr6gen.fixedpoint.dls.make_dls_n: Givens
QR, lambda = 0 on the regular branch), so both are backward stable.

The regular test.  The float variants test sigma = sqrt(det G / |adj G|_F); the
fixed variant, as for n = 3 (2 |det J| >= sigma_d |J|_F^2), tests a lower bound of
sigma_min(J) with |J|_F^2 = trace G in the denominator, which needs neither a
division nor a square root:

    sigma^2 = (m - 1)^(m - 1) det G / |J|_F^(2 (m - 1))      (m = 1: sigma^2 = G)

a lower bound of lambda_min(G) = sigma_min(J)^2 since the product of the m - 1
other eigenvalues is at most ((trace G) / (m - 1))^(m - 1) (AM-GM).  For n = 3 it
is the square of the 3 x 3 test.  The computed test is

    c det~ >= den~ + M,   c = (m - 1)^(m - 1),  den = sigma_d^2 |J|_F^(2 (m - 1)),

in int64, M = c e_det + e_den (the range analysis' error bounds of the computed det G
and den, over the domain) plus a unit: where it holds, the exact c det G > den, so
sigma_min(J) >= sigma >= sigma_d is proven and the regular result carries the bound
of kr6gen.fixedpoint.dls.regular_bound_n (the QR's backward error through Wedin's
perturbation bound of J^+).  kr6gen.fixedpoint.dls.sigma_fixed states the same
sigma from J's singular values (the checks' oracle of the DAMPED flag).
"""

from __future__ import annotations

import math

import numpy as np

from ..kernels import Arg, Kernel
from .analysis import FixedPointError, Lowering
from .dls import GIVENS_C, ROTT_C, make_dls_n, regular_bound_n
from .elementary import TRIG_F, SinCos
from .expr import FxArg, FxKernel, block_vars, clamp_lines, make_inputs, out_format, \
    prune, read_inputs, recount, stmt_lines
from .solve import Ops, V, _arr_name, block_as_temps, lower_named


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


def _pk(i: int, j: int) -> int:
    i, j = max(i, j), min(i, j)
    return i * (i + 1) // 2 + j


def gram_consts(n: int) -> tuple[int, int]:
    """(m, c): the Gram matrix's size and the test's factor (m - 1)^(m - 1)."""
    m = min(n, 3)
    return m, (m - 1) ** (m - 1) if m > 1 else 1


def _jvn_pass(k: Kernel, n: int, vals, nbox, sc: SinCos, fJ: int | None, out_f=None):
    """J (fJ None: its natural formats, the first pass), then at fJ the regular test's
    G, det G, |J|_F^2 and den, and the boxes where the test can pass."""
    low = Lowering(k.name, vals, sc.bound, TRIG_F, sc.name, nbox)
    blk = k.blocks["jac"]
    low.lower_temps(blk.temps)
    J = {}
    for t, node in blk.outputs:
        J[t] = low.lower(node, t, False, fJ) if fJ is not None else \
            (low.lower(node, t, False, None) if node[0] not in ("var", "const", "call")
             else low.leaf(node))
        low.env[t] = J[t]
    if fJ is None:
        return low, J, None
    o = Ops(low)
    j = [V(f"J[{i}]") for i in range(3 * n)]
    m, c = gram_consts(n)

    def dot(pairs):
        e = ("const", 0.0)
        for a, b in pairs:
            e = o.add(e, o.mul(a, b))
        return e

    # G, packed lower triangle
    for a in range(m):
        for b in range(a + 1):
            if n > 3:
                e = dot([(j[n * a + kk], j[n * b + kk]) for kk in range(n)])
            else:
                e = dot([(j[n * r + a], j[n * r + b]) for r in range(3)])
            lower_named(low, f"G{_pk(a, b)}", e)
    g = lambda a, b: V(f"G{_pk(a, b)}")  # noqa: E731
    # adj G (packed) and det G by the first row's cofactors
    if m == 1:
        adj = {(0, 0): ("const", 1.0)}
        det = low.env["G0"]
        low.env["det"] = det
    else:
        adj = {}
        if m == 2:
            adj[0, 0], adj[1, 1] = g(1, 1), g(0, 0)
            lower_named(low, "C1", ("neg", g(1, 0)))
            adj[1, 0] = V("C1")
        else:
            for a in range(3):
                for b in range(a + 1):
                    r = [x for x in range(3) if x != b]
                    cc = [x for x in range(3) if x != a]
                    minor = o.sub(o.mul(g(r[0], cc[0]), g(r[1], cc[1])),
                                  o.mul(g(r[0], cc[1]), g(r[1], cc[0])))
                    if (a + b) % 2:
                        minor = ("neg", minor) if not o.z(minor) else minor
                    lower_named(low, f"C{_pk(a, b)}", minor)
                    adj[a, b] = V(f"C{_pk(a, b)}")
        for (a, b) in list(adj):
            adj[b, a] = adj[a, b]
        det = lower_named(low, "det", dot([(g(0, kk), adj[kk, 0]) for kk in range(m)]))
    # det G >= 0 exactly (G is a Gram matrix): the enclosure's lower end is 0 at least
    det.lo = np.maximum(det.lo, 0.0)
    fro = ("const", 0.0)
    for i in range(3 * n):
        fro = o.add(fro, o.mul(j[i], j[i]))
    fro2 = lower_named(low, "fro2", fro)
    s2 = ("const", k.consts["SIGMA_D"] ** 2)
    if m == 1:
        den = lower_named(low, "den", s2)
    elif m == 2:
        den = lower_named(low, "den", ("mul", s2, V("fro2")))
    else:
        lower_named(low, "sf2", ("mul", s2, V("fro2")))
        den = lower_named(low, "den", ("mul", V("sf2"), V("fro2")))
    # the test c det~ >= den~ + M can pass only where c (det + e_det) >= den - e_den
    feasible = c * (det.hi + det.err) >= den.lo - den.err
    info = {"det": det, "den": den, "fro2": fro2, "feasible": feasible, "m": m, "c": c}
    return low, {}, info


def lower_joint_velocity_n(k: Kernel, intervals: dict, sc: SinCos) -> FxKernel:
    """The fixed-point joint_velocity of an n-joint arm, n != 3 (module docstring)."""
    ins = [a for a in k.args if not a.out]
    out_arg = next(a for a in k.args if a.out)
    n = out_arg.size
    if n == 3:
        raise ValueError("n = 3: kr6gen.fixedpoint.solve.lower_joint_velocity")
    blk = k.blocks["jac"]
    used, angles = block_vars(blk)
    used |= {f"v[{i}]" for i in range(3)}
    fxargs, vals, nbox, _ = make_inputs(ins, intervals, angles, used)
    _, J0, _ = _jvn_pass(k, n, vals, nbox, sc, None, None)
    fJ = out_format(J0)
    low, _, info0 = _jvn_pass(k, n, vals, nbox, sc, fJ, None)
    va = next(a for a in fxargs if a.name == "v")
    vmax = [max(abs(lo), abs(hi)) for lo, hi in zip(va.lo, va.hi)]
    jmax = [float(np.max(J0[f"J[{i}]"].mag + J0[f"J[{i}]"].err)) for i in range(3 * n)]
    m, c = info0["m"], info0["c"]

    det, den = info0["det"], info0["den"]
    e_det, e_den = float(np.max(det.err)), float(np.max(den.err))
    # the computed c det~ - den~ is within c e_det + e_den of the exact c det G - den
    margin = (c * e_det + e_den) * (1 + 2.0 ** -40)
    dls = make_dls_n(k.name, n, fJ, va.f, vmax, jmax, det.f, den.f, c, margin,
                     k.consts["SIGMA_D"], k.consts["LAMBDA_MAX"], None)
    f = dls.xf
    regular = bool(info0["feasible"].any())  # some box can pass the regular test
    dc, nc = det.c, den.c
    xmax = dls.xmax
    sd = k.consts["SIGMA_D"]
    J_err = [float(np.max(low.env[f"J[{i}]"].err)) for i in range(3 * n)]
    bound = s_reg = None
    if regular:
        # the test passes => the exact c det G > den => sigma_min(J) >= sigma >= sigma_d
        s_reg = sd
        try:
            bound = regular_bound_n(dls, n, math.sqrt(sum(e * e for e in J_err)), s_reg)
        except FixedPointError as e:
            raise FixedPointError(f"kernel {k.name}: {e}") from None
        oa = FxArg(out_arg.name, n, True, f, out_arg.doc, [-xmax] * n, [xmax] * n,
                   bounds=[bound] * n)
    else:
        oa = FxArg(out_arg.name, n, True, f, out_arg.doc, [-xmax] * n, [xmax] * n)
    hstmts, live = prune(low.stmts, {dc, nc})
    head = ["int st = KR6X_OK;", f"int32_t J[{3 * n}];"] + \
        clamp_lines(fxargs, read_inputs(used, live | {"v_0", "v_1", "v_2"})) + \
        stmt_lines(hstmts)
    body = head + [
        "{",
        "    const int32_t vv[3] = {v_0, v_1, v_2};",
        f"    if ({dls.name}(J, vv, {dc}, {nc}, w, qd) == 0) {{",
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
    test = {1: "|J|_F^2 >= sigma_d^2", 2: "det G >= sigma_d^2 |J|_F^2",
            3: "4 det G >= sigma_d^2 |J|_F^4"}[m]
    how = ("Givens QR of [J^T; lambda I] = Q [R; 0], R^T z = v, qd = (Q [z; 0])_1..n"
           if n > 3 else "Givens QR of [J; lambda I] and back substitution")
    gname = "J J^T" if n > 3 else "J^T J"
    sig = {1: "sigma^2 = |J|_F^2", 2: "sigma^2 = det G / |J|_F^2",
           3: "sigma^2 = 4 det G / |J|_F^4"}[m]
    lead = [f"Joint velocities that move the end frame's origin at v ({kind}: J is 3 x {n}).",
            f"The regular test: {sig} (G = {gname}), a lower bound of sigma_min(J)^2,",
            f"at least sigma_d^2 (sigma_d = {sd:g} m/rad): {test}, computed with its",
            f"rounding's margin ({margin:.3g}) on the safe side, so that it implies the exact test.",
            f"One solver, {how},",
            "serves both branches: with lambda = 0 where the test holds (the regular "
            f"{kind}",
            f"solution), else lambda^2 = lambda_max^2 (1 - (sigma/sigma_d)^2), lambda_max = "
            f"{k.consts['LAMBDA_MAX']:g}, and the DAMPED flag."]
    damped = [f"Damped: no accuracy claim; |qd_i| <= {xmax:.4g} always (each component is "
              "saturated there).",
              "The damped solution itself obeys it: |qd| <= |v| / sqrt(sigma_min(J)^2 + "
              "lambda^2),",
              f"and sigma_min(J)^2 + lambda^2 >= {dls.P:.4g} (m/rad)^2 = min(lambda_max, "
              "sigma_d)^2."]
    if regular:
        doc = lead + [f"Regular: sigma_min(J) >= {s_reg:.4g} is proven there; the bound below is "
                      "on |qd - J^+ v|_2",
                      "(the QR's backward error and Wedin's perturbation bound of J^+: "
                      "kr6gen.fixedpoint.dls.regular_bound_n).", *damped]
        notes = [f"regular branch: sigma_min(J) >= {s_reg:.4g}"]
    else:
        doc = lead + ["The test holds nowhere in the domain: every result is damped.", *damped]
        notes = ["no regular branch: sigma_d above the arm's reach of sigma"]
    counts = recount(hstmts)
    fk = FxKernel(k.name, k.brief, doc, fxargs + [oa], lines, counts,
                  ["OK", "CLAMPED", "DAMPED"] if regular else ["CLAMPED", "DAMPED"],
                  vals=low.vals, notes=notes)
    fk.statics = GIVENS_C.rstrip("\n").split("\n") + [""] + \
        (ROTT_C.rstrip("\n").split("\n") + [""] if n > 3 else []) + dls.lines + [""] + weighted
    fk.extra["bounds_title"] = ("error bounds on the regular branch (status without DAMPED), "
                                "|result - exact|:" if regular else
                                "no error bounds: every result is damped")
    fk.extra = {**fk.extra, "fJ": fJ, "det_f": det.f, "den_f": den.f,
                "dls": dls, "regular": regular, "n": n, "m": m, "c": c, "bound": bound,
                "s_reg": s_reg, "J_err": J_err, "det_err": e_det,
                "den_err": e_den, "margin": margin, "lam2_f": dls.parts["formats"]["lambda2"]}
    return fk
