"""Generation: model file -> kernels -> C files for every variant, written atomically.

A failed generation leaves the output folder exactly as it was: everything is
rendered in memory first, then written to a temporary folder beside the
target and swapped in with renames.
"""

from __future__ import annotations

import difflib
import os
import shutil
import tempfile
import time
from pathlib import Path

from .codegen.render import render
from .codegen.variants import VARIANTS
from .kernels import KernelSet, build_kernels
from .model import Model, load_model
from .paths import default_dir

DEFAULT_OUT = default_dir("generated")


def generate_files(model: Model, progress=None, variants=None) -> tuple[KernelSet, dict[str, str]]:
    """All generated files as {relative path: text}."""
    ks = build_kernels(model, progress=progress)
    files: dict[str, str] = {}
    for name in variants or (*VARIANTS, "fixed"):
        t0 = time.perf_counter()
        if name == "fixed":
            from .fixedpoint import fixed_files

            files.update(fixed_files(ks))
        else:
            for fname, text in render(ks, VARIANTS[name]).items():
                files[f"{name}/{fname}"] = text
        if progress:
            progress(f"render {name} ({time.perf_counter() - t0:.2f} s)")
    if variants is None:
        from .golden import golden_files

        t0 = time.perf_counter()
        files.update(golden_files(ks))
        if progress:
            progress(f"golden vectors for c_tests ({time.perf_counter() - t0:.2f} s)")
    return ks, files


def diff_tree(out: Path, files: dict[str, str]) -> list[str]:
    """Unified diff lines between the folder and the fresh files (empty if equal)."""
    lines: list[str] = []
    existing = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()} \
        if out.is_dir() else set()
    for rel in sorted(set(files) | existing):
        old = (out / rel).read_text(encoding="utf-8") if rel in existing else None
        new = files.get(rel)
        if old == new:
            continue
        lines += difflib.unified_diff(
            [] if old is None else old.splitlines(keepends=True),
            [] if new is None else new.splitlines(keepends=True),
            fromfile=f"{out.name}/{rel}" if old is not None else "/dev/null",
            tofile=f"fresh/{rel}" if new is not None else "/dev/null")
    return lines


def write_tree(out: Path, files: dict[str, str]) -> None:
    """Replace the folder's content by `files`: everything is written to a sibling
    folder first, then swapped in with two renames; on any failure (or Ctrl-C) the
    previous folder is put back as it was."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.new-", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    old = None
    try:
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it 0700
        for rel, text in files.items():
            p = tmp / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            with open(p, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text)
        if out.exists():
            old = out.parent / f".{out.name}.old-{os.getpid()}"
            os.replace(out, old)
        os.replace(tmp, out)
    except BaseException:
        if old is not None and not out.exists():
            os.replace(old, out)
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def generate(model_path=None, out: Path = DEFAULT_OUT, progress=None):
    model = load_model(model_path)
    ks, files = generate_files(model, progress=progress)
    write_tree(Path(out), files)
    return ks, files
