"""Identification from sampled joint data: weighted least squares on the base
parameters, their standard deviations, physical consistency, and the path
from q and tau alone.

Weighted least squares (Gautier & Khalil; Swevers et al. 1997).  With N
samples, the base regressor stacked joint by joint (N n rows, r columns) and
tau measured with independent noise of standard deviation sigma_j on joint
j:

1. ordinary least squares gives residuals rho_j per joint; the noise estimate
   is sigma_j^2 = |rho_j|^2 / (N - h_j), h_j the sum of the leverages (the
   diagonal of the hat matrix) of joint j's rows, so that sum_j h_j = r and
   E |rho_j|^2 = sigma_j^2 (N - h_j) when the noise is homoscedastic per
   joint (the degrees of freedom each joint's residual has lost to the fit);
2. each joint's rows are divided by sigma_j and the system solved again:
   beta_hat, with covariance (A^T A)^-1 (A the weighted regressor) and
   standard deviations its diagonal's square roots;
3. the condition number reported is that of A (2-norm, singular values),
   and that of the unweighted stacked regressor.

Physical consistency.  Each link's standard parameters are those of a real
body exactly when its pseudo-inertia
    J = [[Sigma, mc], [mc^T, m]],   Sigma = tr(I)/2 1 - I   (about the joint frame's origin)
is positive definite (Wensing, Kim & Slotine 2017: m > 0 and Sigma_c >= 0 about
the centre of mass, i.e. positive principal moments obeying the triangle
inequality).  We parametrise J by its log-Cholesky factor (Rucker & Wensing
2022),
    J = U U^T,  U = e^alpha [[e^d1, s12, s13, t1], [0, e^d2, s23, t2],
                             [0, 0, e^d3, t3], [0, 0, 0, 1]],
which maps R^10 one to one onto the positive definite 4x4 matrices, and
solve the nonlinear least squares
    min |R (M pi(theta, d) - beta_hat)|^2 + lam |theta - theta_0|^2 + lam w^2 |d - d_0|^2
with R the triangular factor of A (so the first term is exactly the weighted
least-squares cost minus its minimum: beta moves away from beta_hat only as
far as consistency demands, in units of the estimate's own uncertainty), M
the regrouping map (beta = M pi), theta_0 the log-Cholesky coordinates of a
prior model (the model file's inertias), d the drive parameters (I_a, F_v,
F_c >= 0, as e^y; F_o free) and lam = 1e-6 a regulariser that only decides
the directions the data cannot see: the unidentifiable standard parameters
stay at the prior, and so do the links' members of a regrouped sum, while its
drive members (weight w = 1e-3: a model file has no drive data worth
keeping) take up the difference: I_zz1 + ... + I_a1 is matched by I_a1 as far
as I_a1 >= 0 allows.  Why this and not a semidefinite program: it needs no
SDP solver (Gauss-Newton on r + P residuals in P unknowns, independent of the
number of samples, converges in 10 to 20 steps, 0.04 s for the KR 6), it
yields a strictly positive definite J (an SDP's optimum sits on the boundary,
a massless or flat body, whenever the unconstrained estimate is
inconsistent), it is smooth, and its starting point (the prior) is already
consistent.  It is not convex; the result states how far its base
parameters are from beta_hat (z and chi^2 in the estimate's covariance), and
the tests check that it is at least as close as the true (consistent)
parameters of a simulated arm.

From q and tau alone.  derivatives() filters q with a zero-phase Butterworth
low-pass (scipy.signal.sosfiltfilt: forward and backward, so no phase lag;
the magnitude response is the filter's squared) and differentiates the result
by central differences, qd_k = (q_(k+1) - q_(k-1)) / (2 dt) and
qdd_k = (q_(k+1) - 2 q_k + q_(k-1)) / dt^2, and drops the samples within
`trim` of either end (the filter's edge transients) and those where some
|qd_j| is within sign_margin (4) noise levels of 0, where sign(qd_j), which
the Coulomb term reads, is the noise's.  tau is left as measured: its noise then stays white, so the standard deviations above stay
valid.  Filtering tau too (filter_tau=True: the classical parallel
filtering, which makes both sides of tau = Y_b beta see the same low-pass)
lowers the noise but correlates it over about fs / (2 f_c) samples, so the
least-squares standard deviations come out too small by about the square root
of that (11 at 1 kHz and 4 Hz) unless the data are decimated to about 2 f_c
afterwards, and it smooths the Coulomb steps F_c sign(qd) that Y_b keeps
sharp, a bias.  The cost of the path: the derivatives carry the filtered
encoder noise (sigma_q = 2e-5 rad at 1 kHz with a 4 Hz cutoff: 2.3e-5 rad/s
on qd, 4.5e-4 rad/s^2 on qdd, from the impulse response) and the filter's
attenuation near the cutoff (1e-8 for an excitation whose highest harmonic is
an eighth of it); on the simulated KR 6 the estimate moves by at most 0.03 of
its standard deviations against exact derivatives (simulate.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

from .base import BaseParameters
from ..parameters import INERTIA_INDEX, pseudo_inertia

REGULARISATION = 1e-6
# the drive parameters' share of the regulariser: the prior speaks for the
# links (a model file's CAD or catalogue inertias), hardly for the drive train
DRIVE_WEIGHT = 1e-3


class IdentificationError(ValueError):
    """The data cannot identify the base parameters (too few samples, no
    excitation, inconsistent shapes)."""


@dataclass(frozen=True)
class Estimate:
    """Weighted least squares on the base parameters.

    beta, std        the estimate and its standard deviations
    cov              covariance of beta
    R                triangular factor of the weighted regressor (A = Q R)
    sigma            per-joint noise estimates (joint units: N m or N)
    residual_rms     per-joint RMS of tau - Y_b beta
    cond, cond_raw   condition numbers of the weighted and unweighted regressor
    samples          N
    """

    beta: np.ndarray
    std: np.ndarray
    cov: np.ndarray
    R: np.ndarray
    sigma: np.ndarray
    residual_rms: np.ndarray
    cond: float
    cond_raw: float
    samples: int


def _stack(Yb: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, n, r), (N, n) -> joint-major rows (n N, r), (n N,)."""
    N, n, r = Yb.shape
    return Yb.transpose(1, 0, 2).reshape(n * N, r), tau.T.reshape(n * N)


def check_samples(n: int, q, qd, qdd, tau) -> tuple[np.ndarray, ...]:
    arrs = [np.atleast_2d(np.asarray(x, float)) for x in (q, qd, qdd, tau)]
    for name, a in zip(("q", "qd", "qdd", "tau"), arrs):
        if a.ndim != 2 or a.shape[1] != n:
            raise IdentificationError(f"{name}: expected shape (N, {n}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise IdentificationError(f"{name}: not finite")
    if len({a.shape[0] for a in arrs}) != 1:
        raise IdentificationError("q, qd, qdd and tau have different numbers of samples")
    return tuple(arrs)


def wls(bp: BaseParameters, q, qd, qdd, tau, sigma=None) -> Estimate:
    """Weighted least squares (module docstring); `sigma` (n,) replaces the
    per-joint noise estimates when the noise is known."""
    n, r = bp.reg.n, bp.r
    q, qd, qdd, tau = check_samples(n, q, qd, qdd, tau)
    N = q.shape[0]
    if N * n <= r:
        raise IdentificationError(f"{N} samples of {n} joints cannot determine {r} base "
                                  f"parameters")
    Yb = bp.numeric(q, qd, qdd)
    A0, b0 = _stack(Yb, tau)
    s0 = np.linalg.svd(A0, compute_uv=False)
    cond_raw = float(s0[0] / s0[-1]) if s0[-1] > 0 else float("inf")
    if not s0[-1] > 1e-12 * s0[0]:
        raise IdentificationError(f"the data do not excite every base parameter: the "
                                  f"stacked base regressor has condition number "
                                  f"{cond_raw:.3g}; use an excitation trajectory "
                                  f"(kr6gen identify --excite)")
    if sigma is None:
        Q, R = np.linalg.qr(A0)
        x = np.linalg.solve(R, Q.T @ b0)
        rho = (b0 - A0 @ x).reshape(n, N)
        lev = np.sum(Q * Q, axis=1).reshape(n, N).sum(axis=1)
        sigma = np.sqrt(np.sum(rho * rho, axis=1) / (N - lev))
        floor = 1e-12 * max(float(np.max(np.abs(tau))), 1e-300)
        sigma = np.maximum(sigma, floor)  # noise-free data: weights stay finite
    sigma = np.asarray(sigma, float)
    w = np.repeat(1.0 / sigma, N)
    A, b = A0 * w[:, None], b0 * w
    Q, R = np.linalg.qr(A)
    beta = np.linalg.solve(R, Q.T @ b)
    Rinv = np.linalg.solve(R, np.eye(r))
    cov = Rinv @ Rinv.T
    s = np.linalg.svd(R, compute_uv=False)
    res = (b0 - A0 @ beta).reshape(n, N)
    return Estimate(beta=beta, std=np.sqrt(np.diag(cov)), cov=cov, R=R, sigma=sigma,
                    residual_rms=np.sqrt(np.mean(res * res, axis=1)),
                    cond=float(s[0] / s[-1]), cond_raw=cond_raw, samples=N)


# ---------------------------------------------------------------------------
# physical consistency

def pseudo_from_link(p) -> np.ndarray:
    """Fu's pseudo-inertia J (4x4) from a link's ten standard parameters, in double
    (kr6gen.parameters.pseudo_inertia)."""
    return np.array(pseudo_inertia([float(x) for x in p[:10]]), dtype=float)


def link_from_pseudo(J) -> np.ndarray:
    S = J[:3, :3]
    I = np.trace(S) * np.eye(3) - S
    return np.array([J[3, 3], J[0, 3], J[1, 3], J[2, 3]]
                    + [I[a, c] for a, c in INERTIA_INDEX.values()])


def _U(th) -> np.ndarray:
    a, d1, d2, d3, s12, s23, s13, t1, t2, t3 = th
    return np.exp(a) * np.array([[np.exp(d1), s12, s13, t1], [0, np.exp(d2), s23, t2],
                                 [0, 0, np.exp(d3), t3], [0, 0, 0, 1.0]])


# positions in U of s12, s23, s13, t1, t2, t3 (theta[4:])
_OFF = [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)]


def theta_from_pseudo(J) -> np.ndarray:
    """The log-Cholesky coordinates of a positive definite J: J = U U^T with U
    upper triangular, U_44 = e^alpha (the Cholesky factor of J reversed)."""
    Pm = np.eye(4)[::-1]
    L = np.linalg.cholesky(Pm @ J @ Pm)
    U = Pm @ L @ Pm
    a = np.log(U[3, 3])
    Ut = U / np.exp(a)
    return np.array([a, np.log(Ut[0, 0]), np.log(Ut[1, 1]), np.log(Ut[2, 2])]
                    + [Ut[i, j] for i, j in _OFF])


def pseudo_from_theta(th) -> np.ndarray:
    U = _U(th)
    return U @ U.T


def _dJ(th) -> list[np.ndarray]:
    """dJ/dtheta_k, k = 0..9."""
    U = _U(th)
    e = np.exp(th[0])
    out = []
    dU = [U.copy()]  # d/dalpha
    for k in range(3):
        D = np.zeros((4, 4))
        D[k, k] = e * np.exp(th[1 + k])
        dU.append(D)
    for i, j in _OFF:
        D = np.zeros((4, 4))
        D[i, j] = e
        dU.append(D)
    for D in dU:
        out.append(D @ U.T + U @ D.T)
    return out


_PI_OF_J = None


def _pi_jacobian_of_J() -> np.ndarray:
    """The linear map vec(J) -> the link's ten parameters (10 x 16)."""
    global _PI_OF_J
    if _PI_OF_J is None:
        M = np.zeros((10, 16))
        for k in range(16):
            E = np.zeros(16)
            E[k] = 1.0
            E = E.reshape(4, 4)
            M[:, k] = link_from_pseudo(E)
        _PI_OF_J = M
    return _PI_OF_J


@dataclass(frozen=True)
class Consistent:
    """A physically consistent full parameter set fitted to an estimate.

    pi          standard parameters (regressor order), every link's pseudo-inertia
                positive definite, I_a, F_v, F_c >= 0
    beta        its base parameters, M pi
    z           (beta - beta_hat) / std: how far consistency moved each base parameter
    chi2        (beta - beta_hat)^T cov^-1 (beta - beta_hat)
    min_eig     per link, the smallest eigenvalue of its pseudo-inertia
    cost, nfev  the solver's final cost and evaluations
    """

    pi: np.ndarray
    beta: np.ndarray
    z: np.ndarray
    chi2: float
    min_eig: np.ndarray
    cost: float
    nfev: int


def _prior_theta(bp: BaseParameters, prior_pi) -> np.ndarray:
    n = bp.reg.n
    out = []
    for j in range(n):
        J = pseudo_from_link(prior_pi[10 * j:10 * j + 10])
        try:
            out.append(theta_from_pseudo(J))
        except np.linalg.LinAlgError:
            raise IdentificationError(f"the prior's link {j + 1} is not physically "
                                      f"consistent (its pseudo-inertia is not positive "
                                      f"definite)") from None
    return np.concatenate(out)


def consistent(bp: BaseParameters, est: Estimate, prior_pi, lam: float = REGULARISATION,
               max_iter: int = 200) -> Consistent:
    """The physically consistent standard parameters nearest the estimate
    (module docstring).  prior_pi: standard parameters of a consistent prior
    (regressor order; drive entries, if any, the drive prior: zeros are fine).

    Solved by Gauss-Newton with a backtracking line search: each step solves
    the linearised problem exactly (least squares on [R M dpi/dx; sqrt(lam) I]),
    so the directions the data do not see (weight lam) converge as fast as
    the others; a damped method (Levenberg-Marquardt) damps those first and
    crawls there.  The drive parameters that must be >= 0 (I_a, F_v, F_c) are
    e^y (y free)."""
    reg = bp.reg
    n = reg.n
    P = len(reg.params)
    prior_pi = np.asarray(prior_pi, float)
    if prior_pi.shape != (P,):
        raise IdentificationError(f"the prior has {prior_pi.shape[0]} parameters, the "
                                  f"regressor {P}")
    th0 = _prior_theta(bp, prior_pi)
    M = bp.map
    R = est.R
    sl = np.sqrt(lam)
    Jmap = _pi_jacobian_of_J()
    pos = np.array([p.kind in ("I_a", "F_v", "F_c") for p in reg.params[10 * n:]], bool)
    d0 = prior_pi[10 * n:]
    # drive start: each base parameter's value less what the prior's links
    # contribute to it, shared among its drive members (a drive parameter that
    # is a base parameter by itself starts at its estimate); positive ones at
    # least 1e-9 of the estimate's scale
    dstart = d0.copy()
    links_prior = M[:, :10 * n] @ prior_pi[:10 * n]
    for k in range(bp.r):
        members = [c - 10 * n for c in np.flatnonzero(M[k]) if c >= 10 * n]
        if members:
            share = (est.beta[k] - links_prior[k]) / sum(M[k, 10 * n + c] for c in members)
            for c in members:
                dstart[c] = share
    floor = 1e-9 * max(float(np.max(np.abs(est.beta))), 1.0)
    y0 = np.where(pos, np.log(np.maximum(dstart, floor)), dstart)

    def drive_of(y):
        return np.where(pos, np.exp(y), y)

    def pi_of(x):
        th, y = x[:10 * n], x[10 * n:]
        links = [link_from_pseudo(pseudo_from_theta(th[10 * j:10 * j + 10])) for j in range(n)]
        return np.concatenate(links + [drive_of(y)])

    def residual(x):
        r1 = R @ (M @ pi_of(x) - est.beta)
        return np.concatenate([r1, sl * (x[:10 * n] - th0),
                               sl * DRIVE_WEIGHT * (drive_of(x[10 * n:]) - d0)])

    def jacobian(x):
        th, y = x[:10 * n], x[10 * n:]
        G = np.zeros((P, P))
        for j in range(n):
            for k, D in enumerate(_dJ(th[10 * j:10 * j + 10])):
                G[10 * j:10 * j + 10, 10 * j + k] = Jmap @ D.ravel()
        dd = np.where(pos, np.exp(y), 1.0)
        G[10 * n:, 10 * n:] = np.diag(dd)
        low = np.zeros((P, P))
        low[:10 * n, :10 * n] = np.eye(10 * n)
        low[10 * n:, 10 * n:] = DRIVE_WEIGHT * np.diag(dd)
        return np.vstack([R @ M @ G, sl * low])

    x = np.concatenate([th0, y0])
    r = residual(x)
    cost = float(r @ r)
    it = 0
    for it in range(1, max_iter + 1):
        step = np.linalg.lstsq(jacobian(x), -r, rcond=None)[0]
        t = 1.0
        while True:
            xn = x + t * step
            with np.errstate(over="ignore", invalid="ignore"):
                rn = residual(xn)
                cn = float(rn @ rn)
            if np.isfinite(cn) and cn <= cost:
                break
            t /= 2
            if t < 1e-12:
                xn, rn, cn = x, r, cost
                break
        done = cost - cn <= 1e-14 * cost or np.max(np.abs(xn - x)) <= 1e-13
        x, r, cost = xn, rn, cn
        if done:
            break
    pi = pi_of(x)
    beta = M @ pi
    dv = beta - est.beta
    eig = np.array([np.linalg.eigvalsh(pseudo_from_link(pi[10 * j:10 * j + 10]))[0]
                    for j in range(n)])
    return Consistent(pi=pi, beta=beta, z=dv / est.std,
                      chi2=float(dv @ np.linalg.solve(est.cov, dv)), min_eig=eig,
                      cost=cost, nfev=it)


# ---------------------------------------------------------------------------
# from q and tau alone

@dataclass(frozen=True)
class Derived:
    """Samples from q and tau alone: filtered q, its derivatives, tau (filtered
    with filter_tau), at the kept samples' times, and the settings used."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    cutoff_hz: float
    order: int
    trim: int
    filter_tau: bool = False
    sigma_q: np.ndarray | None = None  # per-joint noise of q, estimated
    sigma_qd: np.ndarray | None = None  # per-joint noise of the derived qd
    dropped: int = 0  # samples dropped for an unknown sign of qd


def _impulse(sos, N: int) -> tuple[np.ndarray, np.ndarray]:
    """(h, g): the responses of the low-pass (forward and backward) and of its
    central first difference (times dt) to a unit impulse mid-way in N
    samples."""
    x = np.zeros(N)
    x[N // 2] = 1.0
    h = scipy.signal.sosfiltfilt(sos, x, padlen=0)
    g = (h[2:] - h[:-2]) / 2
    return h, g


def derivatives(t, q, tau, cutoff_hz: float, order: int = 4, trim: int | None = None,
                filter_tau: bool = False, sign_margin: float = 4.0) -> Derived:
    """qd, qdd from sampled q (module docstring).  t must be uniformly sampled;
    trim defaults to three periods of the cutoff in samples.

    Samples where some |qd_j| is below sign_margin times qd_j's noise are
    dropped: there sign(qd_j), which the Coulomb term reads, is the noise's.
    The noise of q is estimated per joint from what the filter removes
    (q - q_f is white noise through the filter's complement, whose gain is
    known from its impulse response), that of qd through the impulse response
    of filter and difference.  Near rest (the excitation's start and period
    boundaries, where qd ~ t^2) this drops a few tens of samples; without it
    a 2e-5 rad encoder noise moves the Coulomb estimates by 2 to 3 standard
    deviations (simulate.py, 500 Hz to 2 kHz)."""
    t = np.asarray(t, float)
    q = np.atleast_2d(np.asarray(q, float))
    tau = np.atleast_2d(np.asarray(tau, float))
    N = t.shape[0]
    if q.shape[0] != N or tau.shape[0] != N:
        raise IdentificationError("t, q and tau have different numbers of samples")
    if N < 16:
        raise IdentificationError(f"{N} samples are too few to filter and differentiate")
    dts = np.diff(t)
    dt = float(np.mean(dts))
    if not dt > 0 or np.max(np.abs(dts - dt)) > 1e-6 * dt:
        raise IdentificationError("the samples are not uniformly spaced in time (t): "
                                  "differentiation by central differences needs a "
                                  "constant sampling period")
    fs = 1.0 / dt
    if not 0 < cutoff_hz < fs / 2:
        raise IdentificationError(f"the cutoff {cutoff_hz} Hz must lie between 0 and half "
                                  f"the sampling rate ({fs / 2:g} Hz)")
    sos = scipy.signal.butter(order, cutoff_hz, fs=fs, output="sos")
    # padding (odd extension) of three periods of the cutoff: the edge transient
    # decays inside it (scipy's default, 15 samples here, leaves 6e-4 relative
    # errors on qd 0.6 s into the record)
    pad = min(N - 1, int(np.ceil(3 * fs / cutoff_hz)))
    qf = scipy.signal.sosfiltfilt(sos, q, axis=0, padlen=pad)
    tf = scipy.signal.sosfiltfilt(sos, tau, axis=0, padlen=pad) if filter_tau else tau
    qd = (qf[2:] - qf[:-2]) / (2 * dt)
    qdd = (qf[2:] - 2 * qf[1:-1] + qf[:-2]) / dt ** 2
    if trim is None:
        trim = int(np.ceil(3 * fs / cutoff_hz))
    keep = np.arange(1 + trim, N - 1 - trim)
    if keep.size < 8:
        raise IdentificationError(f"trimming {trim} samples at each end leaves too few")
    inner = keep - 1
    h, g = _impulse(sos, min(N, 8 * int(np.ceil(fs / cutoff_hz)) + 64))
    comp = -h
    comp[h.size // 2] += 1.0
    rq = (q - qf)[keep]
    sigma_q = np.sqrt(np.mean(rq * rq, axis=0) / np.sum(comp * comp))
    sigma_qd = sigma_q * np.sqrt(np.sum(g * g)) / dt
    ok = np.all(np.abs(qd[inner]) > sign_margin * sigma_qd, axis=1)
    keep, inner = keep[ok], inner[ok]
    if keep.size < 8:
        raise IdentificationError("too few samples move fast enough for the sign of qd to be "
                                  "known")
    return Derived(t=t[keep], q=qf[keep], qd=qd[inner], qdd=qdd[inner], tau=tf[keep],
                   cutoff_hz=float(cutoff_hz), order=order, trim=trim, filter_tau=filter_tau,
                   sigma_q=sigma_q, sigma_qd=sigma_qd, dropped=int(np.sum(~ok)))
