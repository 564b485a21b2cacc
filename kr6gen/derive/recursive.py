"""Kinematics and dynamics of a serial chain by recursion over its joints.

Every quantity is expressed in the frame it belongs to (frame j for joint j's
body) and bound to a named intermediate (Binder), so the derivations grow
linearly with the number of joints and SymPy never expands a product of n
rotations.  The algorithms are the textbook ones:

* frames: 0A_j = 0A_(j-1) (j-1)A_j, rotation and origin of every joint frame;
* Jacobian: column j is z_j x (p - p_j) over z_j for a revolute joint, z_j
  over 0 for a prismatic one (z_j joint j's axis in the base frame, p the end
  frame's origin): the geometric Jacobian [v; w] = J qd, both rows in the
  base frame;
* recursive Newton-Euler (Luh, Walker and Paul): velocities and accelerations
  outwards, with gravity as an acceleration -g of the base, forces and
  moments about each frame's origin inwards; tau_j the moment (force) along
  joint j's axis;
* composite rigid bodies (Walker and Orin): D_ij (i <= j) is the moment along
  joint i's axis of the composite of bodies j..n accelerated by a unit qdd_j;
* energies: K = 1/2 sum_j (m_j v_j.v_j + 2 v_j.(w_j x mc_j) + w_j.Io_j w_j),
  P = -sum_j g.(m_j p_j + R_j mc_j);
* H_i: the Christoffel symbols of the first kind of D, by differentiating D's
  definitions (the chain rule through the named intermediates).
"""

from __future__ import annotations

import sympy as sp

from .binder import Binder
from .serial import Serial

ZERO = sp.Integer(0)


def cross(a, b) -> list:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def mv(M, v) -> list:
    return [sum((M[i, k] * v[k] for k in range(M.shape[1])), ZERO) for i in range(M.shape[0])]


def mtv(M, v) -> list:
    """M^T v."""
    return [sum((M[k, i] * v[k] for k in range(M.shape[0])), ZERO) for i in range(M.shape[1])]


def frames(ch: Serial, B: Binder) -> list[tuple[sp.Matrix, list]]:
    """[(R_0j, p_0j)] for j = 1..n: frame j in the base frame, bound."""
    R, p = sp.eye(3), [ZERO] * 3
    out = []
    for j in range(ch.n):
        Rl, pl = ch.link(j)
        p = B.vec([p[i] + sum((R[i, k] * pl[k] for k in range(3)), ZERO) for i in range(3)],
                  f"p{j + 1}")
        R = B.mat(R * Rl, f"R{j + 1}_")
        out.append((R, p))
    return out


def end_pose(ch: Serial, B: Binder, fr) -> tuple[sp.Matrix, list]:
    R, p = fr[-1] if fr else (sp.eye(3), [ZERO] * 3)
    E = ch.end
    pe = [p[i] + sum((R[i, k] * E[k, 3] for k in range(3)), ZERO) for i in range(3)]
    return R * E[:3, :3], pe


def jacobian(ch: Serial, B: Binder, fr, pe) -> tuple[list, list]:
    """(Jv, Jw): columns of the geometric Jacobian, base frame."""
    Jv, Jw = [], []
    for j, (R, p) in enumerate(fr):
        J = ch.joints[j]
        z = [J.sign * R[i, J.axis] for i in range(3)]
        if J.kind == "R":
            Jv.append(cross(z, [pe[i] - p[i] for i in range(3)]))
            Jw.append(z)
        else:
            Jv.append(z)
            Jw.append([ZERO] * 3)
    return Jv, Jw


def rnea(ch: Serial, B: Binder, qd=True, qdd=True, gravity=True, tag="") -> list:
    """Joint torques (forces) of the recursive Newton-Euler algorithm."""
    n = ch.n
    w, dw = [ZERO] * 3, [ZERO] * 3
    a = [-g for g in ch.gravity] if gravity else [ZERO] * 3
    W, DW, A, L = [], [], [], []
    for j in range(n):
        J = ch.joints[j]
        R, p = ch.link(j)
        e = J.e
        vj = ch.qd[j] if qd else ZERO
        aj = ch.qdd[j] if qdd else ZERO
        # the origin's acceleration (frame j-1), then everything in frame j
        ap = [a[i] + cross(dw, p)[i] + cross(w, cross(w, p))[i] for i in range(3)]
        ap = mtv(R, B.vec(ap, f"{tag}ap{j + 1}"))
        wr = B.vec(mtv(R, w), f"{tag}wr{j + 1}")
        dwr = mtv(R, dw)
        if J.kind == "R":
            w_j = [wr[i] + vj * e[i] for i in range(3)]
            dw_j = [dwr[i] + aj * e[i] + cross(wr, [vj * x for x in e])[i] for i in range(3)]
            a_j = ap
        else:
            w_j, dw_j = wr, dwr
            a_j = [ap[i] + aj * e[i] + 2 * cross(wr, [vj * x for x in e])[i] for i in range(3)]
        w, dw, a = B.vec(w_j, f"{tag}w{j + 1}"), B.vec(dw_j, f"{tag}dw{j + 1}"), \
            B.vec(a_j, f"{tag}a{j + 1}")
        W.append(w)
        DW.append(dw)
        A.append(a)
        L.append((R, p))
    F, N = [ZERO] * 3, [ZERO] * 3
    tau = [ZERO] * n
    for j in reversed(range(n)):
        b = ch.bodies[j]
        w, dw, a = W[j], DW[j], A[j]
        mc, Io = list(b.mc), b.Io
        f = [b.m * a[i] + cross(dw, mc)[i] + cross(w, cross(w, mc))[i] for i in range(3)]
        Iw = B.vec(mv(Io, w), f"{tag}Iw{j + 1}")
        nn = [mv(Io, dw)[i] + cross(w, Iw)[i] + cross(mc, a)[i] for i in range(3)]
        if j + 1 < n:
            R1, p1 = L[j + 1]
            RF = B.vec(mv(R1, F), f"{tag}RF{j + 2}")
            RN = mv(R1, N)
            f = [f[i] + RF[i] for i in range(3)]
            nn = [nn[i] + RN[i] + cross(p1, RF)[i] for i in range(3)]
        F, N = B.vec(f, f"{tag}F{j + 1}"), B.vec(nn, f"{tag}N{j + 1}")
        J = ch.joints[j]
        tau[j] = J.sign * (N[J.axis] if J.kind == "R" else F[J.axis])
    return tau


def crba(ch: Serial, B: Binder, tag="") -> sp.Matrix:
    """The joint-space inertia matrix D by composite rigid bodies."""
    n = ch.n
    L = [ch.link(j) for j in range(n)]
    comp = [None] * n
    m, mc, Io = ZERO, [ZERO] * 3, sp.zeros(3, 3)
    for j in reversed(range(n)):
        bj = ch.bodies[j]
        if j + 1 < n:
            R, p = L[j + 1]
            p = [x for x in p]
            # the composite of bodies j+1..n in frame j: rotate, then move the
            # origin by -p (Io about p -> about the origin: the parallel axes)
            mcr = B.vec(mv(R, mc), f"{tag}cmr{j + 2}")
            Ir = B.mat(R * Io * R.T, f"{tag}cIr{j + 2}_", symmetric=True)
            pp = sum((x * x for x in p), ZERO)
            pc = sum((p[i] * mcr[i] for i in range(3)), ZERO)
            Ish = sp.Matrix(3, 3, lambda a_, b_: Ir[a_, b_]
                            + m * ((pp if a_ == b_ else 0) - p[a_] * p[b_])
                            + 2 * (pc if a_ == b_ else 0) - p[a_] * mcr[b_] - mcr[a_] * p[b_])
            m = m + bj.m
            mc = [mcr[i] + (m - bj.m) * p[i] + bj.mc[i] for i in range(3)]
            Io = Ish + bj.Io
        else:
            m, mc, Io = bj.m, list(bj.mc), sp.Matrix(bj.Io)
        mc = B.vec(mc, f"{tag}cm{j + 1}")
        Io = B.mat(Io, f"{tag}cI{j + 1}_", symmetric=True)
        comp[j] = (m, mc, Io)
    D = sp.zeros(n, n)
    for j in range(n):
        J = ch.joints[j]
        m, mc, Io = comp[j]
        e = J.e
        if J.kind == "R":  # spatial force of the composite for a unit qdd_j
            f, nn = cross(e, mc), mv(Io, e)
        else:
            f, nn = [m * x for x in e], cross(mc, e)
        f = B.vec(f, f"{tag}Df{j + 1}_{j + 1}")
        nn = B.vec(nn, f"{tag}Dn{j + 1}_{j + 1}")
        for i in range(j, -1, -1):
            Ji = ch.joints[i]
            D[i, j] = D[j, i] = Ji.sign * (nn[Ji.axis] if Ji.kind == "R" else f[Ji.axis])
            if i > 0:
                R, p = L[i]
                f2 = B.vec(mv(R, f), f"{tag}Df{j + 1}_{i}")
                nn = B.vec([x + y for x, y in zip(mv(R, nn), cross(p, f2))], f"{tag}Dn{j + 1}_{i}")
                f = f2
    return D


def energies(ch: Serial, B: Binder, fr, tag="") -> tuple[sp.Expr, sp.Expr]:
    """(kinetic, potential) energy."""
    n = ch.n
    w, v = [ZERO] * 3, [ZERO] * 3
    K = ZERO
    P = ZERO
    for j in range(n):
        J = ch.joints[j]
        R, p = ch.link(j)
        vp = mtv(R, B.vec([v[i] + cross(w, p)[i] for i in range(3)], f"{tag}vp{j + 1}"))
        wr = mtv(R, w)
        e = J.e
        if J.kind == "R":
            w = [wr[i] + ch.qd[j] * e[i] for i in range(3)]
            v = vp
        else:
            w = wr
            v = [vp[i] + ch.qd[j] * e[i] for i in range(3)]
        w, v = B.vec(w, f"{tag}kw{j + 1}"), B.vec(v, f"{tag}kv{j + 1}")
        b = ch.bodies[j]
        Iw = mv(b.Io, w)
        K += b.m * sum((x * x for x in v), ZERO) + 2 * sum(
            (v[i] * cross(w, list(b.mc))[i] for i in range(3)), ZERO) + sum(
            (w[i] * Iw[i] for i in range(3)), ZERO)
        R0, p0 = fr[j]
        com = [b.m * p0[i] + sum((R0[i, k] * b.mc[k] for k in range(3)), ZERO) for i in range(3)]
        P -= sum((ch.gravity[i] * com[i] for i in range(3)), ZERO)
    return K / 2, P


def derivative_defs(ch: Serial, B: Binder, exprs: list, jnum: int, tag: str) -> list:
    """d expr / d q_jnum (0-based) for expressions in B's definitions, by the
    chain rule through them: every definition's derivative is bound in turn
    (only those the expressions need)."""
    s, c, q = ch.s[jnum], ch.c[jnum], ch.q[jnum]
    J = ch.joints[jnum]
    base = {s: c, c: -s} if J.kind == "R" else {q: sp.Integer(1)}
    dsym: dict = {}
    need = set()
    todo = [x for e in exprs for x in sp.sympify(e).free_symbols]
    defs = dict(B.defs)
    while todo:
        x = todo.pop()
        if x in defs and x not in need:
            need.add(x)
            todo.extend(defs[x].free_symbols)

    def d(e):
        e = sp.sympify(e)
        out = ZERO
        for x in e.free_symbols:
            dx = base.get(x, dsym.get(x, ZERO))
            if dx != 0:
                out += sp.diff(e, x) * dx
        return out

    for sym, e in list(B.defs):
        if sym in need:
            dsym[sym] = B(d(e), f"{tag}{sym}")
    return [d(e) for e in exprs]
