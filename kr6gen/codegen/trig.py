"""sin and cos of the CSE'd blocks: a table of sin and cos at multiples of h
plus short Taylor polynomials, written inline in each kernel.

For |x| < R (R = 8 rad covers every joint range we know, +-350 deg is 6.1 rad),
in IEEE arithmetic rounding to nearest, each operation rounded to the type
(FLT_EVAL_METHOD 0; the generated source refuses to compile otherwise, and under
-ffast-math, whose reassociation would fold the rounding step below away):

    k h = round(x / h) h      (x + 1.5 2^p h) - 1.5 2^p h, p the significand bits - 1:
                              the sum's unit in the last place is h (a power of 2),
                              so it rounds x to the nearest multiple of h (ties to
                              even k); no libm call, no multiplication
    d = x - k h               exact: Sterbenz's lemma for k != 0
    index k = (long)(k h / h) exact (k h / h is an integer below 2^p)
    sin x = S_k + (C_k sin d + S_k (cos d - 1))
    cos x = C_k + (C_k (cos d - 1) - S_k sin d)

with S_k, C_k the correctly rounded sin(k h), cos(k h) of the table and
|d| <= h/2. Beyond R (and for NaN and infinities) the kernel calls libm, whose
accuracy the bounds then assume (FloatVariant.libm_ulps).

Why: libm's sin and cos were most of every kernel's time (glibc's sincos is
about 120 instructions a call and a call the compiler cannot see through);
the inline table form is a few multiplications, lets the out-of-order core
overlap the angles, and gives the same bits on every platform that evaluates
IEEE arithmetic as written, whatever its libm. (One difference from libm:
sin(-0.0) is +0.0.)

The error of the table path is proven (kr6gen.verify.trig_table), not assumed:
the table's actual rounding errors (computed exactly with mpmath, `entries`
here), the Taylor truncation, and every rounding of the polynomial and of the
combination (the interval recurrences over d in [-h/2, h/2]); the header
bounds charge it for every sin and cos of a block.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property, lru_cache

import mpmath

from .ir import Node
from .variants import FloatVariant

RANGE = 8.0  # |x| < RANGE takes the table; a power of 2

# table step h = 2^-bits: f64 1/64 (1025 entries, 16400 bytes), f32 1/8 (129, 1032).
# f64 at 1/64 instead of 1/16: the polynomials drop a term each (sin d^7 to d^5,
# cos - 1 d^8 to d^6), 4 operations fewer per sin and cos pair, for 12 KB more
# table (the KR 6's inverse dynamics 24.5 -> 23.0 ns, D 15.6 -> 14.1 ns, x86-64 -O2)
TABLE_BITS = {"f64": 6, "f32": 3}


def _taylor_terms(half_step: float, u: float, odd: bool) -> int:
    """Fewest Taylor terms beyond the leading one (sin: d; cos - 1: none) whose
    remainder, bounded by the first omitted term (the series alternate and
    their terms decrease for |d| <= 1), is below u/64 at |d| <= half_step."""
    n = 0
    while True:
        deg = (2 * n + 3) if odd else (2 * n + 2)
        if half_step ** deg / math.factorial(deg) <= u / 64:
            return n
        n += 1


@dataclass(frozen=True)
class TrigTable:
    v: FloatVariant
    bits: int

    @property
    def h(self) -> float:
        return 2.0 ** -self.bits

    @property
    def n(self) -> int:
        """Entries k = -n .. n."""
        return int(RANGE / self.h)

    @property
    def size(self) -> int:
        return 2 * self.n + 1

    @property
    def nbytes(self) -> int:
        return self.size * 2 * (8 if self.v.ctype == "double" else 4)

    @property
    def shift(self) -> float:
        """1.5 2^p h: adding and subtracting it rounds to a multiple of h."""
        p = 52 if self.v.ctype == "double" else 23
        return 1.5 * 2.0 ** p * self.h

    @property
    def sin_coeffs(self) -> list[Fraction]:
        """Exact Taylor coefficients of (sin d - d) / d^3 in z = d^2: -1/6, 1/120, ..."""
        m = _taylor_terms(self.h / 2, self.v.u, odd=True)
        return [Fraction((-1) ** (i + 1), math.factorial(2 * i + 3)) for i in range(m)]

    @property
    def cos_coeffs(self) -> list[Fraction]:
        """Exact Taylor coefficients of (cos d - 1) / d^2 in z: -1/2, 1/24, ..."""
        m = _taylor_terms(self.h / 2, self.v.u, odd=False)
        return [Fraction((-1) ** (i + 1), math.factorial(2 * i + 2)) for i in range(m)]

    @property
    def truncation(self) -> tuple[float, float]:
        """Bounds of |sin d - P(d)| and |cos d - 1 - M(d)| for |d| <= h/2 (the
        first omitted term; rounded up by 1%)."""
        d = self.h / 2
        ds = 2 * len(self.sin_coeffs) + 3
        dc = 2 * len(self.cos_coeffs) + 2
        return (1.01 * d ** ds / math.factorial(ds), 1.01 * d ** dc / math.factorial(dc))

    @cached_property
    def entries(self) -> list[tuple[float, float, float, float]]:
        """(S_k, C_k, |S_k - sin kh|, |C_k - cos kh|) for k = -n .. n, correctly
        rounded from 60-digit values; the errors are rounded up by 1e-6 relative."""
        out = []
        with mpmath.workdps(60):
            for k in range(-self.n, self.n + 1):
                x = mpmath.mpf(k) * mpmath.mpf(self.h)  # exact: h is a power of 2
                s, c = mpmath.sin(x), mpmath.cos(x)
                S, C = self._round(s), self._round(c)
                es = float(abs(mpmath.mpf(S) - s)) * (1 + 1e-6)
                ec = float(abs(mpmath.mpf(C) - c)) * (1 + 1e-6)
                out.append((S, C, es, ec))
        return out

    def _round(self, x) -> float:
        """Correct rounding of an mpmath value to the variant's type."""
        prec = 53 if self.v.ctype == "double" else 24
        with mpmath.workprec(prec):
            r = +x  # mpmath rounds to nearest at the working precision
        return float(r)

    # -- C --------------------------------------------------------------------
    def table_c(self, name: str) -> list[str]:
        """The table as one flat array: S_k at [n + k], then C_k at [3 n + 1 + k]
        (k = -n .. n). One array, so a kernel addresses both halves from one
        base with the (long) index scaled by the element size: no index
        arithmetic beyond the conversion."""
        v = self.v
        vals = [S for S, _, _, _ in self.entries] + [C for _, C, _, _ in self.entries]
        lines = [f"static const {v.ctype} {name}[{2 * self.size}] = {{"]
        for i in range(0, len(vals), 4):
            row = ", ".join(v.literal(x) for x in vals[i:i + 4])
            end = "," if i + 4 < len(vals) else ""
            lines.append(f"    {row}{end}")
        lines.append("};")
        return lines

    def expand(self, table: str, arg: str, base: str, sin_name: str | None,
               cos_name: str | None, comment: str) -> list[str]:
        """C declarations computing sin_name = sin(arg) and/or cos_name = cos(arg)."""
        v = self.v
        T, L = v.ctype, v.literal
        fabs = v.fn("fabs")
        x, r, k, d, z, p, m, j, i, e, f = (f"{c}{base}_" for c in "xrkdzpmjief")

        pn, mn = poly_nodes(self, d_name=d, z_name=z)
        lines = [f"/* {comment} */"]
        if not _is_lvalue(arg):
            a = f"a{base}_"
            lines.append(f"const {T} {a} = {arg};")
            arg = a
        cond = f"({fabs}({arg}) < {L(RANGE)})"
        lines += [f"const {T} {x} = {cond} ? {arg} : {L(0.0)};",
                 # two declarations: the sum is rounded to the type where the
                 # compiler keeps wider intermediates (C99: assignments round)
                 f"const {T} {r} = {x} + {L(self.shift)};",
                 f"const {T} {k} = {r} - {L(self.shift)};",
                 f"const {T} {d} = {x} - {k};",
                 f"const {T} {z} = {d}*{d};",
                 f"const {T} {p} = {v.expr(pn)};",
                 f"const {T} {m} = {v.expr(mn)};",
                 f"const {T} {j} = {k}*{L(1 / self.h)};",  # an integer, exactly
                 f"const long {i} = (long){j};",
                 f"const {T} {e} = {table}[{self.n} + {i}];",
                 f"const {T} {f} = {table}[{3 * self.n + 1} + {i}];"]
        if sin_name:
            lines.append(f"const {T} {sin_name} = {cond} ? {e} + ({f}*{p} + {e}*{m})"
                         f" : {v.fn('sin')}({arg});")
        if cos_name:
            lines.append(f"const {T} {cos_name} = {cond} ? {f} + ({f}*{m} - {e}*{p})"
                         f" : {v.fn('cos')}({arg});")
        return lines


def _is_lvalue(text: str) -> bool:
    """q[1], x: printed once; anything else gets a temporary."""
    import re

    return re.fullmatch(r"[A-Za-z_]\w*(\[\d+\])?", text) is not None


def poly_nodes(tab: TrigTable, d_name: str = "d", z_name: str = "z") -> tuple[Node, Node]:
    """p = d + d z (s0 + z (s1 + ...)), m = z (c0 + z (c1 + ...)) as IR: what is
    printed is what is bounded."""
    d, z = ("var", d_name), ("var", z_name)

    def horner(coeffs):
        out = ("const", float(coeffs[-1]))
        for c in reversed(coeffs[:-1]):
            out = ("add", ("const", float(c)), ("mul", z, out))
        return out

    p = ("add", d, ("mul", ("mul", d, z), horner(tab.sin_coeffs)))
    m = ("mul", z, horner(tab.cos_coeffs))
    return p, m


def guard_lines(v: FloatVariant, who: str) -> list[str]:
    """Preprocessor lines that stop a build in which the kernels' arithmetic would
    not be what their accuracy statements (and the table's rounding step) assume,
    wherever the compiler lets the source see it, and pragmas that force the
    source's order and roundings where it does not.

    Refused (#error), because the compiler announces it:
      * f32 below C99 (no __STDC_VERSION__ >= 199901L): C89's <math.h> declares no
        sinf, cosf, ...; called undeclared they return int and the binary crashes;
      * -ffast-math (__FAST_MATH__, gcc and clang), gcc's -fassociative-math and
        -funsafe-math-optimizations (__ASSOCIATIVE_MATH__) and -freciprocal-math
        (__RECIPROCAL_MATH__): reassociation folds the table's rounding step away,
        x / y as x * (1 / y) rounds twice;
      * -ffinite-math-only (__FINITE_MATH_ONLY__ 1): it deletes the NaN and Inf
        tests behind the statuses;
      * evaluation wider than the type (FLT_EVAL_METHOD, or gcc's
        __FLT_EVAL_METHOD__, != 0: x87);
      * f64: unsuffixed constants that are not double (gcc's
        -fsingle-precision-constant), in the C89 compile-time assertion the
        source opens with (see kernels.c.j2).
    Forced, because nothing announces it: contraction of a*b + c into a fused
    multiply-add, the default of gcc's GNU modes (-std=gnu11, a plain
    arm-none-eabi-gcc -O2: no macro says so) and of clang: gcc is told
    `#pragma GCC optimize ("fp-contract=off")` (it then holds against
    -ffp-contract=fast too), clang `#pragma float_control(precise, on)` (which
    also undoes the unannounced -fno-honor-nans, -fno-honor-infinities,
    -freciprocal-math and -fno-signed-zeros) and `#pragma clang fp
    reassociate(off) contract(off)`, any other C99 compiler the standard
    `#pragma STDC FP_CONTRACT OFF`.  One build no source can stop: clang's
    -ffp-contract=fast overrides every pragma and defines no macro (measured
    with clang 14; its default is -ffp-contract=on, which the pragma turns off).
    __FP_FAST_FMA / __FP_FAST_FMAF say that the target has a fused multiply-add
    (the Cortex-M4F always does), not that the compiler uses it: not a test."""
    p = 52 if v.ctype == "double" else 23
    out = []
    if v.std != "c89":
        out += [
            "/* C99 at least: this variant calls sinf, cosf, sqrtf, atanf, floorf and fabsf,",
            " * which a C89 <math.h> does not declare (called undeclared, they return int). */",
            "#if !defined(__STDC_VERSION__) || (__STDC_VERSION__ < 199901L)",
            f'#error "{who}: the {v.name} variant is C99: compile it with -std=c99 or later '
            '(C89 declares no sinf, cosf, ...)"',
            "#endif",
            "",
        ]
    out += [
        "/* The accuracy statements assume every operation rounded on its own, as written,",
        " * in IEEE arithmetic rounding to nearest; the blocks' sin and cos are computed",
        f" * inline from a table (see the header), where (x + 1.5*2^{p}*h) - 1.5*2^{p}*h rounds",
        " * x to a multiple of h only so. Reassociation (-ffast-math, -fassociative-math,",
        " * -funsafe-math-optimizations), reciprocals (-freciprocal-math) or evaluation in",
        " * wider registers (x87) would break that, and -ffinite-math-only would delete",
        " * the NaN and Inf checks behind the statuses: such builds stop here where the",
        " * compiler says so. Fused multiply-adds (the default of gcc's GNU modes and of",
        " * clang, announced by neither) are turned off below; clang's -ffp-contract=fast",
        " * overrides that and cannot be detected: do not use it. */",
        "#if defined(__FAST_MATH__) || defined(__ASSOCIATIVE_MATH__) || defined(__RECIPROCAL_MATH__)",
        f'#error "{who}: compile without -ffast-math, -fassociative-math, '
        '-funsafe-math-optimizations or -freciprocal-math (the kernels need IEEE arithmetic '
        'as written)"',
        "#endif",
        "#if defined(__FINITE_MATH_ONLY__)",
        "#if __FINITE_MATH_ONLY__",
        f'#error "{who}: compile without -ffinite-math-only (the kernels test their inputs '
        'and results for NaN and Inf)"',
        "#endif",
        "#endif",
        "#if defined(FLT_EVAL_METHOD)",
        "#if FLT_EVAL_METHOD != 0",
        f'#error "{who}: floating-point evaluation wider than the type (FLT_EVAL_METHOD != 0)"',
        "#endif",
        "#elif defined(__FLT_EVAL_METHOD__)",
        "#if __FLT_EVAL_METHOD__ != 0",
        f'#error "{who}: floating-point evaluation wider than the type '
        '(__FLT_EVAL_METHOD__ != 0)"',
        "#endif",
        "#endif",
        "#if defined(__clang__)",
        "#pragma float_control(precise, on)",
        "#pragma clang fp reassociate(off) contract(off)",
        "#elif defined(__GNUC__) && !defined(__INTEL_COMPILER)",
        '#pragma GCC optimize ("fp-contract=off")',
        "#elif defined(__STDC_VERSION__) && (__STDC_VERSION__ >= 199901L)",
        "#pragma STDC FP_CONTRACT OFF",
        "#endif",
    ]
    return out


@lru_cache(maxsize=None)
def table_for(v: FloatVariant) -> TrigTable:
    return TrigTable(v, TABLE_BITS[v.name])
