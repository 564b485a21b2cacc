"""Accuracy statements over the declared domain for the forward dynamics.

kr6_forward_dynamics computes D and b = tau - h - c in its CSE'd block "db",
then solves D qdd = b by its block "ldl" (an L diag(d) L^T of the model's n,
kr6gen.derive.linalg, printed by the same printer); the interval running
error analysis of kr6gen.verify.bounds runs over the two as one composite:
every rounding of the block and of the solve, divisions by the pivots
included.

The domain: the joint limits and speed limits of the model file, and for tau
the torques the inverse dynamics produces over the domain (joint limits,
speed and acceleration limits), enclosed by the same interval analysis of the
inverse-dynamics kernel's block. The angles the blocks read are cut into
equal pieces, as finely as the pivots d1 and d2 need to be proven positive
and the bound to settle (naive intervals lose the correlation of the sin and
cos products, so coarse pieces would let a pivot's interval reach 0).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..codegen.ir import Block
from ..codegen.variants import FloatVariant
from .bounds import angles_read, budget_split, domain_bounds, domain_ranges

BOXES = 65536  # pieces of the angle box (2 angles: 256 x 256)
BOXES_MANY = 16384


def angle_split(angles: list[str]) -> dict[str, int]:
    """BOXES pieces for up to 3 coordinates (the pivots' intervals need fine pieces:
    256 x 256 for the KR 6's two angles), BOXES_MANY beyond (6^5 for a 6-joint arm:
    the cost grows with the box count times the block's size)."""
    return budget_split(angles, BOXES if len(angles) <= 3 else BOXES_MANY)


@dataclass(frozen=True)
class FdBound:
    tau_box: list[tuple[float, float]]  # the torque domain [N m]
    bound: list[float] | None  # per qdd[i] [rad/s^2]; None: not proven
    reason: str = ""  # why not, when bound is None


def fd_block(db: Block, ldl: Block) -> Block:
    """The forward dynamics as one straight-line block: db, then the kernel's own
    L diag(d) L^T block (kernels.ldl_block), as the C runs them; the pivots are
    outputs too."""
    return Block(temps=tuple(db.temps) + tuple(db.outputs) + ldl.temps, outputs=ldl.outputs)


def forward_dynamics_bound(ks, v: FloatVariant) -> FdBound:
    from ..model import domain_box

    kfd = next(k for k in ks.kernels if k.name == "forward_dynamics")
    kid = next(k for k in ks.kernels if k.name == "inverse_dynamics")
    n = ks.model.n
    box = domain_box(ks.model)
    comp = fd_block(kfd.blocks["db"], kfd.blocks["ldl"])
    split = angle_split(angles_read(comp, kid.block))
    tr = domain_ranges(kid.block, v, box, split)
    tau_box = [tr[f"tau[{i}]"] for i in range(n)]
    fbox = {**box, **{f"tau[{i}]": tau_box[i] for i in range(n)}}
    try:
        b, peak = domain_bounds(comp, v, fbox, split, with_peak=True)
    except ValueError as e:
        return FdBound(tau_box, None, f"a pivot of D = L diag(d) L^T is not proven positive "
                                      f"over the domain by intervals ({e})")
    if peak >= v.max_value:
        return FdBound(tau_box, None, f"over the domain its values (intermediates included) "
                                      f"reach {peak:.2g}, beyond the largest {v.ctype} "
                                      f"({v.max_value:.3g}): it may overflow to Inf")
    return FdBound(tau_box, [b[f"qdd[{i}]"] for i in range(n)])
