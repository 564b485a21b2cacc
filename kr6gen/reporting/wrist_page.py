"""The six-axis page of `kr6gen report`: a straight line through a wrist
singularity (kr6gen.reporting.wrist_line) followed with the generated
closed-form pose IK (<prefix>_ik_pose) of a six-axis arm of the ortho-parallel
family, in f64 and f32: REPORT.md, report.json and the PNG figures in the
page's folder (by default docs/report/six_axis/).

`kr6gen report --model kr6_6axis` (any model whose generation has ik_pose)
runs it in place of the 3-axis report (kr6gen/report.py: `six_axis`,
`run_page`).
"""

from __future__ import annotations

import hashlib
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from ..fields import InputError
from . import wrist_line as wl
from .document import fmt

VARIANTS = ("f64", "f32")
DPI = 100
FIGURES = {
    "wrist_angles.png": (10.0, 7.0),
    "wrist_speeds.png": (10.0, 8.0),
    "wrist_split.png": (10.0, 6.0),
    "wrist_status.png": (10.0, 6.0),
    "wrist_error.png": (10.0, 6.0),
    "wrist_miss.png": (10.0, 5.0),
}
STYLE = {"f64": "-", "f32": "--"}
WS = wl.STATUS["WRIST_SINGULAR"]
ZOOM = 12  # samples each side of the singular one in wrist_split.png
# the near-miss panel of wrist_miss.png: q4 along these lines
MISS_SHOWN = (1e-3, 1e-2, 3e-2, 1e-1)


def six_axis(model):
    """kr6gen.ik.opw's Detection when the model's generation has the closed-form
    pose IK (ik_pose_all, ik_pose), else None."""
    if model.n != 6:
        return None
    from ..pipeline import opw_ik

    det, _ = opw_ik(model)
    return det


# --------------------------------------------------------------------------
# figures


def _figure(name):
    from .figures import new_figure

    return new_figure(FIGURES[name], DPI)


def _save(fig, out: Path, name: str) -> None:
    from .figures import save_png

    save_png(fig, out / name, DPI)


def _mark(ax, t_s):
    ax.axvline(t_s, color="k", lw=0.8, ls=":")


def write_figures(out: Path, line, runs: dict, misses, vmax, names) -> None:
    t = line.t
    tm = 0.5 * (t[1:] + t[:-1])  # a step's speed belongs to its middle
    ts = t[line.i_s]
    vm = np.degrees(np.asarray(vmax))

    fig = _figure("wrist_angles.png")
    axs = fig.subplots(3, 2, sharex=True).ravel()
    for j, ax in enumerate(axs):
        for n, r in runs.items():
            ax.plot(t, np.degrees(r.q[:, j]), STYLE[n], lw=1.0, label=n)
        _mark(ax, ts)
        ax.set_ylabel(f"{names[j]} [deg]")
    axs[0].legend(loc="best")
    for ax in axs[-2:]:
        ax.set_xlabel("t [s]")
    fig.suptitle("Joint angles along the line (ik_pose, q_prev = the previous solution); "
                 "dotted: the wrist-singular sample")
    _save(fig, out, "wrist_angles.png")

    fig = _figure("wrist_speeds.png")
    axs = fig.subplots(3, 2, sharex=True).ravel()
    for j, ax in enumerate(axs):
        for n, r in runs.items():
            ax.plot(tm, np.degrees(r.qd[:, j]), STYLE[n], lw=1.0, label=n)
        ax.axhline(vm[j], color="r", lw=0.8, ls="--")
        ax.axhline(-vm[j], color="r", lw=0.8, ls="--", label="speed limit")
        ax.set_ylim(-1.1 * vm[j], 1.1 * vm[j])
        _mark(ax, ts)
        ax.set_ylabel(f"{names[j]} speed [deg/s]")
    axs[0].legend(loc="lower left")
    for ax in axs[-2:]:
        ax.set_xlabel("t [s]")
    fig.suptitle("Joint speeds (finite differences of the solutions), within the speed "
                 "limits (red) on every step")
    _save(fig, out, "wrist_speeds.png")

    fig = _figure("wrist_split.png")
    a, b = line.i_s - ZOOM, line.i_s + ZOOM
    ax1, ax2 = fig.subplots(1, 2)
    for n, r in runs.items():
        for j, c in ((3, "C0"), (5, "C1")):
            ax1.plot(tm[a:b] * 1e3, np.degrees(r.qd[a:b, j]), STYLE[n], color=c, marker=".",
                     lw=1.0, label=f"{names[j]} {n}")
        ax2.plot(t[a:b + 1] * 1e3, np.degrees(r.q[a:b + 1, 4]), STYLE[n], marker=".", lw=1.0,
                 label=f"{names[4]} {n}")
    for ax in (ax1, ax2):
        _mark(ax, ts * 1e3)
        ax.set_xlabel("t [ms]")
        ax.legend(loc="best")
    ax1.set_ylabel("speed [deg/s]")
    ax2.set_ylabel("angle [deg]")
    ax1.set_title("q4 and q6 speeds around the singular sample")
    ax2.set_title("q5 changes sign through 0")
    _save(fig, out, "wrist_split.png")

    fig = _figure("wrist_status.png")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for k, (n, r) in enumerate(runs.items()):
        ax1.step(t, (r.status & WS != 0) + 0.04 * k, STYLE[n], where="mid", lw=1.0,
                 label=f"{n}: WRIST_SINGULAR")
        ax1.step(t, (r.status < 0) * 0.5 + 0.04 * k, STYLE[n], where="mid", lw=0.8,
                 label=f"{n}: error")
        ax2.semilogy(t, np.maximum(r.sin5, 1e-18), STYLE[n], lw=1.0, label=f"|sin theta5| ({n} q)")
        ax2.axhline(r.extra["res_rot"], color=f"C{k + 2}", ls=":", lw=0.9,
                    label=f"{n} kernel's orientation resolution {r.extra['res_rot']:g}")
    ax1.set_yticks([0, 0.5, 1], ["clear", "error", "set"])
    ax1.legend(loc="upper right")
    ax2.legend(loc="lower right")
    ax2.set_ylabel("|sin theta5| of the target")
    ax2.set_xlabel("t [s]")
    ax1.set_title("Statuses along the line (every other sample OK)")
    _save(fig, out, "wrist_status.png")

    fig = _figure("wrist_error.png")
    ax1, ax2 = fig.subplots(1, 2, sharex=True)
    for k, (n, r) in enumerate(runs.items()):
        ax1.semilogy(t, np.maximum(r.err_pos, 1e-18), STYLE[n], lw=0.8, color=f"C{k}",
                     label=f"{n} |FK(q) - p|")
        ax1.semilogy(t, r.bound_pos, ":", color=f"C{k}", lw=1.2, label=f"{n} bound")
        ax2.semilogy(t, np.maximum(r.err_rot, 1e-18), STYLE[n], lw=0.8, color=f"C{k}",
                     label=f"{n} orientation error")
        ax2.semilogy(t, r.bound_rot, ":", color=f"C{k}", lw=1.2, label=f"{n} bound")
    ax1.set_ylabel("position error [m]")
    ax2.set_ylabel("orientation error [rad]")
    for ax in (ax1, ax2):
        ax.set_xlabel("t [s]")
        ax.legend(loc="best")
        _mark(ax, ts)
    fig.suptitle("Cartesian error of the chain's FK at the returned q against the line, and "
                 "the kernel's stated bound")
    _save(fig, out, "wrist_error.png")

    fig = _figure("wrist_miss.png")
    ax1, ax2 = fig.subplots(1, 2)
    d = np.array([m.offset for m in misses]) * 1e3
    for j, c in ((3, "C0"), (5, "C1")):
        ax1.loglog(d, [np.degrees(m.peak[j]) for m in misses], "o", color=c,
                   label=f"{names[j]} peak")
        ax1.axhline(vm[j], color=c, ls="--", lw=0.8, label=f"{names[j]} limit {vm[j]:g} deg/s")
    ax1.set_xlabel("miss distance d [mm]")
    ax1.set_ylabel("peak speed [deg/s]")
    ax1.set_title("Peak wrist speed of lines parallel to the singular one")
    ax1.legend(loc="best")
    for dd, q4 in runs["f64"].extra.get("miss_q4", {}).items():
        ax2.plot(t, np.degrees(q4), lw=1.0, label=f"d = {dd * 1e3:g} mm")
    ax2.plot(t, np.degrees(runs["f64"].q[:, 3]), "k", lw=1.0, label="d = 0 (through)")
    _mark(ax2, ts)
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel(f"{names[3]} [deg]")
    ax2.set_title("q4 along the parallel lines (f64)")
    ax2.legend(loc="best")
    _save(fig, out, "wrist_miss.png")


# --------------------------------------------------------------------------
# numbers and text


def _status_counts(st, names) -> dict:
    from .trajectory import status_text

    u, c = np.unique(st, return_counts=True)
    return {status_text(int(a), names): int(b) for a, b in zip(u, c)}


def summarize(line, runs, misses, model, det, info) -> dict:
    vm = np.array([j.max_speed for j in model.joints])
    names = [j.axis_name for j in model.joints]
    S = {"model": model.name, "prefix": model.prefix, "joints": names,
         "speed_limits_deg_s": np.degrees(vm).tolist(), "line": line.to_json(),
         "t_singular_s": float(line.t[line.i_s]), "opw": det.params.as_dict(), **info,
         "variants": {}}
    i = line.i_s
    sg = det.params.signs
    for n, r in runs.items():
        flagged = np.flatnonzero(r.status & WS).tolist()
        peak = np.max(np.abs(r.qd), axis=0)
        ip = np.argmax(np.abs(r.qd), axis=0)
        d4, d6 = r.q[i, 3] - r.q[i - 1, 3], r.q[i, 5] - r.q[i - 1, 5]
        dsum = sg[3] * d4 + sg[5] * d6
        S["variants"][n] = {
            "statuses": _status_counts(r.status, r.extra["names"]),
            "wrist_singular_samples": flagged,
            "sin5_below_resolution": np.flatnonzero(r.sin5 <= r.extra["res_rot"]).tolist(),
            "sin5_neighbours": [float(r.sin5[i - 1]), float(r.sin5[i + 1])],
            "sin5_at_singular": float(r.sin5[i]),
            "resolution_rot": r.extra["res_rot"], "nan": r.nan,
            "peak_deg_s": np.degrees(peak).tolist(), "peak_ratio": (peak / vm).tolist(),
            "peak_t_s": [float(0.5 * (line.t[k] + line.t[k + 1])) for k in ip],
            "over_limit_steps": int(r.over.sum()),
            "over_limit_step_list": sorted({int(k) for k in np.flatnonzero(r.over.any(axis=1))}),
            "wrist_label_changes": np.flatnonzero(np.diff(r.wrist_bit)).tolist(),
            "split": {"dq4_deg": math.degrees(d4), "dq6_deg": math.degrees(d6),
                      "dsum_deg": math.degrees(dsum),
                      "q4_share": float(sg[3] * d4 / dsum) if dsum else None,
                      "q4_share_by_limits": float(vm[3] / (vm[3] + vm[5])),
                      "qd4_deg_s": np.degrees(r.qd[i - 2:i + 2, 3]).tolist(),
                      "qd6_deg_s": np.degrees(r.qd[i - 2:i + 2, 5]).tolist()},
            "err_pos_max_m": float(r.err_pos.max()), "err_rot_max_rad": float(r.err_rot.max()),
            "bound_pos_m": float(r.bound_pos.max()), "bound_rot_rad": float(r.bound_rot.max()),
            "err_over_bound_max": float(max(np.max(r.err_pos / r.bound_pos),
                                            np.max(r.err_rot / r.bound_rot))),
        }
    S["miss"] = [{"offset_m": m.offset, "min_sin5": m.min_sin5,
                  "peak_deg_s": np.degrees(m.peak).tolist(), "peak_ratio": (m.peak / vm).tolist(),
                  "over_steps": m.over_steps.tolist(), "over_s": m.over_ms.tolist(),
                  "wrist_label_changes": m.flips, "statuses": m.statuses,
                  "wrist_singular": any(k & WS for k in m.statuses if k > 0)} for m in misses]
    S["miss_limit_m"] = {names[j]: wl.limit_crossing(misses, vm, j) for j in (3, 5)}
    S["miss_max_step_deg"] = float(np.degrees(max(np.max(m.peak) for m in misses) * line.dt))
    return S


def _deg(x, sig=4):
    return fmt(x, sig)


def markdown(S: dict) -> str:
    L, V = S["line"], S["variants"]
    J = S["joints"]
    f = V["f64"]
    sp = f["split"]
    vlim = S["speed_limits_deg_s"]
    lines = [
        f"# {S['model']}: a straight line through a wrist singularity",
        "",
        f"The six-axis page of `kr6gen report`: the flange moves on a straight line at "
        f"constant orientation through a wrist-singular pose (theta5 = 0: axes A4 and A6 "
        f"aligned), sampled every {fmt(L['dt_s'] * 1e3)} ms at {fmt(L['speed_m_s'])} m/s, and "
        f"every sample is solved with the generated closed-form pose IK "
        f"`{S['prefix']}_ik_pose` (the solution nearest q_prev, inside the limits where one is, "
        f"q_prev the previous "
        f"sample's solution), in f64 and f32, compiled and called through cffi.",
        "",
        f"Command: `{S['command']}` ({fmt(S['run_time_s'], 3)} s on {S['machine']}); kernels "
        f"{S['generated_from']}; model file {S['model_file']} (sha256 {S['model_sha'][:16]}...).",
        "",
        "## The line",
        "",
        f"- Singular posture q* = ({', '.join(fmt(x) for x in L['q_star_deg'])}) deg "
        f"(OPW theta* = azimuth, -10, 125, 0, 0, 0 deg: the upper arm leaning back 10 deg, the "
        f"forearm 35 deg below the horizontal, the wrist straight); the flange there at "
        f"p* = ({', '.join(fmt(x) for x in L['p_star'])}) m.",
        f"- Direction u = ({', '.join(fmt(x) for x in L['u'])}) (sideways, up and along the "
        f"tool: q1, q2 and q3 all turn), {fmt(L['length_m'])} m long, {L['n_points']} samples "
        f"{fmt(L['ds_m'] * 1e3)} mm apart; p* is sample {L['i_singular']} "
        f"(t = {fmt(S['t_singular_s'])} s), the middle one.",
        "- Orientation: R* = FK(q*)'s, constant along the line.",
        "",
        "![joint angles](wrist_angles.png)",
        "",
        "## Statuses: WRIST_SINGULAR where |sin theta5| falls below the resolution",
        "",
    ]
    for n, v in V.items():
        lines.append(
            f"- {n}: {', '.join(f'{k} {c}' for k, c in v['statuses'].items())}; WRIST_SINGULAR "
            f"at samples {v['wrist_singular_samples']}, exactly the samples whose |sin theta5| "
            f"(of the target, from the chain's frames: joint 4's axis at the returned q1..q3, "
            f"joint 6's from the target's orientation) is at most the kernel's orientation "
            f"resolution {fmt(v['resolution_rot'])}: {v['sin5_below_resolution']} "
            f"(there {fmt(v['sin5_at_singular'], 3)}; the neighbours "
            f"{fmt(v['sin5_neighbours'][0], 3)} and {fmt(v['sin5_neighbours'][1], 3)}). "
            f"NaN outputs: {v['nan']}.")
    lines += [
        "",
        "![statuses](wrist_status.png)",
        "",
        "## What happens at the singularity",
        "",
        "Seen from the flange, the forearm axis A4 traces a curve on the unit sphere that "
        "passes through the flange axis A6. Through that point theta5 changes sign while "
        "theta4 and theta6 stay continuous: after the singular sample the solution with the "
        "other wrist label (bit 2 of the label, theta5 < 0 against theta5 > 0) continues the "
        "motion, and the nearest-solution rule of ik_pose (the smallest "
        "max_j |q_j - q_prev_j| / vmax_j) picks it: the wrist label changes between samples "
        f"{', '.join(f'{k} and {k + 1}' for k in f['wrist_label_changes'])} (f64), q5 goes "
        "through 0 and changes sign, and q4 and q6 do not turn over.",
        "",
        f"At the singular sample itself only q4 + q6 (theta4 + theta6) is determined; ik_pose "
        f"keeps the change of that sum since q_prev ({fmt(sp['dsum_deg'], 4)} deg in f64) and "
        f"splits it between q4 and q6 in the ratio of their speed limits, so that both take "
        f"the same time: q4 {fmt(sp['dq4_deg'], 4)} deg, q6 {fmt(sp['dq6_deg'], 4)} deg, a q4 "
        f"share of {fmt(sp['q4_share'], 6)} (vmax4 / (vmax4 + vmax6) = "
        f"{fmt(sp['q4_share_by_limits'], 6)}). The smooth motion through the pole has a "
        f"slightly different split, so the q4 and q6 speeds show a kink at that sample: q4 "
        f"{', '.join(fmt(x) for x in sp['qd4_deg_s'])} deg/s and q6 "
        f"{', '.join(fmt(x) for x in sp['qd6_deg_s'])} deg/s over the four steps around it, "
        f"far inside the limits ({fmt(vlim[3])} and {fmt(vlim[5])} deg/s).",
        "",
    ]
    g = V.get("f32")
    if g:
        lines += [
            f"In f32 the same sample is flagged and split (q4 share "
            f"{fmt(g['split']['q4_share'], 4)}); next to the singularity q4 and q6 each lose "
            f"accuracy like u / |sin theta5| (their sum does not), which shows as speed noise "
            f"of a few deg/s around the singular sample (q4 {', '.join(fmt(x) for x in g['split']['qd4_deg_s'])} "
            f"deg/s), still far inside the limits.",
            "",
        ]
    lines += ["![split](wrist_split.png)", "", "## Joint speeds", "",
              "| joint | limit [deg/s] | " + " | ".join(f"{n} peak [deg/s] | {n} / limit"
                                                    for n in V) + " |",
              "| --- | --- | " + " | ".join("--- | ---" for _ in V) + " |"]
    for j in range(6):
        lines.append(f"| {J[j]} | {fmt(vlim[j])} | " + " | ".join(
            f"{fmt(v['peak_deg_s'][j])} | {fmt(v['peak_ratio'][j], 3)}" for v in V.values()) + " |")
    over = {n: v["over_limit_steps"] for n, v in V.items()}
    lines += [
        "",
        "Speeds are finite differences of consecutive solutions, (q[i+1] - q[i]) / dt. "
        + ("No step of the line exceeds a joint's speed limit times dt, in either variant "
           f"({', '.join(f'{n}: {c} steps' for n, c in over.items())}): a line exactly "
           "through the wrist singularity demands no speed peak of the wrist."
           if not any(over.values()) else
           f"Steps above a joint's speed limit times dt: {over}, at steps "
           f"{ {n: v['over_limit_step_list'] for n, v in V.items()} }."),
        "",
        "![joint speeds](wrist_speeds.png)",
        "",
        "## The speed peak of a line that misses the singularity",
        "",
        "The peak a straight line through a wrist singularity is known for comes from lines "
        "that pass near it: the forearm axis then passes the flange axis at a small angle, "
        "theta4 and theta6 turn by about 180 deg within a few times that distance, and their "
        "speeds grow like 1 / d. Lines parallel to the singular one, offset by d along "
        f"n = u x z* = ({', '.join(fmt(x) for x in L['n'])}), same speed, orientation and "
        "sampling (f64):",
        "",
        f"| d [mm] | min |sin theta5| | {J[3]} peak [deg/s] | / limit | {J[5]} peak [deg/s] | "
        f"/ limit | time above a limit [ms] | wrist label changes | statuses |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for m in S["miss"]:
        lines.append(
            f"| {fmt(m['offset_m'] * 1e3)} | {fmt(m['min_sin5'], 3)} | {fmt(m['peak_deg_s'][3])} "
            f"| {fmt(m['peak_ratio'][3], 3)} | {fmt(m['peak_deg_s'][5])} | "
            f"{fmt(m['peak_ratio'][5], 3)} | {fmt(max(m['over_s']) * 1e3, 3)} | "
            f"{m['wrist_label_changes']} | "
            f"{', '.join(f'{k}: {c}' for k, c in m['statuses'].items())} |")
    ml = S["miss_limit_m"]
    lines += [
        "",
        "The peak exceeds A4's limit for miss distances below "
        + " and A6's below ".join(f"{fmt(v * 1e3, 3)} mm" if v else "(not bracketed)"
                                  for v in ml.values())
        + " (log-log interpolation between the swept distances). The joint path does not "
          "depend on the speed, so (short of the saturation below) the peaks are proportional "
          "to it, and so is the distance "
          "below which they exceed the limits. The sampled speed saturates: ik_pose turns a "
          "joint by no more than the nearest solution needs, at most "
          f"{fmt(S['miss_max_step_deg'], 3)} deg in one step on these lines, and where the "
          "flange passes the singularity well within one sample spacing the peak does not "
          "fall as d goes to 0: the sample nearest the closest approach has q4 somewhere in "
          "its half turn, far from the samples on either side whichever wrist label it takes "
          "(the label changes in the table), "
          + ", ".join(f"{fmt(m['peak_deg_s'][3])} deg/s at {fmt(m['offset_m'] * 1e3)} mm"
                      for m in S["miss"] if m["offset_m"] <= 1e-4 and not m["wrist_singular"])
          + ". Only where that sample's |sin theta5| falls below the kernel's resolution does "
            "it get WRIST_SINGULAR and the split, and the line is followed as the one through "
            "the singularity: "
          + (", ".join(f"{fmt(m['peak_deg_s'][3])} deg/s at {fmt(m['offset_m'] * 1e3, 3)} mm "
                       f"(min |sin theta5| {fmt(m['min_sin5'], 3)})"
                       for m in S["miss"] if m["wrist_singular"]) or "(no such line swept)")
          + ". So a straight line near a wrist singularity, unless it passes through it "
            "within the kernel's resolution, demands wrist speeds far above the limits, and no "
            "status flags it (|sin theta5| does, wrist_status.png): a controller must slow the "
            "line down there or leave it.",
        "",
        "![near misses](wrist_miss.png)",
        "",
        "## Cartesian error",
        "",
    ]
    for n, v in V.items():
        lines.append(
            f"- {n}: the chain's FK at the returned q (from the model's own factors, not the "
            f"closed form's parameters) is within {fmt(v['err_pos_max_m'], 3)} m and "
            f"{fmt(v['err_rot_max_rad'], 3)} rad of the line; the kernel's stated bound "
            f"(kr6gen.ik.opw.fk_bound, per status) is {fmt(v['bound_pos_m'], 3)} m and "
            f"{fmt(v['bound_rot_rad'], 3)} rad; the largest error / bound ratio "
            f"{fmt(v['err_over_bound_max'], 3)}.")
    lines += ["", "![Cartesian error](wrist_error.png)", ""]
    return "\n".join(lines)


# --------------------------------------------------------------------------
# the run


def _command(args, out: Path, model_name: str) -> str:
    from ..paths import shown

    parts = ["kr6gen report", f"--model {args.model or model_name}", f"--out {shown(out)}"]
    if args.generated:
        parts.append(f"--generated {args.generated}")
    for k, d in (("speed", 0.5), ("period", 1.17e-3), ("azimuth", 30.0)):
        if getattr(args, k) != d:
            parts.append(f"--{k} {getattr(args, k)}")
    return " ".join(parts)


def kernels_of(gen: Path, model, det, variants=VARIANTS) -> tuple[dict, dict]:
    """{variant: kr6gen.ik.opw_check.Kernel} of the generated folder's f64 and f32
    <prefix>_ik_pose (compiled through cffi), and {variant: sha256 of its files}."""
    from ..codegen.variants import VARIANTS as ALL
    from ..derive.serial import serial_from_model
    from ..ik.opw_check import Kernel
    from ..verify.build import build

    ch = serial_from_model(model)
    lo = [j.lower for j in model.joints]
    hi = [j.upper for j in model.joints]
    vm = [j.max_speed for j in model.joints]
    ks, info = {}, {}
    for n in variants:
        d = gen / n
        h, c = d / f"{model.prefix}.h", d / f"{model.prefix}.c"
        if not (h.is_file() and c.is_file()):
            continue
        if f"{model.prefix}_ik_pose(" not in h.read_text(encoding="utf-8"):
            continue
        lib, ffi = build(d, prefix=model.prefix, std=ALL[n].std)
        ks[n] = Kernel.of_library(ch, det.params, lo, hi, vm, ALL[n], lib, ffi, model.prefix)
        info[n] = {f.name: hashlib.sha256(f.read_bytes()).hexdigest() for f in (h, c)}
    return ks, info


def compute(kernels: dict, model, det, speed: float, period: float, azimuth: float,
            offsets=wl.MISS, tick=None, length: float = wl.LENGTH):
    """(line, runs, misses): the line of wrist_line.design followed by every
    kernel, and the parallel lines followed by the f64 kernel (the first one
    given where there is no f64)."""
    from ..derive.serial import serial_from_model
    from ..ik import opw

    ch = serial_from_model(model)
    lo = [j.lower for j in model.joints]
    hi = [j.upper for j in model.joints]
    vm = [j.max_speed for j in model.joints]
    fk = opw.ChainFK(ch)
    line = wl.design(det.params, fk, lo, hi, speed, period, azimuth, length)
    runs = {}
    names = {v: k for k, v in opw.STATUS.items()}
    for n, K in kernels.items():
        r = wl.follow(K, line, ch, vm, K.variant, tick=(lambda i, k, n=n: tick(n, i, k))
                      if tick else None)
        r.extra["res_rot"] = K.res.rot
        r.extra["names"] = names
        runs[n] = r
    first = "f64" if "f64" in kernels else next(iter(kernels))
    misses = wl.miss_sweep(kernels[first], line, ch, vm, kernels[first].variant, offsets)
    shown = {}
    for d in MISS_SHOWN:
        if d in offsets:
            shown[d] = wl.follow(kernels[first], line.shifted(d), ch, vm,
                                 kernels[first].variant).q[:, 3]
    runs[first].extra["miss_q4"] = shown
    return line, runs, misses


def run_page(args, model, det, t_start: float, default_out: Path, report) -> int:
    """`kr6gen report` for a six-axis model with the closed-form pose IK; `report`:
    the kr6gen.report module, whose helpers (its progress lines, checks of --out,
    --generated and the dependencies, machine facts) the page shares (handed in:
    kr6gen.report dispatches to this page, so importing it here would be a cycle)."""
    Progress, _check_hash, check_dependencies = (report.Progress, report._check_hash,
                                                 report.check_dependencies)
    check_out_dir, discover, machine_info = (report.check_out_dir, report.discover,
                                             report.machine_info)

    out = Path(args.out)
    if out.resolve() == Path(default_out).resolve():
        out = Path(default_out) / "six_axis"
    check_out_dir(out)
    if args.generated and not Path(args.generated).is_dir():
        raise InputError(args.generated, "--generated", "not a folder")
    check_dependencies()
    prog = Progress(total=6)
    prog.t0 = t_start
    model_file = args.model or model.path
    sha = hashlib.sha256(model.source_text.encode()).hexdigest()
    prog.stage(f"model {model.name} from {model_file}: six axes, closed-form pose IK")
    with tempfile.TemporaryDirectory(prefix="kr6gen-report-") as tmp:
        tmp = Path(tmp)
        gen, generated_from = report.generated_folder(args, model, tmp, prog)
        if args.generated:
            _check_hash(discover(gen, model.prefix), model.prefix, model.digest, model_file)
        prog.stage("compiling and loading f64 and f32 through cffi")
        kernels, sha_files = kernels_of(gen, model, det)
        if not kernels:
            raise InputError(gen, "--generated", f"no f64/ or f32/ variant with "
                                                 f"{model.prefix}_ik_pose")
        prog.stage("following the line and the parallel lines")
        try:
            line, runs, misses = compute(kernels, model, det, args.speed, args.period,
                                         math.radians(args.azimuth),
                                         tick=lambda n, i, k: prog.bar(f"{n} ik_pose", i, k))
        except wl.LineError as e:
            raise InputError(model.path, "--azimuth", str(e)) from None
        prog.stage("figures and text")
        stage = tmp / "out"
        stage.mkdir()
        names = [j.axis_name for j in model.joints]
        vm = [j.max_speed for j in model.joints]
        write_figures(stage, line, runs, misses, vm, names)
        mi = machine_info()
        info = {"command": _command(args, out, Path(model.path).stem),
                "machine": f"{mi['cpu']}, {mi['cores']} cores", "machine_info": mi,
                "generated_from": generated_from, "model_file": str(model_file),
                "model_sha": sha, "sha256": sha_files,
                "run_time_s": time.perf_counter() - t_start}
        S = summarize(line, runs, misses, model, det, info)
        (stage / "report.json").write_text(json.dumps(S, indent=1) + "\n", encoding="utf-8")
        (stage / "REPORT.md").write_text(markdown(S), encoding="utf-8")
        report.publish(stage, out, prog)
    print(f"kr6gen report: {out / 'REPORT.md'} ({time.perf_counter() - t_start:.1f} s)",
          flush=True)
    return 0
