"""Running error analysis of IR blocks: sound bounds on the rounding error of
the generated straight-line code, evaluated point by point.

For every node the evaluator carries the computed value v and a bound e on
|v - exact| (exact: real arithmetic on the same, exactly known, inputs).
With unit roundoff u, for an operation o on operands (a, ea), (b, eb):

    add/sub : e = ea + eb                        + u (|v| + ea + eb)
    mul     : e = |a| eb + |b| ea + ea eb        + u (|v| + ...)
    div     : e = (|a| eb + |b| ea) / (|b| (|b| - eb)) + u (|v| + ...)
    sqrt    : e = ea / (sqrt(a - ea) + sqrt(a))  + u |v|         (correctly rounded)
    sin/cos : e = ea                             + k u           (libm within k ulp, |v| <= 1)
    atan2   : e = (|x| ey + |y| ex) / (x^2 + y^2 - 2 (|x| ex + |y| ey)) + k u |v|
    const c : e = |c - fl(c)|

Each rounding is bounded by u times the magnitude of the operation's exact
result, which is at most |v| + (the propagated bound), so the bound is sound
and no first-order term is dropped.  The bound itself is computed in double
precision, a relative perturbation of order 1e-16 of a bound: the callers
multiply by 1.01 (stated where used).
"""

from __future__ import annotations

import numpy as np

from ..codegen.ir import Block, Node
from ..codegen.variants import FloatVariant


class Evaluator:
    def __init__(self, variant: FloatVariant, env: dict[str, np.ndarray], dtype=np.float64):
        self.v = variant
        self.u = variant.u
        self.k = variant.libm_ulps
        self.dtype = dtype
        self.env = {name: (np.asarray(val, dtype), np.zeros(np.shape(val))) for name, val in
                    env.items()}

    def node(self, n: Node):
        kind = n[0]
        u = self.u
        if kind == "var":
            return self.env[n[1]]
        if kind == "const":
            c = self.v.round(n[1])
            return np.asarray(c, self.dtype), np.asarray(abs(c - n[1]), float)
        if kind == "neg":
            a, ea = self.node(n[1])
            return -a, ea
        if kind == "call":
            args = [self.node(a) for a in n[2:]]
            f = n[1]
            (a, ea) = args[0]
            if f == "sin":
                v = np.sin(a)
                return v, ea + self.k * u
            if f == "cos":
                v = np.cos(a)
                return v, ea + self.k * u
            if f == "sqrt":
                v = np.sqrt(a)
                af = np.abs(a.astype(float))
                den = np.sqrt(np.maximum(af - ea, 0.0)) + np.sqrt(af)
                prop = np.minimum(np.sqrt(ea),
                                  np.where(den > 0, ea / np.where(den > 0, den, 1.0), np.inf))
                return v, prop + u * np.abs(v.astype(float))
            if f == "atan2":
                (x, ex) = args[1]
                v = np.arctan2(a, x)
                ax, ay = np.abs(x.astype(float)), np.abs(a.astype(float))
                den = ax * ax + ay * ay - 2 * (ax * ex + ay * ea)
                prop = np.where(den > 0, (ax * ea + ay * ex) / np.maximum(den, 1e-300), np.pi)
                return v, prop + self.k * u * np.abs(v.astype(float))
            raise ValueError(f"no error model for {f}")
        (a, ea), (b, eb) = self.node(n[1]), self.node(n[2])
        af, bf = np.abs(a.astype(float)), np.abs(b.astype(float))
        if kind == "add":
            v = a + b
            prop = ea + eb
        elif kind == "sub":
            v = a - b
            prop = ea + eb
        elif kind == "mul":
            v = a * b
            prop = af * eb + bf * ea + ea * eb
        elif kind == "div":
            v = a / b
            room = bf - eb
            prop = np.where(room > 0, (af * eb + bf * ea) / np.maximum(bf * room, 1e-300), np.inf)
        else:
            raise ValueError(kind)
        return v, prop + u * (np.abs(v.astype(float)) + prop)

    def block(self, b: Block) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Evaluate the block; returns {target: (value, bound)} for its outputs."""
        for name, n in b.temps:
            self.env[name] = self.node(n)
        return {t: self.node(n) for t, n in b.outputs}


def evaluate_block(b: Block, variant: FloatVariant, inputs: dict[str, np.ndarray], dtype=None):
    ev = Evaluator(variant, inputs, dtype or variant.np_dtype)
    return ev.block(b)
