"""The KR 6 model as Pinocchio sees it: joint placements and link inertias.

Pinocchio's joint j rotates about the z axis of its own frame, which is the
frame right after Rz(q_j) in eq. (2), kr6gen's "joint frame".  Its placement in
the parent joint's frame is the product of the constant chain factors between
the two rotations (for joint 1: the factors before Rz(q1)).  Link inertias come
from the pseudo-inertias kr6gen's dynamics uses (kr6gen.symbolic.dynamics,
payload already added to the last link), moved from Fu's link frame to the
joint frame, J_joint = F_j J_link F_j^T, and split into mass, centre of mass
and central inertia (kr6gen.inertia.central_from_pseudo).

The same numbers go to a C++ header for the benchmark and to a URDF
(bench/out/kr6.urdf) for anyone who wants to load the model elsewhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..inertia import central_from_pseudo
from ..model import Model
from ..symbolic.chain import Chain
from ..symbolic.dynamics import Dynamics


@dataclass(frozen=True)
class Body:
    name: str
    placement: np.ndarray  # 4x4: joint frame in the parent joint frame
    mass: float
    com: np.ndarray  # in the joint frame [m]
    inertia: np.ndarray  # 3x3 about the centre of mass, joint-frame axes [kg m^2]


@dataclass(frozen=True)
class PinModel:
    bodies: list[Body]
    end: np.ndarray  # 4x4: end (wrist-centre) frame in the last joint frame
    gravity: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    max_speed: np.ndarray


def _num(M) -> np.ndarray:
    return np.array(M.evalf(17), dtype=float)


def pin_model(model: Model) -> PinModel:
    ch = Chain(model)
    dyn = Dynamics(ch)
    base, after = ch.groups
    F = [_num(a) for a in after]
    placements = [_num(base)] + F[:-1]
    bodies = []
    for j in range(model.n):
        Jj = F[j] @ dyn.pseudo[j] @ F[j].T
        m, c, Ic = central_from_pseudo(Jj)
        Ic = 0.5 * (Ic + Ic.T)
        bodies.append(Body(model.joints[j].name, placements[j], float(m), c, Ic))
    return PinModel(bodies, F[-1], np.array(model.gravity, float), model.lower, model.upper,
                    np.array([j.max_speed for j in model.joints]))


def _c(x: float) -> str:
    return repr(float(x))


def cpp_header(pm: PinModel) -> str:
    n = len(pm.bodies)
    rows = lambda vals: "{" + ", ".join(_c(v) for v in vals) + "}"  # noqa: E731
    out = ["/* written by kr6gen/benchmarks/pin_model.py for bench/pinocchio_kr6.cpp */",
           "#ifndef KR6GEN_PIN_MODEL_H", "#define KR6GEN_PIN_MODEL_H",
           f"#define PIN_NJ {n}",
           "static const double pin_placement_R[PIN_NJ][9] = {"
           + ", ".join(rows(b.placement[:3, :3].ravel()) for b in pm.bodies) + "};",
           "static const double pin_placement_p[PIN_NJ][3] = {"
           + ", ".join(rows(b.placement[:3, 3]) for b in pm.bodies) + "};",
           "static const double pin_mass[PIN_NJ] = " + rows([b.mass for b in pm.bodies]) + ";",
           "static const double pin_com[PIN_NJ][3] = {"
           + ", ".join(rows(b.com) for b in pm.bodies) + "};",
           "static const double pin_inertia[PIN_NJ][9] = {"
           + ", ".join(rows(b.inertia.ravel()) for b in pm.bodies) + "};",
           "static const double pin_gravity[3] = " + rows(pm.gravity) + ";",
           "#endif", ""]
    return "\n".join(out)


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
             "     link frames are kr6gen's joint frames (right after Rz(q_j) of eq. (2)),",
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
            f'  <joint name="{b.name}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="link{j + 1}"/>',
            f"    {_origin(b.placement)}",
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{_c(pm.lower[j])}" upper="{_c(pm.upper[j])}" effort="1000" '
            f'velocity="{_c(pm.max_speed[j])}"/>',
            "  </joint>"]
        parent = f"link{j + 1}"
    lines += ['  <link name="wrist_centre"/>',
              '  <joint name="end" type="fixed">',
              f'    <parent link="{parent}"/>',
              '    <child link="wrist_centre"/>',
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
        parent = m.addJoint(parent, pin.JointModelRZ(),
                            pin.SE3(b.placement[:3, :3], b.placement[:3, 3]), b.name)
        m.appendBodyToJoint(parent, pin.Inertia(b.mass, b.com, b.inertia), pin.SE3.Identity())
    return m
