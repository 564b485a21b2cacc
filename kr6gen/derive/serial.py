"""A serial chain as the recursive derivations read it.

From the model's factor list: joint j (1-based) moves its frame by a rotation
about, or a translation along, one axis of the frame before it; between
joints, constant factors.  Frame j is the frame right after joint j's motion
(the "joint frame" of the model file); frame 0 the base frame.  So

    0A_1 = C_1 M_1(q_1),  (j-1)A_j = C_j M_j(q_j),  end = 0A_n C_end

with C_j the product of the constant factors between joint j-1 and joint j
(the base factors for j = 1), M_j the joint's motion and C_end the factors
after the last joint.  Everything is exact: a rotation by a multiple of pi/2
has entries 0 and +-1, other constants are the exact binary values of their
doubles (sympy Rationals), so the derivations do not depend on the order
SymPy adds terms in.

Each body j is given in frame j by its mass m, first moment mc = m c and
inertia about the frame's origin Io (3x3), exactly; the payload is merged
into the last body.  Revolute joints enter through s_j = sin q_j, c_j =
cos q_j (never sin(q2 + q3)); prismatic ones through q_j itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import sympy as sp


# An angle within this many quarter turns of a multiple of pi/2 is that multiple
# (the model file's "pi/2" is the double nearest it, 1.5707963267948966).
QUARTER_TURN_TOL = 1e-12


def exact_angle(v: float):
    """(cos v, sin v) of a constant angle v [rad], exactly as every derivation takes it:
    for a multiple of pi/2 (within QUARTER_TURN_TOL quarter turns) the integers 0 and
    +-1, else the exact rationals of the doubles cos(v) and sin(v).  The one
    definition of the rule: the chains (kr6gen.symbolic.chain, serial_from_model),
    the importers and the model's DH-frame inertias (kr6gen.model) all read it."""
    if is_quarter_turn(v):
        return [(1, 0), (0, 1), (-1, 0), (0, -1)][int(round(v / (math.pi / 2))) % 4]
    return sp.Rational(math.cos(v)), sp.Rational(math.sin(v))


def is_quarter_turn(v: float) -> bool:
    """Whether exact_angle takes v as a multiple of pi/2."""
    k = v / (math.pi / 2)
    return abs(k - round(k)) < QUARTER_TURN_TOL


def rot3(axis: int, c, s) -> sp.Matrix:
    """The rotation about axis 0 (x), 1 (y) or 2 (z) with cosine c and sine s."""
    if axis == 0:
        return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == 1:
        return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def hom(R: sp.Matrix, p) -> sp.Matrix:
    T = sp.eye(4)
    T[:3, :3] = R
    T[:3, 3] = sp.Matrix(p)
    return T


def constant_factor(f) -> sp.Matrix:
    """The exact 4x4 of a model's constant factor f (kr6gen.model.Factor with
    joint None): Rx/Ry/Rz(value) by exact_angle, Tx/Ty/Tz(value) the double's
    rational."""
    ax = "xyz".index(f.kind[1])
    if f.kind[0] == "R":
        c, s = exact_angle(f.value)
        return hom(rot3(ax, c, s), [0, 0, 0])
    p = [sp.Integer(0)] * 3
    p[ax] = sp.Rational(f.value)
    return hom(sp.eye(3), p)


@dataclass(frozen=True)
class SJoint:
    kind: str  # "R" revolute, "P" prismatic
    axis: int  # 0 x, 1 y, 2 z of its own frame
    sign: int  # +1, or -1 for a factor written Rz(-q3)
    C: sp.ImmutableMatrix  # 4x4 constant transform from frame j-1 to just before the joint

    @property
    def e(self) -> list:
        """The joint's unit axis (with its sign) in frame j."""
        v = [sp.Integer(0)] * 3
        v[self.axis] = sp.Integer(self.sign)
        return v


@dataclass(frozen=True)
class SBody:
    m: sp.Expr
    mc: tuple  # 3, first moment m c in frame j
    Io: sp.ImmutableMatrix  # 3x3, inertia about frame j's origin


@dataclass
class Serial:
    joints: list[SJoint]
    bodies: list[SBody]
    end: sp.ImmutableMatrix  # 4x4 after the last joint
    gravity: tuple  # 3, base frame [m/s^2]

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def revolute_joints(self) -> list[int]:
        return [j for j, J in enumerate(self.joints) if J.kind == "R"]

    def revolute(self, j: int) -> bool:
        return self.joints[j].kind == "R"

    @cached_property
    def q(self):
        return sp.symbols(f"q1:{self.n + 1}", real=True)

    @cached_property
    def s(self):
        return sp.symbols(f"s1:{self.n + 1}", real=True)

    @cached_property
    def c(self):
        return sp.symbols(f"c1:{self.n + 1}", real=True)

    @cached_property
    def qd(self):
        return sp.symbols(f"qd1:{self.n + 1}", real=True)

    @cached_property
    def qdd(self):
        return sp.symbols(f"qdd1:{self.n + 1}", real=True)

    def motion(self, j: int) -> tuple[sp.Matrix, list]:
        """(R, p) of joint j's motion M_j (0-based j): rotation, translation."""
        J = self.joints[j]
        if J.kind == "R":
            return rot3(J.axis, self.c[j], J.sign * self.s[j]), [sp.Integer(0)] * 3
        return sp.eye(3), [J.sign * self.q[j] if i == J.axis else sp.Integer(0)
                           for i in range(3)]

    def link(self, j: int) -> tuple[sp.Matrix, list]:
        """(R, p) of (j-1)A_j = C_j M_j (0-based j): frame j in frame j-1."""
        C = self.joints[j].C
        Rm, pm = self.motion(j)
        R = C[:3, :3] * Rm
        p = [C[i, 3] + sum((C[i, k] * pm[k] for k in range(3)), sp.Integer(0))
             for i in range(3)]
        return R, p

    def trig_subs(self) -> dict:
        out = {}
        for j, J in enumerate(self.joints):
            if J.kind == "R":
                out[self.s[j]] = sp.sin(self.q[j])
                out[self.c[j]] = sp.cos(self.q[j])
        return out


def body_from_pseudo(J: sp.Matrix) -> SBody:
    """(m, mc, Io) of Fu's pseudo-inertia J = [[int r r^T dm, m c], [m c^T, m]]
    about the same origin: Io = tr(E) 1 - E, E = int r r^T dm."""
    E = J[:3, :3]
    tr = E[0, 0] + E[1, 1] + E[2, 2]
    return SBody(J[3, 3], tuple(J[i, 3] for i in range(3)),
                 sp.ImmutableMatrix(tr * sp.eye(3) - E))


def serial_from_model(model) -> Serial:
    """The Serial of a kr6gen model: its factor list split at the joints, its
    link inertias (Fu's pseudo-inertias, kr6gen.inertia) moved into the joint
    frames and the payload merged into the last body, all exactly."""
    joints: list[SJoint] = []
    pending = sp.eye(4)
    after: list[sp.Matrix] = []  # F_j: the constant factors after joint j (Fu's link frame)
    for f in model.chain:
        if f.joint is not None:
            kind = "R" if f.kind[0] == "R" else "P"
            sign = getattr(f, "sign", 1)
            joints.append(SJoint(kind, "xyz".index(f.kind[1]), sign, sp.ImmutableMatrix(pending)))
            pending = sp.eye(4)
            after.append(sp.eye(4))
        else:
            M = constant_factor(f)
            pending = pending * M
            if after:
                after[-1] = after[-1] * M
    end = pending if joints else sp.eye(4)
    # bodies: J (pseudo-inertia) in the joint frame; frame "link" is F_j away
    bodies = []
    for j, link in enumerate(model.links):
        J = sp.Matrix(4, 4, lambda a, b: sp.Rational(float(link.pseudo[a][b])))
        if link.frame == "link":
            F = after[j]
            J = F * J * F.T
        if j == len(model.links) - 1 and model.payload is not None:
            P = sp.Matrix(4, 4, lambda a, b: sp.Rational(float(model.payload.pseudo[a][b])))
            F = after[j]  # "end": the chain's end frame, F_n after joint n
            J = J + F * P * F.T
        bodies.append(body_from_pseudo(J))
    g = tuple(sp.Rational(float(x)) for x in model.gravity)
    return Serial(joints, bodies, sp.ImmutableMatrix(end), g)
