"""kr6gen.codegen.ir.build_block: named intermediates (defs) and the factoring
of shared coefficients, on small expressions whose best block is known."""

from __future__ import annotations

import random

import sympy as sp

from kr6gen.codegen.ir import _Groups, build_block


def _eval(block, env):
    """Evaluate a Block's op trees in Python floats."""
    env = dict(env)

    def ev(n):
        kind = n[0]
        if kind == "var":
            return env[n[1]]
        if kind == "const":
            return n[1]
        if kind == "neg":
            return -ev(n[1])
        a, b = ev(n[1]), ev(n[2])
        return {"add": a + b, "sub": a - b, "mul": a * b, "div": a / b}[kind]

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
