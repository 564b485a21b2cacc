"""Status paths no other test reaches, for the f64 and f32 variants of generated/.

(a) KR6_E_NOT_PD. kr6_forward_dynamics solves D qdd = b by an L diag(d) L^T
    block (kernels.ldl_block, printed into the function) and tests its pivots
    d_i against the threshold its comment states (d_0 > 0, d_i > C D_ii); no
    finite input makes that fail (D(q) is positive definite with a margin). So a
    temporary copy of kr6.c hands the solve chosen matrices: right before the
    solve block a hook replaces A (D's packed lower triangle) and b when told
    to. With it: zero, negative and small pivots (at or below C a_ii) return
    KR6_E_NOT_PD with qdd = 0, whatever the scale of A; positive definite
    systems return KR6_OK with the solution within the bound derived below; and
    the untouched path (hook off) its usual KR6_OK.

(b) kr6_ik_newton with a non-finite tol (NaN, +Inf, -Inf), tol < 0 or max_iter < 0
    returns KR6_E_INPUT with the outputs its header documents (q = q_init, or 0
    when q_init is not finite; *iterations = 0), checked on sentinel-filled output
    buffers; tol = +-0 and max_iter = 0 are valid and must not be refused.

Status values are read from each variant's header, the pivot threshold from
the comment above the pivot test in kr6.c.
"""

from __future__ import annotations

import itertools
import math
import os
import re
from fractions import Fraction

import cffi
import numpy as np
import pytest

from kr6gen.codegen.variants import VARIANTS
from kr6gen.reporting.cvariant import status_names
from kr6gen.verify.build import load_module, prototypes

from conftest import GENERATED

_count = itertools.count()
NP = {"f64": np.float64, "f32": np.float32}


def header(variant: str) -> str:
    return (GENERATED / variant / "kr6.h").read_text()


def status(variant: str, name: str) -> int:
    """The value the variant's header #defines for KR6_<name>."""
    values = {n: v for v, n in status_names(header(variant), "kr6_").items()}
    return values[name]


def returns_of(doc: str) -> list[str]:
    """The status names of a header comment's 'returns KR6_A, KR6_B' line."""
    m = re.search(r"returns (KR6_\w+(?:, KR6_\w+)*)", doc)
    assert m, doc
    return m.group(1).split(", ")


def doc_of(text: str, marker: str) -> str:
    """The /* ... */ comment that ends right before `marker`, its lines joined."""
    end = text.index(marker)
    start = text.rindex("/*", 0, end)
    body = text[start + 2:text.index("*/", start)]
    return " ".join(ln.strip().lstrip("*").strip() for ln in body.splitlines()).strip()


PIVOT_TEST = re.compile(r"D positive definite to working precision: d_0 > 0, d_i > "
                        r"([0-9.eE+-]+)F? D_ii")


def pivot_threshold(variant: str) -> float:
    """C of the forward dynamics' pivot test 'd_0 > 0, d_i > C D_ii' (its comment)."""
    m = PIVOT_TEST.search((GENERATED / variant / "kr6.c").read_text())
    assert m, "the forward dynamics' pivot test comment"
    return float(m.group(1))


def _module(variant: str, source: str, cdef: str, tmp):
    ffi = cffi.FFI()
    ffi.cdef(cdef)
    name = f"_kr6test_status_{variant}_{os.getpid()}_{next(_count)}"
    # -O1 keeps the compile short; no FMA contraction, as every build of the kernels
    ffi.set_source(name, source, include_dirs=[str(tmp), str(GENERATED / variant)],
                   libraries=["m"], extra_compile_args=["-O1", "-ffp-contract=off"])
    mod = load_module(ffi, name, tmp)
    return mod.lib, mod.ffi


@pytest.fixture(scope="module", params=list(NP))
def fd_hooked(request, tmp_path_factory):
    """(variant, lib, ffi) of a copy of kr6.c in which kr6_forward_dynamics's solve
    block reads A and b from t_set's arrays while the hook is on."""
    v = request.param
    ct = VARIANTS[v].ctype
    src = (GENERATED / v / "kr6.c").read_text()
    start = src.index("\nint kr6_forward_dynamics(")
    mark = src.index("/* D qdd = b by L diag(d) L^T", start)
    line = src.rindex("\n", 0, mark) + 1
    assert src.count("/* D qdd = b by L diag(d) L^T") == 1
    hook = ("    if (kr6g_on_) {\n        int r_;\n"
            "        for (r_ = 0; r_ < 6; ++r_) {\n            A[r_] = kr6g_A_[r_];\n        }\n"
            "        for (r_ = 0; r_ < 3; ++r_) {\n            b[r_] = kr6g_b_[r_];\n        }\n"
            "    }\n")
    glob = f"\nstatic int kr6g_on_ = 0;\nstatic {ct} kr6g_A_[6], kr6g_b_[3];\n"
    # the hook goes before the solve's own block (a statement list: C89 allows it there)
    block = src.rindex("    {\n", 0, mark)
    tmp = tmp_path_factory.mktemp(f"fd-{v}")
    (tmp / "kr6_hooked.c").write_text(src[:start] + glob + src[start:block] + hook
                                      + src[block:])
    source = ('#include "kr6_hooked.c"\n'
              f"void t_set(int on, const {ct} A[6], const {ct} b[3])\n"
              "{ int i; kr6g_on_ = on; for (i = 0; i < 6; ++i) kr6g_A_[i] = A[i];"
              " for (i = 0; i < 3; ++i) kr6g_b_[i] = b[i]; }\n")
    lib, ffi = _module(v, source, prototypes(header(v)) +
                       f"\nvoid t_set(int on, const {ct} A[6], const {ct} b[3]);", tmp)
    return v, lib, ffi


Q0, QD0, TAU0 = [0.3, -0.5, 1.1], [0.2, -0.1, 0.4], [10.0, -50.0, 5.0]


def call_solve(fd_hooked, A, b):
    """kr6_forward_dynamics with its solve handed A, b: (status, qdd)."""
    v, lib, ffi = fd_hooked
    ct = VARIANTS[v].ctype
    lib.t_set(1, ffi.new(f"{ct}[6]", [float(a) for a in A]), ffi.new(f"{ct}[3]", [float(c) for c in b]))
    x = ffi.new(f"{ct}[3]", [7.0, 7.0, 7.0])  # sentinel: every path must overwrite it
    st = lib.kr6_forward_dynamics(ffi.new(f"{ct}[3]", Q0), ffi.new(f"{ct}[3]", QD0),
                                  ffi.new(f"{ct}[3]", TAU0), x)
    lib.t_set(0, ffi.new(f"{ct}[6]"), ffi.new(f"{ct}[3]"))
    return st, np.array(list(x))


def packed(M) -> list:
    """[a00, a10, a11, a20, a21, a22]: D's packed lower triangle, row by row."""
    return [M[0][0], M[1][0], M[1][1], M[2][0], M[2][1], M[2][2]]


def full(A) -> list:
    a00, a10, a11, a20, a21, a22 = A
    return [[a00, a10, a20], [a10, a11, a21], [a20, a21, a22]]


def exact_solve(A, b) -> list[Fraction]:
    """A^-1 b in rational arithmetic (Gauss-Jordan on the exact binary values)."""
    M = [[Fraction(float(a)) for a in row] + [Fraction(float(c))]
         for row, c in zip(full(A), b)]
    for i in range(3):
        p = next(r for r in range(i, 3) if M[r][i] != 0)
        M[i], M[p] = M[p], M[i]
        for r in range(3):
            if r != i:
                f = M[r][i] / M[i][i]
                M[r] = [a - f * c for a, c in zip(M[r], M[i])]
    return [M[i][3] / M[i][i] for i in range(3)]


def frobenius_condition(A) -> float:
    """|A|_F |A^-1|_F >= kappa_2(A), A^-1 exact (rational), rounded once each."""
    F = full(A)
    inv = [exact_solve(A, e) for e in np.eye(3)]  # columns of A^-1
    nA = math.sqrt(sum(float(a) ** 2 for row in F for a in row))
    nI = math.sqrt(sum(float(c) ** 2 for col in inv for c in col))
    return nA * nI


def solve_bound(variant: str, A, x_hat) -> float:
    """Bound on |x_hat - A^-1 b|_2 for the solve block's operations, unit roundoff u
    of the variant, gamma_k = k u / (1 - k u).  Each computed quantity is one
    rounding per operation, as in kr6.c (w_ij = A_ij - sum l_ik w_jk, l_ij = w_ij /
    d_j, d_i = A_ii - sum w_ik l_ik): the factorization gives L D L^T = A + dA1 with
    |dA1| <= gamma_3 |L||D||L^T| (each entry of A is the sum of at most 3 terms, each
    carrying at most 3 rounding factors), the forward substitution (L + dL) y = b
    with |dL| <= gamma_2 |L|, and x_i = y_i / d_i - sum_j l_ji x_j gives
    (D L^T + dU) x = y with |dU| <= gamma_3 |D||L^T|; so (A + dA) x = b with
    |dA| <= (3 gamma_3 + gamma_3^2) |L||D||L^T| (the form of Higham, Accuracy and
    Stability of Numerical Algorithms, Thm 9.4, for LU).  With R = D^1/2 L^T,
    || |R^T||R| ||_2 <= 3 |R|_2^2 and |R|_2^2 = |A + dA1|_2 <= |A|_2 / (1 - 3 gamma_3),
    hence |x_hat - x| <= |A^-1| |dA| |x_hat| <= kappa_2(A) 3 (3 gamma_3 + gamma_3^2)
    / (1 - 3 gamma_3) |x_hat|, kappa_2 bounded by the Frobenius norms.  Times 1.01
    for the rounding of this computation in double."""
    u = float(np.finfo(NP[variant]).eps) / 2
    g3 = 3 * u / (1 - 3 * u)
    return (1.01 * 3 * (3 * g3 + g3 * g3) / (1 - 3 * g3) * frobenius_condition(A)
            * float(np.linalg.norm(x_hat)))


def rounded(variant, A):
    """A's entries as the variant's type holds them, exactly."""
    return [float(NP[variant](a)) for a in A]


def _near(variant, C, factor):
    """1 + delta in the variant's type with delta = (1 + delta) - 1 exact, delta ~ factor C."""
    one_plus = NP[variant](1 + factor * C)
    return float(one_plus), float(one_plus) - 1.0


SCALES = (2.0 ** -30, 1.0, 2.0 ** 30)  # powers of two: scaling is exact


def test_pivot_test_is_documented(fd_hooked):
    """The comment states a relative threshold this test can use, the header the status."""
    v = fd_hooked[0]
    C = pivot_threshold(v)
    u = float(np.finfo(NP[v]).eps) / 2
    assert u < C < 1e-3  # a relative pivot threshold: above rounding, far below 1
    ct = VARIANTS[v].ctype
    doc = doc_of(header(v), f"int kr6_forward_dynamics(const {ct}")
    assert "Errors (qdd = 0): E_NOT_PD if D is not positive definite" in doc
    assert "KR6_E_NOT_PD" in returns_of(doc)


@pytest.mark.parametrize("s", SCALES)
def test_solve_rejects_zero_negative_and_small_pivots(fd_hooked, s):
    v = fd_hooked[0]
    C = pivot_threshold(v)
    lo, d_lo = _near(v, C, 0.5)  # a pivot at half the threshold
    assert 0 < d_lo <= 0.6 * C * lo  # clearly at or below C a_ii: must fail
    b = [1.0, -2.0, 0.5]
    cases = {
        # d0 = a00 = 0; d1 = a11 - a10^2 / a00 = 0; d2 = a22 - a21^2 / a11 = 0 (all exact)
        "zero d0": [0, 0, 1, 0, 0, 1],
        "zero d1": [1, 1, 1, 0, 0, 1],
        "zero d2": [1, 0, 1, 0, 1, 1],
        # d0 = -1; d1 = 1 - 4 = -3; d2 = 1 - 1 - 1 = -1
        "negative d0": [-1, 0, 1, 0, 0, 1],
        "negative d1": [1, 2, 1, 0, 0, 1],
        "negative d2": [1, 0, 1, 1, 1, 1],
        # d1 = a11 - a10 l10 = delta exactly (Sterbenz), a11 = 1 + delta
        "small d1": [1, 1, lo, 0, 0, 1],
        # d2 = a22 - w21 l21 = delta exactly, a22 = 1 + delta
        "small d2": [1, 0, 1, 0, 1, lo],
    }
    for name, A in cases.items():
        A = rounded(v, [s * a for a in A])
        st, x = call_solve(fd_hooked, A, b)
        assert st == status(v, "E_NOT_PD"), (v, s, name, st)
        assert np.array_equal(x, np.zeros(3)), (v, s, name, x)


def test_solve_is_accurate_on_positive_definite_systems(fd_hooked):
    """KR6_OK and the solution within solve_bound of the exact one (rational
    arithmetic on the same binary inputs): well-conditioned random matrices at
    three scales (the threshold is relative: a11 = 2^-30 must pass), and pivots at
    twice the threshold, the closest the comment lets pass."""
    v = fd_hooked[0]
    C = pivot_threshold(v)
    rng = np.random.default_rng(20240611)
    systems = []
    for s in SCALES:
        for _ in range(60):
            B = rng.uniform(-1, 1, (3, 3))
            M = B @ B.T + 0.05 * np.eye(3)  # lambda_min >= 0.05: SPD with a margin
            systems.append((rounded(v, [s * a for a in packed(M)]),
                            rounded(v, rng.uniform(-1, 1, 3))))
        hi, d_hi = _near(v, C, 2.0)
        assert d_hi >= 1.9 * C * hi  # clearly above C a_ii: must pass
        systems.append((rounded(v, [s * a for a in (1, 1, hi, 0, 0, 1)]), [1.0, -2.0, 0.5]))
        systems.append((rounded(v, [s * a for a in (1, 0, 1, 0, 1, hi)]), [1.0, -2.0, 0.5]))
    worst = 0.0
    for A, b in systems:  # positive definite: exact pivots > 0 by construction
        st, x = call_solve(fd_hooked, A, b)
        assert st == status(v, "OK"), (v, A, st)
        assert np.all(np.isfinite(x))
        err = math.sqrt(sum(float((Fraction(float(a)) - e) ** 2)
                            for a, e in zip(x, exact_solve(A, b))))
        bound = solve_bound(v, A, x)
        assert err <= bound, (v, A, b, err, bound)
        worst = max(worst, err / bound)
    print(f"{v} forward dynamics' solve: worst |x - A^-1 b| / bound {worst:.3g} over "
          f"{len(systems)} systems")


def test_forward_dynamics_unhooked_path_is_ok(fd_hooked):
    """With the hook off, the copy computes what generated/ computes: KR6_OK."""
    v, lib, ffi = fd_hooked
    ct = VARIANTS[v].ctype
    qdd = ffi.new(f"{ct}[3]", [7.0, 7.0, 7.0])
    st = lib.kr6_forward_dynamics(ffi.new(f"{ct}[3]", Q0), ffi.new(f"{ct}[3]", QD0),
                                  ffi.new(f"{ct}[3]", TAU0), qdd)
    assert st == status(v, "OK") and all(math.isfinite(a) and a != 7.0 for a in qdd)


# -- (b) kr6_ik_newton: invalid tol and max_iter -------------------------------------


@pytest.fixture(params=list(NP))
def newton(request):
    """(variant, CKernels) of generated/<variant> (the session's c64 / c32)."""
    return request.param, request.getfixturevalue({"f64": "c64", "f32": "c32"}[request.param])


def call_newton(ck, target, q_init, tol, max_iter):
    """kr6_ik_newton on sentinel-filled outputs: (status, q, iterations)."""
    q = ck.ffi.new(f"{ck.v.ctype}[3]", [7.0, 7.0, 7.0])
    it = ck.ffi.new("int *", -777)
    st = ck.fn("ik_newton")(ck.arr(target), ck.arr(q_init), tol, max_iter, q, it)
    return st, np.array(list(q)), it[0]


def test_ik_newton_documents_its_input_errors(newton):
    v, _ = newton
    ct = VARIANTS[v].ctype
    doc = doc_of(header(v), f"int kr6_ik_newton(const {ct}")
    assert ("E_INPUT (q = q_init, or 0 when q_init is not finite; *iterations = 0) for a "
            "non-finite target or tol, tol < 0 or max_iter < 0.") in doc
    assert "KR6_E_INPUT" in returns_of(doc)


def test_ik_newton_invalid_tol_or_max_iter_is_e_input(newton):
    v, ck = newton
    dt = NP[v]
    e_input = status(v, "E_INPUT")
    target = [0.9, 0.2, 1.1]
    q_init = [float(dt(a)) for a in (0.1, 0.2, 0.3)]  # what the kernel receives
    good_tol = float(dt(1e-6))
    bad = [(math.nan, 30), (math.inf, 30), (-math.inf, 30), (-1.0, 30),
           (float(np.nextafter(dt(0), dt(-1))), 30),  # the negative number closest to 0
           (good_tol, -1), (good_tol, -2 ** 31), (math.nan, -1)]
    for tol, max_iter in bad:
        st, q, it = call_newton(ck, target, q_init, tol, max_iter)
        assert st == e_input, (v, tol, max_iter, st)
        assert it == 0 and list(q) == q_init, (v, tol, max_iter, q, it)
        # a non-finite q_init as well: q = 0
        st, q, it = call_newton(ck, target, [0.1, math.inf, 0.3], tol, max_iter)
        assert st == e_input and it == 0 and list(q) == [0.0, 0.0, 0.0], (v, tol, max_iter)
    # the edges that are valid: tol = +0 and -0 (not < 0), max_iter = 0 (no step)
    for tol in (0.0, -0.0):
        st, q, it = call_newton(ck, target, q_init, tol, 0)
        assert st in (status(v, "OK"), status(v, "E_NOT_CONVERGED")), (v, tol, st)
        assert it == 0 and list(q) == q_init
