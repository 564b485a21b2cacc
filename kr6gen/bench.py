"""kr6gen bench: time every generated kernel against CasADi, Pinocchio, SymPy and the trig floor.

For every variant in generated/ and every kernel its header declares:
ns per call on the host at -O2 and at -O3 -march=native (median of repeated
batches, all items interleaved round robin in one process, so ratios come from
one run), instructions per call (valgrind --tool=callgrind), op counts before
and after CSE, and the generation time per kernel group.  Baselines, built
with the same compiler and flags and linked into the same binary:

    casadi     CasADi's own C code generator, on the same expressions, and on the
               robot built natively in CasADi from its URDF-level model (what a
               CasADi user would write without kr6gen: transforms, AD Jacobians,
               textbook Lagrangian)
    sympy      SymPy's plain ccode of the same expressions, without CSE
    pinocchio  rnea, crba, computeGeneralizedGravity, aba on the same robot
               (checked against kr6gen's f64 kernels before it is timed)
    floor      sin and cos of the joint angles the kernel needs, as the kernels
               compute them (and with libm's sin and cos, for reference)
    m4f        not on the host: instructions per call of the f32 and f64 kernels
               and floors on the Cortex-M4F (arm-none-eabi-gcc, qemu mps2-an386
               with -icount; full runs only)

A baseline that cannot be built is reported as such and the rest goes on.

Outputs: bench/out/bench.json (machine-readable), and in a full run
BENCHMARKS.md and docs/bench.png (or wherever --report and --chart say).
The C driver and the Pinocchio wrapper are in bench/; everything written per
run goes to bench/out/ (gitignored).  See kr6gen/benchmarks/.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BENCH_DIR = REPO / "bench"
DEFAULT_OUT = BENCH_DIR / "out"
SCHEMA = 1

# Full run and --quick budgets
FULL = {"reps": 41, "batch_ms": 4.0, "callgrind_calls": 2560, "opt": ["O2", "O3-native"]}
QUICK = {"reps": 5, "batch_ms": 0.1, "callgrind_calls": 256, "opt": ["O2"]}

BASELINES = ("casadi", "sympy", "pinocchio", "floor", "m4f")

# Pinocchio algorithm per kr6gen kernel: (algorithm, wrapper, (ret, [(const, size)]))
# for an arm of n joints (bench/pinocchio_arm.cpp; the wrappers have the f64
# kernels' signatures)
def pin_map(n: int) -> dict:
    return {
        "inverse_dynamics": ("rnea", "bench_pin_rnea",
                             ("void", [(True, n), (True, n), (True, n), (False, n)])),
        "mass_matrix": ("crba", "bench_pin_crba", ("void", [(True, n), (False, n * n)])),
        "gravity": ("computeGeneralizedGravity", "bench_pin_gravity",
                    ("void", [(True, n), (False, n)])),
        "forward_dynamics": ("aba", "bench_pin_aba",
                             ("int", [(True, n), (True, n), (True, n), (False, n)])),
        "geometric_jacobian": ("computeFrameJacobian", "bench_pin_jacobian",
                               ("void", [(True, n), (False, 6 * n)])),
        "fk_pose": ("forwardKinematics + updateFramePlacement", "bench_pin_fk",
                    ("void", [(True, n), (False, 12)])),
    }


PIN_TOL = 1e-9  # relative agreement required before Pinocchio is timed
SCALAR_ARGS = ("tol", "tol_p", "tol_r", "max_iter", "branch")  # by-value inputs the harness knows

# The targets the lead works towards (f64, host, -O2, one run)
TARGETS = [
    ("inverse_dynamics_vs_pinocchio", "inverse dynamics >= 5x faster than Pinocchio RNEA",
     "speedup", ("pinocchio/inverse_dynamics", "f64/inverse_dynamics"), 5.0),
    ("inverse_dynamics_vs_casadi", "inverse dynamics >= 2x faster than CasADi's generated code "
     "(CasADi fed kr6gen's own expressions)",
     "speedup", ("casadi/inverse_dynamics", "f64/inverse_dynamics"), 2.0),
    ("inverse_dynamics_vs_casadi_model", "inverse dynamics >= 2x faster than CasADi's generated "
     "code (robot built in CasADi from the model)",
     "speedup", ("casadi_model/inverse_dynamics", "f64/inverse_dynamics"), 2.0),
    ("inverse_dynamics_vs_floor", "inverse dynamics within 2.5x of the trig floor",
     "floor", ("f64/inverse_dynamics",), 2.5),
    ("mass_matrix_vs_casadi", "mass matrix >= 2x faster than CasADi (kr6gen's expressions)",
     "speedup", ("casadi/mass_matrix", "f64/mass_matrix"), 2.0),
    ("mass_matrix_vs_casadi_model", "mass matrix >= 2x faster than CasADi (from the model)",
     "speedup", ("casadi_model/mass_matrix", "f64/mass_matrix"), 2.0),
    ("gravity_vs_casadi", "gravity >= 2x faster than CasADi (kr6gen's expressions)",
     "speedup", ("casadi/gravity", "f64/gravity"), 2.0),
    ("gravity_vs_casadi_model", "gravity >= 2x faster than CasADi (from the model)",
     "speedup", ("casadi_model/gravity", "f64/gravity"), 2.0),
    ("ik_closed_form_ns", "closed-form IK < 60 ns/call", "below", ("f64/ik",), 60.0),
    ("ik_newton_warm_ns", "Newton IK from a warm start (2 deg off) < 150 ns per solve to 1 um",
     "below", ("f64/ik_newton",), 150.0),
]

# The targets for any arm (issue 17; the UR5 and the Panda), f64, -O2, one run
ARM_TARGETS = [
    ("arm_inverse_dynamics_vs_rnea", "inverse dynamics >= 10x faster than Pinocchio's RNEA",
     "speedup", ("pinocchio/inverse_dynamics", "f64/inverse_dynamics"), 10.0),
    ("arm_mass_matrix_vs_crba", "D >= 10x faster than Pinocchio's CRBA",
     "speedup", ("pinocchio/mass_matrix", "f64/mass_matrix"), 10.0),
    ("arm_forward_dynamics_vs_aba", "forward dynamics >= 5x faster than Pinocchio's ABA",
     "speedup", ("pinocchio/forward_dynamics", "f64/forward_dynamics"), 5.0),
    ("arm_ops_inverse_dynamics", "inverse dynamics: operations <= 0.7x the plain SymPy "
     "Newton-Euler with sympy.cse", "ops", ("inverse_dynamics",), 0.7),
    ("arm_ops_mass_matrix", "D: operations <= 0.7x the plain SymPy Newton-Euler (unit "
     "accelerations) with sympy.cse", "ops", ("mass_matrix",), 0.7),
    ("arm_ops_gravity", "gravity: operations <= 0.7x the plain SymPy Newton-Euler with "
     "sympy.cse", "ops", ("gravity",), 0.7),
    ("arm_ik_pose_newton_warm_ns", "pose Newton IK from a 2 deg warm start <= 1 us (6 joints), "
     "to 1 um and 1 urad", "below", ("f64/ik_pose_newton",), 1000.0),
    ("arm_base_regressor_vs_inverse_dynamics", "base regressor <= 3x inverse dynamics "
     "(issue 19; shown: inverse dynamics ns / base regressor ns, >= 0.333; models with "
     "[dynamics] regressor = true)", "speedup",
     ("f64/inverse_dynamics", "f64/base_regressor"), 1 / 3),
    ("arm_generation_seconds", "generation <= 60 s for 6 joints, <= 180 s for 7",
     "generation", ("seconds",), None),
    ("arm_generation_memory", "generation peak memory <= 4 GB", "generation",
     ("max_rss_bytes",), 4e9),
]

# The closed-form pose IK's targets (issue 18; six-axis arms of the ortho-parallel
# family), f64, -O2, one run; py-opw-kinematics beside them (doc["py_opw"])
OPW_TARGETS = [
    ("opw_ik_pose_all_ns", "closed-form pose IK, all 8 solutions <= 250 ns", "below",
     ("f64/ik_pose_all",), 250.0),
    ("opw_ik_pose_ns", "closed-form pose IK, the nearest solution <= 300 ns", "below",
     ("f64/ik_pose",), 300.0),
]


def py_opw_baseline(ks) -> dict:
    """py-opw-kinematics (its batch Robot.reach, all branches, and Robot.inverse, one
    pose ranked by q_prev) on 256 poses of the arm, ns per pose through its Python
    binding (kr6gen.ik.opw_bench.py_opw): the usual implementation, beside the
    generated kernels' figures of the same run."""
    from types import SimpleNamespace

    import numpy as np

    from .ik import opw, opw_bench

    m = ks.model
    K = SimpleNamespace(params=ks.solved["ik_pose_all"].params, fk=opw.ChainFK(ks.serial),
                        lo=[j.lower for j in m.joints], hi=[j.upper for j in m.joints])
    data, T = opw_bench._poses(K, np.random.default_rng(1))
    out = opw_bench.py_opw(K, data, T)
    # the textbook closed form in C with libm, beside the kernel in one program
    out.update(opw_bench.textbook(K.params, K.lo, K.hi, [j.max_speed for j in m.joints], data))
    return out


# The runtime payload's target (issue 19; models with a [payload_range]), f64, -O2, one
# run: the payload-argument inverse dynamics at most 1.5x the time of the baked one,
# i.e. baked / payload >= 1 / 1.5
PAYLOAD_TARGETS = [
    ("payload_inverse_dynamics_vs_baked", "payload-argument inverse dynamics <= 1.5x the "
     "baked one (shown: baked ns / payload ns, >= 0.667)", "speedup",
     ("f64/inverse_dynamics", "f64/inverse_dynamics_payload"), 1 / 1.5),
]

PAPER_IK = {"seconds": 0.55e-3, "hardware": "Analog Devices SHARC DSP",
            "source": "Archila & Dutra (2008)"}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true",
                   help="tiny budget for tests: -O2 only, %d batches of %.1f ms, callgrind "
                        "with %d calls; no Pinocchio (its compile takes minutes) unless "
                        "--with-pinocchio; writes no BENCHMARKS.md or chart unless asked"
                        % (QUICK["reps"], QUICK["batch_ms"], QUICK["callgrind_calls"]))
    p.add_argument("--model", help="robot model file (TOML); default: the built-in KR 6")
    p.add_argument("--generated",
                   help="folder of generated variants to time (default: generated/ for the "
                        "built-in KR 6; for --model, the benchmark generates the arm's "
                        "kernels into OUT/generated, measuring the generation)")
    p.add_argument("--out", default=str(DEFAULT_OUT),
                   help="work and output folder, bench.json goes here (default: %(default)s)")
    p.add_argument("--reps", type=int, help="timed batches per item (default %d)" % FULL["reps"])
    p.add_argument("--batch-ms", type=float,
                   help="minimum length of one batch in ms (default %.1f)" % FULL["batch_ms"])
    p.add_argument("--opt", action="append", choices=list(_opt_levels()),
                   help="optimisation level(s) to build (default: both; --quick: O2)")
    p.add_argument("--callgrind-calls", type=int,
                   help="calls per item under callgrind (default %d)" % FULL["callgrind_calls"])
    p.add_argument("--no-callgrind", action="store_true", help="skip instruction counts")
    p.add_argument("--skip", action="append", default=[], choices=BASELINES,
                   help="leave out a baseline (repeatable)")
    p.add_argument("--with-pinocchio", action="store_true",
                   help="build Pinocchio even with --quick")
    p.add_argument("--report", help="write the Markdown report here (full run default: "
                                    "BENCHMARKS.md, for --model BENCHMARKS_<PREFIX>.md; "
                                    "--quick: none)")
    p.add_argument("--chart", help="write the PNG chart here (full run default: docs/bench.png, "
                                   "for --model docs/bench_<prefix>.png; --quick: none)")
    p.add_argument("--no-report", action="store_true", help="write only bench.json")
    p.add_argument("--scaling", action="store_true",
                   help="also run the derivation study: random chains of 3 to 7 joints, "
                        "operations and time of the Lagrange-Euler and the recursive "
                        "derivation (kr6gen/benchmarks/scaling.py; long: each derivation "
                        "up to --scaling-limit)")
    p.add_argument("--scaling-limit", type=float, default=600.0,
                   help="seconds per derivation in the study (default %(default)g)")
    p.add_argument("--scaling-json", metavar="JSON",
                   help="take the derivation study from an earlier run's JSON "
                        "(python -m kr6gen.benchmarks.scaling --json) instead of running it")
    p.add_argument("--from-json", metavar="BENCH_JSON",
                   help="measure nothing: print the tables and write the report and chart "
                        "(defaults as a full run) from an earlier bench.json")


def cache_dir() -> Path:
    """Where compiled Pinocchio objects are kept between runs (whatever --out says):
    $KR6GEN_BENCH_CACHE, else bench/out/cache."""
    return Path(os.environ.get("KR6GEN_BENCH_CACHE") or DEFAULT_OUT / "cache")


def _opt_levels():
    from .benchmarks.build import OPT_LEVELS
    return OPT_LEVELS


def _log(msg: str) -> None:
    print(msg, flush=True)


# ---------------------------------------------------------------------------


@dataclass
class Settings:
    quick: bool
    reps: int
    batch_ns: float
    opts: list[str]
    callgrind_calls: int
    callgrind: bool
    baselines: list[str]
    out: Path
    generated: Path | None  # None: generate the model's kernels into out/generated
    report: Path | None
    chart: Path | None
    command: str


def settings(args) -> Settings:
    base = QUICK if args.quick else FULL
    reps = args.reps or base["reps"]
    batch_ms = args.batch_ms or base["batch_ms"]
    opts = args.opt or base["opt"]
    opts = [o for o in _opt_levels() if o in opts]
    calls = args.callgrind_calls or base["callgrind_calls"]
    baselines = [b for b in BASELINES if b not in args.skip]
    if args.quick and not args.with_pinocchio and "pinocchio" in baselines:
        baselines.remove("pinocchio")
    if args.quick and "m4f" in baselines:
        baselines.remove("m4f")
    report = chart = None
    if not args.no_report:
        report = Path(args.report) if args.report else (None if args.quick else
                                                        REPO / "BENCHMARKS.md")
        chart = Path(args.chart) if args.chart else (None if args.quick else
                                                     REPO / "docs" / "bench.png")
    cmd = ["kr6gen", "bench"]
    if args.quick:
        cmd.append("--quick")
    for name in ("model", "reps", "batch_ms", "callgrind_calls"):
        v = getattr(args, name)
        if v is not None:
            cmd += [f"--{name.replace('_', '-')}", str(v)]
    for o in args.opt or []:
        cmd += ["--opt", o]
    for s in args.skip:
        cmd += ["--skip", s]
    if args.with_pinocchio:
        cmd.append("--with-pinocchio")
    if args.scaling:
        cmd += ["--scaling", "--scaling-limit", f"{args.scaling_limit:g}"]
    if args.no_callgrind:
        cmd.append("--no-callgrind")
    return Settings(args.quick, reps, batch_ms * 1e6, opts, calls, not args.no_callgrind,
                    baselines, Path(args.out).resolve(),
                    Path(args.generated).resolve() if args.generated else None,
                    report, chart, " ".join(cmd))


def machine_info() -> dict:
    info = {"cpu": platform.processor() or "?", "cores": os.cpu_count(),
            "system": f"{platform.system()} {platform.release()}",
            "python": platform.python_version()}
    try:
        r = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=30)
        for line in r.stdout.splitlines():
            k, _, v = line.partition(":")
            k, v = k.strip(), v.strip()
            if k == "Model name":
                info["cpu"] = v
            elif k == "CPU(s)":
                info["cores"] = int(v)
            elif k == "Thread(s) per core":
                info["threads_per_core"] = int(v)
            elif k == "Hypervisor vendor":
                info["hypervisor"] = v
    except (OSError, subprocess.SubprocessError, ValueError):
        pass
    try:
        info["loadavg_start"] = list(os.getloadavg())
    except OSError:
        pass
    return info


def git_head() -> str | None:
    try:
        r = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                           capture_output=True, text=True, timeout=30)
        return r.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


# ---------------------------------------------------------------------------


def generation(model, notes, render: bool = True):
    """kr6gen.pipeline.build_kernels timed per kernel group (its progress callback),
    then a full render (generate_files) for the comparison with generated/; a
    failing render is noted, not fatal.  Returns (KernelSet, files or None, timings)."""
    from .generate import generate_files
    from .pipeline import build_kernels

    def parse(msgs):
        out = []
        for m in msgs:
            mm = re.match(r"^(.*) \(([\d.]+) s\)$", m)
            out.append({"group": mm.group(1), "seconds": float(mm.group(2))} if mm else
                       {"group": m, "seconds": None})
        return out

    msgs: list[str] = []
    t0 = time.perf_counter()
    ks = build_kernels(model, progress=msgs.append)
    derive = time.perf_counter() - t0
    rmsgs: list[str] = []
    files = None
    t0 = time.perf_counter()
    try:
        if not render:
            raise _NoRender
        _, files = generate_files(model, progress=rmsgs.append)
    except _NoRender:
        pass
    except Exception as e:  # noqa: BLE001 - the lead's generator may be mid-change
        notes.append(f"generate_files failed ({type(e).__name__}: {e}); no render timings, "
                     "generated/ not compared with a fresh generation")
    render = time.perf_counter() - t0
    renders = [g for g in parse(rmsgs) if g["group"].startswith("render")]
    return ks, files, {"groups": parse(msgs), "derive_seconds": derive, "render": renders,
                       "generate_files_seconds": render if files is not None else None}


_QUICK_GENERATION: dict = {}  # (model path, model text, render) -> generation() of --quick


class _NoRender(Exception):
    """generation(render=False): the child process rendered the files already."""


# the plain SymPy Newton-Euler is derived in the run up to this many joints (seconds
# for 3; 7 joints take minutes): beyond it, --quick reads its cache only
QUICK_SYMPY_NE_JOINTS = 3


def sympy_ne_baseline(model, st: Settings, notes) -> dict:
    """The op-count baseline (kr6gen.benchmarks.sympy_ne), cached in cache_dir()."""
    from .benchmarks import sympy_ne

    compute = not st.quick or model.n <= QUICK_SYMPY_NE_JOINTS
    try:
        r = sympy_ne.baseline(model, cache_dir(), log=_log, compute=compute)
    except Exception as e:  # noqa: BLE001 - a baseline must not stop the run
        notes.append(f"plain SymPy Newton-Euler: failed ({type(e).__name__}: {e})")
        return {"available": False, "reason": f"{type(e).__name__}: {e}", "kernels": {}}
    if r["missing"]:
        notes.append(f"plain SymPy Newton-Euler of {', '.join(r['missing'])}: not in the "
                     f"cache, and --quick does not derive it for {model.n} joints (a full "
                     f"run does, and caches it)")
    r["available"] = bool(r["kernels"])
    return r


def ops_vs_sympy_ne(ks, ne: dict) -> dict:
    """kr6gen's operations (after CSE) over the plain SymPy Newton-Euler's, per kernel."""
    out = {}
    kern = {k.name: k for k in ks.kernels}
    for name, r in ne.get("kernels", {}).items():
        k = kern.get(name)
        if k is None:
            continue
        ours, theirs = k.ops.as_dict(), r["ops"]
        out[name] = {"kr6gen": ours, "sympy_ne": theirs,
                     "ratio": ours["total"] / theirs["total"] if theirs["total"] else None,
                     "sympy_ne_seconds": r["derive_seconds"] + r["cse_seconds"]}
    return out


def op_counts(ks, variants) -> dict:
    from .benchmarks.baselines import floor_name, trig_joints, trig_spec
    from .manifest import read

    # the cost each variant states for a kernel, as its manifest records it (the
    # CSE'd blocks' operations; a procedural kernel adds its template's loop)
    man = (read(variants[0].dir.parent) if variants else None) or {}
    costs = {}
    for v in variants:
        kinfo = {k["name"]: k for k in man.get("variants", {}).get(v.name, {}).get("kernels", [])}
        costs[v.name] = {name: _cost_text(k) for name, k in kinfo.items()}
    out = {}
    for k in ks.kernels:
        before = None
        if k.spec is not None:
            before = k.spec.block().ops.as_dict()
        tj = trig_joints(k)
        out[k.name] = {"group": k.group, "ops_before_cse": before,
                       "ops_after_cse": k.ops.as_dict(),
                       "procedural": k.spec is None,
                       "trig_joints": [j + 1 for j in tj] if tj else None,
                       "trig_floor": floor_name(trig_spec(k)) if tj else None,
                       "header_cost": {v: c.get(k.name) for v, c in costs.items()}}
    return out


def _cost_text(k: dict) -> str | None:
    """A manifest kernel's operation count as one line ("10 mul, 6 add, 0 div, 3 cos,
    3 sin (22 ops)"; fixed point: its shifts and sincos calls)."""
    o = k.get("ops")
    if not o:
        return None
    order = ("mul", "add", "div", "shift", "cos", "sin", "sincos", "sqrt")
    parts = [f"{o[f]} {f}" for f in order if f in o and (o[f] or f in ("mul", "add", "div"))]
    total = o.get("total", sum(o.get(f, 0) for f in order if f not in ("cos", "sin")))
    text = ", ".join(parts) + f" ({total} ops)"
    if k.get("template"):
        text = f"CSE'd blocks {text}, plus the loop of its template {k['template']}"
    return text


def model_prefix(ks) -> str:
    return ks.model.prefix


def _shape(p):
    return (p.ret, [(a.const, a.size) for a in p.args])


def make_items(ks, variants, st: Settings, notes: list[str]):
    from .benchmarks.baselines import (expression_kernel_ok, floor_name, floor_what,
                                       has_table, joints_spec, spec_joints, trig_spec)
    from .benchmarks.csrc import Item, floor_proto, noop_proto

    items, skipped = [], []
    f64 = next((v for v in variants if v.name == "f64"), None)
    kern = {k.name: k for k in ks.kernels}
    n = ks.model.n
    for v in variants:
        if v.real is None:
            types = sorted({a.ctype for p in v.protos for a in p.args} - {"int"})
            msg = (f"variant {v.name}: not timed: argument types {', '.join(types) or 'none'}"
                   + ("" if v.protos else f" (no {model_prefix(ks)}*_ functions found)")
                   + "; the harness feeds double, float and int32_t Qm.f inputs whose "
                     "Q format the header states")
            notes.append(msg)
            skipped.append({"variant": v.name, "reason": msg})
            continue
        frac_q = next((a.frac for p in v.protos for a in p.inputs if a.name == "q"), None)
        sincos = None
        for p in v.protos:
            by_value = [a for a in p.inputs if a.size is None and a.name not in SCALAR_ARGS]
            if by_value:
                if v.fixed and p.name == "sincos" and len(p.args) == 3:
                    sincos = p
                    note = "its floor"
                else:
                    note = "not a kernel"
                notes.append(f"{v.name}/{p.name}: scalar input {by_value[0].name}: helper, not "
                             f"timed as a kernel ({note})")
                continue
            items.append(Item(f"{v.name}/{p.name}", v.name, p.name, f"kr6gen {v.name}",
                              f"bench_{v.name}_{p.cname}", p,
                              ref=None if v.name == "f64" or f64 is None or not f64.proto(p.name)
                              else f"f64/{p.name}"))
        if "floor" in st.baselines and (not v.fixed or sincos is not None):
            table = not v.fixed and has_table(v.source.read_text(), v.prefix)
            specs = {joints_spec(range(n))}
            for p in v.protos:
                if p.name in kern:
                    # the fixed-point variant: one sincos per joint (block_per_joint)
                    spec = trig_spec(kern[p.name], per_joint=v.fixed)
                    if spec:
                        specs.add(joints_spec(spec_joints(spec)) if v.fixed else spec)
            for spec in sorted(specs, key=lambda s: (-len(spec_joints(s)), -len(s), s)):
                nm = floor_name(spec)
                js = spec_joints(spec)
                what = (f"{sincos.cname} of " + ", ".join(f"q{j + 1}" for j in js)
                        if sincos else floor_what(spec) + (", the kernels' inline table"
                                                           if table else ", libm's")) \
                    + f" ({v.real})"
                n_out = 2 * len(js) if sincos else len(spec)
                items.append(Item(f"floor-{v.name}/{nm}", f"floor-{v.name}", nm, what,
                                  f"bench_floor_{v.name}_{nm}",
                                  floor_proto(v.name, v.real, nm, n_out, n, frac_q),
                                  extra={"joints": list(js),
                                         "spec": [[fn, list(a)] for fn, a in spec],
                                         "sincos": f"bench_{v.name}_{sincos.cname}"
                                         if sincos else None}))
                if table:
                    items.append(Item(f"floor-{v.name}/libm_{nm}", f"floor-{v.name}",
                                      f"libm_{nm}",
                                      f"reference only: libm's {floor_what(spec)} ({v.real})",
                                      f"bench_floor_{v.name}_libm_{nm}",
                                      floor_proto(v.name, v.real, f"libm_{nm}", n_out, n),
                                      ref=f"floor-{v.name}/{nm}",
                                      extra={"joints": list(js), "reference_only": True}))
            items.append(Item(f"noop-{v.name}/noop", f"noop-{v.name}", "noop",
                              "loop and call overhead (copies q)", f"bench_noop_{v.name}",
                              noop_proto(v.name, v.real, n, frac_q)))
    expr = []
    if f64 is not None:
        for k in ks.kernels:
            why = expression_kernel_ok(k, f64.proto(k.name))
            if why is None:
                expr.append((k, f64.proto(k.name)))
    from .benchmarks.baselines import CASADI_MODEL_KERNELS
    labels = {"casadi": "CasADi codegen", "casadi_model": "CasADi from the model",
              "sympy": "SymPy ccode"}
    for b in ("casadi", "casadi_model", "sympy"):
        if ("casadi" if b == "casadi_model" else b) in st.baselines:
            for k, p in expr:
                if b == "casadi_model" and k.name not in CASADI_MODEL_KERNELS:
                    continue
                items.append(Item(f"{b}/{k.name}", b, k.name, labels[b],
                                  f"bench_{b}_{k.name}", p, ref=f"f64/{k.name}"))
    if "pinocchio" in st.baselines and f64 is not None:
        pins = dict(pin_map(n))
        reg = f64.proto("base_regressor")
        if reg is not None:
            # Y_b is n x r: the shape from the kernel's own prototype
            pins["base_regressor"] = ("computeJointTorqueRegressor", "bench_pin_regressor",
                                      ("void", [(True, n), (True, n), (True, n),
                                                (False, _shape(reg)[1][-1][1])]))
        for kname, (alg, fn, shape) in pins.items():
            p = f64.proto(kname)
            if p is None or _shape(p) != (shape[0], list(shape[1])):
                notes.append(f"pinocchio {alg}: kr6gen f64 kernel {kname} missing or with an "
                             "unexpected signature; not compared")
                continue
            items.append(Item(f"pinocchio/{kname}", "pinocchio", kname, f"Pinocchio {alg}",
                              fn, p, ref=f"f64/{kname}", extra={"algorithm": alg}))
    return items, expr, skipped


# ---------------------------------------------------------------------------


def write_sources(build: Path, ks, variants, items, expr, st: Settings, notes, info):
    """Everything per run into build/ (except items.c, written by write_items)."""
    from .benchmarks import baselines as bl
    from .benchmarks.csrc import rename_header

    if build.exists():
        shutil.rmtree(build)
    build.mkdir(parents=True)
    groups = {}  # baseline group -> list of (src, lang, std, extra flags)
    for v in variants:
        if v.real is None:
            continue
        (build / f"rename_{v.name}.h").write_text(rename_header(v.name, v.protos))
        groups[f"kernels-{v.name}"] = [(v.source, "c", v.std,
                                        ["-include", str(build / f"rename_{v.name}.h"),
                                         "-I", str(v.dir)])]
        if "floor" in st.baselines:
            sets = [tuple((fn, tuple(a)) for fn, a in it.extra["spec"]) for it in items
                    if it.impl == f"floor-{v.name}" and not it.extra.get("reference_only")]
            if not sets:
                continue
            sincos = next((it.extra.get("sincos") for it in items
                           if it.impl == f"floor-{v.name}"), None)
            src = build / f"floor_{v.name}.c"
            src.write_text(bl.floor_source(v.name, v.real, sets, ks.model.n, sincos,
                                           table=bl.has_table(v.source.read_text(), v.prefix)))
            groups[f"floor-{v.name}"] = [(src, "c", "c99", ["-I", str(BENCH_DIR)])]
    if "casadi" in st.baselines and expr:
        try:
            info["casadi"] = bl.casadi_sources(expr, build)
            notes.extend(info["casadi"].get("notes", []))
            groups["casadi"] = [(build / "kr6_casadi.c", "c", "c99", []),
                                (build / "kr6_casadi_wrap.c", "c", "c99", [])]
        except Exception as e:  # noqa: BLE001 - a baseline must not stop the run
            info["casadi"] = {"available": False, "reason": f"code generation failed: {e}"}
        try:
            info["casadi_model"] = bl.casadi_model_sources(expr, ks.model, build)
            notes.extend(info["casadi_model"].get("notes", []))
            groups["casadi_model"] = [(build / "kr6_casadi_model.c", "c", "c99", []),
                                      (build / "kr6_casadi_model_wrap.c", "c", "c99", [])]
        except Exception as e:  # noqa: BLE001 - a baseline must not stop the run
            info["casadi_model"] = {"available": False,
                                    "reason": f"code generation failed: {e}"}
    if "sympy" in st.baselines and expr:
        info["sympy"] = bl.sympy_source(expr, build)
        groups["sympy"] = [(build / "sympy_ccode.c", "c", "c99", [])]
    if "pinocchio" in st.baselines and any(it.impl == "pinocchio" for it in items):
        from .benchmarks import pin_arm
        from .benchmarks.build import find_pinocchio

        setup = find_pinocchio()
        info["pinocchio"] = {"available": setup.available, "reason": setup.reason,
                             "version": setup.version, "include": setup.include,
                             "eigen": setup.eigen}
        try:
            arm = pin_arm.parse(ks.model, st.out)
        except (pin_arm.PinArmError, OSError, RuntimeError, ValueError) as e:
            info["pinocchio"].update(available=False, reason=f"Pinocchio's model: {e}")
        else:
            info["pinocchio"].update(pin_arm.describe(arm))
            (build / "pin_model.c").write_text(pin_arm.data_source(arm)
                                               + pin_regressor_source(ks))
        if info["pinocchio"]["available"]:
            flags = []
            for inc in setup.include + [setup.eigen]:
                flags += ["-isystem", inc]
            groups["pinocchio"] = [(BENCH_DIR / "pinocchio_arm.cpp", "c++", None, flags),
                                   (build / "pin_model.c", "c", "c99", [])]
            info["pinocchio_setup"] = setup
    return groups


def pin_regressor_source(ks) -> str:
    """pin_reg_r and pin_reg_cols for bench/pinocchio_arm.cpp's bench_pin_regressor:
    the base parameters' columns in the standard parameter vector, as the
    base_regressor kernel was generated with them (kr6gen.identify.base on the
    model's chain; r = 0 without that kernel)."""
    cols: tuple = ()
    if any(k.name == "base_regressor" for k in ks.kernels):
        from .derive.serial import serial_from_model
        from .identify.base import base_parameters
        from .identify.regressor import regressor

        ser = ks.serial if ks.serial is not None else serial_from_model(ks.model)
        cols = base_parameters(regressor(ser, drive=True)).base
    return ("/* the base regressor's columns (kr6gen.identify.base), written by kr6gen/bench.py */\n"
            f"const int pin_reg_r = {len(cols)};\n"
            "const int pin_reg_cols[] = {" + ", ".join(str(c) for c in (cols or (-1,)))
            + "};\n")


def compile_all(build: Path, groups: dict, st: Settings, tc, info, notes) -> dict:
    """Objects per opt level and group; drops groups that fail to compile."""
    from .benchmarks.build import COMMON, CXX_STD, OPT_LEVELS, PIN_DEFINES, Job, cache_key, \
        run_jobs

    jobs, owner = [], {}
    for opt in st.opts:
        od = build / opt
        od.mkdir(exist_ok=True)
        for g, srcs in groups.items():
            for src, lang, std, extra in srcs:
                obj = od / f"{g}__{src.stem}.o"
                if lang == "c":
                    cmd = [tc.cc, f"-std={std}", *OPT_LEVELS[opt], *COMMON, *extra, "-c",
                           str(src), "-o", str(obj)]
                    key = None
                else:
                    cmd = [tc.cxx, CXX_STD, *OPT_LEVELS[opt], *COMMON, *PIN_DEFINES, *extra,
                           "-c", str(src), "-o", str(obj)]
                    setup = info["pinocchio_setup"]
                    flags = " ".join(cmd[:-4]).replace(str(build), "<build>")
                    # the arm is data (pin_model.c): one compile serves every arm
                    key = cache_key(src.read_text(), "", flags, tc.cxx_version,
                                    setup.version, setup.eigen)
                jobs.append(Job(src, obj, cmd, key))
                owner[obj] = (opt, g)
    if any(j.cache_key for j in jobs):
        _log("  Pinocchio is compiled header-only with the benchmark flags "
             "(about 2 min per optimisation level the first time; cached after)")
    res = run_jobs(jobs, cache_dir(), workers=3, log=_log)
    failed = {}
    for obj, err in res.items():
        if err:
            failed.setdefault(owner[obj][1], err)
    for g, err in failed.items():
        notes.append(f"{g}: does not compile, left out")
        b = g if g in ("casadi", "casadi_model", "sympy", "pinocchio") else None
        if b:
            info.setdefault(b, {})
            info[b]["available"] = False
            info[b]["reason"] = "compile failed: " + err.strip().splitlines()[-1][:300]
        _log(f"  {g}: compile failed:\n{err[-1500:]}")
    objs = {opt: [] for opt in st.opts}
    for obj, (opt, g) in owner.items():
        if g not in failed:
            objs[opt].append(obj)
    return {"objects": objs, "failed": set(failed)}


def link_all(build: Path, objs: dict, items, checks, stats_src, pin_init, st, tc, model):
    from .benchmarks.build import COMMON, LDFLAGS, OPT_LEVELS, run_jobs, Job
    from .benchmarks.csrc import items_source

    (build / "items.c").write_text(items_source(items, checks, stats_src, pin_init, model))
    jobs = []
    for opt in st.opts:
        od = build / opt
        for src in (build / "items.c", BENCH_DIR / "driver.c", build / "bench_data.c"):
            obj = od / f"harness__{src.stem}.o"
            jobs.append(Job(src, obj, [tc.cc, "-std=c99", *OPT_LEVELS[opt], *COMMON,
                                       "-I", str(BENCH_DIR), "-I", str(build), "-c", str(src),
                                       "-o", str(obj)]))
    res = run_jobs(jobs, cache_dir(), workers=2, log=_log)
    errs = [e for e in res.values() if e]
    if errs:
        raise RuntimeError("the harness does not compile:\n" + errs[0])
    bins = {}
    for opt in st.opts:
        od = build / opt
        exe = od / "bench"
        linker = tc.cxx if pin_init else tc.cc
        cmd = [linker, *OPT_LEVELS[opt], *[str(o) for o in objs[opt]],
               *[str(od / f"harness__{s}.o") for s in ("items", "driver", "bench_data")],
               "-o", str(exe), *LDFLAGS, "-lm"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"link failed: {' '.join(cmd)}\n{r.stderr[-3000:]}")
        bins[opt] = exe
    return bins


# ---------------------------------------------------------------------------


def run(args) -> int:
    from .benchmarks import measure
    from .benchmarks.build import COMMON, CXX_STD, LDFLAGS, OPT_LEVELS, PIN_DEFINES, Toolchain
    from .benchmarks.csrc import data_sources, stats_fn
    from .benchmarks.discover import find_variants
    from .benchmarks.inputs import NIN, NEWTON_TOL, WARM_START_DEG, make_inputs
    from .benchmarks.report import summarize_results, write_chart, write_markdown, \
        print_tables
    from .generate import diff_tree
    from .model import load_model

    if args.from_json:
        doc = json.loads(Path(args.from_json).read_text())
        if args.scaling_json:
            doc["scaling"] = json.loads(Path(args.scaling_json).read_text())
        from .paths import default_dir

        report = Path(args.report) if args.report else default_dir("BENCHMARKS.md")
        chart = Path(args.chart) if args.chart else default_dir("docs/bench.png")
        doc["chart"] = os.path.relpath(chart.resolve(), report.resolve().parent)
        print_tables(doc)
        if not args.no_report:
            write_markdown(doc, report)
            why = write_chart(doc, chart)
            _log(f"kr6gen bench: wrote {report}" + (f"; no chart: {why}" if why else
                                                    f" and {chart}"))
        return 0
    if not (BENCH_DIR / "driver.c").is_file():
        _log(f"kr6gen bench: {BENCH_DIR / 'driver.c'} not found: the benchmark runs from a "
             "checkout of the kr6gen repository (pip install -e . there)")
        return 2
    st = settings(args)
    t_start = time.perf_counter()
    machine = machine_info()
    st.out.mkdir(parents=True, exist_ok=True)
    build = st.out / "build"
    notes: list[str] = []
    info: dict = {}

    model = load_model(args.model)
    if args.model is not None and not args.quick and not args.no_report:
        # another arm's full run: its own report and chart beside the KR 6's
        if not args.report:
            st.report = REPO / f"BENCHMARKS_{model.prefix.upper()}.md"
        if not args.chart:
            st.chart = REPO / "docs" / f"bench_{model.prefix}.png"
    measured = None
    own = st.generated is None and args.model is not None
    if st.generated is None and not own:
        st.generated = (REPO / "generated").resolve()
    if own or not st.quick:
        # generation in a child process of its own, as /usr/bin/time measures it;
        # for --model it is also the folder the benchmark times
        from .benchmarks.generation import measure_generation

        gdir = st.out / ("generated" if own else "generation")
        if gdir.exists():
            shutil.rmtree(gdir)
        _log(f"kr6gen bench: generating {model.name} in a child process (measured) ...")
        measured = measure_generation(None if args.model is None else args.model, gdir)
        _log(f"  {measured['seconds']:.1f} s, peak {measured['max_rss_bytes'] / 1e9:.2f} GB"
             + (f"; {measured['error']}" if measured.get("error") else ""))
        if measured.get("golden_error"):
            notes.append(f"generation: the golden vectors were not computed "
                         f"({measured['golden_error']}); the kernels and manifest.json were "
                         f"written, and the generation's time and memory are without them")
        if own:
            if measured.get("error"):
                _log(f"kr6gen bench: the generation failed: {measured['error']}")
                return 1
            st.generated = gdir
    _log(f"kr6gen bench: {model.name}; timing {st.generated}")
    key = (str(model.path), model.source_text, not own)
    if st.quick and key in _QUICK_GENERATION:
        # --quick: a second run in one process (the tests) reuses the first's
        # derivation, and says so; a full run always derives and times it afresh
        ks, files, gen = _QUICK_GENERATION[key]
        gen = dict(gen)
        notes.append("generation: derived once in this process by an earlier --quick run; "
                     "its timings are that run's")
    else:
        ks, files, gen = generation(model, notes, render=not own)
        if st.quick:
            _QUICK_GENERATION[key] = (ks, files, gen)
    gen["measured"] = measured
    matches = None if files is None else not diff_tree(st.generated, files)
    if matches is False:
        notes.append(f"{st.generated} differs from a fresh generation: timings are of the "
                     "files in it, op counts of the fresh generation")
    ne = sympy_ne_baseline(model, st, notes)
    variants = find_variants(st.generated, model.prefix, notes)
    if not variants:
        _log(f"kr6gen bench: no variant with {model.prefix}.h/.c in {st.generated}")
        return 1
    if not any(v.name == "f64" for v in variants):
        notes.append("no f64 variant: no ratios, no baselines")
    ops = op_counts(ks, variants)
    tc = Toolchain.detect()

    items, expr, skipped = make_items(ks, variants, st, notes)
    data, dnotes = make_inputs(model)
    notes += dnotes
    for b in ("casadi", "casadi_model", "sympy", "pinocchio", "floor"):
        chosen = ("casadi" if b == "casadi_model" else b) in st.baselines
        info.setdefault(b, {"available": chosen,
                            "reason": "" if chosen else
                            ("left out by --quick (pass --with-pinocchio)"
                             if b == "pinocchio" and args.quick and "pinocchio" not in args.skip
                             else "left out by --skip")})
    _log(f"  {len(variants)} variant(s) ({', '.join(v.name for v in variants)}), "
         f"{len(items)} items; building at {', '.join(st.opts)}")
    groups = write_sources(build, ks, variants, items, expr, st, notes, info)
    for b in ("casadi", "casadi_model", "sympy"):
        info[b]["available"] = b in groups
        if b not in groups and not info[b].get("reason"):
            info[b]["reason"] = "no f64 expression kernels to compare with"
        if b in groups and b != "sympy":
            # a kernel the baseline left out (see its notes) has no wrapper to link
            built = set(info[b].get("kernels", {}))
            items = [it for it in items if it.impl != b or it.kernel in built]
    if "pinocchio" in info and not info["pinocchio"].get("available", False):
        if "pinocchio" in st.baselines:
            notes.append(f"pinocchio: {info['pinocchio'].get('reason')}; not compared")
            _log(f"  pinocchio: {info['pinocchio'].get('reason')}; going on without it")
    comp = compile_all(build, groups, st, tc, info, notes)
    failed = comp["failed"]

    def group_of(it):
        if it.impl in ("casadi", "casadi_model", "sympy", "pinocchio"):
            return it.impl
        if it.impl.startswith(("floor-", "noop-")):
            return "floor-" + it.impl.split("-", 1)[1]
        return f"kernels-{it.impl}"

    items = [it for it in items if group_of(it) in groups and group_of(it) not in failed]
    by_id = {it.id: it for it in items}
    checks = [(it, by_id[it.ref]) for it in items if it.ref and it.ref in by_id]
    stats_src = []
    for v in variants:
        if v.real is None or v.fixed or f"kernels-{v.name}" in failed:
            continue
        fk = by_id.get("f64/fk_position")
        stats_src.append(stats_fn(v.name, {p.name: p for p in v.protos}, fk, model))
    h, c, dn = data_sources(items, data)
    notes += dn
    (build / "bench_data.h").write_text(h)
    (build / "bench_data.c").write_text(c)
    pin_init = "pinocchio" in groups and "pinocchio" not in failed
    bins = link_all(build, comp["objects"], items, checks, stats_src, pin_init, st, tc, model)

    # checks first: Pinocchio is timed only if it agrees with kr6gen
    verify = {opt: measure.run_verify(b) for opt, b in bins.items()}
    stats = measure.run_stats(bins[st.opts[0]])
    excluded = set()
    if pin_init:
        v0 = verify[st.opts[0]]
        agree = {it.id: v0.get(it.id, {}) for it in items if it.impl == "pinocchio"}
        info["pinocchio"]["agreement"] = {k: v.get("max_rel") for k, v in agree.items()}
        rnea = agree.get("pinocchio/inverse_dynamics", {}).get("max_rel")
        ok = rnea is not None and rnea <= PIN_TOL
        info["pinocchio"]["agrees"] = ok
        info["pinocchio"]["tolerance"] = PIN_TOL
        if not ok:
            notes.append(f"pinocchio: RNEA differs from kr6gen's inverse dynamics by {rnea} "
                         f"(relative, > {PIN_TOL}): the models differ; Pinocchio not timed")
            excluded |= {it.id for it in items if it.impl == "pinocchio"}
        reg = agree.get("pinocchio/base_regressor", {}).get("max_rel")
        if ok and reg is not None and not reg <= PIN_TOL:
            notes.append(f"pinocchio: computeJointTorqueRegressor's base columns differ from "
                         f"kr6gen's base regressor by {reg} (relative, > {PIN_TOL}): not timed")
            excluded.add("pinocchio/base_regressor")
        for k, v in agree.items():
            _log(f"  check {k} vs {v.get('ref')}: max relative difference {v.get('max_rel'):.2e}")
    timed = [it.id for it in items if it.id not in excluded]

    timing = {}
    for opt, b in bins.items():
        _log(f"  timing {len(timed)} items at {opt}: {st.reps} batches of >= "
             f"{st.batch_ns / 1e6:g} ms each, round robin")
        timing[opt] = measure.run_time(b, st.reps, st.batch_ns, timed)

    callgrind = {}
    cg_reason = measure.valgrind_available() if st.callgrind else "--no-callgrind"
    breakdowns = {}
    if cg_reason is None:
        for opt, b in bins.items():
            _log(f"  callgrind at {opt}: {st.callgrind_calls} calls per item")
            cg_file = st.out / f"callgrind.{opt}.out"
            cg_items = [it for it in items if it.id not in excluded]
            try:
                cg = measure.run_callgrind(b, st.callgrind_calls, cg_file)
            except measure.CallgrindError as e:
                cg = None
                reason = str(e)
                pin_items = [it for it in cg_items if it.impl == "pinocchio"]
                if e.unrecognised and pin_items:
                    # the C items alone, without constructing Pinocchio's model
                    cg_items = [it for it in cg_items if it.impl != "pinocchio"]
                    try:
                        cg = measure.run_callgrind(b, st.callgrind_calls, cg_file,
                                                   [it.id for it in cg_items],
                                                   env={"KR6GEN_BENCH_NO_PINOCCHIO": "1"})
                        notes.append(f"callgrind at {opt}: Pinocchio not counted: {reason}")
                    except measure.CallgrindError as e2:
                        reason = str(e2)
                if cg is None:
                    callgrind[opt] = {"error": reason}
                    notes.append(f"callgrind at {opt}: {reason}")
                    continue
            except subprocess.SubprocessError as e:
                callgrind[opt] = {"error": str(e)}
                notes.append(f"callgrind at {opt}: {e}")
                continue
            per = {}
            for it in cg_items:
                inc = measure.inclusive(cg, it.run_fn)
                per[it.id] = None if inc is None else inc / st.callgrind_calls
                bd = measure.breakdown(cg, it.func, st.callgrind_calls, caller=it.run_fn)
                breakdowns.setdefault(opt, {})[it.id] = bd
            callgrind[opt] = {"instructions_per_call": per}
    else:
        notes.append(f"instruction counts: {cg_reason}")

    # the firmware target: instructions per call on the Cortex-M4F (qemu)
    if "m4f" in st.baselines:
        from .benchmarks import m4f

        specs = sorted({tuple((fn, tuple(a)) for fn, a in it.extra["spec"]) for it in items
                        if it.impl == "floor-f64" and not it.extra.get("reference_only")})
        _log("  Cortex-M4F: cross-compiling and counting instructions on qemu (mps2-an386)")
        info["m4f"] = m4f.measure(REPO, st.generated, build, specs, ks.model.n,
                                  prefix=ks.model.prefix)
        if not info["m4f"]["available"]:
            notes.append(f"m4f: {info['m4f']['reason']}; not measured")
        for vname, r in info["m4f"].get("results", {}).items():
            if "error" in r:
                notes.append(f"m4f: {vname} not measured: {r['error']}")
    else:
        info["m4f"] = {"available": False,
                       "reason": "left out by --quick" if args.quick else "left out by --skip"}

    results = summarize_results(items, timing, callgrind, breakdowns, ops, excluded, st.opts)
    doc = {
        "schema": SCHEMA,
        "tool": "kr6gen bench",
        "quick": st.quick,
        "command": st.command,
        "date": time.strftime("%Y-%m-%d"),
        "git_head": git_head(),
        "model": {"name": model.name, "path": model.path, "prefix": model.prefix,
                  "n": model.n, "joints": [j.name for j in model.joints]},
        "machine": machine,
        "compiler": {"cc": tc.cc, "cc_version": tc.cc_version, "cxx": tc.cxx,
                     "cxx_version": tc.cxx_version},
        "flags": {"opt_levels": {o: OPT_LEVELS[o] for o in st.opts}, "common": COMMON,
                  "c_std": {v.name: v.std for v in variants}, "baselines_c_std": "c99",
                  "cxx": [CXX_STD, *PIN_DEFINES], "ldflags": LDFLAGS},
        "method": {"reps": st.reps, "batch_ms": st.batch_ns / 1e6, "input_sets": NIN,
                   "statistic": "median over batches of ns per call", "order": "round robin",
                   "callgrind_calls": st.callgrind_calls if cg_reason is None else None,
                   "valgrind": measure.valgrind_version() if cg_reason is None else None,
                   "newton": {"tol_m": NEWTON_TOL, "warm_start_deg": WARM_START_DEG,
                              "max_iter": model.newton.max_iterations}},
        "generated": {"dir": str(st.generated), "matches_fresh_generation": matches,
                      "variants": {v.name: {"sha256": v.sha256, "std": v.std, "real": v.real,
                                            "prefix": v.prefix,
                                            "kernels": [p.name for p in v.protos
                                                        if f"{v.name}/{p.name}" in by_id],
                                            "helpers": [p.name for p in v.protos
                                                        if f"{v.name}/{p.name}" not in by_id]}
                                   for v in variants},
                      "skipped": skipped},
        "generation": gen,
        "kernels": ops,
        "op_baseline": {"sympy_ne": {k: v for k, v in ne.items() if k != "kernels"},
                        "kernels": ops_vs_sympy_ne(ks, ne)},
        "baselines": {k: {kk: vv for kk, vv in v.items() if kk != "notes"}
                      for k, v in info.items() if k != "pinocchio_setup"},
        "checks": verify,
        "ik_stats": stats,
        "results": results["items"],
        "ratios": results["ratios"],
        "targets": [],
        "paper_reference": PAPER_IK,
        "notes": notes,
    }
    if args.scaling_json:
        doc["scaling"] = json.loads(Path(args.scaling_json).read_text())
    elif args.scaling:
        from .benchmarks import scaling

        _log(f"  derivation study (random chains, limit {args.scaling_limit:g} s each)")
        doc["scaling"] = scaling.study(limit=args.scaling_limit, log=_log)
    if st.report and st.chart:
        doc["chart"] = os.path.relpath(st.chart, st.report.parent)
    doc["targets"] = evaluate_targets(doc)
    doc["arm_targets"] = evaluate_targets(doc, ARM_TARGETS)
    if model.payload_range is not None:
        doc["arm_targets"] += evaluate_targets(doc, PAYLOAD_TARGETS)
    if "ik_pose_all" in ks.solved:
        doc["arm_targets"] += evaluate_targets(doc, OPW_TARGETS)
        doc["py_opw"] = py_opw_baseline(ks)
        po = doc["py_opw"]
        doc["notes"].append(
            "py-opw-kinematics on the same arm, through its Python binding: " + (
                f"all branches (Robot.reach, batches of 256) {po['py_opw_reach_ns']:.0f} ns "
                f"per pose, one pose (Robot.inverse) {po['py_opw_inverse_ns']:.0f} ns"
                if "py_opw_reach_ns" in po else po.get("py_opw", "not measured")))
        doc["notes"].append(
            "the textbook closed form in C (the paper's equations with libm's atan2, acos, "
            "sqrt, sin and cos, as the usual implementations write them: no limits, no 2 pi "
            "choice, no singular case, NaN for a branch that does not exist; "
            "kr6gen/ik/opw_bench.py TEXTBOOK), -O2, in one program with this arm's "
            "ik_pose_all (rendered standalone), their rounds interleaved: " + (
                f"{po['textbook_ns']:.1f} ns for all 8 branches against kr6gen's "
                f"{po['kr6gen_all_ns']:.1f} ns ({po['textbook_over_kr6gen']:.2f}x); "
                f"{po['textbook_finite_rows']} of its {po['textbook_rows']} rows are not NaN, "
                f"and {po['textbook_rows_matched']} of them are one of kr6gen's returned "
                "solutions (modulo 2 pi, 1e-9 rad)"
                if "textbook_ns" in po else po.get("textbook", "not measured")))
    doc["machine"]["loadavg_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    doc["elapsed_seconds"] = time.perf_counter() - t_start
    out_json = st.out / "bench.json"
    out_json.write_text(json.dumps(doc, indent=1, default=_json_default) + "\n")
    print_tables(doc)
    if st.report:
        write_markdown(doc, st.report)
        _log(f"kr6gen bench: wrote {st.report}")
    if st.chart:
        why = write_chart(doc, st.chart)
        _log(f"kr6gen bench: {'wrote ' + str(st.chart) if why is None else 'no chart: ' + why}")
    _log(f"kr6gen bench: wrote {out_json} ({doc['elapsed_seconds']:.0f} s)")
    return 0


def _json_default(o):
    if isinstance(o, Path):
        return str(o)
    if isinstance(o, set):
        return sorted(o)
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(type(o))


def _ns(doc, item_id, opt="O2"):
    r = doc["results"].get(item_id)
    if not r:
        return None
    t = r.get("ns", {}).get(opt)
    return t["median"] if t else None


def evaluate_targets(doc, targets=None) -> list[dict]:
    out = []
    for key, text, kind, ids, thr in TARGETS if targets is None else targets:
        row = {"key": key, "target": text, "threshold": thr, "opt": "O2", "value": None,
               "met": None, "detail": ""}
        if kind == "speedup":
            base, ours = _ns(doc, ids[0]), _ns(doc, ids[1])
            if base is None or ours is None:
                row["detail"] = f"not measured ({ids[0] if base is None else ids[1]} missing)"
            else:
                row["value"] = base / ours
                row["met"] = row["value"] >= thr
                row["detail"] = f"{base:.1f} ns / {ours:.1f} ns"
                # what kr6gen could reach at most with its sin and cos as they are:
                # the baseline's time over the trig floor (its arithmetic for free)
                fl = doc["results"].get(ids[1], {}).get("floor")
                fns = _ns(doc, fl) if fl else None
                if fns:
                    row["ceiling"] = base / fns
                    row["detail"] += (f"; at most {base / fns:.2f}x with the kernels' sin "
                                      f"and cos ({base:.1f} ns / floor {fns:.1f} ns)")
        elif kind == "ops":
            r = doc.get("op_baseline", {}).get("kernels", {}).get(ids[0])
            if not r or r.get("ratio") is None:
                row["detail"] = "not measured (no plain SymPy Newton-Euler for this kernel)"
            else:
                row["value"] = r["ratio"]
                row["met"] = r["ratio"] <= thr
                row["detail"] = (f"{r['kr6gen']['total']} ops / {r['sympy_ne']['total']} ops "
                                 f"(kr6gen after CSE / SymPy Newton-Euler after sympy.cse)")
        elif kind == "generation":
            g = (doc.get("generation") or {}).get("measured")
            n = doc.get("model", {}).get("n")
            if thr is None:  # the time limit depends on the number of joints
                thr = 60.0 if n is not None and n <= 6 else 180.0
                row["threshold"] = thr
            if not g or g.get("error"):
                row["detail"] = "not measured" + (f" ({g['error']})" if g else
                                                  " (a full run or --model measures it)")
            else:
                row["value"] = g[ids[0]]
                row["met"] = row["value"] <= thr
                row["detail"] = (f"{g['seconds']:.1f} s wall, {g['user_seconds']:.1f} s user"
                                 if ids[0] == "seconds" else
                                 f"{g['max_rss_bytes'] / 1e9:.2f} GB peak resident set")
                if g.get("golden_error"):
                    row["detail"] += "; without the golden vectors (not computed)"
        elif kind == "floor":
            ours = _ns(doc, ids[0])
            fl = doc["results"].get(ids[0], {}).get("floor")
            fns = _ns(doc, fl) if fl else None
            if ours is None or fns is None:
                row["detail"] = "not measured"
            else:
                row["value"] = ours / fns
                row["met"] = row["value"] <= thr
                row["detail"] = f"{ours:.1f} ns / {fns:.1f} ns ({fl})"
        else:
            ours = _ns(doc, ids[0])
            if ours is None:
                row["detail"] = "not measured"
            else:
                row["value"] = ours
                row["met"] = ours < thr
                row["detail"] = f"{ours:.1f} ns"
                if ids[0].endswith("ik_newton"):
                    s = doc["ik_stats"]
                    if "f64/ik_newton.converged" in s:
                        row["detail"] += (f"; {s['f64/ik_newton.mean_iterations']:.2f} iterations "
                                          f"per solve, {int(s['f64/ik_newton.converged'])}/"
                                          f"{int(s['f64/ik_newton.solves'])} converged")
        out.append(row)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="kr6gen bench", description=__doc__.splitlines()[0])
    add_arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
