"""kr6gen command line: generate | check | bounds | bench | report.

Exit status, the contract of every subcommand:

    0  success
    1  a check found a difference or a failure (generate --check, check)
    2  invalid input or environment: model file, output folder, missing optional
       dependency, bad usage; one line "kr6gen: error: <file>: <field>: <reason>"
    3  an internal error, a bug in kr6gen: one line naming the exception and
       where it was raised; KR6GEN_TRACEBACK=1 prints the traceback too

A traceback is never how the command line fails: `main` turns every exception
into one of these.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import traceback
from pathlib import Path

from . import __version__
from .fields import InputError, one_line

PACKAGE = Path(__file__).resolve().parent


class UsageError(InputError):
    """Bad command-line usage (exit status 2)."""


def _progress(msg: str) -> None:
    print(f"  {msg}", flush=True)


def _err_progress(msg: str) -> None:
    print(f"  {msg}", file=sys.stderr, flush=True)


def default_out():
    from .paths import default_dir

    return default_dir("generated")


def cmd_generate(args) -> int:
    from . import manifest as mf
    from .generate import MANIFEST, check_out, diff_tree, fresh_files, probe_writable, \
        write_out
    from .model import load_model

    t0 = time.perf_counter()
    model = load_model(args.model)
    out = Path(args.out)
    if args.check and args.against:
        raise UsageError("(command line)", "--against", "goes with a generation that "
                         "writes; --check compares and writes nothing")
    against = Path(args.against) if args.against else out
    if args.against and not against.is_dir():
        raise UsageError("(command line)", "--against", f"{against} is not a folder")
    if args.check:
        # a folder of another model: say which, instead of a diff of every line
        held = mf.folder_model(out, model.prefix) if out.is_dir() else None
        if held and held["digest"] != model.digest:
            print(f"kr6gen: {one_line(out)} holds the kernels of {one_line(held['name'])} "
                  f"(model {one_line(held['file'])}, sha256 {held['digest']}...), not of "
                  f"{model.name} (model {Path(model.path).name}, sha256 {model.digest}...): "
                  f"compare it with the model it came from, kr6gen generate --check "
                  f"--model <its model file> --out {one_line(out)}; `kr6gen generate` here "
                  f"would replace that arm's kernels", file=sys.stderr)
            return 1
    else:
        check_out(out)  # before the derivation: refuse a folder kr6gen did not write
        probe_writable(out)  # and a place that cannot be written
    previous = mf.read(against) if against.is_dir() else None
    had_files = against.is_dir() and any(against.iterdir())  # before this generation writes
    if args.against and previous is None:
        raise UsageError("(command line)", "--against", f"{against} holds no {MANIFEST} "
                         f"written by kr6gen (an output of this kr6gen, or of a later one)")
    print(f"kr6gen: {model.name} from {one_line(model.path)}", flush=True)
    _warn(model)
    ks, files = fresh_files(model, progress=_progress)
    for note in ks.notes:
        print(f"  note: {note}")
    new = json.loads(files[MANIFEST])
    for left in new["variants"]["fixed"]["left_out"]:
        # loud: firmware calling it will not link (the header says the same)
        print(f"  note: fixed point: {new['variants']['fixed']['prefix']}{left['name']} is "
              f"not in this variant: {left['reason']}", file=sys.stderr)
    counts = ", ".join(f"{v} {n}" for v, n in mf.kernel_counts(new).items())
    if args.check:
        diff = diff_tree(out, files)
        if diff:
            sys.stdout.writelines(diff[:400])
            if len(diff) > 400:
                print(f"... ({len(diff) - 400} more diff lines)")
            print(f"kr6gen: {out} differs from a fresh generation; run `kr6gen generate` "
                  f"to update it", file=sys.stderr)
            return 1
        print(f"kr6gen: {out} matches a fresh generation (kernels: {counts}; "
              f"{len(files)} files, {time.perf_counter() - t0:.1f} s)")
        return 0
    notes = write_out(out, files)
    for note in notes:
        print(f"  note: {note}", file=sys.stderr)
    for rel in sorted(files):
        print(f"  wrote {out / rel}")
    _summary(against, previous, new, had_files)
    print(f"kr6gen: kernels {counts}; {len(files)} files in "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


def _warn(model) -> None:
    """The data the model validation kept with a warning (a link kept with
    triangle_inequality = "warn", an implausible URDF value), on standard error."""
    for w in model.warnings:
        print(f"kr6gen: warning: {one_line(model.path)}: {one_line(w)}", file=sys.stderr)


def _summary(folder: Path, old: dict | None, new: dict, had_files: bool = True) -> None:
    """What this generation changed against the previous output (manifest.json);
    had_files: the folder held files before this generation (else it is new)."""
    from . import manifest as mf

    if old is None:
        if had_files:
            print(f"kr6gen: no change summary: {one_line(folder)} had no {mf.NAME} written "
                  f"by kr6gen (an older kr6gen's output)")
        return
    if old.get("format") != mf.FORMAT:
        print(f"kr6gen: no change summary: {one_line(folder / mf.NAME)} has format "
              f"{one_line(old.get('format'))}, this kr6gen writes {mf.FORMAT}")
        return
    try:
        lines = mf.changes(old, new)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as e:
        # the files are written: a previous manifest edited by hand costs only the summary
        print(f"kr6gen: no change summary: {one_line(folder / mf.NAME)} could not be read "
              f"as kr6gen writes it ({type(e).__name__}: {one_line(e)})")
        return
    if not lines:
        print(f"kr6gen: no change against the previous output in {one_line(folder)} (model "
              f"numbers, fixed-point formats and saturation limits, stated bounds, kernels)")
        return
    om = old["model"] if isinstance(old.get("model"), dict) else {}
    print(f"kr6gen: changes against the previous output in {one_line(folder)} "
          f"(model {one_line(om.get('file'))} {one_line(om.get('digest'))}... -> "
          f"{new['model']['file']} {new['model']['digest']}...):")
    for line in lines:
        print(f"  {line}")


def cmd_check(args) -> int:
    from .checking import run_check

    return run_check(args.model, Path(args.out), progress=_progress)


def cmd_bounds(args) -> int:
    """The sound error bounds every header states, as one table; progress on stderr."""
    from .model import load_model

    model = load_model(args.model)
    t0 = time.perf_counter()
    print(f"kr6gen bounds: {model.name} from {one_line(model.path)}", file=sys.stderr,
          flush=True)
    from .codegen.render import block_bounds
    from .codegen.variants import VARIANTS
    from .fixedpoint import fixed_bounds_table
    from .pipeline import build_kernels
    from .verify.solve_bounds import forward_dynamics_bound

    ks = build_kernels(model, progress=_err_progress)
    rows = []
    todo = [k for k in ks.kernels if k.block is not None or k.name == "forward_dynamics"]
    for n, k in enumerate(todo, start=1):
        out = next(a for a in k.args if a.out)
        t1 = time.perf_counter()
        for name, v in VARIANTS.items():
            if k.name == "forward_dynamics":
                fb = forward_dynamics_bound(ks, v).bound
                if fb is None:
                    continue
                b = max(fb)
            else:
                b = max(block_bounds(k, ks, v).values())
            rows.append(f"{k.name:18} {out.name:8} {name:7} {v.ctype:8} {b:.3e} {out.unit}")
        _err_progress(f"[{n}/{len(todo)}] bounds of {k.name}, "
                      f"{' and '.join(VARIANTS)} ({time.perf_counter() - t1:.2f} s)")
    t1 = time.perf_counter()
    fixed = fixed_bounds_table(ks)
    _err_progress(f"fixed point: ranges, formats and bounds ({time.perf_counter() - t1:.2f} s)")
    print(f"{'kernel':18} {'output':8} {'variant':7} {'format':8} bound on |value - exact| "
          "over the declared domain")
    for row in rows:
        print(row)
    for kern, out, fmt, b in fixed:
        print(f"{kern:18} {out:8} {'fixed':7} {fmt:8} {b:.3e}")
    print(f"kr6gen bounds: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


class Parser(argparse.ArgumentParser):
    """argparse whose usage errors are UsageError (one line, exit status 2)."""

    def error(self, message: str):
        fld, _, reason = message.partition(": ")
        if fld.startswith("argument ") and reason:
            fld = fld[len("argument "):]
        else:
            fld, reason = self.prog, message
        raise UsageError("(command line)", fld, f"{reason} (see {self.prog} --help)")


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(prog="kr6gen", description=(
        "Turn a serial arm's model (a model file, a DH table or a URDF) into verified C "
        "kernels: kinematics, inverse kinematics and dynamics, in double, float and fixed "
        "point (built in: the KUKA KR 6 of Archila & Dutra 2008)."),
        epilog="exit status: 0 success; 1 a check found a difference or a failure; "
               "2 invalid input or environment (model file, output folder, missing "
               "optional dependency, usage); 3 an internal error (KR6GEN_TRACEBACK=1 "
               "prints its traceback)")
    ap.add_argument("--version", action="version", version=f"kr6gen {__version__}")
    sub = ap.add_subparsers(dest="cmd", required=True)
    out = str(default_out())

    g = sub.add_parser("generate", help="derive the kernels and write generated/")
    g.add_argument("--model", help="robot model file (TOML) or URDF, or a built-in model's name: kr6 (the "
                   "default, the paper's 3-axis KR 6) or kr6_6axis (the KR 6 with its wrist)")
    g.add_argument("--out", default=out, help="output folder (default: %(default)s)")
    g.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 with a diff if the folder differs from a fresh "
                        "generation (or names the model it holds, if another)")
    g.add_argument("--against", metavar="OLD",
                   help="after writing, summarise what changed against the generated folder "
                        "OLD (default: the previous content of --out)")
    g.set_defaults(fn=cmd_generate)

    c = sub.add_parser("check", help="compile generated/, load it through cffi and compare "
                                     "every kernel of every variant with its references")
    c.add_argument("--model", help="robot model file (TOML) or URDF, or a built-in model's name: kr6 (the "
                   "default, the paper's 3-axis KR 6) or kr6_6axis (the KR 6 with its wrist)")
    c.add_argument("--out", default=out,
                   help="generated folder to check (default: %(default)s)")
    c.set_defaults(fn=cmd_check)

    bd = sub.add_parser("bounds", help="print the sound error bound of every kernel output "
                                       "in every variant over the model's domain")
    bd.add_argument("--model", help="robot model file (TOML) or URDF, or a built-in model's name: kr6 (the "
                   "default, the paper's 3-axis KR 6) or kr6_6axis (the KR 6 with its wrist)")
    bd.set_defaults(fn=cmd_bounds)

    b = sub.add_parser("bench", help="measure every kernel's speed, instructions and op "
                                     "counts beside CasADi's generated code, Pinocchio, "
                                     "SymPy's plain ccode and the trig floor")
    from . import bench

    bench.add_arguments(b)
    b.set_defaults(fn=bench.run)

    r = sub.add_parser("report", help="reproduce the paper's validation with the generated "
                                      "kernels: figures and REPORT.md")
    from . import report

    report.add_arguments(r)
    r.set_defaults(fn=report.run)

    # commands with parsers of their own: the rest of the command line is theirs
    # (kr6gen import --help prints its own usage)
    # commands with parsers of their own (main hands them the rest of the command line)
    for name, helptext in (
            ("import", "write an editable model file from a URDF (kr6gen import ROBOT.urdf "
                       "-o ROBOT.toml)"),
            ("identify", "identify an arm's inertial and drive parameters from measured "
                         "joint data, write an excitation trajectory (--excite), or the "
                         "identification page of the simulated KR 6 (--demo)")):
        sub.add_parser(name, help=helptext, add_help=False)
    return ap


def internal_error(e: BaseException) -> str:
    """The one line of an internal error: the exception, where kr6gen raised it
    (the innermost frame in the package), its message."""
    frames = traceback.extract_tb(e.__traceback__)
    where = None
    for fr in reversed(frames):
        try:
            rel = Path(fr.filename).resolve().relative_to(PACKAGE.parent)
        except ValueError:
            continue
        where = f"{rel.as_posix()}:{fr.lineno} in {fr.name}"
        break
    if where is None and frames:
        where = f"{Path(frames[-1].filename).name}:{frames[-1].lineno} in {frames[-1].name}"
    msg = one_line(str(e))
    if len(msg) > 300:
        msg = msg[:296] + " ..."
    return (f"kr6gen: internal error: {type(e).__name__} at {where or '?'}"
            f"{': ' + msg if msg else ''} (a bug in kr6gen: please report it; "
            f"KR6GEN_TRACEBACK=1 shows the traceback)")


DELEGATED = {"import": "kr6gen.importers.cli", "identify": "kr6gen.identify.cli"}


def main(argv=None) -> int:
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        if argv and argv[0] in DELEGATED:  # their own parsers, --help included
            import importlib

            return importlib.import_module(DELEGATED[argv[0]]).main(argv[1:])
        args = build_parser().parse_args(argv)
        return args.fn(args)
    except InputError as e:
        print(f"kr6gen: error: {one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("kr6gen: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of stdout went away (`kr6gen bounds | head`): nothing to say
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 2
    except SystemExit:
        raise  # --help, --version (exit 0)
    except BaseException as e:  # a bug: one line, the traceback on request
        if os.environ.get("KR6GEN_TRACEBACK"):
            traceback.print_exc()
        print(internal_error(e), file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
