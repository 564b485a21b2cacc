"""Excitation trajectories: a finite Fourier series per joint (Swevers, Ganseman,
Tukel, De Schutter & Van Brussel 1997), inside the joint, speed and
acceleration limits, optimised for the condition number of the base
regressor stacked along the trajectory.

Joint j follows, with w = 2 pi / period and L harmonics,

    q_j(t)   = q0_j + sum_l ( a_jl / (w l) sin(w l t) - b_jl / (w l) cos(w l t) )
    qd_j(t)  = sum_l ( a_jl cos(w l t) + b_jl sin(w l t) )
    qdd_j(t) = sum_l w l ( b_jl cos(w l t) - a_jl sin(w l t) )

periodic, so measurements can be averaged over periods.  With `rest` (the
default) the trajectory starts and ends each period at rest: qd(0) = sum_l a_l
= 0 and qdd(0) = w sum_l l b_l = 0, imposed by a_1 = -sum_(l>1) a_l and
b_1 = -sum_(l>1) l b_l, so a robot can enter it from standstill at q(0).

Limits, for every t, not only at samples.  Each of q - q0, qd, qdd is a
trigonometric polynomial f(t) = sum_l (alpha_l sin(w l t) + beta_l cos(w l t)),
and |f''| <= M2 = sum_l (w l)^2 |(alpha_l, beta_l)| everywhere.  On a uniform
grid of spacing h over one period every t lies within h/2 of a grid point,
and at an interior extremum f' = 0, so the extremum exceeds the grid's by at
most M2 h^2 / 8: [min_grid - M2 h^2/8, max_grid + M2 h^2/8] encloses f's
range (a relative 1e-12 more covers the rounding of the grid's values).
certified_bounds() returns these enclosures; design() scales each joint's
series so that they sit inside the limits (less a margin).

Optimisation.  The coefficients are free; each joint's series is scaled by
the largest factor that keeps its enclosures inside the position, speed and
acceleration limits, with q0_j chosen inside the range, so every candidate is
feasible.  The objective is log10 of the 2-norm condition number of Y_b
stacked at `samples` equally spaced times of one period (the unweighted
regressor, the quantity the estimate's variance depends on); L-BFGS-B with
finite differences from `starts` random starting points drawn from
numpy.random.default_rng(seed), the best kept: the same arguments give the
same trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from .base import BaseParameters

ROUNDING = 1e-12


@dataclass(frozen=True)
class Limits:
    """Per joint: position range [lower, upper] (rad or m), max |qd|, max |qdd|."""

    lower: np.ndarray
    upper: np.ndarray
    speed: np.ndarray
    accel: np.ndarray

    @classmethod
    def from_model(cls, model) -> "Limits":
        return cls(np.array([j.lower for j in model.joints]),
                   np.array([j.upper for j in model.joints]),
                   np.array([j.max_speed for j in model.joints]),
                   np.array([j.max_accel for j in model.joints]))


@dataclass(frozen=True)
class Excitation:
    """A finite Fourier series per joint: q0 (n,), a, b (n, L), period (s)."""

    period: float
    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray

    @property
    def n(self) -> int:
        return self.q0.shape[0]

    @property
    def harmonics(self) -> int:
        return self.a.shape[1]

    @property
    def omega(self) -> float:
        return 2 * np.pi / self.period

    def _series(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        l = np.arange(1, self.harmonics + 1)
        ph = self.omega * np.outer(t, l)  # (N, L)
        return np.sin(ph), np.cos(ph), l

    def state(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) at times t, each (N, n)."""
        S, C, l = self._series(t)
        w = self.omega
        q = self.q0 + S @ (self.a / (w * l)).T - C @ (self.b / (w * l)).T
        qd = C @ self.a.T + S @ self.b.T
        qdd = C @ (w * l * self.b).T - S @ (w * l * self.a).T
        return q, qd, qdd

    def coefficients(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """(alpha, beta) per quantity, f = sum alpha_l sin + beta_l cos, (n, L) each."""
        w, l = self.omega, np.arange(1, self.harmonics + 1)
        return {"q": (self.a / (w * l), -self.b / (w * l)),
                "qd": (self.b, self.a),
                "qdd": (-w * l * self.a, w * l * self.b)}

    def certified_bounds(self, grid: int | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Enclosures (lo, hi) per joint of q, qd, qdd over all t (module docstring)."""
        return _enclose(self.coefficients(), self.q0, self.omega, grid)

    def within(self, lim: Limits) -> bool:
        b = self.certified_bounds()
        return bool(np.all(b["q"][0] >= lim.lower) and np.all(b["q"][1] <= lim.upper)
                    and np.all(np.maximum(-b["qd"][0], b["qd"][1]) <= lim.speed)
                    and np.all(np.maximum(-b["qdd"][0], b["qdd"][1]) <= lim.accel))


def _enclose(coef, q0, w, grid=None):
    out = {}
    for key, (al, be) in coef.items():
        L = al.shape[1]
        N = grid or 64 * L
        h = 2 * np.pi / w / N
        t = np.arange(N) * h
        l = np.arange(1, L + 1)
        ph = w * np.outer(t, l)
        f = np.sin(ph) @ al.T + np.cos(ph) @ be.T  # (N, n)
        amp = np.hypot(al, be)
        M2 = (amp * (w * l) ** 2).sum(axis=1)
        slack = M2 * h * h / 8 + ROUNDING * amp.sum(axis=1)
        lo, hi = f.min(axis=0) - slack, f.max(axis=0) + slack
        if key == "q":
            lo, hi = lo + q0, hi + q0
        out[key] = (lo, hi)
    return out


def _coefficients(raw: np.ndarray, n: int, L: int, rest: bool) -> tuple[np.ndarray, np.ndarray]:
    if not rest:
        a, b = raw[:n * L].reshape(n, L), raw[n * L:].reshape(n, L)
        return a, b
    m = L - 1
    a2, b2 = raw[:n * m].reshape(n, m), raw[n * m:].reshape(n, m)
    l = np.arange(2, L + 1)
    a = np.hstack([-a2.sum(axis=1, keepdims=True), a2])
    b = np.hstack([-(b2 * l).sum(axis=1, keepdims=True), b2])
    return a, b


def feasible(a, b, u, period: float, lim: Limits, margin: float) -> Excitation:
    """The series with shape (a, b) scaled per joint to the largest amplitude
    whose enclosures stay inside the limits less `margin` (a fraction of the
    range, speed and acceleration), centred at q0 = lower + m + (0.5 + 0.5
    tanh(u)) (range - 2 m)."""
    n = a.shape[0]
    rng_ = lim.upper - lim.lower
    mpos = margin * rng_
    q0 = lim.lower + mpos + (0.5 + 0.5 * np.tanh(u)) * (rng_ - 2 * mpos)
    w = 2 * np.pi / period
    unit = Excitation(period, np.zeros(n), a, b)
    bd = _enclose(unit.coefficients(), np.zeros(n), w)
    lo_q, hi_q = bd["q"]
    k = np.full(n, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.minimum(k, np.where(hi_q > 0, (lim.upper - mpos - q0) / hi_q, np.inf))
        k = np.minimum(k, np.where(lo_q < 0, (q0 - lim.lower - mpos) / -lo_q, np.inf))
        for key, cap in (("qd", lim.speed), ("qdd", lim.accel)):
            lo, hi = bd[key]
            peak = np.maximum(-lo, hi)
            k = np.minimum(k, np.where(peak > 0, cap * (1 - margin) / peak, np.inf))
    k = np.where(np.isfinite(k), np.maximum(k, 0.0), 0.0)
    return Excitation(period, q0, a * k[:, None], b * k[:, None])


def random_excitation(lim: Limits, period: float = 10.0, harmonics: int = 5, seed: int = 0,
                      margin: float = 0.05, rest: bool = True) -> Excitation:
    """A feasible excitation with random (standard normal) shape, centred in the
    range: design()'s starting point, without the optimisation."""
    n = lim.lower.shape[0]
    m = harmonics - 1 if rest else harmonics
    raw = np.random.default_rng(seed).normal(size=2 * n * m)
    a, b = _coefficients(raw, n, harmonics, rest)
    return feasible(a, b, np.zeros(n), period, lim, margin)


@dataclass(frozen=True)
class Design:
    """An optimised excitation: the trajectory, its objective (cond of the
    stacked base regressor) and that of the best random start."""

    excitation: Excitation
    cond: float
    cond_start: float
    evaluations: int


def stacked_cond(bp: BaseParameters, ex: Excitation, samples: int) -> float:
    t = np.arange(samples) * ex.period / samples
    q, qd, qdd = ex.state(t)
    Yb = bp.numeric(q, qd, qdd).reshape(-1, bp.r)
    # cond(Y_b)^2 = cond(Y_b^T Y_b): the Gram matrix by einsum and a small
    # symmetric eigenproblem (a tall SVD or QR through a threaded BLAS costs
    # ten to fifty times more on a loaded machine); cond^2 eps stays below
    # 1e-9 for the conditions that matter here (cond < 1e3)
    G = np.einsum("ki,kj->ij", Yb, Yb)
    ev = np.linalg.eigvalsh(G)
    return float(np.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else float("inf")


def design(bp: BaseParameters, lim: Limits, period: float = 10.0, harmonics: int = 5,
           samples: int = 200, starts: int = 4, iterations: int = 60, seed: int = 0,
           margin: float = 0.05, rest: bool = True) -> Design:
    """The excitation with the smallest cond(Y_b) found (module docstring)."""
    n, L = bp.reg.n, harmonics
    if L < 2 and rest:
        raise ValueError("a trajectory at rest at t = 0 needs at least 2 harmonics")
    nraw = 2 * n * (L - 1 if rest else L)
    rng = np.random.default_rng(seed)
    evals = 0

    def build(x):
        a, b = _coefficients(x[n:], n, L, rest)
        return feasible(a, b, x[:n], period, lim, margin)

    def objective(x):
        nonlocal evals
        evals += 1
        c = stacked_cond(bp, build(x), samples)
        return float(np.log10(min(c, 1e300)))

    best, best_x, start_best = np.inf, None, np.inf
    for _ in range(starts):
        x0 = np.concatenate([np.zeros(n), rng.normal(size=nraw)])
        f0 = objective(x0)
        start_best = min(start_best, f0)
        # finite-difference gradients: n + nraw evaluations each; the line
        # searches of a non-smooth objective (the scaling to the binding
        # limit switches joints) are capped at two more per gradient
        sol = scipy.optimize.minimize(objective, x0, method="L-BFGS-B",
                                      options={"maxiter": iterations, "eps": 1e-6,
                                               "maxfun": max(1, iterations) * (n + nraw + 3)})
        fx, xx = (sol.fun, sol.x) if sol.fun < f0 else (f0, x0)
        if fx < best:
            best, best_x = fx, xx
    return Design(build(best_x), float(10 ** best), float(10 ** start_best), evals)
