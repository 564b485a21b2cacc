"""A kr6gen model (kr6gen.model.Model) as a Serial chain, and back: the
identification works on kr6gen.derive.serial.Serial, the model files speak
of factors, joint or link frames and a payload.

Frames.  The model's joint frame j is the chain up to and including Rz(q_j),
which is Serial's frame j; its link frame j (Fu) is the chain up to, not
including, Rz(q_(j+1)) (the end frame for the last link), so link frame j =
joint frame j * F_j with F_j the constant factors after joint j.  A
pseudo-inertia about the link frame's origin moves to the joint frame as
J_joint = F_j J_link F_j^T; the payload (end frame) is added to the last body
in the same way, since identification cannot tell it from the last link.
All of it in exact rational arithmetic on the binary values of the model's
numbers, as kr6gen.derive.serial does.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from ..derive.serial import Serial, SJoint, body_from_pseudo, exact_angle, hom, rot3
from ..model import Model
from .regressor import pi_from_serial

_AXIS = {"x": 0, "y": 1, "z": 2}


def _factor(f) -> sp.Matrix:
    k = _AXIS[f.kind[1]]
    if f.kind[0] == "R":
        c, s = exact_angle(f.value)
        return hom(rot3(k, c, s), [0, 0, 0])
    p = [sp.Integer(0)] * 3
    p[k] = sp.Rational(f.value)
    return hom(sp.eye(3), p)


def _pseudo(link) -> sp.Matrix:
    return sp.Matrix(4, 4, lambda a, b: sp.Rational(link.pseudo[a][b]))


def constant_groups(model: Model) -> tuple[list[sp.Matrix], sp.Matrix]:
    """([C_1..C_n], end): the constant factors before each joint and after the last."""
    groups, cur = [], sp.eye(4)
    for f in model.chain:
        if f.joint is not None:
            groups.append(cur)
            cur = sp.eye(4)
        else:
            cur = cur * _factor(f)
    return groups, cur


def serial_from_model(model: Model, payload: bool = True) -> Serial:
    """The model's chain and bodies (payload merged into the last body unless
    payload=False) as a Serial."""
    C, end = constant_groups(model)
    n = model.n
    joints = []
    for j in range(n):
        f = next(x for x in model.chain if x.joint == j)
        if f.kind[0] != "R":
            raise ValueError(f"joint q{j + 1}: {f.kind} joints are not handled")
        joints.append(SJoint("R", _AXIS[f.kind[1]], 1, sp.ImmutableMatrix(C[j])))
    after = [C[j + 1] for j in range(n - 1)] + [end]
    bodies = []
    for j, link in enumerate(model.links):
        J = _pseudo(link)
        if link.frame == "link":
            J = after[j] * J * after[j].T
        if j == n - 1 and payload and model.payload is not None:
            J = J + end * _pseudo(model.payload) * end.T
        bodies.append(body_from_pseudo(J))
    g = tuple(sp.Rational(x) for x in model.gravity)
    return Serial(joints, bodies, sp.ImmutableMatrix(end), g)


def model_drive(model: Model) -> np.ndarray:
    """(n, 4) [I_a, F_v, F_c, F_o] of the model's drive trains ([joints.drive]: the
    rotor inertia seen at the joint; 0 where a joint has none, and the friction 0
    with [dynamics] friction = false)."""
    out = np.zeros((model.n, 4))
    out[:, 0] = model.reflected_inertia
    for j, dr in enumerate(model.friction_drives):
        if dr is not None:
            out[j, 1:] = dr.viscous, dr.coulomb, dr.friction_offset
    return out


def model_pi(model: Model, drive=None) -> np.ndarray:
    """The model's standard parameters (regressor order, payload merged), with
    `drive` ((n, 4) [I_a, F_v, F_c, F_o]) appended when given."""
    return pi_from_serial(serial_from_model(model), drive)
