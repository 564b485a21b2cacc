"""kr6gen command line: generate | check | bench | report."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .fields import ModelError


def _progress(msg: str) -> None:
    print(f"  {msg}", flush=True)


def cmd_generate(args) -> int:
    from .generate import diff_tree, generate_files, write_tree
    from .model import load_model

    t0 = time.perf_counter()
    model = load_model(args.model)
    print(f"kr6gen: {model.name} from {model.path}", flush=True)
    ks, files = generate_files(model, progress=_progress)
    for note in ks.notes:
        print(f"  note: {note}")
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
    write_tree(out, files)
    for rel in sorted(files):
        print(f"  wrote {out / rel}")
    print(f"kr6gen: {len(ks.kernels)} kernels, {len(files)} files in "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


def cmd_check(args) -> int:
    from .verify.check import run_check

    return run_check(args.model, Path(args.out), progress=_progress)


def main(argv=None) -> int:
    from .generate import DEFAULT_OUT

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
                                     "every kernel with the interpreter")
    c.add_argument("--model", help="robot model file (TOML); default: the built-in KR 6")
    c.add_argument("--out", default=str(DEFAULT_OUT), help="generated folder to check")
    c.set_defaults(fn=cmd_check)

    args = ap.parse_args(argv)
    try:
        return args.fn(args)
    except ModelError as e:
        print(f"kr6gen: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
