"""Fixed-point forward dynamics and joint velocities: the two kernels with a solve
(forward dynamics: n x n; joint velocities: a 3 x 3 J).

Both lower the kernel's CSE'd block (D and b = tau - h - c, or J) with the
expression kernels' machinery (kr6gen.fixedpoint.analysis: sub-boxes of the
angle inputs, interval ranges, a running error bound per statement) and then
the solve as more op trees over the block's results, with one new operation:
a reciprocal 1/a by an exact int64 division rounded once (kr6x_recip_), whose
divisor is proven bounded away from zero on every box where it runs.

forward_dynamics: D qdd = b by D = L diag(d) L^T with reciprocals of the
pivots; every pivot's interval lies above zero on every box (D is proven
positive definite over the domain; otherwise the variant leaves the
kernel out, with the reason), so
KR6X_E_NOT_PD cannot happen and is not returned.  The tau domain is the
interval bound of the inverse dynamics over the (q, qd, qdd) domain.

joint_velocity: qd = adj(J) v / det J where the regular test 2 |det J| >=
sigma_d |J|_F^2 holds (sigma = 2 |det J| / |J|_F^2 is a lower bound on the
smallest singular value); the boxes where the test can pass are kept, and the
test itself bounds |det J| from below on them.  Elsewhere the damped
least-squares solution (kr6gen.fixedpoint.dls) with the DAMPED flag.  The v
domain is the interval bound of J(q) qd over the (q, qd) domain.
"""

from __future__ import annotations

import numpy as np

from ..codegen.ir import Block
from ..kernels import Kernel
from . import interval as iv
from .analysis import FixedPointError, Lowering, Val
from .dls import GIVENS_C, make_dls
from .elementary import TRIG_F, SinCos
from .expr import FxArg, FxKernel, block_vars, clamp_lines, make_inputs, out_format, \
    prune, read_inputs, recount, stmt_lines

V = lambda n: ("var", n)  # noqa: E731


def _is_zero(low: Lowering, n) -> bool:
    if n[0] == "const":
        return n[1] == 0.0
    if n[0] == "var" and n[1] in low.env:
        v = low.env[n[1]]
        return bool(np.all(v.lo == 0) and np.all(v.hi == 0) and np.all(v.err == 0))
    return False


class Ops:
    """Op-tree constructors that drop exact zeros (structural zeros of D and J)."""

    def __init__(self, low: Lowering):
        self.low = low

    def z(self, n):
        return _is_zero(self.low, n)

    def mul(self, a, b):
        if self.z(a) or self.z(b):
            return ("const", 0.0)
        return ("mul", a, b)

    def add(self, a, b):
        if self.z(a):
            return b
        if self.z(b):
            return a
        return ("add", a, b)

    def sub(self, a, b):
        if self.z(b):
            return a
        if self.z(a):
            return ("neg", b)
        return ("sub", a, b)


def lower_named(low: Lowering, name: str, node) -> Val:
    """Lower node as temporary `name` (a var or a zero is passed through)."""
    if node[0] == "var":
        v = low.env[node[1]]
    elif node[0] == "const":
        v = low.const(node[1])
        if node[1] == 0.0:
            v = Val("0", 62, v.lo, v.hi, v.err, kind="const", ival=0)
    elif node[0] == "neg" and node[1][0] == "var":
        v = low.neg(low.env[node[1][1]], name, True, None)
    else:
        v = low.lower(node, name)
    low.env[name] = v
    return v


def block_as_temps(b: Block, rename) -> list:
    return list(b.temps) + [(rename(t), n) for t, n in b.outputs]


def _arr_name(t: str) -> str:
    return t.replace("[", "_").replace("]", "")


def tau_domain(fid: FxKernel) -> list[tuple[float, float]]:
    """The interval bound of the inverse dynamics (with its rounding errors) over the domain."""
    oa = next(a for a in fid.args if a.out)
    return [(lo, hi) for lo, hi in zip(oa.lo, oa.hi)]


# -- forward dynamics ---------------------------------------------------------------

def _fd_pass(k: Kernel, vals, nbox, sc: SinCos, out_f):
    """D qdd = b by L diag(d) L^T for the model's n, row by row with w_ij = l_ij d_j
    (the float variants' kernels.ldl_block, with reciprocals of the pivots):
        w_ij = A_ij - sum_{k<j} l_ik w_jk,  l_ij = w_ij r_j,  d_i = A_ii - sum_k l_ik w_ik
        y_i = b_i - sum_{k<i} l_ik y_k,     x_i = y_i r_i - sum_{k>i} l_ki x_k."""
    low = Lowering(k.name, vals, sc.bound, TRIG_F, sc.name, nbox)
    blk = k.blocks["db"]
    low.lower_temps(block_as_temps(blk, _arr_name))
    o = Ops(low)
    n = len([t for t, _ in blk.outputs if t.startswith("b[")])
    A = {(i, j): V(f"A_{i * (i + 1) // 2 + j}") for i in range(n) for j in range(i + 1)}
    b = [V(f"b_{i}") for i in range(n)]
    piv = {}
    L, W = {}, {}
    for i in range(n):
        for j in range(i):
            w = A[i, j]
            for kk in range(j):
                w = o.sub(w, o.mul(L[i, kk], W[j, kk]))
            if w[0] == "var":
                W[i, j] = w
            else:
                lower_named(low, f"m{i}{j}", w)
                W[i, j] = V(f"m{i}{j}")
            lower_named(low, f"l{i}{j}", o.mul(W[i, j], V(f"r{j}")))
            L[i, j] = V(f"l{i}{j}")
        d = A[i, i]
        for kk in range(i):
            d = o.sub(d, o.mul(L[i, kk], W[i, kk]))
        _pivot(low, f"d{i}", d, f"r{i}", piv)
    y = [b[0]]
    for i in range(1, n):
        e = b[i]
        for kk in range(i):
            e = o.sub(e, o.mul(L[i, kk], y[kk]))
        lower_named(low, f"y{i}", e)
        y.append(V(f"y{i}"))
    outs = {}
    for i in reversed(range(n)):
        e = o.mul(y[i], V(f"r{i}"))
        for kk in range(i + 1, n):
            e = o.sub(e, o.mul(L[kk, i], V(f"x{kk}")))
        outs[f"qdd[{i}]"] = _out(low, f"qdd[{i}]", e, out_f)
        low.env[f"x{i}"] = outs[f"qdd[{i}]"]
    return low, outs, piv


def _pivot(low: Lowering, dname: str, node, rname: str, piv: dict) -> Val:
    d = low.env[dname] if node[0] == "var" and node[1] == dname else lower_named(low, dname, node)
    if d.kind == "const":
        if not d.lo[0] > 0:
            raise FixedPointError(f"kernel {low.kernel}: pivot {dname} = {d.lo[0]} <= 0")
    if not np.all(d.lo > d.err):
        i = int(np.argmin(d.lo - d.err))
        raise FixedPointError(
            f"kernel {low.kernel}: pivot {dname} of D = L diag(d) L^T not proven positive "
            f"over the domain: the interval enclosure on sub-box {i} of {d.lo.size} is "
            f"[{d.lo[i]:.4g}, {d.hi[i]:.4g}] (rounding error {d.err[i]:.3g}), too wide for "
            f"these masses and lengths (D itself is positive definite); narrower joint "
            f"ranges give tighter enclosures")
    piv[dname] = (float(np.min(d.lo)), float(np.max(d.err)))
    if d.kind == "const":
        v = low.const(1.0 / d.lo[0])
        # 1/d of a constant pivot: the reciprocal's quantisation plus |1/d - 1/dq|
        v = Val(v.c, v.f, v.lo, v.hi, iv.up(v.err + d.err / (d.lo * (d.lo - d.err))),
                kind="const", ival=v.ival)
        low.env[rname] = v
        return v
    v = low.recip(d, d.lo, rname)
    low.env[rname] = v
    return v


def _out(low, target, node, out_f):
    f = None if out_f is None else out_f
    if node[0] == "var" and f is None:
        return low.env[node[1]]
    return low.lower(node, target, False, f)


def lower_forward_dynamics(k: Kernel, intervals: dict, sc: SinCos) -> FxKernel:
    ins = [a for a in k.args if not a.out]
    out_arg = next(a for a in k.args if a.out)
    used, angles = block_vars(k.blocks["db"])
    fxargs, vals, nbox, _ = make_inputs(ins, intervals, angles, used)
    _, first, _ = _fd_pass(k, vals, nbox, sc, None)
    f = out_format(first)
    low, outs, piv = _fd_pass(k, vals, nbox, sc, f)
    targets = [f"qdd[{i}]" for i in range(len(first))]
    oa = FxArg(out_arg.name, out_arg.size, True, f, out_arg.doc,
               [float(np.min(outs[t].lo - outs[t].err)) for t in targets],
               [float(np.max(outs[t].hi + outs[t].err)) for t in targets],
               bounds=[float(np.max(outs[t].err)) for t in targets])
    stmts, live = prune(low.stmts)
    lines = ["int st = KR6X_OK;"] + clamp_lines(fxargs, read_inputs(used, live)) + \
        stmt_lines(stmts) + ["return st;"]
    pv = ", ".join(f"{n} >= {lo:.4g}" for n, (lo, _) in piv.items())
    N = len(targets)
    doc = [f"{N}x{N} L diag(d) L^T solve of D qdd = tau - h - c, with reciprocals",
           "of the pivots by exact int64 division. D is proven positive definite over the",
           f"domain (interval pivots {pv}), so KR6X_E_NOT_PD cannot occur."]
    return FxKernel(k.name, k.brief, doc, fxargs + [oa], lines, recount(stmts),
                    ["OK", "CLAMPED"], vals=low.vals,
                    notes=[f"pivots: {pv}"])


# -- joint velocity ----------------------------------------------------------------

def v_domain(k: Kernel, intervals: dict, sc: SinCos) -> list[tuple[float, float]]:
    """Interval bound of v = J(q) qd over the (q, qd) domain (exact values)."""
    from ..kernels import Arg

    blk = k.blocks["jac"]
    args = [Arg("q", 3, ""), Arg("qd", 3, "")]
    used, angles = block_vars(blk)
    used |= {f"qd[{i}]" for i in range(3)}
    _, vals, nbox, _ = make_inputs(args, intervals, angles, used)
    low = Lowering("joint_velocity (v domain)", vals, sc.bound, TRIG_F, sc.name, nbox)
    low.lower_temps(block_as_temps(blk, _arr_name))
    o = Ops(low)
    out = []
    for i in range(3):
        n = ("const", 0.0)
        for j in range(3):
            n = o.add(n, o.mul(V(f"J_{3 * i + j}"), V(f"qd[{j}]")))
        v = lower_named(low, f"v{i}", n)
        out.append((float(np.min(v.lo)), float(np.max(v.hi))))
    return out


def det_enclosure(Jr: list, rng) -> tuple:
    """det J enclosed by each cofactor expansion of a 3x3 J (interval ranges Jr[9])."""
    lo, hi = np.array(rng[0], float), np.array(rng[1], float)

    def m(a, b):
        return iv.mul(Jr[a], Jr[b])

    def minor(r0, r1, c0, c1):
        return iv.sub(m(3 * r0 + c0, 3 * r1 + c1), m(3 * r0 + c1, 3 * r1 + c0))

    for line in range(3):
        for by_row in (True, False):
            terms = []
            for t in range(3):
                r, c = (line, t) if by_row else (t, line)
                rows = [x for x in range(3) if x != r]
                cols = [x for x in range(3) if x != c]
                cof = minor(rows[0], rows[1], cols[0], cols[1])
                if (r + c) % 2:
                    cof = iv.neg(cof)
                terms.append(iv.mul(Jr[3 * r + c], cof))
            tot = iv.add(iv.add(terms[0], terms[1]), terms[2])
            lo, hi = np.maximum(lo, tot[0]), np.minimum(hi, tot[1])
    return lo, hi


def jacobian_lowered(k: Kernel, vals, nbox, sc: SinCos, fJ: int | None):
    """(Lowering, {J output: Val}): the joint velocity's jacobian block lowered at its
    natural formats (fJ None) or at fJ."""
    low = Lowering(k.name, vals, sc.bound, TRIG_F, sc.name, nbox)
    blk = k.blocks["jac"]
    low.lower_temps(blk.temps)
    J = {}
    for t, n in blk.outputs:
        J[t] = low.lower(n, t, False, fJ) if fJ is not None else \
            (low.lower(n, t, False, None) if n[0] not in ("var", "const", "call")
             else low.leaf(n))
        low.env[t] = J[t]
    return low, J


def _jv_pass(k: Kernel, vals, nbox, sc: SinCos, fJ: int | None, out_f: int | None):
    low, J = jacobian_lowered(k, vals, nbox, sc, fJ)
    if fJ is None:
        return low, J, None
    o = Ops(low)
    j = [V(f"J[{i}]") for i in range(9)]
    C = [o.sub(o.mul(j[4], j[8]), o.mul(j[5], j[7])), o.sub(o.mul(j[2], j[7]), o.mul(j[1], j[8])),
         o.sub(o.mul(j[1], j[5]), o.mul(j[2], j[4])), o.sub(o.mul(j[5], j[6]), o.mul(j[3], j[8])),
         o.sub(o.mul(j[0], j[8]), o.mul(j[2], j[6])), o.sub(o.mul(j[2], j[3]), o.mul(j[0], j[5])),
         o.sub(o.mul(j[3], j[7]), o.mul(j[4], j[6])), o.sub(o.mul(j[1], j[6]), o.mul(j[0], j[7])),
         o.sub(o.mul(j[0], j[4]), o.mul(j[1], j[3]))]
    for i, c in enumerate(C):
        lower_named(low, f"C{i}", c)
    cv = [V(f"C{i}") for i in range(9)]
    det = lower_named(low, "det", o.add(o.add(o.mul(j[0], cv[0]), o.mul(j[1], cv[3])),
                                        o.mul(j[2], cv[6])))
    # the exact det J is one real number: intersect the enclosures of its six cofactor
    # expansions (rows and columns), evaluated on the exact ranges of the J entries
    det.lo, det.hi = det_enclosure([low.env[f"J[{i}]"].rng for i in range(9)], det.rng)
    fro = ("const", 0.0)
    for i in range(9):
        fro = o.add(fro, o.mul(j[i], j[i]))
    fro2 = lower_named(low, "fro2", fro)
    den = lower_named(low, "den", ("mul", ("const", k.consts["SIGMA_D"]), V("fro2")))
    if not np.all(den.lo > den.err):
        raise FixedPointError(f"kernel {k.name}: |J|_F^2 not bounded away from 0")
    # regular branch: computed 2|det~| >= den~  =>  2|det| >= den_lo - e_den - 2 e_det
    dmag_hi = iv.mag(det.rng) + det.err
    feasible = 2 * dmag_hi >= den.lo - den.err
    amin = (den.lo - den.err - 2 * det.err) / 2 * (1 - 2.0 ** -40)
    info = {"det": det, "den": den, "fro2": fro2, "feasible": feasible, "reg": None,
            "amin": None}
    if not feasible.any():
        # the test cannot pass anywhere in the domain (sigma_d above every sigma the arm
        # reaches, a 7 mm arm with sigma_d = 0.02 m/rad): every result is damped
        return low, {}, info
    reg = low.restrict(feasible)
    dv = reg.env["det"]
    dmin_int = np.where((dv.lo > 0) | (dv.hi < 0), np.minimum(np.abs(dv.lo), np.abs(dv.hi)), 0.0)
    am = np.maximum(amin[feasible], dmin_int)
    reg.recip(dv, am, "rdet")
    reg.env["rdet"] = reg.vals["rdet"]
    o2 = Ops(reg)
    outs = {}
    for i in range(3):
        n = ("const", 0.0)
        for jj in range(3):
            n = o2.add(n, o2.mul(V(f"C{3 * i + jj}"), V(f"v[{jj}]")))
        lower_named(reg, f"w{i}", n)
        outs[f"qd[{i}]"] = reg.lower(("mul", V(f"w{i}"), V("rdet")), f"qd[{i}]", False, out_f) \
            if out_f is not None else reg.lower(("mul", V(f"w{i}"), V("rdet")), f"qd[{i}]",
                                                False, None)
    info.update(reg=reg, amin=float(np.min(am)))
    return low, outs, info


def lower_joint_velocity(k: Kernel, intervals: dict, sc: SinCos) -> FxKernel:
    ins = [a for a in k.args if not a.out]
    out_arg = next(a for a in k.args if a.out)
    blk = k.blocks["jac"]
    used, angles = block_vars(blk)
    used |= {f"v[{i}]" for i in range(3)}
    fxargs, vals, nbox, _ = make_inputs(ins, intervals, angles, used)
    for i in range(3):  # v enters through op trees, not the block
        vals[f"v[{i}]"] = vals[f"v[{i}]"]
    _, J0, _ = _jv_pass(k, vals, nbox, sc, None, None)
    fJ = out_format(J0)
    _, first, info0 = _jv_pass(k, vals, nbox, sc, fJ, None)
    va = next(a for a in fxargs if a.name == "v")
    vmax = [max(abs(lo), abs(hi)) for lo, hi in zip(va.lo, va.hi)]
    jmax = [float(np.max(J0[f"J[{i}]"].mag + J0[f"J[{i}]"].err)) for i in range(9)]

    def dls_for(xf):
        return make_dls(k.name, fJ, va.f, vmax, jmax, info0["det"].f, info0["den"].f,
                        k.consts["SIGMA_D"], k.consts["LAMBDA_MAX"], 0.0, True, xf)

    regular = bool(first)  # some box can pass the regular test
    f = min(out_format(first), dls_for(None).xf) if regular else dls_for(None).xf
    low, outs, info = _jv_pass(k, vals, nbox, sc, fJ, f)
    dls = dls_for(f)
    targets = [f"qd[{i}]" for i in range(3)]
    reg = info["reg"]
    det, den = info["det"], info["den"]
    # the computed test 2|det~| >= den~, aligned exactly in int64
    F = max(det.f, den.f)
    def times(e: str, p: int) -> str:  # no "* 1": MISRA 2.2, an operation without effect
        return e if p == 0 else f"{e} * {2 ** p}"

    # det and den in C: temporaries, or literals where the chain makes them constant
    # (an arm of prismatic joints only has a constant J; det is 0 where J has rank < 3)
    dc, nc = det.c, den.c
    lhs = times(f"((int64_t){dc} < 0 ? -(int64_t){dc} : (int64_t){dc})", F - det.f + 1)
    rhs = times(f"(int64_t){nc}", F - den.f)
    xmax = dls.xmax
    if regular:
        oa = FxArg(out_arg.name, out_arg.size, True, f, out_arg.doc,
                   [min(float(np.min(outs[t].lo - outs[t].err)), -xmax) for t in targets],
                   [max(float(np.max(outs[t].hi + outs[t].err)), xmax) for t in targets],
                   bounds=[float(np.max(outs[t].err)) for t in targets])
    else:
        oa = FxArg(out_arg.name, out_arg.size, True, f, out_arg.doc, [-xmax] * 3, [xmax] * 3)
    # det != 0 follows from the test and den > 0 (proven): written out for the
    # static analysers, which cannot see that proof
    rstmts, rlive = prune(reg.stmts) if regular else ([], set())
    # the regular branch reads its temporaries, the damped call J, det, den and v
    hstmts, live = prune(low.stmts, rlive | {"det", "den"})
    head = ["int st = KR6X_OK;", "int32_t J[9];"] + \
        clamp_lines(fxargs, read_inputs(used, live | {"v_0", "v_1", "v_2"})) + \
        stmt_lines(hstmts)
    branch = [f"if ({lhs} >= {rhs} && {dc} != 0) {{"] + \
        ["    " + x for x in stmt_lines(rstmts)] + ["    return st;", "}"] if regular else []
    body = head + branch + [
        "{",
        "    const int32_t vv[3] = {v_0, v_1, v_2};",
        f"    {dls.name}(J, vv, {dc}, {nc}, w, qd);",
        "}",
        "return st | KR6X_DAMPED;"]
    # the kernel's body, with the damping's weight w (Q1.30) as a parameter: the public
    # kernel passes 1, kr6x_ik_newton fades it with the residual as the f64 variant does
    weighted = ["/* kr6x_joint_velocity with the damped branch's weight w in Q1.30 (the kernel: "
                "w = 1) */",
                "static int kr6x_joint_velocity_w_(const int32_t q[3], const int32_t v[3], "
                "int32_t w, int32_t qd[3])", "{"] + ["    " + x for x in body] + ["}"]
    lines = ["return kr6x_joint_velocity_w_(q, v, 1073741824, qd);"]
    sd = k.consts["SIGMA_D"]
    damped = ["least-squares solution (lambda^2 = lambda_max^2 (1 - (sigma/sigma_d)^2),",
              f"lambda_max = {k.consts['LAMBDA_MAX']:g}, by Givens QR of [J; lambda I]) with the "
              "DAMPED flag:",
              f"no accuracy claim; |qd_i| <= {xmax:.4g} rad/s always (each component is "
              "saturated there).",
              "The damped solution itself obeys it: |qd| <= |v| / sigma_min([J; lambda I]),",
              f"and sigma_min^2 >= {dls.P:.4g} (m/rad)^2 = min(lambda_max, sigma_d)^2."]
    if regular:
        doc = ["Joint velocities that move the wrist centre at v.",
               f"Regular (2 |det J| >= sigma_d |J|_F^2, sigma_d = {sd:g} m/rad, computed): qd =",
               "adj(J) v / det J, the reciprocal by exact int64 division; the bounds below hold",
               f"there (on it |det J| >= {info['amin']:.4g} is proven). Otherwise the damped",
               *damped]
        notes = [f"regular branch: |det J| >= {info['amin']:.4g}"]
    else:
        doc = ["Joint velocities that move the wrist centre at v.",
               f"The regular test 2 |det J| >= sigma_d |J|_F^2 (sigma_d = {sd:g} m/rad) holds",
               "nowhere in the domain (sigma_d exceeds every lower bound 2 |det J| / |J|_F^2",
               "of sigma_min(J) the arm reaches): every result is the damped",
               *damped]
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
                "dls": dls, "regular": regular,
                # the damped branch's inputs: J's, det J's and den's errors over the domain
                "J_err": [float(np.max(low.env[f"J[{i}]"].err)) for i in range(9)],
                "det_err": float(np.max(det.err)), "den_err": float(np.max(den.err)),
                "den_lo": float(np.min(den.lo)), "lam2_f": dls.parts["formats"]["lambda2"]}
    return fk
