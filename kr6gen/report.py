"""kr6gen report: the paper's validation (its Figs. 11-19) with the generated C kernels.

For every generated variant (f64, f32 and, when it exists, fixed) the kernels
are compiled and loaded through cffi and run along an oblique constant-speed
line through two singularities of the arm (kr6gen.reporting.trajectory):
closed-form and Newton IK, joint velocities from the inverse Jacobian,
accelerations by numerical differentiation, torques by inverse dynamics;
their time per point is measured in C; the PNG figures, REPORT.md and
report.json (every number of REPORT.md, with the kernel inputs of each
maximum) are written to --out.

By default the kernels are generated fresh from --model into a temporary
folder, so `--model other.toml` reports on that model's kernels;
--generated DIR uses an existing generated/ folder instead (its headers must
name the same model file hash).  A bad model file fails before anything is
written, with the file, the field and the reason.

    kr6gen report [--model FILE] [--out DIR] [--generated DIR] ...
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .fields import InputError, one_line
from .paths import default_dir, shown

DEFAULT_OUT = default_dir("docs/report")
KNOWN_ORDER = ("f64", "f32", "fixed")
TIMED = ("ik", "ik_newton", "joint_velocity", "inverse_dynamics")
STEP = ("ik", "joint_velocity", "inverse_dynamics")  # one controller period's work
USED = TIMED + ("jacobian", "fk_position")
OPT = "-O2"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", help="robot model file (TOML); default: the built-in KR 6")
    parser.add_argument("--out", default=str(DEFAULT_OUT),
                        help="output folder for REPORT.md, report.json and the PNG figures "
                             "(default: docs/report; docs/report/six_axis for a six-axis "
                             "arm with the closed-form pose IK)")
    parser.add_argument("--generated", metavar="DIR",
                        help="use the variants in this generated/ folder (it must come from "
                             "the same model file); default: generate fresh kernels for the "
                             "model into a temporary folder")
    parser.add_argument("--speed", type=float, default=0.5,
                        help="Cartesian speed along the line [m/s] (default: %(default)s)")
    parser.add_argument("--period", type=float, default=1.17e-3,
                        help="sample period [s] (default: %(default)s, the paper's Table 5)")
    parser.add_argument("--azimuth", type=float, default=30.0,
                        help="azimuth of the line's vertical plane [deg] (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=7,
                        help="timing: repeats per point, the median is kept "
                             "(default: %(default)s)")
    parser.add_argument("--inner", type=int, default=16,
                        help="timing: calls per repeat (default: %(default)s)")
    parser.set_defaults(fn=run)


# what `kr6gen report` imports beyond kr6gen's own dependencies: (module, what it
# does here); all of it comes with the package's [report] extra
NEEDS = (("matplotlib", "draws the figures"),)
INSTALL = ("pip install 'kr6gen[report]' (in a checkout of the repository: "
           "pip install -e '.[report]')")


def check_dependencies() -> None:
    """InputError (exit 2) naming the first optional dependency that cannot be
    imported and what to install: before any work (it used to fail after a minute,
    at the figures)."""
    import importlib

    for module, why in NEEDS:
        try:
            importlib.import_module(module)
        except ImportError as e:
            raise InputError("(environment)", module, (
                f"not installed ({e}); kr6gen report needs it ({why}): {INSTALL}")) from None


def check_out_dir(out: Path) -> None:
    """InputError unless the report can be written to `out`: a folder (or nothing
    yet) in a place where files can be created; before any work."""
    real = Path(os.path.realpath(out))
    if real.exists() and not real.is_dir():
        raise InputError(out, "--out", "exists and is not a folder: the report writes "
                                       "REPORT.md, report.json and its figures into a folder")
    where = real
    while not where.exists() and where != where.parent:
        where = where.parent
    if not where.is_dir():
        raise InputError(out, "--out", f"{where} is not a folder")
    try:
        fd, name = tempfile.mkstemp(prefix=".kr6gen-report-probe-", dir=where)
        os.close(fd)
        os.unlink(name)
    except OSError as e:
        raise InputError(out, "--out", f"cannot write in {where}: {e.strerror}") from None


def run(args) -> int:
    """The exit status of kr6gen's contract (kr6gen.cli): 2 for invalid input or
    environment (InputError: a model file, --out, --generated, a missing
    dependency, a bad option), with one line naming the file, the field and the
    reason; other exceptions reach kr6gen.cli's handler (exit 3)."""
    try:
        return _run(args)
    except InputError as e:
        print(f"kr6gen: error: {one_line(e)}", file=sys.stderr)
        return 2


# --------------------------------------------------------------------------
# progress


class Progress:
    def __init__(self, total: int, stream=None):
        self.total, self.k, self.t0 = total, 0, time.perf_counter()
        self.out = stream or sys.stdout
        self.tty = hasattr(self.out, "isatty") and self.out.isatty()
        self._last = None

    def stage(self, text: str) -> None:
        self.k += 1
        print(f"[{self.k}/{self.total}] {text}  ({time.perf_counter() - self.t0:.1f} s)",
              file=self.out, flush=True)

    def note(self, text: str) -> None:
        print(f"      {text}", file=self.out, flush=True)

    def bar(self, label: str, i: int, n: int) -> None:
        """Per-point progress: a bar on a terminal, quarter lines otherwise."""
        frac = (i + 1) / n
        step = int(frac * (50 if self.tty else 1))
        if (label, step) == self._last:
            return
        self._last = (label, step)
        if self.tty:
            fill = int(frac * 30)
            end = "\n" if i + 1 == n else ""
            print(f"\r      {label:28s} [{'#' * fill}{'.' * (30 - fill)}] {frac:4.0%}",
                  end=end, file=self.out, flush=True)
        elif step > 0:
            print(f"      {label}: {i + 1}/{n}", file=self.out, flush=True)


# --------------------------------------------------------------------------


@dataclass
class Context:
    """Everything the figures and the document need from one run."""
    model: object
    geo: object
    line: object
    runs: dict
    primary: str
    fk_q: np.ndarray
    fk: dict
    timing: dict
    timed_kernels: list
    machine: str
    machine_info: dict
    variants_info: dict
    generated_from: str
    model_file: str
    model_sha: str
    payload_kg: float
    command: str
    over_speed: np.ndarray = field(default=None)
    followable: np.ndarray = field(default=None)
    # the paper's and the KR 6 datasheet's numbers (Table 4) apply: the model has
    # the built-in KR 6's lengths (a new payload or inertia keeps the arm)
    kr6_arm: bool = True


def is_kr6_arm(model) -> bool:
    """The model's named lengths are the built-in KR 6's (to 1e-9 m)."""
    from .model import load_model

    builtin = load_model().lengths
    return set(model.lengths) == set(builtin) and all(
        abs(model.lengths[k] - v) <= 1e-9 for k, v in builtin.items())


def machine_info() -> dict:
    cpu = ""
    try:
        for ln in Path("/proc/cpuinfo").read_text().splitlines():
            if ln.lower().startswith("model name"):
                cpu = ln.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import platform

    cpu = cpu or platform.processor() or platform.machine()
    cc = os.environ.get("CC", "cc")
    try:
        comp = subprocess.run([cc, "--version"], capture_output=True, text=True,
                              timeout=10).stdout.splitlines()[0]
    except (OSError, IndexError, subprocess.SubprocessError):
        comp = cc
    return {"cpu": cpu, "cores": os.cpu_count(), "compiler": comp, "opt": OPT,
            "arch": platform.machine()}


def discover(gen: Path, prefix: str) -> dict[str, dict]:
    """{variant: {"present", "dir", "std", "reason"}} for the known variants and any other
    folder of gen holding <prefix>.h and <prefix>.c."""
    from .codegen.variants import VARIANTS

    names = list(KNOWN_ORDER) + [n for n in VARIANTS if n not in KNOWN_ORDER]
    if gen.is_dir():
        names += sorted(p.name for p in gen.iterdir() if p.is_dir() and p.name not in names
                        and (p / f"{prefix}.h").is_file())
    out = {}
    for n in names:
        d = gen / n
        ok = (d / f"{prefix}.h").is_file() and (d / f"{prefix}.c").is_file()
        std = VARIANTS[n].std if n in VARIANTS else "c99"  # DESIGN.md: f32 and fixed are C99
        out[n] = {"present": ok, "dir": d, "std": std,
                  "reason": "" if ok else f"{d.name}/{prefix}.h and .c not in the generated "
                                          "folder"}
    return out


def _command(args) -> str:
    parts = ["kr6gen report"]
    if args.model:
        parts.append(f"--model {args.model}")
    parts.append(f"--out {shown(args.out)}")
    if args.generated:
        parts.append(f"--generated {args.generated}")
    for k, d in (("speed", 0.5), ("period", 1.17e-3), ("azimuth", 30.0), ("repeats", 7),
                 ("inner", 16)):
        if getattr(args, k) != d:
            parts.append(f"--{k} {getattr(args, k)}")
    return " ".join(parts)


def _run(args) -> int:
    from .model import load_model
    from .symbolic.ik import ChainShapeError, match_chain

    for k in ("speed", "period"):
        v = getattr(args, k)
        if not (math.isfinite(v) and v > 0):
            raise InputError("(command line)", f"--{k}", f"must be a finite number > 0, "
                                                        f"got {v}")
    if not math.isfinite(args.azimuth):
        raise InputError("(command line)", "--azimuth", f"must be finite, got {args.azimuth}")
    for k in ("repeats", "inner"):
        if getattr(args, k) < 1:
            raise InputError("(command line)", f"--{k}", f"must be >= 1, got "
                                                        f"{getattr(args, k)}")
    t_start = time.perf_counter()
    model = load_model(args.model)  # ModelError: nothing written yet
    from .reporting import wrist_page

    det = wrist_page.six_axis(model)
    if det is not None:  # a six-axis arm with the closed-form pose IK: its own page
        return wrist_page.run_page(args, model, det, t_start, DEFAULT_OUT,
                                   sys.modules[__name__])
    check_out_dir(Path(args.out))
    if args.generated and not Path(args.generated).is_dir():
        raise InputError(args.generated, "--generated", "not a folder")
    check_dependencies()  # about a second: before a minute of work
    prog = Progress(total=8)
    prog.t0 = t_start
    try:
        geo = match_chain(model)
    except ChainShapeError as e:
        raise InputError(model.path, "chain.factors", f"the report follows a line with the "
                                                      f"closed-form IK: {e}") from None
    sha = hashlib.sha256(model.source_text.encode()).hexdigest()
    model_file = args.model or "kr6gen/robots/kr6.toml (built-in)"
    prog.stage(f"model {model.name} from {model_file}")

    with tempfile.TemporaryDirectory(prefix="kr6gen-report-") as tmp:
        tmp = Path(tmp)
        gen, generated_from = generated_folder(args, model, tmp, prog)
        found = discover(gen, model.prefix)
        if args.generated:
            _check_hash(found, model.prefix, model.digest, model_file)

        prog.stage("compiling and loading the variants through cffi")
        from .reporting.cvariant import CVariant

        cvs, info = {}, {}
        for n, d in found.items():
            if not d["present"]:
                info[n] = {"present": False, "reason": d["reason"]}
                prog.note(f"{n}: skipped ({d['reason']})")
                continue
            cv = CVariant(n, d["dir"], model.prefix, d["std"], used=USED)
            cvs[n] = cv
            info[n] = {"present": True, "title": cv.title, "std": d["std"],
                       "not_callable": cv.not_callable,
                       "sha256": {f.name: hashlib.sha256(f.read_bytes()).hexdigest()
                                  for f in (d["dir"] / f"{model.prefix}.h",
                                            d["dir"] / f"{model.prefix}.c")},
                       "tau_bound": _tau_bound(cv)}
            prog.note(f"{n}: {cv.title}, {len(cv.protos)} kernels"
                      + (f"; not callable: {cv.not_callable}" if cv.not_callable else ""))
        if not cvs:
            raise InputError(gen, "--generated", "holds no variant (f64/, f32/, fixed/ with "
                                                 f"{model.prefix}.h and {model.prefix}.c)")
        primary = next((n for n, cv in cvs.items() if cv.has("ik")), None)
        if primary is None:
            raise InputError(gen, "--generated", "no variant has a callable closed-form IK "
                                                 "kernel")

        from .reporting.trajectory import design_line, fk_errors, fk_sweep, follow, followable

        line = design_line(geo, args.speed, args.period, math.radians(args.azimuth))
        prog.stage(f"following the line: {line.n} points, {line.length:.3f} m at "
                   f"{args.speed:g} m/s")
        runs = {}
        order = [primary] + [n for n in cvs if n != primary]
        for n in order:
            runs[n] = follow(cvs[n], line, model, geo, ref=runs.get(primary),
                             tick=lambda st, i, k, n=n: prog.bar(f"{n} {st}", i, k))
        runs = {n: runs[n] for n in cvs}  # the variants' own order

        prog.stage("forward kinematics sweep (Fig. 11)")
        fk_q = fk_sweep(model)
        fk = {n: fk_errors(cv, geo, fk_q) for n, cv in cvs.items() if cv.has("fk_position")}

        prog.stage(f"timing in C: {args.repeats} repeats of {args.inner} calls per point")
        from .reporting.cvariant import Bench

        timing = {}
        for n, cv in cvs.items():
            kern = [k for k in TIMED if cv.has(k)]
            if not kern:
                continue
            timing[n] = _time_variant(Bench(cv, kern, opt=OPT), cv, runs[n], line, model,
                                      kern, args)
            prog.note(f"{n}: " + ", ".join(f"{k} {v * 1e9:.0f} ns"
                                          for k, v in timing[n]["median_s"].items()))
        timed_kernels = [k for k in TIMED + ("step",) if any(k in t["median_s"]
                                                            for t in timing.values())]

        mi = machine_info()
        ctx = Context(model=model, geo=geo, line=line, runs=runs, primary=primary, fk_q=fk_q,
                      fk=fk, timing=timing, timed_kernels=timed_kernels,
                      machine=f"{mi['cpu']}, {mi['cores']} cores", machine_info=mi,
                      variants_info=info, generated_from=generated_from,
                      model_file=model_file, model_sha=sha, command=_command(args),
                      payload_kg=float(model.payload.mass) if model.payload else 0.0,
                      kr6_arm=is_kr6_arm(model))
        ctx.over_speed, ctx.followable = followable(runs[primary], model)

        prog.stage("figures")
        from .reporting import document, figures

        stage = tmp / "out"
        stage.mkdir()
        figures.write_all(stage, ctx, tick=lambda st, i, k: prog.bar(st, i, k))
        S = document.summarize(ctx)
        (stage / "report.json").write_text(json.dumps(S, indent=1) + "\n", encoding="utf-8")
        (stage / "REPORT.md").write_text(document.markdown(S), encoding="utf-8")

        out = Path(args.out)
        publish(stage, out, prog)
    print(f"kr6gen report: {out / 'REPORT.md'} ({time.perf_counter() - prog.t0:.1f} s)",
          flush=True)
    return 0


def publish(stage: Path, out: Path, prog) -> None:
    """Every file of the staging folder into out, each replaced whole (copied beside
    it, then renamed): a failed report leaves out's files as they were."""
    prog.stage(f"writing {out}")
    out.mkdir(parents=True, exist_ok=True)
    for f in sorted(stage.iterdir()):
        part = out / f".{f.name}.part"
        shutil.copyfile(f, part)
        os.replace(part, out / f.name)
        prog.note(f"wrote {out / f.name}")


def generated_folder(args, model, tmp: Path, prog) -> tuple[Path, str]:
    """(the folder of generated kernels the report reads, how the page says where they
    came from): --generated's, or a fresh generation of the model written under tmp."""
    if args.generated:
        gen = Path(args.generated)
        if not gen.is_dir():
            raise InputError(gen, "--generated", "not a folder")
        prog.stage(f"kernels from {gen}")
        return gen, f"from the folder `{args.generated}`"
    from .generate import fresh_files, write_tree

    prog.stage("generating fresh kernels for the model")
    _, files = fresh_files(model, progress=prog.note)
    gen = tmp / "generated"
    write_tree(gen, files)
    return gen, ("generated fresh from the model by `kr6gen.generate` into a temporary "
                 "folder")


def _check_hash(found: dict, prefix: str, digest: str, model_file: str) -> None:
    """Each present variant's header names the model it came from (Model.digest)."""
    for n, d in found.items():
        if not d["present"]:
            continue
        h = (d["dir"] / f"{prefix}.h").read_text(encoding="utf-8")
        m = re.search(r"sha256 ([0-9a-f]{16})", h)
        if m and m.group(1) != digest:
            raise InputError(d["dir"] / (prefix + ".h"), "--generated",
                             f"was generated from a model file with sha256 {m.group(1)}..., "
                             f"not {model_file} ({digest}...): regenerate it or drop "
                             f"--generated")


def _tau_bound(cv) -> list | None:
    """The header's |error| bound of each inverse-dynamics output, if it states them."""
    if not cv.has("inverse_dynamics"):
        return None
    b = re.findall(r"tau\[(\d)\][^|]*\|err\| <= ([0-9.eE+-]+)", cv.protos["inverse_dynamics"].doc)
    return [float(v) for _, v in sorted(b)] if len(b) == 3 else None


def _time_variant(bench, cv, run, line, model, kern, args) -> dict:
    n = line.n
    inputs = {
        "ik": {"p": line.p, "q_prev": run.q_prev, "branch": run.branch},
        "ik_newton": {"target": line.p, "q_init": run.q_init,
                      "tol": np.full(n, run.tol_nt if run.tol_nt else 0.0),
                      "max_iter": np.full(n, model.newton.max_iterations)},
        "joint_velocity": {"q": run.q, "v": np.tile(line.v, (n, 1))},
        "inverse_dynamics": {"q": run.q, "qd": run.qd, "qdd": run.qdd},
    }
    per = {}
    for k in kern:
        names = [a.name for a in bench.inputs[k]]
        given = inputs[k]
        if sorted(names) != sorted(given):
            continue  # a kernel whose arguments differ from the header this report knows
        per[k] = bench.time(k, given, args.inner, args.repeats)
    if all(k in per for k in STEP):
        per["step"] = sum(per[k] for k in STEP)
    return {"per_point_s": per, "median_s": {k: float(np.median(v)) for k, v in per.items()},
            "method": (f"a C loop around each call, timed with clock_gettime(CLOCK_MONOTONIC): "
                       f"per point the median over {args.repeats} repeats of {args.inner} "
                       f"calls on that point's inputs (Newton warm-started from its previous "
                       f"solution, as along the line)")}
