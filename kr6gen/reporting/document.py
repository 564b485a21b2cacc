"""REPORT.md and report.json: every number comes from the run.

summarize() turns the run into a JSON-able dict (report.json); markdown()
prints REPORT.md from that dict only, with fmt(); the only hand-typed
numbers are the paper's (PAPER, TABLE4), quoted in docs/PAPER.md section 6.
A headline number carries the kernel inputs that produced it ("at"), so that
anyone can call the kernel again and get it back.
"""

from __future__ import annotations

import math

import numpy as np

from .figures import FIGURES, pixel_size
from .trajectory import BEHIND, CROSS_HEIGHT, DAMPED, END_ELEVATION_DEG, status_text

# Archila & Dutra 2008 as quoted in docs/PAPER.md section 6
PAPER = {"max_torque_Nm": 1250.0, "joint2_speed_rpm": 12.7, "dsp_ms": 0.55,
         "max_error_mm": 0.08}
TABLE4 = {"max_torque_Nm": 3400.0, "mass": "206 kg + 16 kg", "max_speed_deg_s": 600.0,
          "repeatability_mm": 0.1}
PERIOD_MS = 1.17  # Table 5: 512 pulses/rev at 600 deg/s
RPM = 60.0 / (2.0 * math.pi)  # rad/s -> rpm
BRANCH = {0: "elbow up", 1: "elbow down", 2: "elbow up, over the shoulder",
          3: "elbow down, over the shoulder"}


def fmt(x: float, sig: int = 4) -> str:
    """sig significant digits; plain notation from 1e-3 to 1e6, else scientific."""
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    if x == 0:
        return "0"
    e = math.floor(math.log10(abs(x)))
    if -3 <= e < 6:
        return f"{x:.{max(0, sig - 1 - e)}f}"
    return f"{x:.{sig - 1}e}"


def _f(a) -> list:
    return [float(v) for v in np.asarray(a, float).ravel()]


def _runs_of(mask: np.ndarray) -> list[tuple[int, int]]:
    idx = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return [(int(a), int(b) - 1) for a, b in zip(idx[::2], idx[1::2])]


def _counts(st: np.ndarray, names: dict) -> dict[str, int]:
    vals, n = np.unique(st, return_counts=True)
    return {status_text(int(v), names): int(c) for v, c in zip(vals, n)}


def _argmax_abs(a: np.ndarray, mask: np.ndarray | None = None):
    """(value, sample, joint) of max |a| over the samples in mask."""
    b = np.abs(a)
    if mask is not None:
        b = np.where(mask[:, None] if b.ndim == 2 else mask, b, -1.0)
    i = int(np.argmax(b.max(axis=1) if b.ndim == 2 else b))
    j = int(np.argmax(b[i])) if b.ndim == 2 else 0
    return float(b[i, j] if b.ndim == 2 else b[i]), i, j


def _maxima(run, line, mask) -> dict:
    tau, i_t, j_t = _argmax_abs(run.tau, mask)
    qd2, i_v, _ = _argmax_abs(run.qd[:, 1], mask)
    qd_all, i_va, j_va = _argmax_abs(run.qd, mask)
    qdd, i_a, j_a = _argmax_abs(run.qdd, mask)
    def at(i):
        return {"i": i, "s_m": float(line.s[i]), "q": _f(run.q[i]), "qd": _f(run.qd[i]),
                "qdd": _f(run.qdd[i]), "p": _f(line.p[i])}

    return {
        "samples": int(mask.sum()),
        "torque_Nm": {"value": tau, "joint": j_t + 1, "tau": _f(run.tau[i_t]), **at(i_t)},
        "joint2_speed_rpm": {"value": qd2 * RPM, "rad_s": qd2, **at(i_v)},
        "speed_deg_s": {"value": math.degrees(qd_all), "joint": j_va + 1, **at(i_va)},
        "accel_deg_s2": {"value": math.degrees(qdd), "joint": j_a + 1, **at(i_a)},
        "per_joint": {
            "torque_Nm": [float(np.abs(run.tau[mask, j]).max()) for j in range(3)],
            "speed_deg_s": [math.degrees(np.abs(run.qd[mask, j]).max()) for j in range(3)],
            "accel_deg_s2": [math.degrees(np.abs(run.qdd[mask, j]).max()) for j in range(3)],
        },
    }


def _max_on(err: np.ndarray, mask: np.ndarray) -> float:
    """max of err over the samples in mask (0 for an empty mask)."""
    return float(err[mask].max()) if mask.any() else 0.0


def summarize(ctx) -> dict:
    line, model, geo = ctx.line, ctx.model, ctx.geo
    runs = ctx.runs
    prim = runs[ctx.primary]
    vmax = np.array([j.max_speed for j in model.joints])
    amax = np.array([j.max_accel for j in model.joints])
    out = {
        "model": {"name": model.name, "file": ctx.model_file, "sha256": ctx.model_sha,
                  "prefix": model.prefix, "lengths_m": dict(model.lengths),
                  "reach_m": geo.reach, "payload_kg": ctx.payload_kg,
                  "link_masses_kg": [float(lk.mass) for lk in model.links],
                  "inertia_sources": [[lk.name, lk.source] for lk in model.links]
                  + ([[model.payload.name, model.payload.source]] if model.payload else []),
                  "max_speed_deg_s": _f(np.degrees(vmax)),
                  "max_accel_deg_s2": _f(np.degrees(amax)),
                  "lower_deg": _f(np.degrees(model.lower)),
                  "upper_deg": _f(np.degrees(model.upper)),
                  "newton_max_iter": model.newton.max_iterations,
                  "sigma_damping": model.newton.sigma_damping},
        "command": ctx.command,
        "fk": {n: float(err.max()) for n, (_, err) in ctx.fk.items()},
        "kernels": ctx.generated_from,
        "machine": ctx.machine_info,
        "paper": PAPER, "table4": TABLE4, "period_ms": PERIOD_MS, "kr6_arm": ctx.kr6_arm,
        "line": {**line.to_json(), "s_axis_m": float(line.s[line.i_axis]),
                 "design": {"cross_height_R": CROSS_HEIGHT,
                            "end_elevation_deg": END_ELEVATION_DEG, "behind_R": BEHIND}},
        "variants": ctx.variants_info,
        "primary": ctx.primary,
        "figures": {name: list(pixel_size(name)) for name in FIGURES},
        "results": {},
        "timing": {},
    }
    over, fol = ctx.over_speed, ctx.followable
    (a, b), = _runs_of(fol) or [(0, -1)]
    out["followable"] = {
        "samples": int(fol.sum()), "of": line.n, "i": [a, b],
        "s_m": [float(line.s[a]), float(line.s[b])] if b >= a else [],
        "to_B_m": float(line.length - line.s[b]) if b >= a else None,
        "over_speed_samples": int(over.sum()),
        "over_speed_runs": [
            {"i": [c, d], "s_m": [float(line.s[c]), float(line.s[d])],
             "to_B_m": [float(line.length - line.s[c]), float(line.length - line.s[d])],
             "joints": [j + 1 for j in range(3) if (np.abs(prim.qd[c:d + 1, j])
                                                    > vmax[j]).any()]}
            for c, d in _runs_of(over)],
    }
    for name, run in runs.items():
        names = run.status_names
        r = {"own": run.own, "statuses": {}, "flags": {}}
        if run.own["ik"]:
            r["statuses"]["ik"] = _counts(run.st_ik, names)
            r["flags"]["ik"] = [[int(i), float(line.s[i]), status_text(int(run.st_ik[i]), names)]
                                for i in np.flatnonzero(run.st_ik)][:20]
            steps = np.abs(np.diff(run.q, axis=0))
            r["max_step_deg"] = _f(np.degrees(steps.max(axis=0)))
            r["max_step_at"] = [int(i) for i in steps.argmax(axis=0)]
            r["q1_range_deg"] = _f(np.degrees([run.q[:, 0].min(), run.q[:, 0].max()]))
            r["branch_switch"] = [[int(i), float(line.s[i]), int(run.branch[i - 1]),
                                   int(run.branch[i])]
                                  for i in np.flatnonzero(np.diff(run.branch)) + 1]
            margin = np.minimum(run.q - model.lower, model.upper - run.q).min(axis=0)
            r["limit_margin_deg"] = _f(np.degrees(margin))
            e_i = int(np.argmax(run.err_ik))
            r["err_ik"] = {"max_mm": float(run.err_ik[e_i] * 1e3), "i": e_i,
                           "followable_max_mm": _max_on(run.err_ik, fol) * 1e3,
                           "median_mm": float(np.median(run.err_ik) * 1e3),
                           "p": _f(line.p[e_i]), "q_prev": _f(run.q_prev[e_i]),
                           "branch": int(run.branch[e_i]), "q": _f(run.q[e_i])}
        if run.err_fk is not None:
            e_f = int(np.argmax(run.err_fk))
            r["err_fk"] = {"max_mm": float(run.err_fk[e_f] * 1e3), "i": e_f,
                           "followable_max_mm": _max_on(run.err_fk, fol) * 1e3,
                           "q": _f(run.q[e_f]), "p": _f(line.p[e_f])}
        if run.err_nt is not None:
            e_n = int(np.argmax(run.err_nt))
            r["statuses"]["ik_newton"] = _counts(run.st_nt, names)
            ok = run.st_nt >= 0
            r["err_nt"] = {"max_mm": float(run.err_nt[e_n] * 1e3), "i": e_n,
                           "s_m": float(line.s[e_n]), "i_end": int(line.i_end),
                           "status": status_text(int(run.st_nt[e_n]), names),
                           "followable_max_mm": _max_on(run.err_nt, fol) * 1e3,
                           "converged_max_mm": _max_on(run.err_nt, ok) * 1e3,
                           "not_converged": [[int(i), float(line.s[i]),
                                              status_text(int(run.st_nt[i]), names),
                                              float(run.err_nt[i] * 1e3)]
                                             for i in np.flatnonzero(~ok)],
                           "median_mm": float(np.median(run.err_nt) * 1e3),
                           "tol_mm": run.tol_nt * 1e3, "tol_m": run.tol_nt,
                           "p": _f(line.p[e_n]), "q_init": _f(run.q_init[e_n]),
                           "q": _f(run.q_nt[e_n])}
            it_i = int(np.argmax(run.it_nt))
            r["newton_iterations"] = {"median": float(np.median(run.it_nt)),
                                      "max": int(run.it_nt[it_i]), "i": it_i,
                                      "s_m": float(line.s[it_i])}
        if run.own["joint_velocity"]:
            r["statuses"]["joint_velocity"] = _counts(run.st_jv, names)
            damped = (run.st_jv & DAMPED) != 0
            dev = np.linalg.norm(run.qd - run.qd_exact, axis=1) / np.maximum(
                np.linalg.norm(run.qd_exact, axis=1), 1e-300)
            r["damped"] = {
                "runs": [[a, b, float(line.s[a]), float(line.s[b]),
                          float(np.nanmax(dev[a:b + 1])), float(run.jv_res[a:b + 1].max())]
                         for a, b in _runs_of(damped)],
                "max_residual": float(run.jv_res[damped].max()) if damped.any() else 0.0,
                "max_deviation": float(np.nanmax(dev[damped])) if damped.any() else 0.0,
                "max_residual_ok": float(run.jv_res[~damped].max()) if (~damped).any()
                else 0.0,
            }
        if run.st_id is not None and run.st_id.any():
            r["statuses"]["inverse_dynamics"] = _counts(run.st_id, names)
            r["flags"]["inverse_dynamics"] = [[a, b, float(line.s[a]), float(line.s[b])]
                                              for a, b in _runs_of(run.st_id != 0)]
        if run.own["inverse_dynamics"] and not run.own["ik"] and not run.own["joint_velocity"]:
            same = run.st_id == 0 if run.st_id is not None else np.ones(line.n, bool)
            diff = np.abs(run.tau - prim.tau)[same]
            r["tau_vs_primary"] = {"samples": int(same.sum()),
                                   "max_abs_Nm": _f(diff.max(axis=0)) if same.any() else None,
                                   "bound_Nm": ctx.variants_info[name].get("tau_bound")}
        r["whole"] = _maxima(run, line, np.ones(line.n, bool))
        r["followable"] = _maxima(run, line, ctx.followable)
        out["results"][name] = r
    for name, tm in ctx.timing.items():
        out["timing"][name] = {k: {"median_s": tm["median_s"][k],
                                   "max_point_s": float(np.max(tm["per_point_s"][k])),
                                   "p95_point_s": float(np.percentile(tm["per_point_s"][k], 95))}
                               for k in tm["median_s"]}
        out["timing"][name]["_method"] = tm["method"]
    out["singular_table"] = _singular_rows(ctx)
    return out


def _singular_rows(ctx) -> list[dict]:
    """What the kernels return around the two singular points (primary variant)."""
    line, run = ctx.line, ctx.runs[ctx.primary]
    damped = (run.st_jv & 8) != 0
    picks = {0: "A (start)", line.i_axis - 1: "C - 1 step", line.i_axis: "C (base axis)",
             line.i_axis + 1: "C + 1 step"}
    runs = _runs_of(damped)
    for a, b in runs:
        if a <= line.i_axis <= b and b + 1 < line.n:
            if a > 0:
                picks.setdefault(a - 1, "last OK before C")
            picks.setdefault(a, "first DAMPED before C")
            picks.setdefault(b, "last DAMPED after C")
            picks.setdefault(b + 1, "first OK after C")
    for k in (3, 2, 1):
        picks.setdefault(line.i_end - k, f"B - {k} steps" if k > 1 else "B - 1 step")
    picks[line.i_end] = "B (stretched)"
    rows = []
    for i in sorted(picks):
        if 0 <= i < line.n:
            rows.append({"label": picks[i], "i": int(i), "s_m": float(line.s[i]),
                         "to_B_mm": float((line.length - line.s[i]) * 1e3),
                         "ik": status_text(int(run.st_ik[i]), run.status_names),
                         "jv": status_text(int(run.st_jv[i]), run.status_names),
                         "qd_deg_s": _f(np.degrees(run.qd[i])),
                         "qd_exact_deg_s": _f(np.degrees(run.qd_exact[i])),
                         "residual": float(run.jv_res[i]),
                         "sv": _f(run.sv[i]), "sv_bound": float(run.sv_bound[i])})
    return rows


# --------------------------------------------------------------------------
# REPORT.md


def _cell(value: float, limit: float, unit: str) -> str:
    return f"{fmt(value)} {unit}" + (" **EXCEEDED**" if value > limit else "")


def _vec(v, sig=4) -> str:
    return "(" + ", ".join(fmt(x, sig) for x in v) + ")"


def _newton_note(E: dict) -> str:
    """The headline table's note when Newton's largest error is that of a failed solve."""
    if E["i"] not in [i for i, *_ in E["not_converged"]]:
        return ""
    return (f" ({E['status']} at sample {E['i']}, s = {fmt(E['s_m'])} m: the best iterate of "
            f"a solve that did not converge; where it converged, max "
            f"{fmt(E['converged_max_mm'])})")


def _newton_why(n: str, E: dict, max_iter: int) -> str:
    """Fig. 19's sentence on where Newton's maximum comes from."""
    bad = E["not_converged"]
    if not bad:
        over = E["max_mm"] / E["tol_mm"] if E["tol_mm"] else 0.0
        return f" ({fmt(over, 3)} times tol, see below)" if over > 1 else ""
    at = [i for i, *_ in bad]
    if E["i"] in at:
        one = len(bad) == 1
        return ("; that maximum is " + ("the one solve" if one else
                                        f"one of the {len(bad)} solves")
                + f" that did not converge, {E['status']}: its best iterate after {max_iter} "
                f"iterations, at s = {fmt(E['s_m'])} m"
                + (" (B, the stretched arm)" if E["i"] == E.get("i_end") else "")
                + ("" if one else " (samples " + ", ".join(map(str, at[:8]))
                   + (", ..." if len(at) > 8 else "") + ")")
                + f"; over the samples where it converged the maximum is "
                f"{fmt(E['converged_max_mm'])} mm")
    return (f"; {len(bad)} solves did not converge (samples " + ", ".join(map(str, at[:8]))
            + (", ..." if len(at) > 8 else "") + "), none of them the maximum")


def markdown(S: dict) -> str:
    m, L, fol = S["model"], S["line"], S["followable"]
    prim = S["primary"]
    pre = m["prefix"]
    # the paper's results and Table 4 (the KR 6 datasheet) describe the KR 6's arm
    kr6 = S.get("kr6_arm", True)
    P = S["results"][prim]
    W, F = P["whole"], P["followable"]
    present = [n for n, v in S["variants"].items() if v["present"]]
    lines: list[str] = []
    w = lines.append

    w(f"# {m['name']}: the paper's validation with the generated C kernels")
    w("")
    w("Archila & Dutra (2008) validate their kinematic and dynamic models on an oblique "
      "line through two singularities (their Figs. 11-16) and time their inverse "
      "kinematics on a DSP (Figs. 17-19). This report redoes that validation with the C "
      "kernels kr6gen generates, compiled and called through cffi. Every number below "
      "comes from the run that wrote this file, except the paper's own figures "
      "(quoted in docs/PAPER.md section 6).")
    w("")
    w(f"- Model: `{m['file']}` (sha256 `{m['sha256'][:16]}...`), prefix `{m['prefix']}`, "
      "lengths " + ", ".join(f"{k} = {fmt(v)} m" for k, v in sorted(m["lengths_m"].items()))
      + f", reach R = L3 + L4 = {fmt(m['reach_m'])} m, link masses "
      + ", ".join(fmt(x) for x in m["link_masses_kg"]) + f" kg, payload {fmt(m['payload_kg'])} kg.")
    w(f"- Kernels: {S['kernels']}.")
    vtxt = []
    for n, v in S["variants"].items():
        if v["present"]:
            extra = ""
            if v.get("not_callable"):
                extra = "; not callable: " + "; ".join(v["not_callable"].values())
            vtxt.append(f"`{n}` ({v['title']}{extra})")
        else:
            vtxt.append(f"`{n}` skipped: {v['reason']}")
    w("- Variants: " + "; ".join(vtxt) + ".")
    mc = S["machine"]
    w(f"- Machine: {mc['cpu']}, {mc['cores']} cores, {mc['compiler']}, kernels at "
      f"`{mc['opt']}`.")
    w("")

    # ---- side by side
    w("## The paper's figures and ours")
    w("")
    w(f"Ours: the `{prim}` kernels along the line described below. *Followable part*: the "
      f"longest stretch of the line on which every joint speed is within the model's limits, "
      f"samples {fol['i'][0]}-{fol['i'][1]} of {fol['of']} (s = {fmt(fol['s_m'][0])} to "
      f"{fmt(fol['s_m'][1])} m, stopping {fmt(fol['to_B_m'] * 1e3)} mm before B); the arm "
      "can follow the line at this speed there. *Whole line*: every sample, up to and "
      "including the stretched arm at B.")
    w("")
    if not kr6:
        w("The paper's numbers are those of the KR 6; this model's lengths differ from the "
          "built-in KR 6's, so its column is a reference point only, not a target.")
        w("")
    w("| Quantity | Paper | Ours, followable part | Ours, whole line |")
    w("|---|---|---|---|")
    w(f"| Max joint torque [N m] | {fmt(PAPER['max_torque_Nm'])} | "
      f"{fmt(F['torque_Nm']['value'])} (joint {F['torque_Nm']['joint']}, "
      f"s = {fmt(F['torque_Nm']['s_m'])} m) | {fmt(W['torque_Nm']['value'])} (joint "
      f"{W['torque_Nm']['joint']}, s = {fmt(W['torque_Nm']['s_m'])} m) |")
    w(f"| Max joint-2 (A2) speed [rpm] | {fmt(PAPER['joint2_speed_rpm'])} | "
      f"{fmt(F['joint2_speed_rpm']['value'])} (s = {fmt(F['joint2_speed_rpm']['s_m'])} m) | "
      f"{fmt(W['joint2_speed_rpm']['value'])} (s = {fmt(W['joint2_speed_rpm']['s_m'])} m) |")
    for n in present:
        T = S["timing"].get(n, {})
        for k, label in (("ik", "closed form"), ("ik_newton", "Newton, eq. (7)")):
            if k in T:
                w(f"| Time per IK point [ms], `{n}` {label} | {fmt(PAPER['dsp_ms'])} (DSP, "
                  f"Newton) | {fmt(T[k]['median_s'] * 1e3)} (median; slowest point "
                  f"{fmt(T[k]['max_point_s'] * 1e3)}) | same line |")
    for n in present:
        R = S["results"][n]
        if R["own"].get("ik"):
            w(f"| Max position error [mm], `{n}` closed form | {fmt(PAPER['max_error_mm'])} "
              f"(DSP) | {fmt(R['err_ik']['followable_max_mm'])} | "
              f"{fmt(R['err_ik']['max_mm'])} |")
        elif "err_fk" in R:
            w(f"| Max position error [mm], `{n}` its fk_position kernel at the `{prim}` solution "
              f"(no IK in this variant) | {fmt(PAPER['max_error_mm'])} (DSP) | "
              f"{fmt(R['err_fk']['followable_max_mm'])} | {fmt(R['err_fk']['max_mm'])} |")
        if "err_nt" in R:
            E = R["err_nt"]
            w(f"| Max position error [mm], `{n}` Newton (tol {fmt(E['tol_mm'])} mm) "
              f"| {fmt(PAPER['max_error_mm'])} (DSP) | {fmt(E['followable_max_mm'])} | "
              f"{fmt(E['max_mm'])}{_newton_note(E)} |")
    w("")
    w("Why they differ. The paper gives neither its line nor its speed, so ours is a "
      "choice (below). Its dynamics cannot be reproduced as printed: Table 3's "
      "pseudo-inertia of link 2 is not physical (negative eigenvalues, negative kinetic "
      "energy), the KR 6 section's h_ikm drops the sum over j (up to 267% error), and "
      "eq. (16)'s indices are wrong (docs/PAPER.md sections 4-5). Our inertial data are the "
      "model file's: " + "; ".join(f"{a}: {b}" for a, b in m["inertia_sources"])
      + ". Its timing is a Newton "
      "iteration on a 2008 SHARC DSP; ours are compiled closed-form and Newton kernels "
      "on the machine above. Its 0.08 mm error is its Newton stopping rule (docs/PAPER.md "
      "section 3); our errors are the kernels' arithmetic alone. And no constant-speed "
      "line can reach the stretched arm with bounded joint speeds (see Fig. 14), so the "
      "paper's finite maxima can only come from a line or a sampling that stops short of "
      "it: compare them with the followable part.")
    w("")

    # ---- limits
    if kr6:
        w("## Limits: the manufacturer's (Table 4) and the model's")
        w("")
        w(f"Variant `{prim}`. Table 4's 600 deg/s is a wrist-axis speed (docs/PAPER.md section 6); "
          "the model's limits for A1-A3 are the binding ones.")
    else:
        w("## Limits: the model's")
        w("")
        w(f"Variant `{prim}`. Table 4 (the KR 6's datasheet: "
          f"{fmt(TABLE4['max_torque_Nm'])} N m, {fmt(TABLE4['max_speed_deg_s'])} deg/s, "
          f"repeatability {fmt(TABLE4['repeatability_mm'])} mm) is not compared: this "
          "model's lengths differ from the built-in KR 6's. The model file states no torque "
          "limit.")
    w("")
    w("| Limit | Value | Ours, followable part | Ours, whole line |")
    w("|---|---|---|---|")

    def row(label, lim, unit, fv, wv, fnote="", wnote=""):
        w(f"| {label} | {fmt(lim)} {unit} | {_cell(fv, lim, unit)}{fnote} | "
          f"{_cell(wv, lim, unit)}{wnote} |")

    if kr6:
        row("Max torque (Table 4)", TABLE4["max_torque_Nm"], "N m", F["torque_Nm"]["value"],
            W["torque_Nm"]["value"], f" (joint {F['torque_Nm']['joint']})",
            f" (joint {W['torque_Nm']['joint']})")
        row("Max speed (Table 4)", TABLE4["max_speed_deg_s"], "deg/s",
            F["speed_deg_s"]["value"], W["speed_deg_s"]["value"],
            f" (joint {F['speed_deg_s']['joint']})", f" (joint {W['speed_deg_s']['joint']})")
    for j in range(3):
        row(f"q{j + 1} speed (model)", m["max_speed_deg_s"][j], "deg/s",
            F["per_joint"]["speed_deg_s"][j], W["per_joint"]["speed_deg_s"][j])
    for j in range(3):
        row(f"q{j + 1} acceleration (model, an estimate)", m["max_accel_deg_s2"][j], "deg/s^2",
            F["per_joint"]["accel_deg_s2"][j], W["per_joint"]["accel_deg_s2"][j])
    for n in present if kr6 else []:
        R = S["results"][n]
        errs = [("closed form", R["err_ik"])] if R["own"].get("ik") else []
        if "err_nt" in R:
            errs.append(("Newton", R["err_nt"]))
        if not errs and "err_fk" in R:
            errs.append(("FK", R["err_fk"]))
        if not errs:
            continue

        def cells(key):
            return ", ".join(f"{lab} {_cell(e[key], TABLE4['repeatability_mm'], 'mm')}"
                             for lab, e in errs)

        w(f"| Repeatability (Table 4) vs `{n}` position error | "
          f"{fmt(TABLE4['repeatability_mm'])} mm | {cells('followable_max_mm')} | "
          f"{cells('max_mm')} |")
    mg = P["limit_margin_deg"]
    lim_flags = P["statuses"]["ik"].get("LIMITS", 0)
    verdict = " **EXCEEDED**" if min(mg) < 0 or lim_flags else ""
    w(f"| Joint ranges (model) | {_vec(m['lower_deg'])} to {_vec(m['upper_deg'])} deg | "
      f"smallest margin {_vec(mg)} deg{verdict} | {lim_flags} LIMITS flags{verdict} |")
    w("")
    ors = fol["over_speed_runs"]
    if ors:
        w(f"{fol['over_speed_samples']} samples exceed a joint's speed limit: " + "; ".join(
            f"samples {r['i'][0]}-{r['i'][1]} (s = {fmt(r['s_m'][0])} to {fmt(r['s_m'][1])} m, "
            f"{fmt(r['to_B_m'][0] * 1e3)} to {fmt(r['to_B_m'][1] * 1e3)} mm before B; joints "
            + ", ".join(f"q{j}" for j in r["joints"]) + ")" for r in ors)
          + ". Approaching the stretched arm at constant speed the elbow rate grows like "
          "1/sqrt(distance to the rim), and the accelerations and torques computed from it "
          "grow faster still; the damped velocity at the last samples is bounded but no "
          "longer moves the wrist along the line.")
    else:
        w("No joint speed exceeds the model's limits along the line.")
    w("")

    # ---- trajectory
    w("## The trajectory")
    w("")
    d = L["design"]
    w(f"A straight line at constant speed v = {fmt(L['speed_m_s'])} m/s in the vertical plane "
      f"at azimuth {fmt(L['azimuth_deg'])} deg through the base axis, from A behind the base "
      f"axis, through C on the base axis, to B on the rim of the reachable disc:")
    w("")
    w(f"- A = {_vec(L['A'])} m: {fmt(d['behind_R'])} R behind the base axis, over the shoulder;")
    w(f"- C = {_vec(L['C'])} m, at s = {fmt(L['s_axis_m'])} m: wrist centre on the base axis "
      f"(r = 0, det J = 0, singularity 1), {fmt(d['cross_height_R'])} R above the A2 axis;")
    w(f"- B = {_vec(L['B'])} m, at s = {fmt(L['length_m'])} m: arm stretched "
      f"(sin t2 = 0, singularity 2), {fmt(d['end_elevation_deg'])} deg above the horizontal "
      "through A2.")
    w("")
    w(f"Direction u = {_vec(L['u'])}; {L['n']} samples {fmt(L['ds_m'] * 1e3)} mm apart, "
      f"dt = {fmt(L['dt_s'] * 1e3, 6)} ms (the paper's period {fmt(L['period_s'] * 1e3)} ms, "
      "rounded so that C and B are samples). Any line through the base axis lies in a "
      "vertical plane through it, so the arm follows it with q1 constant; in that plane the "
      "reachable set is a disc (convex), so a straight line can meet the stretched-arm rim "
      "only at an end. That is why B ends the line.")
    w("")
    w("How each quantity is computed, for every variant:")
    w("")
    w(f"- joint positions: `{pre}_ik` (closed form) with q_prev = the previous solution; "
      "branch: elbow up, plus the over-the-shoulder bit while the target is behind the base "
      "axis in the current arm plane (x cos q1_prev + y sin q1_prev < 0), so q1 does not "
      "turn by 180 deg at C;")
    w(f"- Newton's method (`{pre}_ik_newton`, the paper's DSP algorithm, eq. 7) on the same "
      "targets, warm-started from its previous solution, at most "
      f"{S['model']['newton_max_iter']} iterations;")
    w(f"- joint velocities: `{pre}_joint_velocity` (J^-1 v, damped least squares near a "
      "singular J) with the constant line velocity v;")
    w("- joint accelerations: numerical differentiation of those velocities, second-order "
      "central differences dq'(i) = (qd(i+1) - qd(i-1)) / (2 dt), second-order one-sided at "
      "the two ends (numpy.gradient, edge_order=2);")
    w(f"- torques: `{pre}_inverse_dynamics`, with the model's {fmt(m['payload_kg'])} kg payload;")
    w("- position error: |FK(q) - target|, FK in double (eq. 10) on the variant's q, "
      "against the exact (double) target.")
    w("")

    # ---- figures
    w("## Figures")
    w("")
    fk = S["fk"]

    def fig(name, title, text):
        w(f"### {title}")
        w("")
        w(f"![{title}]({name})")
        w("")
        w(text)
        w("")

    fig("fig11_fk.png", "Fig. 11: forward kinematics",
        "Input: every joint ramps from its lower to its upper limit (361 samples); output: "
        f"the wrist centre from `{pre}_fk_position`. Below, its distance from eq. (10) "
        "evaluated independently in double: " + ", ".join(
            f"`{n}` at most {fmt(v * 1e3)} mm" for n, v in fk.items()) + ".")
    br = P["branch_switch"]
    fig("fig12_ik.png", "Fig. 12: inverse kinematics along the line",
        f"The target line, the FK of the `{prim}` IK solution and the arm at A, C, halfway "
        "and B; right, the arm plane with the reach circle. The branch switches "
        + ("; ".join(f"from {a} ({BRANCH[a]}) to {b} ({BRANCH[b]}) at sample {i} "
                     f"(s = {fmt(s_)} m)" for i, s_, a, b in br) if br else "never")
        + f". The largest joint step between samples is {_vec(P['max_step_deg'])} deg: "
        "no discontinuity; q1 stays in " + _vec(P["q1_range_deg"], 8) + " deg.")
    fig("fig13_positions.png", "Fig. 13: joint positions",
        f"Joint angles in eq. (2)'s convention (KUKA's A-axes: q = sign A + offset, in the "
        f"model file); the smallest margin to the joint limits along the line is "
        f"{_vec(mg)} deg.")
    zoom = (f"Lower panel: the followable part alone (samples {fol['i'][0]}-{fol['i'][1]}, "
            f"t = {fmt(fol['s_m'][0] / L['speed_m_s'])} to {fmt(fol['s_m'][1] / L['speed_m_s'])} "
            "s) on a linear scale, clipped to it: the spike at the stretched arm, which sets "
            "the upper panel's scale (whole line, linear near 0 and logarithmic beyond), is "
            "left out so that the rest of the curves can be read. ")
    fo_txt = " ".join(
        f"Over a joint's limit (red): samples {r['i'][0]}-{r['i'][1]}, the last "
        f"{fmt(r['to_B_m'][0] * 1e3)} mm before B." for r in fol["over_speed_runs"])
    dm = P["damped"]
    fig("fig14_velocities.png", "Fig. 14: joint velocities",
        f"From `{pre}_joint_velocity`. Max joint-2 speed on the followable part "
        f"{fmt(F['joint2_speed_rpm']['value'])} rpm (paper: {fmt(PAPER['joint2_speed_rpm'])} "
        f"rpm), on the whole line {fmt(W['joint2_speed_rpm']['value'])} rpm. {fo_txt} "
        "Grey: the kernel returned DAMPED on samples "
        + "; ".join(f"{a}-{b} (s = {fmt(sa, 5)} to {fmt(sb, 5)} m: its qd differs from the exact "
                    f"pinv(J) v by at most {fmt(100 * dv, 3)}%, |J qd - v| / |v| <= "
                    f"{fmt(rs, 3)})" for a, b, sa, sb, dv, rs in dm["runs"])
        + f"; elsewhere |J qd - v| / |v| <= {fmt(dm['max_residual_ok'], 3)}. See the table "
        "of singular points below. " + zoom)
    fig("fig15_accelerations.png", "Fig. 15: joint accelerations",
        f"Central differences of Fig. 14. Max |qdd| on the followable part "
        f"{fmt(F['accel_deg_s2']['value'])} deg/s^2 (joint {F['accel_deg_s2']['joint']}), on "
        f"the whole line {fmt(W['accel_deg_s2']['value'])} deg/s^2. The edges of the DAMPED "
        "stretch show as small kinks (the damping fades to zero at sigma_d, its slope does "
        "not), the approach to B and the damped last samples as spikes. " + zoom)
    fig("fig16_torques.png", "Fig. 16: joint torques",
        f"`{pre}_inverse_dynamics` on (q, qd, qdd) with the {fmt(m['payload_kg'])} kg "
        "payload. "
        f"Max |tau| on the followable part {fmt(F['torque_Nm']['value'])} N m (joint "
        f"{F['torque_Nm']['joint']}), whole line {fmt(W['torque_Nm']['value'])} N m (joint "
        f"{W['torque_Nm']['joint']})"
        + (f"; paper {fmt(PAPER['max_torque_Nm'])} N m, Table 4 "
           f"{fmt(TABLE4['max_torque_Nm'])} N m." if kr6 else ".") + "".join(
            f" `{n}` on the `{prim}` inputs: at most {_vec(R['tau_vs_primary']['max_abs_Nm'])} "
            f"N m from `{prim}` on its {R['tau_vs_primary']['samples']} unclamped samples"
            + (f" (header bound {_vec(R['tau_vs_primary']['bound_Nm'])} N m)"
               if R['tau_vs_primary']['bound_Nm'] else "") + "."
            for n, R in S["results"].items()
            if R.get("tau_vs_primary") and R["tau_vs_primary"]["max_abs_Nm"]) + " " + zoom)
    tm_txt = []
    for n in present:
        T = S["timing"].get(n, {})
        if T:
            tm_txt.append(f"`{n}`: " + ", ".join(
                f"{k} {fmt(v['median_s'] * 1e9)} ns" for k, v in T.items()
                if not k.startswith("_")))
    method = next((S["timing"][n]["_method"] for n in S["timing"]), "")
    fig("fig17_timing.png", "Fig. 17: time per point",
        f"Median over the points of the line of each point's time ({method}). "
        + "; ".join(tm_txt) + f". `step` = ik + joint_velocity + inverse_dynamics, the work "
        f"of one controller period. Paper: {fmt(PAPER['dsp_ms'])} ms per IK point on the DSP "
        f"against a period of {fmt(PERIOD_MS)} ms.")
    fig("fig18_timing_along.png", "Fig. 18: IK time along the line",
        "Each point's time (median of the repeats) for the closed form and Newton's "
        "method. Newton's time follows its iteration count (statuses figure).")
    err_txt = []
    for n in present:
        R = S["results"][n]
        t = []
        if R["own"].get("ik"):
            t.append(f"closed form max {fmt(R['err_ik']['max_mm'])} mm")
        if "err_nt" in R:
            E = R["err_nt"]
            t.append(f"Newton max {fmt(E['max_mm'])} mm at sample {E['i']} ({E['status']}), "
                     f"its tol {fmt(E['tol_mm'])} mm"
                     + _newton_why(n, E, m["newton_max_iter"]))
        if not t and "err_fk" in R:
            t.append(f"its fk_position kernel at the `{prim}` solution, max "
                     f"{fmt(R['err_fk']['max_mm'])} mm (no IK in this variant)")
        err_txt.append(f"`{n}`: " + "; ".join(t))
    fig("fig19_error.png", "Fig. 19: position error",
        "One panel per variant; in each, the error of every sample is drawn faintly and, "
        "solid, its maximum over windows of 32 samples, so that traces of the same size stay "
        "apart; the dashed line in Newton's colour is the tol the run passed to "
        f"`{pre}_ik_newton`: the header's recommended `{pre.upper()}_IK_NEWTON_TOL` in f64 "
        "and f32 (the model's tolerance, at least the variant's position resolution and "
        "its residual's rounding floor), and in the fixed-point variant, whose header "
        "recommends none, the model's at least 16 units of its Q2.29 target. A red "
        "triangle marks a Newton solve that did not converge. "
        + ". ".join(err_txt) + (f". Paper: {fmt(PAPER['max_error_mm'])} mm; repeatability "
                                f"{fmt(TABLE4['repeatability_mm'])} mm" if kr6 else "")
        + ". Errors that are exactly zero are drawn at the floor of the plot. Newton's "
        "method stops when the residual it computes in its own arithmetic, with its own "
        "fk_position kernel, is within tol: on success the header guarantees |FK(q) - "
        "target| <= tol + the 2-norm of that kernel's stated bound, and measured in double "
        "against the double target (which a float32 kernel receives rounded to float) the "
        "error may exceed tol by that much.")
    fig("statuses.png", "The kernels' statuses along the line",
        f"IK flags, Newton's iterations, and the velocity error of `{pre}_joint_velocity` "
        "(|J qd - v| / |v|, with the variant's own Jacobian kernel).")

    # ---- statuses
    w("## What the kernels do at the singular points")
    w("")
    w("| Variant | Kernel | Statuses (samples) | Flagged samples |")
    w("|---|---|---|---|")
    for n in present:
        R = S["results"][n]
        st = R["statuses"]
        if "ik" in st:
            w(f"| `{n}` | {pre}_ik | " + ", ".join(f"{k} {v}" for k, v in st["ik"].items())
              + " | " + ", ".join(f"{x} at {i} (s = {fmt(s_)} m)" for i, s_, x in R["flags"]["ik"])
              + " |")
        if "ik_newton" in st:
            it = R["newton_iterations"]
            w(f"| `{n}` | {pre}_ik_newton | " + ", ".join(
                f"{k} {v}" for k, v in st["ik_newton"].items())
              + f" | median {fmt(it['median'])} iterations, max {it['max']} at sample "
              f"{it['i']} (s = {fmt(it['s_m'])} m) |")
        if "joint_velocity" in st:
            w(f"| `{n}` | {pre}_joint_velocity | " + ", ".join(
                f"{k} {v}" for k, v in st["joint_velocity"].items()) + " | DAMPED on "
              + ", ".join(f"{a}-{b}" for a, b, *_ in R["damped"]["runs"]) + " |")
        if "inverse_dynamics" in st:
            w(f"| `{n}` | {pre}_inverse_dynamics | " + ", ".join(
                f"{k} {v}" for k, v in st["inverse_dynamics"].items()) + " | flagged on "
              + ", ".join(f"{a}-{b}" for a, b, _, _ in R["flags"]["inverse_dynamics"]) + " |")
        missing = [k for k in ("ik", "joint_velocity") if not R["own"].get(k)]
        if missing:
            w(f"| `{n}` | " + ", ".join(f"{pre}_{k}" for k in missing) + " | not in this "
              f"variant | its later stages take the `{prim}` results as inputs |")
    w("")
    w(f"Around C and B (`{prim}`): the kernel's joint velocities and the exact "
      f"minimum-norm ones (pinv(J) v in double, J from `{pre}_jacobian`).")
    w("")
    w(f"| Sample | i | s [m] | to B [mm] | {pre}_ik | {pre}_joint_velocity | qd [deg/s] | "
      "pinv(J) v [deg/s] | \\|J qd - v\\| / \\|v\\| | singular values of J [m/rad] | "
      "kernel's bound on sigma_min |")
    w("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in S["singular_table"]:
        w(f"| {r['label']} | {r['i']} | {fmt(r['s_m'], 6)} | {fmt(r['to_B_mm'])} | {r['ik']} | "
          f"{r['jv']} | {_vec(r['qd_deg_s'])} | {_vec(r['qd_exact_deg_s'])} | "
          f"{fmt(r['residual'], 3)} | {_vec(r['sv'], 3)} | {fmt(r['sv_bound'], 3)} |")
    w("")
    sd = m["sigma_damping"]
    near_c = [r for r in S["singular_table"] if r["label"] == "first DAMPED before C"]
    w("On the base axis q1's column of J vanishes, but the line's velocity lies in the arm "
      "plane, so an exact solution exists (q1 rate 0) and the damped one is close to it. "
      f"The kernel damps when its lower bound on sigma_min, |det J| / |adj J|_F (adj J the "
      "adjugate; the bound equals (sigma_1^-2 + sigma_2^-2 + sigma_3^-2)^-1/2, between "
      f"sigma_min / sqrt(3) and sigma_min), falls below sigma_d = {fmt(sd)} m/rad"
      + (f": at sample {near_c[0]['i']} ({near_c[0]['label']}), sigma = "
         f"{_vec(near_c[0]['sv'], 3)}, sigma_min is {fmt(near_c[0]['sv'][2] / sd, 3)} sigma_d"
         if near_c else "") + ". "
      "At B the line's velocity is radial, the one direction the stretched arm cannot "
      "produce: at the rim no joint rates give it, and a hair inside the rim (where B and "
      "the last samples lie, after rounding) the exact inverse asks for unbounded rates "
      "(the pinv column at B); the damped solution is bounded and loses that component.")
    w("")

    # ---- timing
    w("## Timing")
    w("")
    w(f"{method[:1].upper() + method[1:]}. Machine: {mc['cpu']}, {mc['cores']} cores; "
      f"{mc['compiler']}, "
      f"`{mc['opt']}` with the variant's strict flags. Times are per call of a kernel "
      "compiled for this machine, not a DSP: the comparison with the paper's 0.55 ms is "
      "of orders of magnitude only.")
    w("")
    w("| Variant | Kernel | Median per point [ns] | 95th percentile [ns] | Slowest point [ns] | "
      "Share of 0.55 ms | Share of 1.17 ms |")
    w("|---|---|---|---|---|---|---|")
    for n in present:
        for k, v in S["timing"].get(n, {}).items():
            if k.startswith("_"):
                continue
            w(f"| `{n}` | {k} | {fmt(v['median_s'] * 1e9)} | {fmt(v['p95_point_s'] * 1e9)} | "
              f"{fmt(v['max_point_s'] * 1e9)} | {fmt(v['median_s'] / (PAPER['dsp_ms'] * 1e-3))} | "
              f"{fmt(v['median_s'] / (PERIOD_MS * 1e-3))} |")
    w("")
    w("## Reproduce")
    w("")
    w("```")
    w(S["command"])
    w("```")
    w("")
    w("report.json beside this file holds every number above, with the kernel inputs of "
      "the maxima.")
    w("")
    return "\n".join(lines)
