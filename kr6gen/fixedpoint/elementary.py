"""Fixed-point elementary functions, generated with their proven error bounds.

sincos(a): a is an angle in radians with FA fraction bits (the joint-angle
format); sin and cos come out in Q1.30.  The function is correct for every
int32 input (not only the declared domain):

 1. k = round(x 2/pi), computed as round(a C 2^-(FA+31)) with C = round(2/pi 2^31)
    (exact int64 product, one rounding): |x 2/pi - k| <= 1/2 + |x| |C 2^-31 - 2/pi|.
 2. r = x - k pi/2 in int64 at R fraction bits: a 2^(R-FA) - k P, P = round(pi/2 2^R);
    exact except for P: |r - (x - k pi/2)| <= |k| |P 2^-R - pi/2|.
 3. r31 = r rounded to Q0.31 (|r| < 0.7855 < 1): error <= 2^-32.
 4. sin r and cos r by their Taylor polynomials (degree 11 and 12) in Horner form,
    evaluated by the same lowering as the kernels (kr6gen.fixedpoint.analysis),
    whose running error bound holds over |r| <= R_MAX; the Taylor remainders are
    bounded by |r|^13/13! and |r|^14/14! (all derivatives of sin, cos are <= 1);
    the coefficients are doubles, whose distance to 1/n! is added.
 5. the quadrant k mod 4 swaps and negates (exact).

Bound: e_red (steps 2-3, propagated with |d sin/dr| <= 1) + Taylor remainder +
coefficient rounding + the Horner evaluation's running bound.  The constants
pi/2 and 2/pi are taken from mpmath at 60 digits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import mpmath
import numpy as np

from . import interval as iv
from .analysis import Lowering, Val, lit
from ..codegen.ir import Block

TRIG_F = 30  # sin, cos in Q1.30


def _horner(coefs: list[float], z: tuple) -> tuple:
    """c0 + z (c1 + z (c2 + ...)) as an op tree."""
    node = ("mul", z, ("const", coefs[-1]))
    for c in reversed(coefs[1:-1]):
        node = ("mul", z, ("add", ("const", c), node))
    return ("add", ("const", coefs[0]), node)


@dataclass
class SinCos:
    fa: int  # fraction bits of the angle
    name: str  # C function name
    lines: list[str]  # polynomial statements (r31 -> sr, cr)
    consts: dict[str, str]  # C literals for the template
    bound: float  # |computed - exact| for sin and for cos, every int32 input
    parts: dict[str, float]
    counts: object

    @property
    def doc(self) -> str:
        return (f"sin and cos of a Q{31 - self.fa}.{self.fa} angle [rad], in Q1.30, "
                f"|error| <= {self.bound:.3e} for every int32 input")


def make_sincos(fa: int, name: str, nbox: int = 512) -> SinCos:
    mpmath.mp.dps = 60
    xmax = 2.0 ** (31 - fa)
    C = int(mpmath.nint(2 / mpmath.pi * 2 ** 31))
    dC = abs(mpmath.mpf(C) / 2 ** 31 - 2 / mpmath.pi)
    kmax = int(math.ceil(xmax * 2 / math.pi + 0.5 + 1e-9))
    # R: a 2^(R - FA) < 2^62 and kmax P < 2^62
    R = min(fa + 31, 62 - math.ceil(math.log2(kmax * math.pi / 2 + 1)))
    P = int(mpmath.nint(mpmath.pi / 2 * 2 ** R))
    assert 2 ** 31 * 2 ** (R - fa) <= 2 ** 62 and kmax * P < 2 ** 62 and C < 2 ** 31
    dP = abs(mpmath.mpf(P) / 2 ** R - mpmath.pi / 2)
    e_red = float(kmax * dP) + 2.0 ** -32
    rmax = float(mpmath.pi / 4 + mpmath.pi / 2 * xmax * dC) + e_red
    rmax = float(iv.up(rmax))
    assert rmax < 0.7855

    s_coef = [float(Fraction((-1) ** n, math.factorial(2 * n + 1))) for n in range(1, 6)]
    c_coef = [float(Fraction((-1) ** n, math.factorial(2 * n))) for n in range(2, 7)]
    z = ("var", "z")
    block = Block(
        temps=(("z", ("mul", ("var", "r"), ("var", "r"))),
               ("rz", ("mul", ("var", "r"), z)),
               ("zz", ("mul", z, z))),
        outputs=(("sr", ("add", ("var", "r"), ("mul", ("var", "rz"), _horner(s_coef, z)))),
                 ("cr", ("add", ("sub", ("const", 1.0), ("mul", ("const", 0.5), z)),
                         ("mul", ("var", "zz"), _horner(c_coef, z))))))
    edges = np.linspace(-rmax, rmax, nbox + 1)
    lo, hi = iv.widen(edges[:-1], edges[1:])
    r = Val("r31", 31, lo, hi, np.zeros(nbox), kind="in")
    low = Lowering("sincos", {"r": r}, 0.0, TRIG_F, "", nbox)
    low.rsh = "kr6x_rsh_"
    outs = low.block(block, {"sr": TRIG_F, "cr": TRIG_F})
    horner = max(float(outs["sr"].err.max()), float(outs["cr"].err.max()))
    taylor_s = rmax ** 13 / math.factorial(13)
    taylor_c = rmax ** 14 / math.factorial(14)
    coef = sum(abs(Fraction(c) - Fraction((-1) ** n, math.factorial(2 * n + 1))) *
               Fraction(rmax) ** (2 * n + 1) for n, c in zip(range(1, 6), s_coef))
    coef_c = sum(abs(Fraction(c) - Fraction((-1) ** n, math.factorial(2 * n))) *
                 Fraction(rmax) ** (2 * n) for n, c in zip(range(2, 7), c_coef))
    approx = max(taylor_s + float(coef), taylor_c + float(coef_c))
    bound = float(iv.up(e_red + approx + horner))
    lines = []
    for st in low.stmts:
        lines.append((f"const int32_t {st.target} = " if st.decl else f"{st.target} = ")
                     + st.expr + ";")
    consts = {"C": str(C), "KSHIFT": str(fa + 31), "AMUL": f"INT64_C({2 ** (R - fa)})",
              "P": f"INT64_C({P})", "RSHIFT": str(R - 31), "FA": str(fa),
              "R": str(R)}
    parts = {"reduction": e_red, "taylor_and_coefficients": approx, "horner": horner,
             "rmax": rmax}
    return SinCos(fa, name, lines, consts, bound, parts, low.counts)


def sincos_reference(a: np.ndarray, fa: int) -> tuple[np.ndarray, np.ndarray]:
    """sin, cos of the exact angles a 2^-fa in double (error <= 1.2e-16 + |x| 2^-53)."""
    x = np.asarray(a, np.float64) * 2.0 ** -fa  # exact: |a| < 2^31 < 2^53
    return np.sin(x), np.cos(x)


__all__ = ["SinCos", "make_sincos", "sincos_reference", "TRIG_F", "lit"]


# -- atan2 ---------------------------------------------------------------------------

ATAN_F = 29  # atan2 result in Q2.29 [rad], in [-pi, pi]
ATAN_N = 10  # Taylor terms after u: degree 2 ATAN_N + 1


@dataclass
class Atan2:
    name: str
    lines: list[str]  # polynomial statements (u31 -> a31)
    consts: dict[str, str]
    bound: float  # |computed - atan2(y, x)| for every int32 pair but (0, 0)
    parts: dict[str, float]
    counts: object


def make_atan2(name: str, nbox: int = 512) -> Atan2:
    """atan2(y, x) of two int32 of one scale, in Q2.29, proven for every input pair.

    1. ax = |x|, ay = |y| (int64), hi = max, lo = min; (0, 0) gives 0.
    2. lo <= hi T 2^-31 (T = round(tan(pi/8) 2^31)): u = lo / hi, base = 0;
       else u = (lo - hi) / (lo + hi), base = pi/4 (atan(t) = pi/4 + atan((t-1)/(t+1))).
       Both quotients are exact rationals rounded once to Q0.31 by an exact int64
       division (|u| <= U = T 2^-31 + 2^-31 < 0.4143): error <= 2^-32.
    3. atan(u) by its Taylor polynomial u - u^3/3 + ... of degree 2N+1 in Horner
       form (the lowering's running error bound over |u| <= U); the series is
       alternating with decreasing terms, so the remainder is <= U^(2N+3)/(2N+3).
    4. the octant (swap: pi/2 - a; x < 0: pi - a; y < 0: -a) in int64 at 2^-61,
       constants rounded to 2^-61 (<= 2^-62 each, three at most), one final
       rounding to Q2.29 (2^-30).
    """
    mpmath.mp.dps = 60
    T = int(mpmath.nint(mpmath.tan(mpmath.pi / 8) * 2 ** 31))
    U = float(iv.up(T / 2 ** 31 + 2.0 ** -31 + 2.0 ** -32))
    assert U < 0.4143
    coef = [float(Fraction((-1) ** n, 2 * n + 1)) for n in range(1, ATAN_N + 1)]
    z = ("var", "z")
    poly = ("mul", z, ("const", coef[-1]))
    for c in reversed(coef[:-1]):
        poly = ("mul", z, ("add", ("const", c), poly))
    block = Block(temps=(("z", ("mul", ("var", "u"), ("var", "u"))),),
                  outputs=(("a31", ("add", ("var", "u"), ("mul", ("var", "u"), poly))),))
    edges = np.linspace(-U, U, nbox + 1)
    lo, hi = iv.widen(edges[:-1], edges[1:])
    u = Val("u31", 31, lo, hi, np.zeros(nbox) + 2.0 ** -32, kind="in")
    low = Lowering("atan2", {"u": u}, 0.0, TRIG_F, "", nbox)
    outs = low.block(block, {"a31": 31})
    # the running bound includes the propagated 2^-32 of u (|d atan/du| <= 1 is what the
    # lowering charges, through |d poly/du| <= 1 + ... : it charges the polynomial's own
    # magnitudes, a sound over-estimate of the derivative)
    horner = float(outs["a31"].err.max())
    taylor = U ** (2 * ATAN_N + 3) / (2 * ATAN_N + 3)
    coefs = float(sum(abs(Fraction(c) - Fraction((-1) ** n, 2 * n + 1)) *
                      Fraction(U) ** (2 * n + 1) for n, c in zip(range(1, ATAN_N + 1), coef)))
    P61 = {k: int(mpmath.nint(v * 2 ** 61)) for k, v in
           (("PI", mpmath.pi), ("PI2", mpmath.pi / 2), ("PI4", mpmath.pi / 4))}
    assert max(P61.values()) < 2 ** 63
    e_const = 3 * 2.0 ** -62
    bound = float(iv.up(horner + taylor + coefs + e_const + 2.0 ** -30))
    lines = [(f"const int32_t {st.target} = " if st.decl else f"{st.target} = ") + st.expr + ";"
             for st in low.stmts]
    consts = {"T": str(T), **{k: f"INT64_C({v})" for k, v in P61.items()}}
    parts = {"quotient_and_horner": horner, "taylor": taylor, "coefficients": coefs,
             "constants_and_final_rounding": e_const + 2.0 ** -30, "U": U}
    return Atan2(name, lines, consts, bound, parts, low.counts)
