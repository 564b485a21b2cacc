"""The generation's composition: which kernels a model gets.

kr6gen.kernels defines the kernels (their signatures, documentation and symbolic
content) and the derivations they share; this module puts a model's set
together: the kinematics, the closed-form inverse kinematics every matching
solver of IK_SOLVERS gives (the paper's 3R arm; the six-axis ortho-parallel arm
of kr6gen.ik.opw), the Newton and pose Newton IK (kr6gen.ik.pose_newton), the
dynamics, the base regressor and the runtime-payload kernels
(kr6gen.payload_kernels): the plugins import kernels, never the other way."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .codegen.variants import VARIANTS
from .derive.serial import serial_from_model
from .ik.pose_newton import MIN_JOINTS as POSE_NEWTON_MIN_JOINTS, pose_newton_kernels
from .kernels import (Arg, Derivation, Kernel, KernelSet, dynamics_kernels, ik_kernels,
                      kinematics_kernels, newton_kernels, regressor_kernels)
from .model import Model
from .symbolic.ik import ChainShapeError, IKGeometry, match_chain


def closed_form_ik(model: Model) -> tuple[IKGeometry | None, str]:
    """(geometry, "") when the closed-form 3R IK (kr6gen.symbolic.ik) serves the
    chain, else (None, the reason): its shape, and q2, q3 within 360 deg (the IK
    has no previous angle for them and returns the representative nearest the
    middle of the range: over a wider range one pose has two angles within the
    limits and a path through their midpoint would turn the joint by a full turn;
    q1 follows q_prev and may span 720 deg)."""
    try:
        geo = match_chain(model)
    except ChainShapeError as e:
        return None, str(e)
    for i in (1, 2):
        j = model.joints[i]
        width = math.degrees(j.upper - j.lower)
        if width > 360.0:
            return None, (f"q{i + 1}'s range is {width:.6g} deg, wider than 360 deg: the "
                          f"closed-form IK returns for q{i + 1} the angle nearest the middle of "
                          f"its range (it has no previous angle for it), so over a wider range "
                          f"one pose has two angles within the limits and a path through "
                          f"their midpoint would turn the joint by a full turn")
    return geo, ""


@dataclass(frozen=True)
class IKSolver:
    """A closed-form inverse kinematics that a chain matches or not (a plugin of
    build_kernels): match(model) -> (geometry, "") or (None, the reason);
    kernels(model, derivation, geometry) -> its kernels.  A chain no solver
    matches still gets every other kernel, and ik_newton."""

    kernel: str  # the kernel's name
    label: str  # in the generation's notes and progress lines
    match: object
    kernels: object


def opw_ik(model: Model):
    """(kr6gen.ik.opw's Detection, "") when the chain is a six-axis arm with an
    ortho-parallel basis and a spherical wrist, its closed form proven equal to
    the chain's forward kinematics; (None, the reason) for another six-joint
    chain; (None, "") for any other n (no note: the family has six joints)."""
    from .ik import opw

    if model.n != 6:
        return None, ""
    det = opw.detect(serial_from_model(model))
    if not det.ok:
        return None, str(det.refusal)
    if not det.proof.exact:
        # a constant rotation of the chain that is a rational of doubles, not exactly
        # orthogonal: the identity holds up to the proof's bound, which must stay far
        # below the kernel's own resolution (the smaller, f64's)
        res = opw.resolution(VARIANTS["f64"], det.params)
        if det.proof.bound > res.pos / 16:
            return None, (f"the closed form's forward kinematics differs from the chain's by up "
                          f"to {det.proof.bound:.3g} (the chain's constant rotations are not "
                          f"exactly orthogonal), above 1/16 of the kernel's position resolution")
    return det, ""


def opw_kernels(model: Model, det) -> list[Kernel]:
    """ik_pose_all and ik_pose: the closed form of kr6gen.ik.opw, rendered from
    templates/ik_opw.c.j2 with the constants of opw.template_context."""
    from .ik import opw

    P, pre = det.params, model.prefix.upper()
    lo = [j.lower for j in model.joints]
    hi = [j.upper for j in model.joints]
    vmax = [j.max_speed for j in model.joints]
    sig = ", ".join(f"{'-' if s < 0 else ''}q{i + 1}"
                    + ("" if o == 0 else f" {'+' if o > 0 else '-'} {abs(o):.10g}")
                    for i, (s, o) in enumerate(zip(P.signs, P.offsets)))

    def context_of(i):
        def ctx(v, prefix):
            k = opw.template_context(P, lo, hi, vmax, v, prefix)["kernels"][i]
            return {"c": k["c"], "blocks": k["blocks"]}
        return ctx

    def accuracy(v):
        pos, rot = opw.fk_bound(P, v, 0)
        r = opw.resolution(v, P)
        return (f"every returned solution with status OK: |FK(q) - target| <= {pos:.2g} m in "
                f"position and {rot:.2g} rad in orientation (first order in the unit roundoff, "
                f"kr6gen.ik.opw.fk_bound); BOUNDARY and BASE_AXIS add twice the position "
                f"resolution {r.pos:.2g} m, WRIST_SINGULAR the orientation resolution "
                f"{r.rot:.2g} rad (and as much times the flange's distance from the wrist "
                f"centre in position)")

    params = (f"a1 = {P.a1:.10g}, a2 = {P.a2:.10g}, b = {P.b:.10g}, c1 = {P.c1:.10g}, "
              f"c2 = {P.c2:.10g}, c3 = {P.c3:.10g}, c4 = {P.c4:.10g} m")
    family = [
        "The chain is an ortho-parallel arm with a spherical wrist (Brandstotter, Angerer",
        "and Hofbaur 2014), proven symbolically: T(q) = B T_opw(theta(q)) E, with",
        f"{params};",
        f"theta = ({sig}) rad;",
        f"B {'= I' if P.base_identity else '(the closed form base frame in the chain base frame)'}"
        f", E {'= I' if P.tool_identity else '(the end frame in the closed form flange frame)'}"
        " (kr6gen.ik.opw, docs/SIX_AXIS.md).",
        "Target: the end frame's pose in the base frame, R row-major (3 x 3) and p [m];",
        "R must be orthonormal within "
        f"{pre}_IK_POSE_ORTHO ((R^T R - I)_ij), else E_INPUT.",
    ]
    labels = [
        "Solution i (q[6 i .. 6 i + 5]): bit 0 elbow (0 up, 1 down), bit 1 shoulder (0 front,",
        "1 back, over the shoulder), bit 2 wrist (0 t5 >= 0, 1 flipped: t4 + pi, -t5, t6 + pi).",
        "status[i]: OK, a sum of flags (BOUNDARY: clamped at a reach boundary; BASE_AXIS: the",
        "wrist centre on joint 1's axis, q1 kept from q_prev; WRIST_SINGULAR: q4, q6 split",
        "nearest q_prev, weighted by 1 / max speed; LIMITS: outside the joint limits), or",
        "E_UNREACHABLE (the solution's outputs are q_prev). Every angle is the 2 pi",
        "equivalent nearest q_prev inside the limits (q_prev clamped into them).",
    ]
    consts_doc = {"IK_POSE_POSITION_RESOLUTION": (
        lambda v: opw.resolution(v, P).pos, False,
        "position resolution [m] of ik_pose_all: its reach bands and base-axis test"),
        "IK_POSE_ORIENTATION_RESOLUTION": (
        lambda v: opw.resolution(v, P).rot, False,
        "orientation resolution [rad] of ik_pose_all: |sin t5| below it is wrist singular"),
        "IK_POSE_ORTHO": (
        lambda v: opw.resolution(v, P).ortho, False,
        "largest |(R^T R - I)_ij| ik_pose_all and ik_pose accept in R")}
    st = ["OK", "BOUNDARY", "BASE_AXIS", "LIMITS", "WRIST_SINGULAR", "E_UNREACHABLE",
          "E_INPUT"]
    why_fixed = ("the closed form's fixed-point lowering (its atan2, square roots and 2 pi "
                 "selection over the joint ranges) is not done; the float variants serve it")
    frame = {"frame": opw.frame_block(P)}
    pose_in = [Arg("R", 9, "target orientation of the end frame, row-major, orthonormal"),
               Arg("p", 3, "target position of the end frame [m]"),
               Arg("q_prev", 6, "previous joint angles [rad] (continuity and fallback)")]
    all_k = Kernel(
        "ik_pose_all", "ik", "closed-form pose IK, all 8 solutions (six-axis ortho-parallel arm)",
        family + labels + [
            "Returns the number of solutions inside the limits (status >= 0 without LIMITS),",
            "0..8, or E_INPUT (non-finite input or R not orthonormal: every status E_INPUT,",
            "q = q_prev, or 0 when q_prev is not finite). Never writes NaN or Inf."],
        pose_in + [Arg("q", 48, "the 8 solutions, 6 angles each [rad]", out=True),
                   Arg("status", 8, "each solution's status", out=True, ctype="int")],
        returns_status=True, statuses=st, template=opw.TEMPLATE, blocks=dict(frame),
        defines=consts_doc, context_of=context_of(0), accuracy_of=accuracy,
        fixed_reason=why_fixed)
    near_k = Kernel(
        "ik_pose", "ik", "closed-form pose IK, the solution nearest q_prev",
        family + [
            "Of ik_pose_all's solutions, the one nearest q_prev: those inside the limits",
            "first, then the smallest max_j |q_j - q_prev_j| / max speed_j (the time the",
            "slowest joint needs), ties by the sum of squares. Returns its status; without",
            "any solution E_UNREACHABLE and q = q_prev; E_INPUT as ik_pose_all."],
        pose_in + [Arg("q", 6, "joint angles [rad]", out=True)],
        returns_status=True, statuses=st, template=opw.TEMPLATE, blocks=dict(frame),
        context_of=context_of(1), accuracy_of=accuracy, fixed_reason=why_fixed)
    return [all_k, near_k]


IK_SOLVERS = (
    IKSolver("ik", "closed form", closed_form_ik,
             lambda model, d, geo: ik_kernels(model, d.lag, geo)),
    IKSolver("ik_pose_all", "closed form, ortho-parallel six-axis arm", opw_ik,
             lambda model, d, det: opw_kernels(model, det)),
)


def build_kernels(model: Model, progress=None) -> KernelSet:
    import time


    def step(label, fn):
        t0 = time.perf_counter()
        out = fn()
        if progress:
            progress(f"{label} ({time.perf_counter() - t0:.2f} s)")
        return out

    d = Derivation.of(model)
    notes = []
    matched = []
    refused = []
    for solver in IK_SOLVERS:
        g, why = solver.match(model)
        if g is None and why:
            refused.append((solver, why))
        elif g is not None:
            matched.append((solver, g))
    for solver, why in refused:
        serves = [s_.kernel for s_, _ in matched] + ["ik_newton"] + (
            ["ik_pose_newton"] if model.n >= POSE_NEWTON_MIN_JOINTS else [])
        notes.append(f"{solver.kernel} ({solver.label}) left out: {why}; "
                     f"{', '.join(serves[:-1]) + ' and ' if len(serves) > 1 else ''}{serves[-1]} "
                     f"serve{'' if len(serves) > 1 else 's'} this chain")
    geo = next((g for s_, g in matched if s_.kernel == "ik"), None)
    kernels = step("kinematics: FK pose, FK position, Jacobians",
                   lambda: kinematics_kernels(model, d, geo))
    for solver, g in matched:
        kernels += step(f"inverse kinematics: {solver.label}",
                        lambda solver=solver, g=g: solver.kernels(model, d, g))
    kernels += step("inverse kinematics: Newton", lambda: newton_kernels(model, d))
    if model.n >= POSE_NEWTON_MIN_JOINTS:
        kernels += step("inverse kinematics: pose Newton",
                        lambda: pose_newton_kernels(model, d, kernels))
    kernels += step("dynamics: D, H_i, h, c, tau, forward dynamics, energies",
                    lambda: dynamics_kernels(model, d))
    if model.regressor:
        kernels += step("dynamics: the base regressor", lambda: regressor_kernels(model, d))
    if model.payload_range is not None:
        from .payload_kernels import payload_kernels

        kernels += step("dynamics: D, c and tau with a runtime payload",
                        lambda: payload_kernels(model, d))
    return KernelSet(model, d.lag, d.dynamics, geo, kernels, notes, d.ser,
                     {s_.kernel: g for s_, g in matched})
