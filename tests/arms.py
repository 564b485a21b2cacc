"""The test arms of issue 17, each generated once per test session.

ARMS names every arm: the UR5 and the Panda (URDFs of example-robot-data,
loaded by kr6gen's importer and, as the oracle, by Pinocchio's own parser),
the model-file arms (tests/data/planar2.toml and scara.toml, a 2-link planar
arm and a SCARA with a prismatic joint, shared with the c_tests; the KR 6 with
its forearm offset as a factor of its own, tests/data/arms/), random chains of 1 to 7 joints (tests/reference/random_arms.py)
and the built-in KR 6.  `arm(name)` returns an Arm with the model, its kernel
set, the f64 and f32 sources compiled through cffi, and Pinocchio's model of
the same arm (from the URDF itself, or from the URDF kr6gen writes for a
model file, kr6gen.benchmarks.pin_model.urdf) with the frame of its end.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from kr6gen.codegen.variants import VARIANTS
from kr6gen.generate import fresh_files
from kr6gen.kernels import KernelSet
from kr6gen.model import Model, load_model
from kr6gen.verify.build import build
from kr6gen.verify.check import CKernels

DATA = Path(__file__).resolve().parent / "data" / "arms"

# name -> (kind, source, the URDF's joints in order, the URDF tip link)
URDF_ARMS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf",
            ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
             "wrist_2_joint", "wrist_3_joint"], "ee_link"),
    "panda": ("panda_description/urdf/panda.urdf",
              [f"panda_joint{i}" for i in range(1, 8)], "panda_hand_tcp"),
}
# arm4.toml (the KR 6 with a wrist pitch) is a model for the bench: its Lagrange-Euler
# expansion takes a minute; the SCARA is the test arms' 4-joint arm
# the planar arm and the SCARA are the c_tests' (tests/test_golden_arms.py): one
# generation of each per session serves both
FILE_ARMS = {"planar2": "../planar2.toml", "scara": "../scara.toml",
             "kr6_offset": "kr6_offset.toml"}
RANDOM_ARMS = {f"random{n}": n for n in range(1, 8)}
ARMS = ["kr6", *URDF_ARMS, *FILE_ARMS, *RANDOM_ARMS]


@dataclass
class Arm:
    name: str
    model: Model
    ks: KernelSet
    files: dict  # the generation: {relative path: text}, every variant and golden/
    urdf: Path | None  # the URDF Pinocchio loads
    tip: str | None
    joints: list[str] | None
    work: Path
    libs: dict = field(default_factory=dict)

    @cached_property
    def out(self) -> Path:
        """The generation written to a folder (as `kr6gen generate --out` writes it)."""
        from kr6gen.generate import write_tree

        d = self.work / "generated"
        write_tree(d, self.files)
        return d

    def c(self, variant: str) -> CKernels:
        if variant not in self.libs:
            v = VARIANTS[variant]
            lib, ffi = build(self.out / variant, prefix=self.model.prefix, std=v.std)
            self.libs[variant] = CKernels(lib, ffi, v, self.model.prefix)
        return self.libs[variant]

    @cached_property
    def fixed(self):
        """FixedLib of the fixed-point variant (kr6gen.fixedpoint.verify)."""
        from kr6gen.fixedpoint import build_fixed
        from kr6gen.fixedpoint.verify import FixedLib

        lib, ffi = build(self.out / "fixed", prefix=self.model.prefix, std="c99")
        return FixedLib(lib, ffi, build_fixed(self.ks))

    @cached_property
    def pin(self):
        """(Pinocchio model, frame id of the end frame).  URDF has no drive train: the
        model's rotor inertias (G^2 I_m, computed here from the model file's numbers)
        become Pinocchio's armature, which its rnea, crba, aba and kinetic energy
        include; the friction is not Pinocchio's (see friction())."""
        import pinocchio as pin

        from reference.pinocchio_urdf import arm_model, snap_rotations

        if self.joints is not None:
            model, fid = arm_model(self.urdf, self.joints, self.tip)
            # the importer takes every angle within 1e-9 rad of a quarter turn as that
            # quarter turn (the UR5's 1.57079632679 rad): the same placements here
            model = snap_rotations(model)
        else:
            model = pin.buildModelFromUrdf(str(self.urdf))
            model.gravity.linear = np.array(self.model.gravity, float)
            fid = model.getFrameId("end")
        arm = []
        for j in self.model.joints:
            d = j.drive
            g = 0.0 if d is None else d.gear_ratio * (1.0 if j.revolute else 2 * np.pi)
            arm.append(0.0 if d is None else g * g * d.rotor_inertia)
        model.armature = np.array(arm)
        return model, fid

    def friction(self, qd) -> np.ndarray:
        """The drives' friction torques at qd, from the model file's numbers:
        viscous qd + coulomb sign(qd) + friction_offset ([dynamics] friction = false: 0)."""
        out = np.zeros(self.model.n)
        if not self.model.friction:
            return out
        for i, j in enumerate(self.model.joints):
            d = j.drive
            if d is not None:
                out[i] = d.viscous * qd[i] + d.coulomb * np.sign(qd[i]) + d.friction_offset
        return out


_CACHE: dict[str, Arm] = {}

# the built-in KR 6's generation is the session's (conftest's `generation`, read by
# most test files): letting the arm go keeps it
SHARED = {"kr6"}


def release(name: str) -> None:
    """Let go of an arm: its kernel set, sources, compiled libraries and (unless
    shared) its cached generation; a Panda's symbolic kernels take about a gigabyte.
    tests/conftest.py calls it once the last test of the session that uses the arm
    (in tests/test_arms.py or tests/test_golden_arms.py) has run."""
    from kr6gen.generate import forget_fresh

    import gc

    from sympy.core.cache import clear_cache

    a = _CACHE.pop(name, None)
    if a is not None and name not in SHARED:
        forget_fresh(a.model)
    # SymPy's own cache holds on to every expression the derivation built (gigabytes
    # after the thirteen arms): let it go with the arm
    del a
    clear_cache()
    gc.collect()


def arm(name: str) -> Arm:
    if name in _CACHE:
        return _CACHE[name]
    from kr6gen.benchmarks.pin_model import pin_model, urdf

    work = Path(tempfile.mkdtemp(prefix=f"kr6gen-arm-{name}-"))
    joints = tip = None
    if name in URDF_ARMS:
        from reference.pinocchio_urdf import erd

        rel, joints, tip = URDF_ARMS[name]
        path = erd(rel)
        model = load_model(path)
    else:
        if name == "kr6":
            model = load_model()
        elif name in FILE_ARMS:
            model = load_model(DATA / FILE_ARMS[name])
        else:
            from reference.random_arms import random_arm

            model = random_arm(RANDOM_ARMS[name], seed=40 + RANDOM_ARMS[name])
        path = work / f"{model.prefix}.urdf"
        path.write_text(urdf(pin_model(model), model.prefix))
    ks, files = fresh_files(model)  # the session's one generation of this model
    a = Arm(name, model, ks, files, path, tip, joints, work)
    _CACHE[name] = a
    return a
