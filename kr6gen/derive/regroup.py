"""Grouped inertial parameters: the same joint torques from fewer non-zero ones.

Newton-Euler, composite rigid bodies and every joint-space term (D, h, H_i, c,
tau) are linear in each body's parameters (m, the first moment mc, the inertia
Io about the frame's origin), and part of a body's parameters may ride on the
body before it without changing any joint torque (Khalil and Kleinfinger's
grouping, which gives the base parameters of identification):

* revolute joint j about its axis e through frame j's origin: the part
  P = (m, (mc.e) e, lam (1 - e e^T)) of body j is invariant under any rotation
  about e.  Its kinetic energy 1/2 m v.v + v.(w x (mc.e) e) + 1/2 lam |w x e|^2
  and its potential energy do not change when w gains qd_j e, so P moves
  exactly to the frame just before the joint (the constant transform C_j from
  frame j-1).  With lam = Io_bb for one axis b across the joint, body j keeps
  (0, mc - (mc.e) e, Io - lam (1 - e e^T)): no mass, no first moment along the
  axis, one inertia entry zero;
* prismatic joint j: body j turns as body j-1 does, so the inertia part
  P = (0, 0, Io) (no mass, no first moment: its moments do not depend on the
  origin) moves to body j-1, and body j keeps (m, mc, 0);
* what reaches the base (before joint 1) moves no joint and is dropped.

Bodies are grouped from the last to the first, so body j-1 has received body
j's part before its own grouping; everything is exact (rational arithmetic on
the 4x4 pseudo-inertias, which move by C J C^T).  The kinetic energy and the
joint torques are those of the original chain; the potential energy differs
by the constant the base took, so the energies are derived from the original
bodies."""

from __future__ import annotations

import sympy as sp

from .serial import SBody, Serial, body_from_pseudo


def pseudo(b: SBody) -> sp.Matrix:
    """Fu's pseudo-inertia [[E, mc], [mc^T, m]], E = tr(Io)/2 1 - Io."""
    Io = sp.Matrix(b.Io)
    E = (Io.trace() / 2) * sp.eye(3) - Io
    J = sp.zeros(4, 4)
    J[:3, :3] = E
    for i in range(3):
        J[i, 3] = J[3, i] = b.mc[i]
    J[3, 3] = b.m
    return J


def split(ch: Serial, j: int, b: SBody) -> tuple[SBody, SBody]:
    """(kept, moved) of body j (0-based): kept stays on body j, moved is the part
    that may ride on the frame just before joint j (in frame j's coordinates)."""
    J = ch.joints[j]
    k = J.axis
    Io = sp.Matrix(b.Io)
    z3 = sp.zeros(3, 3)
    if J.kind == "P":
        return SBody(b.m, b.mc, sp.ImmutableMatrix(z3)), \
            SBody(sp.Integer(0), (sp.Integer(0),) * 3, sp.ImmutableMatrix(Io))
    across = [i for i in range(3) if i != k]
    lam = Io[across[1], across[1]]
    P = sp.zeros(3, 3)
    for i in across:
        P[i, i] = lam
    mc_axis = tuple(b.mc[i] if i == k else sp.Integer(0) for i in range(3))
    kept = SBody(sp.Integer(0), tuple(b.mc[i] - mc_axis[i] for i in range(3)),
                 sp.ImmutableMatrix(Io - P))
    return kept, SBody(b.m, mc_axis, sp.ImmutableMatrix(P))


def grouped(ch: Serial) -> Serial:
    """The chain with grouped bodies: the same joint torques, D, h, H_i and c."""
    bodies = list(ch.bodies)
    for j in reversed(range(ch.n)):
        kept, moved = split(ch, j, bodies[j])
        bodies[j] = kept
        if j > 0:
            C = sp.Matrix(ch.joints[j].C)
            Jp = pseudo(bodies[j - 1]) + C * pseudo(moved) * C.T
            bodies[j - 1] = body_from_pseudo(Jp)
    return Serial(list(ch.joints), bodies, ch.end, ch.gravity)


def nonzero(ch: Serial) -> int:
    """The number of non-zero parameters (10 per body at most)."""
    out = 0
    for b in ch.bodies:
        Io = b.Io
        out += (b.m != 0) + sum(x != 0 for x in b.mc)
        out += sum(Io[i, k] != 0 for i in range(3) for k in range(i, 3))
    return int(out)
