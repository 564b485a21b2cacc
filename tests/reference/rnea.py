"""Reference rigid-body dynamics of a kr6gen model: recursive Newton-Euler.

A test oracle for the symbolic Lagrange-Euler path, written separately from it:
it reads only the parsed model (chain factors, inertias, gravity) and does
plain float64 numpy in the base frame.

Conventions
-----------
* The chain is a product of 4x4 homogeneous factors, each right-multiplied
  (moving frames).  The fixed factors before Rz(q1) are the base offset; the
  base frame is inertial and model.gravity is given in it.
* Joint frame i: the chain product up to and including Rz(q_i).  Its origin
  p_i lies on joint i's axis, its z axis z_i is that axis.
* Link frame i (Fu): the chain product up to, not including, Rz(q_{i+1}); the
  last link frame is the end frame (product of all factors).  Joint frame i
  and link frame i are both fixed to body i.
* Body i (0-based) carries model.links[i], expressed in its joint or link
  frame; the payload (end frame) is rigidly attached to the last body.
* Inertia: Fu's pseudo-inertia J about the frame origin, decoded to
  (m, c, I_c) by kr6gen.inertia.central_from_pseudo; in the base frame
  c_w = R c + o and I_w = R I_c R^T, with (R, o) the frame's pose.
* tau = D(q) qdd + h(q, qd) + c(q) is the torque the motors supply; c(q) is
  the gravity term, P(q) = -sum m g . p_com the potential energy.
"""

from __future__ import annotations

import numpy as np

from kr6gen.inertia import central_from_pseudo

__all__ = ["frames", "fk", "inverse_dynamics", "mass_matrix", "coriolis",
           "gravity_torque", "kinetic_energy", "potential_energy"]

_AXIS = {"x": 0, "y": 1, "z": 2}


def _factor(kind: str, value: float) -> np.ndarray:
    """The 4x4 matrix of one elementary factor Rx|Ry|Rz(angle) or Tx|Ty|Tz(length)."""
    T = np.eye(4)
    k = _AXIS[kind[1]]
    if kind[0] == "T":
        T[k, 3] = value
        return T
    i, j = (k + 1) % 3, (k + 2) % 3  # x: (y, z), y: (z, x), z: (x, y)
    c, s = np.cos(value), np.sin(value)
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def frames(model, q) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(joint_frames, link_frames): the n joint frames and n link frames (base <- frame)
    at q; link_frames[-1] is the end frame."""
    q = np.asarray(q, float).reshape(model.n)
    joint_frames, link_frames = [None] * model.n, [None] * model.n
    T = np.eye(4)
    for f in model.chain:
        if f.joint is None:
            T = T @ _factor(f.kind, f.value)
            continue
        if f.joint > 0:
            link_frames[f.joint - 1] = T
        T = T @ _factor("Rz", q[f.joint])
        joint_frames[f.joint] = T
    link_frames[-1] = T
    return joint_frames, link_frames


def fk(model, q) -> np.ndarray:
    """4x4 pose of the end frame in the base frame."""
    return frames(model, q)[1][-1]


def _parts(model, joint_frames, link_frames):
    """For each body, its rigid parts as (m, c, I) in the base frame: mass, centre of
    mass, inertia tensor about the centre of mass."""
    placed = [(i, link, (joint_frames if link.frame == "joint" else link_frames)[i])
              for i, link in enumerate(model.links)]
    if model.payload is not None:
        placed.append((model.n - 1, model.payload, link_frames[-1]))
    parts = [[] for _ in range(model.n)]
    for i, inertia, T in placed:
        m, c, Ic = central_from_pseudo(inertia.J)
        R = T[:3, :3]
        parts[i].append((m, R @ c + T[:3, 3], R @ Ic @ R.T))
    return parts


def _forward(model, q, qd, qdd, base_accel):
    """Forward recursion. For each body i: (p, z, w, dw, v, a) = joint i's origin and
    axis, the body's angular velocity and acceleration, and the velocity and
    acceleration of the point p (all in the base frame)."""
    q, qd, qdd = (np.asarray(x, float).reshape(model.n) for x in (q, qd, qdd))
    joint_frames, link_frames = frames(model, q)
    w, dw, v, a = np.zeros(3), np.zeros(3), np.zeros(3), np.asarray(base_accel, float)
    p_prev = np.zeros(3)  # any point of the (fixed) base
    state = []
    for i in range(model.n):
        p, z = joint_frames[i][:3, 3], joint_frames[i][:3, 2]
        r = p - p_prev  # p_i is fixed in body i-1 as well: carry v, a across it
        v = v + np.cross(w, r)
        a = a + np.cross(dw, r) + np.cross(w, np.cross(w, r))
        dw = dw + z * qdd[i] + np.cross(w, z * qd[i])
        w = w + z * qd[i]
        state.append((p, z, w, dw, v, a))
        p_prev = p
    return _parts(model, joint_frames, link_frames), state


def _rnea(model, q, qd, qdd, with_gravity: bool) -> np.ndarray:
    g = np.asarray(model.gravity, float) if with_gravity else np.zeros(3)
    # Gravity enters as an upward acceleration -g of the base (equivalence principle).
    parts, state = _forward(model, q, qd, qdd, -g)
    tau = np.zeros(model.n)
    f, nm, p_child = np.zeros(3), np.zeros(3), None  # force, moment about p_child
    for i in reversed(range(model.n)):
        p, z, w, dw, v, a = state[i]
        if p_child is not None:
            nm = nm + np.cross(p_child - p, f)  # the child's wrench, moment moved to p
        for m, c, I in parts[i]:
            r = c - p
            F = m * (a + np.cross(dw, r) + np.cross(w, np.cross(w, r)))  # m a_com
            f = f + F
            nm = nm + np.cross(r, F) + I @ dw + np.cross(w, I @ w)  # Newton-Euler about p
        tau[i] = z @ nm
        p_child = p
    return tau


def inverse_dynamics(model, q, qd, qdd) -> np.ndarray:
    """tau = D(q) qdd + h(q, qd) + c(q), gravity from model.gravity included."""
    return _rnea(model, q, qd, qdd, True)


def mass_matrix(model, q) -> np.ndarray:
    """D(q), column k = RNEA torque for qdd = e_k, qd = 0, no gravity."""
    zero = np.zeros(model.n)
    return np.column_stack([_rnea(model, q, zero, e, False) for e in np.eye(model.n)])


def coriolis(model, q, qd) -> np.ndarray:
    """h(q, qd): centrifugal and Coriolis torques (qdd = 0, no gravity)."""
    return _rnea(model, q, qd, np.zeros(model.n), False)


def gravity_torque(model, q) -> np.ndarray:
    """c(q): torque that holds the arm still against gravity."""
    zero = np.zeros(model.n)
    return _rnea(model, q, zero, zero, True)


def kinetic_energy(model, q, qd) -> float:
    """K = sum over parts of 1/2 m |v_com|^2 + 1/2 w^T I w."""
    parts, state = _forward(model, q, qd, np.zeros(model.n), np.zeros(3))
    K = 0.0
    for body, (p, z, w, dw, v, a) in zip(parts, state):
        for m, c, I in body:
            vc = v + np.cross(w, c - p)
            K += 0.5 * m * (vc @ vc) + 0.5 * (w @ I @ w)
    return float(K)


def potential_energy(model, q) -> float:
    """P = -sum m g . p_com (grows with height for g = (0, 0, -9.81))."""
    joint_frames, link_frames = frames(model, q)
    g = np.asarray(model.gravity, float)
    return float(-sum(m * (g @ c) for body in _parts(model, joint_frames, link_frames)
                      for m, c, I in body))
