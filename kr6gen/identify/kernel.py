"""The base regressor as a kernel: Y_b(q, qd, qdd) derived for fewest operations
and printed for few live temporaries.

What it computes is regressor.py's Y restricted to base.py's columns, exactly:
the same standard parameters in the same order, the same base parameters.
How differs in two ways.

The link-wrench form.  regressor.py writes block (i, j) of Y, the ten
coefficients of body j's parameters in tau_i, out for each pair from joint
i's unit twist (z_ij, v_ij) in frame j and body j's motion (w, dw, a).  Here
each of body j's parameters k first gets its wrench (f_jk, n_jk) about frame
j's origin in frame j, the wrench the body exerts per unit of that parameter
(the columns of the link regressor of Atkeson, An & Hollerbach 1986), once
per body:

    m:      f = a,                                 n = 0
    mc_k:   f = dw x e_k + w (w . e_k) - e_k (w . w),  n = e_k x a
    I_ab:   f = 0,   n = E_ab dw + w x (E_ab w),   E_ab = e_a e_b^T + e_b e_a^T
            (E_aa = e_a e_a^T)

and then Y_ij,k = v_ij . f_jk + z_ij . n_jk for every joint i <= j: a dot
product of at most six terms, most of them zero (a moment column has no
force, a first-moment column's moment has two components, and z_ij, v_ij
are sparse where axes are parallel or perpendicular).  The expressions per
pair that regressor.py forms (z x w, w . v, v x dw) are gone; what the
pairs share is the wrench, bound once as a named intermediate.  The UR5 of
example-robot-data: 830 operations after CSE (regressor.py's form) against
666 here, the n sign calls aside; its generated inverse dynamics has 331.

The print order.  A 6-joint arm's Y_b has a few hundred outputs; printed after
all temporaries (the default), every intermediate an output reads stays live
to the end, and the compiler spills most of them.  print_order writes each
output as soon as the temporaries it reads are computed, body by body (body
j's outputs in every row, then body j + 1's), each temporary just before the
first statement that reads it: the UR5's kernel then ran in about 108
instead of 127 ns in one run (gcc 12 -O2, the same operations, its outputs
not summed).
"""

from __future__ import annotations

import sympy as sp

from ..codegen.ir import Block, build_block, reads
from ..derive.binder import Binder
from ..derive.recursive import cross
from ..derive.serial import Serial
from .regressor import (INERTIA_INDEX, LINK_KINDS, ZERO, Regressor, _dot, _kinematics,
                        drive_columns, joint_twists, standard_params)


def link_wrenches(B: Binder, w, dw, a, tag: str) -> dict:
    """{parameter kind: (f, n)}: the wrench about frame j's origin, in frame j,
    that body j moving with (w, dw, a) exerts per unit of each of its ten
    standard parameters (module docstring); the non-trivial components bound
    in B (tag names them)."""
    out = {"m": (list(a), [ZERO] * 3)}
    ww = B(_dot(w, w), f"{tag}ww")
    for k in range(3):
        e = [ZERO] * 3
        e[k] = sp.Integer(1)
        dwe = cross(dw, e)
        f = [dwe[i] + w[i] * w[k] - e[i] * ww for i in range(3)]
        out[LINK_KINDS[1 + k]] = (B.vec(f, f"{tag}f{'xyz'[k]}"), cross(e, a))
    for kind in LINK_KINDS[4:]:
        p, r = INERTIA_INDEX[kind]
        E = sp.zeros(3, 3)
        E[p, r] = E[r, p] = 1
        Ew = [sum((E[i, c] * w[c] for c in range(3)), ZERO) for i in range(3)]
        Edw = [sum((E[i, c] * dw[c] for c in range(3)), ZERO) for i in range(3)]
        wEw = cross(w, Ew)
        out[kind] = ([ZERO] * 3, B.vec([Edw[i] + wEw[i] for i in range(3)],
                                       f"{tag}n{kind[2:]}"))
    return out


def regressor(ch: Serial, drive: bool = True) -> Regressor:
    """Y(q, qd, qdd) of the chain in the link-wrench form: the same entries as
    kr6gen.identify.regressor.regressor (tau = Y pi, pi in its order), as
    functions, with other intermediates."""
    n = ch.n
    B = Binder()
    W, DW, A, L = _kinematics(ch, B)
    params = standard_params(ch, drive)
    Y = [[ZERO] * len(params) for _ in range(n)]
    Z: dict = {}
    V: dict = {}
    for j in range(n):
        joint_twists(B, ch, L, Z, V, j)
        wr = link_wrenches(B, W[j], DW[j], A[j], f"yl{j + 1}")
        for i in range(j + 1):
            for k, kind in enumerate(LINK_KINDS):
                f, nn = wr[kind]
                Y[i][10 * j + k] = _dot(V[i, j], f) + _dot(Z[i, j], nn)
    return Regressor(ch, B.defs, Y, params, drive, drive_columns(Y, ch, n, drive))


def print_order(block: Block, groups: list[list[str]]) -> tuple[str, ...]:
    """An order for block.order: the outputs group by group (each group's
    targets in the given order, then the outputs no group names, in the
    block's order), each temporary just before the first temporary or output
    that reads it (depth first, the operands in the order written).  Every
    temporary the block holds is named once (the unread ones last: the
    prologue keeps only what is read, so there are none in a built block)."""
    node_of = dict(block.temps)
    out_node = dict(block.outputs)
    done: set[str] = set()
    order: list[str] = []

    def need(name: str) -> None:
        # iterative depth-first: operands before the temporary that reads them
        stack = [(name, False)]
        while stack:
            nm, expanded = stack.pop()
            if nm in done or nm not in node_of:
                continue
            if expanded:
                done.add(nm)
                order.append(nm)
                continue
            stack.append((nm, True))
            for r in sorted(reads(node_of[nm]), reverse=True):
                if r not in done and r in node_of:
                    stack.append((r, False))

    placed: set[str] = set()
    seq = [t for g in groups for t in g] + [t for t, _ in block.outputs]
    for target in seq:
        if target in placed or target not in out_node:
            continue
        for r in sorted(reads(out_node[target])):
            need(r)
        placed.add(target)
        order.append(target)
    for name, _ in block.temps:
        if name not in done:
            done.add(name)
            order.append(name)
    return tuple(order)


def body_groups(reg: Regressor, base, target: str = "Yb") -> list[list[str]]:
    """The targets of Y_b (n x len(base), row-major) grouped by the body (or the
    joint, for drive parameters) whose parameter each column is, inner bodies
    first; within a group row by row."""
    r = len(base)
    owner = [reg.params[k].joint for k in base]
    groups = []
    for j in range(1, reg.n + 1):
        groups.append([f"{target}[{i * r + c}]" for i in range(reg.n) for c in range(r)
                       if owner[c] == j])
    return groups


def base_regressor_block(reg: Regressor, base, target: str = "Yb"):
    """(block, outputs, defs, names, prologue) of the kernel Y_b = Y[:, base]
    (row-major n x len(base) into target[]): sg_j as sign(qd_j) (an IR call,
    sign(0) = 0), the block CSE'd by build_block and in print_order by body.
    outputs, defs, names and prologue are what a Spec holds."""
    sign = {s: sp.sign(q) for s, q in zip(reg.sg, reg.chain.qd)}
    outs = [(t, sp.sympify(e).xreplace(sign)) for t, e in reg.outputs(target, columns=base)]
    defs = [(s, e.xreplace(sign)) for s, e in reg.defs]
    names = {k: v for k, v in reg.names().items() if k not in sign}
    pro = reg.prologue()
    b = build_block(outs, names, prologue=pro, defs=defs)
    b = Block(temps=b.temps, outputs=b.outputs, inputs=b.inputs,
              order=print_order(b, body_groups(reg, base, target)))
    return b, outs, defs, names, pro
