"""The DAMPED test of kr6_joint_velocity and kr6_ik_newton: one definition.

Each variant damps the solve J x = v where a lower bound sigma of the
smallest singular value sigma_3 of J falls below sigma_d (the model file's
ik_newton.sigma_damping):

    f64, f32  sigma = |det J| / |adj J|_F
              (templates/helpers.c.j2's kr6_dls_: det^2 >= sigma_d^2 |adj J|_F^2)
    fixed     sigma = 2 |det J| / |J|_F^2
              (kr6gen/fixedpoint/dls.py: 2 |det J| >= sigma_d |J|_F^2)

In J's singular values sigma_1 >= sigma_2 >= sigma_3, |det J| = sigma_1 sigma_2
sigma_3, |adj J|_F^2 = (sigma_1 sigma_2)^2 + (sigma_1 sigma_3)^2 + (sigma_2
sigma_3)^2 and |J|_F^2 = sigma_1^2 + sigma_2^2 + sigma_3^2, so

    |det J| / |adj J|_F = sigma_3 / sqrt(1 + (sigma_3 / sigma_2)^2 + (sigma_3 / sigma_1)^2),

within a factor 1 - (sigma_3 / sigma_2)^2 / 2 of sigma_3 when J is near
singular: the damped set is the near-singular one. 2 |det J| / |J|_F^2 is
about 2 (sigma_2 / sigma_1) sigma_3 there, loose when sigma_2 is well below
sigma_1 (the wrist centre near the base axis).

`sigma_bound` computes these from the singular values (an SVD), not from the
C's adjugate and determinant: an oracle independent of the code it checks.
tests/test_damping.py holds the kernels' DAMPED flags to it; the golden
vectors, `kr6gen check` and the report's trajectory (its "kernel's bound on
sigma_min" column) take it from here.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np

# the test as the headers and the report state it, per variant (3 x 3 J)
TEXT = {"f64": "|det J| / |adj J|_F", "f32": "|det J| / |adj J|_F",
        "fixed": "2 |det J| / |J|_F^2"}
# a 3 x n J with n != 3 (kr6gen.derive.linalg): G = J J^T (n > 3) or J^T J (n < 3),
# sigma = sqrt(det G / |adj G|_F); in J's m = min(n, 3) singular values
# det G / |adj G|_F = 1 / sqrt(sum_i sigma_i^-4), so sigma = (sum_i sigma_i^-4)^(-1/4)
TEXT_GRAM = "sqrt(det G / |adj G|_F), G = J J^T (n > 3) or J^T J (n < 3)"


def text(variant: str, n: int = 3) -> str:
    """The test as the header states it for an n-joint arm."""
    return TEXT[variant] if n == 3 else TEXT_GRAM


def singular_values(J, exact: bool = False) -> np.ndarray:
    """J's singular values, descending. exact: from mpmath at 30 digits, the same
    bits on every machine (the golden vectors' choices); else numpy's SVD."""
    J = np.asarray(J, dtype=float)
    J = J.reshape(3, -1) if J.ndim == 1 else J
    if not exact:
        return np.linalg.svd(J, compute_uv=False)
    with mpmath.workdps(30):
        sv = mpmath.svd_r(mpmath.matrix(J.tolist()), compute_uv=False)
        return np.array(sorted((float(x) for x in sv), reverse=True))


def bound_from_singular_values(s, variant: str) -> float:
    """The variant's lower bound on sigma_min (module docstring), from J's singular
    values s: three of a 3 x 3 J; else min(n, 3) of a 3 x n J (the Gram form, every
    variant that has one)."""
    s = [float(x) for x in s]
    if len(s) != 3 or variant == "gram":
        if min(s) <= 0:
            return 0.0
        return sum(x ** -4 for x in s) ** -0.25
    s1, s2, s3 = s
    if variant == "fixed":
        fro2 = s1 * s1 + s2 * s2 + s3 * s3
        return 2.0 * s1 * s2 * s3 / fro2 if fro2 > 0 else 0.0
    if variant not in TEXT:
        raise ValueError(f"no DAMPED test for variant {variant!r}")
    adj = math.sqrt((s1 * s2) ** 2 + (s1 * s3) ** 2 + (s2 * s3) ** 2)
    return s1 * s2 * s3 / adj if adj > 0 else 0.0


def sigma_bound(J, variant: str, exact: bool = False) -> float:
    """The lower bound on sigma_min(J) whose falling below sigma_d makes the
    variant damp (module docstring); J 3 x n (flat row-major of 3 n entries, or 3 x n)."""
    J = np.asarray(J, dtype=float)
    J = J.reshape(3, -1) if J.ndim == 1 else J
    s = singular_values(J, exact)
    if J.shape[1] != 3 and variant == "fixed":  # the fixed variant's test on its QR's R
        from ..fixedpoint.dls import sigma_fixed

        return float(sigma_fixed(s))
    return bound_from_singular_values(s, variant if J.shape[1] == 3 else "gram")


def damped(J, variant: str, sigma_d: float, exact: bool = False) -> bool:
    """Whether the variant's test, in exact arithmetic, damps at J."""
    return sigma_bound(J, variant, exact) < sigma_d


def bound_mp(J) -> "mpmath.mpf":
    """The same lower bound (f64, f32) from J's entries, at mpmath's working
    precision: |det J| / |adj J|_F for a 3 x 3 J, sqrt(det G / |adj G|_F) for
    any other 3 x n (G = J J^T for n > 3, J^T J for n < 3), with J a 3 x n
    mpmath matrix (or rows of numbers).  Cheaper than an SVD: the objective of
    the golden vectors' search for near-singular configurations
    (kr6gen.verify.cases.near_singular), whose results are judged by
    sigma_bound."""
    J = mpmath.matrix(J)
    n = J.cols
    if n == 3:
        C = [[J[(i + 1) % 3, (k + 1) % 3] * J[(i + 2) % 3, (k + 2) % 3]
              - J[(i + 1) % 3, (k + 2) % 3] * J[(i + 2) % 3, (k + 1) % 3]
              for k in range(3)] for i in range(3)]
        det = mpmath.fsum(J[0, k] * C[0][k] for k in range(3))
        adj = mpmath.sqrt(mpmath.fsum(c * c for row in C for c in row))
        return abs(det) / adj if adj > 0 else mpmath.mpf(0)
    G = J * J.T if n > 3 else J.T * J
    m = G.rows
    if m == 1:
        return mpmath.sqrt(G[0, 0])
    if m == 2:
        det = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
        adj2 = G[0, 0] ** 2 + G[1, 1] ** 2 + 2 * G[0, 1] ** 2
    else:
        C = [[G[(i + 1) % 3, (k + 1) % 3] * G[(i + 2) % 3, (k + 2) % 3]
              - G[(i + 1) % 3, (k + 2) % 3] * G[(i + 2) % 3, (k + 1) % 3]
              for k in range(3)] for i in range(3)]
        det = mpmath.fsum(G[0, k] * C[0][k] for k in range(3))
        adj2 = mpmath.fsum(c * c for row in C for c in row)
    if not (det > 0 and adj2 > 0):
        return mpmath.mpf(0)
    return mpmath.sqrt(det / mpmath.sqrt(adj2))
