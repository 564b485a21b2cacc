"""The IR between SymPy and the printers: CSE'd straight-line blocks of op trees.

SymPy expressions are turned once into small immutable op trees (Node) in a
canonical order.  Everything downstream reads these trees and nothing else:
the C printers (f64, f32), the op counter, the running error-bound evaluator
and the CasADi interpreter.  So what is counted, bounded and interpreted is
exactly what is printed, operation for operation.

Node kinds:
    ("var", name)            an input scalar or an earlier temporary
    ("const", value)         a real constant (a float)
    ("add", a, b) ("sub", a, b) ("mul", a, b) ("div", a, b)
    ("neg", a)
    ("call", fname, a[, b])  sin cos sqrt atan2
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

Node = tuple

FUNCS = {sp.sin: "sin", sp.cos: "cos", sp.atan2: "atan2", sp.acos: "acos"}


def _mul_chain(nodes: list[Node]) -> Node:
    out = nodes[0]
    for n in nodes[1:]:
        out = ("mul", out, n)
    return out


def to_node(e: sp.Expr, names: dict[sp.Symbol, str]) -> Node:
    """Convert a SymPy expression to an op tree, in SymPy's canonical print order."""
    if e.is_Symbol:
        return ("var", names[e])
    if e.is_Number:
        return ("const", float(e))
    if e.is_Add:
        terms = e.as_ordered_terms()
        first = terms[0]
        out = to_node(first, names)
        for t in terms[1:]:
            if t.could_extract_minus_sign():
                out = ("sub", out, to_node(-t, names))
            else:
                out = ("add", out, to_node(t, names))
        return out
    if e.is_Mul:
        coeff, rest = e.as_coeff_Mul()
        if coeff < 0:
            return ("neg", to_node(-e, names))
        num, den = [], []
        for f in sp.Mul.make_args(rest):
            if f.is_Pow and f.exp.is_Number and f.exp < 0:
                den.append(f.base ** (-f.exp))
            else:
                num.append(f)
        num = sorted(num, key=sp.default_sort_key)
        den = sorted(den, key=sp.default_sort_key)
        nodes = [to_node(f, names) for f in num]
        if coeff != 1:
            nodes.insert(0, ("const", float(coeff)))
        top = _mul_chain(nodes) if nodes else ("const", 1.0)
        if den:
            top = ("div", top, _mul_chain([to_node(f, names) for f in den]))
        return top
    if e.is_Pow:
        b, x = e.base, e.exp
        if x == sp.Rational(1, 2):
            return ("call", "sqrt", to_node(b, names))
        if x.is_Integer and x > 0:
            bn = to_node(b, names)
            if x <= 4:
                return _mul_chain([bn] * int(x))
            raise ValueError(f"power {x} needs a temporary; extend the IR")
        if x.is_Integer and x < 0:
            return ("div", ("const", 1.0), to_node(b ** (-x), names))
        if x == -sp.Rational(1, 2):
            return ("div", ("const", 1.0), ("call", "sqrt", to_node(b, names)))
        raise ValueError(f"unsupported power {e}")
    if e.func in FUNCS:
        return ("call", FUNCS[e.func], *[to_node(a, names) for a in e.args])
    raise ValueError(f"unsupported expression {e} ({e.func})")


@dataclass(frozen=True)
class OpCount:
    add: int = 0
    mul: int = 0
    div: int = 0
    neg: int = 0
    calls: tuple[tuple[str, int], ...] = ()

    @property
    def trig(self) -> int:
        return sum(n for f, n in self.calls if f in ("sin", "cos", "atan2", "acos"))

    @property
    def sqrt(self) -> int:
        return sum(n for f, n in self.calls if f == "sqrt")

    @property
    def total(self) -> int:
        """Arithmetic operations plus function calls (negations are free)."""
        return self.add + self.mul + self.div + sum(n for _, n in self.calls)

    def __add__(self, o: "OpCount") -> "OpCount":
        calls = dict(self.calls)
        for f, n in o.calls:
            calls[f] = calls.get(f, 0) + n
        return OpCount(self.add + o.add, self.mul + o.mul, self.div + o.div,
                       self.neg + o.neg, tuple(sorted(calls.items())))

    def text(self) -> str:
        parts = [f"{self.mul} mul", f"{self.add} add", f"{self.div} div"]
        parts += [f"{n} {f}" for f, n in self.calls]
        return ", ".join(parts) + f" ({self.total} ops)"

    def as_dict(self) -> dict:
        return {"mul": self.mul, "add": self.add, "div": self.div,
                "trig": self.trig, "sqrt": self.sqrt, "total": self.total,
                **{f: n for f, n in self.calls}}


def count(node: Node) -> OpCount:
    kind = node[0]
    if kind in ("var", "const"):
        return OpCount()
    if kind in ("add", "sub"):
        return OpCount(add=1) + count(node[1]) + count(node[2])
    if kind == "mul":
        return OpCount(mul=1) + count(node[1]) + count(node[2])
    if kind == "div":
        return OpCount(div=1) + count(node[1]) + count(node[2])
    if kind == "neg":
        return OpCount(neg=1) + count(node[1])
    out = OpCount(calls=((node[1], 1),))
    for a in node[2:]:
        out = out + count(a)
    return out


@dataclass(frozen=True)
class Block:
    """A straight-line block: temporaries, then outputs.

    temps:   ((name, node), ...) each assigned once, in order
    outputs: ((target, node), ...) target is a C lvalue such as "T[3]"
    """

    temps: tuple[tuple[str, Node], ...]
    outputs: tuple[tuple[str, Node], ...]
    inputs: tuple[str, ...] = field(default=())

    @property
    def ops(self) -> OpCount:
        total = OpCount()
        for _, n in self.temps + self.outputs:
            total = total + count(n)
        return total


def floatify(e: sp.Expr) -> sp.Expr:
    """Rational coefficients -> the nearest doubles (integers stay exact).

    Derivations run in exact rational arithmetic; the coefficients are rounded
    once, here, before CSE, so CSE cannot factor out a huge common rational."""
    reps = {a: sp.Float(float(a), 17) for a in e.atoms(sp.Rational) if not a.is_Integer}
    return e.xreplace(reps) if reps else e


def reads(n: Node, out: set | None = None) -> set:
    """The variable names an op tree reads (added to `out`, if given)."""
    out = set() if out is None else out
    if n[0] == "var":
        out.add(n[1])
    elif n[0] != "const":
        for a in n[1:]:
            if isinstance(a, tuple):
                reads(a, out)
    return out


class _Groups:
    """k a + k b - k c  ->  k u, u = a + b - c: the terms of a sum that share a
    numeric coefficient up to sign, factored (one multiplication instead of
    several).  Each distinct factored sum becomes a named intermediate u<i>
    (SymPy would distribute k back over an Add); the same sum (up to sign) in
    another expression is the same u, so D_22 = k (c2 s23 - c23 s2) + d and
    D_23 = k/2 (c2 s23 - c23 s2) + d' share it.  In exact arithmetic, before
    the coefficients are rounded."""

    def __init__(self, prefix: str):
        self.prefix = prefix
        self.defs: list[tuple[sp.Symbol, sp.Expr]] = []
        self.by_sum: dict = {}

    def name(self, e: sp.Expr) -> sp.Expr:
        """The symbol of sum e, or minus the symbol of -e."""
        if -e in self.by_sum:
            return -self.by_sum[-e]
        if e not in self.by_sum:
            sym = sp.Symbol(f"{self.prefix}{len(self.defs)}", real=True)
            self.by_sum[e] = sym
            self.defs.append((sym, e))
        return self.by_sum[e]

    def __call__(self, e: sp.Expr) -> sp.Expr:
        if e.is_Atom:
            return e
        args = [self(a) for a in e.args]
        if not e.is_Add:
            return e.func(*args)
        groups: dict = {}
        for t in sorted(args, key=sp.default_sort_key):
            coeff, rest = t.as_coeff_Mul()
            if coeff.is_Rational and coeff not in (1, -1) and rest != 1:
                groups.setdefault(abs(coeff), []).append((coeff, rest))
            else:
                groups.setdefault(None, []).append((1, t))
        out = []
        for k in sorted(groups, key=lambda x: (x is not None, sp.default_sort_key(x))):
            ts = groups[k]
            if k is None or len(ts) == 1:
                out += [c * r for c, r in ts]
            else:
                out.append(k * self.name(sp.Add(*[(c / k) * r for c, r in ts])))
        return sp.Add(*out)


def _reachable(temps: list[tuple[str, Node]], outs) -> list[tuple[str, Node]]:
    """The temporaries the outputs read, directly or through others (a def
    that no output needs is dropped)."""
    node_of = dict(temps)
    need, todo = set(), [n for _, n in outs]
    while todo:
        for name in reads(todo.pop()):
            if name in node_of and name not in need:
                need.add(name)
                todo.append(node_of[name])
    return [(name, node) for name, node in temps if name in need]


def _dependency_order(temps: list[tuple[str, Node]]) -> list[tuple[str, Node]]:
    """The temporaries, each after those it reads; otherwise in the given order
    (deterministic: the first ready temporary in the list goes next)."""
    own = {name for name, _ in temps}
    deps = [(name, node, reads(node) & own) for name, node in temps]
    done, out = set(), []
    while deps:
        for i, (name, node, d) in enumerate(deps):
            if d <= done:
                out.append((name, node))
                done.add(name)
                del deps[i]
                break
        else:
            raise ValueError(f"cyclic temporaries: {[n for n, _, _ in deps]}")
    return out


def build_block(outputs: list[tuple[str, sp.Expr]], names: dict[sp.Symbol, str],
                prologue: list[tuple[str, sp.Expr]] = (), prefix: str = "t",
                cse: bool = True, defs: list[tuple[sp.Symbol, sp.Expr]] = (),
                group: bool = True) -> Block:
    """CSE a list of (target, expr) into a Block; with `group`, also with the
    shared coefficients factored (_Groups), keeping whichever has fewer
    operations (ties: the plain one).

    `names` maps the input symbols to their C spelling.  `prologue` holds
    named temporaries computed before everything else (s1 = sin(q1), ...);
    only those the block uses are kept.  `defs` are named intermediates
    (symbol, expr) that the outputs (and later defs) may use, such as the
    entries of D and their derivatives in the inverse dynamics: they are CSE'd
    together with the outputs and become temporaries named after their symbols.
    The CSE symbols are numbered in SymPy's canonical order, so the block does
    not depend on hashing.
    """
    exprs = [sp.sympify(e) for _, e in list(defs) + list(outputs)]
    plain = _build(outputs, names, prologue, prefix, cse, list(defs), exprs)
    if not (group and cse):
        return plain
    grouping = _Groups("u")
    gexprs = [grouping(e) for e in exprs]
    if not grouping.defs:
        return plain
    grouped = _build(outputs, names, prologue, prefix, cse, grouping.defs + list(defs),
                     [e for _, e in grouping.defs] + gexprs)
    return grouped if grouped.ops.total < plain.ops.total else plain


def _build(outputs, names, prologue, prefix, cse, defs, exprs) -> Block:
    """build_block's work: exprs are those of defs, then of outputs."""
    names = dict(names)
    for sym, _ in defs:
        names[sym] = str(sym)
    exprs = [floatify(e) for e in exprs]
    if cse:
        repl, reduced = sp.cse(exprs, symbols=sp.numbered_symbols(prefix), order="canonical",
                               optimizations="basic")
    else:
        repl, reduced = [], exprs
    for sym, _ in repl:
        names[sym] = str(sym)
    nd = len(defs)
    temps = [(str(sym), to_node(val, names)) for sym, val in repl]
    temps += [(str(sym), to_node(r, names)) for (sym, _), r in zip(defs, reduced[:nd])]
    outs = tuple((t, to_node(r, names)) for (t, _), r in zip(outputs, reduced[nd:]))
    if defs:
        temps = _dependency_order(_reachable(temps, outs))

    # keep the prologue temporaries that are used, in their declared order
    used = set()
    for _, n in temps:
        reads(n, used)
    for _, n in outs:
        reads(n, used)
    pro = []
    for name, e in prologue:
        if name in used:
            pro.append((name, to_node(e, names)))
    return Block(temps=tuple(pro + temps), outputs=outs)
