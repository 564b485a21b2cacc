"""libFuzzer + ASan + UBSan over the fixed-point variant, for a fixed number of runs.

c_tests/fuzz/fuzz_fixed.c feeds every fixed-point kernel (the procedural ones
forward_dynamics, joint_velocity and ik included) in-domain (mapped) and
raw (mostly out-of-domain) int32 inputs, checks the documented statuses and
aborts on any sanitizer report or out-of-range int64 -> int32 narrowing
(KR6X_CHECK_RANGE). Skipped with a plain reason when clang or libFuzzer is
missing, but failed instead when CI=true.

Reproducible: a fixed -seed and a fixed -runs (not a time budget), so the
inputs tried do not depend on the machine's speed; -reload=0 (no time-driven
re-reading of the corpus folder) and -use_cmp=0: with comparison tracing the
same seed gave a different corpus from run to run (measured with clang 14: 3
runs of 100,000 gave 3 different final "DONE cov ft corp" lines; without it, 3
identical ones, at 30,000 and at 200,000 runs). The edge coverage reached was
the same either way (cov 439-440 with it, 439 without, measured): the harness
maps its words into the domains itself, so comparison-guided mutations add little.
-max_total_time is only a safety stop: reaching it fails the test (fewer runs
than asked). KR6_FUZZ_RUNS sets the runs for a longer campaign; with the default,
200,000 runs, the whole test (generation, compile, fuzzing) took about 11 s on a
loaded 2-core machine (the fuzzing about 5 s of it); it renders the session's
kernels of the KR 6 (conftest's `ks`) rather than deriving them again.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from kr6gen.fixedpoint import fixed_files

ROOT = Path(__file__).resolve().parents[1]
HARNESS = ROOT / "c_tests" / "fuzz" / "fuzz_fixed.c"
RUNS = int(os.environ.get("KR6_FUZZ_RUNS", "200000"))
SEED = 1  # libFuzzer -seed (0 would mean "pick one")
SAFETY_SECONDS = 600  # never reached on a working machine (about 5 s): a hang guard


def _missing(reason: str):
    if os.environ.get("CI") == "true":
        pytest.fail(f"fuzzing required on CI: {reason}")
    pytest.skip(reason)


def test_fuzz_fixed_variant(ks, tmp_path):
    clang = shutil.which("clang")
    if clang is None:
        _missing("clang not installed")
    src = tmp_path / "src"
    src.mkdir()
    # the session's kernels of the built-in model (conftest's `ks`), not a second derivation
    for rel, text in fixed_files(ks).items():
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
    r = subprocess.run([str(exe), f"-seed={SEED}", f"-runs={RUNS}", "-reload=0", "-use_cmp=0",
                        f"-max_total_time={SAFETY_SECONDS}", "-rss_limit_mb=0",
                        "-malloc_limit_mb=2048", f"-artifact_prefix={tmp_path}/",
                        "-max_len=128", str(corpus)], capture_output=True, text=True,
                       timeout=SAFETY_SECONDS + 120,
                       env=dict(os.environ, UBSAN_OPTIONS="halt_on_error=1"))
    tail = r.stderr[-3000:]
    assert r.returncode == 0, tail
    assert "runtime error" not in r.stderr and "ERROR: AddressSanitizer" not in r.stderr, tail
    assert f"INFO: Seed: {SEED}\n" in r.stderr, tail  # the seed was taken
    # every requested run was made: fewer means the safety stop ended the campaign
    done = re.findall(r"^Done (\d+) runs in", r.stderr, flags=re.M)
    assert done == [str(RUNS)], tail
    # the search went beyond the seeds: features (ft) grew from the seed corpus's
    ft = [int(x) for x in re.findall(r"^#\d+\s+(?:INITED|DONE)\s+cov: \d+ ft: (\d+)", r.stderr,
                                     flags=re.M)]
    assert len(ft) == 2 and ft[1] > ft[0], tail
