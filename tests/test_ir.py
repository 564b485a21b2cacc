"""kr6gen.codegen.ir.build_block: named intermediates (defs), the factoring
of shared coefficients, the Horner form and the re-association for short
dependency chains, on small expressions whose best block is known."""

from __future__ import annotations

import random

import sympy as sp

from fractions import Fraction

from kr6gen.codegen.ir import Block, _Groups, build_block, count, horner, schedule


def _eval(block, env, num=float):
    """Evaluate a Block's op trees, inputs and constants converted by num:
    float (Python floats, the C's double arithmetic) or Fraction (exact)."""
    env = {k: num(x) for k, x in env.items()}

    def ev(n):
        kind = n[0]
        if kind == "var":
            return env[n[1]]
        if kind == "const":
            return num(n[1])
        if kind == "neg":
            return -ev(n[1])
        x, y = ev(n[1]), ev(n[2])
        return {"add": x + y, "sub": x - y, "mul": x * y, "div": x / y}[kind]

    for name, node in block.temps:
        env[name] = ev(node)
    return {t: ev(n) for t, n in block.outputs}


a, b, c, d = sp.symbols("a b c d", real=True)
NAMES = {a: "a", b: "b", c: "c", d: "d"}


def test_shared_coefficients_are_factored_once():
    """k (a b - c d) + 1 and k/2 (a b - c d) + 3: one u = a b - c d, read twice."""
    k = sp.Rational(31, 8)
    e1, e2 = k * a * b - k * c * d + 1, k / 2 * a * b - k / 2 * c * d + 3
    g = _Groups("u")
    r1, r2 = g(e1), g(e2)
    assert len(g.defs) == 1
    u, body = g.defs[0]
    assert sp.expand(body - (a * b - c * d)) == 0 or sp.expand(body + (a * b - c * d)) == 0
    assert sp.expand(r1.xreplace({u: body}) - e1) == 0
    assert sp.expand(r2.xreplace({u: body}) - e2) == 0
    blk = build_block([("o[0]", e1), ("o[1]", e2)], NAMES)
    plain = build_block([("o[0]", e1), ("o[1]", e2)], NAMES, group=False)
    assert blk.ops.total < plain.ops.total
    assert any(name.startswith("u") for name, _ in blk.temps)
    # |a..d| <= 2: every partial result is below 2 * 31/8 * 4 + 3 = 34, and each
    # output takes at most 5 roundings (products a b, c d, the difference, k u, + const)
    tol = 5 * 2.0**-53 * 34
    rng = random.Random(3)
    for _ in range(20):
        env = {s: rng.uniform(-2, 2) for s in "abcd"}
        got = _eval(blk, env)
        exact = {sym: sp.Rational(env[str(sym)]) for sym in (a, b, c, d)}
        for t, e in (("o[0]", e1), ("o[1]", e2)):
            assert abs(got[t] - float(e.xreplace(exact))) <= tol


def test_grouping_is_kept_only_when_it_saves_operations():
    """a b + c d has no shared coefficient; 3 a + 3 b + 5 c: 3 (a + b) + 5 c is kept."""
    e = a * b + c * d
    assert build_block([("o[0]", e)], NAMES) == build_block([("o[0]", e)], NAMES, group=False)
    f = 3 * a + 3 * b + 5 * c
    blk = build_block([("o[0]", f)], NAMES)
    assert blk.ops.mul == 2 and blk.ops.add == 2


def test_defs_come_after_what_they_read_and_unused_ones_are_dropped():
    x, y, z = sp.symbols("X Y Z", real=True)
    defs = [(y, x * 2 + a), (x, a * b + c), (z, d * d)]  # y reads x; nothing reads z
    blk = build_block([("o[0]", y * c + x)], NAMES, defs=defs)
    names = [n for n, _ in blk.temps]
    assert "Z" not in names
    assert names.index("X") < names.index("Y")
    env = {"a": 0.5, "b": -1.25, "c": 3.0, "d": 7.0}
    X = 0.5 * -1.25 + 3.0
    assert _eval(blk, env)["o[0]"] == (X * 2 + 0.5) * 3.0 + X


def _exact(block, env):
    return _eval(block, env, Fraction)


def _depth(n, ready):
    """Longest chain of operations behind a node (inputs at 0)."""
    if n[0] == "var":
        return ready.get(n[1], 0)
    if n[0] == "const":
        return 0
    if n[0] == "neg":
        return _depth(n[1], ready)
    return 1 + max(_depth(x, ready) for x in n[1:])


def test_horner_is_exact_and_saves_multiplications():
    """a b c + a b d + a c + 2 d: a (b (c + d) + c) + 2 d, 4 mul 3 add -> 3 mul 3 add."""
    e = a * b * c + a * b * d + a * c + 2 * d
    h = horner(e)
    assert sp.expand(h - e) == 0
    assert sp.count_ops(h) < sp.count_ops(e)
    blk = build_block([("o[0]", e)], NAMES)
    assert blk.ops.mul == 3 and blk.ops.add == 3
    env = {"a": 0.75, "b": -1.5, "c": 2.25, "d": 0.5}  # every partial result exact
    assert _eval(blk, env)["o[0]"] == 0.75 * -1.5 * 2.25 + 0.75 * -1.5 * 0.5 + 0.75 * 2.25 + 1.0


def test_horner_is_dropped_where_it_costs_a_shared_product():
    """o0 = a b + a c, o1 = a b d: factoring o0 as a (b + c) loses the a b that
    o1 shares (3 mul 1 add either way): build_block keeps the cheaper, never more."""
    outs = [("o[0]", a * b + a * c), ("o[1]", a * b * d)]
    assert build_block(outs, NAMES).ops.total <= build_block(outs, NAMES, group=False).ops.total


def test_schedule_shortens_the_chain_keeps_the_ops_and_the_exact_value():
    """L = a b c d a (a chain of 4 multiplications) read first in ((L + a) - b) + c:
    the scheduled block multiplies as a tree and adds the early terms first."""
    v = lambda x: ("var", x)  # noqa: E731
    L = ("mul", ("mul", ("mul", ("mul", v("a"), v("b")), v("c")), v("d")), v("a"))
    o0 = ("add", ("sub", ("add", v("L"), v("a")), v("b")), v("c"))
    o1 = ("neg", ("add", ("mul", ("const", 3.0), v("a")), v("L")))  # -(3 a + L)
    o2 = ("sub", ("sub", ("neg", v("L")), v("b")), ("mul", v("c"), ("const", 0.5)))
    blk = Block(temps=(("L", L),), outputs=(("o[0]", o0), ("o[1]", o1), ("o[2]", o2)))
    s = schedule(blk)
    before = {t: _depth(n, {"L": _depth(L, {})}) for t, n in blk.outputs}
    ready = {"L": _depth(s.temps[0][1], {})}
    after = {t: _depth(n, ready) for t, n in s.outputs}
    assert _depth(L, {}) == 4 and ready["L"] == 3
    assert before["o[0]"] == 7 and after["o[0]"] == 4
    assert all(after[t] <= before[t] for t in before)
    for (t, n), (_, m) in zip(blk.outputs, s.outputs):
        ops, ops2 = count(n), count(m)
        assert (ops.mul, ops.add) == (ops2.mul, ops2.add), t
    # the all-negative sums carry their sign in a constant or one negation, not two
    assert count(s.outputs[1][1]).neg == 0
    assert count(s.outputs[2][1]).neg <= 1
    rng = random.Random(5)
    for _ in range(20):
        env = {x: rng.uniform(-2, 2) for x in "abcd"}
        assert _exact(s, env) == _exact(blk, env)


def test_nested_negations_and_their_printing():
    """--a is a; x * -(a b) prints with the parentheses C needs for that
    association; -(-3) is not the decrement --3."""
    from kr6gen.codegen.variants import F64

    v = lambda x: ("var", x)  # noqa: E731
    blk = Block(temps=(), outputs=(("o[0]", ("neg", ("neg", v("a")))),
                                   ("o[1]", ("mul", v("b"), ("neg", ("neg", v("a"))))),
                                   ("o[2]", ("neg", ("add", ("neg", v("a")), v("b"))))))
    s = schedule(blk)
    for _ in range(5):
        env = {x: random.uniform(-2, 2) for x in "ab"}
        assert _exact(s, env) == _exact(blk, env)
    assert F64.expr(("mul", v("x"), ("neg", ("mul", v("a"), v("b"))))) == "x*(-a*b)"
    assert F64.expr(("mul", ("neg", ("mul", v("a"), v("b"))), v("x"))) == "-a*b*x"
    assert F64.expr(("neg", ("const", -3.0))) == "-(-3.0)"
    assert F64.expr(("sub", v("a"), ("neg", ("add", v("b"), v("x"))))) == "a - -(b + x)"
