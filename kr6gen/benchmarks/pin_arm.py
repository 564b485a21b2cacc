"""The arm as Pinocchio's own URDF parser builds it, for the benchmark's C++ driver.

Pinocchio is the baseline, so it reads the arm the way a Pinocchio user would:
`pinocchio.buildModelFromUrdf` on the arm's URDF (the model's own URDF for
`--model ROBOT.urdf`; for a model file, the URDF kr6gen writes for it,
kr6gen.benchmarks.pin_model.urdf), every joint that kr6gen's model does not
have locked at its neutral position with the bodies beyond it massless (a
gripper's fingers, which kr6gen's importer leaves out), gravity the model's
(URDF has none).  The end frame is the URDF's tip link (the importer's tip).

The parsed model is then written as plain data, joint by joint: Pinocchio's
joint type (RX, RY, RZ, PX, PY, PZ or an unaligned revolute or prismatic
joint with its axis), the joint placement, the body's mass, centre of mass
and central inertia, the end frame's parent joint and placement.  The C++
driver (bench/pinocchio_arm.cpp) rebuilds exactly this model with
Model::addJoint, appendBodyToJoint and addFrame: the same joint types (the
parser's choice matters for speed: RZ is specialised, an unaligned axis is
not) and the same doubles.  So one header-only compile of Pinocchio serves
every arm; only the small data file changes.

kr6gen's importer takes angles within 1e-9 rad of a quarter turn as the
quarter turn (the UR5's 1.57079632679 rad): Pinocchio keeps the URDF's
numbers, so the two models differ by such rotations, well within the
agreement the benchmark requires before it times Pinocchio (it says how well
they agree).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

# Pinocchio's joint model short names -> the driver's type codes
JOINT_TYPES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2,
               "JointModelPX": 3, "JointModelPY": 4, "JointModelPZ": 5,
               "JointModelRevoluteUnaligned": 6, "JointModelPrismaticUnaligned": 7}


class PinArmError(RuntimeError):
    """Pinocchio cannot serve as this arm's baseline (the reason)."""


@dataclass(frozen=True)
class PinArm:
    urdf: Path  # the URDF Pinocchio parsed
    source: str  # what that URDF is
    joints: tuple[str, ...]  # Pinocchio's joint names, in kr6gen's order q1..qn
    tip: str  # the end frame (a URDF link)
    types: tuple[int, ...]  # JOINT_TYPES codes
    axes: np.ndarray  # (n, 3) joint axes in the joint frames
    placements: np.ndarray  # (n, 4, 4) joint placements in the parent joint frames
    masses: np.ndarray  # (n,)
    levers: np.ndarray  # (n, 3) centres of mass in the joint frames
    inertias: np.ndarray  # (n, 3, 3) central inertias
    gravity: np.ndarray  # (3,)
    tip_parent: int  # 1-based joint index of the end frame's parent joint
    tip_placement: np.ndarray  # (4, 4) end frame in that joint's frame
    locked: tuple[str, ...] = ()  # URDF joints locked (not in kr6gen's model)

    @property
    def n(self) -> int:
        return len(self.joints)


def arm_urdf(model, work: Path) -> tuple[Path, str, tuple[str, ...], str]:
    """(URDF path, what it is, joint names q1..qn in it, tip link) for a model."""
    if str(model.path).lower().endswith(".urdf"):
        from ..importers.urdf import import_urdf

        imp = import_urdf(model.path)
        return Path(model.path), f"the arm's URDF ({Path(model.path).name})", \
            tuple(imp.labels), imp.tip
    from .pin_model import pin_model, urdf

    work.mkdir(parents=True, exist_ok=True)
    path = work / f"{model.prefix}.urdf"
    path.write_text(urdf(pin_model(model), model.prefix))
    return path, f"the URDF kr6gen writes for the model file ({path.name})", \
        tuple(j.name for j in model.joints), "end"


def parse(model, work: Path) -> PinArm:
    """Pinocchio's model of the arm (PinArmError if Pinocchio cannot be used)."""
    try:
        import pinocchio as pin
    except ImportError as e:
        raise PinArmError(f"the Python package pinocchio is not installed (pip install pin): "
                          f"{e}") from None
    path, what, names, tip = arm_urdf(model, work)
    full = pin.buildModelFromUrdf(str(path))
    ids = []
    for nm in names:
        if not full.existJointName(nm):
            raise PinArmError(f"{path.name} has no joint {nm} (kr6gen's q{len(ids) + 1})")
        ids.append(full.getJointId(nm))
    lock = [i for i in range(1, full.njoints) if i not in ids]
    locked = tuple(full.names[i] for i in lock)
    for i in lock:
        full.inertias[i] = pin.Inertia.Zero()
    pm = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    if list(pm.names)[1:] != list(names):
        raise PinArmError(f"Pinocchio's joints {list(pm.names)[1:]} are not kr6gen's "
                          f"{list(names)} in order")
    if pm.nq != len(names) or pm.nv != len(names):
        raise PinArmError(f"nq = {pm.nq}, nv = {pm.nv} for {len(names)} joints (a continuous "
                          f"joint is a unit complex number in Pinocchio: nq = 2)")
    if not pm.existFrame(tip):
        raise PinArmError(f"Pinocchio's model has no frame {tip}")
    types, axes = [], []
    for j in range(1, pm.njoints):
        jm = pm.joints[j]
        short = jm.shortname()
        if short not in JOINT_TYPES:
            raise PinArmError(f"joint {pm.names[j]} is a {short}: the driver builds 1-DOF "
                              f"revolute and prismatic joints only")
        code = JOINT_TYPES[short]
        types.append(code)
        if code < 6:
            ax = np.zeros(3)
            ax[code % 3] = 1.0
        else:
            ax = np.array(jm.extract().axis, float)
        axes.append(ax)
    fr = pm.frames[pm.getFrameId(tip)]
    hom = lambda M: np.array(M.homogeneous, float)  # noqa: E731
    gravity = np.array(model.gravity, float)
    return PinArm(path, what, tuple(names), tip, tuple(types), np.array(axes),
                  np.array([hom(pm.jointPlacements[j]) for j in range(1, pm.njoints)]),
                  np.array([pm.inertias[j].mass for j in range(1, pm.njoints)], float),
                  np.array([pm.inertias[j].lever for j in range(1, pm.njoints)], float),
                  np.array([pm.inertias[j].inertia for j in range(1, pm.njoints)], float),
                  gravity, int(fr.parentJoint), hom(fr.placement), locked)


def _c(x: float) -> str:
    return repr(float(x))


def data_source(arm: PinArm) -> str:
    """The C data file the driver reads (bench/out/build/pin_model.c)."""
    row = lambda v: "{" + ", ".join(_c(x) for x in np.ravel(v)) + "}"  # noqa: E731
    n = arm.n
    L = ["/* written by kr6gen/benchmarks/pin_arm.py for bench/pinocchio_arm.cpp: the arm as",
         f" * Pinocchio's URDF parser built it from {arm.source} */", "",
         f"const int pin_nj = {n};",
         "const int pin_type[] = {" + ", ".join(str(t) for t in arm.types) + "};",
         "const double pin_axis[][3] = {" + ", ".join(row(a) for a in arm.axes) + "};",
         "const double pin_placement_R[][9] = {"
         + ", ".join(row(P[:3, :3]) for P in arm.placements) + "};",
         "const double pin_placement_p[][3] = {"
         + ", ".join(row(P[:3, 3]) for P in arm.placements) + "};",
         "const double pin_mass[] = " + row(arm.masses) + ";",
         "const double pin_com[][3] = {" + ", ".join(row(c) for c in arm.levers) + "};",
         "const double pin_inertia[][9] = {" + ", ".join(row(I) for I in arm.inertias) + "};",
         "const double pin_gravity[3] = " + row(arm.gravity) + ";",
         f"const int pin_tip_parent = {arm.tip_parent};",
         "const double pin_tip_R[9] = " + row(arm.tip_placement[:3, :3]) + ";",
         "const double pin_tip_p[3] = " + row(arm.tip_placement[:3, 3]) + ";", ""]
    return "\n".join(L)


def describe(arm: PinArm) -> dict:
    names = {v: k[len("JointModel"):] for k, v in JOINT_TYPES.items()}
    return {"urdf": str(arm.urdf), "source": arm.source, "joints": list(arm.joints),
            "joint_types": [names[t] for t in arm.types], "tip": arm.tip,
            "locked": list(arm.locked)}
