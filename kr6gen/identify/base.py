"""Base parameters: a minimal set of parameter combinations that the joint
torques determine, the regrouping map from the standard parameters, and the
base regressor.

The columns of Y (regressor.py) are functions of the state (q, qd, qdd).  Some
are identically zero (the parameter never moves a joint: the mass of the first
link of an arm on a vertical first axis), others are fixed linear combinations
of the rest (a point mass at the origin of frame j + 1 acts on the joints as a
change of body j's first and second moments).  With the columns split into
kept ones Y_1 (independent) and the others Y_2 = Y_1 K,

    Y pi = Y_1 pi_1 + Y_2 pi_2 = Y_1 (pi_1 + K pi_2) = Y_b beta,

so beta = pi_1 + K pi_2 are the base parameters and Y_b = Y_1 the base
regressor.  They are found in two steps:

1. numerically: Y stacked at random states, columns scaled to unit norm,
   QR with column pivoting gives the rank r; which columns to keep is then
   decided greedily in a fixed priority order (a column is kept when it is
   not in the span of the columns kept before it: the diagonal of the
   unpivoted QR in that order), so the choice is deterministic and reads like
   the classical regrouping (Khalil & Dombre): for a revolute joint about axis
   a (b, c the next axes in cyclic order) the priority is I_aa, I_bb, I_bc,
   I_ab, I_ac, mc_b, mc_c, then I_cc, mc_a, m; for a prismatic joint m, the
   first moments, then the inertia; links from the base outwards (outer
   links' parameters regroup into inner ones: "I_zz2 + 0.4624 m3 + ..."), the
   drive parameters last (the reflected rotor inertia of a vertical first axis
   regroups into I_zz1);
2. exactly: the columns are evaluated in rational arithmetic (Fraction) at
   random rational states (s_j, c_j a rational point of the unit circle,
   ((1 - t^2), 2 t) / (1 + t^2)), where the chain's constants are exact
   (kr6gen.derive.serial).  The kept columns have full rank there modulo a
   large prime (a nonzero minor modulo p is a nonzero integer), which proves
   them independent as functions.  Each other column's K is solved exactly on
   the kept columns the numeric solution involves, and Y_2 = Y_1 K is checked
   exactly at every row, including check_states (4) states drawn only for
   the check.  Y_2 - Y_1 K is a vector of rational functions of the state
   whose numerators have total degree d <= 6 n + 2 in (t_j, qd_j, qdd_j)
   (each entry is at most cubic in each joint's s_j, c_j); a nonzero one
   vanishes at a random state, each coordinate from 2000 values, with
   probability at most d / 2000 (Schwartz-Zippel), so a wrong K passes the
   4 check states with probability below (d / 2000)^4: 4e-7 for 7 joints.  K comes out with small rationals (0, +-1, +-2, ...)
   where the grouping is structural and exact polynomials of the chain's
   lengths where it is geometric.  A chain whose rotations are not exactly
   orthonormal (read from a URDF's rpy angles) cannot have exact dependences;
   its check allows a residual proportional to the defect (DEFECT_FACTOR).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property

import numpy as np
import scipy.linalg
import sympy as sp

from ..derive.serial import Serial
from .evaluate import Compiled
from .regressor import INERTIA_INDEX, LINK_KINDS, Regressor, evaluate_rows

# rank decision of the numeric step: |R_kk| / |R_00| of the column-scaled,
# pivoted QR; exact dependences sit at ~1e-15, the weakest independent
# columns of the test arms at 2e-2 or more (the gap is reported, the exact
# step confirms)
RANK_TOL = 1e-9


# numerically zero columns: norm below this fraction of the largest column's
# (rounding noise of an identically zero column, ~1e-17; the exact step
# confirms that each is zero)
ZERO_TOL = 1e-12
# entries of the numeric K (columns scaled to unit norm) taken into the exact
# solve: a geometric coefficient as small as 1e-12 (a URDF rpy 5e-12 away from
# pi/2) is kept, rounding noise (~1e-15 times cond) mostly too, harmlessly
SUPPORT_TOL = 1e-14
# A chain read from doubles (a URDF's rpy angles) has constant rotations that
# are orthonormal only to delta = max |R^T R - I| (1e-16 for a generic angle,
# 2.4e-23 for the UR5's rpy 1.570796325): no dependence among its columns can
# then be exact, and the check allows a relative residual of
# DEFECT_FACTOR n delta.  Measured on the UR5 and 16 random chains of 1 to 7
# joints with 0.3 rad turns: residual / (n delta) at most 300, so
# 1e4 leaves a factor 30; for 7 joints the bound is 6e-11 relative, while a
# column wrongly taken for dependent leaves a residual of the order of the
# rank gap (the weakest kept column is above 1e-2 of the strongest on every
# test arm).  For a chain of exact rotations (delta = 0: turns by multiples of
# pi/2, the KR 6, the Panda) the check is exact: residual 0.
DEFECT_FACTOR = Fraction(10**4)


def orthonormality_defect(ch: Serial) -> Fraction:
    """max |R^T R - I| over the chain's constant rotations, exactly."""
    worst = Fraction(0)
    for T in [J.C for J in ch.joints] + [ch.end]:
        R = sp.Matrix(T[:3, :3])
        E = R.T * R - sp.eye(3)
        worst = max([worst] + [abs(Fraction(int(x.p), int(x.q))) for x in E])
    return worst


class BaseError(RuntimeError):
    """The numeric selection of base columns did not survive the exact check."""


def priority(reg: Regressor) -> list[int]:
    """The order in which columns are offered to the greedy selection."""
    order = []
    for j, J in enumerate(reg.chain.joints):
        col = {k: 10 * j + i for i, k in enumerate(LINK_KINDS)}
        if J.kind == "R":
            a = J.axis
            b, c = (a + 1) % 3, (a + 2) % 3
            inv = {v: k for k, v in INERTIA_INDEX.items()}

            def I(x, y):
                return col[inv[(min(x, y), max(x, y))]]

            mc = [col["mc_x"], col["mc_y"], col["mc_z"]]
            order += [I(a, a), I(b, b), I(b, c), I(a, b), I(a, c), mc[b], mc[c],
                      I(c, c), mc[a], col["m"]]
        else:
            order += [col[k] for k in LINK_KINDS]
    order += list(range(10 * reg.n, len(reg.params)))
    return order


def random_states(n_joints: int, count: int, rng) -> tuple[np.ndarray, ...]:
    """Random (q, qd, qdd), (count, n): angles over the whole circle, speeds and
    accelerations in [-1, 1] (away from 0, where sign(qd) would be 0)."""
    q = rng.uniform(-np.pi, np.pi, (count, n_joints))
    qd = rng.uniform(0.2, 1.0, (count, n_joints)) * rng.choice([-1.0, 1.0], (count, n_joints))
    qdd = rng.uniform(-1.0, 1.0, (count, n_joints))
    return q, qd, qdd


def _exact_state(reg: Regressor, rnd: random.Random) -> list:
    """The inputs of reg at a random rational state (module docstring)."""
    ch = reg.chain
    n = ch.n
    q, s, c = [], [], []
    for J in ch.joints:
        t = Fraction(rnd.randint(-1000, 1000), 1000)
        q.append(t)
        den = 1 + t * t
        s.append(2 * t / den)
        c.append((1 - t * t) / den)
    qd = [Fraction(rnd.choice([-1, 1]) * rnd.randint(1, 1000), 1000) for _ in range(n)]
    qdd = [Fraction(rnd.randint(-1000, 1000), 1000) for _ in range(n)]
    sg = [Fraction(1 if x > 0 else -1) for x in qd]
    return q + s + c + qd + qdd + (sg if reg.sg else [])


def _eliminate(rows: list[list[Fraction]], ncols: int) -> list[int]:
    """Indices of rows forming a nonsingular ncols x ncols submatrix (exact
    Gaussian elimination on a copy), or fewer if the rank is below ncols."""
    work = [list(r[:ncols]) for r in rows]
    chosen, used = [], [False] * len(work)
    for col in range(ncols):
        piv = next((i for i in range(len(work)) if not used[i] and work[i][col] != 0), None)
        if piv is None:
            return chosen
        used[piv] = True
        chosen.append(piv)
        pr = work[piv]
        inv = 1 / pr[col]
        for i in range(len(work)):
            if not used[i] and work[i][col] != 0:
                f = work[i][col] * inv
                wi = work[i]
                for k in range(col, ncols):
                    if pr[k]:
                        wi[k] -= f * pr[k]
    return chosen


def _rank_mod_p(rows: list[list[Fraction]], p: int = 2**61 - 1) -> int:
    """A lower bound on the rank of a rational matrix, exact: the rank modulo
    the prime p of its rows scaled to integers (a nonzero minor modulo p is a
    nonzero integer), which equals the rational rank unless p divides every
    maximal nonzero minor."""
    work = []
    for r_ in rows:
        den = 1
        for x in r_:
            den = den * x.denominator // math.gcd(den, x.denominator)
        work.append([(x.numerator * (den // x.denominator)) % p for x in r_])
    rank, ncols = 0, len(work[0]) if work else 0
    for col in range(ncols):
        piv = next((i for i in range(rank, len(work)) if work[i][col]), None)
        if piv is None:
            continue
        work[rank], work[piv] = work[piv], work[rank]
        pr = work[rank]
        inv = pow(pr[col], p - 2, p)
        for i in range(rank + 1, len(work)):
            f = work[i][col] * inv % p
            if f:
                work[i] = [(a - f * b) % p for a, b in zip(work[i], pr)]
        rank += 1
    return rank


def _solve_support(rows, support, target):
    """(x, r): x solves sum_k rows[:, support[k]] x_k = target exactly on
    len(support) independent rows; r the largest residual at every row,
    relative to the row's largest entry (target included).  (None, None) if
    the support columns are singular at the rows."""
    sub = [[r_[k] for k in support] for r_ in rows]
    if support:
        piv = _eliminate(sub, len(support))
        if len(piv) < len(support):
            return None, None
        x = [row[0] for row in _solve([sub[i] for i in piv], [[target[i]] for i in piv])]
    else:
        x = []
    worst = Fraction(0)
    for r_, full, t in zip(sub, rows, target):
        res = abs(sum((a * b for a, b in zip(r_, x) if a), Fraction(0)) - t)
        if res:
            worst = max(worst, res / max(abs(v) for v in full))
    return x, worst


def _solve(A: list[list[Fraction]], B: list[list[Fraction]]) -> list[list[Fraction]]:
    """X with A X = B exactly, A square nonsingular (Gauss-Jordan)."""
    n = len(A)
    m = len(B[0]) if B else 0
    M = [list(A[i]) + list(B[i]) for i in range(n)]
    for col in range(n):
        piv = next(i for i in range(col, n) if M[i][col] != 0)
        M[col], M[piv] = M[piv], M[col]
        inv = 1 / M[col][col]
        M[col] = [x * inv for x in M[col]]
        for i in range(n):
            if i != col and M[i][col] != 0:
                f = M[i][col]
                M[i] = [x - f * y for x, y in zip(M[i], M[col])]
    return [row[n:n + m] for row in M]


def _coef_text(c: Fraction) -> str:
    a = abs(c)
    if a.denominator <= 12 and a.numerator <= 1000:
        return "" if a == 1 else (f"{a.numerator}" if a.denominator == 1
                                  else f"{a.numerator}/{a.denominator}") + " "
    return f"{float(a):.10g} "


@dataclass
class BaseParameters:
    """The base parameters of a regressor.

    base            indices (into reg.params) of the kept columns, in the standard
                    order: beta_k starts with params[base[k]]
    dependent       indices of the columns Y_1 K reproduces, with K != 0
    unidentifiable  indices of the columns that are identically zero (K = 0)
    K               exact: K[k][d] the coefficient of params[dependent[d]] in beta_k
    names           each beta_k as the combination it is ("I_zz2 + I_yy2 + 0.4624 m3")
    units           the unit of each beta_k (its kept parameter's)
    rank_gap        (smallest |R_kk| / |R_00| kept, largest dropped) of the numeric QR
    exact_rows      rows of the exact check (states x joints)
    defect          the chain's orthonormality defect (orthonormality_defect)
    residual        the largest relative residual of Y_2 = Y_1 K in the exact
                    check: 0 when the defect is 0
    """

    reg: Regressor
    base: tuple
    dependent: tuple
    unidentifiable: tuple
    K: list
    names: tuple
    units: tuple
    rank_gap: tuple
    exact_rows: int
    defect: float = 0.0
    residual: float = 0.0

    @property
    def r(self) -> int:
        return len(self.base)

    @cached_property
    def map_exact(self) -> list[list[Fraction]]:
        """M (r x P) exactly, beta = M pi."""
        P = len(self.reg.params)
        M = [[Fraction(0)] * P for _ in range(self.r)]
        for k, b in enumerate(self.base):
            M[k][b] = Fraction(1)
            for d, col in enumerate(self.dependent):
                M[k][col] = self.K[k][d]
        return M

    @cached_property
    def map(self) -> np.ndarray:
        """M (r x P) rounded to double, beta = M pi."""
        return np.array([[float(x) for x in row] for row in self.map_exact])

    def beta(self, pi) -> np.ndarray:
        return self.map @ np.asarray(pi, float)

    def outputs(self, target: str = "Yb") -> list:
        """(C lvalue, expression) of Y_b, row-major n x r, for build_block with
        defs=reg.defs, names=reg.names(), prologue=reg.prologue()."""
        return self.reg.outputs(target, columns=self.base)

    @cached_property
    def _numeric(self) -> Compiled:
        flat = [self.reg.Y[i][k] for i in range(self.reg.n) for k in self.base]
        return Compiled(self.reg.inputs, self.reg.defs, flat, mode="numpy")

    def numeric(self, q, qd, qdd) -> np.ndarray:
        """Y_b at samples (N, n) -> (N, n, r)."""
        from .regressor import state_inputs

        cols, sgs = state_inputs(self.reg.chain, q, qd, qdd)
        vals = cols + (sgs if self.reg.sg else [])
        N = cols[0].shape[0]
        return self._numeric.array(*vals).reshape(N, self.reg.n, self.r)

    def table(self) -> list[tuple[str, str]]:
        return list(zip(self.names, self.units))


def _exact_rows(fn: Compiled, reg: Regressor, rnd, states: int, w: int) -> list:
    rows = []
    for _ in range(states):
        vals = fn(*_exact_state(reg, rnd))
        rows += [[Fraction(x) for x in vals[i * w:(i + 1) * w]] for i in range(reg.n)]
    return rows


def base_parameters(reg: Regressor, seed: int = 0, check_states: int = 4) -> BaseParameters:
    """The base parameters of reg (module docstring): numeric selection, then
    the exact regrouping, checked at `check_states` further random states."""
    n, P = reg.n, len(reg.params)
    rng = np.random.default_rng(seed)
    structural_zero = [k for k in range(P) if all(reg.Y[i][k] == 0 for i in range(n))]
    live = [k for k in range(P) if k not in structural_zero]
    count = max(30, 3 * len(live) // n + 10)
    q, qd, qdd = random_states(n, count, rng)
    W = evaluate_rows(reg, reg._numeric, q, qd, qdd).reshape(count * n, P)[:, live]
    norms = np.linalg.norm(W, axis=0)
    nz = norms > ZERO_TOL * norms.max()
    Ws = W[:, nz] / norms[nz]
    R = scipy.linalg.qr(Ws, mode="r", pivoting=True)[0]
    d = np.abs(np.diag(R))
    rank = int(np.sum(d > RANK_TOL * d[0]))
    # greedy in priority order: |R_kk| of the unpivoted QR is the distance of
    # column k from the span of the columns before it
    live_nz = [k for k, ok in zip(live, nz) if ok]
    pos = {k: i for i, k in enumerate(live_nz)}
    order = [k for k in priority(reg) if k in pos]
    dg = np.abs(np.diag(np.linalg.qr(Ws[:, [pos[k] for k in order]], mode="r")))
    kept_mask = dg > RANK_TOL * d[0]
    kept = [k for k, ok in zip(order, kept_mask) if ok]
    if len(kept) != rank:
        raise BaseError(f"the greedy selection keeps {len(kept)} columns, the pivoted QR "
                        f"finds rank {rank}")
    gap = (float(np.min(dg[kept_mask]) / d[0]) if kept else 1.0,
           float(np.max(dg[~kept_mask]) / d[0]) if (~kept_mask).any() else 0.0)
    base = tuple(sorted(kept))
    others = [k for k in live if k not in base]

    # exact step
    delta = orthonormality_defect(reg.chain)
    tol = DEFECT_FACTOR * n * delta
    rnd = random.Random(seed)
    cols = list(base) + others
    w = len(cols)
    exact = Compiled(reg.inputs, reg.defs,
                     [reg.Y[i][k] for i in range(n) for k in cols], mode="exact")
    nsolve = -(-rank // n) + 2
    rows = _exact_rows(exact, reg, rnd, nsolve, w)
    if _rank_mod_p([r_[:rank] for r_ in rows]) != rank:
        raise BaseError(f"the {rank} kept columns do not have full rank at {nsolve} random "
                        f"rational states")
    rows += _exact_rows(exact, reg, rnd, check_states, w)
    # K column by column, on the support the numeric solution gives (an entry
    # too many only costs time: it comes out 0)
    Ws1 = np.column_stack([Ws[:, pos[k]] for k in base])
    Kn = np.linalg.lstsq(Ws1, np.column_stack([Ws[:, pos[k]] if k in pos else
                                               np.zeros(Ws.shape[0]) for k in others]),
                         rcond=None)[0] if others else np.zeros((rank, 0))
    K = [[Fraction(0)] * len(others) for _ in range(rank)]
    worst = Fraction(0)
    for d_ in range(len(others)):
        support = [k for k in range(rank) if abs(Kn[k, d_]) > SUPPORT_TOL]
        sol, res = _solve_support(rows, support, [r_[rank + d_] for r_ in rows])
        if sol is None or res > tol:
            why = ("its support columns are singular" if sol is None else
                   f"relative residual {float(res):.3g} > {float(tol):.3g}")
            raise BaseError(f"column {reg.params[others[d_]].name} is not the combination of "
                            f"the kept columns the numeric step found ({why})")
        worst = max(worst, res)
        for k, v in zip(support, sol):
            K[k][d_] = v
    dependent = tuple(k for d_, k in enumerate(others) if any(K[i][d_] for i in range(rank)))
    keep_d = [d_ for d_, k in enumerate(others) if k in dependent]
    K = [[K[i][d_] for d_ in keep_d] for i in range(rank)]
    unident = tuple(sorted(structural_zero + [k for k in others if k not in dependent]))
    names, units = [], []
    for i, b in enumerate(base):
        text = reg.params[b].name
        for d_, col in enumerate(dependent):
            c = K[i][d_]
            if c:
                text += (" + " if c > 0 else " - ") + _coef_text(c) + reg.params[col].name
        names.append(text)
        units.append(reg.params[b].unit)
    return BaseParameters(reg, base, dependent, unident, K, tuple(names), tuple(units),
                          gap, len(rows), float(delta), float(worst))
