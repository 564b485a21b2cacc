"""The benchmark harness (kr6gen bench): it runs on a tiny budget and writes
well-formed results.  Speed is never asserted here: only structure, and that
every baseline computes the same numbers as kernel it is compared with."""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from kr6gen import bench
from kr6gen.benchmarks import build as bbuild
from kr6gen.benchmarks import measure

HAVE_VALGRIND = shutil.which("valgrind") is not None
HAVE_PIN = importlib.util.find_spec("pinocchio") is not None
HAVE_MPL = importlib.util.find_spec("matplotlib") is not None


def _run(argv):
    p = argparse.ArgumentParser()
    bench.add_arguments(p)
    return bench.run(p.parse_args(argv))


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    argv = ["--quick", "--out", str(out), "--report", str(out / "BENCHMARKS.md"),
            "--chart", str(out / "bench.png")]
    assert _run(argv) == 0
    doc = json.loads((out / "bench.json").read_text())
    return out, doc


def test_quick_json_has_the_expected_keys(quick):
    out, doc = quick
    for key in ("schema", "command", "machine", "compiler", "flags", "method", "generated",
                "generation", "kernels", "baselines", "checks", "ik_stats", "results",
                "ratios", "targets", "paper_reference", "notes"):
        assert key in doc, key
    assert doc["quick"] is True
    assert doc["command"].startswith("kr6gen bench")
    assert doc["machine"]["cores"] >= 1 and doc["machine"]["cpu"]
    assert list(doc["flags"]["opt_levels"]) == ["O2"]
    assert doc["generation"]["groups"] and all(
        g["seconds"] is None or g["seconds"] >= 0 for g in doc["generation"]["groups"])


def test_every_generated_kernel_is_timed(quick):
    _, doc = quick
    variants = doc["generated"]["variants"]
    assert "f64" in variants
    for v, info in variants.items():
        if info["real"] is None:  # e.g. a fixed-point variant: reported as skipped
            assert any(s["variant"] == v for s in doc["generated"]["skipped"])
            continue
        for k in info["kernels"]:
            r = doc["results"][f"{v}/{k}"]
            t = r["ns"]["O2"]
            assert t["median"] > 0 and t["q1"] <= t["median"] <= t["q3"]
            assert t["batches"] == doc["method"]["reps"]


def test_op_counts_before_and_after_cse(quick):
    _, doc = quick
    inv = doc["kernels"]["inverse_dynamics"]
    for key in ("ops_before_cse", "ops_after_cse"):
        assert {"mul", "add", "div", "trig", "sqrt", "total"} <= set(inv[key])
    for k in doc["kernels"].values():
        if k["procedural"]:
            assert k["ops_before_cse"] is None


def test_baselines_and_ratios(quick):
    _, doc = quick
    for b in ("casadi", "casadi_model", "sympy"):
        assert doc["baselines"][b]["available"], doc["baselines"][b]
        assert f"{b}/inverse_dynamics" in doc["results"]
        assert doc["ratios"]["inverse_dynamics"][b]["O2"] > 0
    # the floor is the sin and cos the kernel's block computes: for the KR 6's
    # inverse dynamics those of q2 and q2 + q3 (kernels.best_block's choice)
    assert doc["results"]["f64/inverse_dynamics"]["floor"] == \
        "floor-f64/sin_q2_cos_q2_sin_q2q3_cos_q2q3"
    assert doc["ratios"]["inverse_dynamics"]["floor"]["O2"] > 0
    # quick leaves Pinocchio out and says why
    assert not doc["baselines"]["pinocchio"]["available"]
    assert doc["baselines"]["pinocchio"]["reason"]
    keys = {t["key"] for t in doc["targets"]}
    assert {"inverse_dynamics_vs_pinocchio", "ik_closed_form_ns", "ik_newton_warm_ns"} <= keys


def test_baselines_compute_the_same_numbers(quick):
    """Correctness, not speed: CasADi's and SymPy's code agree with kr6gen f64.

    The model-built CasADi baseline is an independent derivation (the chain of
    transforms and the Lagrangian by CasADi's automatic differentiation, from
    the URDF-level model): a modelling slip on either side (an axis, a sign, an
    inertia entry) moves results by far more than 1e-6, while two double
    evaluations of the same function differ by a few hundred ulp at most."""
    _, doc = quick
    checks = doc["checks"]["O2"]
    seen = set()
    for cid, c in checks.items():
        if cid.split("/")[0] in ("casadi", "casadi_model", "sympy"):
            seen.add(cid.split("/")[0])
            assert c["max_rel"] < 1e-12, (cid, c)
    assert seen == {"casadi", "casadi_model", "sympy"}
    from kr6gen.benchmarks.baselines import CASADI_MODEL_KERNELS
    assert {f"casadi_model/{k}" for k in CASADI_MODEL_KERNELS} <= set(checks)
    s = doc["ik_stats"]
    assert s["f64/ik_newton.converged"] == s["f64/ik_newton.solves"]
    assert s["f64/ik_newton.max_residual_m"] <= 1e-6


def test_op_counts_against_the_plain_sympy_newton_euler(quick):
    """The op-count baseline is in every run (cheap for 3 joints): kr6gen's count is
    the kernel's own (after CSE), the ratio is the two totals', and the targets of
    issue 17 evaluate it; the generation targets say a --quick run of the built-in
    arm does not measure the generation."""
    _, doc = quick
    ob = doc["op_baseline"]
    assert ob["sympy_ne"]["available"]
    for k in ("inverse_dynamics", "mass_matrix", "gravity"):
        r = ob["kernels"][k]
        assert r["kr6gen"] == doc["kernels"][k]["ops_after_cse"]
        assert r["sympy_ne"]["total"] > 0
        assert r["ratio"] == r["kr6gen"]["total"] / r["sympy_ne"]["total"]
    rows = {t["key"]: t for t in doc["arm_targets"]}
    assert rows["arm_ops_inverse_dynamics"]["value"] == ob["kernels"]["inverse_dynamics"]["ratio"]
    assert rows["arm_generation_seconds"]["met"] is None
    assert doc["generation"]["measured"] is None
    assert doc["model"]["n"] == 3


def test_report_and_chart(quick):
    out, doc = quick
    md = (out / "BENCHMARKS.md").read_text()
    for heading in ("## Reproduce", "## Machine and build", "## kr6gen kernels", "## Targets",
                    "0.55 ms", "### Targets for any arm (issue 17)",
                    "## Operations against a plain symbolic Newton-Euler"):
        assert heading in md
    if HAVE_MPL:
        assert (out / "bench.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.skipif(not HAVE_VALGRIND, reason="valgrind is not installed")
def test_callgrind_counts_are_repeatable(quick):
    out, doc = quick
    ins = doc["results"]["f64/inverse_dynamics"]["instructions"]["O2"]
    assert ins > 0
    binary = out / "build" / "O2" / "bench"
    cg = measure.run_callgrind(binary, 256, out / "again.out")
    fn = "bench_run_f64__inverse_dynamics"
    assert measure.inclusive(cg, fn) / 256 == ins


def test_parse_callgrind(tmp_path):
    f = tmp_path / "cg.out"
    f.write_text("version: 1\ncreator: test\npositions: line\nevents: Ir\n"
                 "fl=(1) a.c\nfn=(1) bench_run_x\n3 10\n+1 5\ncfl=(1)\ncfn=(2) kern\n"
                 "calls=4 7\n4 400\n"
                 "fn=(2)\n7 400\ncfn=(3) sincos\ncalls=2 0\n7 100\n"
                 "summary: 415\n")
    cg = measure.parse_callgrind(f)
    assert cg["self"]["bench_run_x"] == 15
    assert measure.inclusive(cg, "bench_run_x") == 415
    assert measure.inclusive(cg, "kern") == 500
    assert cg["calls"]["kern"]["sincos"] == (2, 100)


def test_a_missing_baseline_is_reported_and_the_run_goes_on(tmp_path, monkeypatch):
    monkeypatch.setattr(bbuild, "find_pinocchio",
                        lambda: bbuild.PinocchioSetup(False, "test: pretend it is absent"))
    argv = ["--quick", "--with-pinocchio", "--skip", "sympy", "--no-callgrind",
            "--out", str(tmp_path)]
    assert _run(argv) == 0
    doc = json.loads((tmp_path / "bench.json").read_text())
    assert doc["baselines"]["pinocchio"]["available"] is False
    assert "pretend" in doc["baselines"]["pinocchio"]["reason"]
    assert not doc["baselines"]["sympy"]["available"]
    assert not any(r["impl"] in ("pinocchio", "sympy") for r in doc["results"].values())
    assert "f64/inverse_dynamics" in doc["results"]


@pytest.mark.skipif(not HAVE_PIN, reason="pinocchio is not installed (pip install pin)")
def test_pinocchio_model_matches_kr6gen():
    """The robot Pinocchio is given (built in code and as URDF) is kr6gen's robot:
    RNEA, CRBA and gravity agree with the generated f64 kernels to 1e-9."""
    import pinocchio as pin

    from kr6gen.benchmarks.pin_model import pin_model, python_model, urdf
    from kr6gen.generate import DEFAULT_OUT
    from kr6gen.model import load_model
    from kr6gen.verify.build import build as cbuild

    model = load_model()
    pm = pin_model(model)
    m1 = python_model(pm)
    m2 = pin.buildModelFromXML(urdf(pm))
    m2.gravity.linear = pm.gravity
    lib, ffi = cbuild(DEFAULT_OUT / "f64", std="c89")
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(model.lower, model.upper)
        v = rng.uniform(-3, 3, 3)
        a = rng.uniform(-5, 5, 3)
        tau, D, c = ffi.new("double[3]"), ffi.new("double[9]"), ffi.new("double[3]")
        lib.kr6_inverse_dynamics(list(q), list(v), list(a), tau)
        lib.kr6_mass_matrix(list(q), D)
        lib.kr6_gravity(list(q), c)
        tau, D, c = np.array(list(tau)), np.array(list(D)).reshape(3, 3), np.array(list(c))
        for pm_ in (m1, m2):
            d = pm_.createData()
            t = pin.rnea(pm_, d, q, v, a)
            M = np.triu(pin.crba(pm_, d, q))
            M = M + np.triu(M, 1).T
            g = pin.computeGeneralizedGravity(pm_, d, q)
            assert np.linalg.norm(t - tau) <= 1e-9 * np.linalg.norm(tau)
            assert np.linalg.norm(M - D) <= 1e-9 * np.linalg.norm(D)
            assert np.linalg.norm(g - c) <= 1e-9 * np.linalg.norm(c)


@pytest.mark.skipif(os.environ.get("KR6GEN_BENCH_PINOCCHIO") != "1" or not HAVE_PIN,
                    reason="compiling Pinocchio takes about 2 minutes: set "
                           "KR6GEN_BENCH_PINOCCHIO=1 (and pip install pin) to run")
def test_quick_with_pinocchio(tmp_path):
    assert _run(["--quick", "--with-pinocchio", "--no-callgrind", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "bench.json").read_text())
    pin_ = doc["baselines"]["pinocchio"]
    assert pin_["available"] and pin_["agrees"], pin_
    # every algorithm of the driver, on Pinocchio's own parse of the arm's URDF
    assert set(pin_["agreement"]) == {f"pinocchio/{k}" for k in bench.pin_map(3)}
    assert all(v <= 1e-9 for v in pin_["agreement"].values()), pin_["agreement"]
    assert math.isfinite(doc["ratios"]["inverse_dynamics"]["pinocchio"]["O2"])


def test_m4f_instruction_counts_harness(tmp_path):
    """The Cortex-M4F harness cross-compiles both float variants with their trig
    floors and reads a count for every expression kernel (no value asserted)."""
    from conftest import GENERATED, need_tool

    from kr6gen.benchmarks import m4f
    from kr6gen.benchmarks.baselines import joints_spec

    need_tool("arm-none-eabi-gcc", "gcc-arm-none-eabi")
    need_tool("qemu-system-arm", "qemu-system-arm")
    spec = joints_spec((1, 2))
    r = m4f.measure(bench.REPO, GENERATED, tmp_path, [spec], 3)
    assert r["available"], r
    for v in ("f32", "f64"):
        got = r["results"][v]
        assert "error" not in got, got
        ctype = "float" if v == "f32" else "double"
        kernels = [n for n, _, _ in m4f._kernels((GENERATED / v / "kr6.h").read_text(), ctype, 3)]
        assert {"kr6_mass_matrix", "kr6_inverse_dynamics", "kr6_fk_pose"} <= set(kernels)
        expect = {k[len("kr6_"):] for k in kernels} | {"loop", "floor/sincos_q2q3",
                                                        "floor/libm_sincos_q2q3"}
        assert set(got) == expect
        # every count is a whole number of SysTick ticks (40 instructions) over the calls
        for name, x in got.items():
            assert x > 0 and math.isclose(x * m4f.CALLS / m4f.TICK_INSNS,
                                          round(x * m4f.CALLS / m4f.TICK_INSNS), abs_tol=1e-6)


def test_m4f_harness_serves_any_arm(tmp_path):
    """The same harness on another arm (the 2-joint planar arm, its own prefix and
    q[2] inputs): a count for every expression kernel of both float variants, and
    the arm's inverse dynamics costs more instructions than its gravity alone."""
    from conftest import generation_of, need_tool

    from kr6gen.benchmarks import m4f

    need_tool("arm-none-eabi-gcc", "gcc-arm-none-eabi")
    need_tool("qemu-system-arm", "qemu-system-arm")
    m, _, files = generation_of(Path(__file__).parent / "data" / "planar2.toml")
    gen = tmp_path / "generated"
    for rel, text in files.items():
        (gen / rel).parent.mkdir(parents=True, exist_ok=True)
        (gen / rel).write_text(text)
    r = m4f.measure(bench.REPO, gen, tmp_path / "build", [], m.n, prefix=m.prefix)
    assert r["available"], r
    for v in ("f32", "f64"):
        got = r["results"][v]
        assert "error" not in got, got
        ctype = "float" if v == "f32" else "double"
        kernels = m4f._kernels((gen / v / f"{m.prefix}.h").read_text(), ctype, m.n)
        assert {f"{m.prefix}_inverse_dynamics", f"{m.prefix}_gravity"} <= {k for k, _, _ in kernels}
        assert set(got) == {k[len(m.prefix) + 1:] for k, _, _ in kernels} | {"loop"}
        assert got["inverse_dynamics"] > got["gravity"] > got["loop"] > 0


def test_any_arm_from_its_model_file(tmp_path):
    """`kr6gen bench --model` for another arm (the 2-link planar arm): the benchmark
    generates its kernels into OUT/generated in a measured child process and times
    every kernel with the shapes its manifest gives (n = 2), beside the baselines
    that apply; nothing about the KR 6 is assumed."""
    from conftest import REPO

    argv = ["--quick", "--no-callgrind", "--skip", "casadi", "--skip", "sympy", "--skip", "floor",
            "--model", str(REPO / "tests" / "data" / "planar2.toml"),
            "--out", str(tmp_path)]
    assert _run(argv) == 0
    doc = json.loads((tmp_path / "bench.json").read_text())
    assert doc["model"]["n"] == 2 and doc["generated"]["dir"] == str(tmp_path / "generated")
    man = json.loads((tmp_path / "generated" / "manifest.json").read_text())
    f64 = {k["name"]: k for k in man["variants"]["f64"]["kernels"]}
    assert [a["shape"] for a in f64["mass_matrix"]["args"]] == [[2], [4]]
    for k in ("inverse_dynamics", "mass_matrix", "gravity", "forward_dynamics", "fk_pose"):
        assert doc["results"][f"f64/{k}"]["ns"]["O2"]["median"] > 0
    g = doc["generation"]["measured"]
    assert g["returncode"] == 0 and g["seconds"] > 0 and g["max_rss_bytes"] > 0
    rows = {t["key"]: t for t in doc["arm_targets"]}
    assert rows["arm_generation_memory"]["value"] == g["max_rss_bytes"]
    assert rows["arm_generation_seconds"]["threshold"] == 60.0
    assert set(doc["op_baseline"]["kernels"]) == {"inverse_dynamics", "mass_matrix", "gravity"}
