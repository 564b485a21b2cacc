"""Golden vectors and the pure-C runner for arms other than the KR 6.

* three arms, each generated once per session (f64, f32, fixed and the golden
  vectors): the UR5 from example-robot-data's URDF (6 revolute joints, a
  redundant 3 x 6 position Jacobian), a two-link planar arm (3 x 2: least
  squares) and a SCARA with a prismatic quill (tests/data/); c_tests on the host
  (gcc, f64 and f32) for each, the UR5's f32 on the emulated Cortex-M4F;
* the fixed-point variant's property harness (c_tests/fuzz/fuzz_fixed.c) for
  each arm on the host (UBSan, range checks), the UR5's on the Cortex-M4F, and
  mutants of the SCARA's kernels it must catch;
* what their golden headers carry: n, the chain's factor table, the joint kinds,
  every kernel's argument sizes, no IK cases without the closed form, the Newton
  angles checked only where the solution is locally unique;
* the runner's own FK (the factor table) catches a wrong table and a kernel that
  stops early (mutants);
* the pieces the cases are made of, against independent references: the
  rounding bound of the runner's FK (mpmath), the search for near-singular
  configurations (a closed form), the targets no configuration reaches (sampled
  far outside the limits), the regular solutions (numpy's pseudo-inverse), the
  damping bound from J's entries (an SVD).

Everything is built under c_tests/build/pytest/.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import mpmath
import numpy as np
import pytest

from kr6gen.model import load_model, parse_model
from kr6gen.verify import cases, damping

from test_c_tests import BUILD, closing_line, golden_counts, make, missing, need

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"


# the arms of tests/arms.py these tests run on (tests/data/planar2.toml, scara.toml,
# the UR5 of example-robot-data)
ARMS = ["planar2", "scara", "ur5"]


@pytest.fixture(scope="session")
def arm_gen():
    """name -> (model, folder, kernel set): each arm's f64, f32, fixed and golden
    files (what kr6gen.generate.write_fresh writes, and the fixed variant), from the
    session's one generation of the arm (tests/arms.py, which tests/test_arms.py
    reads too: the tests of one arm in both files form one xdist group, and the arm
    is let go after the last of them, tests/conftest.py), written once."""
    from arms import arm
    from kr6gen.generate import write_out

    written: set = set()

    def get(name: str):
        a = arm(name)
        out = BUILD / f"arm-{name}"
        if name not in written:
            if out.exists():
                shutil.rmtree(out)
            write_out(out, {r: t for r, t in a.files.items()
                            if r.split("/")[0] in ("f64", "f32", "fixed", "golden")}, "OUT_DIR")
            written.add(name)
        return a.model, out, a.ks

    return get


def golden_text(arm_gen, name: str) -> tuple:
    model, out, _ = arm_gen(name)
    return model, (out / "golden" / f"{model.prefix}_golden.h").read_text()


def c_array(text: str, name: str) -> str:
    """The initialiser of `static const ... name[...] = {...};`."""
    i = text.index(f" {name}[")
    j = text.index("= {", i) + 2
    return text[j:text.index("};", j) + 1]


def top_fields(init: str) -> list[str]:
    """The comma-separated fields of a C initialiser {...} at its top level."""
    assert init[0] == "{" and init[-1] == "}", init[:40]
    out, depth, cur, quoted = [], 0, "", False
    for ch in init[1:-1]:
        if ch == '"':
            quoted = not quoted
        if not quoted and ch == "{":
            depth += 1
        elif not quoted and ch == "}":
            depth -= 1
        if ch == "," and depth == 0 and not quoted:
            out.append(cur.strip())
            cur = ""
        else:
            cur += ch
    out.append(cur.strip())
    return out


# --------------------------------------------------------------------------
# c_tests on the host and on the Cortex-M4F


@pytest.mark.parametrize("variant", ["f64", "f32"])
@pytest.mark.parametrize("name", list(ARMS))
def test_arm_host_runner(name, variant, arm_gen):
    """gcc, the Makefile's strict flags; PREFIX left to the Makefile (the golden
    header's name)."""
    need("make", "make")
    need("gcc", "gcc")
    model, out, _ = arm_gen(name)
    r = make(f"run-gcc-{variant}", (out, out / "golden"), build=BUILD / f"arm-{name}-build")
    passed, failed = closing_line(r.stdout)
    fails = [ln for ln in r.stdout.splitlines() if ln.startswith("FAIL")]
    assert failed == 0 and not fails and r.returncode == 0, "\n".join(fails[:20]) + r.stderr[-2000:]
    assert passed == golden_counts(out / "golden", model.prefix)
    assert f"{model.prefix} c_tests: variant {variant}, {model.n} joints" in r.stdout


@pytest.mark.parametrize("variant", ["f64", "f32"])
@pytest.mark.parametrize("name", list(ARMS))
def test_arm_runner_under_clang_with_sanitizers(name, variant, arm_gen):
    """clang with AddressSanitizer and UndefinedBehaviorSanitizer (the Makefile's
    -san configurations): no report, every golden case passes."""
    need("make", "make")
    need("clang", "clang")
    model, out, _ = arm_gen(name)
    r = make(f"run-clang-{variant}-san", (out, out / "golden"),
             build=BUILD / f"arm-{name}-build")
    text = r.stdout + r.stderr
    assert "runtime error" not in text and "AddressSanitizer" not in text, text[-3000:]
    passed, failed = closing_line(r.stdout)
    assert failed == 0 and r.returncode == 0, text[-3000:]
    assert passed == golden_counts(out / "golden", model.prefix)


@pytest.mark.arm("ur5")
def test_ur5_f32_on_the_cortex_m4f(arm_gen):
    """The UR5's f32 kernels and golden vectors on qemu's mps2-an386 (hard float)."""
    need("make", "make")
    need("arm-none-eabi-gcc", "gcc-arm-none-eabi")
    need("qemu-system-arm", "qemu-system-arm")
    need("timeout", "coreutils")
    r = subprocess.run(["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                        "-mfloat-abi=hard", "-print-file-name=librdimon.a"],
                       capture_output=True, text=True)
    if not os.path.isabs(r.stdout.strip()):
        missing("newlib with semihosting (librdimon.a) not found: install the Debian package "
                "libnewlib-arm-none-eabi")
    model, out, _ = arm_gen("ur5")
    r = make("run-arm-f32", (out, out / "golden"), build=BUILD / "arm-ur5-build",
             extra=["QEMU_TIMEOUT=120"], timeout=300)
    text = r.stdout + r.stderr
    assert "FAULT" not in text, text[-3000:]
    passed, failed = closing_line(r.stdout)
    assert failed == 0 and r.returncode == 0, text[-3000:]
    assert passed == golden_counts(out / "golden", model.prefix)


# --------------------------------------------------------------------------
# the fixed-point variant: the property harness c_tests/fuzz/fuzz_fixed.c
# (every check in it aborts; a clean exit with its closing line means every input
# passed)


def fixed_has(out: Path, prefix: str) -> list[str]:
    """The kernels the fixed header announces (<PREFIX>X_HAS_<KERNEL>)."""
    text = (out / "fixed" / f"{prefix}.h").read_text()
    return [k.lower() for k in re.findall(rf"#define {prefix.upper()}X_HAS_(\w+) \(1\)", text)]


def fixed_harness(gen: Path, build: Path, n: int) -> subprocess.CompletedProcess:
    """Build the harness through the Makefile's own rule (the strict flags and UBSan
    of `make fixed`, PREFIX from the golden header's name) over gen/fixed, and
    replay n of its fixed-seed inputs."""
    exe = build / "fixed" / "host" / "fuzz_fixed"  # the Makefile's $(FX)/host/fuzz_fixed
    r = make(str(exe), (gen, gen / "golden"), build=build)
    assert r.returncode == 0 and exe.is_file(), r.stdout[-2000:] + r.stderr[-2000:]
    return subprocess.run([str(exe), str(n)], capture_output=True, text=True, timeout=600)


@pytest.mark.arm("ur5")
def test_ur5_fixed_harness_on_the_host(arm_gen):
    """`make fixed` for the UR5: fixed-seed inputs under UBSan with every int64 ->
    int32 narrowing range-checked, every kernel its header announces; 20,000 of
    them (1.5 s; the target's default, 100,000, takes 7 s)."""
    need("make", "make")
    need("gcc", "gcc")
    model, out, _ = arm_gen("ur5")
    has = fixed_has(out, "ur5")
    # what the UR5's fixed variant has today; the harness calls whatever is announced
    assert {"fk_pose", "jacobian", "mass_matrix", "coriolis_matrices",
            "inverse_dynamics", "energy"} <= set(has)
    r = make("fixed", (out, out / "golden"), build=BUILD / "arm-ur5-build",
             extra=["FIXED_N=20000"])
    text = r.stdout + r.stderr
    assert r.returncode == 0 and "runtime error" not in text, text[-3000:]
    assert re.search(r"^20000 passed, 0 failed$", r.stdout, flags=re.M), text[-3000:]


@pytest.mark.parametrize("name", ["planar2", "scara"])
def test_arm_fixed_harness_on_the_host(name, arm_gen):
    """The same harness for 2 joints (3 x 2 J) and 4 (a prismatic joint, and the
    fixed forward dynamics): 20,000 of its inputs (`make fixed` replays 100,000)."""
    need("make", "make")
    need("gcc", "gcc")
    model, out, _ = arm_gen(name)
    assert "forward_dynamics" in fixed_has(out, model.prefix)
    r = fixed_harness(out, BUILD / f"arm-{name}-build", 20000)
    text = r.stdout + r.stderr
    assert r.returncode == 0 and "runtime error" not in text, text[-3000:]
    assert re.search(r"^20000 passed, 0 failed$", r.stdout, flags=re.M), text[-3000:]


@pytest.mark.arm("ur5")
def test_ur5_fixed_on_the_cortex_m4f(arm_gen):
    """`make fixed-arm` for the UR5: the harness on qemu's mps2-an386, 5,000 inputs;
    the harness object calls exactly the kernels the header announces (its
    undefined ur5x_ symbols), sincos and sqrt."""
    need("make", "make")
    need("arm-none-eabi-gcc", "gcc-arm-none-eabi")
    need("arm-none-eabi-nm", "gcc-arm-none-eabi")
    need("qemu-system-arm", "qemu-system-arm")
    need("timeout", "coreutils")
    model, out, _ = arm_gen("ur5")
    build = BUILD / "arm-ur5-build"
    r = make("fixed-arm", (out, out / "golden"), build=build, extra=["QEMU_TIMEOUT=120"],
             timeout=300)
    text = r.stdout + r.stderr
    assert r.returncode == 0, text[-3000:]
    assert re.search(r"^5000 passed, 0 failed$", r.stdout, flags=re.M), text[-3000:]
    nm = subprocess.run(["arm-none-eabi-nm", "-u", str(build / "fixed" / "arm" / "fuzz_fixed.o")],
                        capture_output=True, text=True, check=True).stdout
    called = {ln.split()[-1] for ln in nm.splitlines() if ln.split()[-1].startswith("ur5x_")}
    assert called == {f"ur5x_{k}" for k in fixed_has(out, "ur5")} | {"ur5x_sincos", "ur5x_sqrt"}


# mutants of the SCARA's fixed kernels: what -> (a pattern of its generated lines, the
# mutant of the match); the constants come from the generation, not from here
SCARA_MUTANTS = {
    # D_22 (the second joint's inertia, a constant) 0.1 % too large: inverse_dynamics
    # and energy no longer agree with D within the bounds
    "mass_matrix_entry": (r"^    D\[5\] = (\d+);$",
                          lambda m: f"    D[5] = {int(m[1]) + int(m[1]) // 1000};"),
    # one word past D[16]: the guard after the output
    "write_past_the_output": (r"^(    D\[15\] = [^;]+;\n)(    return st;)$",
                              lambda m: f"{m[1]}    D[16] = 0;\n{m[2]}"),
    # c[3] never written: the two calls into differently filled buffers differ
    "output_not_written": (r"^    c\[3\] = 0;\n", lambda m: ""),
    # h_2 off by 4 units against qd^T H_2 qd (and tau = D qdd + h + c without friction)
    "coriolis_term": (r"^    h\[1\] = (scarax_n_\(.+\));$", lambda m: f"    h[1] = {m[1]} + 4;"),
}


def scara_mutant(src: str, what: str) -> str:
    pattern, repl = SCARA_MUTANTS[what]
    found = list(re.finditer(pattern, src, flags=re.M))
    assert len(found) == 1, (what, len(found))
    return src[:found[0].start()] + repl(found[0]) + src[found[0].end():]


@pytest.mark.arm("scara")
@pytest.mark.parametrize("mutant", list(SCARA_MUTANTS))
def test_the_fixed_harness_catches_a_broken_scara(mutant, arm_gen):
    """Each mutant builds through the Makefile's own rule (a compile failure cannot
    pass for a detection) and must stop the harness's replay by its own abort():
    SIGABRT, no closing line, no UBSan report. The unmutated SCARA passing the
    same replay is test_arm_fixed_harness_on_the_host."""
    need("make", "make")
    need("gcc", "gcc")
    model, out, _ = arm_gen("scara")
    gen = BUILD / f"arm-scara-mutant-{mutant}"
    if gen.exists():
        shutil.rmtree(gen)
    (gen / "fixed").mkdir(parents=True)
    shutil.copytree(out / "golden", gen / "golden")
    shutil.copy(out / "fixed" / "scara.h", gen / "fixed" / "scara.h")
    src = (out / "fixed" / "scara.c").read_text()
    (gen / "fixed" / "scara.c").write_text(scara_mutant(src, mutant))
    r = fixed_harness(gen, gen / "build", 20000)
    text = r.stdout + r.stderr
    assert r.returncode == -signal.SIGABRT, (r.returncode, text[-2000:])
    assert not re.search(r"^\d+ passed", r.stdout, flags=re.M), text[-2000:]
    assert "runtime error" not in text, text[-2000:]


# the fixed variant against the golden vectors (c_tests/golden_fixed.c): the cases
# whose inputs the fixed formats hold exactly, within the fixed header's bounds
FIXED_GOLDEN_LINE = re.compile(r"^(\w+) +(\d+) passed, (\d+) failed, +(\d+) skipped .*"
                               r"worst \|error\| / bound (\S+)$", flags=re.M)


def fixed_golden_lines(stdout: str) -> dict:
    """kernel -> (passed, failed, skipped, worst |error| / bound)."""
    return {m[1]: (int(m[2]), int(m[3]), int(m[4]), float(m[5]))
            for m in FIXED_GOLDEN_LINE.finditer(stdout)}


# the golden cases each arm's inputs put on the fixed grid (of 27 expression vectors;
# the others have an input below the grid's resolution in float32, or at a limit
# that float32 rounds outside the domain): at least these must be checked
FIXED_GOLDEN_MIN = {"ur5": 27, "planar2": 24, "scara": 20}


@pytest.mark.parametrize("name", ["planar2", "scara", "ur5"])
def test_arm_fixed_against_the_golden_vectors(name, arm_gen):
    """`make fixed-golden` (UBSan, range checks): every kernel the fixed header
    announces and the golden header has cases for, each checked case within the
    header's bounds of the golden reference, and no bound a loose one (the worst
    ratio above 0.05: the bounds are within a factor 20 of the errors seen)."""
    need("make", "make")
    need("gcc", "gcc")
    model, out, _ = arm_gen(name)
    r = make("fixed-golden", (out, out / "golden"), build=BUILD / f"arm-{name}-build")
    text = r.stdout + r.stderr
    assert r.returncode == 0 and "runtime error" not in text, text[-3000:]
    passed, failed = closing_line(r.stdout)
    lines = fixed_golden_lines(r.stdout)
    has = [k for k in fixed_has(out, model.prefix) if k not in ("ik", "ik_newton")]
    assert sorted(lines) == sorted(has), (lines, has)
    assert failed == 0 and passed == sum(v[0] for v in lines.values())
    for k, (p, f, skipped, worst) in lines.items():
        if k == "forward_dynamics" and name == "scara":
            # the wrist's torque of every round trip is below 0.5 N m, off the
            # Q7.24 grid in float32: no case; the planar arm's and the KR 6's are
            continue
        if k == "joint_velocity" and model.n != 3:
            # the regular cases only, those whose inputs the formats hold (none of the
            # planar arm's): each within its bound (failed == 0 above); that bound,
            # Wedin's perturbation bound over the interval enclosure of J, is sound and
            # loose, so it is not held to the factor 20 (tests/test_arms.py holds these
            # kernels to Pinocchio's J^+ v)
            assert worst <= 1.0, (k, worst)
            continue
        # the forward dynamics: the round trips whose inputs the formats hold
        least = 10 if k == "forward_dynamics" else FIXED_GOLDEN_MIN[name]
        assert p >= least, (k, p, skipped)
        assert 0.05 < worst <= 1.0, (k, worst)


@pytest.mark.arm("ur5")
def test_ur5_fixed_against_the_golden_vectors_on_the_cortex_m4f(arm_gen):
    """`make fixed-golden-arm`: the same checks on qemu's mps2-an386, the same counts."""
    need("make", "make")
    need("arm-none-eabi-gcc", "gcc-arm-none-eabi")
    need("qemu-system-arm", "qemu-system-arm")
    need("timeout", "coreutils")
    model, out, _ = arm_gen("ur5")
    r = make("fixed-golden-arm", (out, out / "golden"), build=BUILD / "arm-ur5-build",
             extra=["QEMU_TIMEOUT=120"], timeout=300)
    text = r.stdout + r.stderr
    assert r.returncode == 0, text[-3000:]
    passed, failed = closing_line(r.stdout)
    lines = fixed_golden_lines(r.stdout)
    expr = {k: v for k, v in lines.items() if k != "joint_velocity"}
    assert failed == 0 and len(expr) >= 10 and all(v[0] == 27 for v in expr.values()), \
        text[-3000:]
    assert passed == sum(v[0] for v in lines.values()), text[-3000:]


@pytest.mark.arm("scara")
def test_the_fixed_golden_check_holds_each_output_to_its_bound(arm_gen):
    """A SCARA whose constant D_22 is off by its header bound + 1 unit (its error
    then exceeds the bound by at least half a unit: the constant is within half a
    unit of the exact value) fails exactly the mass matrix's checked cases, and only
    that output; the harness's identities need not see it."""
    need("make", "make")
    need("gcc", "gcc")
    model, out, _ = arm_gen("scara")
    gen = BUILD / "arm-scara-mutant-golden"
    if gen.exists():
        shutil.rmtree(gen)
    (gen / "fixed").mkdir(parents=True)
    shutil.copytree(out / "golden", gen / "golden")
    hdr = (out / "fixed" / "scara.h").read_text()
    (gen / "fixed" / "scara.h").write_text(hdr)
    err = int(re.search(r"#define SCARAX_MASS_MATRIX_D5_ERR \((\d+)\)", hdr)[1])
    src = (out / "fixed" / "scara.c").read_text()
    found = re.findall(r"^    D\[5\] = (\d+);$", src, flags=re.M)
    assert len(found) == 1
    (gen / "fixed" / "scara.c").write_text(src.replace(
        f"    D[5] = {found[0]};\n", f"    D[5] = {int(found[0]) + err + 1};\n"))
    r = make("fixed-golden", (gen, gen / "golden"), build=gen / "build", extra=["-k"])
    assert r.returncode != 0 and "runtime error" not in r.stdout + r.stderr
    lines = fixed_golden_lines(r.stdout)
    mm = lines.pop("mass_matrix")
    assert mm[0] == 0 and mm[1] >= FIXED_GOLDEN_MIN["scara"], mm
    assert all(f == 0 for _, f, _, _ in lines.values()), lines
    exe = gen / "build" / "fixed" / "host" / "golden_fixed"
    v = subprocess.run([str(exe), "-v"], capture_output=True, text=True, timeout=60).stdout
    fails = [ln for ln in v.splitlines() if ln.startswith("FAIL")]
    assert fails and all(ln.startswith("FAIL mass_matrix[") and " output 5:" in ln
                         for ln in fails), fails[:5]


# --------------------------------------------------------------------------
# what the golden headers carry


@pytest.mark.parametrize("name", list(ARMS))
def test_arm_golden_header(name, arm_gen):
    model, _, ks = arm_gen(name)
    _, text = golden_text(arm_gen, name)
    n = model.n
    assert int(re.search(r"#define KR6G_NJ (\d+)", text)[1]) == n
    # the chain table: one row per factor of the model's chain, in order
    rows = [top_fields(r) for r in top_fields(c_array(text, "kr6g_chain"))]
    assert len(rows) == len(model.chain) == int(re.search(r"#define KR6G_NFACTORS (\d+)", text)[1])
    for (kind, axis, joint, sign, value), f in zip(rows, model.chain):
        assert int(kind) == (0 if f.kind[0] == "R" else 1)
        assert int(axis) == "xyz".index(f.kind[1])
        assert int(joint) == (-1 if f.joint is None else f.joint)
        if f.joint is None:
            assert float(value) == f.value
        else:
            assert int(sign) == f.sign
    kinds = [int(x) for x in top_fields(c_array(text, "kr6g_joint_kind"))]
    assert kinds == [0 if j.revolute else 1 for j in model.joints]
    # every kernel's argument sizes, as its signature has them
    sizes = dict(re.findall(r"#define KR6G_SIZE_(\w+) (\d+)", text))
    assert sizes == {f"{k.name}_{a.name}": str(a.size) for k in ks.kernels for a in k.args}
    assert "KR6G_N_IK" not in text  # no closed form for these chains
    # no KR 6 constant: the runner's FK is the table's
    assert not re.search(r"#define KR6G_(L[1-4]|ALPHA|BETA)\b", text)
    # Newton: the angles held only where the solution is locally unique (n <= 3)
    newton = [top_fields(r) for r in top_fields(c_array(text, "kr6g_newton_cases"))]
    modes = {f[5] for f in newton if f[-1].startswith('"warm start')}
    assert modes == ({"0"} if n <= 3 else {"4"})
    assert sum(f[-1].startswith('"warm start') for f in newton) >= 5
    # every arm here has a singularity inside its limits and a target out of its reach
    assert "singular J (the search's smallest sigma bound): damped, bounded" in text
    assert "target out of the arm's reach: not converged, finite" in text
    assert "Left out" not in text


@pytest.mark.arm("scara")
def test_golden_reproducible_for_another_arm(arm_gen):
    """The SCARA's golden header, byte for byte, under another PYTHONHASHSEED."""
    _, text = golden_text(arm_gen, "scara")
    code = ("import hashlib; from kr6gen.pipeline import build_kernels; "
            "from kr6gen.model import load_model; from kr6gen.golden import golden_files; "
            f"fs = golden_files(build_kernels(load_model({str(DATA / 'scara.toml')!r}))); "
            "print(hashlib.sha256(fs['golden/scara_golden.h'].encode()).hexdigest())")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO,
                       env={**os.environ, "PYTHONHASHSEED": "977"}, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == hashlib.sha256(text.encode()).hexdigest()


def _copy(arm_gen, name: str, tag: str) -> tuple[Path, Path]:
    model, out, _ = arm_gen(name)
    dst = BUILD / f"arm-{name}-{tag}"
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(out, dst)
    return dst, dst / "golden"


@pytest.mark.arm("planar2")
def test_runner_fk_catches_a_wrong_table_and_an_early_stop(arm_gen):
    """Mutants of the planar arm: a link length off by 1 mm in the golden header's
    factor table (the kernels untouched), and a Newton kernel whose stopping rule
    is 100 times too loose (|f|^2 <= 1e4 tol^2). The runner's own FK must fail
    converged Newton cases, and nothing else may fail."""
    need("make", "make")
    need("gcc", "gcc")
    # the table: Tx(L1) = 0.5 -> 0.501
    g, gd = _copy(arm_gen, "planar2", "table")
    h = gd / "planar2_golden.h"
    text = h.read_text()
    assert text.count("{1, 0, -1, 1, 0.5}") == 1
    h.write_text(text.replace("{1, 0, -1, 1, 0.5}", "{1, 0, -1, 1, 0.501}"))
    # the kernel: |f| <= 100 tol instead of tol
    k, kd = _copy(arm_gen, "planar2", "stop")
    for v in ("f64", "f32"):
        src = k / v / "planar2.c"
        text = src.read_text()
        assert text.count("r2 <= tol * tol") == 2
        src.write_text(text.replace("r2 <= tol * tol", "r2 <= 1e4F * tol * tol"
                                    if v == "f32" else "r2 <= 1e4 * tol * tol"))
    for tag, dirs in (("table", (g, gd)), ("stop", (k, kd))):
        for v in ("f64", "f32"):
            r = make(f"run-gcc-{v}", dirs, build=BUILD / f"arm-planar2-{tag}-build")
            passed, failed = closing_line(r.stdout)
            fails = [ln for ln in r.stdout.splitlines() if ln.startswith("FAIL")]
            assert r.returncode != 0 and failed == len(fails) > 0, (tag, v)
            # the table: only the residuals (the kernel's angles are right); the early
            # stop: the residuals, or the angles where they are checked
            caught = ("FK residual",) if tag == "table" else ("FK residual", "|q - q_expected|")
            assert all(ln.startswith("FAIL ik_newton[") and "warm start" in ln
                       and any(c in ln for c in caught) for ln in fails), (tag, v, fails)
            assert any("FK residual" in ln for ln in fails), (tag, v, fails)
            assert passed + failed == golden_counts(gd, "planar2")


# --------------------------------------------------------------------------
# the pieces, against independent references


def fk_runner(model, q) -> np.ndarray:
    """c_tests/runner.c's fk_ref, operation for operation, in Python floats (libm's
    cos and sin, IEEE double arithmetic)."""
    R = [[1.0 if i == k else 0.0 for k in range(3)] for i in range(3)]
    p = [0.0, 0.0, 0.0]
    for f in model.chain:
        k = "xyz".index(f.kind[1])
        x = f.value if f.joint is None else (-q[f.joint] if f.sign < 0 else q[f.joint])
        if f.kind[0] == "T":
            for i in range(3):
                p[i] += R[i][k] * x
        else:
            c, s = math.cos(x), math.sin(x)
            u, w = (k + 1) % 3, (k + 2) % 3
            for i in range(3):
                a, b = R[i][u], R[i][w]
                R[i][u] = a * c + b * s
                R[i][w] = b * c - a * s
    return np.array(p)


def fk_exact(model, q) -> list:
    """The chain's end position in mpmath at 40 digits: the product of its factors,
    quarter turns exact, other constant angles the doubles' cos and sin (the
    model's own convention, kr6gen.derive.serial.exact_angle)."""
    with mpmath.workdps(40):
        T = mpmath.eye(4)
        for f in model.chain:
            k = "xyz".index(f.kind[1])
            x = f.value if f.joint is None else f.sign * mpmath.mpf(float(q[f.joint]))
            M = mpmath.eye(4)
            if f.kind[0] == "T":
                M[k, 3] = mpmath.mpf(x)
            else:
                if f.joint is None:
                    t = x / (math.pi / 2)
                    if abs(t - round(t)) < 1e-12:
                        c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][int(round(t)) % 4]
                    else:
                        c, s = math.cos(x), math.sin(x)
                    c, s = mpmath.mpf(c), mpmath.mpf(s)
                else:
                    c, s = mpmath.cos(x), mpmath.sin(x)
                u, w = (k + 1) % 3, (k + 2) % 3
                M[u, u], M[u, w], M[w, u], M[w, w] = c, -s, s, c
            T = T * M
        return [T[i, 3] for i in range(3)]


def test_fk_table_error_bounds_the_runners_fk():
    """|fk_ref - exact| <= fk_table_error over 300 samples within the limits of the
    KR 6, the planar arm, the SCARA and the Puma 560's DH table, and the bound is
    not vacuous (within 1e4 of the largest error seen)."""
    from kr6gen.golden import fk_table_error

    for path in (None, DATA / "planar2.toml", DATA / "scara.toml", DATA / "puma560_dh.toml"):
        m = load_model(path)
        bound = fk_table_error(m)
        worst = 0.0
        for q in cases.joint_samples(m, 300, seed=3):
            got = fk_runner(m, q)
            exact = fk_exact(m, q)
            err = math.sqrt(sum(float(got[i] - exact[i]) ** 2 for i in range(3)))
            worst = max(worst, err)
        assert 0.0 < worst <= bound <= 1e4 * worst, (m.name, worst, bound)


def test_near_singular_search():
    """On the planar arm, with its position Jacobian written by hand (independent of
    the kernels) and the kernels' bound from its entries: the search finds the
    stretched arm, q2 = 0 (the middle of q2's range), within its finest step, the
    same configurations twice, smallest first, inside the limits."""
    m = load_model(DATA / "planar2.toml")
    L1, L2 = 0.5, 0.4

    def measure(q):
        with mpmath.workdps(20):
            q1, q2 = (mpmath.mpf(x) for x in q)
            s1, c1 = mpmath.sin(q1), mpmath.cos(q1)
            s12, c12 = mpmath.sin(q1 + q2), mpmath.cos(q1 + q2)
            J = [[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12], [0, 0]]
            return damping.bound_mp(J)

    a = cases.near_singular(m, measure, count=3)
    b = cases.near_singular(m, measure, count=3)
    assert [list(q) for q, _ in a] == [list(q) for q, _ in b]
    q, v = a[0]
    width = m.upper[1] - m.lower[1]
    assert abs(q[1]) <= width / 1024 and v <= 1e-3
    assert all(v0 <= v1 for (_, v0), (_, v1) in zip(a, a[1:]))
    for q, _ in a:
        assert np.all(q >= m.lower) and np.all(q <= m.upper)


def test_range_ends():
    m = load_model(DATA / "scara.toml")
    ends = cases.range_ends(m)
    lo, hi = m.lower, m.upper
    assert ends.shape == (4, 4)
    assert list(ends[0]) == list(lo) and list(ends[1]) == list(hi)
    assert list(ends[2]) == [lo[0], hi[1], lo[2], hi[3]]
    assert list(ends[3]) == [hi[0], lo[1], hi[2], lo[3]]


POLAR = """
[robot]
name = "polar test arm"
prefix = "polar"
[chain]
factors = ["Rz(q1)", "Tz(0.3)", "Tx(q2)"]
[[joints]]
name = "q1"
lower_deg = -170.0
upper_deg = 170.0
max_speed_deg_s = 90.0
max_accel_deg_s2 = 180.0
source = "test"
[[joints]]
name = "q2"
type = "prismatic"
lower_m = 0.1
upper_m = 0.5
max_speed_m_s = 0.5
max_accel_m_s2 = 1.0
source = "test"
[gravity]
vector = [0.0, 0.0, -9.81]
[[links]]
form = "central"
frame = "joint"
mass = 2.0
com = [0.0, 0.0, 0.1]
inertia = { xx = 0.01, yy = 0.01, zz = 0.005, xy = 0.0, xz = 0.0, yz = 0.0 }
products = "tensor"
source = "test"
[[links]]
form = "central"
frame = "joint"
mass = 1.0
com = [-0.1, 0.0, 0.0]
inertia = { xx = 0.001, yy = 0.004, zz = 0.004, xy = 0.0, xz = 0.0, yz = 0.0 }
products = "tensor"
source = "test"
"""


def test_far_targets():
    """The SCARA's quill is vertical in every configuration: its targets lie in the
    horizontal plane, at least 0.5 P from every position the chain reaches with its
    joints anywhere (sampled: angles over +-4 pi, the quill over +-100 m); a polar arm
    whose prismatic axis turns with its base joint has none; an arm of revolute
    joints (the KR 6) has two, 1.5 times the sum of its translations out."""
    m = load_model(DATA / "scara.toml")
    assert cases.prismatic_directions(m) == [[0, 0, 1]]
    far = cases.far_targets(m)
    assert len(far) == 2
    rng = np.random.default_rng(8)
    for t, dist in far:
        assert t[2] == 0.0 and dist == pytest.approx(0.5 * 0.95)
        for _ in range(2000):
            q = rng.uniform(-4 * np.pi, 4 * np.pi, size=4)
            q[2] = rng.uniform(-100.0, 100.0)
            assert np.linalg.norm(fk_runner(m, q) - t) >= dist
    polar = parse_model(POLAR)
    assert cases.prismatic_directions(polar) is None and cases.far_targets(polar) == []
    kr6 = load_model()
    far = cases.far_targets(kr6)
    P = sum(abs(f.value) for f in kr6.chain if f.kind[0] == "T")
    assert [d for _, d in far] == [0.5 * P] * 2
    assert all(np.linalg.norm(t) == pytest.approx(1.5 * P) for t, _ in far)


def test_regular_solution_and_the_damping_bound():
    """regular_solution is numpy's pseudo-inverse solution (least squares for n < 3,
    minimum norm for n > 3, J^-1 v for n = 3) to 1e-12 on well-conditioned J
    (kappa <= 100: the pseudo-inverse in double is within ~1e-14 of it);
    damping.bound_mp is damping.sigma_bound (from an SVD) to 1e-12, n = 1..7."""
    from kr6gen.golden import regular_solution

    rng = np.random.default_rng(12)
    for n in range(1, 8):
        tried = 0
        while tried < 4:
            J = rng.standard_normal((3, n))
            s = np.linalg.svd(J, compute_uv=False)
            if s[0] / s[-1] > 100:
                continue
            tried += 1
            v = rng.standard_normal(3)
            with mpmath.workdps(30):
                x = regular_solution(mpmath.matrix(J.tolist()), mpmath.matrix(v.tolist()))
                x = np.array([float(a) for a in x])
                b = float(damping.bound_mp(J.tolist()))
            assert np.allclose(x, np.linalg.pinv(J) @ v, rtol=1e-12, atol=1e-12), n
            assert math.isclose(b, damping.sigma_bound(J, "f64", exact=True), rel_tol=1e-12)
            assert b <= s[-1] * (1 + 1e-12)


def test_wall_mounted_planar_arm(tmp_path):
    """The planar arm on a base turned by Ry(pi/2) before joint 1 (its plane now the
    base frame's y-z plane, gravity still along -y: the same physics in another base
    frame): its kernels must pass their golden vectors."""
    need("make", "make")
    need("gcc", "gcc")
    from kr6gen.generate import write_fresh

    text = (DATA / "planar2.toml").read_text()
    old = 'factors = ["Rz(q1)", "Tx(L1)", "Rz(q2)", "Tx(L2)"]'
    assert text.count(old) == 1
    model = tmp_path / "wall.toml"
    model.write_text(text.replace(old, 'factors = ["Ry(pi/2)", "Rz(q1)", "Tx(L1)", "Rz(q2)", '
                                  '"Tx(L2)"]'))
    out = BUILD / "arm-wall"
    if out.exists():
        shutil.rmtree(out)
    write_fresh(out, model)
    r = make("run-gcc-f64", (out, out / "golden"), build=BUILD / "arm-wall-build")
    passed, failed = closing_line(r.stdout)
    assert failed == 0 and r.returncode == 0, "\n".join(
        ln for ln in r.stdout.splitlines() if ln.startswith("FAIL"))[:3000]
