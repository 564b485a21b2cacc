"""The any-arm parts of the benchmark harness, without compiling or timing anything:
the manifest as the source of the kernels' signatures, Pinocchio's model of an
arm as the C++ driver rebuilds it, the plain SymPy Newton-Euler baseline (its
numbers, not only its op counts), generation measured in a child process, and
the random chains of the derivation study."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys

import numpy as np
import pytest

from kr6gen.benchmarks import discover
from kr6gen.benchmarks.generation import run_measured

HAVE_PIN = importlib.util.find_spec("pinocchio") is not None
need_pin = pytest.mark.skipif(not HAVE_PIN, reason="pinocchio is not installed (pip install pin)")

EPS = np.finfo(float).eps


def test_variants_come_from_the_manifest(tmp_path):
    """Signatures from manifest.json: f64 first, an int output of one element is
    the C prototype's `int *iterations`, fixed point carries its fraction bits;
    a variant whose file is not the one the manifest hashes is refused."""
    from conftest import GENERATED

    notes = []
    vs = discover.find_variants(GENERATED, "kr6", notes)
    assert [v.name for v in vs][0] == "f64" and {"f32", "fixed"} <= {v.name for v in vs}
    f64 = vs[0]
    nt = f64.proto("ik_newton")
    it = next(a for a in nt.args if a.name == "iterations")
    assert it.pointer and it.size is None and it.out
    assert "int *iterations" in nt.signature()
    assert f64.proto("mass_matrix").outputs[0].size == 9
    fixed = next(v for v in vs if v.name == "fixed")
    assert fixed.real == "int32_t" and fixed.sincos and fixed.angle_frac
    assert all(a.frac is not None for p in fixed.protos for a in p.args
               if a.ctype == "int32_t" and a.size)
    assert not notes, notes

    # a hand-edited copy: the variant is left out and the note says why
    shutil.copytree(GENERATED, tmp_path / "g")
    src = tmp_path / "g" / "f32" / "kr6.c"
    src.write_text(src.read_text() + "\n/* edited */\n")
    notes = []
    vs = discover.find_variants(tmp_path / "g", "kr6", notes)
    assert "f32" not in {v.name for v in vs} and "f64" in {v.name for v in vs}
    assert any("f32" in n and "sha256" in n for n in notes), notes
    # no manifest: nothing to time, with the reason
    (tmp_path / "g" / "manifest.json").unlink()
    notes = []
    assert discover.find_variants(tmp_path / "g", "kr6", notes) == []
    assert "manifest" in notes[0]


def _rebuild(arm):
    """Pinocchio's model rebuilt from the driver's data as bench/pinocchio_arm.cpp
    does it (addJoint, appendBodyToJoint, addFrame), in Python."""
    import pinocchio as pin

    m = pin.Model()
    m.gravity.linear = arm.gravity
    parent = 0
    kinds = ["RX", "RY", "RZ", "PX", "PY", "PZ"]
    for j in range(arm.n):
        t = arm.types[j]
        jm = (getattr(pin, f"JointModel{kinds[t]}")() if t < 6 else
              pin.JointModelRevoluteUnaligned(arm.axes[j]) if t == 6 else
              pin.JointModelPrismaticUnaligned(arm.axes[j]))
        P = arm.placements[j]
        parent = m.addJoint(parent, jm, pin.SE3(P[:3, :3], P[:3, 3]), f"q{j + 1}")
        m.appendBodyToJoint(parent, pin.Inertia(arm.masses[j], arm.levers[j],
                                                arm.inertias[j]), pin.SE3.Identity())
    T = arm.tip_placement
    fid = m.addFrame(pin.Frame("tip", arm.tip_parent, pin.SE3(T[:3, :3], T[:3, 3]),
                               pin.FrameType.OP_FRAME))
    return m, fid


@need_pin
@pytest.mark.parametrize("which", ["ur5", "panda"])
def test_pinocchio_driver_data_is_pinocchios_own_model(which, tmp_path):
    """The data the C++ driver is built from reproduces Pinocchio's URDF parser's
    model of the arm (gripper fingers locked and massless): RNEA, CRBA, ABA and
    the tip frame's placement and Jacobian agree to a few ulp of the values (the
    same doubles through the same algorithm; the joint types are the parser's
    own, so only the order of a few products can differ: 1e3 eps)."""
    import pinocchio as pin
    from arms import URDF_ARMS
    from reference.pinocchio_urdf import arm_model, erd

    from kr6gen.benchmarks import pin_arm
    from kr6gen.model import load_model

    rel, joints, tip = URDF_ARMS[which]
    path = erd(rel)
    model = load_model(path)
    arm = pin_arm.parse(model, tmp_path)
    assert arm.joints == tuple(joints) and arm.tip == tip and arm.n == model.n
    src = pin_arm.data_source(arm)
    assert f"const int pin_nj = {model.n};" in src
    ref, rfid = arm_model(path, joints, tip)
    ref.gravity.linear = np.array(model.gravity, float)
    ours, fid = _rebuild(arm)
    rd, od = ref.createData(), ours.createData()
    rng = np.random.default_rng(3)
    tol = 1e3 * EPS
    for _ in range(5):
        q = rng.uniform(model.lower, model.upper)
        v, a = rng.uniform(-2, 2, model.n), rng.uniform(-3, 3, model.n)
        for f in (lambda m, d: pin.rnea(m, d, q, v, a), lambda m, d: pin.crba(m, d, q),
                  lambda m, d: pin.aba(m, d, q, v, a)):
            x, y = np.array(f(ref, rd)), np.array(f(ours, od))
            assert np.linalg.norm(x - y) <= tol * np.linalg.norm(x)
        pin.framesForwardKinematics(ref, rd, q)
        pin.framesForwardKinematics(ours, od, q)
        Mx, My = rd.oMf[rfid].homogeneous, od.oMf[fid].homogeneous
        assert np.abs(Mx - My).max() <= tol * max(1.0, np.abs(Mx).max())
        Jx = pin.computeFrameJacobian(ref, rd, q, rfid, pin.LOCAL_WORLD_ALIGNED)
        Jy = pin.computeFrameJacobian(ours, od, q, fid, pin.LOCAL_WORLD_ALIGNED)
        assert np.abs(Jx - Jy).max() <= tol * max(1.0, np.abs(Jx).max())


def _numeric(arm, kernel):
    """The SymPy Newton-Euler's outputs as a function of one state, in double."""
    import sympy as sp

    syms = [*arm.s, *arm.c, *arm.q, *arm.qd, *arm.qdd]
    f = sp.lambdify(syms, arm.outputs(kernel), "math")
    return lambda q, qd, qdd: np.array(f(*np.sin(q), *np.cos(q), *q, *qd, *qdd), float)


@need_pin
@pytest.mark.parametrize("arm_name", ["kr6", "chain4"])
def test_plain_sympy_newton_euler_is_the_arms_dynamics(arm_name):
    """The op-count baseline computes the arm's dynamics: its inverse dynamics,
    D (upper triangle, column by column) and gravity agree with Pinocchio's RNEA,
    CRBA and generalized gravity on the same numbers.  Both are double
    evaluations of a few hundred operations on terms up to about 1e2 times the
    result (gravity cancels): 1e3 ops * 1e2 * eps ~ 2e-11, so 1e-10 relative."""
    import pinocchio as pin

    from kr6gen.benchmarks import scaling, sympy_ne
    from kr6gen.benchmarks.pin_model import pin_model, python_model
    from kr6gen.model import load_model, parse_model

    model = load_model() if arm_name == "kr6" else \
        parse_model(scaling.random_chain_toml(4), "chain4.toml")
    pm = pin_model(model)
    if arm_name == "chain4":
        assert {b.kind for b in pm.bodies} == {"R", "P"}  # both joint kinds exercised
    arm = sympy_ne.Arm(pm)
    pmod = python_model(pm)
    pmod.gravity.linear = pm.gravity
    d = pmod.createData()
    rng = np.random.default_rng(11)
    n = model.n
    inv, grav, mass = (_numeric(arm, k) for k in ("inverse_dynamics", "gravity", "mass_matrix"))
    for _ in range(3):
        q = rng.uniform(model.lower, model.upper)
        qd, qdd = rng.uniform(-2, 2, n), rng.uniform(-4, 4, n)
        tau = inv(q, qd, qdd)
        ref = pin.rnea(pmod, d, q, qd, qdd)
        assert np.linalg.norm(tau - ref) <= 1e-10 * np.linalg.norm(ref)
        g = grav(q, qd, qdd)
        ref = pin.computeGeneralizedGravity(pmod, d, q)
        assert np.linalg.norm(g - ref) <= 1e-10 * np.linalg.norm(ref)
        upper = mass(q, qd, qdd)
        M = pin.crba(pmod, d, q)
        ref = np.array([M[i, k] for k in range(n) for i in range(k + 1)])
        assert np.linalg.norm(upper - ref) <= 1e-10 * np.linalg.norm(ref)


def test_sympy_ne_baseline_is_cached(tmp_path):
    """A second call reads the cache (keyed by the arm's numbers): the same counts."""
    from kr6gen.benchmarks import scaling, sympy_ne
    from kr6gen.model import parse_model

    model = parse_model(scaling.random_chain_toml(2), "chain2.toml")
    a = sympy_ne.baseline(model, tmp_path, kernels=("gravity",))
    assert a["cached"] == [] and a["kernels"]["gravity"]["ops"]["total"] > 0
    b = sympy_ne.baseline(model, tmp_path, kernels=("gravity", "mass_matrix"), compute=False)
    assert b["cached"] == ["gravity"] and b["missing"] == ["mass_matrix"]
    assert b["kernels"]["gravity"] == json.loads(json.dumps(a["kernels"]["gravity"]))
    other = parse_model(scaling.random_chain_toml(2, seed=5), "other.toml")
    assert sympy_ne.baseline(other, tmp_path, kernels=("gravity",), compute=False)["missing"]


def test_run_measured_reports_peak_memory_and_kills_at_the_limit():
    """The child's peak resident set covers what it touched (a 200 MB buffer), and
    a child over its time limit is killed and said to be."""
    code = "b = bytearray(200 * 1024 * 1024)\nfor i in range(0, len(b), 4096): b[i] = 1\n"
    r = run_measured([sys.executable, "-c", code])
    assert r["returncode"] == 0 and not r["timed_out"]
    assert r["max_rss_bytes"] >= 200 * 1024 * 1024
    r = run_measured([sys.executable, "-c", "import time; time.sleep(60)"], timeout=1.0)
    assert r["timed_out"] and r["returncode"] != 0 and r["seconds"] < 30


@pytest.mark.parametrize("n", [1, 3, 7])
def test_random_chains_are_valid_models(n):
    """The derivation study's chains pass the model's validation, with n joints."""
    from kr6gen.benchmarks import scaling
    from kr6gen.model import parse_model

    text = scaling.random_chain_toml(n)
    assert text == scaling.random_chain_toml(n)  # deterministic for a seed
    m = parse_model(text, f"chain{n}.toml")
    assert m.n == n
