"""The proof of the inline sin/cos table's error (kr6gen.codegen.trig).

`table_bound` is a sound bound, in units of u, on |computed - exact| of sin
and cos on the table path, over every entry and every |d| <= h/2.  Per entry
k the interval recurrences (kr6gen.verify.rounding.IntervalBound, the same
ones as the header bounds) bound the error of w = C p + S m (sin) and
C m - S p (cos), with S, C carrying their exact table errors and p, m their
rounding plus the Taylor truncation.  The final y = S + w has exact value v,
|v| <= 1, and |y - v| <= E; if |y| <= 1 its rounding is at most half an ulp
of [1/2, 1), u/2; if |y| > 1 then E < u implies |y| < 1 + u, which rounds to
1, between v and y: no worse than E.  So the error is at most E + u/2 in both
cases (checked: E < u).  The blocks proven here hold no sin or cos, so the
proof needs no table bound of its own: kr6gen.verify.bounds, which charges
`trig_ulps` to every sin and cos of a kernel, sits above it."""

from __future__ import annotations

import math
from functools import lru_cache

from ..codegen.ir import Block
from ..codegen.trig import TrigTable, poly_nodes, table_for
from ..codegen.variants import FloatVariant
from .rounding import IntervalBound


def poly_block(tab: TrigTable) -> Block:
    """p and m of the table path, as printed (kr6gen.codegen.trig.poly_nodes)."""
    p, m = poly_nodes(tab)
    return Block(temps=(("z", ("mul", ("var", "d"), ("var", "d"))),), outputs=(("p", p), ("m", m)))


def combine_block() -> Block:
    ws = ("add", ("mul", ("var", "C"), ("var", "p")), ("mul", ("var", "S"), ("var", "m")))
    wc = ("sub", ("mul", ("var", "C"), ("var", "m")), ("mul", ("var", "S"), ("var", "p")))
    return Block(temps=(), outputs=(("ws", ws), ("wc", wc)))


def table_bound(tab: TrigTable) -> float:
    """The table path's proven error bound in units of u (see the module's text)."""
    u, hd = tab.v.u, tab.h / 2
    ts, tc = tab.truncation
    poly = poly_block(tab)
    pieces = 8
    ep = em = 0.0
    P = M = 0.0
    for j in range(pieces):
        lo, hi = -hd + 2 * hd * j / pieces, -hd + 2 * hd * (j + 1) / pieces
        r = IntervalBound(tab.v, {"d": (lo, hi)}).block(poly)
        P = max(P, abs(r["p"][0]), abs(r["p"][1]))
        M = max(M, abs(r["m"][0]), abs(r["m"][1]))
        ep, em = max(ep, r["p"][2]), max(em, r["m"][2])
    comb = combine_block()
    worst = 0.0
    for S, C, es, ec in tab.entries:
        env = {"S": (S, S), "C": (C, C), "p": (-P, P), "m": (-M, M)}
        ib = IntervalBound(tab.v, env)
        ib.env["S"], ib.env["C"] = (S, S, es), (C, C, ec)
        ib.env["p"], ib.env["m"] = (-P, P, ep + ts), (-M, M, em + tc)
        r = ib.block(comb)
        E = max(es + r["ws"][2], ec + r["wc"][2])
        if E >= u:
            raise AssertionError(f"table sin/cos: pre-rounding error {E / u:.3f} u >= u")
        worst = max(worst, E + u / 2)
    return worst / u


@lru_cache(maxsize=None)
def trig_ulps(v: FloatVariant) -> float:
    """The proven bound of the table path, times 1.01 for the double-precision
    evaluation of the bound itself (as the callers of kr6gen.verify.bounds do),
    rounded up to 1/1024 u."""
    return math.ceil(table_bound(table_for(v)) * 1.01 * 1024) / 1024
