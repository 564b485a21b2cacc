"""The list of kernels: their C signatures, documentation and symbolic content.

A kernel is either
* an expression kernel: outputs are SymPy expressions of the inputs, emitted
  as one CSE'd straight-line block; or
* a procedural kernel: a template with control flow (branches, loops,
  statuses) around CSE'd blocks, e.g. the IK and the 3x3 solves.

Everything here is variant-independent; kr6gen.codegen.render prints it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import sympy as sp

from .codegen.ir import Block, build_block
from .model import Model
from .symbolic import kinematics as kin
from .symbolic.chain import Chain
from .symbolic.ik import ChainShapeError, IKGeometry, match_chain


@dataclass(frozen=True)
class Arg:
    name: str
    size: int  # number of scalars; 1 with pointer=False is a scalar by value
    doc: str
    out: bool = False
    ctype: str = "real"  # "real" or "int"
    pointer: bool = True


@dataclass
class Kernel:
    name: str  # without prefix
    group: str  # "kinematics", "ik", "dynamics"
    brief: str
    doc: list[str]
    args: list[Arg]
    returns_status: bool = False
    statuses: list[str] = field(default_factory=list)
    # expression kernel: the block of outputs
    block: Block | None = None
    # procedural kernel: template name, blocks and constants
    template: str | None = None
    blocks: dict[str, Block] = field(default_factory=dict)
    consts: dict[str, float] = field(default_factory=dict)
    ints: dict[str, int] = field(default_factory=dict)
    # for verification: what the block was built from, (outputs, names, prologue)
    spec: tuple | None = None

    @property
    def ops(self):
        from .codegen.ir import OpCount
        total = OpCount()
        for b in ([self.block] if self.block else []) + list(self.blocks.values()):
            total = total + b.ops
        return total


def trig_prologue(ch: Chain, qname: str = "q"):
    """s_j = sin(q_j), c_j = cos(q_j): each computed once, in joint order."""
    pro = []
    for j in range(ch.model.n):
        pro.append((str(ch.s[j]), sp.sin(ch.q[j])))
        pro.append((str(ch.c[j]), sp.cos(ch.q[j])))
    return pro


def array_names(syms, cname: str) -> dict:
    return {s: f"{cname}[{i}]" for i, s in enumerate(syms)}


def base_names(ch: Chain, qname: str = "q") -> dict:
    names = array_names(ch.q, qname)
    for j in range(ch.model.n):
        names[ch.s[j]] = str(ch.s[j])
        names[ch.c[j]] = str(ch.c[j])
    return names


def expr_spec(ch: Chain, target: str, exprs, qname="q", extra_names=None) -> dict:
    """Keyword arguments of Kernel for an expression kernel writing target[i] = exprs[i]."""
    names = base_names(ch, qname)
    names.update(extra_names or {})
    outs = [(f"{target}[{i}]", e) for i, e in enumerate(exprs)]
    pro = trig_prologue(ch, qname)
    return {"block": build_block(outs, names, prologue=pro), "spec": (outs, names, pro)}


Q_ARG = Arg("q", 3, "joint angles q1..q3 of eq. (2) [rad]")


def kinematics_kernels(model: Model, ch: Chain) -> list[Kernel]:
    T = kin.fk_pose(ch)
    p = kin.fk_position(ch)
    J = kin.jacobian(ch)
    tflat = [T[i, j] for i in range(3) for j in range(4)]
    jflat = [J[i, j] for i in range(3) for j in range(3)]
    return [
        Kernel("fk_pose", "kinematics", "forward kinematics: pose of the end frame",
               ["T = 0A_3, the end (wrist-centre) frame in the base frame, eq. (2).",
                "Only the top 3 rows are written: T[0..11] = [R | p] row-major;",
                "the last row of a homogeneous matrix is always [0 0 0 1]."],
               [Q_ARG, Arg("T", 12, "[R | p], 3x4 row-major (R unitless, p in m)", out=True)],
               **expr_spec(ch, "T", tflat)),
        Kernel("fk_position", "kinematics", "forward kinematics: wrist-centre position",
               ["p = position of the end frame in the base frame [m] (eq. 2 = eq. 10)."],
               [Q_ARG, Arg("p", 3, "x, y, z in the base frame [m]", out=True)],
               **expr_spec(ch, "p", list(p))),
        Kernel("jacobian", "kinematics", "position Jacobian dp/dq (eq. 8)",
               ["J[3*i + k] = d p_i / d q_k, 3x3 row-major [m/rad].",
                "det J = -L3 L4 r sin t2: singular when stretched or folded and on the base axis."],
               [Q_ARG, Arg("J", 9, "3x3 row-major [m/rad]", out=True)],
               **expr_spec(ch, "J", jflat)),
    ]


# Status codes shared by every kernel that can fail (documented in the header).
STATUS = [
    ("OK", 0, "success"),
    ("BOUNDARY", 1, "flag: IK target on the reach boundary (stretched or folded arm); cos t2 clamped"),
    ("BASE_AXIS", 2, "flag: IK target on the base axis (x = y = 0); q1 kept from q_prev"),
    ("LIMITS", 4, "flag: the solution lies outside the model's joint limits"),
    ("DAMPED", 8, "flag: J near singular; damped least-squares solution returned"),
    ("E_UNREACHABLE", -1, "error: target out of reach; outputs set to q_prev"),
    ("E_SHOULDER_AXIS", -2, "error: target on the A2 axis (X = Z = 0); outputs set to q_prev"),
    ("E_NOT_CONVERGED", -3, "error: Newton iteration did not reach the tolerance; best iterate returned"),
    ("E_NOT_PD", -4, "error: mass matrix not positive definite; outputs set to 0"),
    ("E_INPUT", -5, "error: non-finite input; outputs set to q_prev (IK) or 0"),
]


def ik_kernels(model: Model, ch: Chain, geo: IKGeometry) -> list[Kernel]:
    lim = [(j.lower, j.upper) for j in model.joints]
    consts = {
        "L1": geo.L1, "L2": geo.L2, "L3": geo.L3, "L4": geo.L4,
        "SUMSQ": geo.L3**2 + geo.L4**2, "INV2L3L4": 1.0 / (2 * geo.L3 * geo.L4),
        "ALPHA": geo.alpha, "BETA": geo.beta, "PI": math.pi, "TWO_PI": 2 * math.pi,
        "INV_TWO_PI": 1 / (2 * math.pi),
        "REACH_BAND": (geo.L3 + geo.L4) / (geo.L3 * geo.L4),  # d cos t2 / d R at full reach
    }
    for i, (lo, hi) in enumerate(lim):
        consts[f"LO{i}"], consts[f"HI{i}"] = lo, hi
        consts[f"MID{i}"] = 0.5 * (lo + hi)
    st = ["OK", "BOUNDARY", "BASE_AXIS", "LIMITS", "E_UNREACHABLE", "E_SHOULDER_AXIS",
          "E_INPUT"]
    closed = Kernel(
        "ik", "ik", "closed-form inverse kinematics (eqs. 3-6 corrected, law-of-cosines form)",
        ["Joint angles q (eq. 2) that put the wrist centre at p.",
         "branch: bit 0 = 1 elbow down (t2 > 0), 0 elbow up (t2 < 0, KUKA's working posture);",
         "        bit 1 = 1 over the shoulder (t0 = atan2(y, x) + pi).",
         "Angles are wrapped into the joint limits where possible: q1 to the representative",
         "nearest q_prev[0]. q_prev also gives q1 on the base axis, and the outputs on error.",
         "Returns 0, a sum of flags (>0), or an error (<0); never writes NaN or Inf."],
        [Arg("p", 3, "target wrist-centre position in the base frame [m]"),
         Arg("q_prev", 3, "previous joint angles [rad] (continuity and fallback)"),
         Arg("branch", 1, "0..3, see above", ctype="int", pointer=False),
         Arg("q", 3, "joint angles [rad]", out=True)],
        returns_status=True, statuses=st, template="ik.c.j2", consts=consts)

    return [closed]


def newton_kernels(model: Model, ch: Chain) -> list[Kernel]:
    # Newton: the per-iteration block computes p(q) and J(q) together (shared CSE).
    p = kin.fk_position(ch)
    J = kin.jacobian(ch)
    names = base_names(ch, "x")
    outs = [(f"pk[{i}]", p[i]) for i in range(3)] + \
           [(f"Jk[{i}]", J[i // 3, i % 3]) for i in range(9)]
    pj = build_block(outs, names, prologue=trig_prologue(ch, "x"))
    ns = model.newton
    nconsts = {"TOL": ns.tolerance, "MAX_STEP": ns.max_step, "SIGMA_D": ns.sigma_damping,
               "LAMBDA_MAX": ns.lambda_max, "INV_F_DAMP": 1.0 / ns.damping_residual}
    newton = Kernel(
        "ik_newton", "ik", "Newton inverse kinematics (eq. 7), damped near singularities",
        ["Iterates q <- q - J^-1 f, f = p(q) - target (eq. 7), from q_init.",
         "Near singular J (2 |det J| / |J|_F^2 < sigma_d, a lower bound on sigma_min)",
         "the step is damped least squares, dq = -J^T (J J^T + lambda^2 I)^-1 f, with",
         "lambda^2 = w lambda_max^2 (1 - (sigma/sigma_d)^2), w = min(1, |f| / f_damp)",
         "(the damping fades with the residual); each joint's step is capped.",
         "Stops when |f| <= tol [m]; after max_iter iterations returns the best iterate.",
         "*iterations = number of steps taken."],
        [Arg("target", 3, "target wrist-centre position [m]"),
         Arg("q_init", 3, "initial joint angles [rad]"),
         Arg("tol", 1, "stopping rule: |p(q) - target| <= tol [m]", pointer=False),
         Arg("max_iter", 1, "iteration cap", ctype="int", pointer=False),
         Arg("q", 3, "joint angles [rad]", out=True),
         Arg("iterations", 1, "steps taken", out=True, ctype="int")],
        returns_status=True, statuses=["OK", "E_NOT_CONVERGED", "E_INPUT"],
        template="ik_newton.c.j2", blocks={"pj": pj},
        consts=nconsts, ints={"MAX_ITER_DEFAULT": ns.max_iterations})
    return [newton]


@dataclass
class KernelSet:
    model: Model
    chain: Chain
    geometry: IKGeometry | None
    kernels: list[Kernel]
    notes: list[str]


def build_kernels(model: Model, progress=None) -> KernelSet:
    import time

    def step(label, fn):
        t0 = time.perf_counter()
        out = fn()
        if progress:
            progress(f"{label} ({time.perf_counter() - t0:.2f} s)")
        return out

    ch = Chain(model)
    kernels = step("kinematics: FK pose, FK position, Jacobian",
                   lambda: kinematics_kernels(model, ch))
    notes = []
    try:
        geo = match_chain(model)
    except ChainShapeError as e:
        geo = None
        notes.append(f"closed-form and Newton IK not generated: {e}")
    if geo is not None:
        kernels += step("inverse kinematics: closed form", lambda: ik_kernels(model, ch, geo))
    kernels += step("inverse kinematics: Newton (eq. 7)", lambda: newton_kernels(model, ch))
    return KernelSet(model, ch, geo, kernels, notes)
