"""Lagrange-Euler dynamics: Fu's U matrices, D, H_i, h, c, and the kernels' physics.

The symbolic identities are checked exactly: the derivation runs in rational
arithmetic, so differences reduce to the zero polynomial modulo s^2 + c^2 = 1."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from kr6gen.codegen.variants import F64
from kr6gen.verify import cases
from kr6gen.verify.bounds import evaluate_block

U = 2.0**-53


@pytest.fixture(scope="module")
def dyn(ks):
    return ks.dynamics


def test_U_jk_is_the_derivative_of_the_chain(dyn):
    ch = dyn.ch
    for j in range(1, 4):
        for k in range(1, 4):
            direct = ch.T0[j].applyfunc(lambda e: ch.d(e, k))
            fu = dyn.U(j, k)
            assert (fu - direct).applyfunc(sp.expand) == sp.zeros(4, 4), (j, k)


def test_U_jkm_is_the_derivative_of_U_jk(dyn):
    ch = dyn.ch
    for j in range(1, 4):
        for k in range(1, 4):
            for m in range(1, 4):
                direct = dyn.U(j, k).applyfunc(lambda e: ch.d(e, m))
                assert (dyn.U2(j, k, m) - direct).applyfunc(sp.expand) == sp.zeros(4, 4)


def test_H_i_are_symmetric_christoffel_symbols(dyn):
    """h_ikm = 1/2 (dD_ik/dq_m + dD_im/dq_k - dD_km/dq_i): Christoffel symbols of D."""
    ch, D = dyn.ch, dyn.D
    for i in range(3):
        assert dyn.H[i] == dyn.H[i].T
        for k in range(3):
            for m in range(3):
                chris = sp.Rational(1, 2) * (ch.d(D[i, k], m + 1) + ch.d(D[i, m], k + 1)
                                             - ch.d(D[k, m], i + 1))
                assert ch.pythagoras(dyn.H[i][k, m] - chris) == 0, (i, k, m)


def test_gravity_is_the_gradient_of_the_potential(dyn):
    ch = dyn.ch
    for i in range(3):
        assert ch.pythagoras(dyn.c[i] - ch.d(dyn.potential, i + 1)) == 0


def test_power_identity(dyn):
    """qd . h = 1/2 qd^T Ddot qd (h does no work beyond the change of D)."""
    ch, D = dyn.ch, dyn.D
    qd = sp.symbols("qd1:4")
    Ddot = sum((D.applyfunc(lambda e: ch.d(e, m + 1)) * qd[m] for m in range(3)), sp.zeros(3, 3))
    lhs = (sp.Matrix(qd).T * dyn.h(qd))[0, 0]
    rhs = sp.Rational(1, 2) * (sp.Matrix(qd).T * Ddot * sp.Matrix(qd))[0, 0]
    assert ch.pythagoras(lhs - rhs) == 0


def test_mass_matrix_spd_over_the_domain(model, ks, c64):
    k = next(k for k in ks.kernels if k.name == "mass_matrix")
    qs = np.vstack([cases.joint_samples(model, 3000, seed=9),
                    cases.singular_configs(model, ks.geometry)])
    D = c64.expr(k, [qs]).reshape(-1, 3, 3)
    assert np.abs(D - D.transpose(0, 2, 1)).max() == 0.0  # printed from one expression
    w = np.linalg.eigvalsh(D)
    assert w.min() > 0
    print(f"D eigenvalues over the domain: min {w.min():.4f}, max {w.max():.3f} kg m^2")


def _kernel(ks, name):
    return next(k for k in ks.kernels if k.name == name)


def test_coriolis_is_qd_H_qd(model, ks, c64):
    qs = cases.joint_samples(model, 500, seed=10)
    qd, _ = cases.velocity_samples(model, 500)
    H = c64.expr(_kernel(ks, "coriolis_matrices"), [qs]).reshape(-1, 3, 3, 3)
    h = c64.expr(_kernel(ks, "coriolis"), [qs, qd])
    ref = np.einsum("nk,nikm,nm->ni", qd, H, qd)
    # both sides: the h kernel's running error bound plus the 3x3 quadratic forms'
    # rounding (6 terms of |qd|^2 |H|: gamma_6 u)
    env = {**{f"q[{i}]": qs[:, i] for i in range(3)}, **{f"qd[{i}]": qd[:, i] for i in range(3)}}
    b = evaluate_block(_kernel(ks, "coriolis").block, F64, env)
    bound = np.stack([b[f"h[{i}]"][1] for i in range(3)], axis=1)
    quad = np.einsum("nk,nikm,nm->ni", np.abs(qd), np.abs(H), np.abs(qd))
    assert np.all(np.abs(h - ref) <= 1.01 * bound + 8 * U * quad * 1.01 + 1e-300)


def test_forward_dynamics_undoes_inverse_dynamics(model, ks, c64):
    """|qdd' - qdd| <= ||D^-1|| 2 B_tau + 16 u kappa(D) |qdd|: the inverse dynamics'
    running error bound B_tau carried through D^-1, plus LDL^T's backward error
    (Higham, Thm 10.3: |dD| <= gamma_{3n} |L||D||L^T|, n = 3, bounded by 16 u ||D||)."""
    n = 400
    qs = cases.joint_samples(model, n, seed=12)
    qd, qdd = cases.velocity_samples(model, n)
    tau = c64.expr(_kernel(ks, "inverse_dynamics"), [qs, qd, qdd])
    D = c64.expr(_kernel(ks, "mass_matrix"), [qs]).reshape(-1, 3, 3)
    env = {**{f"q[{i}]": qs[:, i] for i in range(3)}, **{f"qd[{i}]": qd[:, i] for i in range(3)},
           **{f"qdd[{i}]": qdd[:, i] for i in range(3)}}
    bt = evaluate_block(_kernel(ks, "inverse_dynamics").block, F64, env)
    b_tau = np.linalg.norm(np.stack([bt[f"tau[{i}]"][1] for i in range(3)], axis=1), axis=1)
    fd = c64.fn("forward_dynamics")
    worst = 0.0
    for i in range(n):
        out = c64.ffi.new("double[3]")
        st = fd(c64.arr(qs[i]), c64.arr(qd[i]), c64.arr(tau[i]), out)
        assert st == 0
        err = np.linalg.norm(np.array(list(out)) - qdd[i])
        Dinv = np.linalg.norm(np.linalg.inv(D[i]), 2)
        tol = Dinv * 2 * b_tau[i] + 16 * U * np.linalg.cond(D[i]) * np.linalg.norm(qdd[i])
        assert err <= tol, (i, err, tol)
        worst = max(worst, err / tol)
    print(f"forward(inverse(qdd)): max err/tol {worst:.3f}")


def test_forward_dynamics_statuses(c64):
    out = c64.ffi.new("double[3]")
    st = c64.fn("forward_dynamics")(c64.arr([0.1, math.nan, 0]), c64.arr([0, 0, 0]),
                                    c64.arr([0, 0, 0]), out)
    assert st == -5 and list(out) == [0.0, 0.0, 0.0]


def _rk4(c64, q, qd, dt, steps):
    fd, en = c64.fn("forward_dynamics"), c64.fn("energy")
    zero = c64.arr([0.0, 0.0, 0.0])
    out, E = c64.ffi.new("double[3]"), c64.ffi.new("double[2]")

    def acc(q, qd):
        assert fd(c64.arr(q), c64.arr(qd), zero, out) == 0
        return np.array(list(out))

    def energy(q, qd):
        en(c64.arr(q), c64.arr(qd), E)
        return E[0] + E[1]

    e0 = energy(q, qd)
    drift = 0.0
    for _ in range(steps):
        k1q, k1v = qd, acc(q, qd)
        k2q, k2v = qd + dt / 2 * k1v, acc(q + dt / 2 * k1q, qd + dt / 2 * k1v)
        k3q, k3v = qd + dt / 2 * k2v, acc(q + dt / 2 * k2q, qd + dt / 2 * k2v)
        k4q, k4v = qd + dt * k3v, acc(q + dt * k3q, qd + dt * k3v)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        drift = max(drift, abs(energy(q, qd) - e0))
    return drift


def test_free_motion_conserves_energy(c64):
    """tau = 0 for 2 s (the arm falls and swings under gravity), RK4. The energy drift
    is the integrator's O(dt^4) error, not the kernels': when dt halves it shrinks by
    2^4 = 16, asserted within a factor 2 either way (a wrong D, h or c would leave an
    O(1) drift that does not shrink; rounding noise, a ratio near 1)."""
    q0, qd0 = np.array([0.3, -0.4, 0.9]), np.array([0.5, -0.3, 0.8])
    d1 = _rk4(c64, q0, qd0, 2e-3, 1000)
    d2 = _rk4(c64, q0, qd0, 1e-3, 2000)
    assert 8 <= d1 / d2 <= 32, (d1, d2)
    print(f"energy drift over 2 s: {d1:.3e} J (dt = 2 ms), {d2:.3e} J (dt = 1 ms)")


def test_overflowing_inputs_give_a_status_not_nan(c64):
    """Finite but absurd inputs (1e308 N m, 1e308 m/s) overflow: E_RANGE and zeros."""
    out = c64.ffi.new("double[3]")
    st = c64.fn("forward_dynamics")(c64.arr([0.3, 0.2, 0.1]), c64.arr([0, 0, 0]),
                                    c64.arr([1.7e308, -1.7e308, 1.7e308]), out)
    assert st == -6 and list(out) == [0.0, 0.0, 0.0]
    st = c64.fn("joint_velocity")(c64.arr([0.0, 0.0, 1.0]), c64.arr([1.7e308, -1.7e308, 0]), out)
    assert st == -6 and list(out) == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_overflowing_angle_sum_gives_e_range(variant, c64, c32):
    """Finite angles whose sum q2 + q3 overflows to Inf (both at the type's largest
    value): sin and cos of it are NaN, so D, b and J are too. The solves must say
    E_RANGE with zeros, not E_NOT_PD or a damped success."""
    ck = c64 if variant == "f64" else c32
    big = float(np.finfo(ck.v.np_dtype).max)
    out = ck.ffi.new(f"{ck.v.ctype}[3]")
    q = ck.arr([0.3, big, big])
    st = ck.fn("forward_dynamics")(q, ck.arr([0, 0, 0]), ck.arr([1.0, 2.0, 3.0]), out)
    assert st == -6 and list(out) == [0.0, 0.0, 0.0], st
    st = ck.fn("joint_velocity")(q, ck.arr([0.3, -0.2, 0.1]), out)
    assert st == -6 and list(out) == [0.0, 0.0, 0.0], st


def test_joint_velocity_at_a_rank_one_jacobian(ks, geo, c64):
    """Stretched arm with the wrist centre on the base axis: J has rank 1. The damped
    solution is finite and not zero, and moves the wrist along J's range."""
    t1 = math.acos(-geo.L2 / (geo.L3 + geo.L4))
    q = geo.t_to_q([0.4, t1, 0.0])
    J = c64.expr(_kernel(ks, "jacobian"), [q[None, :]]).reshape(3, 3)
    assert np.linalg.matrix_rank(J, tol=1e-9) == 1
    v = J @ np.array([0.0, 1.0, 0.0])
    out = c64.ffi.new("double[3]")
    st = c64.fn("joint_velocity")(c64.arr(q), c64.arr(v), out)
    qd = np.array(list(out))
    assert st == 8 and np.all(np.isfinite(qd)) and np.linalg.norm(qd) > 0.1
    # damped least squares: J qd is the part of v the damping lets through, in v's direction
    assert np.dot(J @ qd, v) > 0


def test_gravity_uses_the_angle_sum_and_saves_libm_calls(ks):
    """kernels.angle_sum_block: gravity's torques need only sin q2 and cos(q2 + q3)
    (one evaluation each instead of two sincos pairs); a kernel that needs all
    four takes the angle sum only when it has fewer operations, else keeps one
    sin and cos per joint; the fixed-point variant lowers the per-joint block
    (q2 + q3 leaves its Q2.29 angle range). Equality with the un-rewritten
    expressions is checked with every kernel (test_equivalence)."""
    from kr6gen.kernels import trig_cost

    k = next(k for k in ks.kernels if k.name == "gravity")
    calls = [(n[1], n[2]) for _, n in k.block.temps if n[0] == "call"]
    assert calls == [("sin", ("var", "q[1]")),
                     ("cos", ("add", ("var", "q[1]"), ("var", "q[2]")))]
    assert trig_cost(k.block) < trig_cost(k.block_per_joint) == 2.0
    per_joint = [(n[1], n[2]) for _, n in k.block_per_joint.temps if n[0] == "call"]
    assert all(arg[0] == "var" for _, arg in per_joint)
    summed = set()
    for other in ks.kernels:
        if other.block is None or other.name == "gravity":
            continue
        if other.block_per_joint is None:
            continue
        summed.add(other.name)
        # as many sin/cos evaluations, fewer operations, sin and cos of q2 + q3
        assert trig_cost(other.block) == trig_cost(other.block_per_joint), other.name
        assert other.block.ops.total < other.block_per_joint.ops.total, other.name
        args = {n[2] for _, n in other.block.temps if n[0] == "call"}
        assert ("add", ("var", "q[1]"), ("var", "q[2]")) in args, other.name
        assert all(a[0] == "var" for _, n in other.block_per_joint.temps if n[0] == "call"
                   for a in [n[2]])
    # the KR 6's plane geometry: FK, the Jacobian, D and the dynamics written in
    # D and its derivatives are shorter in q2, q2 + q3
    assert {"fk_pose", "fk_position", "jacobian", "mass_matrix", "inverse_dynamics",
            "coriolis", "energy"} <= summed
    jv = next(k for k in ks.kernels if k.name == "joint_velocity")
    assert jv.blocks_per_joint["jac"] == next(
        k for k in ks.kernels if k.name == "jacobian").block_per_joint


def test_lagrange_form_is_the_derivation_exactly(dyn):
    """kernels.LagrangeForm: h_i = sum G_ikm qd_k qd_m with G_ikm from the named
    derivatives dD_ik/dq_j is Fu's qd^T H_i qd (eq. 18), and 1/2 sum D_ik qd_i qd_k
    with the named D_ik is the kinetic energy: substituted back, exactly."""
    from kr6gen.kernels import LagrangeForm

    ch = dyn.ch
    lf = LagrangeForm.of(ch, dyn.D)
    back = {s: e for s, e in lf.D_defs + lf.dD_defs}
    assert {str(s) for s, _ in lf.D_defs} == {"D11", "D12", "D22", "D23"}  # D13 = 0, D33 const
    for (i, k, j), d in lf.dD.items():
        assert ch.pythagoras(sp.sympify(d).xreplace(back) - ch.d(dyn.D[i, k], j + 1)) == 0
        assert d == 0 or j > 0  # nothing depends on q1
    qd = sp.symbols("qd1:4", real=True)
    for got, want in zip(lf.h(qd), dyn.h(qd)):
        assert ch.pythagoras(got.xreplace(back) - want) == 0
    K = sp.Rational(1, 2) * sum(lf.D[i, k] * qd[i] * qd[k] for i in range(3) for k in range(3))
    want = sp.Rational(1, 2) * (sp.Matrix(qd).T * dyn.D * sp.Matrix(qd))[0, 0]
    assert ch.pythagoras(K.xreplace(back) - want) == 0


def test_inverse_dynamics_reads_D_and_its_derivatives(ks):
    """The inverse dynamics kernel is printed in D_ik and dD_ik/dq_j (shared by
    h_1 and h_2, h_3), with fewer operations than the derivation's flat form."""
    from kr6gen.codegen.ir import reads

    k = next(k for k in ks.kernels if k.name == "inverse_dynamics")
    temps = [name for name, _ in k.block.temps]
    assert {"D11", "D12", "D22", "D23", "dD11_q2", "dD11_q3"} <= set(temps)
    # each named intermediate after everything it reads
    seen = {f"{a}[{i}]" for a in ("q", "qd", "qdd") for i in range(3)}
    for name, node in k.block.temps:
        assert reads(node) <= seen, name
        seen.add(name)
    assert k.block.ops.total < k.block_per_joint.ops.total
