"""A kr6gen model as Pinocchio sees it: joint placements, joint types and link inertias.

Pinocchio's joint j moves its own frame, which is kr6gen's "joint frame" (right
after the joint's factor: Rz(q_j), Ty(-q_j), ...).  Its placement in the
parent joint's frame is the product of the constant chain factors between the
two joints (for joint 1: the factors before it), and its type the factor's:
a rotation about, or a translation along, x, y or z, with -q_j as the axis
turned over.  Link inertias are kr6gen.derive.serial's bodies (the pseudo-
inertias moved into the joint frames, the payload merged into the last one):
mass, centre of mass and central inertia.  Everything comes from the exact
Serial, rounded once to double.

The same numbers go to a URDF: a model file's arm as Pinocchio's own parser
loads it, in the tests and in the benchmark (kr6gen/benchmarks/pin_arm.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..derive.serial import serial_from_model
from ..model import Model


@dataclass(frozen=True)
class Body:
    name: str
    placement: np.ndarray  # 4x4: joint frame in the parent joint frame (before the motion)
    mass: float
    com: np.ndarray  # in the joint frame [m]
    inertia: np.ndarray  # 3x3 about the centre of mass, joint-frame axes [kg m^2]
    kind: str = "R"  # "R" revolute, "P" prismatic
    axis: np.ndarray = None  # the joint's unit axis in its frame (sign included)


@dataclass(frozen=True)
class PinModel:
    bodies: list[Body]
    end: np.ndarray  # 4x4: the end frame in the last joint frame
    gravity: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    max_speed: np.ndarray


def _num(M) -> np.ndarray:
    return np.array(M.evalf(17), dtype=float)


def pin_model(model: Model) -> PinModel:
    ser = serial_from_model(model)
    bodies = []
    for j, (J, b) in enumerate(zip(ser.joints, ser.bodies)):
        m = float(b.m)
        mc = np.array([float(x) for x in b.mc])
        c = mc / m
        Io = _num(b.Io)
        # central inertia: Io = Ic + m (|c|^2 1 - c c^T)
        Ic = Io - m * (float(c @ c) * np.eye(3) - np.outer(c, c))
        Ic = 0.5 * (Ic + Ic.T)
        axis = np.zeros(3)
        axis[J.axis] = J.sign
        bodies.append(Body(model.joints[j].name, _num(J.C), m, c, Ic, J.kind, axis))
    return PinModel(bodies, _num(ser.end), np.array(model.gravity, float), model.lower,
                    model.upper, np.array([j.max_speed for j in model.joints]))


def _c(x: float) -> str:
    return repr(float(x))


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if abs(math.cos(pitch)) > 1e-12:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = math.atan2(-R[0, 1], R[1, 1])
    return roll, pitch, yaw


def _origin(T: np.ndarray) -> str:
    xyz = " ".join(_c(v) for v in T[:3, 3])
    rpy = " ".join(_c(v) for v in _rpy(T[:3, :3]))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def urdf(pm: PinModel, name: str = "kr6") -> str:
    lines = ['<?xml version="1.0"?>',
             "<!-- written by kr6gen/benchmarks/pin_model.py from the kr6gen model file;",
             "     link frames are kr6gen's joint frames (right after each joint's factor),",
             "     the payload is part of the last link; gravity is the model file's",
             f"     {list(pm.gravity)} in the base frame (URDF has no field for it). -->",
             f'<robot name="{name}">', '  <link name="base"/>']
    parent = "base"
    for j, b in enumerate(pm.bodies):
        I = b.inertia
        lines += [
            f'  <link name="link{j + 1}">',
            "    <inertial>",
            f'      <origin xyz="{" ".join(_c(v) for v in b.com)}" rpy="0 0 0"/>',
            f'      <mass value="{_c(b.mass)}"/>',
            f'      <inertia ixx="{_c(I[0, 0])}" ixy="{_c(I[0, 1])}" ixz="{_c(I[0, 2])}" '
            f'iyy="{_c(I[1, 1])}" iyz="{_c(I[1, 2])}" izz="{_c(I[2, 2])}"/>',
            "    </inertial>",
            "  </link>",
            f'  <joint name="{b.name}" type="{"revolute" if b.kind == "R" else "prismatic"}">',
            f'    <parent link="{parent}"/>',
            f'    <child link="link{j + 1}"/>',
            f"    {_origin(b.placement)}",
            f'    <axis xyz="{" ".join(_c(v) for v in b.axis)}"/>',
            f'    <limit lower="{_c(pm.lower[j])}" upper="{_c(pm.upper[j])}" effort="1000" '
            f'velocity="{_c(pm.max_speed[j])}"/>',
            "  </joint>"]
        parent = f"link{j + 1}"
    lines += ['  <link name="end"/>',
              '  <joint name="end_fixed" type="fixed">',
              f'    <parent link="{parent}"/>',
              '    <child link="end"/>',
              f"    {_origin(pm.end)}",
              "  </joint>", "</robot>", ""]
    return "\n".join(lines)


def python_model(pm: PinModel):
    """A pinocchio.Model built like the C++ one (needs the pin package)."""
    import pinocchio as pin

    m = pin.Model()
    m.gravity.linear = pm.gravity
    parent = 0
    for b in pm.bodies:
        k = int(np.argmax(np.abs(b.axis)))
        if b.axis[k] > 0:
            jm = getattr(pin, f"JointModel{b.kind}{'XYZ'[k]}")()
        elif b.kind == "R":
            jm = pin.JointModelRevoluteUnaligned(b.axis)
        else:
            jm = pin.JointModelPrismaticUnaligned(b.axis)
        parent = m.addJoint(parent, jm, pin.SE3(b.placement[:3, :3], b.placement[:3, 3]), b.name)
        m.appendBodyToJoint(parent, pin.Inertia(b.mass, b.com, b.inertia), pin.SE3.Identity())
    return m
