"""Serial chains (kr6gen.derive.serial) built from Pinocchio models: the
tests' way to hand a derivation exactly the data Pinocchio computes with
(its own URDF parser, or joints added in code)."""

from __future__ import annotations

import sympy as sp

from kr6gen.derive.serial import SBody, Serial, SJoint, hom

_TYPES = {"RX": ("R", 0), "RY": ("R", 1), "RZ": ("R", 2),
          "PX": ("P", 0), "PY": ("P", 1), "PZ": ("P", 2)}


def _exact(x: float):
    for v in (0, 1, -1):
        if abs(x - v) < 1e-15:
            return sp.Integer(v)
    return sp.Rational(float(x))


def serial_from_pinocchio(model) -> Serial:
    """The chain and bodies of a Pinocchio model with 1-DOF axis-aligned joints."""
    joints, bodies = [], []
    for j in range(1, model.njoints):
        kind, axis = _TYPES[model.joints[j].shortname()[-2:]]
        M = model.jointPlacements[j]
        C = sp.ImmutableMatrix(hom(sp.Matrix(3, 3, lambda a, b: _exact(M.rotation[a, b])),
                                   [_exact(x) for x in M.translation]))
        joints.append(SJoint(kind, axis, 1, C))
        I = model.inertias[j]
        m = sp.Rational(float(I.mass))
        c = [sp.Rational(float(x)) for x in I.lever]
        Ic = sp.Matrix(3, 3, lambda a, b: sp.Rational(float(I.inertia[a, b])))
        cc = sp.Matrix(c)
        Io = Ic + m * ((cc.T * cc)[0] * sp.eye(3) - cc * cc.T)
        bodies.append(SBody(m, tuple(m * x for x in c), sp.ImmutableMatrix(Io)))
    g = [sp.Rational(float(x)) for x in model.gravity.linear]
    return Serial(joints, bodies, sp.ImmutableMatrix(sp.eye(4)), tuple(g))
