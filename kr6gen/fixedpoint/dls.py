"""Damped least squares x = (J^T J + lambda^2 I)^-1 J^T v in fixed point, by Givens QR.

Used where the regular test 2 |det J| >= sigma_d |J|_F^2 fails (joint_velocity,
and through it ik_newton).  As in the float variants:

    r = sigma / sigma_d = 2 |det J| / (sigma_d |J|_F^2)    (< 1 here; clamped to 1)
    lambda^2 = w lambda_max^2 (1 - r^2) + floor

x is the least-squares solution of the 6x3 system [J; lambda I] x = [v; 0], which
is computed by Givens rotations of that system (the damped problem itself, never
the normal equations J J^T + lambda^2 I: forming them squares the condition number
(sigma_max / lambda)^2, and a fixed-point LDL^T of them loses every digit once the
arm's scale is large against lambda, e.g. J ~ 80 m/rad for 40 m links against
lambda = 0.02 m/rad), then back substitution in R x = y.

Why every integer stays in range, for every input (checked at generation):

  * rotations are orthogonal, so every entry of the working matrix W stays within
    the 2-norm of its column of A = [J; lambda I], C_j = sqrt(sum_i Jmax_ij^2 +
    lambda_max^2 + floor), and every entry of the right-hand side within |v|_2 <=
    V2.  The computed rotation (c, s) is within 1.5 2^-30 of an exact one per
    entry (the pair is normalised to >= 2^29 before the correctly rounded square
    root and the two rounded divisions), so a rotation grows a 2-vector by at most
    a factor 1 + 2^-28, plus half a unit per rounding; over the 9 rotations the
    formats keep 2^-20 relative and 16 units of headroom.
  * the pivots R_jj of an exact QR satisfy R_jj >= sigma_min(A) and
    sigma_min(A)^2 = sigma_min(J)^2 + lambda^2 >= P = floor + min(lambda_max,
    sigma_d)^2 (w = 1; since sigma <= sigma_min(J), lambda^2 + sigma^2 >= P for
    r = sigma / sigma_d <= 1).  The computed pivots are checked against
    sqrt(P / 2) at run time (with w < 1, the weight of ik_newton near convergence,
    against lambda / 2, since sigma_min(A) >= lambda, and the rotations' noise);
    below it the system is solved again with w = 1, and with w = 1 x = 0, as the float variants return 0 when their solve fails (a
    correct computation stays above it unless its errors reach 30% of
    sigma_min(A)).
  * each x_j of the back substitution is saturated to [-XMAX, XMAX] as soon as it
    is computed (XMAX = V2 / sqrt(P / 2) >= |v| / sigma_min(A) >= the exact |x|),
    so every numerator of the next one is a sum of three int64 terms below 2^61.

So the stated |x_i| <= XMAX holds by construction: the claim is about the
computed result, not only about the exact damped solution.  The accuracy is that
of a backward-stable QR: relative errors about 2^-30 (sigma_max(A) /
sigma_min(A)); tests/test_fixed_models.py measures it against the exact damped
solution of the kernel's own J and lambda at the KR 6's size and at 40 m and
100 m.  The damped result carries the DAMPED flag and no error bound (the float
variants make none either).

A 3 x n J (n != 3) has make_dls_n below: one Givens solver for the regular and the
damped solution (lambda = 0 where the regular test, evaluated on its own R, holds),
with the same integer-size arguments and regular_bound_n, the regular result's bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .analysis import FixedPointError, best_frac, quantize

N_ROT = 9  # Givens rotations: 2 + 1 + 1 in column 0, 1 + 1 + 1 in column 1, ... (see below)
GROW = 1.0 + 2.0 ** -20  # relative headroom of the working formats over the exact bounds
SLACK = 16  # and units in the last place


@dataclass
class Dls:
    name: str
    lines: list[str]
    xf: int  # fraction bits of x
    xmax: float  # |x_i| <= xmax (saturation)
    P: float  # lower bound of sigma_min([J; lambda I])^2
    parts: dict


def _fmt(m: float, what: str, cap: int = 31) -> int:
    f = best_frac(m, cap)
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
    """The damped solve's static C function and its formats.

    fJ, fv, det_f, den_f: the formats of J, v, det J and den = sigma_d |J|_F^2 the
    caller passes; vmax, jmax: |v_i| and |J_ij| bounds over the domain; xf: the
    format of x (the caller's output format), or None for the finest that holds XMAX."""
    name = f"kr6x_dls_{kname}_"
    lam2max = lambda_max ** 2 + floor2
    P = floor2 + (min(lambda_max, sigma_d) ** 2 if weight_one else 0.0)
    if not P > 0:
        raise FixedPointError(f"kernel {kname}: damped least squares needs a positive floor")
    V2 = math.sqrt(sum(v * v for v in vmax))
    Xm = V2 / math.sqrt(P / 2)
    cols = [math.sqrt(sum(jmax[3 * i + j] ** 2 for i in range(3)) + lam2max) for j in range(3)]
    CW = max(cols)
    # W: 1 bit of headroom (|W| 2^fW <= 2^30) so that a rotation's pivot sqrt(a^2 + b^2)
    # of two entries stays in int32 whatever the rounding
    fW = _fmt(2 * (CW * GROW), "the rotated [J; lambda I]", min(fJ, 30))
    fY = _fmt(V2 * GROW, "the rotated right-hand side", min(fv, 30))
    fx = _fmt(Xm, "x") if xf is None else xf
    fl = _fmt(lam2max, "lambda^2")
    LM2, _ = quantize(lambda_max ** 2, fl)
    FL2, _ = quantize(floor2, fl)
    RCHK = max(1, math.floor(math.sqrt(P / 2) * 2 ** fW))
    # the rotations' noise on a pivot, in units: 9 rotations of relative 3 2^-30 of the
    # column norm and half a unit each; a pivot 1024 times above it is meaningful
    RMIN = max(1, math.ceil(1024 * (N_ROT * (3 * 2.0 ** -30 * CW * 2 ** fW + 1))))
    XMAX = min(2 ** 31 - 1, math.ceil(Xm * 2 ** fx))
    unit_w, unit_y = 2.0 ** -fW, 2.0 ** -fY
    wmax = (CW * GROW + SLACK * unit_w) * 2 ** fW  # |W| in integers
    ymax = (V2 * GROW + SLACK * unit_y) * 2 ** fY
    ky = fW + fx - fY  # y at 2^-fY times 2^ky: the back substitution's numerators at 2^-(fW+fx)
    checks = {
        "W in int32 with a pivot's headroom": 2 * wmax < 2 ** 31,
        "y in int32": ymax < 2 ** 31,
        "lambda at 2^-fW from lambda^2": 2 * fW - fl >= 0 and lam2max * 4 ** fW < 2 ** 62,
        "numerator terms < 2^61": wmax * XMAX < 2 ** 61 and ymax * 2.0 ** ky < 2 ** 61,
        "J to W": fJ >= fW, "v to y": fv >= fY,
        "r in Q1.30": 31 + den_f - det_f <= 62,
    }
    bad = [k for k, ok in checks.items() if not ok]
    if bad:
        raise FixedPointError(f"kernel {kname}: damped least-squares formats out of range: {bad}")
    # r = 2|det| / den in Q1.30: n = |det| 2^(31 + den_f - det_f)
    e = 31 + den_f - det_f
    if e >= 0:
        rnum, rden = f"ad * INT64_C({2 ** e})", "(int64_t)den"
    else:
        rnum, rden = "ad", f"(int64_t)den * INT64_C({2 ** -e})"
    yk = "(int64_t)y[{i}]" if ky == 0 else (f"(int64_t)y[{{i}}] * INT64_C({2 ** ky})" if ky > 0
                                            else f"kr6x_rsh_((int64_t)y[{{i}}], {-ky})")
    L = []
    a = L.append
    a(f"/* damped least squares for {kname} (kr6gen.fixedpoint.dls): Givens QR of [J; lambda I]")
    a(f" * (W in Q{31 - fW}.{fW}) and of [v; 0] (y in Q{31 - fY}.{fY}), back substitution to x in "
      f"Q{31 - fx}.{fx},")
    a(f" * each x_j saturated to +-{XMAX} (XMAX = {Xm:.4g}); pivots checked >= {RCHK} "
      f"(sqrt(P/2) = {math.sqrt(P / 2):.4g}). */")
    a(f"static void {name}(const int32_t J[9], const int32_t v[3], int32_t det, int32_t den, "
      "int32_t w, int32_t x[3])")
    a("{")
    a("    const int64_t ad = det < 0 ? -(int64_t)det : (int64_t)det;")
    a(f"    int64_t r = den > 0 ? kr6x_div_({rnum}, {rden}) : 0;")
    a("    int64_t n;")
    a("    int32_t W[18], y[6], c, s, wt = w;")
    a("    int i, j, k;")
    a("    x[0] = 0;")
    a("    x[1] = 0;")
    a("    x[2] = 0;")
    a("    if (r > 1073741824 || den <= 0) {")
    a("        r = 1073741824;")
    a("    }")
    a("    /* with w < 1 (ik_newton near convergence) the pivots may fall below the floor,")
    a("     * which only w = 1 guarantees: then the system is solved again with w = 1 */")
    a("    for (;;) {")
    a(f"        const int64_t lam0 = kr6x_rsh_((1073741824 - kr6x_rsh_(r * r, 30)) * {LM2}, 30);")
    a(f"        const int64_t lam = kr6x_rsh_(lam0 * wt, 30){f' + {FL2}' if FL2 != 0 else ''};")
    a("        int32_t pf;")
    a(f"        /* [J; lambda I] and [v; 0]; lambda = sqrt(lambda^2) at 2^-{fW}, correctly rounded */")
    a("        for (i = 0; i < 18; ++i) {")
    a(f"            W[i] = i < 9 ? kr6x_n_({_scale('(int64_t)J[i]', fJ, fW)}) : 0;")
    a("        }")
    a("        for (i = 0; i < 3; ++i) {")
    a(f"            W[9 + 4 * i] = kr6x_n_(kr6x_isqrt_((uint64_t)lam * UINT64_C({2 ** (2 * fW - fl)})));")
    a(f"            y[i] = kr6x_n_({_scale('(int64_t)v[i]', fv, fY)});")
    a("            y[i + 3] = 0;")
    a("        }")
    a("        /* the pivots' floor: with w = 1 the proven sqrt(P / 2); with w < 1 half of")
    a("         * lambda (sigma_min(A) >= lambda), but not below the rotations' noise */")
    a(f"        pf = wt >= 1073741824 ? {RCHK} : (W[9] / 2 > {RMIN} ? W[9] / 2 : {RMIN});")
    a("        /* Q^T [A | b]: zero column j below the diagonal, rows j+1..5, into row j */")
    a("        for (j = 0; j < 3; ++j) {")
    a("            for (i = j + 1; i < 6; ++i) {")
    a("                if (W[3 * i + j] != 0) {")
    a("                    kr6x_givens_(&W[3 * j + j], &W[3 * i + j], &c, &s);")
    a("                    for (k = j + 1; k < 3; ++k) {")
    a("                        kr6x_rot_(&W[3 * j + k], &W[3 * i + k], c, s);")
    a("                    }")
    a("                    kr6x_rot_(&y[j], &y[i], c, s);")
    a("                }")
    a("            }")
    a("        }")
    a("        if (W[0] >= pf && W[4] >= pf && W[8] >= pf) {")
    a("            break;")
    a("        }")
    a("        if (wt >= 1073741824) {")
    a("            return; /* x = 0 */")
    a("        }")
    a("        wt = 1073741824;")
    a("    }")
    a(f"    /* R x = y: numerators at 2^-{fW + fx} (terms < 2^61), quotients rounded once to "
      f"2^-{fx} */")
    a(f"    n = {yk.format(i=2)};")
    a(f"    x[2] = kr6x_n_(kr6x_satx_(kr6x_div_(n, W[8]), {XMAX}));")
    a(f"    n = {yk.format(i=1)} - (int64_t)W[5] * x[2];")
    a(f"    x[1] = kr6x_n_(kr6x_satx_(kr6x_div_(n, W[4]), {XMAX}));")
    a(f"    n = {yk.format(i=0)} - (int64_t)W[1] * x[1] - (int64_t)W[2] * x[2];")
    a(f"    x[0] = kr6x_n_(kr6x_satx_(kr6x_div_(n, W[0]), {XMAX}));")
    a("}")
    parts = {"P": P, "C_max": CW, "V2": V2, "x_max": Xm, "rcheck": RCHK * 2.0 ** -fW,
             "lambda_max2": lam2max,
             "formats": {"W": fW, "y": fY, "x": fx, "lambda2": fl}}
    return Dls(name, L, fx, XMAX * 2.0 ** -fx, P, parts)


# The two rotation helpers of the damped solves (fixed.c.j2 emits them with the solves).
GIVENS_C = """/* A Givens rotation that zeroes *b against *a (both of one format, |.| < 2^30):
 * (c, s) = (a, b) / sqrt(a^2 + b^2) in Q1.30, within 1.5 2^-30 of the exact ones (the
 * pair is scaled by 2^sh to >= 2^29 first, exactly; the root is correctly rounded
 * and each quotient rounded once); *a becomes sqrt(a^2 + b^2), rounded, *b zero. */
static void kr6x_givens_(int32_t *a, int32_t *b, int32_t *c, int32_t *s)
{
    const int64_t aa = *a < 0 ? -(int64_t)*a : (int64_t)*a;
    const int64_t bb = *b < 0 ? -(int64_t)*b : (int64_t)*b;
    int64_t h = aa > bb ? aa : bb, x, y, x2, y2, rho;
    int sh = 0;
    if (h == 0) {
        *c = 1073741824;
        *s = 0;
        return;
    }
    while (h < INT64_C(536870912)) {
        h *= 2;
        ++sh;
    }
    x = (int64_t)*a * ((int64_t)1 << sh);
    y = (int64_t)*b * ((int64_t)1 << sh);
    x2 = x * x;
    y2 = y * y;
    rho = kr6x_isqrt_((uint64_t)x2 + (uint64_t)y2); /* in [2^29, 2^30.5] */
    *c = kr6x_n_(kr6x_div_(x * INT64_C(1073741824), rho));
    *s = kr6x_n_(kr6x_div_(y * INT64_C(1073741824), rho));
    *a = sh == 0 ? kr6x_n_(rho) : kr6x_n_(kr6x_rsh_(rho, sh));
    *b = 0;
}

/* (a, b) <- (c a + s b, c b - s a), each rounded once: |c|, |s| <= 2^30 (Q1.30), so
 * each exact sum is below 2^30 (|a| + |b|) < 2^62. */
static void kr6x_rot_(int32_t *a, int32_t *b, int32_t c, int32_t s)
{
    const int64_t u = (int64_t)c * *a + (int64_t)s * *b;
    const int64_t v = (int64_t)c * *b - (int64_t)s * *a;
    *a = kr6x_n_(kr6x_rsh_(u, 30));
    *b = kr6x_n_(kr6x_rsh_(v, 30));
}

/* x saturated to [-m, m] (the damped solves' components, m < 2^31). */
static int64_t kr6x_satx_(int64_t x, int64_t m)
{
    return x > m ? m : (x < -m ? -m : x);
}
"""


# -- any n != 3: a 3 x n position Jacobian ---------------------------------------------
#
# The damped solution x = (J^T J + lambda^2 I)^-1 J^T v = J^T (J J^T + lambda^2 I)^-1 v
# (the two are equal for lambda > 0) by Givens QR of a tall matrix, as for n = 3:
#
#   n < 3 ("ls"): A = [J; lambda I_n], (3 + n) x n, and b = [v; 0]: R x = (Q^T b)_1..n,
#                 the least-squares solution of A x = b.
#   n > 3 ("mn"): A = [J^T; lambda I_3], (n + 3) x 3 = Q [R; 0]: then [J lambda I] =
#                 [R^T 0] Q^T and its minimum-norm solution u = Q [R^-T v; 0] has
#                 x = u_1..n (the last 3 entries are lambda y, y = (J J^T + lambda^2 I)^-1 v).
#                 The rotations are kept and applied to [z; 0] in reverse: backward
#                 stable, where forming y = R^-1 R^-T v and J^T y would square
#                 sigma_max / sigma_min in the error (QR of [J; lambda I] itself would
#                 have pivots down to lambda alone: J^T J is singular for n > 3).
#
# With lambda = 0 (r = 1: the regular test holds) both are the regular solution:
# least squares (n < 3) or minimum norm (n > 3) of J x = v, so one solver serves both
# branches.  sigma_min(A)^2 = sigma_min(J)^2 + lambda^2 >= P = min(lambda_max, sigma_d)^2
# with w = 1 (sigma of the regular test <= sigma_min(J); lambda^2 + sigma^2 is linear in
# sigma^2 between lambda_max^2 and sigma_d^2), and every singular value t of J has
# t^2 + lambda^2 >= P, so the exact |x| <= |v| max_t t / (t^2 + lambda^2) <= |v| / sqrt(P)
# and |z| = |R^-T v| <= |v| / sqrt(P).  Rotations: 3 per column (ls), n per column (mn),
# 3 n in all; each column of A keeps its 2-norm, which bounds its entries.

MU_WEDIN = (1 + 5 ** 0.5) / 2  # |B^+ - A^+|_2 <= mu |A^+|_2 |B^+|_2 |B - A|_2, equal ranks

ROTT_C = """/* (a, b) <- (c a - s b, s a + c b): the transpose of kr6x_rot_'s rotation, each rounded
 * once (|c|, |s| <= 2^30, so each exact sum is below 2^30 (|a| + |b|) < 2^62). */
static void kr6x_rott_(int32_t *a, int32_t *b, int32_t c, int32_t s)
{
    const int64_t u = (int64_t)c * *a - (int64_t)s * *b;
    const int64_t v = (int64_t)s * *a + (int64_t)c * *b;
    *a = kr6x_n_(kr6x_rsh_(u, 30));
    *b = kr6x_n_(kr6x_rsh_(v, 30));
}
"""


def sigma_fixed(s) -> float:
    """The fixed variant's lower bound of sigma_min(J) for a 3 x n J from its min(n, 3)
    singular values s (n = 3: 2 |det J| / |J|_F^2; any other n:
    kr6gen.fixedpoint.solve_n, sqrt((m - 1)^(m - 1) prod s_i^2 / (sum s_i^2)^(m - 1)),
    the square of the n = 3 one for m = 3)."""
    s = [float(x) for x in s]
    m = len(s)
    fro2 = sum(x * x for x in s)
    if fro2 <= 0:
        return 0.0
    prod = 1.0
    for x in s:
        prod *= x
    if m == 3:
        return 2.0 * prod / fro2
    c = (m - 1) ** (m - 1) if m > 1 else 1
    return math.sqrt(c * prod * prod / fro2 ** (m - 1))


def make_dls_n(kname: str, n: int, fJ: int, fv: int, vmax: list[float], jmax: list[float],
               sigma_d: float, lambda_max: float, xf: int | None = None) -> Dls:
    """The solve of a 3 x n J (n != 3), regular and damped, as a static C function
    (J, v, w) -> x[n], returning 0 where the regular test holds, else 1 (damped).

    fJ, fv: the formats of J (row-major J[n i + k]) and v; vmax, jmax: |v_i|, |J_ik|
    bounds over the domain; xf: x's format (None: the finest that holds the working
    range).  A first QR with lambda = 0 gives R, and the regular test is evaluated on
    it (|R|_F = |J~ + E|_F and R's singular values are those of J~ + E, E the QR's
    backward error):

        sigma = K prod_j R_jj / |R|_F^(m-1) >= sigma_d,   K = (m - 1)^((m - 1) / 2),

    (kr6gen.fixedpoint.solve_n: a lower bound of sigma_min) in Q1.30 as K prod_j a_j >=
    sigma_d / |R|_F + MARG, a_j = R_jj / |R|_F, |R|_F = isqrt(sum R_ij^2) correctly
    rounded.  Where it holds R solves the regular problem; else r = sigma / sigma_d,
    lambda^2 = w lambda_max^2 (1 - r^2) and the damped system is factored again; with
    w = 1 a pivot below sqrt(P / 2) (cannot happen in a correct computation, see
    make_dls) gives x = 0."""
    if not 1 <= n <= 7 or n == 3:
        raise ValueError(f"make_dls_n: n = {n}")
    mode = "mn" if n > 3 else "ls"
    name = f"kr6x_dls_{kname}_"
    lam2max = lambda_max ** 2
    P = min(lambda_max, sigma_d) ** 2
    if not P > 0:
        raise FixedPointError(f"kernel {kname}: damped least squares needs lambda_max > 0")
    V2 = math.sqrt(sum(v * v for v in vmax))
    Xm = V2 / math.sqrt(P / 2)
    if mode == "ls":
        rows, cols = 3 + n, n
        norms = [math.sqrt(sum(jmax[n * i + j] ** 2 for i in range(3)) + lam2max)
                 for j in range(n)]
    else:
        rows, cols = n + 3, 3
        norms = [math.sqrt(sum(jmax[n * j + k] ** 2 for k in range(n)) + lam2max)
                 for j in range(3)]
    m = cols if mode == "ls" else 3
    K = 2 if m == 3 else 1  # (m - 1)^((m - 1) / 2): 1, 1, 2
    n_rot = 3 * n
    n_pairs = sum(rows - 1 - j for j in range(cols))  # the loop's (j, i) pairs
    slack = max(SLACK, n_pairs)
    CW = max(norms)
    fW = _fmt(2 * (CW * GROW), "the rotated matrix", min(fJ, 30))
    # mn: u = Q [z; 0] holds |z|_2 <= sqrt(3) XMAX in every entry
    um = (math.sqrt(3) if mode == "mn" else 1.0) * Xm * GROW
    fx = _fmt(um + slack * 2.0 ** -31 * 4, "x") if xf is None else xf
    fl = _fmt(lam2max, "lambda^2")
    LM2, _ = quantize(lambda_max ** 2, fl)
    RCHK = max(1, math.floor(math.sqrt(P / 2) * 2 ** fW))
    RMIN = max(1, math.ceil(1024 * (n_rot * (3 * 2.0 ** -30 * CW * 2 ** fW + 1))))
    XMAX = min(2 ** 31 - 1, math.ceil(Xm * 2 ** fx))
    wmax = (CW * GROW + slack * 2.0 ** -fW) * 2 ** fW
    # sigma_d at 2^-fW, rounded up; the test's margin in units of 2^-30 (see test_margin_n)
    SDI = math.ceil(sigma_d * 2 ** fW)
    MARG = 8
    # where the test holds, |R|_F >= sigma_d / (K m^(-m/2) + 2^-27) (K prod a_j <= K
    # m^(-m/2) by AM-GM, sum a_j^2 <= 1): the root's half unit is relatively small
    sf_min = sigma_d * 2 ** fW / (K * m ** (-m / 2) + 2.0 ** -27)
    sd_eff = sigma_d * (1 - (m - 1) / (2 * (sf_min - 1))) * (1 - 2.0 ** -40)
    checks = {
        "W in int32 with a pivot's headroom": 2 * wmax < 2 ** 31,
        "lambda at 2^-fW from lambda^2": 2 * fW - fl >= 0 and lam2max * 4 ** fW < 2 ** 62,
        "J to W": fJ >= fW,
        "sigma_d at 2^-fW": 2 <= SDI < 2 ** 31,
        "the regular pivots above the floor": sd_eff > math.sqrt(P / 2),
    }
    parts = {"P": P, "C_max": CW, "V2": V2, "x_max": Xm, "rcheck": RCHK * 2.0 ** -fW,
             "lambda_max2": lam2max, "mode": mode, "rotations": n_rot, "cols": cols,
             "pairs": n_pairs, "sigma_eff": sd_eff, "m": m, "K": K}
    if mode == "ls":
        fY = _fmt(V2 * GROW, "the rotated right-hand side", min(fv, 30))
        ymax = (V2 * GROW + slack * 2.0 ** -fY) * 2 ** fY
        ky = fW + fx - fY
        checks.update({"y in int32": ymax < 2 ** 31, "v to y": fv >= fY,
                       "numerator terms < 2^61": wmax * XMAX < 2 ** 61
                       and ymax * 2.0 ** ky < 2 ** 61})
        parts["formats"] = {"W": fW, "y": fY, "x": fx, "lambda2": fl}
    else:
        kv = fW + fx - fv
        vint = max(math.ceil(v * 2 ** fv) + 1 for v in vmax)
        umax = (um + slack * 2.0 ** -fx) * 2 ** fx
        checks.update({
            "z numerator terms < 2^61": wmax * XMAX < 2 ** 61 and vint * 2.0 ** kv < 2 ** 61,
            "u = Q [z; 0] in int32": umax < 2 ** 31,
            "shift": abs(kv) <= 62,
        })
        parts["formats"] = {"W": fW, "x": fx, "lambda2": fl}
    bad = [k for k, ok in checks.items() if not ok]
    if bad:
        raise FixedPointError(f"kernel {kname}: least-squares formats out of range: {bad}")
    L = []
    a = L.append
    what = ("Givens QR of [J; lambda I] and of [v; 0], back substitution" if mode == "ls" else
            "Givens QR of [J^T; lambda I] = Q [R; 0], R^T z = v, x = (Q [z; 0])_1..n")
    a(f"/* least squares for {kname} (kr6gen.fixedpoint.dls.make_dls_n, J 3 x {n}): {what};")
    a(" * first with lambda = 0, the regular test on its R; where it fails, again with the")
    a(f" * damping. W in Q{31 - fW}.{fW}, x in Q{31 - fx}.{fx}, each x_k saturated to +-{XMAX} "
      f"(XMAX = {Xm:.4g});")
    a(f" * damped pivots checked >= {RCHK} (sqrt(P/2) = {math.sqrt(P / 2):.4g}). Returns 1 if "
      "damped, else 0. */")
    a(f"static int {name}(const int32_t J[{3 * n}], const int32_t v[3], int32_t w, "
      f"int32_t x[{n}])")
    a("{")
    a("    int64_t n, lam0 = 0;")
    extra = f", y[{rows}]" if mode == "ls" else \
        f", u[{rows}], cs[{n_pairs}], sn[{n_pairs}], sg[3]"
    a(f"    int32_t W[{rows * cols}]{extra}, c, s, wt = w, lw = 0;")
    a("    int i, j, k, pass, damped = 0;" if mode == "ls" else
      "    int i, j, k, t, pass, damped = 0;")
    a(f"    for (i = 0; i < {n}; ++i) {{")
    a("        x[i] = 0;")
    a("    }")
    a("    /* pass 0: lambda = 0 and the regular test; pass 1: the damped system; with w < 1")
    a("     * (ik_newton near convergence) a pivot below the floor, which only w = 1")
    a("     * guarantees, solves it again with w = 1 */")
    a("    for (pass = 0;; ++pass) {")
    a("        int32_t pf;")
    a(f"        /* A and its lambda I (lambda at 2^-{fW}) */")
    a(f"        for (i = 0; i < {rows * cols}; ++i) {{")
    a("            W[i] = 0;")
    a("        }")
    if mode == "ls":
        a("        for (i = 0; i < 3; ++i) {")
        a(f"            for (j = 0; j < {n}; ++j) {{")
        a(f"                W[{n} * i + j] = kr6x_n_({_scale(f'(int64_t)J[{n} * i + j]', fJ, fW)});")
        a("            }")
        a(f"            y[i] = kr6x_n_({_scale('(int64_t)v[i]', fv, fY)});")
        a("        }")
        a(f"        for (j = 0; j < {n}; ++j) {{")
        a(f"            W[{n} * (3 + j) + j] = lw;")
        a("            y[3 + j] = 0;")
        a("        }")
    else:
        a(f"        for (i = 0; i < {n}; ++i) {{")
        a("            for (j = 0; j < 3; ++j) {")
        a(f"                W[3 * i + j] = kr6x_n_({_scale(f'(int64_t)J[{n} * j + i]', fJ, fW)});")
        a("            }")
        a("        }")
        a("        for (j = 0; j < 3; ++j) {")
        a(f"            W[3 * ({n} + j) + j] = lw;")
        a("        }")
        a("        t = 0;")
    a(f"        /* Q^T A: zero column j below the diagonal, rows j+1..{rows - 1}, into row j */")
    a(f"        for (j = 0; j < {cols}; ++j) {{")
    a(f"            for (i = j + 1; i < {rows}; ++i) {{")
    if mode == "mn":
        a("                c = 1073741824; /* kept for Q [z; 0]: the identity where skipped */")
        a("                s = 0;")
    a(f"                if (W[{cols} * i + j] != 0) {{")
    a(f"                    kr6x_givens_(&W[{cols} * j + j], &W[{cols} * i + j], &c, &s);")
    a(f"                    for (k = j + 1; k < {cols}; ++k) {{")
    a(f"                        kr6x_rot_(&W[{cols} * j + k], &W[{cols} * i + k], c, s);")
    a("                    }")
    if mode == "ls":
        a("                    kr6x_rot_(&y[j], &y[i], c, s);")
    a("                }")
    if mode == "mn":
        a("                cs[t] = c;")
        a("                sn[t] = s;")
        a("                ++t;")
    a("            }")
    a("        }")
    a("        /* a pivot no rotation reached (lambda = 0 and zeros below it) keeps its sign:")
    a("         * make it positive by negating its row of R (and of Q^T b, or noting it for z) */")
    a(f"        for (j = 0; j < {cols}; ++j) {{")
    if mode == "mn":
        a("            sg[j] = 1;")
    a(f"            if (W[{cols + 1} * j] < 0) {{")
    a(f"                for (k = j; k < {cols}; ++k) {{")
    a(f"                    W[{cols} * j + k] = -W[{cols} * j + k];")
    a("                }")
    a("                y[j] = -y[j];" if mode == "ls" else "                sg[j] = -1;")
    a("            }")
    a("        }")
    a("        if (pass == 0) {")
    a(f"            /* the regular test K prod a_j >= sigma_d / |R|_F + {MARG} 2^-30, a_j = R_jj / "
      f"|R|_F, in Q1.30 (K = {K}): every R_ij^2 < 2^60, their sum < 2^63 */")
    a("            uint64_t fr = 0;")
    a("            int64_t sf, p = 1073741824, rhs, r = 0;")
    a(f"            for (i = 0; i < {cols}; ++i) {{")
    a(f"                for (j = i; j < {cols}; ++j) {{")
    a(f"                    fr += (uint64_t)((int64_t)W[{cols} * i + j] * W[{cols} * i + j]);")
    a("                }")
    a("            }")
    a("            sf = (int64_t)kr6x_isqrt_(fr);")
    a("            if (sf > 0) {")
    a(f"                for (j = 0; j < {cols}; ++j) {{")
    a(f"                    p = kr6x_rsh_(p * kr6x_div_((int64_t)W[{cols + 1} * j] * INT64_C(1073741824), sf), 30);")
    a("                }")
    if K != 1:
        a(f"                p *= {K};")
    a(f"                rhs = kr6x_div_(INT64_C({SDI}) * INT64_C(1073741824), sf);")
    a(f"                if (p >= rhs + {MARG}) {{")
    a("                    r = 1073741824;")
    a("                } else {")
    a("                    /* r = sigma / sigma_d < 1 + 2^-27: p < rhs + MARG < 2^32 */")
    a("                    r = p >= rhs ? 1073741824 : kr6x_div_(p * INT64_C(1073741824), rhs);")
    a("                    damped = 1;")
    a("                }")
    a("            } else {")
    a("                damped = 1;")
    a("            }")
    a("            if (damped == 0) {")
    a("                if (" + " && ".join(f"W[{cols * j + j}] >= {RCHK}" for j in range(cols)) +
      ") {")
    a("                    break;")
    a("                }")
    a("                return 0; /* x = 0: not in a correct computation (sigma >= sigma_d) */")
    a("            }")
    a("            /* lambda^2 = lambda_max^2 (1 - r^2) at 2^-%d, then times w" % fl)
    a("             * (r <= 2^30, (2^30 - r^2) lambda_max^2 < 2^61) */")
    a(f"            lam0 = kr6x_rsh_((1073741824 - kr6x_rsh_(r * r, 30)) * {LM2}, 30);")
    a(f"            lw = kr6x_n_(kr6x_isqrt_((uint64_t)kr6x_rsh_(lam0 * wt, 30) * UINT64_C({2 ** (2 * fW - fl)})));")
    a("            continue;")
    a("        }")
    a("        /* the pivots' floor: with w = 1 the proven sqrt(P / 2); with w < 1 half of")
    a("         * lambda (sigma_min(A) >= lambda), but not below the rotations' noise */")
    a(f"        pf = wt >= 1073741824 ? {RCHK} : (lw / 2 > {RMIN} ? lw / 2 : {RMIN});")
    piv = " && ".join(f"W[{cols * j + j}] >= pf" for j in range(cols))
    a(f"        if ({piv}) {{")
    a("            break;")
    a("        }")
    a("        if (wt >= 1073741824) {")
    a("            return 1; /* x = 0 */")
    a("        }")
    a("        wt = 1073741824;")
    a(f"        lw = kr6x_n_(kr6x_isqrt_((uint64_t)lam0 * UINT64_C({2 ** (2 * fW - fl)})));")
    a("    }")

    def up(expr: str, k: int) -> str:
        return f"(int64_t){expr}" if k == 0 else (
            f"(int64_t){expr} * INT64_C({2 ** k})" if k > 0 else f"kr6x_rsh_((int64_t){expr}, {-k})")

    if mode == "ls":
        a(f"    /* R x = y: numerators at 2^-{fW + fx} (terms < 2^61), quotients rounded once to "
          f"2^-{fx} */")
        for j in reversed(range(n)):
            terms = "".join(f" - (int64_t)W[{n * j + k}] * x[{k}]" for k in range(j + 1, n))
            a(f"    n = {up(f'y[{j}]', ky)}{terms};")
            a(f"    x[{j}] = kr6x_n_(kr6x_satx_(kr6x_div_(n, W[{n * j + j}]), {XMAX}));")
    else:
        a(f"    /* R^T z = v into u[0..2]: numerators at 2^-{fW + fx} (terms < 2^61), each z_j "
          f"rounded once to 2^-{fx}, saturated to +-{XMAX} */")
        for j in range(3):
            terms = "".join(f" - (int64_t)W[{3 * k + j}] * u[{k}]" for k in range(j))
            a(f"    n = {up(f'v[{j}]', kv)}{terms};")
            a(f"    u[{j}] = kr6x_n_(kr6x_satx_(kr6x_div_(n, W[{4 * j}]), {XMAX}));")
        a("    /* z = D z' for the rows of R made positive above (R = D R', (D R')^T z' = v) */")
        a("    for (j = 0; j < 3; ++j) {")
        a("        u[j] = sg[j] < 0 ? -u[j] : u[j];")
        a("    }")
        a(f"    for (i = 3; i < {rows}; ++i) {{")
        a("        u[i] = 0;")
        a("    }")
        a("    /* u = Q [z; 0]: the rotations' transposes in reverse order */")
        a("    for (j = 2; j >= 0; --j) {")
        a(f"        for (i = {rows - 1}; i > j; --i) {{")
        a("            --t;")
        a("            kr6x_rott_(&u[j], &u[i], cs[t], sn[t]);")
        a("        }")
        a("    }")
        a(f"    for (k = 0; k < {n}; ++k) {{")
        a(f"        x[k] = kr6x_n_(kr6x_satx_(u[k], {XMAX}));")
        a("    }")
    a("    return damped;")
    a("}")
    return Dls(name, L, fx, XMAX * 2.0 ** -fx, P, parts)


def regular_bound_n(dls: Dls, n: int, eJ: float) -> tuple[float, float]:
    # the bound at the v box's largest |v|_2 = V2: affine_bound_n's A V2 + B
    """(a bound on |x~ - x|_2 for make_dls_n's result x~ where the regular test holds, s)
    with x = J^+ v the exact regular solution of the exact J (least squares for n < 3,
    minimum norm for n > 3) and s <= sigma_min(J) proven there.

    The computed R is the exact QR factor of B = [J; 0] + E (ls) or of B^T = [J^T; 0] + E
    (mn), E the Frobenius sum of J~ - J (eJ), of J~'s rounding into the working format
    and of every rotation's backward error: a
    computed rotation is within 3 2^-30 of an exact one on the pair of rows (of norm at
    most |A|_F) plus two units per entry.  The test on R proves sigma_min(B) >= sigma_eff
    (make_dls_n), so sigma_min(J) >= s = sigma_eff - |E|.  x~ is then the exact
    least-squares (ls) or minimum-norm (mn) solution of B x = b + d, d the rounding of the
    right-hand side (ls: its rotations and conversion; both: each quotient's rounding
    times its pivot; for mn the rotations Q [z; 0] applied afterwards are charged to x
    directly).  With Wedin's theorem, |B^+ - A^+| <= mu |A^+| |B^+| |E|, |A^+| <= 1 / s
    and |B^+| <= 1 / (s - |E|):  |x~ - x| <= mu |E| |v| / (s (s - |E|)) + |d| / (s - |E|)
    (+ mn's application error)."""
    p = dls.parts
    fm = p["formats"]
    C, V2, cols = p["C_max"] * GROW, p["V2"], p["cols"]
    AF = math.sqrt(cols) * C
    pairs = p["pairs"]
    # J~'s error, its rounding into W (half a unit of each of the 3 n entries) and the
    # rotations' backward error
    E = eJ + math.sqrt(3 * n) * 2.0 ** -(fm["W"] + 1) + \
        pairs * (3 * 2.0 ** -30 * AF + 2 * math.sqrt(cols) * 2.0 ** -fm["W"])
    s = p["sigma_eff"] - E
    if not E < s / 2:
        raise FixedPointError(f"the regular branch's backward error {E:.3g} is not below half "
                              f"of sigma_min(J) >= {s:.3g}")
    A, B = affine_bound_n(p, n, E, s)
    return (A * V2 + B) * (1 + 2.0 ** -30), s


def affine_bound_n(p: dict, n: int, E: float, s: float) -> tuple[float, float]:
    """(A, B) with |x~ - x|_2 <= A |v|_2 + B for every |v|_2 <= V2 (regular_bound_n's
    terms, split by their factor |v|): E the backward error, s <= sigma_min(J)."""
    fm = p["formats"]
    C, pairs = p["C_max"] * GROW, p["pairs"]
    ux = 2.0 ** -fm["x"]
    A = MU_WEDIN * E / (s * (s - E))
    if p["mode"] == "ls":
        uy = 2.0 ** -fm["y"]
        A += pairs * 3 * 2.0 ** -30 / (s - E)
        B = (pairs * 2 * uy + math.sqrt(3) * uy + math.sqrt(n) * (C * ux + 2 * uy)) / (s - E)
        return A, B
    d = math.sqrt(3) * (C + 1) * ux
    # the application of Q: 3 2^-30 |u| per pair, |u| <= (|v| + d) / (s - E)
    A += pairs * 3 * 2.0 ** -30 / (s - E)
    B = d / (s - E) + pairs * (3 * 2.0 ** -30 * d / (s - E) + 2 * ux)
    return A, B
