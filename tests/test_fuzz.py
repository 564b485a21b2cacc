"""libFuzzer + ASan + UBSan over the fixed-point variant, for a bounded time.

c_tests/fuzz/fuzz_fixed.c feeds every fixed-point kernel (the procedural ones
forward_dynamics, joint_velocity and ik included) in-domain (mapped) and
raw (mostly out-of-domain) int32 inputs, checks the documented statuses and
aborts on any sanitizer report or out-of-range int64 -> int32 narrowing
(KR6X_CHECK_RANGE). Skipped with a plain reason when clang or libFuzzer is
missing, but failed instead when CI=true.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from kr6gen.fixedpoint import fixed_files
from kr6gen.kernels import build_kernels
from kr6gen.model import load_model

ROOT = Path(__file__).resolve().parents[1]
HARNESS = ROOT / "c_tests" / "fuzz" / "fuzz_fixed.c"
SECONDS = int(os.environ.get("KR6_FUZZ_SECONDS", "20"))


def _missing(reason: str):
    if os.environ.get("CI") == "true":
        pytest.fail(f"fuzzing required on CI: {reason}")
    pytest.skip(reason)


def test_fuzz_fixed_variant(tmp_path):
    clang = shutil.which("clang")
    if clang is None:
        _missing("clang not installed")
    src = tmp_path / "src"
    src.mkdir()
    for rel, text in fixed_files(build_kernels(load_model())).items():
        (src / Path(rel).name).write_text(text)
    exe = tmp_path / "fuzz_fixed"
    cmd = [clang, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Werror",
           "-O1", "-g", "-fsanitize=fuzzer,address,undefined,integer",
           "-fno-sanitize-recover=all", "-DKR6X_CHECK_RANGE", f"-I{src}", str(HARNESS),
           str(src / "kr6.c"), "-o", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0 and ("libclang_rt.fuzzer" in r.stderr or "fuzzer" in r.stderr
                              and "cannot find" in r.stderr):
        _missing(f"libFuzzer runtime missing: {r.stderr.strip()[:200]}")
    assert r.returncode == 0, r.stderr
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    # seeds: in-domain (mode 1) and raw (mode 0) inputs, the extremes
    (corpus / "zero").write_bytes(bytes(113))
    (corpus / "ones").write_bytes(b"\x01" + b"\xff" * 112)
    (corpus / "max").write_bytes(b"\x00" + b"\xff\xff\xff\x7f" * 28)
    (corpus / "min").write_bytes(b"\x01" + b"\x00\x00\x00\x80" * 28)
    (corpus / "branch3").write_bytes(b"\x07" + b"\x10\x32\x54\x06" * 28)
    # -rss_limit_mb=0: Linux carries ru_maxrss across fork and exec, so a child of a large
    # pytest process "starts" at the parent's peak RSS and libFuzzer would report a false
    # out-of-memory; a per-allocation limit catches real leaks instead. Crash artifacts go
    # to tmp_path, never into the working tree.
    r = subprocess.run([str(exe), f"-max_total_time={SECONDS}", "-rss_limit_mb=0",
                        "-malloc_limit_mb=2048", f"-artifact_prefix={tmp_path}/",
                        "-max_len=128", str(corpus)], capture_output=True, text=True,
                       timeout=SECONDS + 120, env=dict(os.environ, UBSAN_OPTIONS="halt_on_error=1"))
    tail = r.stderr[-3000:]
    assert r.returncode == 0, tail
    assert "runtime error" not in r.stderr and "ERROR: AddressSanitizer" not in r.stderr, tail
    runs = [line for line in r.stderr.splitlines() if line.startswith("Done ")]
    assert runs and int(runs[-1].split()[1]) > 1000, tail
