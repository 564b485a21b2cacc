"""Named intermediates for recursive derivations.

A recursive algorithm (Newton-Euler, composite rigid bodies, the frame
chain) written with plain SymPy expressions nests them n deep: each joint's
quantities are expressions of the previous joint's, and the trees grow with
n.  The Binder gives every non-trivial intermediate a symbol of its own and
records its definition, so each expression stays the size of one step of the
recursion and the whole derivation is linear in n; build_block's CSE then
works across the definitions (its `defs`), and definitions no output reads
are dropped there.  Atoms (symbols, numbers) and negated atoms stay inline:
a zero or a sign costs nothing and keeps the sparsity visible to SymPy's
automatic simplification (0 * x = 0)."""

from __future__ import annotations

import sympy as sp


class Binder:
    def __init__(self, prefix: str = ""):
        self.prefix = prefix
        self.defs: list[tuple[sp.Symbol, sp.Expr]] = []
        self._by_expr: dict[sp.Expr, sp.Symbol] = {}

    def __call__(self, e, name: str):
        e = sp.sympify(e)
        if e.is_Atom or (e.is_Mul and len(e.args) == 2 and e.args[0] == -1
                         and e.args[1].is_Atom):
            return e
        if e in self._by_expr:  # the same intermediate twice: one symbol
            return self._by_expr[e]
        if -e in self._by_expr:
            return -self._by_expr[-e]
        sym = sp.Symbol(self.prefix + name, real=True)
        self.defs.append((sym, e))
        self._by_expr[e] = sym
        return sym

    def vec(self, v, name: str) -> list:
        return [self(x, f"{name}{'xyz'[i]}") for i, x in enumerate(v)]

    def mat(self, M: sp.Matrix, name: str, symmetric: bool = False) -> sp.Matrix:
        rows, cols = M.shape
        out = sp.zeros(rows, cols)
        for a in range(rows):
            for b in range(cols):
                if symmetric and b < a:
                    out[a, b] = out[b, a]
                else:
                    out[a, b] = self(M[a, b], f"{name}{a}{b}")
        return out

    def inline(self, exprs):
        """The expressions with every definition substituted (for references)."""
        env: dict = {}
        for s, e in self.defs:
            env[s] = e.xreplace(env)
        return [sp.sympify(x).xreplace(env) for x in exprs]
