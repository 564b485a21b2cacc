"""The fixed-point variant in the pure-C tests: `make -C c_tests fixed` (host, UBSan,
every int64 -> int32 narrowing range-checked) and `make -C c_tests fixed-arm`
(Cortex-M4F on qemu), each replaying the property harness c_tests/fuzz/fuzz_fixed.c
on fixed-seed inputs; every check in it aborts, so a clean exit with its closing
line means every input passed. `make -C c_tests fixed-golden` holds the kernels to
the golden vectors (c_tests/golden_fixed.c)."""

from __future__ import annotations

import math
import re
import signal
import subprocess
from pathlib import Path

from conftest import GENERATED, REPO, need_tool


def _make(target: str, tmp_path) -> str:
    r = subprocess.run(["make", "-C", str(REPO / "c_tests"), target, f"GEN={GENERATED}",
                        f"BUILD={tmp_path}"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return r.stdout


def test_fixed_host_ubsan(tmp_path):
    need_tool("gcc", "gcc")
    out = _make("fixed", tmp_path)
    m = re.search(r"^(\d+) passed, 0 failed$", out, flags=re.M)
    assert m and int(m.group(1)) == 100000


def test_fixed_cortex_m4f(tmp_path):
    need_tool("arm-none-eabi-gcc", "gcc-arm-none-eabi")
    need_tool("qemu-system-arm", "qemu-system-arm")
    out = _make("fixed-arm", tmp_path)
    m = re.search(r"^(\d+) passed, 0 failed$", out, flags=re.M)
    assert m and int(m.group(1)) == 5000


def test_fixed_against_the_golden_vectors(tmp_path):
    """`make fixed-golden` (c_tests/golden_fixed.c, UBSan): every golden case of the KR 6
    whose inputs the fixed formats hold exactly, each output within the fixed header's
    bound of the golden reference; every kernel with golden values of its own (the
    expression kernels, forward dynamics, the regular joint velocities) has cases."""
    need_tool("gcc", "gcc")
    out = _make("fixed-golden", tmp_path)
    m = re.search(r"^(\d+) passed, 0 failed$", out, flags=re.M)
    kernels = re.findall(r"^(\w+) +(\d+) passed, 0 failed", out, flags=re.M)
    assert m and int(m.group(1)) == sum(int(k) for _, k in kernels), out[-3000:]
    assert {k for k, _ in kernels} == {
        "fk_pose", "fk_position", "jacobian", "geometric_jacobian", "mass_matrix",
        "coriolis_matrices", "coriolis", "gravity", "inverse_dynamics", "energy",
        "forward_dynamics", "joint_velocity"}
    assert all(int(k) >= 5 for _, k in kernels), kernels


def test_a_broken_kernel_fails(tmp_path):
    """The harness can fail: a kernel that ignores saturation is caught.

    The mutant must build through the Makefile's own rule (the strict flags of
    `make fixed`), so a compile failure cannot pass for a detection; then the
    harness's fixed-seed replay must stop by its own abort() (every check in it
    aborts, without a message): SIGABRT, no closing "N passed" line,
    and no UBSan report (UBSan, -fno-sanitize-recover, exits with a message
    instead). An unmutated build passing the same run is test_fixed_host_ubsan."""
    need_tool("gcc", "gcc")
    gen = tmp_path / "gen"
    (gen / "fixed").mkdir(parents=True)
    src = (GENERATED / "fixed" / "kr6.c").read_text()
    (gen / "fixed" / "kr6.h").write_text((GENERATED / "fixed" / "kr6.h").read_text())
    # every CLAMPED status becomes OK: the harness checks CLAMPED appears exactly
    # when an input is outside the domain
    mutated = src.replace("KR6X_CLAMPED", "0")
    assert mutated != src
    (gen / "fixed" / "kr6.c").write_text(mutated)
    build = tmp_path / "build"
    exe = build / "fixed" / "host" / "fuzz_fixed"  # the Makefile's $(FX)/host/fuzz_fixed
    r = subprocess.run(["make", "-C", str(REPO / "c_tests"), str(exe), f"GEN={gen}",
                        f"BUILD={build}"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and exe.is_file(), \
        "the mutant did not compile:\n" + r.stdout[-2000:] + r.stderr[-2000:]
    # its own fixed-seed replay (KR6X_FUZZ_N inputs; it stops at the first failing one)
    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=600)
    out = r.stdout + r.stderr
    assert r.returncode == -signal.SIGABRT, (r.returncode, out[-2000:])
    assert not re.search(r"^\d+ passed", r.stdout, flags=re.M), out[-2000:]
    assert "runtime error" not in out, out[-2000:]


def _harness(gen: Path, build: Path, n: int) -> subprocess.CompletedProcess:
    """Build the harness through the Makefile's own rule (the strict flags of `make
    fixed`) over gen/fixed and replay n of its fixed-seed inputs."""
    exe = build / "fixed" / "host" / "fuzz_fixed"  # the Makefile's $(FX)/host/fuzz_fixed
    r = subprocess.run(["make", "-C", str(REPO / "c_tests"), str(exe), f"GEN={gen}",
                        f"BUILD={build}"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and exe.is_file(), r.stdout[-2000:] + r.stderr[-2000:]
    return subprocess.run([str(exe), str(n)], capture_output=True, text=True, timeout=600)


def test_the_harness_holds_the_ik_to_the_angles_of_its_target(tmp_path):
    """The harness checks values, not only statuses: a target made by fk_position from
    in-domain angles q, with q_prev = q, must give back q1 (the representative nearest
    q_prev, within the header's bound), and LIMITS only for a solution outside the
    limits. A kr6x_ik whose q1 wrap uses half the joint range (what reading the limits
    at 2^-28 as 2^-29 did when a range passed 4 rad: an azimuth of 2.5 rad came back
    as -3.78 with LIMITS) is caught; its statuses alone looked consistent."""
    need_tool("gcc", "gcc")
    gen = tmp_path / "gen"
    (gen / "fixed").mkdir(parents=True)
    (gen / "fixed" / "kr6.h").write_text((GENERATED / "fixed" / "kr6.h").read_text())
    src = (GENERATED / "fixed" / "kr6.c").read_text()
    line = next(ln for ln in src.splitlines() if "q[0] = kr6x_wrap_(" in ln)
    lo, hi = re.findall(r"INT64_C\((-?\d+)\)", line)
    mutant = line.replace(f"INT64_C({lo})", f"INT64_C({int(lo) // 2})").replace(
        f"INT64_C({hi})", f"INT64_C({int(hi) // 2})")
    assert mutant != line
    (gen / "fixed" / "kr6.c").write_text(src.replace(line, mutant))
    r = _harness(gen, tmp_path / "build", 20000)
    assert r.returncode == -signal.SIGABRT, (r.returncode, (r.stdout + r.stderr)[-2000:])
    assert "runtime error" not in r.stdout + r.stderr


def test_the_harness_on_angles_in_q3_28(ks, tmp_path):
    """The same harness over the KR 6's kernels with q3 up to 235 deg (the angles in
    Q3.28 in every kernel): every check holds, the IK's against its targets' angles."""
    need_tool("gcc", "gcc")
    from kr6gen.fixedpoint import FixedDomain, fixed_files

    m = ks.model
    dom = FixedDomain.from_model(m)
    # the domain of tests/test_fixed_models.py's "q3 to 235 deg" (built once per session)
    dom = FixedDomain(q=dom.q[:2] + ((m.lower[2], math.radians(235.0)),), qd=dom.qd,
                      qdd=dom.qdd, source="the KR 6 with q3 up to 235 deg")
    gen = tmp_path / "gen"
    (gen / "fixed").mkdir(parents=True)
    files = fixed_files(ks, dom)
    assert "#define KR6X_Q_FRAC (28)" in files["fixed/kr6.h"]
    for rel, text in files.items():
        (gen / rel).write_text(text)
    r = _harness(gen, tmp_path / "build", 20000)
    assert r.returncode == 0 and "20000 passed, 0 failed" in r.stdout, r.stdout + r.stderr


def test_the_harness_builds_for_any_set_of_kernels(tmp_path):
    """A variant may leave out any kernel its integers cannot hold (the header's "not
    in this variant"): the harness compiles under the strict flags (-Werror, unused
    variables and functions included) with each of these kernels' KR6X_HAS_ removed,
    and with none of them announced; the identities it checks are those whose
    kernels are all present."""
    need_tool("gcc", "gcc")
    header = (GENERATED / "fixed" / "kr6.h").read_text()
    has = re.findall(r"^#define KR6X_HAS_(\w+) \(1\).*$", header, flags=re.M)
    assert len(has) == 14, has
    drops = [["MASS_MATRIX"], ["CORIOLIS"], ["GRAVITY"], ["FK_POSITION"], ["ENERGY"],
             ["CORIOLIS_MATRICES", "GEOMETRIC_JACOBIAN", "FK_POSE"],
             ["JOINT_VELOCITY", "IK_NEWTON", "IK"], has]
    for drop in drops:
        d = tmp_path / "_".join(drop)[:60]
        d.mkdir()
        lines = [ln for ln in header.splitlines()
                 if not any(ln.startswith(f"#define KR6X_HAS_{k} ") for k in drop)]
        assert len(lines) == len(header.splitlines()) - len(drop), drop
        (d / "kr6.h").write_text("\n".join(lines) + "\n")
        r = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion",
                            "-Werror", "-DKR6X_CHECK_RANGE", "-DKR6X_FUZZ_STANDALONE",
                            f"-I{d}", "-c", str(REPO / "c_tests" / "fuzz" / "fuzz_fixed.c"),
                            "-o", str(d / "fuzz_fixed.o")], capture_output=True, text=True)
        assert r.returncode == 0, (drop, r.stderr[-2000:])
        # it calls exactly the kernels left announced (and the elementary functions)
        nm = subprocess.run(["nm", "-u", str(d / "fuzz_fixed.o")], capture_output=True,
                            text=True, check=True).stdout
        called = {ln.split()[-1] for ln in nm.splitlines() if ln.split()[-1].startswith("kr6x_")}
        left = {f"kr6x_{k.lower()}" for k in has if k not in drop}
        assert called - {"kr6x_sincos", "kr6x_sqrt", "kr6x_atan2", "kr6x_rescale"} == left, drop
