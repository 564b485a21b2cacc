"""`kr6gen import ROBOT.urdf -o ROBOT.toml`: a URDF to an editable model file.

    kr6gen import ROBOT.urdf [--base LINK] [--tip LINK] [--gravity X Y Z]
                             [--name NAME] [--prefix P] -o ROBOT.toml [--force]

Exit codes: 0 written; 2 the URDF or the arguments cannot give a model
("kr6gen: error: <file>: <element>: <reason>"), or the output exists
without --force; 3 an internal error.  Warnings (links left out, implausible
data) go to standard error as "kr6gen: warning: <file>: <element>: <what>".
`-o -` writes the model file to standard output.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from .urdf import URDFImportError, import_urdf


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's usage errors, in kr6gen's form and exit code
        self.print_usage(sys.stderr)
        print(f"kr6gen: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser(prog: str = "kr6gen import") -> argparse.ArgumentParser:
    p = _Parser(prog=prog, description="Write an editable kr6gen model file from a URDF: the "
                                       "chain from the base link to the tip link, every number "
                                       "citing its URDF element.")
    p.add_argument("urdf", help="the URDF file")
    p.add_argument("--base", metavar="LINK", help="the base link (default: the root link)")
    p.add_argument("--tip", metavar="LINK",
                   help="the tip link, the chain's end frame (default: the deepest link below "
                        "the base; of equally deep ones the one behind the fewest movable "
                        "joints, then the first in the URDF)")
    p.add_argument("--gravity", nargs=3, type=float, metavar=("X", "Y", "Z"),
                   help="gravity in the base frame, m/s^2 (default: 0 0 -9.81)")
    p.add_argument("--name", help="the model's name (default: the URDF robot's name)")
    p.add_argument("--prefix", metavar="P",
                   help="the C identifier prefix (default: from the name)")
    p.add_argument("-o", "--output", required=True, metavar="ROBOT.toml",
                   help="the model file to write ('-': standard output)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return _run(args)
    except URDFImportError as e:
        print(f"kr6gen: error: {e}", file=sys.stderr)
        return 2
    # anything else is a bug: through `kr6gen import`, kr6gen.cli.main reports it in
    # one line (exit 3, KR6GEN_TRACEBACK=1 for the traceback)


def _run(args) -> int:
    src = Path(args.urdf)
    out = None if args.output == "-" else Path(args.output)
    if out is not None:
        if out.exists() and src.exists() and os.path.samefile(out, src):
            raise URDFImportError(out, "(output)", "is the URDF itself")
        if out.exists() and not args.force:
            raise URDFImportError(out, "(output)", "exists: --force overwrites it")
        if out.is_dir():
            raise URDFImportError(out, "(output)", "is a directory")
    im = import_urdf(src, base=args.base, tip=args.tip, gravity=args.gravity, name=args.name,
                     prefix=args.prefix)
    for w in im.warnings:
        print(f"kr6gen: warning: {src}: {w}", file=sys.stderr)
    if out is None:
        sys.stdout.write(im.text)
        sys.stdout.flush()
    else:
        _write(out, im.text)
    n = im.chain.n
    print(f"kr6gen: {'wrote ' + str(out) if out else 'model file written'}: {n} joint"
          f"{'s' if n > 1 else ''} ({', '.join(im.labels)}) from {im.base} to {im.tip}, "
          f"{len(im.warnings)} warning{'s' if len(im.warnings) != 1 else ''}",
          file=sys.stderr if out is None else sys.stdout)
    return 0


def _write(path: Path, text: str):
    """Write through a temporary file in the same directory: never half a file."""
    d = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=d)
    except OSError as e:
        raise URDFImportError(path, "(output)", f"cannot write: {e.strerror}") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # as open() would create it (mkstemp makes it 0600)
        os.replace(tmp, path)
    except OSError as e:
        Path(tmp).unlink(missing_ok=True)
        raise URDFImportError(path, "(output)", f"cannot write: {e.strerror}") from None


if __name__ == "__main__":
    sys.exit(main())
