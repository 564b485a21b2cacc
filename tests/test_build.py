"""The generated C compiles warning-free with gcc and clang under each variant's
strict flags, and uses no double-precision libm function where it must not."""

from __future__ import annotations

import subprocess

import pytest

from kr6gen.codegen.variants import VARIANTS
from kr6gen.verify.build import compile_strict

from conftest import GENERATED, need_tool

DOUBLE_LIBM = {"sin", "cos", "sqrt", "atan2", "atan", "floor", "fabs", "acos"}


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_strict_build(tmp_path, cc, variant):
    need_tool(cc, cc)
    v = VARIANTS[variant]
    obj = tmp_path / "kr6.o"
    for opt in ("-O0", "-O2"):
        compile_strict(GENERATED / variant / "kr6.c", obj, std=v.std, opt=opt, cc=cc)
    syms = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True,
                          check=True).stdout.split()
    undefined = {s for s in syms if s not in ("U", "w")}
    if variant == "f32":
        assert not (undefined & DOUBLE_LIBM), undefined
    # no heap, no I/O: the kernels call libm and nothing else
    allowed = DOUBLE_LIBM | {s + "f" for s in DOUBLE_LIBM} | {"sincos", "sincosf"}
    assert undefined <= allowed, undefined - allowed


def test_no_globals_or_static_state(tmp_path):
    """Reentrancy: nothing in .data or .bss, no writable statics."""
    for variant, v in VARIANTS.items():
        obj = tmp_path / f"{variant}.o"
        compile_strict(GENERATED / variant / "kr6.c", obj, std=v.std, opt="-O2")
        out = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout
        kinds = {line.split()[-2] for line in out.splitlines() if len(line.split()) == 3}
        assert not (kinds & set("dDbBcC")), out
