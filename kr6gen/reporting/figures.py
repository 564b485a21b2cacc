"""The report's PNG figures: the paper's Figs. 11-19 redone with the generated kernels.

Deterministic output: matplotlib's Agg canvas through the object API (no
pyplot state), matplotlib's default style reset for every figure, a fixed
size and dpi (FIGURES, DPI), and no Software/date metadata in the PNG.  The
timing figures (17, 18) show measurements and so change from run to run.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

DPI = 100
# file name -> (width, height) in inches; pixels = inches * DPI
FIGURES = {
    "fig11_fk.png": (9.0, 6.0),
    "fig12_ik.png": (12.0, 5.5),
    "fig13_positions.png": (9.0, 5.0),
    "fig14_velocities.png": (10.0, 8.0),
    "fig15_accelerations.png": (10.0, 8.0),
    "fig16_torques.png": (10.0, 8.0),
    "fig17_timing.png": (9.0, 5.0),
    "fig18_timing_along.png": (9.0, 5.0),
    "fig19_error.png": (10.0, 9.0),
    "statuses.png": (9.0, 7.0),
}
ERR_FLOOR_MM = 1e-15  # log-scale floor for exact (zero) errors, below any double rounding
JOINT_COLORS = ("C0", "C1", "C2")
VARIANT_STYLE = {"f64": "-", "f32": "--", "fixed": ":"}


def pixel_size(name: str) -> tuple[int, int]:
    w, h = FIGURES[name]
    return round(w * DPI), round(h * DPI)


def new_figure(size: tuple[float, float], dpi: int = DPI):
    """A matplotlib Figure in the style of every kr6gen page (the same fonts and grid,
    defaults reset first: the bytes do not depend on what ran before)."""
    import matplotlib

    matplotlib.rcdefaults()
    matplotlib.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3,
                                "legend.fontsize": 8, "svg.hashsalt": "kr6gen"})
    from matplotlib.figure import Figure

    return Figure(figsize=size, dpi=dpi, layout="constrained")


def save_png(fig, path: Path, dpi: int = DPI) -> Path:
    """The figure as a PNG without a Software or time stamp (reproducible bytes)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=dpi, format="png", metadata={"Software": None})
    return path


def _figure(name):
    return new_figure(FIGURES[name])


def _save(fig, out: Path, name: str) -> Path:
    return save_png(fig, out / name)


def _style(name: str) -> str:
    return VARIANT_STYLE.get(name, "-.")


def _intervals(mask: np.ndarray, t: np.ndarray):
    """[(t_start, t_end)] of the runs of True in mask (half a step widened each side)."""
    out = []
    if len(t) < 2:
        return out
    h = 0.5 * (t[1] - t[0])
    idx = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    for a, b in zip(idx[::2], idx[1::2]):
        out.append((t[a] - h, t[b - 1] + h))
    return out


def _mark_events(ax, line, label=True):
    t = line.t
    ax.axvline(t[line.i_axis], color="k", lw=0.8, ls=":")
    ax.axvline(t[line.i_end], color="k", lw=0.8, ls=":")
    if label:
        tr = ax.get_xaxis_transform()
        ax.text(t[line.i_axis], 0.03, " C: base axis", transform=tr, fontsize=7, va="bottom",
                rotation=90)
        ax.text(t[line.i_end], 0.03, "B: stretched ", transform=tr, fontsize=7, va="bottom",
                ha="right", rotation=90)


def _shade(ax, line, run, over):
    from matplotlib.patches import Patch

    handles = []
    for a, b in _intervals((run.st_jv & 8) != 0, line.t):
        ax.axvspan(a, b, color="0.6", alpha=0.25, lw=0)
    handles.append(Patch(color="0.6", alpha=0.25, label="joint_velocity DAMPED"))
    if over is not None and over.any():
        for a, b in _intervals(over, line.t):
            ax.axvspan(a, b, color="red", alpha=0.12, lw=0)
        handles.append(Patch(color="red", alpha=0.12, label="a joint speed over its limit"))
    return handles


# --------------------------------------------------------------------------


def fig11(out, ctx):
    fig = _figure("fig11_fk.png")
    a1, a2 = fig.subplots(2, 1, sharex=True)
    k = np.arange(len(ctx.fk_q))
    p = ctx.fk[ctx.primary][0]
    for j, lab in enumerate("xyz"):
        a1.plot(k, p[:, j], color=JOINT_COLORS[j], label=f"{lab} ({ctx.model.prefix}_fk_position, {ctx.primary})")
    a1.set_ylabel("wrist centre [m]")
    a1.set_title("Fig. 11: forward kinematics over a joint sweep (every joint lower -> upper "
                 "limit)")
    a1.legend(loc="best")
    for name, (_, err) in ctx.fk.items():
        a2.semilogy(k, np.maximum(err * 1e3, ERR_FLOOR_MM), _style(name),
                    label=f"{name}: |p_C - p_eq10| (max {err.max() * 1e3:.2e} mm)")
    if ctx.kr6_arm:
        a2.axhline(0.1, color="red", lw=1, label="repeatability 0.1 mm (Table 4)")
    a2.set_ylabel("difference from eq. (10) [mm]")
    a2.set_xlabel("sample of the sweep")
    a2.legend(loc="best")
    return _save(fig, out, "fig11_fk.png")


def fig12(out, ctx):
    import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3d projection)

    from .trajectory import arm_points

    line, geo, run = ctx.line, ctx.geo, ctx.runs[ctx.primary]
    fig = _figure("fig12_ik.png")
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(*line.p.T, color="0.5", lw=3, alpha=0.5, label="target line A -> B")
    from ..symbolic.ik import fk_eq10

    pf = fk_eq10(geo, geo.q_to_t(run.q))
    ax.plot(*pf[::40].T, "o", ms=2, color="C0", label=f"FK of the IK solution ({ctx.primary})")
    picks = [0, line.i_axis, (line.i_axis + line.i_end) // 2, line.i_end]
    names = ("A", "C", "halfway", "B")
    for n, i in enumerate(picks):
        pts = arm_points(geo, run.q[i])
        ax.plot(*pts.T, "-o", color=f"C{n + 1}", ms=3, lw=1.5,
                label=f"arm at {names[n]} (s = {line.s[i]:.3f} m)")
    ax.scatter(*line.C, color="k", marker="x", s=40)
    ax.scatter(*line.B, color="k", marker="*", s=60)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=20, azim=-60)
    ax.set_title("Fig. 12: inverse kinematics along the oblique line")
    ax.legend(loc="upper left", fontsize=7)

    # the arm plane: signed distance from the base axis r, height z
    b2 = fig.add_subplot(1, 2, 2)
    e = np.array([math.cos(line.azimuth), math.sin(line.azimuth), 0.0])
    R = geo.reach
    th = np.linspace(0, 2 * math.pi, 361)
    b2.plot(geo.L2 + R * np.cos(th), geo.L1 + R * np.sin(th), color="0.6", lw=1,
            label="reach R = L3 + L4 about A2")
    b2.axvline(0.0, color="k", lw=0.8, ls=":", label="base axis (r = 0)")
    b2.plot(line.p @ e, line.p[:, 2], color="0.5", lw=3, alpha=0.5, label="target line")
    for n, i in enumerate(picks):
        pts = arm_points(geo, run.q[i])
        b2.plot(pts @ e, pts[:, 2], "-o", color=f"C{n + 1}", ms=3, lw=1.5)
    for P, lab, mk in ((line.A, "A", "o"), (line.C, "C", "x"), (line.B, "B", "*")):
        b2.plot(P @ e, P[2], mk, color="k", ms=7)
        b2.annotate(lab, (P @ e, P[2]), textcoords="offset points", xytext=(5, 5))
    b2.set_aspect("equal", adjustable="datalim")
    b2.set_xlabel(f"r [m] (arm plane at azimuth {math.degrees(line.azimuth):.0f} deg)")
    b2.set_ylabel("z [m]")
    b2.legend(loc="lower left", fontsize=7)
    b2.set_title("the arm plane: C on the base axis, B on the rim")
    return _save(fig, out, "fig12_ik.png")


def fig13(out, ctx):
    line, run, model = ctx.line, ctx.runs[ctx.primary], ctx.model
    fig = _figure("fig13_positions.png")
    ax = fig.subplots()
    for j in range(3):
        ax.plot(line.t, np.degrees(run.q[:, j]), color=JOINT_COLORS[j],
                label=f"q{j + 1} ({model.joints[j].axis_name})")
        for lim in (model.lower[j], model.upper[j]):
            ax.axhline(math.degrees(lim), color=JOINT_COLORS[j], lw=0.6, ls="--")
    _mark_events(ax, line)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("joint angle, eq. (2) convention [deg]")
    ax.set_title(f"Fig. 13: joint positions from {ctx.model.prefix}_ik ({ctx.primary}); dashed: joint limits",
                 loc="left")
    ax.legend(loc="best")
    return _save(fig, out, "fig13_positions.png")


def followable_span(ctx) -> tuple[int, int]:
    """First and last sample of the followable part (every joint speed within its limit)."""
    idx = np.flatnonzero(ctx.followable)
    return (int(idx[0]), int(idx[-1])) if len(idx) else (0, len(ctx.line.t) - 1)


def _outside(ax, handles=None):
    """The legend beside the plot, where it covers no data."""
    kw = {"handles": handles} if handles is not None else {}
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=7,
              **kw)


def _zoom(ax, ctx, series, limits, unit, label):
    """The followable part alone, on a linear axis: the spike at the stretched arm (the
    last samples of the line) is outside it, so the shape of the rest shows."""
    line, run = ctx.line, ctx.runs[ctx.primary]
    a, b = followable_span(ctx)
    t = line.t
    for a0, b0 in _intervals((run.st_jv & 8) != 0, t):
        if b0 >= t[a] and a0 <= t[b]:
            ax.axvspan(max(a0, t[a]), min(b0, t[b]), color="0.6", alpha=0.25, lw=0)
    for j in range(3):
        ax.plot(t[a:b + 1], series[a:b + 1, j], color=JOINT_COLORS[j])
    top = float(np.abs(series[a:b + 1]).max()) if b >= a else 1.0
    for value, color, ls in limits:
        top = max(top, abs(value))
        for sg in (1, -1):
            ax.axhline(sg * value, color=color, lw=0.8, ls=ls)
    ax.set_ylim(-1.08 * top, 1.08 * top)
    ax.set_xlim(t[a], t[b])
    if line.i_axis <= b:
        ax.axvline(t[line.i_axis], color="k", lw=0.8, ls=":")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{label} [{unit}] (linear)")
    ax.set_title(f"zoom: the followable part, samples {a}-{b} (t = {t[a]:.3f} to {t[b]:.3f} s, "
                 f"every joint speed within its limit), linear scale; the spike at B is "
                 f"left out", loc="left", fontsize=8)


def fig14(out, ctx):
    line, run, model = ctx.line, ctx.runs[ctx.primary], ctx.model
    fig = _figure("fig14_velocities.png")
    ax, zo = fig.subplots(2, 1, height_ratios=(1.15, 1.0))
    handles = _shade(ax, line, run, ctx.over_speed)
    for j in range(3):
        h, = ax.plot(line.t, np.degrees(run.qd[:, j]), color=JOINT_COLORS[j],
                     label=f"q{j + 1} rate")
        handles.append(h)
    vmax = math.degrees(max(jt.max_speed for jt in model.joints))
    for s in (1, -1):
        h1 = ax.axhline(s * vmax, color="k", lw=0.8, ls="--")
        if ctx.kr6_arm:
            h2 = ax.axhline(s * 600.0, color="red", lw=0.8, ls="--")
    h1.set_label(f"model limit {vmax:.0f} deg/s")
    handles.append(h1)
    if ctx.kr6_arm:
        h2.set_label("Table 4: 600 deg/s")
        handles.append(h2)
    ax.set_yscale("symlog", linthresh=vmax, linscale=2.0)
    _mark_events(ax, line)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"joint velocity [deg/s] (linear up to {vmax:.0f}, then log)")
    ax.set_title(f"Fig. 14: joint velocities from {ctx.model.prefix}_joint_velocity "
                 f"({ctx.primary}), the whole line", loc="left")
    _outside(ax, handles)
    _zoom(zo, ctx, np.degrees(run.qd), [(vmax, "k", "--")], "deg/s", "joint velocity")
    return _save(fig, out, "fig14_velocities.png")


def fig15(out, ctx):
    line, run, model = ctx.line, ctx.runs[ctx.primary], ctx.model
    fig = _figure("fig15_accelerations.png")
    ax, zo = fig.subplots(2, 1, height_ratios=(1.15, 1.0))
    handles = _shade(ax, line, run, ctx.over_speed)
    for j in range(3):
        h, = ax.plot(line.t, np.degrees(run.qdd[:, j]), color=JOINT_COLORS[j],
                     label=f"q{j + 1} acceleration")
        handles.append(h)
    amax = math.degrees(max(jt.max_accel for jt in model.joints))
    for s in (1, -1):
        h1 = ax.axhline(s * amax, color="k", lw=0.8, ls="--")
    h1.set_label(f"model limit {amax:.0f} deg/s^2 (estimate)")
    handles.append(h1)
    ax.set_yscale("symlog", linthresh=amax, linscale=2.0)
    _mark_events(ax, line)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"joint acceleration [deg/s^2] (linear up to {amax:.0f}, then log)")
    ax.set_title("Fig. 15: joint accelerations, central differences of Fig. 14, the whole "
                 "line", loc="left")
    _outside(ax, handles)
    _zoom(zo, ctx, np.degrees(run.qdd), [(amax, "k", "--")], "deg/s^2", "joint acceleration")
    return _save(fig, out, "fig15_accelerations.png")


def fig16(out, ctx):
    line, run = ctx.line, ctx.runs[ctx.primary]
    fig = _figure("fig16_torques.png")
    ax, zo = fig.subplots(2, 1, height_ratios=(1.15, 1.0))
    handles = _shade(ax, line, run, ctx.over_speed)
    for j in range(3):
        h, = ax.plot(line.t, run.tau[:, j], color=JOINT_COLORS[j], label=f"tau{j + 1}")
        handles.append(h)
    if ctx.kr6_arm:
        for s in (1, -1):
            h1 = ax.axhline(s * 3400.0, color="red", lw=0.8, ls="--")
            h2 = ax.axhline(s * 1250.0, color="k", lw=0.8, ls=":")
        h1.set_label("Table 4: 3400 N m")
        h2.set_label("paper: max 1250 N m")
        handles += [h1, h2]
    ax.set_yscale("symlog", linthresh=1000.0, linscale=2.0)
    _mark_events(ax, line)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("joint torque [N m] (linear up to 1000, then log)")
    ax.set_title(f"Fig. 16: torques from {ctx.model.prefix}_inverse_dynamics ({ctx.primary}), "
                 f"{ctx.payload_kg:g} kg payload, the whole line", loc="left")
    _outside(ax, handles)
    _zoom(zo, ctx, run.tau, [(1250.0, "k", ":")] if ctx.kr6_arm else [], "N m",
          "joint torque")
    return _save(fig, out, "fig16_torques.png")


def _ref_lines(ax):
    ax.axhline(0.55, color="red", lw=1, ls="--", label="paper: DSP 0.55 ms per IK point")
    ax.axhline(1.17, color="k", lw=1, ls="--", label="period 1.17 ms (Table 5)")


def fig17(out, ctx):
    fig = _figure("fig17_timing.png")
    ax = fig.subplots()
    kernels = ctx.timed_kernels
    names = list(ctx.timing)
    w = 0.8 / max(1, len(names))
    for n, name in enumerate(names):
        med = [ctx.timing[name]["median_s"].get(k, np.nan) * 1e3 for k in kernels]
        x = np.arange(len(kernels)) + (n - (len(names) - 1) / 2) * w
        ax.bar(x, med, width=w, label=name, color=f"C{n}")
        for xi, m in zip(x, med):
            if np.isfinite(m):
                ax.text(xi, m * 1.15, f"{m * 1e6:.0f} ns", ha="center", fontsize=7)
    _ref_lines(ax)
    ax.set_yscale("log")
    ax.set_ylim(1e-6, 10)
    ax.set_xticks(np.arange(len(kernels)), kernels)
    ax.set_ylabel("time per point [ms] (median)")
    ax.set_title(f"Fig. 17: time per trajectory point, {ctx.machine}", loc="left")
    ax.legend(loc="upper left", fontsize=7)
    return _save(fig, out, "fig17_timing.png")


def fig18(out, ctx):
    line = ctx.line
    fig = _figure("fig18_timing_along.png")
    ax = fig.subplots()
    for n, (name, tm) in enumerate(ctx.timing.items()):
        for k, col in (("ik", f"C{2 * n}"), ("ik_newton", f"C{2 * n + 1}")):
            if k in tm["per_point_s"]:
                ax.plot(line.t, tm["per_point_s"][k] * 1e3, _style(name), color=col, lw=0.8,
                        label=f"{name} {k}")
    _ref_lines(ax)
    _mark_events(ax, line)
    ax.set_yscale("log")
    ax.set_ylim(1e-6, 10)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("time of one IK solve [ms] (median of repeats)")
    ax.set_title("Fig. 18: IK time at each point of the line", loc="left")
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    return _save(fig, out, "fig18_timing_along.png")


ENVELOPE = 32  # Fig. 19: samples per window of the drawn maximum


def envelope(err: np.ndarray, k: int = ENVELOPE) -> tuple[np.ndarray, np.ndarray]:
    """(index of each window's centre, the window's maximum): windows of k samples."""
    n = len(err) // k * k
    if n == 0:
        return np.array([0]), np.array([err.max()])
    peaks = err[:n].reshape(-1, k).max(axis=1)
    if n < len(err):
        peaks = np.r_[peaks, err[n:].max()]
    centre = np.minimum(np.arange(len(peaks)) * k + k // 2, len(err) - 1)
    return centre, peaks


def fig19(out, ctx):
    """One panel per variant, so that traces of similar size do not hide each other: each
    error drawn faintly at every sample and, solid, as its maximum over windows of
    ENVELOPE samples; a Newton solve that did not converge is marked."""
    line = ctx.line
    fig = _figure("fig19_error.png")
    names = [n for n, r in ctx.runs.items()
             if r.own.get("ik") or r.err_nt is not None or r.err_fk is not None]
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    t = line.t
    for ax, name in zip(axes, names):
        run = ctx.runs[name]
        sym = run.status_names
        traces = []
        if run.own.get("ik"):
            traces.append((run.err_ik, "C0", "closed-form IK (ik)"))
        elif run.err_fk is not None:
            traces.append((run.err_fk, "C0", f"fk_position at the {ctx.primary} solution "
                                             "(no IK in this variant)"))
        if run.err_nt is not None:
            traces.append((run.err_nt, "C1", "Newton IK (ik_newton)"))
        for err, color, label in traces:
            mm = np.maximum(err * 1e3, ERR_FLOOR_MM)
            ax.semilogy(t, mm, color=color, lw=0.4, alpha=0.3)
            c, peaks = envelope(mm)
            ax.semilogy(t[c], peaks, color=color, lw=1.3, label=label)
        if run.err_nt is not None:
            ax.axhline(run.tol_nt * 1e3, color="C1", lw=0.9, ls="--",
                       label=f"ik_newton's tol {run.tol_nt * 1e3:.3g} mm")
            bad = np.flatnonzero(run.st_nt < 0)
            if len(bad):
                names_bad = sorted({sym.get(int(run.st_nt[i]), str(run.st_nt[i])) for i in bad})
                ax.plot(t[bad], np.maximum(run.err_nt[bad] * 1e3, ERR_FLOOR_MM), "v",
                        color="red", ms=7, label=f"Newton {', '.join(names_bad)} "
                                                 f"({len(bad)} sample{'s' * (len(bad) > 1)})")
        if ctx.kr6_arm:
            ax.axhline(0.1, color="red", lw=1, ls="--", label="repeatability 0.1 mm (Table 4)")
            ax.axhline(0.08, color="k", lw=1, ls="-.", label="paper: DSP max 0.08 mm")
        _mark_events(ax, line, label=ax is axes[-1])
        ax.set_ylim(ERR_FLOOR_MM / 2, 1.0)
        ax.set_ylabel(f"[mm] (floor {ERR_FLOOR_MM:g})")
        ax.set_title(f"{name}: |FK(q) - target|", loc="left", fontsize=9)
        _outside(ax)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"Fig. 19: position error of the IK solution, FK in double (eq. 10). Solid: "
                 f"maximum over windows of {ENVELOPE} samples; faint: every sample",
                 x=0.01, ha="left", fontsize=10)
    return _save(fig, out, "fig19_error.png")


def fig_statuses(out, ctx):
    line = ctx.line
    fig = _figure("statuses.png")
    a1, a2, a3 = fig.subplots(3, 1, sharex=True)
    names = list(ctx.runs)
    marks = {1: ("*", "BOUNDARY"), 2: ("x", "BASE_AXIS"), 4: ("s", "LIMITS"), 8: ("d", "DAMPED")}
    names = [n for n in names if ctx.runs[n].own.get("ik")]
    for n, name in enumerate(names):
        run = ctx.runs[name]
        for bit, (mk, lab) in marks.items():
            sel = (run.st_ik > 0) & ((run.st_ik & bit) != 0)
            if sel.any():
                a1.plot(line.t[sel], np.full(sel.sum(), n), mk, ms=7, label=f"{name} {lab}")
        err = run.st_ik < 0
        if err.any():
            a1.plot(line.t[err], np.full(err.sum(), n), "v", color="red", ms=7,
                    label=f"{name} error status")
        if run.it_nt is not None:
            a2.step(line.t, run.it_nt, _style(name), where="mid", lw=0.8, label=f"{name}")
            bad = run.st_nt != 0
            if bad.any():
                a2.plot(line.t[bad], run.it_nt[bad], "v", color="red", ms=5,
                        label=f"{name} status != OK")
        if run.own.get("joint_velocity") and run.own.get("ik"):
            a3.semilogy(line.t, np.maximum(run.jv_res, 1e-17), _style(name), lw=0.8,
                        label=f"{name} |J qd - v| / |v|")
    a1.set_yticks(range(len(names)), names)
    a1.set_ylim(-0.5, len(names) - 0.5)
    a1.set_title(f"{ctx.model.prefix}_ik flags along the line (every other sample: OK)", loc="left")
    a1.legend(loc="center left", fontsize=7)
    a2.set_ylabel("iterations")
    a2.set_title(f"{ctx.model.prefix}_ik_newton iterations (warm start from the previous point)", loc="left")
    a2.legend(loc="upper left", fontsize=7)
    run = ctx.runs[ctx.primary]
    for a, b in _intervals((run.st_jv & 8) != 0, line.t):
        a3.axvspan(a, b, color="0.6", alpha=0.25, lw=0)
    a3.set_ylabel("relative residual")
    a3.set_title(f"{ctx.model.prefix}_joint_velocity: velocity error of its qd; grey: DAMPED ({ctx.primary})",
                 loc="left")
    a3.legend(loc="center left", fontsize=7)
    a3.set_xlabel("t [s]")
    for a in (a1, a2, a3):
        _mark_events(a, line, label=a is a1)
    return _save(fig, out, "statuses.png")


ALL = (fig11, fig12, fig13, fig14, fig15, fig16, fig17, fig18, fig19, fig_statuses)


def write_all(out: Path, ctx, tick=None) -> list[Path]:
    paths = []
    for n, f in enumerate(ALL):
        paths.append(f(out, ctx))
        if tick:
            tick("figures", n, len(ALL))
    return paths
