"""Encoder counts <-> joint coordinates, as header macros and inline functions.

A joint's encoder ([joints.encoder], kr6gen.model.Encoder) counts
counts_per_rev per motor turn; the motor turns G q / (2 pi) for a revolute
joint, G q for a prismatic one (G the drive's gear_ratio, 1 without a drive),
so

    counts = offset + K q,    K = sign counts_per_rev G / (2 pi)  (revolute)
                              K = sign counts_per_rev G           (prismatic)

and q = (counts - offset) / K.  Every header of a model with encoders gets,
per joint i with one:

* f64, f32 (macros, C89): Qi_PER_COUNT (1/K), COUNTSi_AT_ZERO (offset),
  Qi_FROM_COUNTS(c) = (c - offset) / K in the variant's type (the difference
  taken in double, exact for 32-bit counts; in long for f32, which has no
  double), COUNTSi_FROM_Q(q) = offset + floor(K q + 1/2), the nearest count
  (libm's floor);
* fixed (static inline int32_t functions, C99, integer arithmetic only):
  <px>qi_from_counts(c) = the nearest Q value of (c - offset) / K at the format
  of q, <px>countsi_from_q(q) = offset + the nearest integer of K q, each a
  product by an integer M and a rounding division by 2^s (C99 division
  truncates; the halves are added away from zero), with M = round(2^s X) for
  X the exact factor (2^f / K, K / 2^f).  Their error bound over the joint's
  limits is computed here exactly (Fraction arithmetic on the doubles K and
  2 pi) and stated in the header: |M / 2^s - X| |c - offset| from M's
  rounding, plus the final rounding's 1/2 unit."""

from __future__ import annotations

import math
from fractions import Fraction

from .model import Model


def float_macros(model: Model, P: str, variant) -> list[dict]:
    """The f64 and f32 header's encoder macros (P: the macro prefix, e.g. KR6_)."""
    out = []
    T = variant.ctype
    lit = variant.literal
    floor = variant.fn("floor")
    for i, j in enumerate(model.joints):
        if j.encoder is None:
            continue
        K = j.counts_per_unit
        off = j.encoder.offset
        u = j.unit
        out += [
            {"name": f"{P}Q{i}_PER_COUNT", "value": lit(1.0 / K),
             "doc": f"q[{i}] per encoder count [{u}] (signed: the encoder's sign)"},
            {"name": f"{P}COUNTS{i}_AT_ZERO", "value": f"{off}L",
             "doc": f"encoder count at q[{i}] = 0"},
            {"name": f"{P}Q{i}_FROM_COUNTS(c)",
             "value": (f"((double)(c) - (double){P}COUNTS{i}_AT_ZERO) * {P}Q{i}_PER_COUNT"
                       if T == "double" else
                       f"({T})((long)(c) - {P}COUNTS{i}_AT_ZERO) * {P}Q{i}_PER_COUNT"),
             "doc": f"q[{i}] [{u}] of an encoder count c" + (
                 "" if T == "double" else " (c - offset must fit a long)")},
            {"name": f"{P}COUNTS{i}_FROM_Q(q)",
             "value": f"(long){floor}((q) * {lit(K)} + {lit(0.5)}) + {P}COUNTS{i}_AT_ZERO",
             "doc": f"the encoder count nearest q[{i}] [{u}]" + (
                 "" if T == "double" else
                 " (float: within 1 + |K q| 2^-22 counts of it, K the counts per unit)")},
        ]
    return out


def _factor(X: Fraction, cmax: int) -> tuple[int, int, Fraction]:
    """(M, s, err): M / 2^s approximates X > 0 with M < 2^31 and the largest s
    (s <= 62); err = |M / 2^s - X| cmax, the approximation's error at |c| <= cmax."""
    s = 62
    while s > 0 and round(X * 2 ** s) >= 2 ** 31:
        s -= 1
    M = round(X * 2 ** s)
    return M, s, abs(Fraction(M, 2 ** s) - X) * cmax


def fixed_functions(model: Model, px: str, qfrac: int) -> list[dict]:
    """The fixed header's inline conversions, per joint with an encoder: name,
    C body lines and the stated bound (px: the symbol prefix, e.g. kr6x_)."""
    out = []
    for i, j in enumerate(model.joints):
        if j.encoder is None:
            continue
        K = Fraction(j.encoder.sign * j.encoder.counts_per_rev) * Fraction(
            j.drive.gear_ratio if j.drive is not None else 1.0)
        if j.revolute:
            K /= 2 * Fraction(math.pi)
        off = j.encoder.offset
        qmax = max(abs(j.lower), abs(j.upper))
        cmax = math.ceil(qmax * abs(float(K))) + 1  # |c - offset| at the limits
        nmax = math.ceil(qmax * 2 ** qfrac) + 1  # |q| in units of 2^-f
        sg = 1 if K > 0 else -1
        # q = (c - off) 2^f / K; counts = off + K q 2^-f
        M1, s1, e1 = _factor(abs(Fraction(2 ** qfrac) / K), cmax)
        M2, s2, e2 = _factor(abs(K / Fraction(2 ** qfrac)), nmax)

        def body(var, M, s, sign_, add):
            h = 2 ** (s - 1) if s > 0 else 0
            x = f"{var} * {M}" if var == "d" else f"(int64_t){var} * {M}"
            r = f"({x} >= 0 ? ({x} + {h}LL) / {2 ** s}LL : -((-({x}) + {h}LL) / {2 ** s}LL))" \
                if s > 0 else x
            return f"(int32_t)({'-' if sign_ < 0 else ''}{r}{add})"

        out.append({
            "name": f"{px}q{i}_from_counts", "arg": "c",
            "pre": f"const int64_t d = (int64_t)c - ({off});",
            "expr": body("d", M1, s1, sg, ""),
            "doc": (f"q[{i}] at the format of q (2^-{qfrac}) of encoder count c, within "
                    f"{float(e1) + 0.5:.3g} units of 2^-{qfrac} for |c - offset| <= {cmax} "
                    f"(the joint's limits)"),
            "bound": float(e1) + 0.5})
        out.append({
            "name": f"{px}counts{i}_from_q", "arg": "q",
            "pre": None,
            "expr": body("q", M2, s2, sg, f" + ({off})"),
            "doc": (f"the encoder count nearest q[{i}] (q at 2^-{qfrac}), within "
                    f"{float(e2) + 0.5:.3g} counts for q within the joint's limits"),
            "bound": float(e2) + 0.5})
    return out
