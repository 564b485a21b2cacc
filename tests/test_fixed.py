"""The fixed-point variant (issue 5): formats, range analysis, sound and tight bounds, no UB.

Every kernel the variant generates is compiled with the strict flags, loaded
through cffi and compared with an exact (mpmath, 40 digits) evaluation of its
Block at the exactly represented inputs, on fixed-seed random points of the
declared domain, its corners and the singular configurations:
measured max error <= the generator's bound, and bound <= 100 x measured max.
It is also held against the f64 variant within the sum of both bounds.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from kr6gen.codegen.variants import F64
from kr6gen.fixedpoint import FixedDomain, build_fixed, fixed_bounds_table, \
    fixed_files
from kr6gen.fixedpoint.verify import call_ik, domain_points, measure
from kr6gen.verify.bounds import evaluate_block

from conftest import need_tool

ROOT = Path(__file__).resolve().parents[1]
FUZZ = ROOT / "c_tests" / "fuzz" / "fuzz_fixed.c"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Werror"]
N_RANDOM = 300


@pytest.fixture(scope="module")
def measured(ks, fs, flib):
    """{kernel: (inputs, max error per output, statuses, outputs)} over the test points."""
    kmap = {k.name: k for k in ks.kernels}
    out = {}
    for fk in fs.kernels:
        if fk.name not in EXPRESSION_KERNELS:
            continue
        pts = domain_points(ks, fk, N_RANDOM)
        err, st, got = measure(kmap[fk.name], fk, flib, pts)
        out[fk.name] = (pts, err, st, got)
    return out


def out_arg(fk):
    return next(a for a in fk.args if a.out)


# -- what is generated ---------------------------------------------------------

EXPRESSION_KERNELS = ["fk_pose", "fk_position", "jacobian", "geometric_jacobian", "mass_matrix",
                      "coriolis_matrices",
                      "coriolis", "gravity", "inverse_dynamics", "energy"]


PROCEDURAL_KERNELS = ["ik", "ik_newton", "forward_dynamics", "joint_velocity"]


def test_every_expression_kernel_is_generated(fs):
    names = [k.name for k in fs.kernels]
    assert [n for n in names if n not in PROCEDURAL_KERNELS] == EXPRESSION_KERNELS
    assert set(PROCEDURAL_KERNELS) <= set(names)


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_strict_flags_and_no_float(src, cc, tmp_path):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not installed")
    obj = tmp_path / "kr6.o"
    r = subprocess.run([cc, "-O2", *STRICT, "-c", str(src / "kr6.c"), "-o", str(obj)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True).stdout
    assert undefined.split() == [], f"references outside symbols: {undefined}"
    for name in ("kr6.c", "kr6.h"):
        text = (src / name).read_text()
        assert not re.search(r"\b(float|double|math\.h)\b", text), name
        # freestanding headers only (<stdlib.h>'s abort() under KR6X_CHECK_RANGE alone)
        assert re.findall(r"#include <([^>]+)>", text) in (
            ["stdint.h"], ["stddef.h", "stdint.h", "stdlib.h"]), name


def test_header_documents_formats_and_bounds(src, fs):
    h = (src / "kr6.h").read_text()
    for k in fs.kernels:
        if k.name not in EXPRESSION_KERNELS:
            continue
        block = h[h.index(f"/* kr6x_{k.name}: "):]
        block = block[:block.index("*/")]
        for a in k.args:
            assert f"{a.name}" in block and a.qname in block
        oa = out_arg(k)
        for i, b in enumerate(oa.bounds):
            assert f"{oa.name}[{i}] {oa.qname}: |err| <= {b:.3e}" in block
        assert "cost:" in block and "returns KR6X_OK, KR6X_CLAMPED" in block
    assert "radians in Q form, not binary" in h


def test_bounds_table(ks, fs):
    rows = fixed_bounds_table(ks)
    assert rows[0][0] == "sincos"
    # kr6x_atan2 comes with the closed-form IK, and its bound with it
    has_ik = any(k.name == "ik" for k in fs.kernels)
    assert (rows[1] == ("atan2", "angle", "Q2.29", fs.atan2.bound)) == has_ik
    n = sum(len(a.bounds) for k in fs.kernels for a in k.args if a.out)
    n += sum("guarantee" in k.extra for k in fs.kernels)  # ik_newton: one residual bound
    assert len(rows) == n + 1 + has_ik
    for kernel, output, fmt, bound in rows:
        assert re.fullmatch(r"Q\d+\.\d+", fmt) and math.isfinite(bound) and bound >= 0


def test_formats_from_the_domain(fs, ks):
    m = ks.model
    k = next(k for k in fs.kernels if k.name == "inverse_dynamics")
    fmt = {a.name: a for a in k.args}
    # q: |q| <= 3.79 rad -> 2 integer bits; qd <= 2.72 rad/s -> 2; qdd <= 5.24 -> 3
    assert (fmt["q"].f, fmt["qd"].f, fmt["qdd"].f) == (29, 29, 28)
    for i, j in enumerate(m.joints):
        assert fmt["q"].lo_int[i] / 2 ** 29 >= j.lower and fmt["q"].hi_int[i] / 2 ** 29 <= j.upper
        assert j.upper - fmt["q"].hi_int[i] / 2 ** 29 < 2 ** -29


# -- sin and cos ---------------------------------------------------------------------

def test_sincos_bound_sound_and_tight(flib, fs):
    sc = fs.sincos
    rng = np.random.default_rng(1)
    a = np.concatenate([
        rng.integers(-2 ** 31, 2 ** 31, size=40000),  # every int32 is allowed
        np.arange(-2 ** 31, -2 ** 31 + 200), np.arange(2 ** 31 - 200, 2 ** 31),
        np.round(np.arange(-8, 9) * (math.pi / 4) * 2 ** sc.fa).astype(np.int64),  # octants
        np.arange(-3000, 3000)])
    a = np.clip(a, -2 ** 31, 2 ** 31 - 1)
    s, c = flib.sincos(a)
    x = a.astype(np.float64) * 2.0 ** -sc.fa
    # double sin/cos of |x| <= 4: error <= 2^-52, negligible against the bound
    es = np.abs(s * 2.0 ** -30 - np.sin(x))
    ec = np.abs(c * 2.0 ** -30 - np.cos(x))
    worst = max(es.max(), ec.max())
    assert worst <= sc.bound - 1e-15
    assert sc.bound <= 100 * worst
    # proof terms: reduction, Taylor remainder, rounding of the evaluation
    assert sc.parts["taylor_and_coefficients"] < 1e-11
    assert sc.parts["rmax"] < 0.7855


# -- expression kernels: bounds ----------------------------------------------------

@pytest.mark.parametrize("name", EXPRESSION_KERNELS)
def test_measured_error_within_bound(name, fs, measured):
    fk = next(k for k in fs.kernels if k.name == name)
    pts, err, st, _ = measured[name]
    b = np.array(out_arg(fk).bounds)
    assert (st == 0).all(), "in-domain inputs must return KR6X_OK"
    assert len(pts[0]) >= N_RANDOM + 27
    bad = [(i, err[i], b[i]) for i in range(len(b)) if not err[i] <= b[i]]
    assert not bad, f"{name}: measured error above the bound: {bad}"


@pytest.mark.parametrize("name", EXPRESSION_KERNELS)
def test_bound_not_vacuous(name, fs, measured):
    fk = next(k for k in fs.kernels if k.name == name)
    _, err, _, _ = measured[name]
    b = np.array(out_arg(fk).bounds)
    for i in range(len(b)):
        if b[i] == 0.0:
            assert err[i] == 0.0  # an exact output (a zero entry) is exact
        else:
            assert b[i] <= 100 * err[i], f"{name}[{i}]: bound {b[i]:.3e} vs measured {err[i]:.3e}"


def test_targets(fs):
    b = {k.name: out_arg(k).bounds for k in fs.kernels}
    assert max(b["fk_position"]) <= 1e-6  # 1 micrometre
    assert max(b["fk_pose"][3::4]) <= 1e-6
    assert max(b["inverse_dynamics"]) <= 0.01  # N m
    assert max(b["gravity"] + b["coriolis"]) <= 0.01


@pytest.mark.parametrize("name", ["fk_pose", "jacobian", "mass_matrix", "inverse_dynamics"])
def test_against_f64(name, ks, fs, measured, f64lib):
    """|fixed - f64| <= fixed bound + 1.01 f64 running bound, sample by sample."""
    lib, ffi = f64lib
    k = next(k for k in ks.kernels if k.name == name)
    fk = next(k for k in fs.kernels if k.name == name)
    pts, _, _, got = measured[name]
    ins = [a for a in fk.args if not a.out]
    oa = out_arg(fk)
    xs = [p * 2.0 ** -a.f for p, a in zip(pts, ins)]  # exact in double (<= 31 bits)
    fn = getattr(lib, f"kr6_{name}")
    buf = ffi.new(f"double[{oa.size}]")
    ref = np.empty(got.shape)
    for i in range(got.shape[0]):
        fn(*[ffi.new(f"double[{a.size}]", [float(v) for v in x[i]]) for a, x in zip(ins, xs)],
           buf)
        ref[i] = list(buf)
    env = {f"{a.name}[{j}]": x[:, j] for a, x in zip(ins, xs) for j in range(a.size)}
    bf = evaluate_block(k.block, F64, env, dtype=np.float64)
    tol = np.stack([np.broadcast_to(1.01 * bf[t][1], (got.shape[0],)) for t, _ in
                    k.block.outputs], axis=1) + np.array(oa.bounds)
    diff = np.abs(got * 2.0 ** -oa.f - ref)
    assert (diff <= tol).all()


# -- outside the domain ----------------------------------------------------------------

@pytest.mark.parametrize("name", ["fk_pose", "mass_matrix", "inverse_dynamics", "energy"])
def test_out_of_domain_saturates(name, fs, flib):
    fk = next(k for k in fs.kernels if k.name == name)
    ins = [a for a in fk.args if not a.out]
    rng = np.random.default_rng(3)
    n = 150
    raw = [rng.integers(-2 ** 31, 2 ** 31, size=(n, a.size)) for a in ins]
    for r in raw:
        r[:4] = [[-2 ** 31] * r.shape[1], [2 ** 31 - 1] * r.shape[1], [0] * r.shape[1],
                 [-1] * r.shape[1]]
    clamped = [np.clip(r, a.lo_int, a.hi_int) for r, a in zip(raw, ins)]
    outside = np.any(np.hstack([r != c for r, c in zip(raw, clamped)]), axis=1)
    assert outside.sum() > n // 2
    got, st = flib.call_expr(name, raw)
    ref, st2 = flib.call_expr(name, clamped)
    assert (st == np.where(outside, 16, 0)).all()
    assert (st2 == 0).all()
    assert (got == ref).all(), "out-of-domain results are those at the saturated inputs"


def test_ubsan_and_range_checks(src, tmp_path):
    """Every kernel under -fsanitize=undefined with the int64->int32 narrowing checked."""
    exe = tmp_path / "ub"
    cmd = ["gcc", "-O1", "-g", *STRICT, "-fsanitize=undefined", "-fno-sanitize-recover=all",
           "-DKR6X_CHECK_RANGE", "-DKR6X_FUZZ_STANDALONE", f"-I{src}", str(FUZZ),
           str(src / "kr6.c"), "-o", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(exe), "100000"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "runtime error" not in r.stderr, r.stderr


# -- range analysis failures and the domain -------------------------------------------

def test_overflow_skips_the_kernel_naming_it_and_the_temporary(ks, tmp_path):
    """A domain one kernel's integers cannot hold (speeds of 3e4 rad/s): that kernel is
    left out of the variant with the analysis's reason (kernel and temporary named),
    in FixedSet.skipped and in the header; the kernels that fit are still generated."""
    dom = FixedDomain.from_model(ks.model)
    huge = FixedDomain(q=dom.q, qd=(3e4, 3e4, 3e4), qdd=dom.qdd)
    fh = build_fixed(ks, huge)
    reasons = dict(fh.skipped)
    hit = [n for n in ("coriolis", "inverse_dynamics", "energy") if n in reasons]
    assert hit, fh.skipped
    for name in hit:
        assert re.search(rf"kernel {name}", reasons[name]), reasons[name]
        assert re.search(r"(temporary|output) \w+ (needs more than 32 bits|\(\|value\|)",
                         reasons[name]), reasons[name]
    made = {k.name for k in fh.kernels}
    assert not made & set(reasons)
    # the kinematics do not read qd: untouched by the huge speeds
    assert {"fk_pose", "fk_position", "jacobian", "mass_matrix", "gravity"} <= made
    files = fixed_files(ks, huge)
    header = files["fixed/kr6.h"]
    for name in hit:
        assert f"not in this variant: {name} (" in header
        assert f"kr6x_{name}(" not in header
        assert f"KR6X_HAS_{name.upper()} " not in header
    for name in made:
        assert f"#define KR6X_HAS_{name.upper()} (1)" in header
    # the property harness builds and passes on what the variant has (KR6X_HAS_)
    need_tool("gcc", "gcc")
    for rel, text in files.items():
        (tmp_path / Path(rel).name).write_text(text)
    exe = tmp_path / "ub"
    r = subprocess.run(["gcc", "-O1", *STRICT, "-fsanitize=undefined", "-fno-sanitize-recover=all",
                        "-DKR6X_CHECK_RANGE", "-DKR6X_FUZZ_STANDALONE", f"-I{tmp_path}",
                        str(FUZZ), str(tmp_path / "kr6.c"), "-o", str(exe)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(exe), "20000"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "20000 passed, 0 failed" in r.stdout, r.stdout + r.stderr


def test_narrowed_domain(ks, fs):
    dom = FixedDomain.from_model(ks.model)
    with pytest.raises(ValueError):
        dom.narrow(qd=(10.0, 1.0, 1.0))
    small = dom.narrow(q=[(-0.5, 0.5), (-1.0, 0.0), (0.0, 1.0)], qd=(1.0, 1.0, 1.0))
    fn = build_fixed(ks, small)
    full = {k.name: out_arg(k).bounds for k in fs.kernels if k.name in EXPRESSION_KERNELS}
    narrow = {k.name: out_arg(k).bounds for k in fn.kernels if k.name in EXPRESSION_KERNELS}
    # a smaller domain never needs a coarser format, so no bound grows
    for name in full:
        assert max(narrow[name]) <= max(full[name]) * (1 + 1e-12), name
    h = fixed_files(ks, small)["fixed/kr6.h"]
    assert "narrowed by the user" in h


# (the fixed-point files under another hash seed: tests/test_determinism.py's subprocess
# generation compares every generated file, fixed/ included)


# -- Cortex-M4F --------------------------------------------------------------------------

def test_cortex_m4f_build_and_size(src, tmp_path):
    cc = shutil.which("arm-none-eabi-gcc")
    if cc is None:
        if os.environ.get("CI") == "true":
            pytest.fail("arm-none-eabi-gcc missing on CI")
        pytest.skip("arm-none-eabi-gcc not installed")
    obj = tmp_path / "kr6_m4.o"
    r = subprocess.run([cc, "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                        "-mfloat-abi=hard", "-Os", *STRICT, "-c", str(src / "kr6.c"), "-o",
                        str(obj)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    und = [line.split()[-1] for line in subprocess.run(
        ["arm-none-eabi-nm", "-u", str(obj)], capture_output=True, text=True).stdout.splitlines()
        if line.strip()]
    # no soft-float or libm helper; 64-bit shifts by a variable may call __aeabi_ll*, and
    # the exact int64 divisions (reciprocals, atan2) libgcc's __aeabi_ldivmod
    assert not [s for s in und if not re.fullmatch(r"__aeabi_(llsl|llsr|lasr|lmul|ldivmod)",
                                                   s)], und
    size = subprocess.run(["arm-none-eabi-size", str(obj)], capture_output=True,
                          text=True).stdout
    text = int(size.splitlines()[1].split()[0])
    assert 0 < text < 64 * 1024


M4_START = r"""
#include <stdint.h>
extern int main(void);
extern uint32_t __stack_top;
static int sh(int op, const void *arg)
{
    register int r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}
void m4_puts(const char *s);
void m4_puts(const char *s) { (void)sh(0x04, s); }
static void m4_exit(int ok)
{
    (void)sh(0x18, (const void *)(uintptr_t)(ok ? 0x20026u : 0x20023u));
    for (;;) {
    }
}
void reset_handler(void);
void reset_handler(void)
{
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20; /* CP10, CP11: FPU on */
    m4_exit(main() == 0);
}
void fault_handler(void);
void fault_handler(void) { m4_puts("fault\n"); m4_exit(0); }
__attribute__((section(".vectors"), used)) static const void *const vectors[16] = {
    &__stack_top, (void *)reset_handler, (void *)fault_handler, (void *)fault_handler,
    (void *)fault_handler, (void *)fault_handler, (void *)fault_handler, 0, 0, 0, 0,
    (void *)fault_handler, (void *)fault_handler, 0, (void *)fault_handler,
    (void *)fault_handler};
"""

M4_LD = """MEMORY { ROM (rx) : ORIGIN = 0x00000000, LENGTH = 4M
         RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M }
SECTIONS {
  .text : { KEEP(*(.vectors)) *(.text*) *(.rodata*) } > ROM
  .data : { *(.data*) *(.bss*) *(COMMON) } > RAM
  __stack_top = ORIGIN(RAM) + LENGTH(RAM);
}
"""


def run_m4_golden(tmp_path, src, c_text: str, marker: str, cc: str, qemu: str) -> None:
    """Build c_text (a program calling the kernels in src and printing "<marker>: all
    equal" through m4_puts) for the Cortex-M4F and run it on qemu mps2-an386."""
    test_c = tmp_path / "golden.c"
    test_c.write_text('#include <stdint.h>\n#include "kr6.h"\nvoid m4_puts(const char *s);\n'
                      + c_text)
    (tmp_path / "start.c").write_text(M4_START)
    (tmp_path / "m4.ld").write_text(M4_LD)
    elf = tmp_path / "golden.elf"
    cpu = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-O2",
           "-ffreestanding"]
    objs = []
    for c_file, strict in ((src / "kr6.c", True), (test_c, True), (tmp_path / "start.c", False)):
        o = tmp_path / (c_file.stem + ".o")
        # the kernels and the checks under the strict flags; the startup code is GNU C
        r = subprocess.run([cc, *cpu, *(STRICT if strict else ["-std=gnu99"]), f"-I{src}", "-c",
                            str(c_file), "-o", str(o)], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        objs.append(str(o))
    r = subprocess.run([cc, *cpu, "-nostdlib", "-T", str(tmp_path / "m4.ld"), *objs, "-o",
                        str(elf), "-lgcc"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([qemu, "-M", "mps2-an386", "-nographic", "-semihosting", "-kernel",
                        str(elf)], capture_output=True, text=True, timeout=60)
    assert f"{marker}: all equal" in r.stdout + r.stderr, r.stdout + r.stderr
    assert r.returncode == 0


def test_emulated_cortex_m4f_bit_exact(fs, flib, ks, src, tmp_path):
    """Golden vectors computed on the host; the emulated Cortex-M4F (QEMU mps2-an386)
    must reproduce every output and status bit for bit (integer arithmetic only)."""
    cc, qemu = shutil.which("arm-none-eabi-gcc"), shutil.which("qemu-system-arm")
    if cc is None or qemu is None:
        if os.environ.get("CI") == "true":
            pytest.fail("arm-none-eabi-gcc or qemu-system-arm missing on CI")
        pytest.skip("arm-none-eabi-gcc or qemu-system-arm not installed")
    rng = np.random.default_rng(11)
    body, n_checks = [], 0
    for fk in fs.kernels:
        if fk.name not in EXPRESSION_KERNELS:
            continue
        ins = [a for a in fk.args if not a.out]
        oa = out_arg(fk)
        pts = domain_points(ks, fk, 12, corners=4)
        raw = [rng.integers(-2 ** 31, 2 ** 31, size=(6, a.size)) for a in ins]
        pts = [np.vstack([p, r]) for p, r in zip(pts, raw)]
        got, st = flib.call_expr(fk.name, pts)
        n = got.shape[0]
        arrs = []
        for a, p in zip(ins, pts):
            vals = ", ".join(f"{int(v)}" if v > -2 ** 31 else "INT32_MIN" for v in p.ravel())
            arrs.append(f"static const int32_t {fk.name}_{a.name}[{p.size}] = {{{vals}}};")
        vals = ", ".join(f"{int(v)}" if v > -2 ** 31 else "INT32_MIN" for v in got.ravel())
        arrs.append(f"static const int32_t {fk.name}_out[{got.size}] = {{{vals}}};")
        arrs.append(f"static const int {fk.name}_st[{n}] = {{{', '.join(map(str, st))}}};")
        call_args = ", ".join(f"{fk.name}_{a.name} + {a.size} * i" for a in ins)
        body.append("\n".join(arrs))
        body.append(f"""static int check_{fk.name}(void)
{{
    int i, j, bad = 0;
    int32_t out[{oa.size}];
    for (i = 0; i < {n}; ++i) {{
        bad += kr6x_{fk.name}({call_args}, out) != {fk.name}_st[i];
        for (j = 0; j < {oa.size}; ++j) {{
            bad += out[j] != {fk.name}_out[{oa.size} * i + j];
        }}
    }}
    return bad;
}}""")
        n_checks += 1
    a = np.concatenate([rng.integers(-2 ** 31, 2 ** 31, size=200), [-2 ** 31, 2 ** 31 - 1, 0]])
    s, c = flib.sincos(a)
    lits = lambda v: ", ".join(f"{int(x)}" if x > -2 ** 31 else "INT32_MIN" for x in v)
    body.append(f"static const int32_t sc_a[{len(a)}] = {{{lits(a)}}};\n"
                f"static const int32_t sc_s[{len(a)}] = {{{lits(s)}}};\n"
                f"static const int32_t sc_c[{len(a)}] = {{{lits(c)}}};")
    calls = " + ".join(f"check_{k.name}()" for k in fs.kernels if k.name in EXPRESSION_KERNELS)
    main = f"""
int main(void)
{{
    int i, bad = {calls};
    for (i = 0; i < {len(a)}; ++i) {{
        int32_t s, c;
        kr6x_sincos(sc_a[i], &s, &c);
        bad += (s != sc_s[i]) + (c != sc_c[i]);
    }}
    m4_puts(bad == 0 ? "kr6x golden: all equal\\n" : "kr6x golden: MISMATCH\\n");
    return bad != 0;
}}"""
    run_m4_golden(tmp_path, src, "\n".join(body) + main, "kr6x golden", cc, qemu)


def test_sqrt_correctly_rounded(flib):
    """round(sqrt(a 2^s)) exactly (math.isqrt), over random and edge radicands and every scale."""
    rng = np.random.default_rng(5)
    a = np.concatenate([rng.integers(1, 2 ** 31, size=3000), np.arange(1, 300),
                        np.arange(2 ** 31 - 300, 2 ** 31), [0, -1, -2 ** 31]])
    fn, r = flib.lib.kr6x_sqrt, flib.ffi.new("int32_t *")
    bad = 0
    for i, x in enumerate(a):
        s = i % 31
        fn(int(x), s, r)
        if x <= 0:
            bad += r[0] != 0
            continue
        n = int(x) << s
        f = math.isqrt(n)
        want = f + (n - f * f > f)  # nearest; no ties for integers
        bad += r[0] != want
    assert bad == 0
    fn(5, 99, r)  # scale saturated to 30
    assert r[0] == round(math.sqrt(5 * 2 ** 30))


# -- the IK beyond the reach, and longer arms ---------------------------------------------

def _const(fk, name) -> int:
    """An integer constant of a fixed kernel's template (INT64_C(n) or n)."""
    return int(str(fk.extra["consts"][name]).removeprefix("INT64_C(").removesuffix(")"))


def test_ik_target_beyond_the_reach_returns_unreachable_before_any_arithmetic(fs, flib):
    """The corner of the p box lies farther than L2 + L3 + L4 (+ 2^-10 m) from the base
    axis: E_UNREACHABLE with q = q_prev (saturated), the early exit that keeps |X|
    within the reach; the arm stretched horizontally (rho = L2 + L3 + L4 exactly, in
    the arm's own lengths) is still reached, on the boundary."""
    from kr6gen.fixedpoint.verify import call_ik
    from kr6gen.kernels import STATUS

    status = {n: v for n, v, _ in STATUS}
    fk = next(k for k in fs.kernels if k.name == "ik")
    rho_max = _const(fk, "RHO_MAX")  # 2^-30 m
    pa, qa = (next(a for a in fk.args if a.name == n) for n in ("p", "q_prev"))
    corner = [pa.hi_int[0], pa.hi_int[1], (pa.lo_int[2] + pa.hi_int[2]) // 2]
    assert math.hypot(corner[0], corner[1]) * 2 > rho_max  # Q2.29 against 2^-30
    qp = [qa.hi_int[0] + 5, 0, qa.lo_int[2] - 5]  # outside: saturated on the way out
    st, q = call_ik(flib, corner, qp, 0)
    assert st == status["E_UNREACHABLE"]
    assert list(q) == [qa.hi_int[0], 0, qa.lo_int[2]]
    # stretched along x at the shoulder's height: L2 + L3 + L4 from the base axis
    stretched = [(_const(fk, "L2") + _const(fk, "L3") + _const(fk, "L4")) // 2, 0,
                 _const(fk, "L1") // 2]
    assert stretched[0] * 2 <= rho_max and stretched[0] <= pa.hi_int[0]
    st, _ = call_ik(flib, stretched, [0, 0, 0], 0)
    assert st >= 0 and st & status["BOUNDARY"], st


def test_a_long_upper_arm_gets_the_fixed_ik(tmp_path):
    """L2 = 0.4, L3 = 1.2, L4 = 0.3 m: the p box's corner is 2.7 m from the base axis,
    so X = rho + L2 would pass 2^1.5 m and X^2 the 64 bits, had the kernel not stopped
    at the reach first (2 L3 L4 and the reach still fit the kernel's formats).
    The kernel set holds what the fixed IK is lowered from, the forward kinematics
    (its p box) and the closed-form IK, built as build_kernels builds them; the
    dynamics, which the IK does not read, are not derived."""
    from kr6gen.derive.serial import serial_from_model
    from kr6gen.kernels import Derivation, KernelSet, ik_kernels, kinematics_kernels
    from kr6gen.model import load_model
    from kr6gen.symbolic.chain import Chain
    from kr6gen.symbolic.ik import match_chain

    text = (ROOT / "kr6gen" / "robots" / "kr6.toml").read_text()
    for old, new in (("L2 = { value = 0.260", "L2 = { value = 0.400"),
                     ("L3 = { value = 0.680", "L3 = { value = 1.200"),
                     ("L4 = { value = 0.6709135562797938", "L4 = { value = 0.300")):
        assert old in text
        text = text.replace(old, new, 1)
    path = tmp_path / "long_upper_arm.toml"
    path.write_text(text)
    m2 = load_model(path)
    d = Derivation(m2, serial_from_model(m2), Chain(m2))
    geo = match_chain(m2)
    ks2 = KernelSet(m2, d.lag, None, geo,
                    kinematics_kernels(m2, d, geo) + ik_kernels(m2, d.lag, geo), [])
    fs2 = build_fixed(ks2)
    fk = next((k for k in fs2.kernels if k.name == "ik"), None)
    assert fk is not None, fs2.skipped
    pa = next(a for a in fk.args if a.name == "p")
    corner = math.hypot(pa.hi_int[0], pa.hi_int[1]) * 2.0 ** -29
    assert (corner + 0.4) ** 2 >= 8  # the corner alone would overflow X^2 at 2^-60


# -- conversions: SI values and one kernel's output as another's input --------------------

CONVERSIONS_C = r"""
#include "kr6.h"
int32_t q_from_si(double x) { return KR6X_Q_FROM_SI(x); }
double q_to_si(int32_t n) { return KR6X_Q_TO_SI(n); }
int32_t qdd_from_si(double x) { return KR6X_QDD_FROM_SI(x); }
double fd_qdd_to_si(int32_t n) { return KR6X_FORWARD_DYNAMICS_QDD_TO_SI(n); }
int32_t rescale(int32_t n, int from, int to) { return kr6x_rescale(n, from, to); }
/* qdd -> inverse dynamics -> its tau as the forward dynamics' tau -> forward dynamics ->
 * its qdd as the inverse dynamics' qdd, through the header's macros */
int chain(const int32_t q[3], const int32_t qd[3], const int32_t qdd[3], int32_t back[3])
{
    int32_t t[3], tau[3], a[3];
    int st, i;
    st = kr6x_inverse_dynamics(q, qd, qdd, t);
    for (i = 0; i < 3; ++i) {
        tau[i] = KR6X_TAU_FROM_INVERSE_DYNAMICS_TAU(t[i]);
    }
    st |= kr6x_forward_dynamics(q, qd, tau, a);
    for (i = 0; i < 3; ++i) {
        back[i] = KR6X_QDD_FROM_FORWARD_DYNAMICS_QDD(a[i]);
    }
    return st;
}
"""


@pytest.fixture(scope="module")
def conversions(src, tmp_path_factory):
    """The header's conversion macros compiled into a few C functions (cffi)."""
    import cffi

    from kr6gen.verify.build import compile_strict, load_module

    tmp = tmp_path_factory.mktemp("kr6x-conv")
    obj = tmp / "kr6.o"
    compile_strict(src / "kr6.c", obj, std="c99", extra=["-fPIC"])
    ffi = cffi.FFI()
    ffi.cdef("int32_t q_from_si(double x); double q_to_si(int32_t n);"
             "int32_t qdd_from_si(double x); double fd_qdd_to_si(int32_t n);"
             "int32_t rescale(int32_t n, int from, int to);"
             "int chain(const int32_t q[3], const int32_t qd[3], const int32_t qdd[3], "
             "int32_t back[3]);")
    name = f"_kr6x_conv_{os.getpid()}"
    ffi.set_source(name, CONVERSIONS_C, include_dirs=[str(src)], extra_objects=[str(obj)])
    return load_module(ffi, name, tmp / "build")


def test_si_conversion_macros(conversions):
    """KR6X_<ARG>_FROM_SI rounds x 2^f to nearest, halfway away from zero, saturated to
    +-INT32_MAX; KR6X_<NAME>_TO_SI is n 2^-f exactly."""
    lib = conversions.lib
    rng = np.random.default_rng(8)
    x = np.concatenate([rng.uniform(-4.5, 4.5, 2000), [0.0, -0.0, 3.99999, -4.0, 4.0, 1e9, -1e9]])
    half = (np.arange(-50, 50) + 0.5) * 2.0 ** -29  # exactly halfway between two units
    for v in np.concatenate([x, half]):
        s = v * 2.0 ** 29
        want = int(np.sign(s) * np.floor(abs(s) + 0.5))
        want = max(-(2 ** 31 - 1), min(2 ** 31 - 1, want))
        assert lib.q_from_si(float(v)) == want, v
    for n in (0, 1, -1, 2 ** 31 - 1, -(2 ** 31 - 1), 123456789):
        assert lib.q_to_si(n) == n * 2.0 ** -29
        assert lib.fd_qdd_to_si(n) == n * 2.0 ** -22
    assert lib.qdd_from_si(1.0) == 2 ** 28


def test_rescale(conversions):
    """kr6x_rescale: exact, saturated, to a finer format; rounded once (ties toward
    +infinity, as the kernels round) to a coarser one; out-of-range fractions give 0."""
    lib = conversions.lib
    rng = np.random.default_rng(9)
    for _ in range(3000):
        n = int(rng.integers(-2 ** 31 + 1, 2 ** 31))
        a, b = (int(v) for v in rng.integers(0, 32, size=2))
        if b >= a:
            want = max(-(2 ** 31 - 1), min(2 ** 31 - 1, n * 2 ** (b - a)))
        else:
            want = math.floor(n / 2 ** (a - b) + 0.5)
        assert lib.rescale(n, a, b) == want, (n, a, b)
    assert lib.rescale(5, -1, 3) == 0 and lib.rescale(5, 3, 32) == 0


def test_chaining_the_dynamics_through_the_macros(ks, fs, conversions):
    """qdd -> kr6x_inverse_dynamics -> KR6X_TAU_FROM_INVERSE_DYNAMICS_TAU ->
    kr6x_forward_dynamics -> KR6X_QDD_FROM_FORWARD_DYNAMICS_QDD gives back qdd within
    the stated bounds: the forward dynamics' B_FD on each output, plus the inverse
    dynamics' error moved by the exact D^-1 at the sample, sum_j |D^-1_ij| B_ID_j (the
    forward dynamics' input differs from the exact torque by at most B_ID; D^-1 from
    the forward dynamics' own block, mpmath), plus the conversions' rounding: none
    (tau keeps its format, Q9.22 to Q3.28 is exact within +-8 rad/s^2)."""
    import mpmath

    from kr6gen.fixedpoint.verify import _env, mp_eval

    fid = next(k for k in fs.kernels if k.name == "inverse_dynamics")
    ffd = next(k for k in fs.kernels if k.name == "forward_dynamics")
    kfd = next(k for k in ks.kernels if k.name == "forward_dynamics")
    b_id = np.array(out_arg(fid).bounds)
    b_fd = np.array(out_arg(ffd).bounds)
    fq = [a for a in fid.args if not a.out]
    assert out_arg(ffd).f <= fq[2].f  # the conversion to the finer Q3.28 is exact
    pts = domain_points(ks, fid, 40, corners=8)
    lib, ffi = conversions.lib, conversions.ffi
    back = ffi.new("int32_t[3]")
    worst = 0.0
    mpmath.mp.dps = 30
    for i in range(len(pts[0])):
        st = lib.chain(*[ffi.new("int32_t[3]", [int(v) for v in p[i]]) for p in pts], back)
        assert st == 0, st  # the inverse dynamics' torques lie in the forward dynamics' box
        # D at the sample, from the forward dynamics' block (tau does not enter D)
        env = _env(ffd, [pts[0], pts[1], np.zeros_like(pts[0])], i)
        A = mp_eval(kfd.blocks["db"], env)
        D = mpmath.matrix([[A["A[0]"], A["A[1]"], A["A[3]"]], [A["A[1]"], A["A[2]"], A["A[4]"]],
                           [A["A[3]"], A["A[4]"], A["A[5]"]]])
        Di = np.array((D ** -1).tolist(), dtype=float)
        tol = b_fd + np.abs(Di) @ b_id
        got = np.array(list(back)) * 2.0 ** -fq[2].f
        err = np.abs(got - pts[2][i] * 2.0 ** -fq[2].f)
        assert np.all(err <= tol * (1 + 1e-9)), (i, err, tol)  # 1e-9: D^-1 in double
        worst = max(worst, float(np.max(err / tol)))
    print(f"chained inverse -> forward dynamics: worst error / stated bound {worst:.3f}")


def test_a_constant_output_attains_its_bound_and_says_so(fs, measured, src):
    """`kr6gen check` showed err/tol = 1.000 for the KR 6's mass matrix: D[8] = D33 is a
    constant (no joint moves the forearm's inertia about its own axis), so its only
    error is its rounding to Q7.24, the same at every input, which its bound states
    exactly. The header marks it, and the check's err/tol column shows the other
    outputs (the constant must still meet its bound, and its note gives its ratio)."""
    from kr6gen.fixedpoint.check import _row

    fk = next(k for k in fs.kernels if k.name == "mass_matrix")
    oa = out_arg(fk)
    assert [i for i, c in enumerate(oa.constant) if c] == [8]
    _, err, _, _ = measured["mass_matrix"]
    b = np.array(oa.bounds)
    assert b[8] * (1 - 2.0 ** -40) <= err[8] <= b[8]  # attained: the rounding, to 2^-50
    row = _row(fk, 10, err, b, True, "header's bound per output")
    assert row.ok and row.worst_ratio == max(err[i] / b[i] for i in range(9) if b[i] > 0 and i != 8)
    assert "D[8] is a constant, whose error, its rounding to Q7.24, is its bound" in row.tol_text
    h = (src / "kr6.h").read_text()
    assert re.search(r"D\[8\] Q7\.24: \|err\| <= [0-9.e+-]+ +range \[10\.427, 10\.427\] +\(a "
                     r"constant: its rounding to the format, the same at every input\)", h)
    # a constant above its bound still fails the row
    bad = err.copy()
    bad[8] = 1.5 * b[8]
    assert not _row(fk, 10, bad, b, True, "x").ok


def test_ik_boundary_band_at_both_rims_is_what_the_header_states(ks, fs, flib, src, geo):
    """kr6x_ik's boundary band is a width in cos t2; the header states it as a
    width in position at each rim (the folded rim's is (L3 + L4) / |L3 - L4| times
    the stretched rim's). A target inside the hole by half the stated width is
    served with BOUNDARY; by twice that width it is E_UNREACHABLE (the Q2.29
    rounding of the target, 2^-30 m, is far below both widths)."""
    h = (src / "kr6.h").read_text().replace("\n *  ", " ")
    m = re.search(r"the band's width is\s+(\S+) m at the stretched arm's rim .*? and\s+(\S+) m "
                  r"at the folded arm's rim", h, flags=re.S)
    assert m, "the header states the band at both rims"
    w_s, w_f = float(m[1]), float(m[2])
    L3, L4 = geo.L3, geo.L4
    # 3 significant digits each: a relative rounding of at most 5e-3 in each width
    assert w_f == pytest.approx(w_s * (L3 + L4) / abs(L3 - L4), rel=1.01e-2)
    qp = [0, 0, 0]
    elev, t0 = 0.3, 0.2
    for rim, inward, width in ((L3 + L4, -1.0, w_s), (abs(L3 - L4), 1.0, w_f)):
        # outside the annulus: beyond the stretched rim, into the hole at the folded one
        for k, expect in ((0.5, "boundary"), (2.0, "unreachable")):
            r = rim - inward * k * width
            X, Z = r * math.cos(elev), r * math.sin(elev)
            rho = X + geo.L2
            p = [round(v * 2 ** 29) for v in (rho * math.cos(t0), rho * math.sin(t0), Z + geo.L1)]
            st, _ = call_ik(flib, p, qp, 0)
            if expect == "boundary":
                assert st >= 0 and st & 1, (rim, k, st)
            else:
                assert st == -1, (rim, k, st)
