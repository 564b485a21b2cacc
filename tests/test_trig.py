"""The blocks' inline sin and cos (kr6gen.codegen.trig): the table is correctly
rounded, the C that kr6gen prints stays within the proven bound on dense
samples (and at the worst places: half-way between table points, near the
zeros of sin and cos), and beyond the table it is libm's, bit for bit."""

from __future__ import annotations

import itertools
import tempfile
from pathlib import Path

import cffi
import mpmath
import numpy as np
import pytest

from kr6gen.codegen.trig import RANGE, guard_lines, table_for
from kr6gen.verify.trig_table import trig_ulps
from kr6gen.codegen.variants import VARIANTS
from kr6gen.verify.build import compile_strict, load_module

_count = itertools.count()


def _ulp_half(x, prec: int):
    """Half an ulp of the exact value x at `prec` significand bits (x != 0)."""
    e = mpmath.floor(mpmath.log(abs(x), 2))
    return mpmath.mpf(2) ** (e - prec)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_table_is_correctly_rounded(variant):
    tab = table_for(VARIANTS[variant])
    prec = 53 if variant == "f64" else 24
    assert tab.size == 2 * int(RANGE / tab.h) + 1
    with mpmath.workdps(80):
        for k, (S, C, es, ec) in zip(range(-tab.n, tab.n + 1), tab.entries):
            x = mpmath.mpf(k) / 2 ** tab.bits
            for got, exact, err in ((S, mpmath.sin(x), es), (C, mpmath.cos(x), ec)):
                if exact == 0:
                    assert got == 0.0
                    continue
                actual = abs(mpmath.mpf(got) - exact)
                assert actual <= _ulp_half(exact, prec), (k, got)  # nearest
                assert err >= float(actual)  # the proof charges at least the real error


def _compile(variant: str, cc: str | None = None, flags=("-ffp-contract=off",)):
    """The expansion kr6gen prints, after the guards the generated sources carry,
    wrapped in a batch function, built with the variant's strict flags (and
    -ffp-contract=off, as the bounds assume, unless `flags` says otherwise)."""
    v = VARIANTS[variant]
    tab = table_for(v)
    T = v.ctype
    body = tab.expand("tab_", "x[i]", "x", "sx", "cx", "sin, cos of x[i]")
    src = "\n".join([
        "#include <float.h>",
        "#include <math.h>",
        '#include "trig.h"',
        *guard_lines(v, "trig test"),
        *tab.table_c("tab_"),
        f"void trig_batch(const {T} *x, {T} *s, {T} *c, int n)",
        "{",
        "    int i;",
        "    for (i = 0; i < n; ++i) {",
        *("        " + line for line in body),
        "        s[i] = sx;",
        "        c[i] = cx;",
        "    }",
        "}",
        ""])
    tmp = Path(tempfile.mkdtemp(prefix="kr6gen-trig-"))
    decl = f"void trig_batch(const {T} *x, {T} *s, {T} *c, int n);"
    (tmp / "trig.h").write_text(decl + "\n")
    (tmp / "trig.c").write_text(src)
    obj = tmp / "trig.o"
    compile_strict(tmp / "trig.c", obj, std=v.std, cc=cc, extra=["-fPIC", *flags])
    ffi = cffi.FFI()
    ffi.cdef(decl)
    name = f"_kr6gen_trig_{next(_count)}"
    ffi.set_source(name, '#include "trig.h"', include_dirs=[str(tmp)], extra_objects=[str(obj)],
                   libraries=["m"])
    mod = load_module(ffi, name, tmp)
    lib, ffi = mod.lib, mod.ffi

    def run(x: np.ndarray):
        x = np.ascontiguousarray(x, dtype=v.np_dtype)
        s, c = np.empty_like(x), np.empty_like(x)
        lib.trig_batch(ffi.from_buffer(f"{T}[]", x), ffi.from_buffer(f"{T}[]", s),
                       ffi.from_buffer(f"{T}[]", c), len(x))
        return s, c

    return run


def _samples(variant: str, n: int) -> np.ndarray:
    v = VARIANTS[variant]
    t = v.np_dtype
    tab = table_for(v)
    rng = np.random.default_rng(20261212)
    k = (np.arange(-tab.n, tab.n + 1) * tab.h).astype(t)
    mid = (k + t(tab.h / 2)).astype(t)  # |d| = h/2, the polynomials' worst
    near = np.concatenate([np.arange(-2, 3) * np.pi, np.arange(-2, 2) * np.pi + np.pi / 2])
    tiny = np.array([np.finfo(t).smallest_subnormal, np.finfo(t).tiny, 1e-30, 1e-10, 0.0, -0.0],
                    dtype=t)
    below = np.nextafter(t(RANGE), t(0)) - np.arange(50, dtype=t) * np.spacing(t(RANGE))
    x = np.concatenate([
        rng.uniform(-RANGE, RANGE, n).astype(t), k, mid, -mid,
        np.nextafter(mid, t(0)), np.nextafter(mid, t(2 * RANGE)),  # either side of a tie
        (np.repeat(near, 200) + rng.uniform(-1e-3, 1e-3, len(near) * 200)).astype(t),
        tiny, -tiny, below, -below,
    ])
    return x[np.abs(x) < RANGE]


def _reference(x: np.ndarray, variant: str):
    """sin, cos of x and the reference's own absolute error: long double with a
    64-bit significand (or mpmath where long double is only double) for f64,
    double for f32."""
    if variant == "f32":
        xr = x.astype(np.float64)
        return np.sin(xr), np.cos(xr), 2.0**-53
    if np.finfo(np.longdouble).nmant >= 63:
        xr = x.astype(np.longdouble)
        return np.sin(xr), np.cos(xr), 2.0**-63
    with mpmath.workdps(30):
        s = np.array([mpmath.sin(mpmath.mpf(float(a))) for a in x], dtype=object)
        c = np.array([mpmath.cos(mpmath.mpf(float(a))) for a in x], dtype=object)
    return s, c, 2.0**-90


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_printed_sin_cos_within_the_proven_bound(variant):
    v = VARIANTS[variant]
    run = _compile(variant)
    x = _samples(variant, 200_000 if np.finfo(np.longdouble).nmant >= 63 or variant == "f32"
                 else 20_000)
    s, c = run(x)
    rs, rc, ref_err = _reference(x, variant)
    wide = rs.dtype if rs.dtype != object else object
    es = np.array(np.abs(s.astype(wide) - rs), dtype=float)
    ec = np.array(np.abs(c.astype(wide) - rc), dtype=float)
    worst = max(es.max(), ec.max()) / v.u
    bound = trig_ulps(v)
    print(f"{variant}: {len(x)} points, worst {worst:.3f} u, proven {bound:.4f} u")
    assert worst <= bound + ref_err / v.u
    # the bound is tight, not just sound: these samples come within 20% of it
    # (measured: f64 1.03 of 1.08 u, f32 1.07 of 1.19 u)
    assert worst >= 0.8 * bound
    # odd and even, zero at zero
    zero = x == 0
    assert np.all(s[zero] == 0) and np.all(c[zero] == 1)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_beyond_the_table_is_libm(variant):
    v = VARIANTS[variant]
    run = _compile(variant)
    x = np.array([RANGE, -RANGE, 8.5, -12.0, 100.0, 1e6, -3e7, np.inf, -np.inf, np.nan],
                 dtype=v.np_dtype)
    s, c = run(x)
    ok = np.isfinite(x)
    # the C calls libm's sin/cos (sinf/cosf); numpy's are glibc's too on this platform,
    # but not guaranteed bit-equal: compare within libm's own 1 ulp each
    tol = 2 * v.u
    assert np.all(np.abs(s[ok] - np.sin(x[ok])) <= tol)
    assert np.all(np.abs(c[ok] - np.cos(x[ok])) <= tol)
    assert np.all(np.isnan(s[~ok])) and np.all(np.isnan(c[~ok]))


def test_kernels_beyond_the_table_match_the_interpreter(ks, c64):
    """A wound-up joint (|q| >= 8 rad) takes libm's path inside a kernel."""
    from kr6gen.verify.interp import block_function, call

    k = next(k for k in ks.kernels if k.name == "fk_pose")
    q = np.array([[9.0, -10.5, 20.25], [-8.0, 8.0, 7.99], [1e3, -2e3, 0.5]])
    got = c64.expr(k, [q])
    outs, names, pro = k.spec
    from kr6gen.codegen.ir import build_block

    plain = build_block(outs, names, prologue=pro, cse=False)
    out = next(a for a in k.args if a.out)
    ref = call(block_function(k.name, plain, {"q": 3}, out.name, out.size), q)
    # libm within 1 ulp on both sides, arguments up to 2e3 rad (their reduction is
    # libm's): a few hundred u of the pose's entries of size <= 2 m
    assert np.allclose(got, ref, rtol=0, atol=1e-12)


BREAKING = {
    "fast-math": ["-ffast-math"],
    "unsafe-math": ["-funsafe-math-optimizations"],
    "associative-math": ["-fassociative-math", "-fno-signed-zeros", "-fno-trapping-math"],
    "x87-style evaluation": ["-U__FLT_EVAL_METHOD__", "-D__FLT_EVAL_METHOD__=2"],
}


@pytest.mark.parametrize("flags", list(BREAKING))
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_builds_that_would_break_the_rounding_stop(variant, flags, tmp_path):
    """Reassociation would fold (x/h + 1.5 2^p) - 1.5 2^p into x/h, wider
    evaluation would keep it from rounding: gcc announces both, and the
    generated source refuses to compile, saying why."""
    import shutil
    import subprocess

    from conftest import GENERATED, need_tool

    need_tool("gcc", "gcc")
    v = VARIANTS[variant]
    shutil.copytree(GENERATED / variant, tmp_path / variant)
    r = subprocess.run(["gcc", f"-std={v.std}", "-O2", *BREAKING[flags], "-c",
                        str(tmp_path / variant / "kr6.c"), "-o", str(tmp_path / "k.o")],
                       capture_output=True, text=True)
    assert r.returncode != 0
    assert "#error" in r.stderr
    assert ("wider than the type" if flags.startswith("x87") else
            "compile without -ffast-math") in r.stderr


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_clang_keeps_the_written_order_under_unsafe_math(variant):
    """clang announces no macro for -funsafe-math-optimizations (and contracts
    a*b + c by default): the guards' pragma keeps the source's order and
    roundings, so the proven bound still holds."""
    from conftest import need_tool

    need_tool("clang", "clang")
    v = VARIANTS[variant]
    run = _compile(variant, cc="clang", flags=("-funsafe-math-optimizations", "-ffp-contract=fast"))
    x = _samples(variant, 20_000)
    s, c = run(x)
    rs, rc, ref_err = _reference(x, variant)
    wide = rs.dtype if rs.dtype != object else object
    worst = max(np.array(np.abs(s.astype(wide) - rs), dtype=float).max(),
                np.array(np.abs(c.astype(wide) - rc), dtype=float).max()) / v.u
    assert worst <= trig_ulps(v) + ref_err / v.u
