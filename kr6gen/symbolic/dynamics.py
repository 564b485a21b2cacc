"""Lagrange-Euler dynamics after Fu (docs/PAPER.md section 5, eqs. 13-20 corrected).

    U_jk  = 0A_(k-1) Q (k-1)A_j                                  k <= j, else 0
    U_jkm = 0A_(a-1) Q (a-1)A_(b-1) Q (b-1)A_j,  a = min(k,m), b = max(k,m) <= j
    D_ik  = sum_{j >= max(i,k)}   Tr(U_jk  J_j U_ji^T)
    h_ikm = sum_{j >= max(i,k,m)} Tr(U_jkm J_j U_ji^T),   H_i = [h_ikm]_km
    h_i   = qd^T H_i qd
    c_i   = sum_{j >= i} -m_j g U_ji rbar_j = sum_j -g U_ji J_j e_4

with J_j the pseudo-inertia of link j in its own (Fu) frame, about that
frame's origin, and g = (gx, gy, gz, 0).  Indices here are 1-based as in the
formulas; Python lists are 0-based.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import sympy as sp

from .chain import Chain


def _num(x: float):
    """The exact binary value of a double: derivations run in exact rational
    arithmetic, so no coefficient depends on the order SymPy sums terms in."""
    return sp.Rational(float(x))


@dataclass
class Dynamics:
    ch: Chain

    @property
    def n(self) -> int:
        return self.ch.model.n

    # -- inertial data in Fu's link frames -------------------------------------
    @cached_property
    def pseudo_exact(self) -> list[sp.Matrix]:
        """J_j of every link in its Fu link frame, payload included, exactly:
        J_link = T J_joint T^T with T (link <- joint) the exact inverse of F_j."""
        model = self.ch.model
        numeric = self.ch if self.ch.numeric else Chain(model, numeric=True)
        out = []
        for j, link in enumerate(model.links, start=1):
            J = sp.Matrix(4, 4, lambda a, b: _num(link.pseudo[a][b]))
            if link.frame == "joint":
                T = numeric.joint_frame_to_link(j)
                J = T * J * T.T
            out.append(J)
        if model.payload is not None:  # "end" is the last link's frame
            out[-1] = out[-1] + sp.Matrix(4, 4, lambda a, b: _num(model.payload.pseudo[a][b]))
        return out

    @cached_property
    def pseudo(self) -> list[np.ndarray]:
        """The same, rounded to doubles (for numeric users)."""
        return [np.array(J.evalf(17), dtype=float) for J in self.pseudo_exact]

    def J(self, j: int) -> sp.Matrix:
        return self.pseudo_exact[j - 1]

    # -- Fu's U matrices ----------------------------------------------------------
    @cached_property
    def _A(self):
        """iA_j for all 0 <= i <= j <= n."""
        return {(i, j): self.ch.A_range(i, j) for i in range(self.n + 1)
                for j in range(i, self.n + 1)}

    @cached_property
    def _between(self):
        """The motion from joint i's frame to link j's, i < j: iA_j, except that for
        i = 0 it leaves the base factors out (they stand left of Q_1, in 0A_0)."""
        out = dict(self._A)
        for j in range(self.n + 1):
            T = sp.eye(4)
            for k in range(1, j + 1):
                T = T * self.ch.A(k)
            out[(0, j)] = T
        return out

    def U(self, j: int, k: int) -> sp.Matrix:
        """U_jk = d 0A_j / d q_k = 0A_(k-1) Q_k (k-1)A_j (Fu eq. 3.2-17)."""
        if k > j:
            return sp.zeros(4, 4)
        return (self._A[(0, k - 1)] * self.ch.Q(k) *
                self._between[(k - 1, j)]).applyfunc(sp.expand)

    def U2(self, j: int, k: int, m: int) -> sp.Matrix:
        a, b = min(k, m), max(k, m)
        if b > j:
            return sp.zeros(4, 4)
        return (self._A[(0, a - 1)] * self.ch.Q(a) * self._between[(a - 1, b - 1)] *
                self.ch.Q(b) * self._between[(b - 1, j)]).applyfunc(sp.expand)

    @cached_property
    def _U(self):
        return {(j, k): self.U(j, k) for j in range(1, self.n + 1) for k in range(1, j + 1)}

    @cached_property
    def _UJ(self):
        """U_jk J_j, reused by D and c."""
        return {(j, k): (U * self.J(j)) for (j, k), U in self._U.items()}

    @staticmethod
    def _trace_ABt(A: sp.Matrix, B: sp.Matrix):
        """Tr(A B^T) = sum of the elementwise product (rows 0..2: row 3 of U is zero)."""
        return sp.expand(sum(A[r, c] * B[r, c] for r in range(3) for c in range(4)))

    # -- the model's terms -----------------------------------------------------------
    @cached_property
    def D(self) -> sp.Matrix:
        n = self.n
        D = sp.zeros(n, n)
        for i in range(1, n + 1):
            for k in range(i, n + 1):
                e = sum((self._trace_ABt(self._UJ[(j, k)], self._U[(j, i)])
                         for j in range(max(i, k), n + 1)), sp.Integer(0))
                D[i - 1, k - 1] = D[k - 1, i - 1] = self.ch.pythagoras(e)
        return D

    @cached_property
    def H(self) -> list[sp.Matrix]:
        """H_i = [h_ikm]; symmetric in (k, m) since U_jkm = U_jmk."""
        n = self.n
        out = []
        for i in range(1, n + 1):
            Hi = sp.zeros(n, n)
            for k in range(1, n + 1):
                for m in range(k, n + 1):
                    e = sp.Integer(0)
                    for j in range(max(i, k, m), n + 1):
                        e += self._trace_ABt(self.U2(j, k, m) * self.J(j), self._U[(j, i)])
                    Hi[k - 1, m - 1] = Hi[m - 1, k - 1] = self.ch.pythagoras(e)
            out.append(Hi)
        return out

    @cached_property
    def g_row(self) -> sp.Matrix:
        gx, gy, gz = self.ch.model.gravity
        return sp.Matrix([[_num(gx), _num(gy), _num(gz), 0]])

    @cached_property
    def c(self) -> sp.Matrix:
        n = self.n
        e4 = sp.Matrix([0, 0, 0, 1])
        out = []
        for i in range(1, n + 1):
            e = sum(((-self.g_row * self._UJ[(j, i)] * e4)[0, 0] for j in range(i, n + 1)),
                    sp.Integer(0))
            out.append(self.ch.pythagoras(sp.expand(e)))
        return sp.Matrix(out)

    @cached_property
    def potential(self) -> sp.Expr:
        """P = -sum_j g 0A_j J_j e_4 (so that c = dP/dq)."""
        e4 = sp.Matrix([0, 0, 0, 1])
        e = sum(((-self.g_row * self.ch.T0[j] * self.J(j) * e4)[0, 0]
                 for j in range(1, self.n + 1)), sp.Integer(0))
        return self.ch.pythagoras(sp.expand(e))

    def h(self, qd) -> sp.Matrix:
        """h_i = qd^T H_i qd, written with the symmetry of H_i (k < m terms doubled)."""
        n = self.n
        out = []
        for Hi in self.H:
            e = sp.Integer(0)
            for k in range(n):
                e += Hi[k, k] * qd[k] ** 2
                for m in range(k + 1, n):
                    e += 2 * Hi[k, m] * qd[k] * qd[m]
            out.append(e)
        return sp.Matrix(out)
