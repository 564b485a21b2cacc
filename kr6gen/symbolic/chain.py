"""The transform chain of eq. (2) as SymPy 4x4 homogeneous matrices.

Joint rotations enter through the symbols s_j = sin(q_j), c_j = cos(q_j),
never through sin(q2 + q3) and the like: the generated kernels compute the
sine and cosine of each joint angle once (RobCoGen's rule) and everything else
is products and sums.  (The one exception is made at code generation, not
here: kr6gen.kernels.angle_sum_block rewrites a kernel with sin and cos of
q_j + q_{j+1} when that saves sin/cos evaluations, as for gravity, or
operations, as for FK, the Jacobian and D.)  d/dq_j acts on such
expressions as
    d f/d q_j = c_j * df/ds_j - s_j * df/dc_j.

Link frames follow Fu (and the grouping of eq. (2)): link frame j is the chain
up to, not including, the rotation of joint j + 1; the last link's frame is
the chain's end frame.  So (j-1)A_j = Rz(q_j) F_j with F_j constant, and the
z axis of frame j - 1 is joint j's axis, as Fu's U_jk formula needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import sympy as sp

from ..derive.serial import exact_angle, hom, rot3
from ..model import Model


def rot(axis: str, c, s) -> sp.Matrix:
    """The 4x4 rotation about axis "x", "y" or "z" with cosine c and sine s."""
    return hom(rot3("xyz".index(axis), c, s), [0, 0, 0])


def trans(axis: str, d) -> sp.Matrix:
    T = sp.eye(4)
    T["xyz".index(axis), 3] = d
    return T


# The derivative generator of a rotation about z (Fu's Q): d Rz(q)/dq = Q Rz(q).
Q = sp.Matrix([[0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]])


def generator(kind: str, sign: int = 1) -> sp.Matrix:
    """Fu's Q for a joint's motion M(q) (dM/dq = Q M): a rotation about x, y, z or a
    translation along one, with the factor's sign (Rz(-q3): -Q)."""
    G = sp.zeros(4, 4)
    ax = "xyz".index(kind[1])
    if kind[0] == "T":
        G[ax, 3] = 1
    else:
        a, b = [(1, 2), (2, 0), (0, 1)][ax]  # d R_x/dq at 0 has (2,1) = 1, (1,2) = -1, ...
        G[b, a], G[a, b] = 1, -1
    return sign * G


@dataclass
class Chain:
    model: Model
    numeric: bool = True  # lengths as numbers (True) or as the symbols L1, L2, ...

    def __post_init__(self):
        n = self.model.n
        self.q = sp.symbols(f"q1:{n + 1}", real=True)
        self.s = sp.symbols(f"s1:{n + 1}", real=True)
        self.c = sp.symbols(f"c1:{n + 1}", real=True)
        self.length_symbols = {k: sp.Symbol(k, positive=True) for k in self.model.lengths}
        self.joint_factor = {f.joint: f for f in self.model.chain if f.joint is not None}

    def revolute(self, j: int) -> bool:
        """Joint j (0-based) rotates: it enters through s_j, c_j; a prismatic
        joint through q_j itself."""
        return self.joint_factor[j].kind[0] == "R"

    @property
    def revolute_joints(self) -> list[int]:
        return [j for j in range(self.model.n) if self.revolute(j)]

    def Q(self, j: int) -> sp.Matrix:
        """Fu's derivative generator of joint j (1-based, as in the formulas)."""
        f = self.joint_factor[j - 1]
        return generator(f.kind, f.sign)

    # -- elementary factors -------------------------------------------------
    def length(self, f) -> sp.Expr:
        if f.length_name is None or self.numeric:
            return sp.Rational(f.value)  # exact binary value: order-independent sums
        sign = -1 if f.value < 0 else 1
        return sign * self.length_symbols[f.length_name]

    def factor_matrix(self, f) -> sp.Matrix:
        if f.joint is not None:
            if f.kind[0] == "T":
                return trans(f.kind[1], f.sign * self.q[f.joint])
            return rot(f.kind[1], self.c[f.joint], f.sign * self.s[f.joint])
        if f.kind[0] == "R":
            return rot(f.kind[1], *exact_angle(f.value))
        return trans(f.kind[1], self.length(f))

    @cached_property
    def groups(self) -> tuple[sp.Matrix, list[sp.Matrix]]:
        """(base, [F_1..F_n]): 0A_0 = base, (j-1)A_j = Rz(q_j) F_j."""
        base = sp.eye(4)
        after = []
        for f in self.model.chain:
            if f.joint is not None:
                after.append(sp.eye(4))
            elif after:
                after[-1] = after[-1] * self.factor_matrix(f)
            else:
                base = base * self.factor_matrix(f)
        return base, after

    def A(self, j: int) -> sp.Matrix:
        """(j-1)A_j = M_j F_j, j = 1..n: joint j's motion, then the constant factors
        up to the next joint."""
        return self.factor_matrix(self.joint_factor[j - 1]) * self.groups[1][j - 1]

    def A_range(self, i: int, j: int) -> sp.Matrix:
        """iA_j for 0 <= i <= j <= n (0A_j includes the base factors)."""
        T = self.groups[0] if i == 0 else sp.eye(4)
        for k in range(i + 1, j + 1):
            T = T * self.A(k)
        return T

    @cached_property
    def T0(self) -> list[sp.Matrix]:
        """[0A_0, 0A_1, ..., 0A_n], built incrementally."""
        out = [self.groups[0]]
        for j in range(1, self.model.n + 1):
            out.append(sp.Matrix(out[-1] * self.A(j)).applyfunc(sp.expand))
        return out

    def joint_frame_to_link(self, j: int) -> sp.Matrix:
        """T (link frame j <- joint frame j) = F_j^-1, the joint frame being the frame
        right after Rz(q_j)."""
        F = self.groups[1][j - 1]
        R, p = F[:3, :3], F[:3, 3]
        Ti = sp.eye(4)
        Ti[:3, :3] = R.T
        Ti[:3, 3] = -R.T * p
        return Ti

    # -- derivatives --------------------------------------------------------
    def d(self, expr, k: int):
        """d expr / d q_k (k = 1..n) for an expression in the s, c symbols (and the q
        of prismatic joints)."""
        if not self.revolute(k - 1):
            return sp.expand(sp.diff(expr, self.q[k - 1]))
        s, c = self.s[k - 1], self.c[k - 1]
        return sp.expand(sp.diff(expr, s) * c - sp.diff(expr, c) * s)

    def trig_subs(self) -> dict:
        """s_j -> sin(q_j), c_j -> cos(q_j): back to functions of q."""
        out = {}
        for j in self.revolute_joints:
            out[self.s[j]] = sp.sin(self.q[j])
            out[self.c[j]] = sp.cos(self.q[j])
        return out

    def pythagoras(self, expr):
        """Reduce a polynomial in s, c modulo s_j^2 + c_j^2 = 1 (c_j^2 -> 1 - s_j^2)."""
        expr = sp.expand(expr)
        for j in self.revolute_joints:
            s, c = self.s[j], self.c[j]
            expr = sp.expand(expr.subs(c**2, 1 - s**2))
            # odd powers above 2: c^3 = c (1 - s^2), handled by repeated subs
            for p in (4, 3):
                expr = sp.expand(expr.subs(c**p, c**(p - 2) * (1 - s**2)))
        return expr
