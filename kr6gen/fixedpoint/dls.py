"""Damped least squares x = J^T (J J^T + lambda^2 I)^-1 v in fixed point (no accuracy claim).

Used where the regular test 2 |det J| >= sigma_d |J|_F^2 fails (joint_velocity,
ik_newton).  Like the float variants:

    r = sigma / sigma_d = 2 |det J| / (sigma_d |J|_F^2)    (< 1 here; clamped to 1)
    lambda^2 = w lambda_max^2 (1 - r^2) + floor
    M = J J^T + lambda^2 I = L diag(d) L^T,   u = M^-1 v,   x = J^T u.

The formats come from what the exact quantities obey, not from interval analysis
(which cannot see through the cancellations of a near-singular solve):
|J_ij| <= their range bound, M_ii <= sum_j J_ij^2 + lambda^2 = M_max; the pivots
of the LDL^T of an SPD matrix are >= its smallest eigenvalue >= sigma_min(J)^2 +
lambda^2 >= P = floor + (w = 1 ? min(lambda_max, sigma_d)^2 : 0); with a runtime
check d_k >= P/2 (else x = 0, as the float variants do when their LDL^T fails):
|l_ij| <= sqrt(M_max / (P/2)), |y| = |L^-1 v| <= sqrt(M_max / (P/2)) |v|,
|u| <= |v| / (P/2), |x| <= |v| / sqrt(P/2) (each singular value s of J gives
s / (s^2 + lambda^2) <= 1 / sqrt(s^2 + lambda^2)).  Every narrowing saturates
(kr6x_sat_) and every int64 expression is sized below 2^63 from these formats,
so no input can cause overflow or undefined behaviour; a saturated component is
still a bounded number.  The damped result carries the DAMPED flag and no error
bound (the float variants make none either: bounded, but not exact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .analysis import FixedPointError, best_frac, quantize


@dataclass
class Dls:
    name: str
    lines: list[str]
    xf: int  # fraction bits of x
    xmax: float  # |x_i| <= xmax (saturation)
    P: float  # pivot lower bound of the exact M
    parts: dict


def _fmt(m: float, what: str, cap: int = 31) -> int:
    f = best_frac(m * 1.0001, cap)
    if f is None:
        raise FixedPointError(f"damped least squares: {what} (|value| <= {m:.4g}) needs more "
                              f"than 32 bits")
    return f


def _scale(expr: str, frm: int, to: int) -> str:
    """int64 expression at 2^-frm rescaled to 2^-to (rounded right shift or exact product)."""
    if frm == to:
        return f"({expr})"
    if frm > to:
        return f"kr6x_rsh_({expr}, {frm - to})"
    return f"({expr}) * INT64_C({2 ** (to - frm)})"


def make_dls(kname: str, fJ: int, fv: int, vmax: list[float], jmax: list[float], det_f: int,
             den_f: int, sigma_d: float, lambda_max: float, floor2: float, weight_one: bool,
             xf: int | None = None) -> Dls:
    name = f"kr6x_dls_{kname}_"
    row2 = [sum(jmax[3 * i + j] ** 2 for j in range(3)) for i in range(3)]
    lam2max = lambda_max ** 2 + floor2
    Mmax = max(row2) + lam2max
    P = floor2 + (min(lambda_max, sigma_d) ** 2 if weight_one else 0.0)
    if not P > 0:
        raise FixedPointError(f"kernel {kname}: damped least squares needs a positive floor")
    P2 = P / 2
    v2 = math.sqrt(sum(v * v for v in vmax))
    Lm = math.sqrt(Mmax / P2)
    Ym = Lm * v2 + max(vmax)
    Um = v2 / P2
    Xm = v2 / math.sqrt(P2)
    fM = _fmt(Mmax, "M = J J^T + lambda^2 I")
    fL = _fmt(Lm, "the L factor")
    fy = _fmt(Ym, "L^-1 v")
    fu = _fmt(Um, "M^-1 v")
    fx = _fmt(Xm, "x") if xf is None else xf
    fl = _fmt(lam2max, "lambda^2")
    LM2, _ = quantize(lambda_max ** 2, fl)
    FL2, _ = quantize(floor2, fl)
    PCHK = max(1, math.floor(P2 * 2 ** fM))
    sh = 0
    while Mmax * 2 ** (2 * fJ - sh) >= 2 ** 61:
        sh += 1
    checks = {"2fJ<63": 2 * fJ <= 61, "s_u": 0 <= fu + fM - fy <= 31, "fL": fL <= 31,
              "Mmax": Mmax * 2 ** (2 * fJ - sh) < 2 ** 62, "y1": fL + fy - fv >= 0,
              "y1mag": 2 ** 31 * 2 ** (fL + fy - fv) < 2 ** 61,
              "x": fJ + fu - fx >= 2, "lam": 2 * fJ - sh >= fl}
    bad = [k for k, ok in checks.items() if not ok]
    if bad:
        raise FixedPointError(f"kernel {kname}: damped least-squares formats out of range: {bad}")
    su = fu + fM - fy
    # r = 2|det| / den in Q1.30: n = |det| 2^(31 + den_f - det_f)
    e = 31 + den_f - det_f
    if e >= 0:
        rnum, rden = f"ad * INT64_C({2 ** e})", "(int64_t)den"
    else:
        rnum, rden = "ad", f"(int64_t)den * INT64_C({2 ** -e})"
    L = []
    a = L.append
    a(f"/* damped least squares for {kname} (kr6gen.fixedpoint.dls): M = J J^T + lambda^2 I")
    a(f" * in Q{31 - fM}.{fM}, L in Q{31 - fL}.{fL}, y = L^-1 v in Q{31 - fy}.{fy}, u = M^-1 v in "
      f"Q{31 - fu}.{fu},")
    a(f" * x = J^T u in Q{31 - fx}.{fx}; pivots checked >= {PCHK} (P/2 = {P2:.4g}); every "
      "narrowing saturates. */")
    a(f"static void {name}(const int32_t J[9], const int32_t v[3], int32_t det, int32_t den, "
      "int32_t w, int32_t x[3])")
    a("{")
    a("    const int64_t ad = det < 0 ? -(int64_t)det : (int64_t)det;")
    a(f"    int64_t r = den > 0 ? kr6x_div_({rnum}, {rden}) : 0;")
    a("    int64_t lam, s;")
    a("    int32_t M[6], d0, d1, d2, l10, l20, l21, m21, y0, y1, y2, u0, u1, u2;")
    a("    int i, k, j, n = 0;")
    a("    x[0] = 0;")
    a("    x[1] = 0;")
    a("    x[2] = 0;")
    a("    if (r > 1073741824 || den <= 0) {")
    a("        r = 1073741824;")
    a("    }")
    a(f"    lam = kr6x_rsh_((1073741824 - kr6x_rsh_(r * r, 30)) * {LM2}, 30);")
    a(f"    lam = kr6x_rsh_(lam * w, 30){f' + {FL2}' if FL2 != 0 else ''};")
    a("    for (i = 0; i < 3; ++i) {")
    a("        for (k = 0; k <= i; ++k) {")
    a("            s = 0;")
    a("            for (j = 0; j < 3; ++j) {")
    a("                s += " + ("(int64_t)J[3 * i + j] * J[3 * k + j];" if sh == 0 else
                                f"kr6x_rsh_((int64_t)J[3 * i + j] * J[3 * k + j], {sh});"))
    a("            }")
    a("            if (i == k) {")
    a(f"                s += lam * INT64_C({2 ** (2 * fJ - sh - fl)});")
    a("            }")
    a(f"            M[n] = kr6x_sat_({_scale('s', 2 * fJ - sh, fM)});")
    a("            ++n;")
    a("        }")
    a("    }")
    a("    d0 = M[0];")
    a(f"    if (d0 < {PCHK}) {{")
    a("        return;")
    a("    }")
    a(f"    l10 = kr6x_sat_(kr6x_div_((int64_t)M[1] * INT64_C({2 ** fL}), d0));")
    a(f"    l20 = kr6x_sat_(kr6x_div_((int64_t)M[3] * INT64_C({2 ** fL}), d0));")
    a(f"    d1 = kr6x_sat_(kr6x_rsh_((int64_t)M[2] * INT64_C({2 ** fL}) - (int64_t)l10 * M[1], {fL}));")
    a(f"    if (d1 < {PCHK}) {{")
    a("        return;")
    a("    }")
    a(f"    m21 = kr6x_sat_(kr6x_rsh_((int64_t)M[4] * INT64_C({2 ** fL}) - (int64_t)l20 * M[1], {fL}));")
    a(f"    l21 = kr6x_sat_(kr6x_div_((int64_t)m21 * INT64_C({2 ** fL}), d1));")
    a(f"    d2 = kr6x_sat_(kr6x_rsh_((int64_t)M[5] * INT64_C({2 ** fL}) - (int64_t)l20 * M[3], {fL}));")
    a(f"    d2 = kr6x_sat_(kr6x_rsh_((int64_t)d2 * INT64_C({2 ** fL}) - (int64_t)l21 * m21, {fL}));")
    a(f"    if (d2 < {PCHK}) {{")
    a("        return;")
    a("    }")
    a(f"    y0 = kr6x_sat_({_scale('(int64_t)v[0]', fv, fy)});")
    k1 = 2 ** (fL + fy - fv)
    a(f"    y1 = kr6x_sat_(kr6x_rsh_((int64_t)v[1] * INT64_C({k1}) - (int64_t)l10 * y0, {fL}));")
    a(f"    y2 = kr6x_sat_(kr6x_rsh_((int64_t)v[2] * INT64_C({k1}) - (int64_t)l20 * y0, {fL}));")
    a(f"    y2 = kr6x_sat_(kr6x_rsh_((int64_t)y2 * INT64_C({2 ** fL}) - (int64_t)l21 * y1, {fL}));")
    a(f"    u2 = kr6x_sat_(kr6x_div_((int64_t)y2 * INT64_C({2 ** su}), d2));")
    a(f"    u1 = kr6x_sat_(kr6x_div_((int64_t)y1 * INT64_C({2 ** su}), d1) - "
      f"kr6x_rsh_((int64_t)l21 * u2, {fL}));")
    a(f"    u0 = kr6x_sat_(kr6x_div_((int64_t)y0 * INT64_C({2 ** su}), d0) - "
      f"kr6x_rsh_((int64_t)l10 * u1, {fL}) - kr6x_rsh_((int64_t)l20 * u2, {fL}));")
    kx = fJ + fu - fx
    a("    for (i = 0; i < 3; ++i) {")
    a(f"        s = kr6x_rsh_((int64_t)J[i] * u0, {kx}) + kr6x_rsh_((int64_t)J[3 + i] * u1, {kx})"
      f" + kr6x_rsh_((int64_t)J[6 + i] * u2, {kx});")
    a("        x[i] = kr6x_sat_(s);")
    a("    }")
    a("}")
    parts = {"P": P, "M_max": Mmax, "L_max": Lm, "y_max": Ym, "u_max": Um, "x_max": Xm,
             "formats": {"M": fM, "L": fL, "y": fy, "u": fu, "x": fx, "lambda2": fl}}
    return Dls(name, L, fx, min(Xm, (2 ** 31 - 1) * 2.0 ** -fx), P, parts)
