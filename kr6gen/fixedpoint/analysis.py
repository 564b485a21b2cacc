"""Three-address lowering, range analysis, Q formats and error bounds of a Block.

Every interior node of a Block's op trees becomes one statement

    const int32_t t = kr6x_n_(kr6x_rsh_(E, s));

(kr6x_n_ narrows int64 to int32: a plain cast, or with KR6X_CHECK_RANGE
defined a checked one that aborts on overflow, for the sanitizer and fuzz
builds), where E is an exact int64 expression of the operands (a product of two int32
values, or a sum of two int32 values aligned to a common scale by exact
multiplications by powers of two), and kr6x_rsh_ divides by 2^s rounding to
nearest (ties toward +infinity).  So each statement rounds at most once, by at
most half a unit in the last place of its format, 2^-(f+1).

Range analysis.  The declared domain (a box of input intervals) is cut into
sub-boxes along the angle inputs; on each sub-box, interval arithmetic (with
outward rounding, kr6gen.fixedpoint.interval) encloses the exact real value of
every node.  sin and cos of an angle interval are enclosed exactly (extrema
tested).  Sub-boxes cover the domain, so the union of their intervals encloses
every value the node takes over the whole domain.

Error bounds.  With ea, eb bounds on |computed - exact| of the operands and
A, B their exact ranges on the sub-box:

    add/sub : e = ea + eb                    + rounding (2^-(f+1) if s > 0, else 0)
    mul     : e = |A| eb + |B| ea + ea eb    + rounding
    neg     : e = ea                           (exact)
    const c : e = |c - C 2^-fc|                (computed exactly, in rationals)
    sin/cos : e = the elementary function's proven bound (kr6gen.fixedpoint.elementary)

These are exact identities on |(a + da)(b + db) - ab| etc. plus the one
rounding, so the bound holds for every point of the sub-box; the bound of an
output is the maximum over the sub-boxes.  All bound arithmetic is on
nonnegative doubles, each result multiplied by (1 + 2^-50) to cover its own
roundings (interval.up).

Formats.  The computed value lies in [lo - e, hi + e]; a node gets the largest
number of fraction bits f (no more than its exact int64 expression carries)
with max(|lo|, |hi|) + e + 2^-(f+1) <= (2^31 - 1) 2^-f, so no int32 can
overflow anywhere in the domain, and no int64 either: products of two int32
are below 2^62, aligned sums below 2^62, and the rounding adds at most 2^61.
A node whose magnitude bound reaches 2^31 (f < 0 would be needed) or is not
finite raises FixedPointError naming the kernel and the node: the variant
leaves that kernel out, with the reason (kr6gen.fixedpoint.render.build_fixed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..codegen.ir import Block, Node
from . import interval as iv

IMAX = 2 ** 31 - 1
FMAX = 62  # fraction bits of a constant at most
MAX_ALIGN = 30  # an int32 aligned by at most 2^30 stays below 2^61


class FixedPointError(ValueError):
    """Generation cannot give a node a 32-bit format; names the kernel and node."""


@dataclass
class Val:
    c: str  # C spelling: a variable name or an integer literal
    f: int  # fraction bits: value = integer * 2^-f
    lo: np.ndarray  # exact range, per sub-box
    hi: np.ndarray
    err: np.ndarray  # bound on |computed - exact|, per sub-box
    kind: str = "temp"  # in | const | temp | trig
    ival: int | None = None  # the integer, for constants

    @property
    def rng(self):
        return (self.lo, self.hi)

    @property
    def mag(self):
        return iv.mag(self.rng)


@dataclass
class Stmt:
    target: str  # C lvalue
    expr: str  # C expression of type int32_t
    f: int
    decl: bool  # declare `const int32_t target`
    kind: str  # mul add sub neg cvt const sincos
    comment: str = ""


@dataclass
class Counts:
    mul: int = 0  # 32x32->64 products
    add: int = 0  # 64-bit additions/subtractions
    shift: int = 0  # rounding shifts
    sincos: int = 0
    div: int = 0  # exact int64 divisions (reciprocals)

    def text(self) -> str:
        d = f", {self.div} div (int64)" if self.div else ""
        return (f"{self.mul} mul (32x32->64), {self.add} add, {self.shift} rounding shifts{d}, "
                f"{self.sincos} sincos ({self.mul + self.add + self.shift + self.div} integer "
                f"ops + {self.sincos} sincos)")


def fits(f: int, m: float) -> bool:
    """Does a value of magnitude <= m, rounded to f fraction bits, fit an int32?"""
    return m + 2.0 ** -(f + 1) <= IMAX * 2.0 ** -f


def best_frac(m: float, cap: int) -> int | None:
    """Largest f <= cap at which magnitude m fits; None if none >= 0."""
    if not math.isfinite(m):
        return None
    f = cap
    if m > 0:
        f = min(cap, 30 - math.floor(math.log2(m)) + 1)
    while f >= 0 and not fits(f, m):
        f -= 1
    return f if f >= 0 else None


def quantize(c: float, f: int) -> tuple[int, float]:
    """The integer nearest c 2^f (ties up) and the exact |c - C 2^-f| (upper bound)."""
    x = Fraction(c) * (Fraction(2) ** f)
    n = math.floor(x + Fraction(1, 2))
    e = abs(Fraction(c) - Fraction(n) / (Fraction(2) ** f))
    return n, float(iv.up(float(e))) if e else 0.0


def const_frac(c: float) -> int:
    if c == 0:
        return FMAX
    f = best_frac(abs(c), FMAX)
    if f is None:
        raise FixedPointError(f"constant {c!r} does not fit 32 bits")
    return f


def lit(n: int) -> str:
    return f"({n})" if n < 0 else str(n)


def pow2(k: int) -> str:
    return str(2 ** k) if k <= 30 else f"INT64_C({2 ** k})"


class Lowering:
    """Lowers one Block (or several sharing inputs) to statements, with ranges and bounds.

    inputs: {IR name: Val} for the block's inputs (already clamped locals);
    angles: {IR name: Val} the same angles, whose sin/cos the block may call;
    trig:   (bound, f) of the sincos function, and the C name of the function.
    """

    def __init__(self, kernel: str, inputs: dict[str, Val], trig_err: float, trig_f: int,
                 sincos: str, nbox: int):
        self.kernel = kernel
        self.env: dict[str, Val] = dict(inputs)
        self.trig_err = trig_err
        self.trig_f = trig_f
        self.sincos_fn = sincos
        self.nbox = nbox
        self.stmts: list[Stmt] = []
        self.counts = Counts()
        self.sincos_done: dict[str, tuple[Val, Val]] = {}
        self.sign_done: dict[str, Val] = {}
        self.vals: dict[str, Val] = {}  # every named statement's Val (for the report)

    # -- leaves --------------------------------------------------------------
    def const(self, c: float) -> Val:
        f = const_frac(c)
        n, e = quantize(c, f)
        z = np.zeros(self.nbox)
        return Val(lit(n), f, z + c, z + c, z + e, kind="const", ival=n)

    def trig(self, fname: str, arg: Node) -> Val:
        if arg[0] != "var" or arg[1] not in self.env or self.env[arg[1]].kind != "in":
            raise FixedPointError(f"kernel {self.kernel}: {fname} of a computed argument "
                                  f"{arg!r}; the fixed variant takes sin/cos of inputs only")
        name = arg[1]
        if name not in self.sincos_done:
            a = self.env[name]
            cs = f"sin_{a.c}", f"cos_{a.c}"
            sl, sh = iv.sin(a.rng)
            cl, ch = iv.cos(a.rng)
            e = np.zeros(self.nbox) + self.trig_err
            sv = Val(cs[0], self.trig_f, sl, sh, e, kind="trig")
            cv = Val(cs[1], self.trig_f, cl, ch, e, kind="trig")
            self.stmts.append(Stmt(f"{cs[0]}, {cs[1]}",
                                   f"{self.sincos_fn}({a.c}, &{cs[0]}, &{cs[1]})",
                                   self.trig_f, False, "sincos"))
            self.counts.sincos += 1
            self.sincos_done[name] = (sv, cv)
            self.vals[cs[0]], self.vals[cs[1]] = sv, cv
        return self.sincos_done[name][0 if fname == "sin" else 1]

    def sign(self, arg: Node) -> Val:
        """sign(x) of an input (the drives' Coulomb friction, of qd): -1, 0 or 1 as an
        int32 with f = 0, exact (an input's sign is the sign of its exact value)."""
        if arg[0] != "var" or arg[1] not in self.env or self.env[arg[1]].kind != "in":
            raise FixedPointError(f"kernel {self.kernel}: sign of a computed argument "
                                  f"{arg!r}; the fixed variant takes the sign of inputs only")
        a = self.env[arg[1]]
        name = f"sg_{a.c}"
        if name not in self.sign_done:
            self.stmts.append(Stmt(name, f"({a.c} > 0) - ({a.c} < 0)", 0, True, "sign"))
            z = np.zeros(self.nbox)
            self.sign_done[name] = self.vals[name] = Val(name, 0, np.sign(a.lo), np.sign(a.hi),
                                                         z, kind="temp")
        return self.sign_done[name]

    # -- statements ----------------------------------------------------------
    def _finish(self, target: str, decl: bool, kind: str, E: str, FE: int, lo, hi, eprop,
                force_f: int | None, comment: str = "") -> Val:
        m = float(np.max(iv.mag((lo, hi)) + eprop))
        if force_f is None:
            f = best_frac(m, FE)
            if f is None:
                raise FixedPointError(
                    f"kernel {self.kernel}: temporary {target} needs more than 32 bits: "
                    f"|value| <= {m:.6g} over the declared domain (>= 2^31); narrow the "
                    f"domain or rescale the model")
        else:
            f = force_f
            if not fits(f, m):
                raise FixedPointError(
                    f"kernel {self.kernel}: output {target} (|value| <= {m:.6g}) does not "
                    f"fit its format Q{31 - f}.{f}")
        s = FE - f
        if s > 62:
            # |E| < 2^62 (every exact int64 expression is), so E 2^-s lies in (-1/2, 1/2):
            # rounded to nearest it is exactly 0 (a product with a constant below the
            # finest format, a gravity of 5e-324 m/s^2). The error is |0 - exact| <=
            # max |exact|, and also the propagated error plus half a unit.
            err = np.minimum(iv.mag((lo, hi)), iv.up(eprop + 2.0 ** -(f + 1)))
            self.stmts.append(Stmt(target, "0", f, decl, "const", comment))
            v = Val(target, f, lo, hi, err)
            self.vals[target] = v
            return v
        if s > 0:
            expr = f"kr6x_n_({self.rsh}({E}, {s}))"
            rnd = 2.0 ** -(f + 1)
            self.counts.shift += 1
        elif s == 0:
            expr = E[len("(int64_t)"):] if kind == "cvt" else f"kr6x_n_({E})"
            rnd = 0.0
        else:
            expr = f"kr6x_n_(({E}) * {pow2(-s)})"
            rnd = 0.0
        err = iv.up(eprop + rnd)
        self.stmts.append(Stmt(target, expr, f, decl, kind, comment))
        v = Val(target, f, lo, hi, err)
        self.vals[target] = v
        return v

    rsh = "kr6x_rsh_"

    @staticmethod
    def term(v: Val, k: int) -> str:
        """v as an exact int64 term scaled by 2^k (k <= 30)."""
        if k == 0:
            return v.c if v.kind == "const" else f"(int64_t){v.c}"
        return f"(int64_t){v.c} * {pow2(k)}"

    def fold(self, target, decl, force_f, rng, exact: Fraction, eprop) -> Val:
        """Two constants combined at generation time (a constant D's L diag(d) L^T
        multiplies constant entries by constant reciprocals): `exact`, the result of
        their represented values in exact arithmetic, rounded once to the finest format
        its magnitude allows (an output's format where force_f is given); the error
        bound is the operands' propagated (eprop) plus that rounding."""
        lo, hi = rng
        m = float(iv.up(float(abs(exact))))
        f = const_frac(m) if force_f is None else force_f
        if not fits(f, m):
            raise FixedPointError(f"kernel {self.kernel}: constant {target} (|value| <= "
                                  f"{m:.6g}) does not fit its format Q{31 - f}.{f}")
        n = math.floor(exact * Fraction(2) ** f + Fraction(1, 2))
        q = abs(exact - Fraction(n) / Fraction(2) ** f)
        err = iv.up(eprop + (float(iv.up(float(q))) if q else 0.0))
        if force_f is None:
            v = Val(lit(n), f, lo, hi, err, kind="const", ival=n)
        else:
            self.stmts.append(Stmt(target, lit(n), f, decl, "const"))
            v = Val(target, f, lo, hi, err)
        self.vals[target] = v
        return v

    def mul(self, a: Val, b: Val, target, decl, force_f):
        if a.kind == "const" and b.kind == "const":
            exact = Fraction(a.ival) * Fraction(b.ival) / Fraction(2) ** (a.f + b.f)
            return self.fold(target, decl, force_f, iv.mul(a.rng, b.rng), exact,
                             iv.up(a.mag * b.err + b.mag * a.err + a.err * b.err))
        if a.kind == "const":
            a, b = b, a
        same = a is b or (a.c == b.c and a.kind != "const")
        lo, hi = iv.sqr(a.rng) if same else iv.mul(a.rng, b.rng)
        eprop = iv.up(a.mag * b.err + b.mag * a.err + a.err * b.err)
        self.counts.mul += 1
        return self._finish(target, decl, "mul", f"(int64_t){a.c} * {b.c}", a.f + b.f, lo, hi,
                            eprop, force_f)

    def addsub(self, op: str, a: Val, b: Val, target, decl, force_f):
        # pre-round the finer operand if the two scales are more than 2^30 apart
        for which in (0, 1):
            x, y = (a, b) if which == 0 else (b, a)
            if x.f - y.f > MAX_ALIGN:
                fx = y.f + MAX_ALIGN
                if x.kind == "const":
                    n, e = quantize(float(Fraction(x.ival) / Fraction(2) ** x.f), fx)
                    x2 = Val(lit(n), fx, x.lo, x.hi, iv.up(x.err + e), kind="const", ival=n)
                else:
                    # a C identifier even when the target is an output element (h[1])
                    name = target.replace("[", "_").replace("]", "") + "_r"
                    x2 = self._finish(name, True, "cvt", f"(int64_t){x.c}", x.f,
                                      x.lo, x.hi, x.err, fx)
                if which == 0:
                    a = x2
                else:
                    b = x2
        if a.kind == "const" and b.kind == "const":
            sa = Fraction(a.ival) / Fraction(2) ** a.f
            sb = Fraction(b.ival) / Fraction(2) ** b.f
            rng = iv.add(a.rng, b.rng) if op == "add" else iv.sub(a.rng, b.rng)
            return self.fold(target, decl, force_f, rng, sa + sb if op == "add" else sa - sb,
                             iv.up(a.err + b.err))
        F = max(a.f, b.f)
        ta, tb = self.term(a, F - a.f), self.term(b, F - b.f)
        lo, hi = iv.add(a.rng, b.rng) if op == "add" else iv.sub(a.rng, b.rng)
        eprop = iv.up(a.err + b.err)
        self.counts.add += 1
        sym = "+" if op == "add" else "-"
        return self._finish(target, decl, op, f"{ta} {sym} {tb}", F, lo, hi, eprop, force_f)

    def neg(self, a: Val, target, decl, force_f):
        if a.kind == "const":  # -C at the same scale: exact
            return Val(lit(-a.ival), a.f, -a.hi, -a.lo, a.err, kind="const", ival=-a.ival)
        lo, hi = iv.neg(a.rng)
        return self._finish(target, decl, "neg", f"-(int64_t){a.c}", a.f, lo, hi, a.err, force_f)

    def cvt(self, a: Val, target, decl, force_f):
        if a.kind == "const":
            n, e = quantize(float(a.lo[0]), force_f)
            self.stmts.append(Stmt(target, lit(n), force_f, decl, "const"))
            v = Val(target, force_f, a.lo, a.hi, np.zeros(self.nbox) + e)
            self.vals[target] = v
            return v
        return self._finish(target, decl, "cvt", f"(int64_t){a.c}", a.f, a.lo, a.hi, a.err,
                            force_f)

    def recip(self, a: Val, amin, target, decl=True, force_f=None) -> Val:
        """1/a by an exact int64 division rounded once (kr6x_recip_).

        amin (per box) is a proven lower bound on |exact a| on the boxes where the
        statement runs (the range analysis' own or a branch condition's); the exact
        range of 1/a follows, and |1/a~ - 1/a| = |a - a~| / (|a| |a~|) <= ea / (amin
        (amin - ea)) + the rounding (half a unit)."""
        amin = np.maximum(np.asarray(amin, float), 0.0)
        if not np.all(amin > a.err):
            raise FixedPointError(f"kernel {self.kernel}: divisor of {target} not bounded "
                                  f"away from 0 over the domain (|{a.c}| >= {float(amin.min()):.3g}"
                                  f", error {float(a.err.max()):.3g})")
        lo, hi = a.lo, a.hi
        pos, neg = lo >= amin, hi <= -amin
        big = 1.0 / amin
        rlo = np.where(pos, 1.0 / np.maximum(hi, amin), np.where(neg, 1.0 / np.minimum(lo, -amin), -big))
        rhi = np.where(pos, 1.0 / np.maximum(lo, amin), np.where(neg, 1.0 / np.minimum(hi, -amin), big))
        rlo, rhi = iv.widen(np.minimum(rlo, rhi), np.maximum(rlo, rhi))
        eprop = iv.up(a.err / (amin * (amin - a.err)))
        m = float(np.max(iv.mag((rlo, rhi)) + eprop))
        cap = min(62 - 1 - a.f, 31)
        f = best_frac(m, cap) if force_f is None else force_f
        if f is None or not fits(f, m):
            raise FixedPointError(f"kernel {self.kernel}: temporary {target} = 1/{a.c} needs "
                                  f"more than 32 bits: |value| <= {m:.6g}")
        k = f + a.f
        if k > 61:
            raise FixedPointError(f"kernel {self.kernel}: 1/{a.c} at {target} needs 2^{k}")
        self.counts.div += 1
        err = iv.up(eprop + 2.0 ** -(f + 1))
        self.stmts.append(Stmt(target, f"kr6x_n_(kr6x_recip_({a.c}, {k}))", f, decl, "recip"))
        v = Val(target, f, rlo, rhi, err)
        self.vals[target] = v
        return v

    def restrict(self, mask) -> "Lowering":
        """A child lowering over the boxes in mask (the statements of one branch)."""
        mask = np.asarray(mask, bool)
        child = Lowering(self.kernel, {}, self.trig_err, self.trig_f, self.sincos_fn,
                         int(mask.sum()))
        child.rsh = self.rsh
        child.counts = self.counts

        def cut(v: Val) -> Val:
            return Val(v.c, v.f, v.lo[mask], v.hi[mask], v.err[mask], v.kind, v.ival)

        child.env = {k: cut(v) for k, v in self.env.items()}
        child.sincos_done = {k: (cut(a), cut(b)) for k, (a, b) in self.sincos_done.items()}
        child.sign_done = {k: cut(v) for k, v in self.sign_done.items()}
        child.vals = {}
        return child

    def lower_temps(self, temps) -> None:
        """Lower (name, node) pairs into the environment, in order."""
        for name, node in temps:
            if node[0] == "var" or (node[0] == "call" and node[1] in ("sin", "cos", "sign")):
                self.env[name] = self.leaf(node)
            elif node[0] == "const":
                self.env[name] = self.const(node[1])
            else:
                self.env[name] = self.lower(node, name)

    # -- trees -----------------------------------------------------------------
    def lower(self, n: Node, target: str, decl: bool = True, force_f: int | None = None,
              _root: tuple | None = None) -> Val:
        """Lower node n; the root statement is `target` (formatted at force_f if given).

        Interior sub-trees become temporaries named <root>_1, <root>_2, ..."""
        root = _root if _root is not None else \
            (target.replace("[", "_").replace("]", ""), [0])

        def sub(m):
            if m[0] in ("var", "const", "call"):
                return self.leaf(m)
            root[1][0] += 1
            return self.lower(m, f"{root[0]}_{root[1][0]}", True, None, root)

        kind = n[0]
        if kind in ("var", "const", "call"):
            v = self.leaf(n)
            return v if force_f is None else self.cvt(v, target, decl, force_f)
        if kind == "neg":
            return self.neg(sub(n[1]), target, decl, force_f)
        a, b = sub(n[1]), sub(n[2])
        if kind == "mul":
            return self.mul(a, b, target, decl, force_f)
        if kind in ("add", "sub"):
            return self.addsub(kind, a, b, target, decl, force_f)
        raise FixedPointError(f"kernel {self.kernel}: operation {kind} at {target} is not "
                              f"supported by the fixed-point straight-line lowering")

    def leaf(self, n: Node) -> Val:
        if n[0] == "var":
            if n[1] not in self.env:
                raise FixedPointError(f"kernel {self.kernel}: unknown variable {n[1]}")
            return self.env[n[1]]
        if n[0] == "const":
            return self.const(n[1])
        if n[0] == "call" and n[1] in ("sin", "cos"):
            return self.trig(n[1], n[2])
        if n[0] == "call" and n[1] == "sign":
            return self.sign(n[2])
        raise FixedPointError(f"kernel {self.kernel}: call {n[1]} is not supported in a "
                              f"straight-line block")

    def block(self, b: Block, out_f: dict[str, int] | None = None) -> dict[str, Val]:
        """Lower the temps and outputs of b; outputs formatted at out_f[target] if given."""
        for name, node in b.temps:
            if node[0] == "var" or (node[0] == "call" and node[1] in ("sin", "cos", "sign")):
                self.env[name] = self.leaf(node)
                continue
            if node[0] == "const":
                self.env[name] = self.const(node[1])
                continue
            self.env[name] = self.lower(node, name)
        outs = {}
        for target, node in b.outputs:
            f = None if out_f is None else out_f[target]
            if f is None:
                # first pass: natural format, never emitted
                outs[target] = self.lower(node, target, False, None) \
                    if node[0] not in ("var", "const", "call") else self.leaf(node)
            else:
                outs[target] = self.lower(node, target, False, f)
        return outs
