"""The pure-C tests of c_tests/, driven from pytest.

* the golden vectors (kr6gen/golden.py): reproducible and current;
* the host runner, {gcc, clang} x {f64 (C89), f32 (C99)} at the strict
  warning set, then under ASan + UBSan, and the gcc builds under valgrind;
* the runner catches a wrong coefficient and a wrong status (mutants);
* the Cortex-M4F build run under qemu (mps2-an386), f32 and f64;
* no double in the f32 kernels (nm of the host and Cortex-M4F objects and the
  kernels-only image), and the checker itself catches a double;
* the per-kernel size and stack table.

Everything is built under c_tests/build/pytest/. The kernels and golden
vectors under test are the checked-in generated/ when it holds golden/, else
a fresh generation (kernels and golden together, so they always agree).
A missing tool skips with the Debian package to install; with CI=true it fails.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CT = REPO / "c_tests"
BUILD = CT / "build" / "pytest"
LINE = re.compile(r"^(\d+) passed, (\d+) failed$")
IN_CI = os.environ.get("CI", "").lower() == "true"


def need(tool: str, package: str) -> str:
    path = shutil.which(tool)
    if path is None:
        msg = f"{tool} not found: install the Debian package {package}"
        if IN_CI:
            pytest.fail(msg + " (CI=true: a missing tool fails)")
        pytest.skip(msg)
    return path


def missing(msg: str):
    if IN_CI:
        pytest.fail(msg + " (CI=true: a missing tool fails)")
    pytest.skip(msg)


# --------------------------------------------------------------------------
# the kernels and golden vectors under test


@pytest.fixture(scope="session")
def kernel_set(ks):
    return ks


@pytest.fixture(scope="session")
def fresh_golden(generation):
    """The golden files of the session's generation (conftest)."""
    return {rel: text for rel, text in generation[1].items() if rel.startswith("golden/")}


@pytest.fixture(scope="session")
def gen(fresh_golden):
    """(GEN, GOLDEN) folders for the Makefile."""
    checked_in = REPO / "generated"
    if (checked_in / "golden" / "kr6_golden.h").is_file():
        return checked_in, checked_in / "golden"
    from kr6gen.generate import write_fresh

    out = BUILD / "fresh"
    write_fresh(out)
    return out, out / "golden"


def golden_counts(golden_dir: Path, prefix: str = "kr6") -> int:
    """The number of tests the runner must report: from the golden header (the
    status codes' and the chain table's checks, then every vector and case)."""
    text = (golden_dir / f"{prefix}_golden.h").read_text()
    n = int(re.search(r"#define KR6G_N (\d+)", text)[1])
    n_expr = len(re.findall(r"^    X\(\w+, \d, \d+\)", text, flags=re.M))
    cases = sum(int(x) for x in re.findall(r"#define KR6G_N_\w+ (\d+)", text))
    return 2 + n * n_expr + cases


def make(target: str, gen_dirs, build: Path = BUILD, extra=(), timeout=300):
    g, gd = gen_dirs
    cmd = ["make", "-C", str(CT), "--no-print-directory", f"GEN={g}", f"GOLDEN={gd}",
           f"BUILD={build}", *extra, target]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def closing_line(out: str) -> tuple[int, int]:
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert lines, "no output"
    m = LINE.match(lines[-1])
    assert m, f"last line is not 'N passed, N failed': {lines[-1]!r}"
    return int(m[1]), int(m[2])


# --------------------------------------------------------------------------
# golden vectors


def test_golden_reproducible(kernel_set, fresh_golden):
    """A second call gives the same text (another hash seed: tests/test_determinism.py's
    subprocess generation, golden files included)."""
    from kr6gen.golden import golden_files

    assert golden_files(kernel_set) == fresh_golden


def test_golden_content(fresh_golden):
    (name, text), = fresh_golden.items()
    assert name == "golden/kr6_golden.h"
    assert not re.search(r"\b(19|20)\d\d-\d\d-\d\d\b", text), "timestamp in a golden file"
    body = re.sub(r'"[^"]*"', '""', text[text.index("static const"):])  # no case names
    assert not re.search(r"\b(inf|nan)\b", body, flags=re.I)
    # doubles with 17 significant digits (or exact short forms such as 0.0, 1.0)
    for lit in re.findall(r"-?\d+\.\d+(?:e[-+]\d+)?", body)[:2000]:
        digits = re.sub(r"[^0-9]", "", lit.split("e")[0]).lstrip("0")
        assert len(digits) <= 17, lit
    # small enough for the Cortex-M4F image: a few hundred vectors
    assert golden_counts_text(text) < 1000
    assert len(text) < 400_000


def golden_counts_text(text: str) -> int:
    n = int(re.search(r"#define KR6G_N (\d+)", text)[1])
    n_expr = len(re.findall(r"^    X\(\w+, \d, \d+\)", text, flags=re.M))
    return n * n_expr + sum(int(x) for x in re.findall(r"#define KR6G_N_\w+ (\d+)", text))


def test_golden_covers_every_kernel(kernel_set, fresh_golden):
    text = next(iter(fresh_golden.values()))
    expr = re.findall(r"^    X\((\w+), \d, \d+\)", text, flags=re.M)
    assert expr == [k.name for k in kernel_set.kernels if k.block is not None]
    for name in ("IK", "NEWTON", "FD", "JV"):
        assert int(re.search(rf"#define KR6G_N_{name} (\d+)", text)[1]) > 0
    for what in ("unreachable", "boundary", "shoulder axis", "base axis", "non-finite",
                 "1% outside", "out of the arm's reach", "warm start", "round trip",
                 "singular J", "regular J"):
        assert what in text, what
    # all four IK branches among the round trips
    branches = set(re.findall(r"round trip, branch (\d)", text))
    assert branches == {"0", "1", "2", "3"}


def test_golden_checked_in_is_current(fresh_golden):
    path = REPO / "generated" / "golden" / "kr6_golden.h"
    if not path.is_file():
        pytest.skip("generated/golden/ not written yet: generate_files() does not include "
                    "kr6gen.golden.golden_files(ks) (the tests use a fresh generation)")
    assert path.read_text() == fresh_golden["golden/kr6_golden.h"], \
        "generated/golden is stale: run `kr6gen generate`"


# --------------------------------------------------------------------------
# host runner


HOST = [f"{cc}-{v}" for cc in ("gcc", "clang") for v in ("f64", "f32")]
PACKAGE = {"gcc": "gcc", "clang": "clang"}


@pytest.fixture(scope="session")
def make_tool():
    return need("make", "make")


def sanitizer_works(cc: str) -> bool:
    d = BUILD / "probe"
    d.mkdir(parents=True, exist_ok=True)
    (d / "p.c").write_text("int main(void) { return 0; }\n")
    r = subprocess.run([cc, "-fsanitize=address,undefined", str(d / "p.c"), "-o",
                        str(d / f"p-{cc}")], capture_output=True, text=True)
    return r.returncode == 0


@pytest.mark.parametrize("san", ["", "-san"], ids=["strict", "asan-ubsan"])
@pytest.mark.parametrize("config", HOST)
def test_host_runner(config, san, gen, make_tool):
    cc = config.split("-")[0]
    need(cc, PACKAGE[cc])
    if san and not sanitizer_works(cc):
        missing(f"{cc} -fsanitize=address,undefined does not link: install "
                + ("libclang-rt-14-dev" if cc == "clang" else "libasan8 libubsan1 (gcc)"))
    r = make(f"run-{config}{san}", gen)
    out = r.stdout + r.stderr
    assert "runtime error" not in out and "Sanitizer" not in out, out[-3000:]
    passed, failed = closing_line(r.stdout)
    fails = [ln for ln in r.stdout.splitlines() if ln.startswith("FAIL")]
    assert failed == 0 and not fails, "\n".join(fails[:40])
    assert passed == golden_counts(gen[1])
    assert r.returncode == 0, out[-3000:]


@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_valgrind_memcheck(variant, gen, make_tool):
    """No read of uninitialised memory (which ASan does not see), gcc -O2 build."""
    need("gcc", "gcc")
    need("valgrind", "valgrind")
    r = make(f"run-valgrind-{variant}", gen)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    assert "==" not in r.stderr, r.stderr[-3000:]
    passed, failed = closing_line(r.stdout)
    assert failed == 0 and passed == golden_counts(gen[1])


def test_another_model(make_tool, tmp_path_factory):
    """golden_files and the runner are not tied to the KR 6: the test model of
    tests/data (its own prefix, arm2) passes too, f64 and f32."""
    need("gcc", "gcc")
    other = REPO / "tests" / "data" / "other_arm.toml"
    if not other.is_file():
        pytest.skip("tests/data/other_arm.toml not present")
    from kr6gen.generate import write_fresh

    out = BUILD / "other-model"
    files = write_fresh(out, other)
    prefix = next(p for p in files if p.startswith("golden/")).split("/")[1][:-len("_golden.h")]
    assert prefix != "kr6"
    for v in ("f64", "f32"):
        r = make(f"run-gcc-{v}", (out, out / "golden"), build=BUILD / "other-model-build",
                 extra=[f"PREFIX={prefix}"])
        passed, failed = closing_line(r.stdout)
        assert failed == 0 and r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
        assert passed == golden_counts(out / "golden", prefix)


LARGE = {
    # lengths 6x the KR 6's upper arm and forearm: the golden round trips' sanity
    # checks and tolerances must scale with the arm (they once had absolute ones)
    "4 m links": (("L3 = { value = 0.680,", "L3 = { value = 4.0,"),
                  ("L4 = { value = 0.6709135562797938,", "L4 = { value = 4.0,")),
    # 60x: a float32 target at full reach is only resolved to ~8e-6 m, which the IK's
    # position resolution (its reach band) must follow; L3 = L4: no hole at the
    # folded arm; with a payload 190x the KR 6's: tau's float32 rounding moves qdd by
    # D^-1 dtau (tests/test_edge_models.py's restricted arm has 40 m and 20 m links
    # and the same payload)
    "40 m links, 3000 kg payload": (("L3 = { value = 0.680,", "L3 = { value = 40.0,"),
                                    ("L4 = { value = 0.6709135562797938,",
                                     "L4 = { value = 40.0,"),
                                    ("mass = 16.0\n", "mass = 3000.0\n")),
}


@pytest.mark.parametrize("case", list(LARGE))
def test_large_arms(case, make_tool, tmp_path):
    """Models far from the KR 6 (4 m and 40 m upper arm and forearm, the latter
    with a 3000 kg payload) generate golden vectors, and the kernels pass them, f64 and f32."""
    need("gcc", "gcc")
    from kr6gen.generate import write_fresh
    from kr6gen.model import builtin_model_path

    text = builtin_model_path().read_text()
    for old, new in LARGE[case]:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    model = tmp_path / "large.toml"
    model.write_text(text)
    tag = "-".join(case.split()[:2])
    out = BUILD / f"large-{tag}"
    write_fresh(out, model)
    for v in ("f64", "f32"):
        r = make(f"run-gcc-{v}", (out, out / "golden"), build=BUILD / f"large-{tag}-build")
        passed, failed = closing_line(r.stdout)
        assert failed == 0 and r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
        assert passed == golden_counts(out / "golden", "kr6")


def _mutant(gen_dirs, name: str, sources: dict[str, str]) -> tuple[Path, Path]:
    """A copy of the kernels with some files replaced ({"f64/kr6.c": text})."""
    g, gd = gen_dirs
    out = BUILD / name
    if out.exists():
        shutil.rmtree(out)
    for v in ("f64", "f32"):
        (out / v).mkdir(parents=True)
        for f in ("kr6.c", "kr6.h"):
            text = sources.get(f"{v}/{f}", (g / v / f).read_text())
            (out / v / f).write_text(text)
    return out, gd


def test_runner_detects_wrong_coefficient_and_status(gen, make_tool):
    """Mutants: a gravity coefficient off in its 5th digit; IK's unreachable
    status replaced by OK. The runner must fail those tests, and only fail."""
    need("gcc", "gcc")
    sources = {}
    for v in ("f64", "f32"):
        text = (gen[0] / v / "kr6.c").read_text()
        i = text.index("_gravity(const")
        j = text.index("\n}\n", i)
        body = text[i:j]
        coef = re.search(r"(\d{3}\.\d{5,})", body)[1]
        wrong = coef[:5] + ("1" if coef[5] != "1" else "2") + coef[6:]
        text = text[:i] + body.replace(coef, wrong) + text[j:]
        assert text.count("return KR6_E_UNREACHABLE;") == 1
        sources[f"{v}/kr6.c"] = text.replace("return KR6_E_UNREACHABLE;", "return KR6_OK;")
    mut = _mutant(gen, "mutant-values", sources)
    for v in ("f64", "f32"):
        r = make(f"run-gcc-{v}", mut, build=BUILD / "mutant-values-build")
        passed, failed = closing_line(r.stdout)
        assert r.returncode != 0
        fails = [ln for ln in r.stdout.splitlines() if ln.startswith("FAIL")]
        assert failed == len(fails) > 0
        assert any(ln.startswith("FAIL gravity[") for ln in fails), v
        assert any(ln.startswith("FAIL ik[") and "unreachable" in ln for ln in fails), v
        assert all(ln.split("[")[0] in ("FAIL gravity", "FAIL ik") for ln in fails), fails
        assert passed + failed == golden_counts(gen[1])


# --------------------------------------------------------------------------
# Cortex-M4F under qemu


@pytest.fixture(scope="session")
def arm_tools():
    need("arm-none-eabi-gcc", "gcc-arm-none-eabi")
    need("arm-none-eabi-nm", "binutils-arm-none-eabi")
    r = subprocess.run(["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                        "-mfloat-abi=hard", "-print-file-name=librdimon.a"],
                       capture_output=True, text=True)
    if not os.path.isabs(r.stdout.strip()):
        missing("newlib with semihosting (librdimon.a) not found: install the Debian package "
                "libnewlib-arm-none-eabi")


@pytest.mark.parametrize("variant", ["f32", "f64"])
def test_arm_qemu(variant, gen, make_tool, arm_tools):
    need("qemu-system-arm", "qemu-system-arm")
    need("timeout", "coreutils")
    r = make(f"run-arm-{variant}", gen, extra=["QEMU_TIMEOUT=120"], timeout=200)
    out = r.stdout + r.stderr
    assert "FAULT" not in out, out[-3000:]
    passed, failed = closing_line(r.stdout)
    fails = [ln for ln in r.stdout.splitlines() if ln.startswith("FAIL")]
    assert failed == 0 and not fails, "\n".join(fails[:40])
    assert passed == golden_counts(gen[1])
    assert r.returncode == 0, out[-3000:]  # qemu passes the runner's exit status on


# --------------------------------------------------------------------------
# no double in the f32 kernels

DOUBLE_LIBM = {"sin", "cos", "sincos", "tan", "sqrt", "atan2", "atan", "asin", "acos", "floor",
               "ceil", "fabs", "fmod", "exp", "log", "pow", "hypot", "round", "trunc"}
DOUBLE_INTERNAL = re.compile(r"__aeabi_d\w+|__aeabi_(u?i|u?l|f)2d|__ieee754_(sqrt|atan2|"
                             r"rem_pio2|atan)|__kernel_(sin|cos|tan|rem_pio2)|__(add|sub|mul|div)df3")


def double_symbols(nm: str, path: Path) -> set[str]:
    out = subprocess.run([nm, str(path)], capture_output=True, text=True, check=True).stdout
    names = {ln.split()[-1] for ln in out.splitlines() if ln.split()}
    return {n for n in names if n in DOUBLE_LIBM or DOUBLE_INTERNAL.fullmatch(n)}


def test_f32_has_no_double(gen, make_tool, arm_tools):
    need("gcc", "gcc")
    need("clang", "clang")
    r = make("nm-check", gen)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count("ok   ") == 4, r.stdout
    b = BUILD
    checks = [("nm", b / "gcc-f32" / "kernels.o"), ("nm", b / "clang-f32" / "kernels.o"),
              ("arm-none-eabi-nm", b / "arm" / "f32" / "kernels.o"),
              ("arm-none-eabi-nm", b / "arm" / "f32" / "kernels_only.elf")]
    for nm, path in checks:
        assert path.is_file(), path
        assert double_symbols(nm, path) == set(), path
    # the kernels-only image does hold the float libm it needs (the check looks
    # at real symbols) ...
    syms = subprocess.run(["arm-none-eabi-nm", str(b / "arm" / "f32" / "kernels_only.elf")],
                          capture_output=True, text=True).stdout
    assert re.search(r" T sinf$", syms, flags=re.M) and re.search(r" T cosf$", syms, flags=re.M)
    # ... while the f64 image is full of soft-double helpers
    r = make(str(b / "arm" / "f64" / "kernels_only.elf"), gen)
    assert r.returncode == 0, r.stderr
    assert any(s.startswith("__aeabi_d") for s in
               double_symbols("arm-none-eabi-nm", b / "arm" / "f64" / "kernels_only.elf"))


def test_double_check_catches_a_double(gen, arm_tools):
    """A mutant f32 kernel calling sin() in double: the symbol checks must see it."""
    need("gcc", "gcc")
    src = (gen[0] / "f32" / "kr6.c").read_text()
    assert "sinf(q[1])" in src
    mut = BUILD / "mutant-double"
    mut.mkdir(parents=True, exist_ok=True)
    (mut / "kr6.c").write_text(src.replace("sinf(q[1])", "(float)sin(q[1])", 1))
    shutil.copy(gen[0] / "f32" / "kr6.h", mut / "kr6.h")
    host = mut / "host.o"
    arm = mut / "arm.o"
    subprocess.run(["gcc", "-O2", "-std=c99", "-c", str(mut / "kr6.c"), "-o", str(host)],
                   check=True)
    subprocess.run(["arm-none-eabi-gcc", "-O2", "-std=c99", "-mcpu=cortex-m4", "-mthumb",
                    "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-c", str(mut / "kr6.c"), "-o",
                    str(arm)], check=True)
    assert "sin" in double_symbols("nm", host)
    found = double_symbols("arm-none-eabi-nm", arm)
    assert "sin" in found and any(s.startswith("__aeabi_") for s in found), found


# --------------------------------------------------------------------------
# sizes and stack


def parse_sizes(text: str) -> dict[str, dict[str, list[str]]]:
    tables: dict[str, dict[str, list[str]]] = {}
    cur = None
    for ln in text.splitlines():
        m = re.match(r"^### (f32|f64)$", ln)
        if m:
            cur = tables.setdefault(m[1], {})
        elif cur is not None and ln.startswith("| kr6_"):
            cells = [c.strip() for c in ln.strip("|").split("|")]
            cur[cells[0]] = cells[1:]
    return tables


def test_sizes_table(gen, kernel_set, make_tool, arm_tools):
    need("python3", "python3")
    r = make("sizes", gen)
    assert r.returncode == 0, r.stdout + r.stderr
    text = (BUILD / "arm" / "SIZES.md").read_text()
    assert "arm-none-eabi-gcc" in text and "-mfpu=fpv4-sp-d16" in text
    assert "Frame mismatches" not in text, text  # .su frames agree with the disassembly
    tables = parse_sizes(text)
    names = [f"kr6_{k.name}" for k in kernel_set.kernels]
    for v in ("f32", "f64"):
        rows = tables[v]
        for name in names:
            o2, os_, own, worst, small = (int(x) for x in rows[name][:5])
            assert o2 > 0 and os_ > 0
            assert worst >= small >= own > 0
        # the deepest chain of a trigonometric kernel runs through libm
        trig = ("sinf", "cosf") if v == "f32" else ("sin", "cos")
        assert any(f" {t} " in f" {rows['kr6_fk_pose'][5].replace('>', ' ')} " for t in trig)
    # the committed table must describe the committed kernels: a table of other
    # kernels fails, naming the command that rewrites it
    committed_text = (CT / "arm" / "SIZES.md").read_text()
    update = ("run `make -C c_tests update-sizes` and commit c_tests/arm/SIZES.md")
    described = dict(re.findall(r"Kernels: `generated/(f32|f64)/kr6\.c`, sha256 `(\w+)`",
                                committed_text))
    assert set(described) == {"f32", "f64"}, f"c_tests/arm/SIZES.md names no kernels: {update}"
    for v, digest in sorted(described.items()):
        now = hashlib.sha256((REPO / "generated" / v / "kr6.c").read_bytes()).hexdigest()[:16]
        assert now == digest, (f"c_tests/arm/SIZES.md is stale: it describes a generated/{v}/"
                               f"kr6.c with sha256 {digest}, the file's is {now}: {update}")
    # built with the same compiler, the table is a pure function of the kernels: the
    # committed one must be what the build just wrote, byte for byte (not edited by hand)
    compiler = re.compile(r"^- compiler: `([^`]*)`", flags=re.M)
    if compiler.search(committed_text)[1] == compiler.search(text)[1]:
        assert committed_text == text, f"c_tests/arm/SIZES.md differs from the build's: {update}"
    committed = parse_sizes(committed_text)
    for v in ("f32", "f64"):
        assert set(n for n in committed[v] if not n.endswith("(static helper)")
                   and "_" in n) >= set(names), f"c_tests/arm/SIZES.md lacks a kernel: {update}"
