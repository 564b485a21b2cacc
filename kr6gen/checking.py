"""`kr6gen check`: every file of an output folder byte for byte against a fresh
generation in memory, then every kernel of every variant compiled, loaded and
compared with its references (kr6gen.verify.check for f64 and f32,
kr6gen.fixedpoint.check for the fixed point)."""

from __future__ import annotations

from pathlib import Path

import cffi

from .codegen.variants import VARIANTS
from .verify.check import Row
from .verify.checks import check_all


def compare_files(out: Path, files: dict[str, str]) -> list[str]:
    """One line per file of `out` that is not what a fresh generation writes (missing,
    different: the first differing line, or not written for this model); empty when
    the folder is the fresh generation byte for byte."""
    from .generate import first_difference

    def show(line: str) -> str:
        line = "".join(c if c.isprintable() else c.encode("unicode_escape").decode()
                       for c in line)
        return repr(line if len(line) <= 90 else line[:86] + " ...")

    existing = set()
    if out.is_dir():
        for p in sorted(out.rglob("*")):
            if p.is_file() or p.is_symlink():
                existing.add(p.relative_to(out).as_posix())
    bad = []
    for rel in sorted(set(files) | existing):
        if rel not in existing:
            bad.append(f"{rel}: missing (a fresh generation writes it)")
            continue
        if rel not in files:
            bad.append(f"{rel}: not a file kr6gen generates for this model")
            continue
        try:
            have = (out / rel).read_bytes()
        except OSError as e:
            bad.append(f"{rel}: cannot read: {e.strerror}")
            continue
        want = files[rel].encode("utf-8")
        if have != want:
            n, a, b = first_difference(have, want)
            bad.append(f"{rel}: differs from a fresh generation at line {n}: {show(a)} "
                       f"(fresh: {show(b)})")
    return bad


def run_check(model_path, out, progress=print) -> int:
    """`kr6gen check`: every file of `out` byte for byte against a fresh generation
    in memory (what users compile is all of it: headers, sources, golden vectors,
    manifest), then each kernel of each variant compiled, loaded and compared with
    its references.  Exit status 1 on any failure."""
    from .fixedpoint.check import run_fixed_check
    from .generate import fresh_files
    from .manifest import folder_model
    from .model import load_model
    from .verify.build import build

    model = load_model(model_path)
    out = Path(out)
    failed = 0
    held = folder_model(out, model.prefix) if out.is_dir() else None
    other = held is not None and held["digest"] != model.digest
    ks, files = fresh_files(model)
    print(f"kr6gen check: {out} against {model.name} ({Path(model.path).name}, sha256 "
          f"{model.digest}...): every file byte for byte with a fresh generation, then "
          f"every kernel of every variant compiled and compared with its references")
    if other:
        print(f"files   (not compared: {out} holds the kernels of {held['name']}, model "
              f"{held['file']}, sha256 {held['digest']}...; run kr6gen check --model FILE "
              f"with the model it was generated from)")
        failed += 1
    else:
        bad = compare_files(out, files)
        for line in bad:
            print(f"files   {line}")
        if not bad:
            print(f"files   all {len(files)} files match a fresh generation byte for byte")
        failed += len(bad)
    print(f"{'variant':7} {'kernel':18} {'samples':>7} {'max error':>11}  {'ok':3} "
          f"{'err/tol':>8}  tolerance")

    def row(r: Row):
        print(f"{r.variant:7} {r.kernel:18} {r.samples:7d} {r.max_err:11.3e}  "
              f"{'yes' if r.ok else 'NO':3} {r.worst_ratio:8.3f}  {r.tol_text}")

    stated = _model_line(model)
    for name in [*VARIANTS, "fixed"]:
        src = out / name
        if not src.is_dir():
            print(f"{name:7} (not generated: {src} missing)")
            failed += 1
            continue
        header = src / f"{model.prefix}.h"
        if not header.is_file():
            print(f"{name:7} (no {header.name} in {src}: generated for another prefix than "
                  f"{model.prefix!r}? run kr6gen check --model FILE with its model)")
            failed += 1
            continue
        if stated not in header.read_text(encoding="utf-8", errors="replace"):
            print(f"{name:7} (generated from another model: {header} does not say "
                  f"\"{stated}\"; run kr6gen check --model FILE with the model it was "
                  f"generated from)")
            failed += 1
            continue
        try:
            if name == "fixed":
                failed += run_fixed_check(ks, src, row)
                continue
            v = VARIANTS[name]
            lib, ffi = build(src, prefix=model.prefix, std=v.std)
            rows = check_all(ks, v, lib, ffi)
        except (RuntimeError, ImportError, OSError, cffi.CDefError,
                cffi.VerificationError) as e:  # does not compile, load or declare
            print(f"{name:7} (check stopped: {_why(e)})")
            failed += 1
            continue
        for r in rows:
            failed += not r.ok
            row(r)
    print("kr6gen check: " + ("every file matches and all kernels agree with the "
                              "interpreter" if not failed else f"{failed} failure(s)"))
    return 1 if failed else 0


def _why(e: Exception) -> str:
    """The line of a build or load failure that says why: the compiler's first error
    (compile_strict's message is the command, then its stderr), else the first line."""
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    for ln in lines:
        if "error" in ln.lower() and not ln.startswith(("cc ", "gcc ", "clang ")):
            return ln
    return lines[0] if lines else type(e).__name__


def _model_line(model) -> str:
    """What every generated header says of the model it came from."""
    return f"sha256 {model.digest}..."
