"""The fixed-point solve of a 3 x n Jacobian (n != 3): the regular test's bound and the
solver's proofs of its integer sizes (kr6gen.fixedpoint.dls.make_dls_n).  The
compiled kernels of every test arm are checked against Pinocchio by
tests/test_arms.py::test_fixed_solves_against_pinocchio."""

from __future__ import annotations

import numpy as np
import pytest

from kr6gen.fixedpoint.analysis import FixedPointError
from kr6gen.fixedpoint.dls import make_dls_n, regular_bound_n, sigma_fixed


@pytest.mark.parametrize("m", [1, 2, 3])
def test_sigma_fixed_is_a_lower_bound_of_sigma_min(m):
    """sigma_fixed = K prod s_i / |s|^(m-1) never exceeds the smallest singular value
    (AM-GM on the m - 1 others), is exact for m = 1, tight when the others are equal and
    large against sigma_min, and for m = 3 is the n = 3 test 2 |det| / |J|_F^2."""
    rng = np.random.default_rng(1)
    for _ in range(2000):
        s = np.sort(10.0 ** rng.uniform(-6, 2, m))[::-1]
        b = sigma_fixed(s)
        # the product and sums of m positive doubles: a few ulps of rounding
        assert b <= s[-1] * (1 + 1e-14), (s, b)
    assert sigma_fixed([0.3]) == 0.3
    s = [2.0, 2.0, 1e-4]
    assert sigma_fixed(s) == pytest.approx(2 * 2.0 * 2.0 * 1e-4 / (8 + 1e-8), rel=1e-15)
    assert sigma_fixed([5.0, 5.0, 1e-3]) == pytest.approx(1e-3, rel=1e-6)
    assert sigma_fixed([5.0, 1e-3]) == pytest.approx(1e-3, rel=1e-6)


def _dls(n, jmax=0.5, vmax=1.0, fJ=29, fv=29):
    return make_dls_n("joint_velocity", n, fJ, fv, [vmax] * 3, [jmax] * (3 * n), 0.02, 0.02)


@pytest.mark.parametrize("n", [1, 2, 4, 5, 6, 7])
def test_solver_sizes_and_regular_bound(n):
    """Every n gets a solver whose regular pivots lie above the damped floor and whose
    regular bound is finite; the bound grows as the proven sigma_min falls."""
    d = _dls(n)
    assert d.parts["mode"] == ("mn" if n > 3 else "ls")
    assert d.parts["sigma_eff"] > np.sqrt(d.P / 2)
    b, s = regular_bound_n(d, n, 1e-9)
    assert 0 < b < 1e-2 and 0.0199 < s <= 0.02
    b2, _ = regular_bound_n(d, n, 1e-6)  # a coarser J: a larger backward error
    assert b2 > b


def test_solver_refuses_what_int32_cannot_hold():
    """A Jacobian whose entries reach 2^30 (a 1000 km arm) leaves no format for the
    working matrix: the kernel is refused with the reason, not generated."""
    with pytest.raises(FixedPointError, match="needs more than 32 bits|out of range"):
        _dls(6, jmax=2.0 ** 30, fJ=0)
    with pytest.raises(ValueError):
        _dls(3)  # n = 3 is kr6gen.fixedpoint.dls.make_dls's
