"""The built-in KR 6 identified from simulated measurements.

The "true" arm is the model file's (kr6gen/robots/kr6.toml, payload merged
into link 3) with a drive train of plausible size (TRUE_DRIVE: no published
data; reflected rotor inertias, viscous and Coulomb friction and offsets of
a geared 6 kg-class arm).  It follows an excitation trajectory (excitation.py);
the torques are its inverse dynamics, computed by kr6gen.derive.recursive.rnea
(the Newton-Euler derivation, not the regressor being identified) plus the
drive terms, with Gaussian noise of SIGMA_TAU added; q is measured with
noise SIGMA_Q where the mode reads q only.  Then:

* "full": q, qd, qdd as a state estimator delivers them (exact here) and the
  noisy tau: weighted least squares (estimate.wls), physical consistency
  (estimate.consistent, the model file's inertias as the prior);
* "q_tau": q with encoder noise and the noisy tau only: estimate.derivatives
  (zero-phase Butterworth, central differences) first.

run() returns the figures, markdown() writes them as a Markdown section.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.stats

from ..derive import recursive as rc
from ..derive.binder import Binder
from ..derive.serial import Serial
from .base import base_parameters
from .chain import model_pi, serial_from_model
from .estimate import Consistent, Estimate, consistent, derivatives, wls
from .evaluate import Compiled
from .excitation import Excitation, Limits, design
from .regressor import regressor, state_inputs

# per joint [I_a kg m^2, F_v N m s/rad, F_c N m, F_o N m]: estimates
TRUE_DRIVE = np.array([[2.5, 8.0, 20.0, 0.5],
                       [2.5, 10.0, 25.0, -1.5],
                       [1.0, 5.0, 12.0, 0.8]])
SIGMA_TAU = np.array([3.0, 5.0, 2.0])  # N m: about 1 % of each joint's torque range
SIGMA_Q = 2e-5  # rad: a 2^18-count encoder's quantisation, as a standard deviation


class InverseDynamics:
    """tau(q, qd, qdd) of a Serial by kr6gen.derive.recursive.rnea, vectorised."""

    def __init__(self, ch: Serial):
        self.ch = ch
        B = Binder()
        tau = rc.rnea(ch, B)
        self._fn = Compiled((*ch.q, *ch.s, *ch.c, *ch.qd, *ch.qdd), B.defs, tau)

    def __call__(self, q, qd, qdd) -> np.ndarray:
        cols, _ = state_inputs(self.ch, q, qd, qdd)
        return self._fn.array(*cols)


def drive_torque(drive, qd, qdd) -> np.ndarray:
    d = np.asarray(drive, float)
    return d[:, 0] * qdd + d[:, 1] * qd + d[:, 2] * np.sign(qd) + d[:, 3]


@dataclass(frozen=True)
class Measurements:
    """Simulated samples: t, the true state, what is measured, and the truth."""

    t: np.ndarray
    q: np.ndarray  # measured (noisy when sigma_q > 0)
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray  # measured
    q_true: np.ndarray
    tau_true: np.ndarray
    sigma_tau: np.ndarray
    sigma_q: float


def simulate(ch: Serial, ex: Excitation, drive, periods: int = 2, rate_hz: float = 200.0,
             sigma_tau=SIGMA_TAU, sigma_q: float = 0.0, seed: int = 0) -> Measurements:
    """Sample the trajectory at rate_hz for `periods` periods and measure it."""
    rng = np.random.default_rng(seed)
    N = int(round(periods * ex.period * rate_hz))
    t = np.arange(N) / rate_hz
    q, qd, qdd = ex.state(t)
    tau = InverseDynamics(ch)(q, qd, qdd) + drive_torque(drive, qd, qdd)
    sig = np.broadcast_to(np.asarray(sigma_tau, float), (ch.n,))
    noise = rng.standard_normal(tau.shape) * sig
    qn = q + (rng.standard_normal(q.shape) * sigma_q if sigma_q > 0 else 0.0)
    return Measurements(t=t, q=qn, qd=qd, qdd=qdd, tau=tau + noise, q_true=q, tau_true=tau,
                        sigma_tau=np.array(sig), sigma_q=float(sigma_q))


def z_threshold(r: int, alpha: float = 1e-3) -> float:
    """|z| that r independent standard normal scores all stay below with
    probability at least 1 - alpha (Sidak): Phi^-1((1 + (1 - alpha)^(1/r)) / 2)."""
    return float(scipy.stats.norm.ppf((1 + (1 - alpha) ** (1 / r)) / 2))


def chi2_threshold(r: int, alpha: float = 1e-3) -> float:
    """The (1 - alpha) quantile of chi^2 with r degrees of freedom."""
    return float(scipy.stats.chi2.ppf(1 - alpha, r))


@dataclass
class Result:
    """Figures of one simulated identification."""

    mode: str
    names: tuple
    units: tuple
    beta_true: np.ndarray
    est: Estimate
    cons: Consistent
    z: np.ndarray  # (beta_hat - beta_true) / std
    chi2: float
    z_cons: np.ndarray  # (beta_consistent - beta_true) / std
    residual_rms: np.ndarray  # tau - Y_b beta_hat, per joint, on the samples used
    prediction_rms: np.ndarray  # tau_true - consistent model, per joint (noise-free truth)
    path_z: np.ndarray | None  # q_tau: (beta_hat - beta_hat from the exact derivatives) / std
    sigma_tau: np.ndarray
    samples: int
    rate_hz: float
    cond_design: float
    seconds: float
    settings: dict = field(default_factory=dict)
    # the samples the estimate used, for plots: t (N,) and, each (N, n), q (the
    # true joint angles), tau (measured), tau_true (noise-free), tau_hat = Y_b
    # beta_hat and tau_cons = Y_b beta_consistent at the identification's inputs
    series: dict | None = None

    @property
    def r(self) -> int:
        return len(self.names)


def run(model=None, mode: str = "full", periods: int = 2, rate_hz: float | None = None,
        seed: int = 0, excitation: Excitation | None = None, design_kw: dict | None = None,
        cutoff_hz: float = 4.0, sigma_q: float = SIGMA_Q) -> Result:
    """Simulate the model's arm (the built-in KR 6 by default) with TRUE_DRIVE,
    identify it in `mode` ("full" or "q_tau") and return the figures."""
    from ..model import load_model

    if mode not in ("full", "q_tau"):
        raise ValueError(f"mode {mode!r}: 'full' or 'q_tau'")
    t0 = time.perf_counter()
    model = model or load_model()
    ch = serial_from_model(model)
    bp = base_parameters(regressor(ch, drive=True))
    drive = TRUE_DRIVE if model.n == 3 else np.zeros((model.n, 4))
    if excitation is None:
        d = design(bp, Limits.from_model(model), **(design_kw or {}))
        excitation, cond_design = d.excitation, d.cond
    else:
        from .excitation import stacked_cond
        cond_design = stacked_cond(bp, excitation, 200)
    rate = rate_hz or (200.0 if mode == "full" else 1000.0)
    meas = simulate(ch, excitation, drive, periods=periods, rate_hz=rate,
                    sigma_q=sigma_q if mode == "q_tau" else 0.0, seed=seed)
    if mode == "full":
        q, qd, qdd, tau, tau_true = meas.q, meas.qd, meas.qdd, meas.tau, meas.tau_true
    else:
        der = derivatives(meas.t, meas.q, meas.tau, cutoff_hz)
        keep = np.isin(meas.t, der.t)
        q, qd, qdd, tau = der.q, der.qd, der.qdd, der.tau
        tau_true = meas.tau_true[keep]
    est = wls(bp, q, qd, qdd, tau)
    path_z = None
    if mode == "q_tau":  # the same samples and torque noise with exact q, qd, qdd
        exact = wls(bp, meas.q_true[keep], meas.qd[keep], meas.qdd[keep], meas.tau[keep])
        path_z = (est.beta - exact.beta) / est.std
    prior = model_pi(model, np.zeros((model.n, 4)))
    cons = consistent(bp, est, prior)
    pi_true = model_pi(model, drive)
    beta_true = bp.beta(pi_true)
    dv = est.beta - beta_true
    z = dv / est.std
    chi2 = float(dv @ np.linalg.solve(est.cov, dv))
    Yb = bp.numeric(q, qd, qdd)
    tau_hat = np.einsum("kir,r->ki", Yb, est.beta)
    res = tau - tau_hat
    qt, qdt, qddt = (meas.q_true, meas.qd, meas.qdd) if mode == "full" else \
        (meas.q_true[keep], meas.qd[keep], meas.qdd[keep])
    pred = np.einsum("kir,r->ki", bp.numeric(qt, qdt, qddt), cons.beta)
    true_here = meas.tau_true if mode == "full" else tau_true
    return Result(mode=mode, names=bp.names, units=bp.units, beta_true=beta_true, est=est,
                  cons=cons, z=z, chi2=chi2, z_cons=(cons.beta - beta_true) / est.std,
                  residual_rms=np.sqrt(np.mean(res ** 2, axis=0)),
                  prediction_rms=np.sqrt(np.mean((true_here - pred) ** 2, axis=0)),
                  path_z=path_z,
                  sigma_tau=meas.sigma_tau, samples=q.shape[0], rate_hz=rate,
                  cond_design=cond_design, seconds=time.perf_counter() - t0,
                  settings={"periods": periods, "seed": seed, "period_s": excitation.period,
                            "harmonics": excitation.harmonics,
                            "cutoff_hz": cutoff_hz if mode == "q_tau" else None,
                            "sigma_q": sigma_q if mode == "q_tau" else 0.0,
                            "dropped": der.dropped if mode == "q_tau" else 0},
                  series={"t": meas.t if mode == "full" else der.t, "q": qt, "tau": tau,
                          "tau_true": true_here, "tau_hat": tau_hat,
                          "tau_cons": np.einsum("kir,r->ki", Yb, cons.beta)})


def _g(x: float) -> str:
    return f"{x:.6g}"


def markdown(results: list[Result], title: str = "Identification of the KR 6 from simulated data") -> str:
    """A Markdown section: the setup, per mode the recovered base parameters
    against the true ones (errors in standard deviations) and the torque
    residuals against the noise."""
    r0 = results[0]
    lines = [f"## {title}", "",
             "The built-in KR 6 (model file inertias, payload merged into link 3) with a "
             "drive train of plausible size (reflected rotor inertia I_a, viscous F_v, "
             "Coulomb F_c and offset F_o per joint; kr6gen.identify.simulate.TRUE_DRIVE) "
             "follows an optimised excitation trajectory (finite Fourier series, "
             f"{r0.settings['harmonics']} harmonics, period {_g(r0.settings['period_s'])} s, "
             f"cond(Y_b) = {_g(r0.cond_design)} along it); its torques come from the "
             "Newton-Euler derivation plus the drive terms, with Gaussian noise of standard "
             f"deviation {', '.join(_g(s) for s in r0.sigma_tau)} N m on joints 1..{len(r0.sigma_tau)}. "
             f"{r0.r} base parameters are identified by weighted least squares; z is the "
             "error in units of the estimate's own standard deviation. Under the noise "
             "model z is standard normal: all |z| stay below "
             f"{_g(z_threshold(r0.r))} and chi^2 below {_g(chi2_threshold(r0.r))} with "
             "probability 0.999.", ""]
    for res in results:
        s = res.settings
        how = ("q, qd, qdd from the state estimator (exact), tau measured" if res.mode == "full"
               else f"q measured with noise {_g(s['sigma_q'])} rad and tau only: zero-phase "
                    f"Butterworth at {_g(s['cutoff_hz'])} Hz, central differences, "
                    f"{s['dropped']} samples near rest dropped (sign of qd unknown)")
        lines += [f"### Mode `{res.mode}`: {how}", "",
                  f"{res.samples} samples at {_g(res.rate_hz)} Hz ({s['periods']} periods); "
                  f"cond(weighted Y_b) = {_g(res.est.cond)}; max |z| = "
                  f"{_g(float(np.max(np.abs(res.z))))}, chi^2 = {_g(res.chi2)} "
                  f"({res.r} degrees of freedom); identification in {res.seconds:.1f} s."
                  + ("" if res.path_z is None else
                     f" What the path from q alone costs: its estimate differs from the one "
                     f"with exact q, qd, qdd on the same samples and torque noise by at most "
                     f"{_g(float(np.max(np.abs(res.path_z))))} standard deviations."), "",
                  "| base parameter | unit | true | identified | std | z | consistent |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for k in range(res.r):
            lines.append(f"| `{res.names[k]}` | {res.units[k]} | {_g(res.beta_true[k])} | "
                         f"{_g(res.est.beta[k])} | {_g(res.est.std[k])} | "
                         f"{res.z[k]:+.2f} | {_g(res.cons.beta[k])} |")
        lines += ["", "| joint | noise sigma (N m) | estimated sigma | residual RMS | "
                      "consistent model vs true torque, RMS |",
                  "| --- | --- | --- | --- | --- |"]
        for j in range(len(res.sigma_tau)):
            lines.append(f"| {j + 1} | {_g(res.sigma_tau[j])} | {_g(res.est.sigma[j])} | "
                         f"{_g(res.residual_rms[j])} | {_g(res.prediction_rms[j])} |")
        lines.append("")
    return "\n".join(lines)


def demo(model=None, seed: int = 0, design_kw: dict | None = None) -> list[Result]:
    """The report's figures: one optimised excitation (design's defaults unless
    design_kw), identified from full data at 200 Hz and from q and tau alone at
    1 kHz, the same seed."""
    from ..model import load_model

    model = model or load_model()
    bp = base_parameters(regressor(serial_from_model(model), drive=True))
    ex = design(bp, Limits.from_model(model), **(design_kw or {})).excitation
    return [run(model, mode="full", excitation=ex, seed=seed),
            run(model, mode="q_tau", excitation=ex, seed=seed)]


def demo_markdown(model=None, seed: int = 0, design_kw: dict | None = None) -> str:
    """demo() as a Markdown section, for `kr6gen report` or an identify page."""
    return markdown(demo(model, seed, design_kw))


if __name__ == "__main__":
    print(demo_markdown(), end="")
