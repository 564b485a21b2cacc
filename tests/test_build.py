"""The generated C compiles warning-free with gcc and clang under each variant's
strict flags, and uses no double-precision libm function where it must not."""

from __future__ import annotations

import re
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


# -- what the sources refuse, and what they force (the build flags firmware uses) ----

ARM_CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
# a target with a fused multiply-add for the variant's type: x86-64 with FMA3, the
# Cortex-M4F (single precision only)
FMA_TARGET = {"gcc": ["-march=haswell"], "clang": ["-march=haswell"],
              "arm-none-eabi-gcc": ARM_CPU}
PACKAGE = {"gcc": "gcc", "clang": "clang", "arm-none-eabi-gcc": "gcc-arm-none-eabi"}
# fused multiply-add mnemonics: x86 vfmadd213sd, vfnmsub231ss, ...; ARM vfma.f32, vfnms.f32
FMA = re.compile(r"^\s+(vfn?m(?:add|sub)\w*|vfn?m[as]\.f\w*)", re.M)
PRAGMAS = re.compile(r"^#pragma (?:GCC optimize|float_control|clang fp|STDC FP_CONTRACT).*\n",
                     re.M)


def _cc(cc: str, src, flags, out: str = "-") -> subprocess.CompletedProcess:
    return subprocess.run([cc, *flags, "-c" if out != "-" else "-S", str(src), "-o", out],
                          capture_output=True, text=True)


def _fused(cc: str, src, flags) -> int:
    r = _cc(cc, src, flags)
    assert r.returncode == 0, r.stderr[-2000:]
    return len(FMA.findall(r.stdout))


@pytest.mark.parametrize("cc,variant", [("gcc", "f64"), ("gcc", "f32"), ("clang", "f64"),
                                        ("clang", "f32"), ("arm-none-eabi-gcc", "f32")])
def test_no_fused_multiply_add_whatever_the_mode(tmp_path, cc, variant):
    """gcc in its GNU modes (-std=gnu11, gnu17 without -std: what vendor IDEs for
    Cortex-M pass) and clang in every mode contract a*b + c into a fused
    multiply-add, which no macro announces; the bounds assume each operation
    rounded on its own. The sources turn contraction off themselves: no fused
    instruction in the object, with gcc even under -ffp-contract=fast, while the
    same source without its pragmas gets hundreds. clang's -ffp-contract=fast
    overrides every pragma (the headers say so): checked here so that the
    statement stays true."""
    need_tool(cc, PACKAGE[cc])
    src = GENERATED / variant / "kr6.c"
    flags = ["-O2", "-std=gnu11", *FMA_TARGET[cc], "-I", str(GENERATED / variant)]
    assert _fused(cc, src, flags) == 0
    if cc == "clang":
        assert _fused(cc, src, [*flags, "-ffp-contract=on"]) == 0
        assert _fused(cc, src, [*flags, "-ffp-contract=fast"]) > 100
    else:
        assert _fused(cc, src, [*flags, "-ffp-contract=fast"]) == 0
    stripped = tmp_path / "kr6.c"
    text = src.read_text()
    assert len(PRAGMAS.findall(text)) == 4
    stripped.write_text(PRAGMAS.sub("", text))
    assert _fused(cc, stripped, flags) > 100


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_f32_refuses_c89(tmp_path, cc):
    """C89's <math.h> declares no sinf, cosf, ...: the f32 source compiled as C89 got
    implicit declarations (warnings only) and a binary that crashed. It stops with
    an #error that says why."""
    need_tool(cc, cc)
    r = _cc(cc, GENERATED / "f32" / "kr6.c", ["-O2", "-std=c89"], str(tmp_path / "k.o"))
    assert r.returncode != 0
    assert "kr6_: the f32 variant is C99: compile it with -std=c99 or later" in r.stderr
    # gnu89 (gcc's old default) alike; C99 and later compile
    r = _cc(cc, GENERATED / "f32" / "kr6.c", ["-O2", "-std=gnu89"], str(tmp_path / "k.o"))
    assert r.returncode != 0 and "is C99" in r.stderr
    r = _cc(cc, GENERATED / "f32" / "kr6.c", ["-O2", "-std=c11"], str(tmp_path / "k.o"))
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("variant,flag,says", [
    ("f64", "-freciprocal-math", "compile without -ffast-math"),
    ("f32", "-freciprocal-math", "compile without -ffast-math"),
    ("f64", "-fsingle-precision-constant", "kr6_requires_ieee_double_"),
])
def test_announced_value_changing_modes_stop(tmp_path, variant, flag, says):
    """gcc announces -freciprocal-math (__RECIPROCAL_MATH__: x / y as x * (1 / y),
    two roundings) and its -fsingle-precision-constant makes 0.1 a float (sizeof):
    the sources refuse both, as they refuse -ffast-math (tests/test_trig.py)."""
    need_tool("gcc", "gcc")
    v = VARIANTS[variant]
    r = _cc("gcc", GENERATED / variant / "kr6.c", ["-O2", f"-std={v.std}", flag],
            str(tmp_path / "k.o"))
    assert r.returncode != 0
    assert says in r.stderr, r.stderr[-1500:]


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_clang_unannounced_modes_keep_the_status_checks(variant, ks, c64, c32):
    """clang defines no macro for -fno-honor-nans (alone: with -fno-honor-infinities
    it announces __FINITE_MATH_ONLY__, refused), -freciprocal-math or
    -fno-signed-zeros, which let it fold away the NaN tests behind the statuses
    and round x / y twice: the sources' float_control(precise, on) undoes them.
    Built so, non-finite inputs still give E_INPUT, and the values are the
    default build's, bit for bit."""
    import math

    import numpy as np

    from kr6gen.verify.build import build
    from kr6gen.verify.check import CKernels

    need_tool("clang", "clang")
    v = VARIANTS[variant]
    lib, ffi = build(GENERATED / variant, prefix="kr6", std=v.std, cc="clang",
                     extra=["-fno-honor-nans", "-freciprocal-math", "-fno-signed-zeros"])
    ck = CKernels(lib, ffi, v, "kr6")
    ref = c64 if variant == "f64" else c32
    q_prev = [0.1, -0.2, 0.3]
    for bad in (math.nan, math.inf, -math.inf):
        st, q = ck.ik([0.9, bad, 1.0], q_prev, 0)
        assert st == -5 and list(q) == [float(v.round(x)) for x in q_prev]
        qd = ffi.new(f"{v.ctype}[3]")
        assert ck.fn("joint_velocity")(ck.arr([0.1, bad, 0.3]), ck.arr([0.1, 0, 0]), qd) == -5
    qs = np.array([[0.3, -0.4, 1.2], [2.5, 0.1, -0.7], [-1.0, -1.5, 3.0]])
    for name in ("fk_pose", "inverse_dynamics"):
        k = next(k for k in ks.kernels if k.name == name)
        ins = [qs] + [qs * 0.5] * (len([a for a in k.args if not a.out]) - 1)
        assert np.array_equal(ck.expr(k, ins), ref.expr(k, ins))
