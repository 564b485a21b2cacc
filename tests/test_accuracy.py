"""The accuracy bounds the headers state hold, and are not vacuous.

Each header states, per expression kernel and variant, a bound on
|output - exact| over the whole declared domain (interval running error
analysis, kr6gen.verify.bounds.domain_bounds). Measured: the compiled kernel
against the CasADi interpreter in double, whose own error is at most its
sample-wise running bound B_I; so |C - I| <= stated + B_I must hold."""

from __future__ import annotations

import re

import numpy as np
import pytest

from kr6gen.model import domain_box
from kr6gen.codegen.variants import F64, VARIANTS
from kr6gen.verify.bounds import domain_bounds, evaluate_block
from kr6gen.verify.check import domain_inputs, expr_inputs
from kr6gen.verify.interp import block_function, call

from conftest import GENERATED


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_stated_domain_bounds_hold(ks, compiled, variant):
    from kr6gen.verify.check import CKernels

    v = VARIANTS[variant]
    lib, ffi = compiled[variant]
    ck = CKernels(lib, ffi, v, "kr6")
    header = (GENERATED / variant / "kr6.h").read_text()
    split = {f"q[{i}]": 8 for i in range(3)}
    for k in ks.kernels:
        if k.block is None:
            continue
        computed = max(domain_bounds(k.block, v, domain_box(ks.model), split).values())
        out = next(a for a in k.args if a.out)
        section = header[header.index(" *   cost", header.index(f"/* kr6_{k.name}:")):]
        m = re.search(rf"accuracy: \|{out.name}\[i\] - exact\| <= ([0-9.e+-]+)", section)
        stated = float(m.group(1))
        assert computed <= stated <= computed * 1.11  # rounded up to 2 digits, never down
        ins = [v.np_dtype(a).astype(float) for a in domain_inputs(ks, k, 400)]
        got = ck.expr(k, ins)
        plain = k.spec.block()  # un-CSE'd, with the recursive forms' named intermediates
        ref = call(block_function(k.name, plain, dict(expr_inputs(k)), out.name, out.size), *ins)
        env = {f"{n}[{i}]": a[:, i] for (n, size), a in zip(expr_inputs(k), ins)
               for i in range(size)}
        bi = evaluate_block(plain, F64, env)
        b_i = max(float(np.max(e)) for _, e in bi.values())
        err = float(np.abs(got - ref).max())
        assert err <= computed + 1.01 * b_i, (k.name, err, computed)
        if variant == "f32":
            # not vacuous: the measured error reaches a visible part of the bound
            assert err >= stated / 100, (k.name, err, stated)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_header_states_the_domain_of_its_accuracy_statements(model, variant):
    """The header's model block names each joint's limits, speed and acceleration (the
    domain_box the bounds are computed over), gravity and the payload, to the 6
    significant digits it prints."""
    header = (GENERATED / variant / f"{model.prefix}.h").read_text()
    box = domain_box(model)
    pat = re.compile(r"q\[(\d)\] in \[(\S+), (\S+)\] rad \(joint limits\), \|qd\[\d\]\| <= (\S+) "
                     r"rad/s, \|qdd\[\d\]\| <= (\S+) rad/s\^2")
    found = {int(m[1]): [float(x) for x in m.groups()[1:]] for m in pat.finditer(header)}
    assert sorted(found) == list(range(model.n)), found
    for i, (lo, hi, vmax, amax) in found.items():
        want = (box[f"q[{i}]"][0], box[f"q[{i}]"][1], box[f"qd[{i}]"][1], box[f"qdd[{i}]"][1])
        for got, w in zip((lo, hi, vmax, amax), want):
            assert abs(got - w) <= 5e-6 * abs(w), (i, got, w)
    g = re.search(r"gravity \((\S+), (\S+), (\S+)\) m/s\^2", header)
    assert g and np.allclose([float(x) for x in g.groups()], model.gravity, rtol=5e-6, atol=0)
    p = re.search(r"payload: (\S+) kg", header)
    assert p and abs(float(p[1]) - model.payload.mass) <= 5e-6 * model.payload.mass


def test_box_bound_agrees_with_interval_bound_box_by_box(ks):
    """domain_bounds evaluates all pieces of the domain at once (BoxBound, numpy);
    it must compute what IntervalBound computes for each piece alone, bit for bit."""
    import itertools

    from kr6gen.verify.bounds import BoxBound, IntervalBound, split_boxes

    box = domain_box(ks.model)
    split = {"q[1]": 3, "q[2]": 4}
    edges = {n: np.linspace(*box[n], s + 1) for n, s in split.items()}
    for k in ks.kernels:
        if k.name not in ("inverse_dynamics", "fk_pose"):
            continue
        for v in VARIANTS.values():
            many = BoxBound(v, split_boxes(box, split)).block(k.block)
            for j, (a, b) in enumerate(itertools.product(range(3), range(4))):
                sub = {**box, "q[1]": (edges["q[1]"][a], edges["q[1]"][a + 1]),
                       "q[2]": (edges["q[2]"][b], edges["q[2]"][b + 1])}
                one = IntervalBound(v, sub).block(k.block)
                for t, val in one.items():
                    assert tuple(float(x[j]) for x in many[t]) == tuple(val), (k.name, t, j)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_forward_dynamics_statement_holds(ks, compiled, variant):
    """The header's forward-dynamics bound (block and L diag(d) L^T solve, interval
    running error analysis) is what kr6gen.verify.solve_bounds computes, and holds
    against an exact reference: D, h, c at 30 digits (mpmath, from the kernels'
    specs, independent of the CSE'd code), solved by mpmath; inputs uniform over
    the stated domain (joint limits, speed limits, the stated torque box)."""
    import mpmath

    from kr6gen.golden import SpecRef
    from kr6gen.verify import cases
    from kr6gen.verify.solve_bounds import forward_dynamics_bound

    v = VARIANTS[variant]
    lib, ffi = compiled[variant]
    m = ks.model
    header = (GENERATED / variant / "kr6.h").read_text()
    section = header[header.index("/* kr6_forward_dynamics:"):]
    section = section[:section.index("*/")]
    got = re.search(r"accuracy: \|qdd\[i\] - exact\| <= (\S+) rad/s\^2 .*? inverse dynamics over "
                    r"the domain \((.*?) N m\)", " ".join(section.split()))
    assert got, "no forward-dynamics accuracy statement"
    stated = float(got[1])
    tau_box = [tuple(float(x) for x in t.split(", ")) for t in re.findall(r"\[([^\]]+)\]", got[2])]
    fb = forward_dynamics_bound(ks, v)
    assert fb.bound is not None
    assert max(fb.bound) <= stated <= max(fb.bound) * 1.11  # rounded up to 2 digits
    for (lo, hi), (flo, fhi) in zip(tau_box, fb.tau_box):
        # printed to 6 digits, rounded outwards: it contains the proven box; the test
        # draws inside the proven one
        assert lo <= flo and fhi <= hi, ((lo, hi), (flo, fhi))
        assert abs(lo - flo) <= 1e-5 * abs(flo) and abs(hi - fhi) <= 1e-5 * abs(fhi)
    K = {k.name: k for k in ks.kernels}
    ref = {n: SpecRef(K[n].spec) for n in ("mass_matrix", "coriolis", "gravity")}
    n = 150
    rng = np.random.default_rng(43)
    q = cases.joint_samples(m, n, seed=44)
    qd = rng.uniform(-1, 1, (n, 3)) * np.array([j.max_speed for j in m.joints])
    tau = np.stack([rng.uniform(max(lo, flo), min(hi, fhi), n)
                    for (lo, hi), (flo, fhi) in zip(tau_box, fb.tau_box)], axis=1)
    q, qd, tau = (v.np_dtype(a).astype(float) for a in (q, qd, tau))
    out = ffi.new(f"{v.ctype}[3]")
    worst = 0.0
    for i in range(n):
        st = lib.kr6_forward_dynamics(ffi.new(f"{v.ctype}[3]", list(q[i])),
                                      ffi.new(f"{v.ctype}[3]", list(qd[i])),
                                      ffi.new(f"{v.ctype}[3]", list(tau[i])), out)
        assert st == 0
        with mpmath.workdps(30):
            D = mpmath.matrix(3, 3)
            for j, x in enumerate(ref["mass_matrix"].eval({"q": q[i]}, 30)):
                D[j // 3, j % 3] = x
            h = ref["coriolis"].eval({"q": q[i], "qd": qd[i]}, 30)
            c = ref["gravity"].eval({"q": q[i]}, 30)
            x = mpmath.lu_solve(D, mpmath.matrix([mpmath.mpf(tau[i][j]) - h[j] - c[j]
                                                  for j in range(3)]))
            # the reference's own error: 30 digits times cond(D) < 1e3 (checked), so
            # below 1e-24 |x|, nothing beside the bounds
            assert np.linalg.cond(np.array(D.tolist(), dtype=float)) < 1e3
            worst = max(worst, max(abs(float(out[j] - x[j])) for j in range(3)))
    assert worst <= stated, (worst, stated)
    if variant == "f32":
        # not vacuous: the measured error reaches a visible part of the bound
        assert worst >= stated / 100, (worst, stated)


@pytest.mark.parametrize("variant,c", [("f64", 7 * 2.0 ** -1074), ("f32", 1.3e-44)])
def test_bounds_charge_underflow(variant, c):
    """A product below the type's smallest normal is rounded to a multiple of its
    smallest subnormal: an absolute error no relative bound covers (a gravity of
    5e-324 m/s^2 gave gravity torques of that size, a stated bound of 0 and a
    failing `kr6gen check`). The point and interval bounds charge it: the
    error of c x y, computed exactly, stays within both, which are not 0."""
    from fractions import Fraction

    from kr6gen.codegen.ir import Block
    from kr6gen.verify.bounds import IntervalBound

    v = VARIANTS[variant]
    blk = Block(temps=(("t", ("mul", ("const", c), ("var", "x"))),),
                outputs=(("out", ("mul", ("var", "t"), ("var", "y"))),))
    x = np.linspace(0.1, 0.9, 33).astype(v.np_dtype)
    y = np.full(33, 0.77, dtype=v.np_dtype)
    val, bound = evaluate_block(blk, v, {"x": x, "y": y}, dtype=v.np_dtype)["out"]
    exact = [Fraction(c) * Fraction(float(a)) * Fraction(float(b)) for a, b in zip(x, y)]
    err = np.array([float(abs(Fraction(float(g)) - e)) for g, e in zip(val, exact)])
    assert err.max() > 0  # the products do round
    assert np.all(err <= bound)
    box = IntervalBound(v, {"x": (0.1, 0.9), "y": (0.77, 0.77)}).block(blk)["out"][2]
    assert err.max() <= box
