"""The identification page: the KR 6 simulated with measurement noise,
identified, and shown against the truth (`kr6gen identify --demo`).

One excitation trajectory is designed for the model's limits
(excitation.design) and the arm is identified along it twice by
simulate.run: from the full state (q, qd, qdd exact, tau measured) at the
state estimator's rate, and from q (encoder noise) and tau alone at the
logging rate.  The page (REPORT.md), its numbers (report.json) and four PNG
figures go into one folder:

    parameters.png          per base parameter z = (estimate - true) / std with
                            its +-3 sigma interval, both modes, and the 99.9 %
                            bound on max |z|; the relative error and the 3 sigma
                            interval as a fraction of |true|
    residuals.png           tau measured - tau predicted by the identified
                            (physically consistent) model, per joint over time,
                            with the noise's +-3 sigma
    residual_histogram.png  those residuals over the noise sigma against N(0, 1)
    excitation.png          q, qd, qdd per joint within the joint, speed and
                            acceleration limits, with the certified enclosures

Everything is seeded: the same arguments give the same bytes (no timings on
the page; the figures follow kr6gen.reporting.figures' conventions: matplotlib's
Agg canvas, default style reset, fixed size and dpi, no Software metadata).

summarize() turns the runs into the JSON document; markdown() writes the page
from that document alone, so the page and report.json cannot disagree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .simulate import SIGMA_Q, TRUE_DRIVE, Result, chi2_threshold, run, z_threshold

ALPHA = 1e-3  # the page's thresholds hold with probability 1 - ALPHA under the noise model
DPI = 100
FIGURES = {  # file -> (width, height) in inches
    "parameters.png": (13.0, 9.0),
    "residuals.png": (12.0, 8.0),
    "residual_histogram.png": (12.0, 4.2),
    "excitation.png": (12.0, 8.0),
}
MODES = ("full", "q_tau")
MODE_STYLE = {"full": ("C0", "o"), "q_tau": ("C3", "s")}
MODE_TITLE = {"full": "full state", "q_tau": "q and tau only"}
DRIVE_NAMES = ("I_a", "F_v", "F_c", "F_o")
DRIVE_UNITS = ("kg m^2", "N m s/rad", "N m", "N m")


@dataclass
class Page:
    """What the page shows: the model, the excitation and one Result per mode."""

    model: object
    excitation: object
    limits: object
    cond_design: float
    results: dict  # mode -> simulate.Result
    seed: int
    design_kw: dict


def compute(model=None, seed: int = 0, design_kw: dict | None = None, periods: int = 2,
            rate_full: float = 200.0, rate_q: float = 1000.0, cutoff_hz: float = 4.0,
            sigma_q: float = SIGMA_Q) -> Page:
    """Design the excitation (design's defaults, seed `seed`, unless design_kw)
    and identify the model's arm along it in both modes with noise seed `seed`.
    With the defaults this is simulate.demo(model, seed)."""
    from ..model import load_model
    from .base import base_parameters
    from .chain import serial_from_model
    from .excitation import Limits, design
    from .regressor import regressor

    model = model or load_model()
    kw = {"seed": seed, **(design_kw or {})}
    bp = base_parameters(regressor(serial_from_model(model), drive=True))
    lim = Limits.from_model(model)
    d = design(bp, lim, **kw)
    res = {"full": run(model, mode="full", periods=periods, rate_hz=rate_full, seed=seed,
                       excitation=d.excitation, cutoff_hz=cutoff_hz),
           "q_tau": run(model, mode="q_tau", periods=periods, rate_hz=rate_q, seed=seed,
                        excitation=d.excitation, cutoff_hz=cutoff_hz, sigma_q=sigma_q)}
    return Page(model=model, excitation=d.excitation, limits=lim, cond_design=d.cond,
                results=res, seed=seed, design_kw=kw)


# --------------------------------------------------------------------------
# the numbers


def _f(x) -> float:
    return float(x)


def _rms(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(x * x, axis=0))


def _mode_summary(res: Result) -> dict:
    s = res.series
    r = res.r
    zmax, c2 = z_threshold(r, ALPHA), chi2_threshold(r, ALPHA)
    resid = s["tau"] - s["tau_cons"]
    params = []
    for k in range(r):
        t, b, sd = _f(res.beta_true[k]), _f(res.est.beta[k]), _f(res.est.std[k])
        params.append({"name": res.names[k], "unit": res.units[k], "true": t, "estimate": b,
                       "std": sd, "lo_3sigma": b - 3 * sd, "hi_3sigma": b + 3 * sd,
                       "z": _f(res.z[k]), "consistent": _f(res.cons.beta[k]),
                       "z_consistent": _f(res.z_cons[k]),
                       "rel_error": abs(b - t) / abs(t) if t != 0 else None,
                       "rel_3sigma": 3 * sd / abs(t) if t != 0 else None})
    joints = []
    for j in range(len(res.sigma_tau)):
        joints.append({"joint": j + 1, "noise_sigma": _f(res.sigma_tau[j]),
                       "sigma_estimated": _f(res.est.sigma[j]),
                       "residual_rms": _f(res.residual_rms[j]),
                       "residual_rms_consistent": _f(_rms(resid)[j]),
                       "rms_over_sigma": _f(_rms(resid)[j] / res.sigma_tau[j]),
                       "rms_over_sigma_bound": 5 / math.sqrt(2 * res.samples),
                       "model_vs_true_rms": _f(res.prediction_rms[j]),
                       "tau_max_abs": _f(np.max(np.abs(s["tau_true"][:, j])))})
    az = np.abs(res.z)
    out = {"mode": res.mode, "samples": res.samples, "rate_hz": _f(res.rate_hz),
           "periods": res.settings["periods"],
           "max_abs_z": _f(np.max(az)), "max_abs_z_parameter": res.names[int(np.argmax(az))],
           "z_bound": zmax, "within_3sigma": int(np.sum(az <= 3)),
           "chi2": _f(res.chi2), "chi2_bound": c2, "dof": r,
           "cond_weighted": _f(res.est.cond), "cond_unweighted": _f(res.est.cond_raw),
           "consistent_max_abs_move": _f(np.max(np.abs(res.cons.z))),
           "pseudo_inertia_min_eig": [_f(v) for v in res.cons.min_eig],
           "passes": bool(np.max(az) <= zmax and res.chi2 <= c2),
           "parameters": params, "joints": joints}
    if res.mode == "q_tau":
        out.update({"sigma_q": _f(res.settings["sigma_q"]),
                    "cutoff_hz": _f(res.settings["cutoff_hz"]),
                    "dropped": int(res.settings["dropped"]),
                    "path_max_abs_z": _f(np.max(np.abs(res.path_z)))})
    return out


def summarize(page: Page, command: str, model_file: str) -> dict:
    """Every number of the page, JSON-ready (plain floats, ints, strings)."""
    import hashlib

    m = page.model
    ex, lim = page.excitation, page.limits
    b = ex.certified_bounds()
    r0 = page.results["full"]
    drive = TRUE_DRIVE if m.n == 3 else np.zeros((m.n, 4))
    return {
        "title": f"Identification of the {m.name} from simulated measurements",
        "command": command,
        "model": {"name": m.name, "file": model_file,
                  "sha256": hashlib.sha256(m.source_text.encode()).hexdigest()},
        "seed": page.seed,
        "alpha": ALPHA,
        "base_parameters": r0.r,
        "noise": {"sigma_tau": [_f(v) for v in r0.sigma_tau],
                  "sigma_q": _f(page.results["q_tau"].settings["sigma_q"])},
        "drive_true": [{"joint": j + 1, **{k: _f(drive[j, i]) for i, k in
                                            enumerate(DRIVE_NAMES)}} for j in range(m.n)],
        "excitation": {
            "period_s": _f(ex.period), "harmonics": ex.harmonics,
            "design": {k: v for k, v in page.design_kw.items()},
            "cond_design": _f(page.cond_design), "cond_along": _f(r0.cond_design),
            "joints": [{"joint": j + 1, "unit": m.joints[j].unit,
                        "q0": _f(ex.q0[j]), "a": [_f(v) for v in ex.a[j]],
                        "b": [_f(v) for v in ex.b[j]],
                        "q_lower": _f(lim.lower[j]), "q_upper": _f(lim.upper[j]),
                        "q_min": _f(b["q"][0][j]), "q_max": _f(b["q"][1][j]),
                        "qd_limit": _f(lim.speed[j]),
                        "qd_max": _f(max(-b["qd"][0][j], b["qd"][1][j])),
                        "qdd_limit": _f(lim.accel[j]),
                        "qdd_max": _f(max(-b["qdd"][0][j], b["qdd"][1][j]))}
                       for j in range(m.n)]},
        "modes": {mode: _mode_summary(page.results[mode]) for mode in MODES},
        "figures": list(FIGURES),
    }


# --------------------------------------------------------------------------
# the page


def _g(x) -> str:
    return f"{x:.6g}"


def _z(x) -> str:
    return f"{x:+.2f}"


def _deg(unit: str) -> bool:
    return unit == "rad"


def markdown(S: dict) -> str:
    """REPORT.md from summarize()'s document."""
    full, qt = S["modes"]["full"], S["modes"]["q_tau"]
    n = len(S["noise"]["sigma_tau"])
    ex = S["excitation"]
    sig = ", ".join(_g(v) for v in S["noise"]["sigma_tau"])
    L = [f"# {S['title']}", "",
         f"Written by `{S['command']}` (seeded: the same command writes the same bytes); "
         f"every number below is also in [report.json](report.json). Model: "
         f"{S['model']['name']}, `{S['model']['file']}`, sha256 "
         f"`{S['model']['sha256'][:16]}...`. How identification works: "
         "[docs/IDENTIFICATION.md](../../IDENTIFICATION.md).", "",
         "## Verdict", "",
         "| | full state | q and tau only | bound (probability 0.999 under the noise model) |",
         "| --- | --- | --- | --- |",
         f"| samples | {full['samples']} at {_g(full['rate_hz'])} Hz | {qt['samples']} at "
         f"{_g(qt['rate_hz'])} Hz ({qt['dropped']} near rest dropped) | |",
         f"| max \\|z\\| over {full['dof']} base parameters | {_g(full['max_abs_z'])} "
         f"(`{full['max_abs_z_parameter']}`) | {_g(qt['max_abs_z'])} "
         f"(`{qt['max_abs_z_parameter']}`) | {_g(full['z_bound'])} |",
         f"| parameters within +-3 sigma | {full['within_3sigma']} of {full['dof']} | "
         f"{qt['within_3sigma']} of {qt['dof']} | |",
         f"| chi^2 ({full['dof']} degrees of freedom) | {_g(full['chi2'])} | "
         f"{_g(qt['chi2'])} | {_g(full['chi2_bound'])} |",
         f"| cond(weighted Y_b) | {_g(full['cond_weighted'])} | {_g(qt['cond_weighted'])} "
         "| |",
         f"| cond(Y_b), unweighted | {_g(full['cond_unweighted'])} | "
         f"{_g(qt['cond_unweighted'])} | |",
         f"| recovered within the bounds | {'yes' if full['passes'] else 'NO'} | "
         f"{'yes' if qt['passes'] else 'NO'} | |", ""]
    L += ["z = (estimate - true) / std, with std the estimate's own standard deviation "
          "(the square root of the covariance's diagonal). If the noise is what the "
          "estimator assumes (white, Gaussian, independent across joints), each z is "
          f"standard normal, all {full['dof']} stay below {_g(full['z_bound'])} with "
          "probability 0.999 (Sidak) and chi^2 = dv^T cov^-1 dv, dv = estimate - true, "
          f"stays below its 0.999 quantile {_g(full['chi2_bound'])}. A biased regressor, "
          "a wrong noise estimate or a filter with phase lag shows up as a z or a chi^2 "
          "above these bounds.", ""]
    L += ["## Setup", "",
          f"The true arm is the model file's (payload merged into the last link) with a "
          f"drive train per joint (reflected rotor inertia I_a, viscous F_v, Coulomb F_c, "
          f"offset F_o; no published data: values of a geared 6 kg-class arm). Its "
          f"torques come from kr6gen's Newton-Euler derivation (not from the regressor that "
          f"is identified) plus the drive terms, with Gaussian noise of {sig} N m on joints "
          f"1..{n}. Noise seed {S['seed']}.", "",
          "| joint | I_a (kg m^2) | F_v (N m s/rad) | F_c (N m) | F_o (N m) | torque noise "
          "sigma (N m) |", "| --- | --- | --- | --- | --- | --- |"]
    for d, s in zip(S["drive_true"], S["noise"]["sigma_tau"]):
        L.append(f"| {d['joint']} | {_g(d['I_a'])} | {_g(d['F_v'])} | {_g(d['F_c'])} | "
                 f"{_g(d['F_o'])} | {_g(s)} |")
    L += ["", "- **full state**: q, qd, qdd as a state estimator delivers them (exact here) "
              f"and tau measured, at {_g(full['rate_hz'])} Hz;",
          f"- **q and tau only**: q with encoder noise {_g(qt['sigma_q'])} rad (standard "
          f"deviation) and tau, at {_g(qt['rate_hz'])} Hz; q low-pass filtered forward and "
          f"backward (4th-order Butterworth at {_g(qt['cutoff_hz'])} Hz: no phase lag) and "
          f"differentiated by central differences; {qt['dropped']} samples near rest "
          f"dropped, where the sign of qd (read by the Coulomb term) is unknown. Against "
          f"the estimate from exact q, qd, qdd on the same samples and torque noise, the "
          f"filtered path moves no parameter by more than {_g(qt['path_max_abs_z'])} "
          f"standard deviations.", "",
          f"Both identify the {full['dof']} base parameters by weighted least squares "
          "(per-joint noise estimated from the residuals), then fit a physically "
          "consistent set of standard parameters to them (every link's pseudo-inertia "
          "positive definite; the model file's inertias as the prior): that consistent "
          "model is what `kr6gen identify` writes, and what the residuals below are "
          "computed with. Here consistency moves no base parameter by more than "
          f"{_g(max(full['consistent_max_abs_move'], qt['consistent_max_abs_move']))} "
          "standard deviations.", ""]
    L += ["## Excitation trajectory", "",
          f"A finite Fourier series per joint ({ex['harmonics']} harmonics, period "
          f"{_g(ex['period_s'])} s, at rest at t = 0), scaled to stay inside the joint, "
          "speed and acceleration limits less a 5 % margin for every t (the enclosures "
          "below are certified over the whole period, not only at the samples), its "
          f"coefficients optimised for cond(Y_b): {_g(ex['cond_design'])} on the design's "
          f"grid, {_g(ex['cond_along'])} along 200 samples of the period.", "",
          "![excitation: q, qd, qdd per joint within the limits](excitation.png)", "",
          "| joint | q range (certified) | joint limits | max \\|qd\\| | speed limit | "
          "max \\|qdd\\| | acceleration limit |",
          "| --- | --- | --- | --- | --- | --- | --- |"]
    for j in ex["joints"]:
        if _deg(j["unit"]):
            c, u = 180 / math.pi, "deg"
        else:
            c, u = 1.0, j["unit"]
        L.append(f"| {j['joint']} | [{_g(j['q_min'] * c)}, {_g(j['q_max'] * c)}] {u} | "
                 f"[{_g(j['q_lower'] * c)}, {_g(j['q_upper'] * c)}] {u} | "
                 f"{_g(j['qd_max'] * c)} {u}/s | {_g(j['qd_limit'] * c)} {u}/s | "
                 f"{_g(j['qdd_max'] * c)} {u}/s^2 | {_g(j['qdd_limit'] * c)} {u}/s^2 |")
    L += ["", "## Recovered base parameters", "",
          "Left: z per parameter with its +-3 sigma interval (the true value, z = 0, lies "
          "inside it when \\|z\\| <= 3) and the 0.999 bound on max \\|z\\|. Right: how "
          "precisely each parameter is known in its own terms: the error and 3 sigma as a "
          "fraction of \\|true\\| (parameters whose true value is 0 have no such scale and "
          "are left out there).", "",
          "![recovered base parameters against the true ones](parameters.png)", ""]
    for mode, M in (("full", full), ("q_tau", qt)):
        L += [f"### {MODE_TITLE[mode].capitalize()} (`{mode}`)", "",
              "| base parameter | unit | true | identified | std | identified - 3 std | "
              "identified + 3 std | z | consistent |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for p in M["parameters"]:
            L.append(f"| `{p['name']}` | {p['unit']} | {_g(p['true'])} | "
                     f"{_g(p['estimate'])} | {_g(p['std'])} | {_g(p['lo_3sigma'])} | "
                     f"{_g(p['hi_3sigma'])} | {_z(p['z'])} | {_g(p['consistent'])} |")
        L.append("")
    L += ["## Torque residuals", "",
          "tau measured - tau predicted by the identified (consistent) model at the "
          "identification's own inputs, per joint. Noise alone leaves residuals of the "
          "noise's standard deviation: RMS^2 / sigma^2 averages N squared standard normal "
          "scores (less the r / n per joint that the fit takes), so RMS / sigma has "
          "standard deviation 1 / sqrt(2 N) and stays within 1 +- 5 / sqrt(2 N) "
          f"(+-{_g(full['joints'][0]['rms_over_sigma_bound'])} for the full state, "
          f"+-{_g(qt['joints'][0]['rms_over_sigma_bound'])} for q and tau); the histogram of "
          "residual / sigma lies on the standard normal density. The last column is what "
          "matters to a controller: the identified model against the noise-free "
          "torque.", "",
          "![torque residuals over time](residuals.png)", "",
          "![residuals over the noise sigma against N(0, 1)](residual_histogram.png)", "",
          "| mode | joint | noise sigma (N m) | estimated sigma | residual RMS | RMS / sigma | "
          "model vs noise-free torque, RMS | largest \\|tau\\| |",
          "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for mode, M in (("full", full), ("q_tau", qt)):
        for j in M["joints"]:
            L.append(f"| `{mode}` | {j['joint']} | {_g(j['noise_sigma'])} | "
                     f"{_g(j['sigma_estimated'])} | {_g(j['residual_rms_consistent'])} | "
                     f"{j['rms_over_sigma']:.4f} | {_g(j['model_vs_true_rms'])} | "
                     f"{_g(j['tau_max_abs'])} |")
    L.append("")
    return "\n".join(L)


# --------------------------------------------------------------------------
# figures


def _figure(name):
    from ..reporting.figures import new_figure

    return new_figure(FIGURES[name], DPI)


def _save(fig, out: Path, name: str) -> None:
    from ..reporting.figures import save_png

    save_png(fig, out / name, DPI)


def _fig_parameters(page: Page, S: dict, out: Path) -> None:
    fig = _figure("parameters.png")
    axz, axr = fig.subplots(1, 2, sharey=True, width_ratios=(3, 2))
    names = page.results["full"].names
    r = len(names)
    y = np.arange(r)[::-1]
    zb = S["modes"]["full"]["z_bound"]
    for k, mode in enumerate(MODES):
        M = S["modes"][mode]
        c, mk = MODE_STYLE[mode]
        dy = 0.18 * (1 - 2 * k)
        z = np.array([p["z"] for p in M["parameters"]])
        axz.errorbar(z, y + dy, xerr=3.0, fmt=mk, color=c, ms=4, capsize=2, lw=1,
                     label=f"{MODE_TITLE[mode]}: z +- 3 (max |z| {M['max_abs_z']:.2f})")
        rel = np.array([np.nan if p["rel_error"] is None else p["rel_error"]
                        for p in M["parameters"]])
        r3 = np.array([np.nan if p["rel_3sigma"] is None else p["rel_3sigma"]
                       for p in M["parameters"]])
        ok = np.isfinite(r3)
        axr.barh(y[ok] + dy, 100 * r3[ok], height=0.34, color=c, alpha=0.25,
                 label=f"{MODE_TITLE[mode]}: 3 sigma")
        # an exact zero error has no place on the log axis: drawn at its floor
        axr.plot(np.maximum(100 * rel[ok], 1e-4), y[ok] + dy, mk, color=c, ms=4,
                 label=f"{MODE_TITLE[mode]}: |error|")
    axz.axvline(0, color="k", lw=0.8)
    for s in (-1, 1):
        axz.axvline(s * zb, color="k", ls="--", lw=0.8,
                    label=f"0.999 bound on max |z|: {zb:.2f}" if s > 0 else None)
    axz.set_yticks(y, [f"{nm} [{u}]" for nm, u in zip(names, page.results["full"].units)])
    axz.set_ylim(-0.7, r - 0.3)
    axz.set_xlabel("z = (estimate - true) / std")
    axz.set_title("recovered base parameters, normalised: true value at 0")
    zero = [k for k, p in enumerate(S["modes"]["full"]["parameters"]) if p["true"] == 0]
    for k in zero:
        axr.text(0.02, y[k], "true value 0: no relative scale", transform=axr.get_yaxis_transform(),
                 va="center", fontsize=7, color="0.35")
    axr.set_xscale("log")
    axr.set_xlabel("% of |true|")
    axr.set_title("error and 3 sigma relative to the true value")
    handles, labels = [], []
    for ax in (axz, axr):
        h, lab = ax.get_legend_handles_labels()
        handles += h
        labels += lab
    fig.legend(handles, labels, loc="outside lower center", ncol=4)
    _save(fig, out, "parameters.png")


def _fig_residuals(page: Page, S: dict, out: Path) -> None:
    fig = _figure("residuals.png")
    n = page.model.n
    axs = fig.subplots(n, 2, sharex=True, squeeze=False)
    for k, mode in enumerate(MODES):
        res = page.results[mode]
        s = res.series
        e = s["tau"] - s["tau_cons"]
        c, _ = MODE_STYLE[mode]
        for j in range(n):
            ax = axs[j, k]
            sg = res.sigma_tau[j]
            J = S["modes"][mode]["joints"][j]
            # points, not a line: the q-and-tau samples have gaps where they were dropped
            ax.plot(s["t"], e[:, j], ",", color=c, alpha=0.6)
            for m_, ls in ((1, ":"), (3, "--")):
                ax.axhline(m_ * sg, color="k", ls=ls, lw=0.8,
                           label=f"+-{m_} sigma (noise {sg:g} N m)" if m_ == 3 else None)
                ax.axhline(-m_ * sg, color="k", ls=ls, lw=0.8)
            ax.set_ylim(-5 * sg, 5 * sg)
            ax.set_ylabel(f"joint {j + 1} [N m]")
            ax.set_title(f"{MODE_TITLE[mode]}, joint {j + 1}: RMS "
                         f"{J['residual_rms_consistent']:.3g} N m = "
                         f"{J['rms_over_sigma']:.3f} sigma; |tau| up to "
                         f"{J['tau_max_abs']:.0f} N m", fontsize=9)
            if j == 0:
                ax.legend(loc="upper right")
        axs[-1, k].set_xlabel("t [s]")
    fig.suptitle("torque residuals: measured - predicted by the identified model")
    _save(fig, out, "residuals.png")


def _fig_histogram(page: Page, S: dict, out: Path) -> None:
    fig = _figure("residual_histogram.png")
    n = page.model.n
    axs = fig.subplots(1, n, sharey=True, squeeze=False)[0]
    edges = np.linspace(-5, 5, 51)
    x = np.linspace(-5, 5, 401)
    pdf = np.exp(-x * x / 2) / math.sqrt(2 * math.pi)
    for j in range(n):
        ax = axs[j]
        for mode in MODES:
            res = page.results[mode]
            s = res.series
            u = (s["tau"][:, j] - s["tau_cons"][:, j]) / res.sigma_tau[j]
            c, _ = MODE_STYLE[mode]
            J = S["modes"][mode]["joints"][j]
            ax.hist(np.clip(u, edges[0], edges[-1]), bins=edges, density=True,
                    histtype="step", color=c, lw=1.2,
                    label=f"{MODE_TITLE[mode]} (N = {res.samples}): RMS "
                          f"{J['rms_over_sigma']:.3f} sigma")
        ax.plot(x, pdf, "k--", lw=0.9, label="N(0, 1)")
        ax.set_ylim(0, 0.55)
        ax.set_xlabel(f"joint {j + 1}: residual / noise sigma")
        ax.legend(loc="upper left", fontsize=7)
    axs[0].set_ylabel("density")
    _save(fig, out, "residual_histogram.png")


def _fig_excitation(page: Page, S: dict, out: Path) -> None:
    fig = _figure("excitation.png")
    m, ex, lim = page.model, page.excitation, page.limits
    n = m.n
    axs = fig.subplots(n, 3, sharex=True, squeeze=False)
    t = np.linspace(0.0, ex.period, 2001)
    st = ex.state(t)
    b = ex.certified_bounds()
    limits = ((lim.lower, lim.upper), (-lim.speed, lim.speed), (-lim.accel, lim.accel))
    for j in range(n):
        c, u = (180 / math.pi, "deg") if _deg(m.joints[j].unit) else (1.0, m.joints[j].unit)
        for i, (what, sfx) in enumerate((("q", ""), ("qd", "/s"), ("qdd", "/s^2"))):
            ax = axs[j, i]
            ax.plot(t, st[i][:, j] * c, color=f"C{j}", lw=1.2, label=f"{what}{j + 1}")
            lo, hi = limits[i][0][j] * c, limits[i][1][j] * c
            ax.axhline(lo, color="C3", lw=1.0, label="limit")
            ax.axhline(hi, color="C3", lw=1.0)
            ax.axhline(b[what][0][j] * c, color="0.4", ls=":", lw=0.9,
                       label="certified enclosure")
            ax.axhline(b[what][1][j] * c, color="0.4", ls=":", lw=0.9)
            pad = 0.06 * (hi - lo)
            ax.set_ylim(lo - pad, hi + pad)
            ax.set_ylabel(f"{what}{j + 1} [{u}{sfx}]")
            if j == 0:
                ax.set_title({"q": "position", "qd": "speed", "qdd": "acceleration"}[what])
                ax.legend(loc="upper right", fontsize=7)
    for i in range(3):
        axs[-1, i].set_xlabel("t [s] (one period; the data take "
                              f"{S['modes']['full']['periods']})")
    fig.suptitle(f"excitation trajectory: {ex.harmonics} harmonics, period {ex.period:g} s, "
                 f"cond(Y_b) {S['excitation']['cond_design']:.4g}")
    _save(fig, out, "excitation.png")


def write_figures(page: Page, S: dict, out: Path) -> list[str]:
    """The four PNGs into out; their names."""
    out = Path(out)
    _fig_parameters(page, S, out)
    _fig_residuals(page, S, out)
    _fig_histogram(page, S, out)
    _fig_excitation(page, S, out)
    return list(FIGURES)


def write_page(out: Path, page: Page, command: str, model_file: str, note=None) -> dict:
    """REPORT.md, report.json and the figures into out, each file replaced
    whole (written beside it first); returns the JSON document."""
    import json
    import os
    import shutil
    import tempfile

    S = summarize(page, command, model_file)
    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="kr6gen-identify-page-") as tmp:
        stage = Path(tmp)
        write_figures(page, S, stage)
        (stage / "report.json").write_text(json.dumps(S, indent=1) + "\n", encoding="utf-8")
        (stage / "REPORT.md").write_text(markdown(S), encoding="utf-8")
        out.mkdir(parents=True, exist_ok=True)
        for f in sorted(stage.iterdir()):
            part = out / f".{f.name}.part"
            shutil.copyfile(f, part)
            os.replace(part, out / f.name)
            if note:
                note(f"wrote {out / f.name}")
    return S
