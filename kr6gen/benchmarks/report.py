"""bench.json -> console tables, BENCHMARKS.md and docs/bench.png."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]  # the repository (kr6gen.bench.REPO)

IMPL_ORDER = ["f64", "f32", "fixed", "casadi", "casadi_model", "sympy", "pinocchio"]
BASELINE_IMPLS = ("casadi", "casadi_model", "sympy", "pinocchio")
IMPL_LABEL = {"f64": "kr6gen f64", "f32": "kr6gen f32", "fixed": "kr6gen fixed",
              "casadi": "CasADi codegen", "casadi_model": "CasADi from the model",
              "sympy": "SymPy ccode", "pinocchio": "Pinocchio", "floor": "trig floor"}


def summarize_results(items, timing, callgrind, breakdowns, ops, excluded, opts) -> dict:
    res = {}
    for it in items:
        r = {"impl": it.impl, "kernel": it.kernel, "label": it.label, "function": it.func,
             "ref": it.ref, "ns": {}, "instructions": {}}
        if it.id in excluded:
            r["excluded"] = True
        for opt in opts:
            t = timing.get(opt, {}).get(it.id)
            if t:
                r["ns"][opt] = t
            cg = callgrind.get(opt, {}).get("instructions_per_call", {})
            if cg.get(it.id) is not None:
                r["instructions"][opt] = cg[it.id]
            bd = breakdowns.get(opt, {}).get(it.id)
            if bd and (bd["self"] or bd["callees"]):
                r.setdefault("breakdown", {})[opt] = bd
        # the floor a kernel is held against: trig of the joints it needs
        variant = it.impl if it.impl in ("f64", "f32") else "f64"
        k = ops.get(it.kernel)
        if k and k.get("trig_floor") and not it.impl.startswith(("floor", "noop")):
            fid = f"floor-{variant}/{k['trig_floor']}"
            if any(x.id == fid for x in items):
                r["floor"] = fid
        if it.extra:
            r["extra"] = it.extra
        res[it.id] = r
    ratios = {}
    for rid, r in res.items():
        if r["impl"] in ("f64",) or r["impl"].startswith(("floor", "noop")):
            continue
        ref = res.get(f"f64/{r['kernel']}")
        if not ref:
            continue
        for opt in opts:
            a, b = r["ns"].get(opt), ref["ns"].get(opt)
            if a and b:
                ratios.setdefault(r["kernel"], {}).setdefault(r["impl"], {})[opt] = \
                    a["median"] / b["median"]
    for rid, r in res.items():
        if r["impl"] == "f64" and r.get("floor"):
            fl = res[r["floor"]]
            for opt in opts:
                a, b = r["ns"].get(opt), fl["ns"].get(opt)
                if a and b:
                    ratios.setdefault(r["kernel"], {}).setdefault("floor", {})[opt] = \
                        b["median"] / a["median"]
    return {"items": res, "ratios": ratios}


# ---------------------------------------------------------------------------


def _f(x, nd=1):
    if x is None:
        return "-"
    if isinstance(x, float):
        if abs(x) >= 1000:
            return f"{x:,.0f}"
        return f"{x:.{nd}f}"
    return str(x)


def _ns(doc, rid, opt):
    r = doc["results"].get(rid)
    t = r and r["ns"].get(opt)
    return t["median"] if t else None


def _ins(doc, rid, opt="O2"):
    r = doc["results"].get(rid)
    return r["instructions"].get(opt) if r else None


def _ops(o):
    if not o:
        return "-"
    s = f"{o['mul']}m {o['add']}a"
    if o.get("div"):
        s += f" {o['div']}d"
    if o.get("trig"):
        s += f" {o['trig']}t"
    if o.get("sqrt"):
        s += f" {o['sqrt']}s"
    return s


def kernel_names(doc) -> list[str]:
    names = []
    for v in doc["generated"]["variants"].values():
        for k in v["kernels"]:
            if k not in names:
                names.append(k)
    return names


def opts_of(doc):
    return list(doc["flags"]["opt_levels"])


def _ratio(doc, rid, opt):
    r = doc["results"].get(rid)
    if not r:
        return None
    ref = f"f64/{r['kernel']}"
    a, b = _ns(doc, rid, opt), _ns(doc, ref, opt)
    return a / b if a and b else None


def timed_variants(doc) -> list[str]:
    return [v for v, d in doc["generated"]["variants"].items() if d.get("real") and d["kernels"]]


def _ops_cell(ko, key):
    o = ko.get(key)
    if key == "ops_before_cse":
        return _ops(o) if o else ("procedural" if ko.get("procedural") else "-")
    if not o:
        return "-"
    if ko.get("procedural"):
        return (_ops(o) + " + template") if o.get("total") else "template"
    return _ops(o)


def main_table(doc) -> list[list[str]]:
    opts = opts_of(doc)
    vs = timed_variants(doc)
    head = ["kernel"] + [f"{v} ns {o}" for v in vs for o in opts]
    head += [f"{v} instr" for v in vs]
    head += ["ops before CSE", "ops after CSE", "floor ns O2", "f64 / floor"]
    rows = [head]
    for k in kernel_names(doc):
        row = [k] + [_f(_ns(doc, f"{v}/{k}", o)) for v in vs for o in opts]
        row += [_f(_ins(doc, f"{v}/{k}"), 0) for v in vs]
        ko = doc["kernels"].get(k, {})
        row += [_ops_cell(ko, "ops_before_cse"), _ops_cell(ko, "ops_after_cse")]
        fid = doc["results"].get(f"f64/{k}", {}).get("floor")
        fns = _ns(doc, fid, "O2") if fid else None
        ours = _ns(doc, f"f64/{k}", "O2")
        row += [_f(fns), _f(ours / fns, 2) + "x" if fns and ours else "-"]
        rows.append(row)
    return rows


def baseline_table(doc) -> list[list[str]]:
    opts = opts_of(doc)
    impls = [i for i in BASELINE_IMPLS
             if any(r["impl"] == i for r in doc["results"].values())]
    head = ["kernel", *[f"f64 ns {o}" for o in opts]]
    for i in impls:
        for o in opts:
            head.append(f"{IMPL_LABEL[i]} {o}")
    rows = [head]
    for k in kernel_names(doc):
        if not any(f"{i}/{k}" in doc["results"] for i in impls):
            continue
        row = [k, *[_f(_ns(doc, f"f64/{k}", o)) for o in opts]]
        for i in impls:
            for o in opts:
                rid = f"{i}/{k}"
                ns, ra = _ns(doc, rid, o), _ratio(doc, rid, o)
                row.append(f"{_f(ns)} ({ra:.2f}x)" if ns and ra else "-")
        rows.append(row)
    return rows


def instr_table(doc) -> list[list[str]]:
    impls = timed_variants(doc) + [i for i in BASELINE_IMPLS
                                   if any(r["impl"] == i for r in doc["results"].values())]
    cg_opts = [o for o in opts_of(doc)
               if any(r["instructions"].get(o) for r in doc["results"].values())]
    head = ["kernel"] + [f"{IMPL_LABEL.get(i, i)} {o}" for o in cg_opts for i in impls]
    rows = [head]
    for k in kernel_names(doc):
        row = [k]
        for o in cg_opts:
            for i in impls:
                row.append(_f(_ins(doc, f"{i}/{k}", o), 0))
        rows.append(row)
    return rows


def floor_table(doc) -> list[list[str]]:
    opts = opts_of(doc)
    head = ["item", "what", *[f"ns {o}" for o in opts],
            *[f"instr {o}" for o in opts]]
    rows = [head]
    for rid, r in doc["results"].items():
        if r["impl"].startswith(("floor", "noop")):
            rows.append([rid, r["label"], *[_f(_ns(doc, rid, o)) for o in opts],
                         *[_f(_ins(doc, rid, o), 0) for o in opts]])
    return rows


def target_table(doc, key: str = "targets") -> list[list[str]]:
    rows = [["target (f64, -O2, one run)", "now", "met", "measured"]]
    for t in doc.get(key, []):
        v = t["value"]
        if v is None:
            now = "-"
        elif t["key"].endswith("_ns"):
            now = f"{v:.1f} ns"
        elif t["key"].endswith("_seconds"):
            now = f"{v:.1f} s"
        elif t["key"].endswith("_memory"):
            now = f"{v / 1e9:.2f} GB"
        else:
            now = f"{v:.2f}x"
        met = {True: "yes", False: "**no**", None: "not measured"}[t["met"]]
        if t["met"] is False and t.get("ceiling") is not None and t["ceiling"] < t["threshold"]:
            # even with its own arithmetic for free, code computing sin and cos as
            # the kernels do could not get there
            met += " (out of reach with the kernels' sin and cos)"
        rows.append([t["target"], now, met, t["detail"]])
    return rows


def op_baseline_table(doc) -> list[list[str]]:
    """kr6gen's operations against the plain SymPy Newton-Euler's (after sympy.cse)."""
    rows = [["kernel", "kr6gen ops (after CSE)", "plain SymPy Newton-Euler + cse", "ratio",
             "SymPy s"]]
    for k, r in (doc.get("op_baseline") or {}).get("kernels", {}).items():
        rows.append([k, _ops(r["kr6gen"]), _ops(r["sympy_ne"]),
                     f"{r['ratio']:.2f}x" if r.get("ratio") else "-",
                     f"{r['sympy_ne_seconds']:.1f}"])
    return rows


def generation_section(doc) -> list[str]:
    g = (doc.get("generation") or {}).get("measured")
    if not g:
        return []
    L = ["## Generation time and memory", "",
         "The whole generation (kernels of every variant, golden vectors, manifest.json; "
         "kr6gen/benchmarks/generation.py) in a child process of its own, measured as "
         "`/usr/bin/time -v` measures a command (os.wait4: wall clock, CPU time, peak "
         "resident set of the child).", "",
         "| wall s | user s | system s | peak resident set |", "|---|---|---|---|",
         f"| {g['seconds']:.1f} | {g['user_seconds']:.1f} | {g['system_seconds']:.1f} | "
         f"{g['max_rss_bytes'] / 1e9:.2f} GB |", ""]
    if g.get("error"):
        L += [f"It failed: {g['error']}.", ""]
    if g.get("golden_error"):
        L += ["The golden vectors were not computed for this arm (the generator raised "
              f"`{g['golden_error']}`): the time and memory above are without them; the "
              "kernels and their manifest were written and are the ones timed.", ""]
    steps = [x for x in g.get("steps", []) if x.get("seconds") is not None]
    if steps:
        L += ["| step (in the child) | s |", "|---|---|"]
        L += [f"| {x['step']} | {x['seconds']:.2f} |" for x in steps]
        L.append("")
    return L


def op_baseline_section(doc) -> list[str]:
    ob = op_baseline_table(doc)
    if len(ob) <= 1:
        return []
    ne = (doc.get("op_baseline") or {}).get("sympy_ne", {})
    return ["## Operations against a plain symbolic Newton-Euler", "",
            "The baseline is what an engineer derives without kr6gen: the textbook "
            "recursive Newton-Euler in SymPy (link frames, centre-of-mass inertias, "
            "gravity as an acceleration of the base, expressions nested as the recursion "
            "builds them, no named intermediates), then `sympy.cse`; D column by column by "
            "Newton-Euler with unit accelerations and no gravity (the upper triangle), "
            "gravity with zero speeds and accelerations (kr6gen/benchmarks/sympy_ne.py, "
            f"SymPy {ne.get('sympy', '?')}; cached in bench/out/cache/sympy_ne/). Both "
            "counted as kr6gen counts its blocks (total (mul, add, div, trig); the sin and "
            "cos of each joint the result reads once each).", "", _md(ob), ""]


def _md(rows) -> str:
    out = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    out += ["| " + " | ".join(r) + " |" for r in rows[1:]]
    return "\n".join(out)


def _txt(rows) -> str:
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w[i]) for i, c in enumerate(r)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * x for x in w))
    return "\n".join(lines)


def print_tables(doc) -> None:
    print()
    print(_txt(main_table(doc)))
    bt = baseline_table(doc)
    if len(bt) > 1:
        print("\nbaselines: ns/call (ratio to kr6gen f64, > 1: kr6gen is faster)")
        print(_txt(bt))
    print()
    print(_txt(floor_table(doc)))
    pin = doc["baselines"].get("pinocchio", {})
    if pin.get("agreement"):
        print("\nPinocchio vs kr6gen f64 (max relative difference over "
              f"{doc['method']['input_sets']} states): " +
              ", ".join(f"{k.split('/')[1]} {v:.1e}" for k, v in pin["agreement"].items()))
    ob = op_baseline_table(doc)
    if len(ob) > 1:
        print()
        print(_txt(ob))
    print()
    print(_txt(target_table(doc)))
    if doc.get("arm_targets"):
        print()
        print(_txt(target_table(doc, "arm_targets")))
    for n in doc["notes"]:
        print(f"note: {n}")


# ---------------------------------------------------------------------------


def m4f_section(doc) -> list[str]:
    m = doc["baselines"].get("m4f", {})
    if not m.get("available"):
        return []
    res = {v: r for v, r in m.get("results", {}).items() if "error" not in r}
    if not res:
        return []
    vs = [v for v in ("f32", "f64") if v in res]
    names = list(dict.fromkeys(n for v in vs for n in res[v]))
    rows = [["item", *[f"{v} instructions" for v in vs]]]
    for n in names:
        rows.append([n.replace("floor/libm_", "floor/libm: ").replace("floor/", "floor: "),
                     *[_f(res[v].get(n), 0) for v in vs]])
    L = ["## Cortex-M4F, the firmware target (instructions per call)", "",
         f"The same generated sources cross-compiled (`{m['cc']}`, "
         f"`{' '.join(m['flags'])}`; f64 in software double precision) and run on "
         f"qemu's mps2-an386 (`{m['qemu']}`) with `-icount shift=0`: qemu's clock advances "
         "1 ns per instruction and SysTick counts it, so these are exactly repeatable "
         "instruction counts per call (loop included, see `loop`), not cycles. "
         "`floor:` rows are the kernels' table sin and cos, `floor: libm:` the same "
         "angles through newlib's sinf/cosf (f32) and sin/cos (f64) "
         "(kr6gen/benchmarks/m4f.py).", "", _md(rows), ""]
    return L


def _cost_hotspots(doc) -> list[str]:
    """From callgrind: how the f64 kernels' instructions split between own code and calls."""
    lines = []
    for k in kernel_names(doc):
        r = doc["results"].get(f"f64/{k}")
        bd = r and r.get("breakdown", {}).get("O2")
        if not bd:
            continue
        total = r["instructions"].get("O2")
        callees = ", ".join(f"{c} {v['instructions']:.0f} ({v['calls']:.2g} calls)"
                            for c, v in list(bd["callees"].items())[:4])
        lines.append(f"| {k} | {_f(total, 0)} | {bd['self']:.0f} | {callees or '-'} |")
    if not lines:
        return []
    return ["| kernel | instr/call (loop incl.) | kernel's own | callees (instr/call) |",
            "|---|---|---|---|", *lines]


def write_markdown(doc, path: Path) -> None:
    m = doc["machine"]
    opts = opts_of(doc)
    flags = doc["flags"]
    pin = doc["baselines"].get("pinocchio", {})
    cas = doc["baselines"].get("casadi", {})
    cam = doc["baselines"].get("casadi_model", {})
    sym = doc["baselines"].get("sympy", {})
    meth = doc["method"]
    paper = doc["paper_reference"]
    ik = _ns(doc, "f64/ik", "O2")
    mod = doc.get("model", {})
    L = [f"# Benchmarks: {mod.get('name', '?')}"
         + (f" ({mod['n']} joints)" if mod.get("n") else ""), "",
         "Written by `kr6gen bench` (kr6gen/bench.py, bench/); the numbers below are one "
         "run's, and every ratio compares measurements from that same run and binary.", "",
         *headline(doc),
         "## Reproduce", "", "```", doc["command"], "```", "",
         "(`python -m kr6gen.bench` takes the same options.) The first run compiles "
         "Pinocchio header-only (minutes); with `pip install pin==4.1.0` missing, that "
         "baseline is skipped and said so. Machine-readable results: "
         "`bench/out/bench.json`; callgrind profiles: "
         "`bench/out/callgrind.*.out`; the URDF Pinocchio parsed: "
         + (f"`{short_path(pin['urdf'])}`." if pin.get("urdf") else
            f"`bench/out/{doc['model']['prefix']}.urdf` (a model file's arm).") + "", "",
         "## Machine and build", "",
         f"- CPU: {m.get('cpu')}, {m.get('cores')} cores"
         + (f" ({m['hypervisor']} guest, shared with other work)" if m.get("hypervisor") else ""),
         f"- load average at start / end: {_load(m.get('loadavg_start'))} / "
         f"{_load(m.get('loadavg_end'))}",
         f"- {m.get('system')}, Python {m.get('python')}",
         f"- C compiler: `{doc['compiler']['cc']}` = {doc['compiler']['cc_version']}",
         f"- C++ compiler: `{doc['compiler']['cxx']}` = {doc['compiler']['cxx_version']}",
         "- optimisation levels: " + "; ".join(f"{o}: `{' '.join(v)}`"
                                               for o, v in flags["opt_levels"].items()),
         f"- every translation unit also: `{' '.join(flags['common'])}`; kernels "
         + ", ".join(f"{v} `-std={s}`" for v, s in flags["c_std"].items())
         + f"; baselines and loops `-std={flags['baselines_c_std']}`; "
         f"Pinocchio `{' '.join(flags['cxx'])}`; link `{' '.join(flags['ldflags'])} -lm`",
         f"- generated code: `{short_path(doc['generated']['dir'])}/`: "
         + ", ".join(f"{v} sha256 {d['sha256'][:12]}"
                     for v, d in doc["generated"]["variants"].items())
         + {True: " (identical to a fresh generation)", False: " (differs from a fresh "
            "generation: timings are of these files)", None: " (not compared with a fresh "
            "generation)"}[doc["generated"]["matches_fresh_generation"]]
         + (f"; git HEAD {doc['git_head']}" if doc.get("git_head") else ""),
         f"- run on {doc['date']}, {doc['elapsed_seconds']:.0f} s", "",
         "## Method", "",
         f"- ns per call: every implementation is called in a loop over {meth['input_sets']} "
         "precomputed input sets (inputs vary, so nothing can be hoisted), every output "
         "object is handed to an empty asm statement that reads it (BENCH_KEEP in "
         "bench/bench.h: no instruction, so a kernel with many outputs pays nothing for "
         "them in the loop), and the kernels sit in their own translation units (no LTO), "
         "so no call or store can be dropped or inlined into the loop. This is throughput: "
         "consecutive independent calls may overlap in the out-of-order core.",
         f"- each item is calibrated to batches of at least {meth['batch_ms']:g} ms; then "
         f"{meth['reps']} rounds go round robin over all items, so a change in machine load "
         "hits every item alike; the table shows the median over the rounds.",
         "- instructions per call: `valgrind --tool=callgrind` inclusive cost of each loop "
         f"function over {meth['callgrind_calls']} calls (exactly repeatable; includes the "
         "loop and the call, see the `noop` row)." if meth.get(
             "callgrind_calls") else "- instructions per call: not measured (see notes).",
         "- ops before CSE: `build_block(..., cse=False)` of the kernel's spec (trig of each "
         "joint still computed once); after CSE: the kernel's `ops` (what is generated). "
         "m mul, a add, d div, t trig, s sqrt.",
         f"- Newton IK: target FK(q_true) for well-conditioned q_true, warm start q_true + "
         f"{meth['newton']['warm_start_deg']:g} deg (random sign per joint), tol "
         f"{meth['newton']['tol_m'] * 1e6:g} um, max {meth['newton']['max_iter']} iterations; "
         "the time is per solve. Closed-form IK: targets FK(q) for q uniform in the limits, "
         "branch 0.",
         "- floor: sin and cos of only the joint angles the kernel's code uses "
         "(`sincos_q2q3` for the dynamics), computed as the kernels compute them (the "
         "inline table of kr6gen/codegen/trig.py; the fixed-point variant's sincos), "
         "through the same loop; `libm_` rows: the same with libm's sin and cos, "
         "for reference.", "",
         "## kr6gen kernels", "", _md(main_table(doc)), ""]
    bt = baseline_table(doc)
    if len(bt) > 1:
        L += ["## Baselines", "",
              "ns per call, in brackets the ratio to kr6gen's f64 kernel at the same level "
              "(> 1: kr6gen is faster).", "", _md(bt), ""]
    it = instr_table(doc)
    if len(it[0]) > 1:
        L += ["## Instructions per call (callgrind)", "", _md(it), ""]
    L += ["## Floor and overhead", "", _md(floor_table(doc)), ""]
    L += m4f_section(doc)
    L += ["## Baseline details", ""]
    L.append(f"- CasADi {cas.get('version', '?')}: "
             + (f"Function options `{cas.get('function_options')}`, CodeGenerator options "
                f"`{cas.get('codegen_options')}`, built from the IR of the un-CSE'd blocks "
                "of the kernels' expressions as derived (their spec: one sin and cos per "
                "joint, h from Fu's H_i; kr6gen.verify.interp.node_to_casadi), called "
                "through its `f(arg, res, iw, w, mem)` API with stack work arrays. What "
                "kr6gen prints from the same expressions is its own choice of form "
                "(kr6gen.kernels.best_block: angle sums, the dynamics in D and its "
                "derivatives, shared coefficients factored, Horner forms where shorter; "
                "kr6gen.codegen.ir.schedule: every sum and product associated by the "
                "ready time of its terms; kr6gen.codegen.trig: the table sin and cos), "
                "so the ratio compares the two generators on the same input."
                if cas.get("available") else f"not built: {cas.get('reason')}"))
    L.append("- CasADi from the model: the robot written natively in CasADi SX from the "
             "URDF-level model (joint placements, masses, centres of mass, central inertias: "
             "kr6gen/benchmarks/pin_model.py), forward kinematics as the product of the "
             "transforms, Jacobians by `casadi.jacobian`, D = sum m Jv^T Jv + Jw^T R I R^T Jw, "
             "c = gradient(P, q), h = jacobian(D qd, q) qd - gradient(K, q), tau = D qdd + h + c "
             "(kr6gen/benchmarks/baselines.py: casadi_model_exprs); same Function and "
             "CodeGenerator options. What a CasADi user would write without kr6gen; it "
             "agrees with kr6gen (worst relative difference below)."
             if cam.get("available") else
             f"- CasADi from the model: not built: {cam.get('reason')}")
    L.append(f"- SymPy {sym.get('version', '?')}: `sympy.printing.c.ccode` of every output, "
             "s_j and c_j replaced by sin(q_j), cos(q_j), no CSE."
             if sym.get("available") else f"- SymPy: not built: {sym.get('reason')}")
    if pin.get("available") and pin.get("agreement"):
        L.append(f"- Pinocchio {pin.get('version')}: header-only from "
                 f"`{short_path(pin['include'][0])}`, Eigen from `{short_path(pin.get('eigen'))}` "
                 "(CasADi's wheel ships it; the pin wheel does not); the model is the one "
                 f"Pinocchio's own URDF parser builds from {pin.get('source', 'the arm')}"
                 + (f" (joints {', '.join(pin['locked'])} locked, the bodies beyond them "
                    "massless)" if pin.get("locked") else "")
                 + ", rebuilt in the driver joint by joint with the parser's joint types ("
                 + ", ".join(pin.get("joint_types", [])) + "; kr6gen/benchmarks/pin_arm.py, "
                 "bench/pinocchio_arm.cpp); end frame: the link " + str(pin.get("tip")) + ". "
                 "Checked before timing on all input sets, max relative difference to "
                 "kr6gen f64: " + ", ".join(
                     f"{PIN_ALG.get(k.split('/')[1], k)} {v:.1e}"
                     for k, v in pin["agreement"].items())
                 + f" (required for RNEA: <= {pin.get('tolerance')})"
                 + ("." if pin.get("agrees") else ": **disagrees, not timed**.")
                 + (" Differences well above double rounding come from the two models' "
                    "numbers, not the algorithms: kr6gen's URDF importer takes a rotation "
                    "within 1e-9 rad of a quarter turn as the quarter turn (the UR5's "
                    "1.57079632679 rad, 4.9e-12 rad short of pi/2); Pinocchio keeps the "
                    "URDF's number." if max(pin["agreement"].values()) > 1e-13
                    and str(pin.get("urdf", "")).endswith(".urdf")
                    and "model file" not in str(pin.get("source", "")) else ""))
    else:
        L.append(f"- Pinocchio: not built: {pin.get('reason') or 'unavailable'}.")
    checks = doc["checks"].get(opts[0], {})
    if checks:
        worst = {}
        for cid, c in checks.items():
            impl, k = cid.split("/", 1)
            if impl != "pinocchio" and c["max_rel"] >= worst.get(impl, (-1.0, ""))[0]:
                worst[impl] = (c["max_rel"], k)
        L.append("- every other implementation is checked against kr6gen f64 (libm's "
                 "floors against the table floors) on all input sets; worst relative 2-norm "
                 "difference: "
                 + ", ".join(f"{i} {v:.1e} ({k})" for i, (v, k) in worst.items())
                 + ". f32 and fixed are there for information: their own precision, and "
                   "near a singular J the damped solve of joint_velocity amplifies it.")
    L.append("")
    L += ["## Targets", "", _md(target_table(doc)), ""]
    if doc.get("arm_targets"):
        L += ["### Targets for any arm (issue 17)", "",
              f"For the {doc['model']['name']} ({doc['model'].get('n', '?')} joints); "
              "the issue sets them for the UR5 and the Panda.", "",
              _md(target_table(doc, "arm_targets")), ""]
    L += op_baseline_section(doc)
    L += generation_section(doc)
    if doc.get("scaling"):
        from .scaling import markdown as scaling_markdown

        L += scaling_markdown(doc["scaling"])
    s = doc["ik_stats"]
    if s:
        L += ["IK statistics (f64): " + "; ".join(
            f"{k.split('/', 1)[1]} {v:g}" for k, v in s.items() if k.startswith("f64/")), ""]
    L += ["## Reference point: the paper", "",
          f"{paper['source']} report {paper['seconds'] * 1e3:g} ms per inverse-kinematics "
          f"solve on an {paper['hardware']}. "
          + (f"kr6gen's closed-form f64 IK takes {ik:.0f} ns here, "
             f"{paper['seconds'] / (ik * 1e-9):,.0f} times less, " if ik else "")
          + "but on very different hardware: a current x86 server core at a few GHz with "
            "pipelined double-precision units, against a SHARC DSP (such parts ran at a few "
            "hundred MHz), and the paper's figure need not count the same work. The ratio "
            "says little about the generated code; the fair comparison is the generated C "
            "built for a DSP.", ""]
    proc = [(k, doc["kernels"][k]["header_cost"].get("f64")) for k in kernel_names(doc)
            if doc["kernels"].get(k, {}).get("procedural")]
    if proc:
        L += ["Procedural kernels, cost as the generation's manifest.json records it:", ""]
        L += [f"- {k}: {c}" for k, c in proc if c]
        L.append("")
    hs = _cost_hotspots(doc)
    if hs:
        L += ["## Where the instructions go (callgrind, f64, -O2)", "", *hs, ""]
    if doc["generation"]["groups"]:
        L += ["## Generation time", "", "| group | s |", "|---|---|"]
        L += [f"| {g['group']} | {_f(g['seconds'], 2)} |" for g in doc["generation"]["groups"]]
        L += [f"| total: kr6gen.pipeline.build_kernels (derivation and CSE) | "
              f"{doc['generation']['derive_seconds']:.2f} |"]
        L += [f"| {g['group']} (generate_files) | {_f(g['seconds'], 2)} |"
              for g in doc["generation"].get("render", [])]
        if doc["generation"].get("generate_files_seconds") is not None:
            L += [f"| generate_files, everything (derivation again, all variants) | "
                  f"{doc['generation']['generate_files_seconds']:.2f} |"]
        L.append("")
    if doc["notes"]:
        L += ["## Notes", "", *[f"- {n}".replace(str(REPO) + "/", "") for n in doc["notes"]],
              ""]
    L += ["## Chart", "", "![ns per call, per kernel and implementation]("
          + doc.get("chart", "docs/bench.png") + ")", ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(L))


def headline(doc) -> list[str]:
    t = {r["key"]: r for r in doc["targets"]}
    met = sum(1 for r in doc["targets"] if r["met"])
    meas = sum(1 for r in doc["targets"] if r["met"] is not None)
    idn = _ns(doc, "f64/inverse_dynamics", "O2")
    parts = []
    if idn:
        parts.append(f"inverse dynamics (f64, -O2) {idn:.1f} ns per call")
        for key, what in (("inverse_dynamics_vs_pinocchio", "Pinocchio's RNEA"),
                          ("inverse_dynamics_vs_casadi_model",
                           "CasADi's generated code for the robot built in CasADi"),
                          ("inverse_dynamics_vs_casadi",
                           "CasADi's generated code fed kr6gen's own expressions")):
            if t.get(key, {}).get("value"):
                parts.append(f"{t[key]['value']:.2f}x faster than {what}")
        if t.get("inverse_dynamics_vs_floor", {}).get("value"):
            parts.append(f"{t['inverse_dynamics_vs_floor']['value']:.2f}x the trig floor")
    at = doc.get("arm_targets") or []
    arm = (f" Targets for any arm (issue 17): {sum(1 for r in at if r['met'])} of "
           f"{sum(1 for r in at if r['met'] is not None)} measured met"
           + (" (missed: " + "; ".join(r["target"] for r in at if r["met"] is False) + ")"
              if any(r["met"] is False for r in at) else "") + "." if at else "")
    out = [f"**Summary:** {', '.join(parts)}. Targets met: {met} of {meas} measured "
           f"({len(doc['targets'])} in all); see [Targets](#targets).{arm}"] if parts else []
    return out + [""]


PIN_ALG = {"inverse_dynamics": "rnea", "mass_matrix": "crba",
           "gravity": "computeGeneralizedGravity", "forward_dynamics": "aba",
           "geometric_jacobian": "computeFrameJacobian",
           "fk_pose": "forwardKinematics + updateFramePlacement"}


def short_path(p) -> str:
    """Repository-relative, or from site-packages on, so the report carries no home paths."""
    p = str(p)
    root = str(REPO) + "/"
    if p.startswith(root):
        return p[len(root):]
    i = p.find("site-packages/")
    return p[i:] if i >= 0 else p


def _load(v):
    return "-" if not v else " ".join(f"{x:.2f}" for x in v)


def write_chart(doc, path: Path) -> str | None:
    """ns/call per kernel and implementation, one panel per optimisation level."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return "matplotlib is not installed (pip install matplotlib)"
    opts = opts_of(doc)
    kernels = kernel_names(doc)
    impls = [i for i in IMPL_ORDER if any(r["impl"] == i for r in doc["results"].values())]
    series = impls + ["floor"]
    colors = {"f64": "#1f77b4", "f32": "#6baed6", "fixed": "#9467bd", "casadi": "#ff7f0e",
              "casadi_model": "#ffbb78", "sympy": "#2ca02c",
              "pinocchio": "#d62728", "floor": "#7f7f7f"}
    fig, axes = plt.subplots(len(opts), 1, figsize=(13, 4.2 * len(opts)), squeeze=False)
    w = 0.8 / len(series)
    for ax, opt in zip(axes[:, 0], opts):
        for si, s in enumerate(series):
            xs, ys = [], []
            for ki, k in enumerate(kernels):
                if s == "floor":
                    fid = doc["results"].get(f"f64/{k}", {}).get("floor")
                    v = _ns(doc, fid, opt) if fid else None
                else:
                    v = _ns(doc, f"{s}/{k}", opt)
                if v:
                    xs.append(ki - 0.4 + w * (si + 0.5))
                    ys.append(v)
            if xs:
                ax.bar(xs, ys, w, label=IMPL_LABEL.get(s, s), color=colors.get(s))
        ax.set_yscale("log")
        ax.set_xticks(range(len(kernels)))
        ax.set_xticklabels(kernels, rotation=25, ha="right", fontsize=9)
        ax.set_ylabel("ns per call (log)")
        flags = " ".join(doc["flags"]["opt_levels"][opt])
        ax.set_title(f"{flags}: {doc['machine'].get('cpu')}, {doc['compiler']['cc_version']}",
                     fontsize=10)
        ax.grid(axis="y", which="both", alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(series), fontsize=9,
               frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return None
