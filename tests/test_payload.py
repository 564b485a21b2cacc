"""The runtime payload kernels ([payload_range]; kr6gen.payload, kr6gen.payload_kernels).

The SCARA (tests/data/scara.toml with a declared range) is generated and compiled
once: its f64 kernels at payloads p of the range equal the model with p baked
(its derivation with p as [payload]) and
Pinocchio with p appended as a body on the last link; f32 and fixed stay within
their stated bounds over the range; a payload outside the range is computed
as for any payload in f64 (no bound stated) and saturated with CLAMPED in fixed
point.  The UR5 (example-robot-data's URDF) checks the symbolic kernels against
Pinocchio without compiling."""

from __future__ import annotations

import dataclasses
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from kr6gen.codegen.variants import VARIANTS
from kr6gen.fields import ModelError
from kr6gen.model import load_model, parse_model
from kr6gen.payload import PayloadRange, baked, central, payload_parameters

DATA = Path(__file__).resolve().parent / "data"
RANGE = """
[payload_range]
mass = [0.0, 2.0]
com = [[-0.03, 0.03], [-0.03, 0.03], [-0.12, 0.0]]
inertia_max = 0.005
source = "example: grippers up to 2 kg"
"""
U64 = 2.0 ** -53


def scara_text(extra: str = RANGE) -> str:
    return (DATA / "scara.toml").read_text() + extra


@pytest.fixture(scope="module")
def scara():
    """(model, kernel set, {variant: CKernels}, FixedLib, files, generated folder) of the
    SCARA with the range."""
    from kr6gen.fixedpoint import build_fixed
    from kr6gen.fixedpoint.verify import FixedLib
    from kr6gen.generate import fresh_files, write_tree
    from kr6gen.verify.build import build
    from kr6gen.verify.check import CKernels

    model = parse_model(scara_text(), DATA / "scara_payload.toml")
    ks, files = fresh_files(model)
    out = Path(tempfile.mkdtemp(prefix="kr6gen-payload-")) / "generated"
    write_tree(out, files)
    libs = {}
    for name in ("f64", "f32"):
        v = VARIANTS[name]
        lib, ffi = build(out / name, prefix=model.prefix, std=v.std)
        libs[name] = CKernels(lib, ffi, v, model.prefix)
    lib, ffi = build(out / "fixed", prefix=model.prefix, std="c99")
    return model, ks, libs, FixedLib(lib, ffi, build_fixed(ks)), files, out


def kern(ks, name):
    return next(k for k in ks.kernels if k.name == name)


# -- the model file ------------------------------------------------------------------

@pytest.mark.parametrize("table, field, reason", [
    ("mass = [2.0, 1.0]\ncom = [[0, 0], [0, 0], [0, 0]]\ninertia_max = 0.0",
     "payload_range.mass", "lower 2 is above upper 1"),
    ("mass = [-1.0, 1.0]\ncom = [[0, 0], [0, 0], [0, 0]]\ninertia_max = 0.0",
     "payload_range.mass", "outside [0, 1e+06] kg"),
    ("mass = [0.0, 0.0]\ncom = [[0, 0], [0, 0], [0, 0]]\ninertia_max = 0.0",
     "payload_range.mass", "the upper mass must be > 0"),
    ("mass = [0.0, 1.0]\ncom = [[0, 0], [0, 0]]\ninertia_max = 0.0",
     "payload_range.com", "three [lower, upper] intervals"),
    ("mass = [0.0, 1.0]\ncom = [[0, 0], [0, 0], [0, 0]]\ninertia_max = -1.0",
     "payload_range.inertia_max", "outside [0, 1e+10]"),
    ("mass = [0.0, 1.0]\ncom = [[0, 0], [0, 0], [0, 0]]", "payload_range.inertia_max",
     "missing required key"),
    ("mass = [0.0, 1.0]\ncom = [[0, 0], [0, 0], [0, 0]]\ninertia_max = 0.0\nmax = 1",
     "payload_range.max", "unknown key"),
])
def test_range_refused(table, field, reason):
    text = scara_text(f'\n[payload_range]\n{table}\nsource = "test"\n')
    with pytest.raises(ModelError) as e:
        parse_model(text, "bad.toml")
    assert "bad.toml" in str(e.value) and field in str(e.value) and reason in str(e.value)


def test_parameter_box_encloses_the_range():
    """Every payload of the range (random masses, centres of mass and inertias, the
    box's corners) has its ten parameters inside parameter_box, and the samples are
    payloads of the range (their rounding to the 2^-36 grid: rel 1e-9 of the scale)."""
    pr = parse_model(scara_text(), "s.toml").payload_range
    box = np.array(pr.parameter_box())
    rng = np.random.default_rng(5)
    pts = []
    for _ in range(2000):
        m = rng.uniform(*pr.mass)
        c = [rng.choice([lo, hi]) if rng.random() < 0.5 else rng.uniform(lo, hi)
             for lo, hi in pr.com]
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        Ic = Q @ np.diag(rng.uniform(0, pr.inertia_max, 3)) @ Q.T
        pts.append(payload_parameters(m, c, Ic))
    pts = np.vstack([np.array(pts), pr.samples(64)])
    assert (pts >= box[:, 0]).all() and (pts <= box[:, 1]).all()
    assert all(pr.contains(p, rel=1e-9) for p in pr.samples(64))
    # central() inverts payload_parameters (round trip to float rounding)
    m, c, Ic = central(payload_parameters(1.5, [0.01, -0.02, -0.1], np.diag([1e-3, 2e-3, 2.5e-3])))
    assert abs(m - 1.5) == 0 and np.allclose(c, [0.01, -0.02, -0.1], rtol=0, atol=1e-15)
    assert np.allclose(Ic, np.diag([1e-3, 2e-3, 2.5e-3]), rtol=0, atol=1e-15)


def test_builtin_kr6_has_no_runtime_payload():
    m = load_model()
    assert m.payload_range is None
    from kr6gen.model import domain_box

    assert not any(k.startswith("payload") for k in domain_box(m))


# -- the SCARA, compiled ---------------------------------------------------------------

def _bound(block, variant, env):
    from kr6gen.verify.bounds import Evaluator

    dt = np.float64 if variant.name == "f64" else variant.np_dtype
    return Evaluator(variant, env, dt).block(block)


def _pin_with_payload(model, p):
    """Pinocchio's model of the arm (kr6gen's URDF of the model without [payload]) with
    the payload p appended as a body at the end frame, and the drives' armature."""
    import pinocchio as pin

    from kr6gen.benchmarks.pin_model import pin_model, urdf

    arm = dataclasses.replace(model, payload=None)
    path = Path(tempfile.mkdtemp(prefix="kr6gen-payload-pin-")) / "arm.urdf"
    path.write_text(urdf(pin_model(arm), arm.prefix))
    pm = pin.buildModelFromUrdf(str(path))
    pm.gravity.linear = np.array(model.gravity, float)
    fr = pm.frames[pm.getFrameId("end")]
    m, c, Ic = central(p)
    pm.appendBodyToJoint(fr.parentJoint, pin.Inertia(m, c, Ic), fr.placement)
    pm.armature = np.array(model.reflected_inertia)
    return pm


def _friction(model, qd):
    out = np.zeros(model.n)
    for i, j in enumerate(model.joints):
        d = j.drive
        if model.friction and d is not None:
            out[i] = d.viscous * qd[i] + d.coulomb * np.sign(qd[i]) + d.friction_offset
    return out


def _against_pinocchio(model, call, samples=20):
    """Pinocchio's rnea, crba and computeGeneralizedGravity with the payload appended,
    against call(name, q, qd, qdd, p) at payloads of the range: relative 1e-12 of the
    largest |value| (issue 17's f64 criterion against Pinocchio, whose own rounding
    has no bound)."""
    import pinocchio as pin

    from kr6gen.verify import cases

    q = cases.joint_samples(model, samples)
    qd, qdd = cases.velocity_samples(model, samples, seed=5)
    for p in model.payload_range.samples(17)[[0, 1, 16]]:
        pm = _pin_with_payload(model, p)
        data = pm.createData()
        for i in range(samples):
            tau = pin.rnea(pm, data, q[i], qd[i], qdd[i]) + _friction(model, qd[i])
            D = pin.crba(pm, data, q[i])
            D = np.triu(D) + np.triu(D, 1).T
            g = pin.computeGeneralizedGravity(pm, data, q[i])
            for name, ref in (("inverse_dynamics_payload", tau), ("mass_matrix_payload", D),
                              ("gravity_payload", g)):
                got = call(name, q[i], qd[i], qdd[i], p).reshape(ref.shape)
                scale = max(np.max(np.abs(ref)), 1e-300)
                assert np.max(np.abs(got - ref)) <= 1e-12 * scale, (name, i, got, ref)


def test_scara_against_pinocchio(scara):
    model, ks, libs, _, _, _ = scara
    ck = libs["f64"]

    def call(name, q, qd, qdd, p):
        k = kern(ks, name)
        pool = {"q": q, "qd": qd, "qdd": qdd, "payload": p}
        return ck.expr(k, [pool[a.name][None, :] for a in k.args if not a.out])[0]

    _against_pinocchio(model, call)


def test_scara_equals_baked(scara):
    """The compiled f64 and f32 runtime kernels at payloads of the range (the heaviest
    at a corner of the centre-of-mass box, a random one) equal the model with the
    payload baked (kr6gen.payload.baked, derived by serial_from_model's merge) within
    1.01 (B_C + B_baked), the two blocks' running error bounds at the input, and the
    interpreter of their own spec within theirs (kr6gen check's rows)."""
    from kr6gen.verify.check import check_expr
    from kr6gen.verify.payload_check import check_payload_baked

    model, ks, libs, _, _, _ = scara
    for name in ("f32", "f64"):
        for k in ks.kernels:
            if k.name.endswith("_payload"):
                for r in (check_expr(libs[name], ks, k, 40),
                          check_payload_baked(libs[name], ks, k, 20, payloads=2)):
                    assert r.ok and r.samples > 0, r


def test_scara_fixed_within_bounds(scara):
    """The fixed-point runtime kernels exist (proven over the range) and stay within
    their header's bound per output against mpmath over the payload box (random
    points and corners), with status OK."""
    from kr6gen.fixedpoint.verify import domain_points, measure

    model, ks, _, flib, files, _ = scara
    for name in ("mass_matrix_payload", "gravity_payload", "inverse_dynamics_payload"):
        fk = flib.by_name[name]
        assert next(a for a in fk.args if a.name == "payload").size == 10
        pts = domain_points(ks, fk, 30, corners=24)
        err, st, _ = measure(kern(ks, name), fk, flib, pts)
        b = np.array(next(a for a in fk.args if a.out).bounds)
        assert (st == 0).all() and (err <= b).all(), (name, err, b)
    h = files[f"fixed/{model.prefix}.h"]
    assert "scarax_inverse_dynamics_payload(" in h


def test_scara_outside_the_range(scara):
    """A payload outside the range: f64 computes the dynamics of that payload
    exactly as for any other (linear in it; equal to the baked model there), the
    fixed point saturates every parameter to its box and returns CLAMPED, its
    outputs those of the saturated payload."""
    from kr6gen.fixedpoint.verify import to_int
    from kr6gen.verify import cases
    from kr6gen.verify.payload_check import baked_block

    model, ks, libs, flib, _, _ = scara
    # 3 kg (the range: up to 2), its centre of mass 5 cm off the roll axis and 20 cm
    # below the flange (the box: 3 cm, 12 cm): outside the range, inside the Q2.29 of
    # the payload argument
    heavy = payload_parameters(3.0, [0.05, 0.0, -0.2], np.diag([0.02, 0.02, 0.03]))
    heavy = np.round(heavy * 2.0 ** 30) / 2.0 ** 30  # exact once baked
    assert not model.payload_range.contains(heavy)
    q = cases.joint_samples(model, 10)
    k = kern(ks, "gravity_payload")
    got = libs["f64"].expr(k, [q, np.tile(heavy, (10, 1))])
    env = {f"q[{i}]": q[:, i] for i in range(model.n)}
    env.update({f"payload[{i}]": np.full(10, heavy[i]) for i in range(10)})
    ref = _bound(baked_block(baked(model, heavy), "gravity_payload"), VARIANTS["f64"], env)
    cur = _bound(k.block, VARIANTS["f64"], env)
    for j, (t, _) in enumerate(k.block.outputs):
        tol = 1.01 * (np.broadcast_to(cur[t][1], (10,)) + np.broadcast_to(ref[t][1], (10,)))
        assert (np.abs(got[:, j] - np.broadcast_to(ref[t][0], (10,))) <= tol).all()
    fk = flib.by_name["gravity_payload"]
    qa, pa = [a for a in fk.args if not a.out]
    qi = np.clip(to_int(q, qa.f), qa.lo_int, qa.hi_int)
    pi = to_int(np.tile(heavy, (10, 1)), pa.f)
    clamped = np.clip(pi, pa.lo_int, pa.hi_int)
    assert (clamped != pi).any()
    out, st = flib.call_expr("gravity_payload", [qi, pi])
    out2, st2 = flib.call_expr("gravity_payload", [qi, clamped])
    from kr6gen.fixedpoint.render import CLAMPED

    assert (st == CLAMPED[1]).all() and (st2 == 0).all() and (out == out2).all()


# -- a 6-joint arm --------------------------------------------------------------------

def test_ur5_against_pinocchio():
    """The UR5's runtime payload kernels (their blocks, evaluated in double) against
    Pinocchio with the payload appended, at three payloads of a 5 kg range."""
    from reference.pinocchio_urdf import erd

    from kr6gen.payload_kernels import payload_kernels
    from kr6gen.verify.bounds import Evaluator

    model = load_model(erd("ur_description/urdf/ur5_robot.urdf"))
    model = dataclasses.replace(model, payload_range=PayloadRange(
        (0.0, 5.0), ((-0.05, 0.05), (-0.05, 0.05), (0.0, 0.15)), 0.02))
    ks = {k.name: k for k in payload_kernels(model)}

    def call(name, q, qd, qdd, p):
        k = ks[name]
        pool = {"q": q, "qd": qd, "qdd": qdd, "payload": p}
        env = {f"{a.name}[{i}]": np.array([pool[a.name][i]]) for a in k.args if not a.out
               for i in range(a.size)}
        res = Evaluator(VARIANTS["f64"], env, np.float64).block(k.block)
        return np.array([float(np.ravel(res[t][0])[0]) for t, _ in k.block.outputs])

    _against_pinocchio(model, call, samples=10)


# -- the pure-C runner -----------------------------------------------------------------

@pytest.mark.parametrize("target", ["run-gcc-f64", "run-gcc-f32", "run-clang-f64-san"])
def test_the_pure_c_runner_holds_the_payload_golden_vectors(target, scara):
    """c_tests/runner.c calls each payload kernel with the golden pool's payloads (the
    range's corners and random ones, kr6gen.golden): every output within its stated
    tolerance, in f64 and f32, and clean under the sanitizers."""
    from test_c_tests import BUILD, closing_line, golden_counts, make, need

    need("make", "make")
    need(target.split("-")[1], target.split("-")[1])
    model, ks, _, _, files, out = scara
    golden = files[f"golden/{model.prefix}_golden.h"]
    names = [k.name for k in ks.kernels if any(a.name == "payload" for a in k.args)]
    assert names == ["mass_matrix_payload", "gravity_payload", "inverse_dynamics_payload"]
    for name in names:  # in the runner's table and with a pool of payloads of the range
        assert f"X({name}, " in golden.split("_PAYLOAD_KERNELS(X)")[1].split("#define")[0]
    assert "kr6g_payload[KR6G_N][KR6G_NPAYLOAD]" in golden
    r = make(target, (out, out / "golden"), build=BUILD / "payload-scara")
    text = r.stdout + r.stderr
    assert "runtime error" not in text and "AddressSanitizer" not in text, text[-3000:]
    passed, failed = closing_line(r.stdout)
    fails = [ln for ln in r.stdout.splitlines() if ln.startswith("FAIL")]
    assert failed == 0 and not fails and r.returncode == 0, "\n".join(fails[:20]) + text[-2000:]
    assert passed == golden_counts(out / "golden", model.prefix)
    for name in names:
        assert re.search(rf"^{name} +\d+ vectors", r.stdout, flags=re.M), r.stdout[-2000:]


@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_the_runner_catches_a_payload_kernel_that_ignores_its_payload(variant, scara, tmp_path):
    """The golden vectors see the payload: the same kernels with the payload's mass read
    as zero (payload[0] replaced by 0 in the generated source) fail the runner."""
    from test_c_tests import closing_line, make, need

    need("make", "make")
    need("gcc", "gcc")
    model, _, _, _, _, out = scara
    gen = tmp_path / "generated"
    shutil.copytree(out, gen)
    src = gen / variant / f"{model.prefix}.c"
    text = src.read_text()
    assert text.count("payload[0]") >= 3
    src.write_text(text.replace("payload[0]", "(payload[0] * 0)"))
    r = make(f"run-gcc-{variant}", (gen, gen / "golden"), build=tmp_path / "build")
    passed, failed = closing_line(r.stdout)
    fails = {ln.split()[1].split("[")[0] for ln in r.stdout.splitlines()
             if ln.startswith("FAIL")}
    assert failed > 0 and r.returncode != 0
    assert {"mass_matrix_payload", "gravity_payload", "inverse_dynamics_payload"} <= fails, fails
