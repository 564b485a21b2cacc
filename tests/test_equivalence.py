"""Every compiled kernel against the interpreter (CasADi), per variant.

The tolerances are the ones kr6gen.verify.check derives: running error bounds
of both evaluations for expression kernels; FK residuals for the IK kernels."""

from __future__ import annotations

import pytest

from kr6gen.codegen.variants import VARIANTS
from kr6gen.verify.checks import check_all


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_every_kernel_matches_the_interpreter(ks, compiled, variant):
    lib, ffi = compiled[variant]
    rows = check_all(ks, VARIANTS[variant], lib, ffi, n=300)
    names = {r.kernel for r in rows}
    assert {k.name for k in ks.kernels} == names
    bad = [r for r in rows if not r.ok]
    assert not bad, bad
    # the bounds are not vacuous: every expression kernel's error uses a visible
    # part of its bound somewhere on the sample set
    for r in rows:
        if "running error bound" in r.tol_text:
            assert r.worst_ratio > 1e-3, r
