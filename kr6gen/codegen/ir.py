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
    ("call", fname, a[, b])  sin cos sqrt atan2 sign
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

Node = tuple

FUNCS = {sp.sin: "sin", sp.cos: "cos", sp.atan2: "atan2", sp.acos: "acos", sp.sign: "sign"}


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
        # a positive term leads where there is one: -a + b would negate a
        # (one more instruction where the compiler keeps the order) for b - a
        lead = next((i for i, t in enumerate(terms) if not t.could_extract_minus_sign()), 0)
        terms = [terms[lead]] + terms[:lead] + terms[lead + 1:]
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
    order:   the printers' order of the temporaries (names) and outputs
             (targets) when it is not temps, then outputs: a kernel with
             hundreds of outputs (the base regressor) writes each output as
             soon as what it reads is computed, so that its temporaries need
             not stay live to the end (kr6gen.identify.kernel.print_order).
             It names every temporary and output once, each after the
             temporaries it reads; the analyses read temps and outputs and
             are unaffected (outputs never overlap inputs).
    """

    temps: tuple[tuple[str, Node], ...]
    outputs: tuple[tuple[str, Node], ...]
    inputs: tuple[str, ...] = field(default=())
    order: tuple[str, ...] = field(default=())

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


def _factor_symbols(t: sp.Expr) -> set:
    """The symbols a product term t of a sum has as factors (x in 3 x^2 y)."""
    out = set()
    for f in sp.Mul.make_args(t):
        b = f.base if f.is_Pow and f.exp.is_Integer and f.exp > 0 else f
        if b.is_Symbol:
            out.add(b)
    return out


def horner(e: sp.Expr) -> sp.Expr:
    """Greedy multivariate Horner form of every sum in e: the symbol that is a
    factor of the most terms (at least two; ties in SymPy's canonical order)
    is taken out, x a + x b + c -> x (a + b) + c, and the same again inside
    and outside.  A product of sums kept factored: each factoring saves a
    multiplication per term but one; CSE may lose a shared product, so
    build_block keeps this form only where the whole block gets shorter.
    Exact: only the distributive law."""
    if e.is_Atom:
        return e
    if not e.is_Add:
        return e.func(*[horner(a) for a in e.args])
    terms = [horner(t) for t in sp.Add.make_args(e)]
    count: dict = {}
    for t in terms:
        for x in _factor_symbols(t):
            count[x] = count.get(x, 0) + 1
    if not count or max(count.values()) < 2:
        return sp.Add(*terms)
    best = max(count.values())
    x = min((s for s, n in count.items() if n == best), key=sp.default_sort_key)
    inner = [t for t in terms if x in _factor_symbols(t)]
    rest = [t for t in terms if x not in _factor_symbols(t)]
    return sp.Mul(x, horner(sp.Add(*[t / x for t in inner])), evaluate=False) + horner(sp.Add(*rest))


# latencies in units of one add or mul (about 4 cycles on a current x86 or ARM
# core; a negation folds into its use): a division, and the inline table sin
# and cos after its argument (argument reduction, polynomials and combination:
# 13 dependent operations, kr6gen.codegen.trig)
DIV_LATENCY = 4
CALL_LATENCY = {"sin": 13, "cos": 13, "sqrt": 5, "atan2": 20, "acos": 20, "sign": 2}


def _chain(n: Node, kinds: tuple[str, ...], sign: int, out: list) -> None:
    """Flatten a tree of + and - (kinds add, sub, neg) or of * into signed terms."""
    kind = n[0]
    if kind in kinds:
        if kind == "neg":
            _chain(n[1], kinds, -sign, out)
        else:
            _chain(n[1], kinds, sign, out)
            _chain(n[2], kinds, -sign if kind == "sub" else sign, out)
    else:
        out.append((n, sign))


def schedule(b: Block) -> Block:
    """The block with every sum and every product re-associated for the
    shortest dependency chain: the terms' ready times estimated in order of
    the temporaries (inputs at 0, the table sin and cos CALL_LATENCY after their
    argument), the two earliest-ready terms are combined first (Huffman's rule,
    which minimises the latest finish for unit-latency combinations; ties in
    the order written).  The operation count is unchanged (a - b stays one
    subtraction; only an all-negative sum keeps a negation); only the
    rounding order changes, and every analysis (bounds, fixed-point formats,
    the interpreter) reads this block.  Why: a compiler may not re-associate
    IEEE sums, and SymPy's canonical order often puts a late term (one that
    waits for sin and cos) first, so the kernel waited on a chain of
    additions after its trigonometry (the KR 6's inverse dynamics: 22.0 to
    21.6 ns in one bench run, the same operations)."""
    ready: dict[str, int] = {}

    def go(n: Node) -> tuple[Node, int]:
        kind = n[0]
        if kind == "var":
            return n, ready.get(n[1], 0)
        if kind == "const":
            return n, 0
        if kind == "call":
            args = [go(a) for a in n[2:]]
            t = max(r for _, r in args) + CALL_LATENCY.get(n[1], 20)
            return (n[0], n[1], *[a for a, _ in args]), t
        if kind == "div":
            (a, ra), (c, rc) = go(n[1]), go(n[2])
            return ("div", a, c), max(ra, rc) + DIV_LATENCY
        if kind in ("add", "sub", "neg"):
            terms: list = []
            _chain(n, ("add", "sub", "neg"), 1, terms)
            if len(terms) == 1:  # a negation (or an even number of them)
                a, ra = go(terms[0][0])
                return (("neg", a) if terms[0][1] < 0 else a), ra
            items = []
            for i, (t, s) in enumerate(terms):
                t2, r = go(t)
                items.append((r, i, t2, s))
            if all(s < 0 for *_, s in items):
                # -(k a + b): the sign goes into a constant operand of one of the
                # products, -k a - b (else the sum keeps one negation)
                for j, (r, i, t2, s) in enumerate(items):
                    if t2[0] == "mul" and t2[1][0] == "const":
                        items[j] = (r, i, ("mul", ("const", -t2[1][1]), t2[2]), 1)
                        break
                    if t2[0] == "mul" and t2[2][0] == "const":
                        items[j] = (r, i, ("mul", t2[1], ("const", -t2[2][1])), 1)
                        break
            seq = len(items)
            while len(items) > 1:
                items.sort(key=lambda x: (x[0], x[1]))
                (ra, _, a, sa), (rb, _, c, sb) = items[0], items[1]
                if sa == sb:
                    node, s = ("add", a, c), sa
                elif sa > 0:
                    node, s = ("sub", a, c), 1
                else:
                    node, s = ("sub", c, a), 1
                items = items[2:] + [(max(ra, rb) + 1, seq, node, s)]
                seq += 1
            r, _, node, s = items[0]
            return (node, r) if s > 0 else (("neg", node), r)
        if kind == "mul":
            terms = []
            _chain(n, ("mul",), 1, terms)
            items = []
            for i, (t, _) in enumerate(terms):
                t2, r = go(t)
                items.append((r, i, t2))
            seq = len(items)
            while len(items) > 1:
                items.sort(key=lambda x: (x[0], x[1]))
                (ra, _, a), (rb, _, c) = items[0], items[1]
                items = items[2:] + [(max(ra, rb) + 1, seq, ("mul", a, c))]
                seq += 1
            return items[0][2], items[0][0]
        raise ValueError(f"schedule: unknown node {kind}")

    temps = []
    for name, node in b.temps:
        node2, r = go(node)
        ready[name] = r
        temps.append((name, node2))
    outs = tuple((t, go(node)[0]) for t, node in b.outputs)
    return Block(temps=tuple(temps), outputs=outs, inputs=b.inputs)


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
    shared coefficients factored (_Groups) and each of the two in Horner form
    (horner), keeping whichever has fewest operations (ties: the earlier, the
    plain one first), then re-associated for short dependency chains
    (schedule). Without `group` or `cse` (the spec's blocks, the counts before
    CSE): the plain block, as SymPy orders it.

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
    best = plain
    cands = [(list(defs), exprs)]
    grouping = _Groups("u")
    gexprs = [grouping(e) for e in exprs]
    if grouping.defs:
        cands.append((grouping.defs + list(defs), [e for _, e in grouping.defs] + gexprs))
    for d, es in list(cands):
        hs = [horner(e) for e in es]
        if any(h != e for h, e in zip(hs, es)):  # else the same CSE again
            cands.append((d, hs))
    for d, es in cands[1:]:
        b = _build(outputs, names, prologue, prefix, cse, d, es)
        if b.ops.total < best.ops.total:
            best = b
    return schedule(best)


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
