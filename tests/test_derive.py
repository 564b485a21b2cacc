"""The recursive derivations (kr6gen/derive) against Pinocchio, on the UR5 and
the Panda of example-robot-data and on random chains of 1 to 7 joints of
every joint type.

The chains are built from Pinocchio's own models (its URDF parser, or joints
added in code), so what is tested here is the algorithms: frames, the
geometric Jacobian, Newton-Euler, composite rigid bodies, energies and the
Christoffel symbols of D, each against Pinocchio's implementation.  Every
comparison is relative to the largest entry of the reference, within
1e-12: the derivations are exact (rational arithmetic) and the numeric
evaluation here rounds each named intermediate to double, about 30 levels
deep for 7 joints, so the rounding error stays below 1e-13 of the entries'
scale."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from kr6gen.derive import recursive as rc
from kr6gen.derive.binder import Binder

pin = pytest.importorskip("pinocchio")

from reference.chain_compare import compare, evaluate  # noqa: E402
from reference.pinocchio_chain import serial_from_pinocchio  # noqa: E402
from reference.pinocchio_urdf import erd as _erd  # noqa: E402


@pytest.mark.parametrize("rel, lock", [("ur_description/urdf/ur5_robot.urdf", ()),
                                        ("panda_description/urdf/panda.urdf",
                                         ("panda_finger_joint1", "panda_finger_joint2"))])
def test_urdf_arms(rel, lock):
    model = pin.buildModelFromUrdf(str(_erd(rel)))
    ids = [model.getJointId(name) for name in lock]
    if ids:  # the fingers left out: no mass, locked at 0
        for i in ids:
            model.inertias[i] = pin.Inertia.Zero()
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    compare(model, serial_from_pinocchio(model), samples=3, seed=1)


def random_model(n: int, rng) -> "pin.Model":
    model = pin.Model()
    parent = 0
    kinds = [pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ,
             pin.JointModelPX, pin.JointModelPY, pin.JointModelPZ]
    for j in range(n):
        R = pin.utils.rpyToMatrix(*(rng.choice([0, math.pi / 2, -math.pi / 2, 0.3], 3)))
        p = rng.uniform(-0.4, 0.4, 3) * (rng.random(3) < 0.7)
        jm = kinds[int(rng.integers(0, 6))]()
        parent = model.addJoint(parent, jm, pin.SE3(R, p), f"j{j + 1}")
        A = rng.normal(size=(3, 3))
        Ic = A @ A.T * 0.05 + 0.01 * np.eye(3)  # positive definite; triangle inequality holds
        model.appendBodyToJoint(parent, pin.Inertia(float(rng.uniform(0.5, 5)),
                                                    rng.uniform(-0.2, 0.2, 3), Ic), pin.SE3.Identity())
    return model


@pytest.mark.parametrize("n", range(1, 8))
def test_random_chains(n):
    rng = np.random.default_rng(100 + n)
    model = random_model(n, rng)
    compare(model, serial_from_pinocchio(model), samples=2, seed=n)


def test_kr6_recursive_equals_lagrange():
    """The built-in KR 6 (its factor chain, CAD-form link 2, payload at the end
    frame) through serial_from_model: Newton-Euler and composite rigid bodies
    against Fu's Lagrange-Euler terms of kr6gen/symbolic/dynamics.py, the
    paper's formulation, on random states (relative 1e-13: both exact,
    evaluated here with double roundings of some 40 intermediates)."""
    from kr6gen.derive.serial import serial_from_model
    from kr6gen.model import load_model
    from kr6gen.symbolic.chain import Chain
    from kr6gen.symbolic.dynamics import Dynamics

    m = load_model()
    ser = serial_from_model(m)
    ch = Chain(m)
    dyn = Dynamics(ch)
    B = Binder()
    tau = rc.rnea(ser, B)
    Bd = Binder()
    D = rc.crba(ser, Bd)
    qd_l, qdd_l = sp.symbols("qd1:4", real=True), sp.symbols("qdd1:4", real=True)
    tau_l = dyn.D * sp.Matrix(qdd_l) + dyn.h(qd_l) + dyn.c
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(m.lower, m.upper)
        qd, qdd = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        sub = {**{ch.s[i]: math.sin(q[i]) for i in range(3)},
               **{ch.c[i]: math.cos(q[i]) for i in range(3)},
               **{qd_l[i]: qd[i] for i in range(3)}, **{qdd_l[i]: qdd[i] for i in range(3)}}
        ref_tau = np.array([float(x.xreplace(sub)) for x in tau_l])
        ref_D = np.array([float(x.xreplace(sub)) for x in dyn.D])
        got_tau = evaluate(ser, B, tau, q, qd, qdd)
        got_D = evaluate(ser, Bd, list(D), q, qd, qdd)
        assert np.max(np.abs(got_tau - ref_tau)) <= 1e-13 * np.max(np.abs(ref_tau))
        assert np.max(np.abs(got_D - ref_D)) <= 1e-13 * np.max(np.abs(ref_D))


def _urdf_model(rel, lock):
    model = pin.buildModelFromUrdf(str(_erd(rel)))
    ids = [model.getJointId(name) for name in lock]
    if ids:
        for i in ids:
            model.inertias[i] = pin.Inertia.Zero()
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    return model


def arm_model(arm: str):
    """Pinocchio's model of a test arm: the UR5, the Panda (fingers locked), randomN."""
    if arm == "ur5":
        return _urdf_model("ur_description/urdf/ur5_robot.urdf", ())
    if arm == "panda":
        return _urdf_model("panda_description/urdf/panda.urdf",
                           ("panda_finger_joint1", "panda_finger_joint2"))
    n = int(arm[len("random"):])
    return random_model(n, np.random.default_rng(100 + n))


@pytest.mark.parametrize("arm", ["ur5", "panda", *[f"random{n}" for n in range(1, 8)]])
def test_gravity_by_composite_first_moments(arm):
    """kr6gen.derive.gravity against Pinocchio's computeGeneralizedGravity (the
    same REL = 1e-12 of the largest entry as every derivation here), on the URDF
    arms and on random chains of every joint type; and, on the URDF arms, fewer
    operations after kr6gen's CSE than Newton-Euler at zero speed and
    acceleration."""
    from kr6gen.codegen.ir import build_block
    from kr6gen.derive.gravity import gravity
    from kr6gen.kernels import base_names, trig_prologue

    model = arm_model(arm)
    ch = serial_from_pinocchio(model)
    B = Binder()
    c = gravity(ch, B)
    compare(model, ch, samples=3, seed=5, kernels=("c",), derived={"c": (B, c)})
    if arm not in ("ur5", "panda"):
        return

    def ops(B, exprs):
        b = build_block([(f"y[{i}]", e) for i, e in enumerate(exprs)], base_names(ch),
                        prologue=trig_prologue(ch), defs=B.defs)
        return b.ops.as_dict()["total"]

    Bn = Binder()
    assert ops(B, c) <= ops(Bn, rc.rnea(ch, Bn, qd=False, qdd=False))


@pytest.mark.parametrize("arm", ["ur5", "panda", *[f"random{n}" for n in range(1, 8)]])
def test_grouped_parameters_give_the_same_dynamics(arm):
    """kr6gen.derive.regroup: the chain with grouped bodies gives Pinocchio's joint
    torques, D and h (REL = 1e-12 of the largest entry, as every derivation here),
    on the URDF arms and on random chains of every joint type; each body keeps
    no mass and no first moment along a revolute joint's axis, no inertia for a
    prismatic joint; and fewer parameters are non-zero (the Panda: 70 -> 49)."""
    from kr6gen.derive.regroup import grouped, nonzero

    model = arm_model(arm)
    ch = serial_from_pinocchio(model)
    g = grouped(ch)
    derived = {}
    B = Binder(); derived["tau"] = (B, rc.rnea(g, B))
    B = Binder(); derived["h"] = (B, rc.rnea(g, B, qdd=False, gravity=False))
    B = Binder(); derived["D"] = (B, list(rc.crba(g, B)))
    compare(model, ch, samples=3, seed=7, kernels=("tau", "h", "D"), derived=derived)
    for J, b in zip(g.joints, g.bodies):
        if J.kind == "R":
            assert b.m == 0 and b.mc[J.axis] == 0
        else:
            assert all(x == 0 for x in b.Io)
    assert nonzero(g) < nonzero(ch)
