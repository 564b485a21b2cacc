"""Expression kernels in fixed point: inputs clamped to the domain, one Block lowered.

Per kernel: input formats from the domain, the domain cut into sub-boxes along
the angles the block takes sin/cos of, a first lowering to learn the outputs'
ranges, the output array's format (one per array: the largest f that holds
every element), and the final lowering with the outputs at that format.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from ..codegen.ir import Block, Node
from ..kernels import Kernel
from .analysis import Counts, FixedPointError, Lowering, Stmt, Val, best_frac, lit
from .elementary import TRIG_F, SinCos

MAX_BOXES = 32768
IN_FMAX = 31  # an input or output format has at most 31 fraction bits (Q0.31)
# Joint angles have one format in every kernel that takes or returns them (the
# argument q, the IK's q_prev and q, the Newton IK's q_init and q, sincos): the
# largest f that holds every joint limit and a full turn [-pi, pi], since the
# closed-form IK can return any angle (on LIMITS): at most Q2.29 (|x| < 4).
ANGLE_FMAX = 29


@dataclass
class FxArg:
    name: str
    size: int
    out: bool
    f: int
    doc: str
    lo: list[float]  # inputs: the domain; outputs: the computed range (with errors)
    hi: list[float]
    lo_int: list[int] = field(default_factory=list)
    hi_int: list[int] = field(default_factory=list)
    bounds: list[float] = field(default_factory=list)  # outputs: |computed - exact|
    # outputs: the elements whose exact value is one constant over the whole domain (an
    # entry of D that no angle moves): their error is that constant's rounding to the
    # output format, the same at every input, so the bound is attained exactly
    constant: list[bool] = field(default_factory=list)
    ctype: str = "q"  # q (int32 fixed) | int (plain C int) | intp (int *)
    pointer: bool = True

    @property
    def qname(self) -> str:
        return f"Q{31 - self.f}.{self.f}"


@dataclass
class FxKernel:
    name: str
    brief: str
    doc: list[str]
    args: list[FxArg]
    lines: list[str]
    counts: Counts
    statuses: list[str]
    template: str | None = None
    blocks: dict = field(default_factory=dict)
    vals: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    statics: list[str] = field(default_factory=list)  # static helpers emitted before it
    extra: dict = field(default_factory=dict)  # kernel-specific analysis results


def walk(n: Node, fn):
    fn(n)
    if n[0] not in ("var", "const"):
        for a in n[1:]:
            if isinstance(a, tuple):
                walk(a, fn)


def block_vars(b: Block) -> tuple[set[str], set[str]]:
    """(variables read, variables taken sin/cos of) by the block."""
    used, angles = set(), set()

    def fn(n):
        if n[0] == "var":
            used.add(n[1])
        elif n[0] == "call" and n[1] in ("sin", "cos") and n[2][0] == "var":
            angles.add(n[2][1])

    for _, n in b.temps + b.outputs:
        walk(n, fn)
    return used, angles


def input_format(lo: float, hi: float, what: str = "an input") -> int:
    f = best_frac(max(abs(lo), abs(hi)), IN_FMAX)
    if f is None:
        raise FixedPointError(f"{what} range [{lo:.6g}, {hi:.6g}] does not fit 32 bits "
                              f"(|value| >= 2^31 needs more than 31 integer bits)")
    return f


def angle_format(q_intervals) -> int:
    """The joint-angle format: the joint limits and [-pi, pi] fit (see ANGLE_FMAX)."""
    return min([ANGLE_FMAX] + [input_format(lo, hi, "the joint limits' (q)")
                               for lo, hi in q_intervals])


def make_inputs(args, intervals: dict[str, list[tuple[float, float]]], angles: set[str],
                used: set[str]):
    """FxArgs of the inputs and the per-box input Vals."""
    fxargs, elems = [], []
    for a in args:
        ivs = intervals[a.name]
        f = angle_format(ivs) if a.name == "q" else \
            min(input_format(lo, hi, f"input {a.name}'s") for lo, hi in ivs)
        lo_i = [math.ceil(lo * 2 ** f) for lo, _ in ivs]
        hi_i = [math.floor(hi * 2 ** f) for _, hi in ivs]
        fxargs.append(FxArg(a.name, a.size, False, f, a.doc, [lo for lo, _ in ivs],
                            [hi for _, hi in ivs], lo_i, hi_i))
        for i in range(a.size):
            elems.append((f"{a.name}[{i}]", f"{a.name}_{i}", f, lo_i[i] / 2 ** f,
                          hi_i[i] / 2 ** f))
    split = sorted(e[0] for e in elems if e[0] in angles)
    n = max(1, int(round(MAX_BOXES ** (1.0 / max(1, len(split))))))
    while n ** len(split) > MAX_BOXES:
        n -= 1
    grids = {}
    if split:
        axes = []
        for name in split:
            e = next(x for x in elems if x[0] == name)
            edges = np.linspace(e[3], e[4], n + 1)
            axes.append(np.arange(n))
            grids[name] = edges
        mesh = np.meshgrid(*axes, indexing="ij")
        idx = {name: m.ravel() for name, m in zip(split, mesh)}
        nbox = n ** len(split)
    else:
        idx, nbox = {}, 1
    vals = {}
    for name, cname, f, lo, hi in elems:
        if name in grids:
            ed = grids[name]
            blo, bhi = ed[idx[name]], ed[idx[name] + 1]
            blo = np.where(idx[name] == 0, lo, blo)
            bhi = np.where(idx[name] == n - 1, hi, bhi)
        else:
            blo, bhi = np.full(nbox, lo), np.full(nbox, hi)
        vals[name] = Val(cname, f, blo, bhi, np.zeros(nbox), kind="in")
    return fxargs, vals, nbox, elems


IDENT = re.compile(r"[A-Za-z_]\w*")


def prune(stmts: list[Stmt], keep=()) -> tuple[list[Stmt], set[str]]:
    """The statements without the declared temporaries nothing reads (backwards
    liveness; output assignments are always kept), and the identifiers the kept ones
    read. A product with a constant below the finest format (a gravity of 5e-324
    m/s^2) is exactly 0 and leaves its operands unread; a joint_velocity without a
    regular branch leaves the cofactors of J unread: without this they would be
    unused variables (-Wunused-variable under -Werror)."""
    live, out = set(keep), []
    for s in reversed(stmts):
        targets = [x.strip() for x in s.target.split(",")]
        if (s.decl or s.kind == "sincos") and not any(x in live for x in targets):
            continue
        out.append(s)
        live |= set(IDENT.findall(s.expr))
    return out[::-1], live


def recount(stmts: list[Stmt]) -> Counts:
    """The operation counts of the statements that are emitted."""
    c = Counts()
    for s in stmts:
        c.mul += s.kind == "mul"
        c.add += s.kind in ("add", "sub")
        c.shift += "_rsh_(" in s.expr
        c.sincos += s.kind == "sincos"
        c.div += s.kind == "recip"
    return c


def read_inputs(used: set[str], live: set[str]) -> set[str]:
    """The inputs ("q[0]", ...) whose clamped locals (q_0, ...) the kept statements read."""
    return {n for n in used if n.replace("[", "_").replace("]", "") in live}


def clamp_lines(fxargs: list[FxArg], used: set[str], st: str = "st") -> list[str]:
    lines = []
    for a in fxargs:
        for i in range(a.size):
            call = f"kr6x_clamp_({a.name}[{i}], {lit(a.lo_int[i])}, {lit(a.hi_int[i])}, &{st})"
            if f"{a.name}[{i}]" in used:
                lines.append(f"const int32_t {a.name}_{i} = {call};")
            else:
                lines.append(f"(void){call};")
    return lines


def stmt_lines(stmts: list[Stmt]) -> list[str]:
    out = []
    for s in stmts:
        if s.kind == "sincos":
            out.append(f"int32_t {s.target};")
            out.append(f"{s.expr};")
        elif s.decl:
            out.append(f"const int32_t {s.target} = {s.expr};")
        else:
            out.append(f"{s.target} = {s.expr};")
    return out


def out_format(outs: dict[str, Val]) -> int:
    f = IN_FMAX
    for v in outs.values():
        m = float(np.max(v.mag + v.err))
        if m == 0.0:
            continue
        g = best_frac(m, IN_FMAX)
        if g is None:
            raise FixedPointError(f"output {v.c} (|value| <= {m:.6g}) does not fit 32 bits")
        f = min(f, g)
    return f


def lower_block(kname: str, block: Block, in_vals: dict[str, Val], nbox: int, sc: SinCos,
                out_f: dict[str, int] | None):
    low = Lowering(kname, in_vals, sc.bound, TRIG_F, sc.name, nbox)
    outs = low.block(block, out_f)
    return low, outs


def lower_expr_kernel(k: Kernel, intervals: dict, sc: SinCos) -> FxKernel:
    ins = [a for a in k.args if not a.out]
    (out_arg,) = [a for a in k.args if a.out]
    used, angles = block_vars(k.block)
    fxargs, vals, nbox, _ = make_inputs(ins, intervals, angles, used)
    _, first = lower_block(k.name, k.block, vals, nbox, sc, None)
    f = out_format(first)
    low, outs = lower_block(k.name, k.block, vals, nbox, sc, {t: f for t in first})
    targets = [t for t, _ in k.block.outputs]
    oa = FxArg(out_arg.name, out_arg.size, True, f, out_arg.doc,
               [float(np.min(outs[t].lo - outs[t].err)) for t in targets],
               [float(np.max(outs[t].hi + outs[t].err)) for t in targets],
               bounds=[float(np.max(outs[t].err)) for t in targets],
               constant=[is_constant(outs[t]) for t in targets])
    stmts, live = prune(low.stmts)
    lines = ["int st = KR6X_OK;"] + clamp_lines(fxargs, read_inputs(used, live)) + \
        stmt_lines(stmts) + ["return st;"]
    return FxKernel(k.name, k.brief, list(k.doc), fxargs + [oa], lines, recount(stmts),
                    ["OK", "CLAMPED"], vals=low.vals)


def is_constant(v: Val) -> bool:
    """A nonzero output whose exact range is one value on every box (a constant entry)."""
    c = v.lo.flat[0]
    return bool(c != 0 and np.all(v.lo == c) and np.all(v.hi == c))
