"""The six-axis KR 6 (the built-in kr6_6axis model) through the generic pipeline:
its closed-form pose IK (kr6gen.ik.opw) generated into the f64 and f32 headers,
held by `kr6gen check`'s rows, left out of the fixed variant with its reason,
and its first three axes agreeing with the paper's 3-axis model.

The closed form itself (detection, proof, the standalone kernel's edge cases,
py-opw-kinematics side by side) is tests/test_opw.py and test_opw_kernel.py."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from kr6gen.codegen.variants import VARIANTS
from kr6gen.generate import fresh_files
from kr6gen.kernels import STATUS
from kr6gen.pipeline import opw_ik
from kr6gen.model import load_model
from kr6gen.verify import check
from kr6gen.verify.build import build

@pytest.fixture(scope="module")
def six(tmp_path_factory):
    """The six-axis KR 6's generation (once per session) and its float variants,
    compiled."""
    from kr6gen.generate import write_tree

    model = load_model("kr6_6axis")
    ks, files = fresh_files(model)
    out = tmp_path_factory.mktemp("kr6w")
    write_tree(out, files)
    libs = {}
    for name in ("f64", "f32"):
        v = VARIANTS[name]
        lib, ffi = build(out / name, prefix=model.prefix, std=v.std)
        libs[name] = check.CKernels(lib, ffi, v, model.prefix)
    return {"model": model, "ks": ks, "files": files, "c": libs, "out": out}


def test_the_closed_forms_statuses_and_helpers_are_the_renderers():
    from kr6gen.codegen.render import USES
    from kr6gen.ik import opw

    assert USES["ik_opw.c.j2"] == set(opw.USES)

    shared = {n: v for n, v, _ in STATUS}
    assert all(shared[n] == v for n, v in opw.STATUS.items())


def test_the_builtin_name_loads_the_six_axis_model():
    m = load_model("kr6_6axis")
    assert m.n == 6 and m.prefix == "kr6w" and Path(m.path).name == "kr6_6axis.toml"
    assert load_model("kr6").prefix == load_model().prefix == "kr6"


def test_the_closed_form_is_in_the_float_variants_and_left_out_of_fixed(six):
    names = [k.name for k in six["ks"].kernels]
    assert "ik_pose_all" in names and "ik_pose" in names
    # ik_pose calls ik_pose_all: it must come first in the source
    assert names.index("ik_pose_all") < names.index("ik_pose")
    for v in ("f64", "f32"):
        h = six["files"][f"{v}/kr6w.h"]
        assert "int kr6w_ik_pose_all(const " in h and "int kr6w_ik_pose(const " in h
        assert "#define KR6W_WRIST_SINGULAR (32)" in h
        assert "KR6W_IK_POSE_ORTHO" in h
    fx = six["files"]["fixed/kr6w.h"]
    assert "not in this variant: ik_pose_all (the closed form's" in fx
    assert "kr6wx_ik_pose_all(" not in fx and "kr6wx_ik_pose(" not in fx


@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_check_rows_hold(six, variant):
    """`kr6gen check`'s rows (kr6gen.verify.check.check_ik_pose_all and
    check_ik_pose) on 200 configurations uniform in the limits: no NaN, the
    labelled solution returned, recovered to 1e-9 rad (f64) away from
    singularities, every solution's FK within its status's bound, and the
    nearest solution the nearest."""
    ck, ks = six["c"][variant], six["ks"]
    for row in (check.check_ik_pose_all(ck, ks, 200), check.check_ik_pose(ck, ks, 200)):
        assert row.ok, row


def test_a_wrist_singular_pose_keeps_q4_and_q6_near_q_prev(six):
    """theta5 = 0 (the KR 6's A5 = 0, q5 = 0): only q4 + q6 is defined; with q_prev
    at the generating q the kernel returns that split (f64: within 1e-9 rad), sets
    WRIST_SINGULAR, and the pose is reproduced."""
    ck, ks = six["c"]["f64"], six["ks"]
    K = check._opw_kernel(ck, ks)
    q = np.radians([20.0, -60.0, 100.0, 35.0, 0.0, -50.0])
    T = K.fk(q)
    s, qn = K.nearest(T[:3, :3], T[:3, 3], q)
    ws = next(v for n, v, _ in STATUS if n == "WRIST_SINGULAR")
    assert s >= 0 and s & ws
    assert np.max(np.abs(qn - q)) <= 1e-9
    # q_prev with q4 + 10 deg: the split moves q4 and q6 by their speed weights
    qp = q.copy()
    qp[3] += math.radians(10.0)
    s, qn = K.nearest(T[:3, :3], T[:3, 3], qp)
    assert s >= 0 and s & ws
    assert abs((qn[3] + qn[5]) - (q[3] + q[5])) <= 1e-9  # q4 + q6 is the pose's
    assert qp[3] - 1e-9 >= qn[3] >= q[3] - 1e-9  # q4 towards q_prev's


def test_unreachable_and_non_finite_poses_return_statuses(six):
    ck, ks = six["c"]["f64"], six["ks"]
    K = check._opw_kernel(ck, ks)
    q = np.zeros(6)
    T = K.fk(q)
    E = {n: v for n, v, _ in STATUS}
    far = T[:3, 3] + np.array([5.0, 0.0, 0.0])
    n, qs, st = K.all(T[:3, :3], far, q)
    assert n == 0 and all(x == E["E_UNREACHABLE"] for x in st) and np.all(qs == 0.0)
    s, qn = K.nearest(T[:3, :3], far, q)
    assert s == E["E_UNREACHABLE"] and np.all(qn == q)
    bad = T[:3, 3].copy()
    bad[1] = float("nan")
    n, qs, st = K.all(T[:3, :3], bad, q)
    assert n == E["E_INPUT"] and np.all(np.isfinite(qs))


def test_the_first_three_axes_agree_with_the_three_axis_model(six, c64):
    """The six-axis model's wrist centre (the flange moved back by c4 along its z)
    is the 3-axis KR 6's fk_position at q3 - delta, delta = atan2(0.035, 0.670)
    (kr6gen/robots/kr6_6axis.toml): within both kernels' rounding, 8 units of
    2^-53 of the arm's 2.5 m each (2.2e-15 m), plus 1e-15 m for this test's own
    roundings (w = p - c4 R e_z: u (|p| + 2 c4), and q3 - delta moving the wrist
    centre by at most the forearm's 0.671 m times u (|q3| + 2 delta): 8.2e-16 m
    together)."""
    ck6 = six["c"]["f64"]
    fk_pose = next(k for k in six["ks"].kernels if k.name == "fk_pose")
    delta = math.atan2(0.035, 0.670)
    rng = np.random.default_rng(3)
    m6 = six["model"]
    for _ in range(50):
        q = np.array([rng.uniform(j.lower, j.upper) for j in m6.joints])
        T = ck6.expr(fk_pose, [q[None, :]])[0].reshape(3, 4)
        R, p = T[:, :3], T[:, 3]
        w = p - 0.158 * R[:, 2]
        buf = c64.ffi.new("double[3]")
        c64.fn("fk_position")(c64.arr([q[0], q[1], q[2] - delta]), buf)
        p3 = np.array(list(buf))
        assert np.max(np.abs(w - p3)) <= 2 * 8 * 2.0 ** -53 * 2.5 + 1e-15


def test_the_ur5_is_refused_with_its_reason():
    """The UR5's wrist is offset (axes 4, 5, 6 do not meet): no closed form, the
    reason names it; the arm keeps every other kernel (tests/test_arms.py)."""
    from reference.pinocchio_urdf import erd

    det, why = opw_ik(load_model(erd("ur_description/urdf/ur5_robot.urdf")))
    assert det is None and "joint 6" in why and "offset wrist" in why


def test_other_joint_counts_get_no_note():
    det, why = opw_ik(load_model())
    assert det is None and why == ""


@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_the_pure_c_runner_holds_the_pose_golden_vectors(six, variant, tmp_path):
    """c_tests/runner.c's check_pose on the generation's golden pose cases
    (kr6gen/ik/opw_golden.py: 20 random poses, the wrist, shoulder and elbow
    singular ones, q_prev 30 deg away, unreachable, NaN, a non-orthonormal R,
    an infinite q_prev): every case passes, and a kernel whose flipped wrist
    turns t4 and t6 by 3.1415926 (f32: 3.142) instead of pi fails them."""
    import shutil

    from test_c_tests import closing_line, golden_counts, make, need

    need("make", "make")
    need("gcc", "gcc")
    out, prefix = six["out"], six["model"].prefix
    assert "#define KR6G_N_POSE" in (out / "golden" / f"{prefix}_golden.h").read_text()
    r = make(f"run-gcc-{variant}", (out, out / "golden"), build=tmp_path / "build")
    passed, failed = closing_line(r.stdout)
    fails = [ln for ln in r.stdout.splitlines() if ln.startswith("FAIL")]
    assert failed == 0 and not fails and r.returncode == 0, "\n".join(fails[:20])
    assert passed == golden_counts(out / "golden", prefix)
    assert "ik_pose_all         " in r.stdout
    # the mutant
    mut = tmp_path / "mutant"
    shutil.copytree(out, mut)
    src = mut / variant / f"{prefix}.c"
    text = src.read_text()
    pi = "3.1415926535897931" if variant == "f64" else "3.14159274F"
    # the flipped wrist's half turn (the tables' last row, read by both kernels): 5e-8
    # rad off in f64 (its rotation bound 3.8e-14 rad), 4e-4 rad in f32 (1.2e-5 rad)
    half = f"    {{ -{pi}, {pi} }}\n}};"
    assert text.count(half) == 1
    bad = "3.1415926" if variant == "f64" else "3.142F"
    src.write_text(text.replace(half, f"    {{ -{bad}, {bad} }}\n}};"))
    r = make(f"run-gcc-{variant}", (mut, mut / "golden"), build=tmp_path / "build-mutant")
    fails = [ln for ln in r.stdout.splitlines() if ln.startswith("FAIL")]
    assert r.returncode != 0 and fails and all(ln.startswith("FAIL ik_pose_all") for ln in fails)


def test_the_cortex_m4f_harness_counts_the_closed_form(six, tmp_path):
    """kr6gen bench's Cortex-M4F harness (qemu) on the six-axis KR 6's generation:
    besides the expression kernels it times ik_pose_all and ik_pose, their targets
    made on the target by the arm's fk_pose at q in the limits; in both float
    variants the nearest costs fewer instructions than all 8, as its pruning of
    branches promises."""
    from conftest import need_tool

    from kr6gen.benchmarks import m4f

    need_tool("arm-none-eabi-gcc", "gcc-arm-none-eabi")
    need_tool("qemu-system-arm", "qemu-system-arm")
    prefix = six["model"].prefix
    header = six["files"][f"f32/{prefix}.h"]
    assert m4f.pose_ik(header, "float", prefix) == ["ik_pose_all", "ik_pose"]
    r = m4f.measure(Path(__file__).resolve().parents[1], six["out"], tmp_path, [], 6, prefix=prefix)
    assert r["available"], r
    for v in ("f32", "f64"):
        got = r["results"][v]
        assert "error" not in got, got
        assert got["fk_pose"] < got["ik_pose"] < got["ik_pose_all"], got
