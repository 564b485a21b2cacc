"""The joint-torque regressor of a serial chain: tau = Y(q, qd, qdd) pi.

The inverse dynamics of a rigid chain is linear in each body's inertial
parameters, and a drive train adds terms linear in its own.  The parameter
vector pi is, in this order:

* per link j = 1..n, the ten standard parameters of body j in its joint frame
  (the frame right after joint j's motion, kr6gen.derive.serial), in
  Pinocchio's order, the one the runtime payload argument shares
  (kr6gen.parameters)
      [m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]
  with m the mass [kg], mc = m c the first moment [kg m] and I the inertia
  tensor about the frame's origin [kg m^2] (Serial's Io; I_xy the tensor's
  element -integral(x y dm));
* then, with `drive`, per joint j = 1..n the four drive parameters
      [I_a, F_v, F_c, F_o]
  adding I_a qdd_j + F_v qd_j + F_c sign(qd_j) + F_o to tau_j: I_a the rotor
  inertia reflected to the joint (gear ratio squared times the rotor's; it
  sits on D's diagonal), F_v viscous friction, F_c Coulomb friction with the
  exact sign (sign(0) = 0), F_o a constant offset (a torque sensor's or a
  current loop's bias).  For a prismatic joint the same four are a reflected
  mass [kg] and friction forces [N s/m, N, N].

Derivation (the body Jacobian form of Newton-Euler).  The outward recursion
gives each body's angular velocity w_j, angular acceleration dw_j and the
acceleration a_j of its frame's origin, gravity entering as an acceleration
-g of the base, all in frame j (the same recursion as
kr6gen.derive.recursive.rnea).  Body j's wrench about its origin is
    f = m a + dw x mc + w x (w x mc),   n = I dw + w x (I w) + mc x a,
and joint i <= j carries its share tau_i = v_ij . f + z_ij . n, where
(z_ij, v_ij) is joint i's column of body j's Jacobian at body j's origin in
frame j (the unit twist of joint i seen by body j): (e_i, 0) for a revolute
joint i = j, (0, e_i) for a prismatic one, and outwards
    z_ij = R_j^T z_i(j-1),   v_ij = R_j^T (v_i(j-1) + z_i(j-1) x p_j),
with (R_j, p_j) frame j in frame j-1.  So block (i, j) of Y, the ten
coefficients of body j's parameters in tau_i, is
    m:     v . a
    mc:    v x dw + w (w . v) - v (w . w) + a x z
    I_ab:  z_a dw_b + z_b dw_a + u_a w_b + u_b w_a   (a != b),  u = z x w
    I_aa:  z_a dw_a + u_a w_a
and zero for i > j.  Every vector is a named intermediate (Binder), so the
derivation grows with the n (n + 1) / 2 blocks, not with the depth of the
expressions: 7 joints in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import sympy as sp

from ..derive.binder import Binder
from ..derive.recursive import cross, mtv
from ..derive.serial import Serial
from ..parameters import INERTIA_INDEX, PARAMETERS
from .evaluate import Compiled

ZERO = sp.Integer(0)

# a link's ten, the order the runtime payload shares (kr6gen.parameters); I_ab's
# (row, column) in INERTIA_INDEX
LINK_KINDS = PARAMETERS
DRIVE_KINDS = ("I_a", "F_v", "F_c", "F_o")
_LINK_UNITS = {"m": "kg", "mc": "kg m", "I": "kg m^2"}
_DRIVE_UNITS = {"R": {"I_a": "kg m^2", "F_v": "N m s/rad", "F_c": "N m", "F_o": "N m"},
                "P": {"I_a": "kg", "F_v": "N s/m", "F_c": "N", "F_o": "N"}}


@dataclass(frozen=True)
class Param:
    """One standard parameter: its name (kind and 1-based joint, "I_zz2"),
    kind, joint and unit."""

    name: str
    kind: str
    joint: int
    unit: str

    @property
    def is_drive(self) -> bool:
        return self.kind in DRIVE_KINDS


def standard_params(ch: Serial, drive: bool = True) -> tuple[Param, ...]:
    """The parameter vector's entries, in the order of the module docstring."""
    out = []
    for j in range(ch.n):
        for k in LINK_KINDS:
            out.append(Param(f"{k}{j + 1}", k, j + 1, _LINK_UNITS[k.split("_")[0]]))
    if drive:
        for j, J in enumerate(ch.joints):
            for k in DRIVE_KINDS:
                out.append(Param(f"{k}{j + 1}", k, j + 1, _DRIVE_UNITS[J.kind][k]))
    return tuple(out)


def pi_from_serial(ch: Serial, drive=None) -> np.ndarray:
    """The standard parameters of the chain's bodies (exact values rounded to
    double), followed by `drive` (an (n, 4) array-like of [I_a, F_v, F_c, F_o]
    per joint) when given."""
    out = []
    for b in ch.bodies:
        Io = b.Io
        out += [b.m, *b.mc] + [Io[a, c] for a, c in INERTIA_INDEX.values()]
    pi = np.array([float(x) for x in out])
    if drive is not None:
        d = np.asarray(drive, float).reshape(ch.n, 4)
        pi = np.concatenate([pi, d.ravel()])
    return pi


@dataclass
class Regressor:
    """Y of a chain as named intermediates and entries.

    defs     [(symbol, expression)]: the named intermediates, in order
    Y        n rows of len(params) expressions in defs and the inputs
    params   the standard parameters (columns), standard_params(chain, drive)
    sg       sign(qd_j) as input symbols sg1..sgn (the drive's Coulomb columns)

    Inputs: q_j of the prismatic joints, s_j = sin q_j and c_j = cos q_j of the
    revolute ones, qd_j, qdd_j, and sg_j = sign(qd_j) (exactly -1, 0 or 1).
    """

    chain: Serial
    defs: list
    Y: list
    params: tuple
    drive: bool
    sg: tuple = field(default=())

    @property
    def n(self) -> int:
        return self.chain.n

    @property
    def inputs(self) -> tuple:
        ch = self.chain
        return (*ch.q, *ch.s, *ch.c, *ch.qd, *ch.qdd, *self.sg)

    def column(self, k: int) -> list:
        return [self.Y[i][k] for i in range(self.n)]

    def outputs(self, target: str = "Y", columns=None) -> list[tuple[str, sp.Expr]]:
        """(C lvalue, expression) row-major: target[i * ncols + k] = Y_ik (of the
        given columns, all by default), for kr6gen.codegen.ir.build_block
        with defs=self.defs, names=self.names() and prologue=self.prologue()."""
        cols = list(range(len(self.params))) if columns is None else list(columns)
        return [(f"{target}[{i * len(cols) + a}]", self.Y[i][k])
                for i in range(self.n) for a, k in enumerate(cols)]

    def names(self, q: str = "q", qd: str = "qd", qdd: str = "qdd") -> dict:
        """C spelling of the inputs: q[j], qd[j], qdd[j] (0-based arrays), and the
        prologue's temporaries s1.., c1.. and sg1.."""
        ch = self.chain
        out = {}
        for j in range(ch.n):
            out[ch.q[j]] = f"{q}[{j}]"
            out[ch.qd[j]] = f"{qd}[{j}]"
            out[ch.qdd[j]] = f"{qdd}[{j}]"
            out[ch.s[j]], out[ch.c[j]] = str(ch.s[j]), str(ch.c[j])
        for s in self.sg:
            out[s] = str(s)
        return out

    def prologue(self) -> list[tuple[str, sp.Expr]]:
        """s_j = sin(q_j), c_j = cos(q_j) of the revolute joints, for build_block.
        The signs sg_j = sign(qd_j) are not IR expressions: the kernel computes
        them exactly before the block, sg_j = (qd_j > 0) - (qd_j < 0)
        (sign_inputs names them)."""
        ch = self.chain
        out = []
        for j, J in enumerate(ch.joints):
            if J.kind == "R":
                out += [(str(ch.s[j]), sp.sin(ch.q[j])), (str(ch.c[j]), sp.cos(ch.q[j]))]
        return out

    def sign_inputs(self) -> list[tuple[str, sp.Symbol]]:
        """[(name of sg_j, qd_j)]: sg_j = sign(qd_j), -1, 0 or +1."""
        return [(str(s), self.chain.qd[j]) for j, s in enumerate(self.sg)]

    @cached_property
    def _numeric(self) -> Compiled:
        flat = [self.Y[i][k] for i in range(self.n) for k in range(len(self.params))]
        return Compiled(self.inputs, self.defs, flat, mode="numpy")

    def numeric(self, q, qd, qdd, columns=None) -> np.ndarray:
        """Y at samples: q, qd, qdd of shape (N, n) (or (n,)); returns (N, n, ncols)."""
        return evaluate_rows(self, self._numeric, q, qd, qdd, columns)


def state_inputs(ch: Serial, q, qd, qdd, sg=None) -> list:
    """The inputs of a chain's expressions (q, s, c, qd, qdd[, sg]) from sample
    arrays (N, n): sin and cos of every joint (only the revolute ones are read),
    sg = sign(qd) unless given."""
    q, qd, qdd = (np.atleast_2d(np.asarray(x, float)) for x in (q, qd, qdd))
    cols = [q[:, j] for j in range(ch.n)]
    cols += [np.sin(q[:, j]) for j in range(ch.n)] + [np.cos(q[:, j]) for j in range(ch.n)]
    cols += [qd[:, j] for j in range(ch.n)] + [qdd[:, j] for j in range(ch.n)]
    s = np.sign(qd) if sg is None else np.atleast_2d(np.asarray(sg, float))
    return cols, [s[:, j] for j in range(ch.n)]


def evaluate_rows(reg: Regressor, fn: Compiled, q, qd, qdd, columns=None) -> np.ndarray:
    cols, sgs = state_inputs(reg.chain, q, qd, qdd)
    vals = cols + (sgs if reg.sg else [])
    N = cols[0].shape[0]
    P = len(reg.params)
    out = fn.array(*vals).reshape(N, reg.n, P)
    return out if columns is None else out[:, :, list(columns)]


def _kinematics(ch: Serial, B: Binder):
    """Outward recursion: (w_j, dw_j, a_j) in frame j and (R_j, p_j) of each link."""
    w, dw = [ZERO] * 3, [ZERO] * 3
    a = [-g for g in ch.gravity]
    W, DW, A, L = [], [], [], []
    for j in range(ch.n):
        J = ch.joints[j]
        R, p = ch.link(j)
        e, vj, aj = J.e, ch.qd[j], ch.qdd[j]
        ap = [a[i] + cross(dw, p)[i] + cross(w, cross(w, p))[i] for i in range(3)]
        ap = mtv(R, B.vec(ap, f"yap{j + 1}"))
        wr = B.vec(mtv(R, w), f"ywr{j + 1}")
        dwr = mtv(R, dw)
        if J.kind == "R":
            w_j = [wr[i] + vj * e[i] for i in range(3)]
            dw_j = [dwr[i] + aj * e[i] + cross(wr, [vj * x for x in e])[i] for i in range(3)]
            a_j = ap
        else:
            w_j, dw_j = wr, dwr
            a_j = [ap[i] + aj * e[i] + 2 * cross(wr, [vj * x for x in e])[i] for i in range(3)]
        w, dw, a = B.vec(w_j, f"yw{j + 1}"), B.vec(dw_j, f"ydw{j + 1}"), B.vec(a_j, f"ya{j + 1}")
        W.append(w)
        DW.append(dw)
        A.append(a)
        L.append((R, p))
    return W, DW, A, L


def _dot(a, b):
    return sum((x * y for x, y in zip(a, b)), ZERO)


def _block(B: Binder, z, v, w, dw, a, ww, tag: str) -> list:
    """The ten coefficients of body j's parameters in tau_i (module docstring)."""
    zero_z = all(x == 0 for x in z)
    zero_v = all(x == 0 for x in v)
    out = [_dot(v, a)]
    if zero_v:
        mc = cross(a, z)
    else:
        wv = B(_dot(w, v), f"{tag}wv")
        cvd = cross(v, dw)
        acz = cross(a, z)
        mc = [cvd[i] + w[i] * wv - v[i] * ww + acz[i] for i in range(3)]
    out += mc
    if zero_z:
        out += [ZERO] * 6
    else:
        u = B.vec(cross(z, w), f"{tag}u")
        for kind in LINK_KINDS[4:]:
            p, r = INERTIA_INDEX[kind]
            if p == r:
                out.append(z[p] * dw[p] + u[p] * w[p])
            else:
                out.append(z[p] * dw[r] + z[r] * dw[p] + u[p] * w[r] + u[r] * w[p])
    return out


def joint_twists(B: Binder, ch: Serial, L, Z: dict, V: dict, j: int) -> None:
    """Joint i's unit twist (z_ij, v_ij) in frame j, for i <= j, into Z and V: those
    of frame j - 1 carried over by frame j's rotation R and offset p (L[j]), and
    joint j's own (its axis; a prismatic joint's as a translation)."""
    J = ch.joints[j]
    R, p = L[j]
    for i in range(j):
        zp, vp = Z[i, j - 1], V[i, j - 1]
        Z[i, j] = B.vec(mtv(R, zp), f"yz{i + 1}_{j + 1}")
        zxp = cross(zp, p)
        V[i, j] = B.vec(mtv(R, [vp[k] + zxp[k] for k in range(3)]), f"yv{i + 1}_{j + 1}")
    Z[j, j] = J.e if J.kind == "R" else [ZERO] * 3
    V[j, j] = [ZERO] * 3 if J.kind == "R" else J.e


def regressor(ch: Serial, drive: bool = True) -> Regressor:
    """Y(q, qd, qdd) of the chain, tau = Y pi (module docstring)."""
    n = ch.n
    B = Binder()
    W, DW, A, L = _kinematics(ch, B)
    params = standard_params(ch, drive)
    P = len(params)
    Y = [[ZERO] * P for _ in range(n)]
    Z: dict = {}
    V: dict = {}
    for j in range(n):
        joint_twists(B, ch, L, Z, V, j)
        ww = B(_dot(W[j], W[j]), f"yww{j + 1}")
        for i in range(j + 1):
            blk = _block(B, Z[i, j], V[i, j], W[j], DW[j], A[j], ww, f"yb{i + 1}_{j + 1}")
            for k, x in enumerate(blk):
                Y[i][10 * j + k] = x
    return Regressor(ch, B.defs, Y, params, drive, drive_columns(Y, ch, n, drive))


def drive_columns(Y: list, ch, n: int, drive: bool) -> tuple:
    """Joint j's four drive columns of Y (rotor inertia I_a, viscous F_v, Coulomb F_c,
    offset F_o: qdd_j, qd_j, sign(qd_j), 1) written into row j after the 10 n link
    columns, for either form of the regressor; returns the symbols standing for
    sign(qd_j) (none without the drive train)."""
    if not drive:
        return ()
    sg = tuple(sp.symbols(f"sg1:{n + 1}", real=True))
    for j in range(n):
        base = 10 * n + 4 * j
        Y[j][base:base + 4] = [ch.qdd[j], ch.qd[j], sg[j], sp.Integer(1)]
    return sg
