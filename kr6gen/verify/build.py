"""Compile generated C and load it through cffi (API mode).

Each build goes to its own temporary folder under a unique module name: a
cffi extension must never be reloaded under a name already imported. The
folder is removed once the extension is loaded (the loaded library stays
mapped) or its build failed: test runs leave nothing in the temp directory.
"""

from __future__ import annotations

import importlib.util
import itertools
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import cffi

_counter = itertools.count()

STRICT = {
    "c89": ["-std=c89", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Werror"],
    "c99": ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Wdouble-promotion",
            "-Wfloat-conversion", "-Werror"],
}


def prototypes(header_text: str) -> str:
    """The function prototypes of a generated header, for cffi's cdef."""
    protos = re.findall(r"^(?:void|int) \w+\([^;]*\);$", header_text, flags=re.M)
    return "\n".join(protos)


def compile_strict(src: Path, obj: Path, std: str, opt: str = "-O2", cc: str = None,
                   extra=()) -> None:
    """Compile one generated source with the variant's strict warning flags."""
    cc = cc or os.environ.get("CC", "cc")
    cmd = [cc, opt, *STRICT[std], *extra, "-c", str(src), "-o", str(obj)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr}")


def build(src_dir: Path, prefix: str = "kr6", std: str = "c89", opt: str = "-O2",
          cc: str | None = None, extra=()):
    """Compile src_dir/<prefix>.c (with `cc`, default $CC or cc, and `extra` flags
    after the strict ones) and return the loaded cffi module (lib, ffi)."""
    src_dir = Path(src_dir).resolve()
    header = (src_dir / f"{prefix}.h").read_text()
    ffi = cffi.FFI()
    ffi.cdef(prototypes(header))
    name = f"_kr6gen_{os.getpid()}_{next(_counter)}"
    tmp = Path(tempfile.mkdtemp(prefix="kr6gen-cffi-"))
    # the kernels are compiled on their own with the strict flags of their
    # variant; the cffi wrapper (not C89) with the default ones
    obj = tmp / f"{prefix}.o"
    try:
        compile_strict(src_dir / f"{prefix}.c", obj, std=std, opt=opt, cc=cc,
                       extra=["-fPIC", *extra])
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    ffi.set_source(name, f'#include "{prefix}.h"', include_dirs=[str(src_dir)],
                   extra_objects=[str(obj)], libraries=["m"])
    mod = load_module(ffi, name, tmp)
    return mod.lib, mod.ffi


def load_module(ffi, name: str, tmp: Path):
    """Compile a cffi FFI whose source is set (API mode) in tmp and import it
    under `name`, which must be new to this process; then remove tmp (the
    caller's objects in it have been linked by then)."""
    try:
        so = ffi.compile(tmpdir=str(tmp), verbose=False)
        spec = importlib.util.spec_from_file_location(name, so)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    sys.modules[name] = mod
    return mod
