"""Test arms as Pinocchio models: the UR5 and the Panda of example-robot-data
(PyPI; the Panda's fingers left out, as tests/test_derive.py does) and random
chains of revolute and prismatic joints about every axis."""

from __future__ import annotations

import math
import sysconfig
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

URDFS = {"ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
         "panda": ("panda_description/urdf/panda.urdf",
                   ("panda_finger_joint1", "panda_finger_joint2"))}


def urdf_path(rel: str) -> Path:
    root = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
    p = root / rel
    if not p.is_file():
        pytest.skip(f"{rel} not found: pip install example-robot-data")
    return p


def urdf_arm(name: str):
    rel, lock = URDFS[name]
    model = pin.buildModelFromUrdf(str(urdf_path(rel)))
    ids = [model.getJointId(j) for j in lock]
    if ids:  # the fingers: no mass, locked at 0
        for i in ids:
            model.inertias[i] = pin.Inertia.Zero()
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    return model


def random_arm(n: int, seed: int, prismatic: bool = True):
    """A random chain of n joints: rotations by multiples of pi/2 or 0.3 rad
    between joints, offsets up to 0.4 m, and bodies with a positive definite
    central inertia that meets the triangle inequality."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    kinds = [pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ]
    if prismatic:
        kinds += [pin.JointModelPX, pin.JointModelPY, pin.JointModelPZ]
    parent = 0
    for j in range(n):
        R = pin.utils.rpyToMatrix(*(rng.choice([0, math.pi / 2, -math.pi / 2, 0.3], 3)))
        p = rng.uniform(-0.4, 0.4, 3) * (rng.random(3) < 0.7)
        jm = kinds[int(rng.integers(0, len(kinds)))]()
        parent = model.addJoint(parent, jm, pin.SE3(R, p), f"j{j + 1}")
        A = rng.normal(size=(3, 3))
        Ic = A @ A.T * 0.05 + 0.01 * np.eye(3)
        model.appendBodyToJoint(parent, pin.Inertia(float(rng.uniform(0.5, 5)),
                                                    rng.uniform(-0.2, 0.2, 3), Ic),
                                pin.SE3.Identity())
    return model
