"""Pinocchio models of URDF arms, built by Pinocchio's own URDF parser
(urdfdom, independent of the yourdfpy reading kr6gen's importer uses), as
the oracle of tests/test_import_urdf.py and tests/test_derive.py."""

from __future__ import annotations

import sysconfig
from pathlib import Path

import numpy as np
import pytest


def erd(rel: str) -> Path:
    """A URDF of the example-robot-data package (PyPI), which installs its robots
    under site-packages/cmeel.prefix/share/example-robot-data/robots."""
    root = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
    p = root / rel
    if not p.is_file():
        pytest.skip(f"{rel} not found: pip install example-robot-data")
    return p


def arm_model(urdf, joints: list[str], tip: str):
    """(model, frame id of `tip`): Pinocchio's model of the URDF with every joint
    but `joints` locked at its neutral position and the bodies beyond the
    locked ones without mass (what an arm from the base to the tip leaves
    out: a gripper's fingers); its joints are `joints`, in that order."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf))
    keep = {model.getJointId(nm) for nm in joints}
    assert len(keep) == len(joints) and model.njoints not in keep, joints
    lock = [i for i in range(1, model.njoints) if i not in keep]
    for i in lock:
        model.inertias[i] = pin.Inertia.Zero()
    if lock:
        model = pin.buildReducedModel(model, lock, pin.neutral(model))
    assert list(model.names)[1:] == list(joints), (list(model.names), joints)
    return model, model.getFrameId(tip)


def snap_rotations(model, tol: float = 1e-9):
    """A copy of the model whose joint and frame placements have the rotation
    entries within `tol` of 0 set to 0: the model an importer writes when it
    takes every angle within `tol` of a multiple of pi/2 as that multiple
    (the sine of such an angle's distance, < tol, goes to 0; its cosine,
    1 - tol^2/2, is 1 in double already)."""
    import pinocchio as pin

    out = model.copy()
    for i in range(out.njoints):
        M = out.jointPlacements[i]
        R = M.rotation.copy()
        R[np.abs(R) <= tol] = 0.0
        out.jointPlacements[i] = pin.SE3(R, M.translation.copy())
    for f in out.frames:
        R = f.placement.rotation.copy()
        R[np.abs(R) <= tol] = 0.0
        f.placement = pin.SE3(R, f.placement.translation.copy())
    return out
