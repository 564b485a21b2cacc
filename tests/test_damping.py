"""One definition of the DAMPED test (kr6gen.verify.damping), tied to the kernels.

The oracle computes each variant's lower bound on sigma_min(J) from J's singular
values; the kernels compute it from J's adjugate and determinant (f64, f32) or
its Frobenius norm (fixed). On the kernels' own J, the kernels' DAMPED flag must
be the oracle's verdict wherever the bound is not within the kernels' rounding
of sigma_d. The report's trajectory (its "kernel's bound on sigma_min" column
and the DAMPED stretches it describes) takes the bound from the oracle and the
flags from the kernels: they must agree sample by sample, and the headers
state the same test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from kr6gen.codegen.variants import VARIANTS
from kr6gen.verify import cases, damping

from conftest import GENERATED

DAMPED = 8


def singular_sweep(model, geo, n: int = 400) -> np.ndarray:
    """Joint angles whose sigma_min(J) crosses sigma_d: the elbow swept through the
    stretched arm (t2 = 0) and the wrist centre through the base axis, plus uniform
    samples."""
    rng = np.random.default_rng(41)
    out = [cases.joint_samples(model, n, seed=42)]
    for base in cases.singular_configs(model, geo):
        # sigma_min grows about linearly off the singularity: a few hundredths of a
        # radian on either side crosses sigma_d = 0.02 m/rad
        d = np.linspace(-0.08, 0.08, 41)[:, None]
        for axis in (1, 2):
            q = np.repeat(base[None, :], len(d), axis=0)
            q[:, axis] += d[:, 0] * (1.0 + 0.1 * rng.standard_normal())
            out.append(q)
    return np.vstack(out)


def margin(s, u: float) -> float:
    """How far the kernels' computed bound can be from the exact one [m/rad]: det J
    is a sum of cofactor products, each of |J| |adj J| ~ s1 (s1 s2), each rounded a
    few times; |adj J|_F ~ s1 s2 has a few u of relative error. So the computed
    |det J| / |adj J|_F is within a few u s1 of the exact one; 64 u s1 over-covers it
    (J's own rounding is not in it: the same kernel computes the J both see)."""
    return 64.0 * u * s[0]


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_kernels_damp_where_the_oracle_says(variant, ks, model, geo, c64, c32):
    ck = c64 if variant == "f64" else c32
    v = VARIANTS[variant]
    sd = model.newton.sigma_damping
    jk = next(k for k in ks.kernels if k.name == "jacobian")
    qs = v.np_dtype(singular_sweep(model, geo)).astype(float)
    J = ck.expr(jk, [qs]).reshape(-1, 3, 3)
    out = ck.ffi.new(f"{v.ctype}[3]")
    fn = ck.fn("joint_velocity")
    decided, both = 0, {True: 0, False: 0}
    for q, Jq in zip(qs, J):
        s = damping.singular_values(Jq)
        b = damping.bound_from_singular_values(s, variant)
        st = fn(ck.arr(q), ck.arr([0.1, -0.2, 0.3]), out)
        if abs(b - sd) <= margin(s, v.u):
            continue  # within the kernels' rounding of the threshold
        decided += 1
        both[b < sd] += 1
        assert bool(st & DAMPED) == (b < sd), (q, b, st)
    assert decided >= 0.99 * len(qs) and both[True] > 300 and both[False] > 300, both


def test_the_oracle_is_the_formula_it_states():
    """|det J| / |adj J|_F and 2 |det J| / |J|_F^2 computed directly agree with the
    singular-value forms to rounding (relative 1e-12 at kappa <= 1e3)."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        J = rng.standard_normal((3, 3)) * rng.uniform(0.1, 2.0, size=3)
        det = np.linalg.det(J)
        adj = np.linalg.inv(J) * det
        if np.linalg.cond(J) > 1e3:
            continue
        a = abs(det) / np.linalg.norm(adj)
        f = 2 * abs(det) / np.sum(J * J)
        assert math.isclose(damping.sigma_bound(J, "f64"), a, rel_tol=1e-12)
        assert math.isclose(damping.sigma_bound(J, "f32"), a, rel_tol=1e-12)
        assert math.isclose(damping.sigma_bound(J, "fixed"), f, rel_tol=1e-12)
        assert math.isclose(damping.sigma_bound(J, "f64", exact=True), a, rel_tol=1e-12)
        assert damping.sigma_bound(J, "f64") <= np.linalg.svd(J, compute_uv=False)[-1] * (1 + 1e-12)


def test_headers_state_the_oracle_test():
    for variant in VARIANTS:
        text = (GENERATED / variant / "kr6.h").read_text()
        i = text.index("/* kr6_joint_velocity:")
        doc = " ".join(ln.strip(" *") for ln in text[i:text.index("*/", i)].splitlines())
        assert f"lower bound {damping.TEXT[variant]} of sigma_min(J)" in doc
    fixed = (GENERATED / "fixed" / "kr6.h").read_text()
    assert "2 |det J| >= sigma_d |J|_F^2" in fixed  # damping.TEXT["fixed"], tested for


def test_report_trajectory_states_the_kernels_test(model, geo):
    """What the report states, tied to the kernels it ran: the trajectory of
    kr6gen report (a coarse line: the base-axis crossing C and the stretched end B
    are samples), each variant of generated/: its DAMPED flags are the oracle's
    verdict on the bound it reports, and the test it names is the kernels'."""
    from kr6gen.reporting.cvariant import CVariant
    from kr6gen.reporting.trajectory import damping_text, design_line, follow

    line = design_line(geo, speed=0.5, period=0.02, azimuth=0.3)
    sd = model.newton.sigma_damping
    ref = None
    for name, std in (("f64", "c89"), ("f32", "c99"), ("fixed", "c99")):
        cv = CVariant(name, GENERATED / name, "kr6", std)
        run = follow(cv, line, model, geo, ref=ref)
        ref = ref or run
        assert damping_text(cv) == damping.TEXT[name]
        u = VARIANTS[name].u if name in VARIANTS else 2.0 ** -29
        flags = (run.st_jv & DAMPED) != 0
        assert flags[line.i_axis] and flags[line.i_end]  # C and B: singular
        for i in range(line.n):
            s = run.sv[i]
            assert run.sv_bound[i] == damping.bound_from_singular_values(s, name)
            if abs(run.sv_bound[i] - sd) > margin(s, u):
                assert flags[i] == (run.sv_bound[i] < sd), (name, i, run.sv_bound[i])
