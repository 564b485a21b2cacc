"""Dynamics kernels with the payload as an argument ([payload_range] in the model file).

    mass_matrix_payload(q, payload, D)
    gravity_payload(q, payload, c)
    inverse_dynamics_payload(q, qd, qdd, payload, tau)

compute what mass_matrix, gravity and inverse_dynamics compute for the model
whose [payload] is the argument `payload` (ten parameters, kr6gen.payload:
m, m c, the inertia about the end frame's origin) instead of the model file's
own [payload]: the arm's links, drive trains and gravity are baked in.

Derivation: every joint-space term is linear in each body's parameters
(m, mc, Io about the joint frame's origin), so a payload fixed to the end frame
is a body in the last joint's frame, J_p' = C_end J_p C_end^T (Fu's
pseudo-inertia, C_end the constant factors after the last joint), added to the
last link:

    tau(q, qd, qdd; payload) = tau_arm(q, qd, qdd) + Y_end(q, qd, qdd) payload

with Y_end the last body's ten regressor columns.  The kernels are derived
with the last body's parameters as symbols (arm + payload, each a CSE'd sum
of the arm's exact constant and the argument) and CSE'd as one block, so the
arm's part keeps its constants folded and the payload costs the last body's
general-inertia terms only.  Grouped parameters (kr6gen.derive.regroup) stay
valid: adding the payload to the last body of the grouped chain adds Y_end
payload as well (linearity), so each kernel takes whichever of the chain's own
and its grouped bodies gives fewer operations, as the baked kernels do.

Entry point (kr6gen.pipeline.build_kernels wires it in):

    payload_kernels(model, d) -> [Kernel, Kernel, Kernel]   (needs model.payload_range)
    payload_serial(model, params) -> Serial                  (the arm with that payload)
"""

from __future__ import annotations

import dataclasses

import sympy as sp

from .codegen.ir import build_block
from .derive import recursive as rec
from .derive.binder import Binder
from .derive.drive import drive_terms
from .derive.regroup import grouped, pseudo
from .derive.serial import SBody, Serial, body_from_pseudo, serial_from_model
from .kernels import Arg, Kernel, Spec, array_names, base_names, q_arg, trig_prologue
from .model import Model
from .parameters import inertia_tensor
from .payload import range_lines


def payload_symbols() -> tuple:
    """The ten symbols of the payload argument, in kr6gen.parameters.PARAMETERS order."""
    return sp.symbols("pl0:10", real=True)


def payload_body(params) -> SBody:
    """The SBody (end frame) of ten parameters (numbers or symbols)."""
    p = [sp.sympify(x) for x in params]
    return SBody(p[0], tuple(p[1:4]), sp.ImmutableMatrix(inertia_tensor(p)))


def with_payload(ser: Serial, params) -> Serial:
    """ser with a payload of ten parameters in the end frame added to its last body
    (exactly: J_last + C_end J_p C_end^T)."""
    F = sp.Matrix(ser.end)
    Jp = F * pseudo(payload_body(params)) * F.T
    last = body_from_pseudo(pseudo(ser.bodies[-1]) + Jp)
    last = SBody(sp.expand(last.m), tuple(sp.expand(x) for x in last.mc),
                 sp.ImmutableMatrix(sp.Matrix(last.Io).applyfunc(sp.expand)))
    return Serial(list(ser.joints), list(ser.bodies[:-1]) + [last], ser.end, ser.gravity)


def arm_serial(model: Model) -> Serial:
    """The arm's Serial without the model file's [payload]."""
    return serial_from_model(dataclasses.replace(model, payload=None))


def payload_serial(model: Model, params) -> Serial:
    """The arm with the payload `params` (ten parameters) in place of its [payload]."""
    return with_payload(arm_serial(model), params)


def payload_kernels(model: Model, d=None) -> list[Kernel]:
    """The three runtime-payload kernels (module docstring). d, kr6gen.kernels'
    Derivation of the model, is accepted for the pipeline's uniform call and not
    needed: the kernels derive from the arm without its [payload]."""
    pr = model.payload_range
    if pr is None:
        raise ValueError(f"{model.path}: no [payload_range]: the runtime payload kernels "
                         f"need the declared range")
    n = model.n
    P = payload_symbols()
    arm = arm_serial(model)
    sers = [with_payload(arm, P), with_payload(grouped(arm), P)]
    ser = sers[0]
    qd, qdd = ser.qd, ser.qdd
    names = {**base_names(ser), **array_names(qd, "qd"),
             **array_names(qdd, "qdd"), **array_names(P, "payload")}
    pro = trig_prologue(ser)
    drive = drive_terms(model, qd)  # rotor inertia and friction (kr6gen.derive.drive)
    has_rotor, has_friction = drive.has_rotor, drive.has_friction

    def fewest(target, make):
        """The block with fewer operations of the chain's own and its grouped bodies."""
        best = None
        for s in sers:
            B = Binder()
            outs = [(f"{target}[{i}]", e) for i, e in enumerate(make(s, B))]
            blk = build_block(outs, names, prologue=pro, defs=B.defs)
            if best is None or blk.ops.total < best[0].ops.total:
                best = (blk, Spec(tuple(outs), names, tuple(pro), tuple(B.defs)))
        return {"block": best[0], "spec": best[1]}

    def m_D(s, B):
        return drive.mass_matrix(rec.crba(s, B))

    def m_c(s, B):
        from .derive.gravity import gravity as composite_gravity

        return composite_gravity(s, B)

    def m_tau(s, B):
        return drive.torques(rec.rnea(s, B), qdd)

    PA = Arg("payload", 10, "m [kg], m c [kg m], I_o xx, xy, yy, xz, yz, zz [kg m^2]")
    QA = q_arg(model)
    QD = Arg("qd", n, "joint velocities [rad/s or m/s]")
    QDD = Arg("qdd", n, "joint accelerations [rad/s^2 or m/s^2]")
    effort = "torques [N m; N for a prismatic joint]"
    common = [
        "The payload is the argument, in place of the model file's [payload]; the arm's",
        "links" + (" and drive trains are" if has_rotor or has_friction else " are")
        + " baked in. payload[10] = (m, m c, I_o): the mass, the first moment",
        "(c the centre of mass in the end frame) and the inertia tensor about the end",
        "frame's origin, I_o = I_c + m (|c|^2 1 - c c^T), off-diagonal elements",
        "-integral x y dm (the regressor's order, docs/IDENTIFICATION.md). Linear in the",
        "payload: any payload gives the dynamics of the model with it as [payload]; the",
        "accuracy statement covers the declared [payload_range]:"]
    common += ["  " + x for x in range_lines(pr)]
    return [
        Kernel("mass_matrix_payload", "dynamics", "inertia matrix D(q) with a runtime payload",
               ["The joint-space inertia matrix of the arm carrying the payload:",
                f"D[{n}*i + k], {n}x{n} row-major [kg m^2; kg m and kg for prismatic joints]."]
               + (["With the drives' rotor inertia seen at the joint on its diagonal."]
                  if has_rotor else []) + common,
               [QA, PA, Arg("D", n * n, f"{n}x{n} row-major [kg m^2]", out=True,
                            unit="kg m^2")],
               **fewest("D", m_D)),
        Kernel("gravity_payload", "dynamics", "gravity torques c(q) with a runtime payload",
               ["c = dP/dq of the arm carrying the payload, in the model file's gravity "
                "[N m]."] + common,
               [QA, PA, Arg("c", n, effort, out=True, unit="N m")],
               **fewest("c", m_c)),
        Kernel("inverse_dynamics_payload", "dynamics",
               "inverse dynamics tau = D qdd + h + c with a runtime payload",
               ["Joint torques (forces) that produce qdd at (q, qd) with the payload [N m]."]
               + (["With the drives' rotor inertia and friction, as inverse_dynamics."]
                  if has_friction else ["With the drives' rotor inertia, as inverse_dynamics."]
                  if has_rotor else []) + common,
               [QA, QD, QDD, PA, Arg("tau", n, effort, out=True, unit="N m")],
               **fewest("tau", m_tau)),
    ]
