"""Fixed-point joint velocities of an arm with n != 3 joints (3 x n position Jacobian).

kr6gen.fixedpoint.solve lowers the square case (n = 3); this module serves every
other n from 1 to 7 with the float variants' solution (kr6gen.derive.linalg):
with m = min(n, 3) and the m x m Gram matrix G (J J^T for n > 3, J^T J for n < 3),

    n > 3:  qd = J^T adj(G) v / det G    (the minimum-norm solution)
    n < 3:  qd = adj(G) J^T v / det G    (the least-squares solution)

where J is regular enough, and else the damped least-squares solution with the
DAMPED flag (kr6gen.fixedpoint.dls.make_dls_n), with the float variants'
damping law lambda^2 = w lambda_max^2 (1 - r^2), r = sigma / sigma_d clamped to 1.

The regular test.  The float variants test sigma = sqrt(det G / |adj G|_F); the
fixed variant, as for n = 3 (2 |det J| >= sigma_d |J|_F^2), tests a lower bound of
sigma_min(J) whose denominator is |J|_F^2 = trace G, which the range analysis
bounds away from zero over the domain (|adj G|_F is not: it vanishes at rank 1):

    sigma^2 = (m - 1)^(m - 1) det G / |J|_F^(2 (m - 1))      (m = 1: sigma^2 = G)

a lower bound of lambda_min(G) = sigma_min(J)^2 since the product of the m - 1
other eigenvalues is at most ((trace G) / (m - 1))^(m - 1) (AM-GM).  For n = 3 it
is the square of the 3 x 3 test.  The computed test is

    c det G >= den,   c = (m - 1)^(m - 1),  den = sigma_d^2 |J|_F^(2 (m - 1)),

aligned exactly in int64; where it holds, the exact det G >= (den_lo - e_den -
c e_det) / c, proven positive on every sub-box where the test can pass (the
others provably fail it), so the reciprocal 1/det G is an exact int64 division
with a proven range and the regular branch's outputs have the range analysis'
error bounds.  kr6gen.fixedpoint.dls.sigma_fixed states the same bound from J's
singular values (the tests' oracle of the DAMPED flag).
"""

from __future__ import annotations

import numpy as np

from ..kernels import Arg, Kernel
from .analysis import FixedPointError, Lowering
from .dls import GIVENS_C, make_dls_n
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


def _jvn_pass(k: Kernel, n: int, vals, nbox, sc: SinCos, fJ: int | None, out_f: int | None):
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
    if not np.all(fro2.lo > fro2.err):
        raise FixedPointError(f"kernel {k.name}: |J|_F^2 not bounded away from 0")
    s2 = ("const", k.consts["SIGMA_D"] ** 2)
    if m == 1:
        den = lower_named(low, "den", s2)
    elif m == 2:
        den = lower_named(low, "den", ("mul", s2, V("fro2")))
    else:
        lower_named(low, "sf2", ("mul", s2, V("fro2")))
        den = lower_named(low, "den", ("mul", V("sf2"), V("fro2")))
    if not np.all(den.lo > den.err):
        raise FixedPointError(f"kernel {k.name}: sigma_d^2 |J|_F^(2(m-1)) not bounded away "
                              f"from 0")
    # regular branch: computed c det~ >= den~  =>  c det >= den_lo - e_den - c e_det
    feasible = c * (det.hi + det.err) >= den.lo - den.err
    amin = (den.lo - den.err - c * det.err) / c * (1 - 2.0 ** -40)
    info = {"det": det, "den": den, "fro2": fro2, "feasible": feasible, "reg": None,
            "amin": None, "m": m, "c": c}
    if not feasible.any():
        return low, {}, info
    reg = low.restrict(feasible)
    dv = reg.env["det"]
    am = np.maximum(amin[feasible], np.maximum(dv.lo, 0.0))
    reg.recip(dv, am, "rdet")
    reg.env["rdet"] = reg.vals["rdet"]
    o2 = Ops(reg)

    def dot2(pairs):
        e = ("const", 0.0)
        for a, b in pairs:
            e = o2.add(e, o2.mul(a, b))
        return e

    vv = [V(f"v[{i}]") for i in range(3)]
    outs = {}
    if n > 3:
        for a in range(3):
            lower_named(reg, f"y{a}", dot2([(adj[a, kk], vv[kk]) for kk in range(3)]))
        w = [dot2([(j[n * a + kk], V(f"y{a}")) for a in range(3)]) for kk in range(n)]
    else:
        for kk in range(n):
            lower_named(reg, f"gv{kk}", dot2([(j[n * r + kk], vv[r]) for r in range(3)]))
        w = [dot2([(adj[a, kk], V(f"gv{kk}")) for kk in range(n)]) for a in range(n)]
    for i in range(n):
        lower_named(reg, f"w{i}", w[i])
        outs[f"qd[{i}]"] = reg.lower(("mul", V(f"w{i}"), V("rdet")), f"qd[{i}]", False, out_f)
    info.update(reg=reg, amin=float(np.min(am)))
    return low, outs, info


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
    _, first, info0 = _jvn_pass(k, n, vals, nbox, sc, fJ, None)
    va = next(a for a in fxargs if a.name == "v")
    vmax = [max(abs(lo), abs(hi)) for lo, hi in zip(va.lo, va.hi)]
    jmax = [float(np.max(J0[f"J[{i}]"].mag + J0[f"J[{i}]"].err)) for i in range(3 * n)]
    m, c = info0["m"], info0["c"]

    def dls_for(xf):
        return make_dls_n(k.name, n, fJ, va.f, vmax, jmax, info0["det"].f, info0["den"].f, c,
                          k.consts["SIGMA_D"], k.consts["LAMBDA_MAX"], xf)

    regular = bool(first)
    f = min(out_format(first), dls_for(None).xf) if regular else dls_for(None).xf
    low, outs, info = _jvn_pass(k, n, vals, nbox, sc, fJ, f)
    dls = dls_for(f)
    targets = [f"qd[{i}]" for i in range(n)]
    det, den = info["det"], info["den"]
    dc, nc = det.c, den.c
    # the computed test c det~ >= den~, aligned exactly in int64 (dls.make_dls_n proves
    # the alignment in range: |det| 2^(F - det_f) c < 2^62, den 2^(F - den_f) < 2^62)
    F = max(det.f, den.f)

    def times(e: str, p: int) -> str:
        return e if p == 0 else f"{e} * INT64_C({2 ** p})"

    lhs = times(f"(int64_t){dc}", F - det.f)
    if c != 1:
        lhs = f"{lhs} * {c}"
    rhs = times(f"(int64_t){nc}", F - den.f)
    xmax = dls.xmax
    if regular:
        oa = FxArg(out_arg.name, n, True, f, out_arg.doc,
                   [min(float(np.min(outs[t].lo - outs[t].err)), -xmax) for t in targets],
                   [max(float(np.max(outs[t].hi + outs[t].err)), xmax) for t in targets],
                   bounds=[float(np.max(outs[t].err)) for t in targets])
    else:
        oa = FxArg(out_arg.name, n, True, f, out_arg.doc, [-xmax] * n, [xmax] * n)
    reg = info["reg"]
    rstmts, rlive = prune(reg.stmts) if regular else ([], set())
    hstmts, live = prune(low.stmts, rlive | {dc, nc})
    head = ["int st = KR6X_OK;", f"int32_t J[{3 * n}];"] + \
        clamp_lines(fxargs, read_inputs(used, live | {"v_0", "v_1", "v_2"})) + \
        stmt_lines(hstmts)
    branch = [f"if ({lhs} >= {rhs} && {dc} > 0) {{"] + \
        ["    " + x for x in stmt_lines(rstmts)] + ["    return st;", "}"] if regular else []
    body = head + branch + [
        "{",
        "    const int32_t vv[3] = {v_0, v_1, v_2};",
        f"    {dls.name}(J, vv, {dc}, {nc}, w, qd);",
        "}",
        "return st | KR6X_DAMPED;"]
    weighted = ["/* kr6x_joint_velocity with the damped branch's weight w in Q1.30 (the kernel: "
                "w = 1) */",
                f"static int kr6x_joint_velocity_w_(const int32_t q[{n}], const int32_t v[3], "
                f"int32_t w, int32_t qd[{n}])", "{"] + ["    " + x for x in body] + ["}"]
    lines = ["return kr6x_joint_velocity_w_(q, v, 1073741824, qd);"]
    sd = k.consts["SIGMA_D"]
    kind = "minimum-norm" if n > 3 else "least-squares"
    sol = "J^T adj(G) v / det G, G = J J^T" if n > 3 else "adj(G) J^T v / det G, G = J^T J"
    test = {1: "|J|_F^2 >= sigma_d^2", 2: "det G >= sigma_d^2 |J|_F^2",
            3: "4 det G >= sigma_d^2 |J|_F^4"}[m]
    how = ("Givens QR of [J^T; lambda I], then R^T R y = v and qd = J^T y" if n > 3 else
           "Givens QR of [J; lambda I] and back substitution")
    damped = [f"least-squares solution (lambda^2 = lambda_max^2 (1 - (sigma/sigma_d)^2), "
              f"lambda_max = {k.consts['LAMBDA_MAX']:g},",
              f"by {how}) with the DAMPED flag:",
              f"no accuracy claim; |qd_i| <= {xmax:.4g} always (each component is saturated "
              "there).",
              "The damped solution itself obeys it: |qd| <= |v| / sqrt(sigma_min(J)^2 + "
              "lambda^2),",
              f"and sigma_min(J)^2 + lambda^2 >= {dls.P:.4g} (m/rad)^2 = min(lambda_max, "
              "sigma_d)^2."]
    gname = "J J^T" if n > 3 else "J^T J"
    sig = {1: "sigma^2 = |J|_F^2", 2: "sigma^2 = det G / |J|_F^2",
           3: "sigma^2 = 4 det G / |J|_F^4"}[m]
    lead = [f"Joint velocities that move the end frame's origin at v ({kind}: J is 3 x {n}).",
            f"The regular test: {sig} (G = {gname}), a lower bound of sigma_min(J)^2,",
            f"at least sigma_d^2 (sigma_d = {sd:g} m/rad): {test}, computed."]
    if regular:
        doc = lead + [f"Where it holds: qd = {sol}, the reciprocal by exact int64",
                      f"division; the bounds below hold there (on it det G >= {info['amin']:.4g}",
                      "is proven). Otherwise the damped", *damped]
        notes = [f"regular branch: det G >= {info['amin']:.4g}"]
    else:
        doc = lead + ["It holds nowhere in the domain: every result is the damped", *damped]
        notes = ["no regular branch: sigma_d above the arm's reach of sigma"]
    counts = recount(hstmts + rstmts)
    fk = FxKernel(k.name, k.brief, doc, fxargs + [oa], lines, counts,
                  ["OK", "CLAMPED", "DAMPED"] if regular else ["CLAMPED", "DAMPED"],
                  vals=low.vals, notes=notes)
    fk.statics = GIVENS_C.rstrip("\n").split("\n") + [""] + dls.lines + [""] + weighted
    fk.extra["bounds_title"] = ("error bounds on the regular branch (status without DAMPED), "
                                "|result - exact|:" if regular else
                                "no error bounds: every result is damped")
    fk.extra = {**fk.extra, "fJ": fJ, "det_f": det.f, "den_f": den.f, "amin": info["amin"],
                "dls": dls, "regular": regular, "n": n, "m": m, "c": c,
                "J_err": [float(np.max(low.env[f"J[{i}]"].err)) for i in range(3 * n)],
                "det_err": float(np.max(det.err)), "den_err": float(np.max(den.err)),
                "den_lo": float(np.min(den.lo)), "lam2_f": dls.parts["formats"]["lambda2"]}
    return fk
