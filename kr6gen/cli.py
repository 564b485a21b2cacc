"""kr6gen command line: generate | check | bounds | bench | report."""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

from .fields import ModelError


def _progress(msg: str) -> None:
    print(f"  {msg}", flush=True)


def cmd_generate(args) -> int:
    from .generate import check_out, diff_tree, generate_files, write_out
    from .model import load_model

    t0 = time.perf_counter()
    model = load_model(args.model)
    if not args.check:
        check_out(args.out)  # before the derivation: refuse a folder kr6gen did not write
    print(f"kr6gen: {model.name} from {model.path}", flush=True)
    ks, files = generate_files(model, progress=_progress)
    for note in ks.notes:
        print(f"  note: {note}")
    from .fixedpoint import build_fixed

    fs = build_fixed(ks)
    for name, why in fs.skipped:
        # loud: firmware calling it will not link (the header says the same)
        print(f"  note: fixed point: {fs.prefix}{name} is not in this variant: {why}",
              file=sys.stderr)
    out = Path(args.out)
    if args.check:
        diff = diff_tree(out, files)
        if diff:
            sys.stdout.writelines(diff[:400])
            if len(diff) > 400:
                print(f"... ({len(diff) - 400} more diff lines)")
            print(f"kr6gen: {out} differs from a fresh generation; run `kr6gen generate` "
                  f"to update it", file=sys.stderr)
            return 1
        print(f"kr6gen: {out} matches a fresh generation ({len(files)} files, "
              f"{time.perf_counter() - t0:.1f} s)")
        return 0
    changed = _format_changes(out, files)
    write_out(out, files)
    for rel in sorted(files):
        print(f"  wrote {out / rel}")
    for line in changed:
        # firmware that scales by hand (not through the _FRAC macros) must follow
        print(f"  note: fixed point: {line}", file=sys.stderr)
    print(f"kr6gen: {len(ks.kernels)} kernels, {len(files)} files in "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


_FRAC = re.compile(r"^#define (\w+_FRAC) \((\d+)\)", flags=re.M)


def _format_changes(out: Path, files: dict[str, str]) -> list[str]:
    """The fixed-point formats (the header's *_FRAC macros) that this generation
    changes against the one in `out`, e.g. after a narrowed joint range."""
    rel = next((r for r in files if r.startswith("fixed/") and r.endswith(".h")), None)
    old = out / rel if rel else None
    if old is None or not old.is_file():
        return []
    try:
        before = dict(_FRAC.findall(old.read_text(encoding="utf-8", errors="replace")))
    except OSError:
        return []
    after = dict(_FRAC.findall(files[rel]))
    lines = [f"{name}: {before[name]} -> {after[name]} fraction bits"
             for name in sorted(before.keys() & after.keys()) if before[name] != after[name]]
    lines += [f"{name}: gone (no kernel of this variant has it any more)"
              for name in sorted(before.keys() - after.keys())]
    return lines


def cmd_check(args) -> int:
    from .verify.check import run_check

    return run_check(args.model, Path(args.out), progress=_progress)


def cmd_bounds(args) -> int:
    """The sound error bounds every header states, as one table."""
    from .codegen.render import domain_box
    from .codegen.variants import VARIANTS
    from .fixedpoint import fixed_bounds_table
    from .kernels import build_kernels
    from .model import load_model
    from .verify.bounds import domain_bounds
    from .verify.solve_bounds import forward_dynamics_bound

    ks = build_kernels(load_model(args.model))
    print(f"{'kernel':18} {'output':8} {'variant':7} {'format':8} bound on |value - exact| "
          "over the declared domain")
    split = {f"q[{i}]": 8 for i in range(ks.model.n)}
    for k in ks.kernels:
        out = next(a for a in k.args if a.out)
        for name, v in VARIANTS.items():
            if k.name == "forward_dynamics":
                fb = forward_dynamics_bound(ks, v).bound
                if fb is None:
                    continue
                b = max(fb)
            elif k.block is not None:
                b = max(domain_bounds(k.block, v, domain_box(ks.model), split).values())
            else:
                continue
            print(f"{k.name:18} {out.name:8} {name:7} {v.ctype:8} {b:.3e} {out.unit}")
    for kern, out, fmt, b in fixed_bounds_table(ks):
        print(f"{kern:18} {out:8} {'fixed':7} {fmt:8} {b:.3e}")
    return 0


def main(argv=None) -> int:
    from .generate import DEFAULT_OUT, OutputError

    ap = argparse.ArgumentParser(prog="kr6gen", description=(
        "Turn a robot model file into verified C kernels: kinematics, inverse kinematics "
        "and Lagrange-Euler dynamics of the KUKA KR 6 (Archila & Dutra 2008)."))
    sub = ap.add_subparsers(dest="cmd", required=True)

    g = sub.add_parser("generate", help="derive the kernels and write generated/")
    g.add_argument("--model", help="robot model file (TOML); default: the built-in KR 6")
    g.add_argument("--out", default=str(DEFAULT_OUT), help="output folder (default: %(default)s)")
    g.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 with a diff if the folder differs from a fresh "
                        "generation")
    g.set_defaults(fn=cmd_generate)

    c = sub.add_parser("check", help="compile generated/, load it through cffi and compare "
                                     "every kernel of every variant with its references")
    c.add_argument("--model", help="robot model file (TOML); default: the built-in KR 6")
    c.add_argument("--out", default=str(DEFAULT_OUT),
                   help="generated folder to check (default: %(default)s)")
    c.set_defaults(fn=cmd_check)

    bd = sub.add_parser("bounds", help="print the sound error bound of every kernel output "
                                       "in every variant over the model's domain")
    bd.add_argument("--model", help="robot model file (TOML); default: the built-in KR 6")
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

    args = ap.parse_args(argv)
    try:
        return args.fn(args)
    except (ModelError, OutputError) as e:
        print(f"kr6gen: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
