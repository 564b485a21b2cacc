"""Floating-point variants of the generated C: the DSP target (f64) and float32.

A variant is a printer plus its types: how a constant is spelled, which libm
names are called, the unit roundoff that the error bounds use, and the C
standard the output must compile under.
"""

from __future__ import annotations

import math

from dataclasses import dataclass

import numpy as np

from .ir import Node

_PREC = {"add": 1, "sub": 1, "mul": 2, "div": 2, "neg": 3}


@dataclass(frozen=True)
class FloatVariant:
    name: str  # directory under generated/
    ctype: str  # C type of reals
    suffix: str  # libm suffix: "" (sin) or "f" (sinf)
    digits: int  # significant digits that round-trip the type
    lit_suffix: str  # "" or "F"
    std: str  # the C standard it compiles under
    u: float  # unit roundoff
    libm_ulps: float  # accuracy assumed of sin, cos, atan2 (sqrt is correctly rounded)
    np_dtype: type
    title: str
    pos_res: float  # position resolution [m]: IK boundary band, base-axis test, Newton tol floor
    # absolute error charged per rounded operation on top of u |result| (kr6gen.verify.bounds):
    # a product or quotient below the type's smallest normal (gravity of 5e-324 m/s^2) is
    # rounded to a multiple of the smallest subnormal, 2^-1074 (f64) or 2^-149 (f32), so
    # with an absolute error up to half of it, which no relative bound covers. f32:
    # 2^-150. f64: 2^-1071, 16 times the half: the bounds are computed in double, and in
    # the subnormal range each of their own (at most 15) operations per node rounds by
    # up to 2^-1075 too, absolutely; this covers those as well.
    eta: float = 0.0

    @property
    def max_value(self) -> float:
        """The largest finite value of the type (DBL_MAX, FLT_MAX)."""
        return float(np.finfo(self.np_dtype).max)

    # -- constants -------------------------------------------------------------
    def round(self, v: float) -> float:
        return float(self.np_dtype(v))

    def literal(self, v: float) -> str:
        v = self.round(v)
        if v == 0.0:
            return "0.0" + self.lit_suffix
        text = format(v, f".{self.digits}g")  # 17 (f64) or 9 (f32) digits round-trip
        if "e" not in text and "." not in text and "inf" not in text:
            text += ".0"
        return text + self.lit_suffix

    def fn(self, name: str) -> str:
        return name + self.suffix

    # -- expressions -----------------------------------------------------------
    def expr(self, n: Node) -> str:
        return self._p(n)[0]

    def _p(self, n: Node) -> tuple[str, int]:
        kind = n[0]
        if kind == "var":
            return n[1], 9
        if kind == "const":
            text = self.literal(n[1])
            return (text, 9) if not text.startswith("-") else (text, 3)
        if kind == "call" and n[1] == "sign":  # sign(0) = 0; of a variable (qd[i]) or temporary
            a = self._p(n[2])[0]
            one, zero = self.literal(1.0), self.literal(0.0)
            return f"({a} > {zero} ? {one} : ({a} < {zero} ? -{one} : {zero}))", 9
        if kind == "call":
            args = ", ".join(self._p(a)[0] for a in n[2:])
            return f"{self.fn(n[1])}({args})", 9
        if kind == "neg":
            a, pa = self._p(n[1])
            if pa < 2 or a.startswith("-"):  # -(a + b); -(-3.0), not --3.0
                return f"-({a})", 3
            # -a*b is C's (-a)*b, the same value; as a product it keeps the
            # parentheses a product needs on the right of * or /
            return "-" + a, min(pa, 3)
        p = _PREC[kind]
        a, pa = self._p(n[1])
        b, pb = self._p(n[2])
        if pa < p:
            a = f"({a})"
        if pb <= p:  # left-associative: a - (b + c) keeps its parentheses
            b = f"({b})"
        op = {"add": " + ", "sub": " - ", "mul": "*", "div": "/"}[kind]
        return a + op + b, p


F64 = FloatVariant(name="f64", ctype="double", suffix="", digits=17, lit_suffix="",
                   std="c89", u=2.0 ** -53, libm_ulps=1.0, np_dtype=np.float64,
                   title="DSP target, IEEE double, C89", pos_res=1e-9,
                   eta=2.0 ** -1071)
F32 = FloatVariant(name="f32", ctype="float", suffix="f", digits=9, lit_suffix="F",
                   std="c99", u=2.0 ** -24, libm_ulps=1.0, np_dtype=np.float32,
                   title="single precision, C99", pos_res=1e-6,
                   eta=2.0 ** -150)

VARIANTS = {"f64": F64, "f32": F32}


def position_resolution(v: FloatVariant, geo) -> float:
    """The closed-form IK's position resolution [m] (its base-axis and shoulder-axis
    tests, its reach band): the variant's pos_res, and at least 4 units in the last
    place of the arm's size |L1| + |L2| + L3 + L4, the rounding of a target in the
    variant's type (a float32 target 80 m out is only resolved to about 8e-6 m).
    The KR 6's is the variant's own in both. (The chain the IK accepts translates
    by L1..L4 only, so this size is kernels.arm_size, which Newton's tol uses.)"""
    if geo is None:
        return v.pos_res
    size = abs(geo.L1) + abs(geo.L2) + abs(geo.L3) + abs(geo.L4)
    ulp = 2.0 * v.u * 2.0 ** math.floor(math.log2(size)) if size > 0 else 0.0
    return max(v.pos_res, 4.0 * ulp)


def reach_band(v: FloatVariant, geo) -> dict[str, float | None]:
    """The closed-form IK's reach tests (templates/ik.c.j2), as squared distances r^2
    from the A2 axis [m^2]: with res = position_resolution, the annulus
    |L3 - L4| <= r <= L3 + L4 is widened and narrowed by res at both rims,

        MAX      = (L3 + L4 + res)^2    r^2 above: E_UNREACHABLE (beyond full reach)
        OUTER    = (L3 + L4 - res)^2    r^2 at or above: BOUNDARY (the stretched arm)
        INNER    = (|L3 - L4| + res)^2  r^2 at or below: BOUNDARY (the folded arm)
        MIN      = (|L3 - L4| - res)^2  r^2 below: E_UNREACHABLE (inside the hole), None
                                        when the hole is no wider than res (L3 = L4:
                                        no hole; r <= res is E_SHOULDER_AXIS)

    so that a target within res of a rim, and only such a target, is on the
    boundary, at both rims alike (a fixed band in cos t2 is res at the stretched
    rim and (L3 + L4) / |L3 - L4| times res at the folded one). Exact values of
    the doubles L3, L4 and res, each rounded once to a double."""
    from fractions import Fraction

    res = Fraction(position_resolution(v, geo))
    L3, L4 = Fraction(geo.L3), Fraction(geo.L4)
    out_r, in_r = L3 + L4, abs(L3 - L4)
    return {"MAX": float((out_r + res) ** 2), "OUTER": float((out_r - res) ** 2),
            "INNER": float((in_r + res) ** 2),
            "MIN": float((in_r - res) ** 2) if in_r > res else None}
