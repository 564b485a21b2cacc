"""`kr6gen check`'s kernel rows: every kernel of a generated variant against its
references (kr6gen.verify.check: the expression kernels against the interpreter,
each procedural kernel by what it promises; kr6gen.ik.pose_newton_check;
kr6gen.verify.payload_check: the runtime-payload kernels against the model with
the payload baked)."""

from __future__ import annotations

from ..codegen.variants import FloatVariant
from ..ik.pose_newton_check import check_pose_newton
from ..kernels import KernelSet
from .check import (CKernels, Row, check_expr, check_forward_dynamics, check_ik,
                    check_ik_pose, check_ik_pose_all, check_joint_velocity, check_newton)
from .payload_check import BAKED, check_payload_baked


# The check of every procedural kernel, by its name: what it promises (statuses, the FK
# of its result, agreement with the interpreter's formula on regular inputs)
PROCEDURAL_CHECKS = {
    "ik": check_ik,
    "ik_newton": check_newton,
    "ik_pose_newton": check_pose_newton,
    "ik_pose_all": check_ik_pose_all,
    "ik_pose": check_ik_pose,
    "forward_dynamics": check_forward_dynamics,
    "joint_velocity": check_joint_velocity,
}


def check_all(ks: KernelSet, variant: FloatVariant, lib, ffi, n: int = 300) -> list[Row]:
    """Every kernel of the set: expression kernels against the interpreter, procedural
    ones by PROCEDURAL_CHECKS; a procedural kernel without a check is an error (no
    kernel ships unchecked)."""
    ck = CKernels(lib, ffi, variant, ks.model.prefix)
    rows = []
    for k in ks.kernels:
        if k.block is not None:
            rows.append(check_expr(ck, ks, k, n))
        elif k.name in PROCEDURAL_CHECKS:
            rows.append(PROCEDURAL_CHECKS[k.name](ck, ks, n))
        else:
            raise KeyError(f"procedural kernel {k.name} has no check in "
                           f"kr6gen.verify.checks.PROCEDURAL_CHECKS")
    if ks.model.payload_range is not None:  # the runtime payload kernels at baked payloads
        rows += [check_payload_baked(ck, ks, k, max(20, n // 10)) for k in ks.kernels
                 if k.name in BAKED]
    return rows
