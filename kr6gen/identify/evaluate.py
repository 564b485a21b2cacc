"""Numeric and exact evaluation of named intermediates and the expressions
that read them.

A derivation here is a list of definitions (symbol, expression), each reading
inputs and earlier definitions (kr6gen.derive.binder.Binder), and output
expressions.  `compile_exprs` turns them into one Python function, once:

* mode "numpy": every input is a float64 array of samples (or a float), every
  definition one vectorised statement; the identification evaluates its
  regressor at thousands of samples in one call;
* mode "exact": inputs are fractions.Fraction, every rational constant of the
  derivation is kept exactly, so the result is the exact value of the
  expressions at the (rational) inputs.  base.py decides the regrouping of
  the parameters with it.

Only what the outputs read is evaluated.  The expressions are polynomials and
quotients in their symbols (the regressor reads s_j = sin q_j and c_j = cos
q_j as inputs, never sin itself), with rational or float constants.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import sympy as sp


def _needed(defs, outputs) -> list:
    deps = {s: e for s, e in defs}
    need, todo = set(), [x for e in outputs for x in sp.sympify(e).free_symbols]
    while todo:
        x = todo.pop()
        if x in deps and x not in need:
            need.add(x)
            todo.extend(deps[x].free_symbols)
    return [(s, e) for s, e in defs if s in need]


class _Printer:
    def __init__(self, names: dict, exact: bool):
        self.names, self.exact = names, exact
        self.consts: list = []
        self._const_index: dict = {}

    def const(self, r: sp.Rational) -> str:
        key = (int(r.p), int(r.q))
        if key not in self._const_index:
            self._const_index[key] = len(self.consts)
            f = Fraction(*key)
            self.consts.append(f if self.exact else float(f))  # float(Fraction) rounds once
        return f"K[{self._const_index[key]}]"

    def __call__(self, e) -> str:
        if e.is_Symbol:
            try:
                return self.names[e]
            except KeyError:
                raise ValueError(f"symbol {e} is neither an input nor a definition") from None
        if e.is_Integer:
            return f"({int(e)})"
        if e.is_Rational:
            return self.const(e)
        if e.is_Float:
            if self.exact:
                return self.const(sp.Rational(float(e)))
            return repr(float(e))
        if e.is_Add:
            return "(" + " + ".join(self(a) for a in e.args) + ")"
        if e.is_Mul:
            return "(" + "*".join(self(a) for a in e.args) + ")"
        if e.is_Pow and e.exp.is_Integer:
            k = int(e.exp)
            if k > 0:
                return f"({self(e.base)}**{k})"
            return f"(1/({self(e.base)}**{-k}))"
        raise ValueError(f"cannot evaluate {e} ({e.func}): only sums, products and "
                         "integer powers of inputs and definitions")


class Compiled:
    """f(*inputs) -> list of the output values, in the order given."""

    def __init__(self, inputs, defs, outputs, mode: str = "numpy"):
        if mode not in ("numpy", "exact"):
            raise ValueError(f"mode {mode!r}: 'numpy' or 'exact'")
        self.mode = mode
        self.inputs = tuple(inputs)
        outputs = [sp.sympify(e) for e in outputs]
        defs = _needed(defs, outputs)
        names = {s: f"i{k}" for k, s in enumerate(self.inputs)}
        pr = _Printer(names, exact=(mode == "exact"))
        lines = ["def f(I, K):"]
        lines += [f"    i{k} = I[{k}]" for k in range(len(self.inputs))]
        for k, (s, e) in enumerate(defs):
            code = pr(e)
            names[s] = f"d{k}"
            lines.append(f"    d{k} = {code}")
        lines.append("    return [" + ", ".join(pr(e) for e in outputs) + "]")
        self.source = "\n".join(lines)
        self.n_defs = len(defs)
        env: dict = {}
        exec(compile(self.source, "<kr6gen.identify.evaluate>", "exec"), env)
        self._f = env["f"]
        self._K = pr.consts

    def __call__(self, *values):
        if len(values) != len(self.inputs):
            raise ValueError(f"expected {len(self.inputs)} inputs, got {len(values)}")
        return self._f(values, self._K)

    def array(self, *values) -> np.ndarray:
        """The outputs as an array (samples, outputs), constants broadcast
        (numpy mode)."""
        out = self(*values)
        shape = np.broadcast(*[np.asarray(v, float) for v in values]).shape if values else ()
        return np.stack([np.broadcast_to(np.asarray(o, float), shape) for o in out], axis=-1)
