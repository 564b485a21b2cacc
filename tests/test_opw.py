"""Detection of the ortho-parallel, spherical-wrist family (kr6gen/ik/opw.py):
parameters, signs, offsets and the symbolic FK identity on the six-axis KR 6,
on random members of the family (random parameters, offsets, signs, joint axis
labels, base placement and tool frame), refusals with their reasons (the UR5's
offset wrist among them), and the six-axis model's agreement with the 3-axis
model and with ROS-Industrial's URDF of the KR 16-2."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from kr6gen.derive.serial import Serial, SJoint, hom, rot3
from kr6gen.ik import opw
from kr6gen.ik import opw_check as oc
from kr6gen.ik.factors import serial_from_factors

ROOT = Path(__file__).resolve().parent.parent


def test_kr6_6axis_parameters_are_ros_industrials():
    """The draft model's chain gives the OPW parameters of kuka_kr16_support's
    opw_parameters_kr16_2.yaml, and its signs and offsets are that file's sign
    corrections and offsets under q = -A (+90 deg on A2's, q3 = -A3 + 90 deg)."""
    ch, lo, hi, vm = oc.kr6_6axis()
    d = opw.detect(ch)
    assert d.ok and d.proof.exact and d.proof.compared > 0
    p = d.params
    got = (p.a1, p.a2, p.b, p.c1, p.c2, p.c3, p.c4)
    assert got == pytest.approx((0.260, 0.035, 0.0, 0.675, 0.680, 0.670, 0.158), abs=1e-15)
    assert p.base_identity and p.tool_identity
    # theta = sigma q + o with q = -A + k: ROS's A = sign (theta + offset) reads
    # theta = (-A1, A2 + 90, A3, -A4, A5, -A6) deg
    A = np.radians([10.0, -80.0, 70.0, 33.0, -20.0, 140.0])
    q = -A + np.radians([0, -90, 90, 0, 0, 0])
    theta = opw.opw_angles(p, q)
    ros = np.array([-A[0], A[1] + math.pi / 2, A[2], -A[3], A[4], -A[5]])
    assert np.max(np.abs(np.array(theta) - ros)) <= 1e-15  # one subtraction each


def test_kr6_6axis_first_three_axes_are_kr6_tomls():
    """Where the six-axis model shares the 3-axis model's geometry, their FK
    agree: its wrist centre at (q1, q2, q3 + delta) is kr6.toml's end at
    (q1, q2, q3), delta = atan2(0.035, 0.670).  Both in double from their own
    factors: 10 factors of rounding 2 u each on lengths below 1.7 m, 1e-14 m."""
    d = tomllib.loads((ROOT / "kr6gen/robots/kr6.toml").read_text())
    L3 = {k: v["value"] for k, v in d["lengths"].items()}
    fk3 = opw.ChainFK(serial_from_factors(d["chain"]["factors"], L3))
    ch6, lo, hi, _ = oc.kr6_6axis()
    p = opw.detect(ch6).params
    fk6 = opw.ChainFK(ch6)
    delta = math.atan2(0.035, 0.670)
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = rng.uniform(lo, hi)
        T6 = fk6(q)
        wc = T6[:3, 3] - p.c4 * T6[:3, 2]  # the flange's z is the A6 axis through W
        T3 = fk3([q[0], q[1], q[2] - delta])
        assert np.max(np.abs(wc - T3[:3, 3])) <= 1e-14


KR16_2_URDF = """<robot name="kr16_2">
<link name="base_link"/><link name="link_1"/><link name="link_2"/><link name="link_3"/>
<link name="link_4"/><link name="link_5"/><link name="link_6"/><link name="tool0"/>
<joint name="joint_a1" type="revolute"><origin xyz="0 0 0.675" rpy="0 0 0"/>
 <parent link="base_link"/><child link="link_1"/><axis xyz="0 0 -1"/>
 <limit effort="0" lower="-3.2" upper="3.2" velocity="2.7"/></joint>
<joint name="joint_a2" type="revolute"><origin xyz="0.26 0 0" rpy="0 0 0"/>
 <parent link="link_1"/><child link="link_2"/><axis xyz="0 1 0"/>
 <limit effort="0" lower="-2.7" upper="0.6" velocity="2.7"/></joint>
<joint name="joint_a3" type="revolute"><origin xyz="0.68 0 0" rpy="0 0 0"/>
 <parent link="link_2"/><child link="link_3"/><axis xyz="0 1 0"/>
 <limit effort="0" lower="-2.3" upper="2.7" velocity="2.7"/></joint>
<joint name="joint_a4" type="revolute"><origin xyz="0.67 0 -0.035" rpy="0 0 0"/>
 <parent link="link_3"/><child link="link_4"/><axis xyz="-1 0 0"/>
 <limit effort="0" lower="-6.1" upper="6.1" velocity="5.7"/></joint>
<joint name="joint_a5" type="revolute"><origin xyz="0 0 0" rpy="0 0 0"/>
 <parent link="link_4"/><child link="link_5"/><axis xyz="0 1 0"/>
 <limit effort="0" lower="-2.3" upper="2.3" velocity="5.7"/></joint>
<joint name="joint_a6" type="revolute"><origin xyz="0 0 0" rpy="0 0 0"/>
 <parent link="link_5"/><child link="link_6"/><axis xyz="-1 0 0"/>
 <limit effort="0" lower="-6.1" upper="6.1" velocity="10.7"/></joint>
<joint name="joint_a6-tool0" type="fixed"><origin xyz="0.158 0 0" rpy="0 1.5707963267948966 0"/>
 <parent link="link_6"/><child link="tool0"/></joint>
</robot>"""


def test_kr6_6axis_is_ros_industrials_kr16_2(tmp_path):
    """The draft model's flange is tool0 of kuka_kr16_support's kr16_2 URDF
    (its kinematics, joint origins and axes as published), through Pinocchio's
    own URDF parser, at q = -A + (0, -90, 90, 0, 0, 0) deg.  Both in double:
    1e-14 (m, and unitless for R) covers their roundings."""
    pin = pytest.importorskip("pinocchio")
    f = tmp_path / "kr16_2.urdf"
    f.write_text(KR16_2_URDF)
    model = pin.buildModelFromUrdf(str(f))
    data = model.createData()
    fid = model.getFrameId("tool0")
    ch, lo, hi, _ = oc.kr6_6axis()
    fk = opw.ChainFK(ch)
    rng = np.random.default_rng(4)
    for _ in range(100):
        q = rng.uniform(lo, hi)
        A = -(q - np.radians([0, -90, 90, 0, 0, 0]))
        pin.framesForwardKinematics(model, data, A)
        M = data.oMf[fid]
        T = fk(q)
        assert np.max(np.abs(T[:3, :3] - M.rotation)) <= 1e-14
        assert np.max(np.abs(T[:3, 3] - M.translation)) <= 1e-14


@pytest.mark.parametrize("seed", range(6))
def test_random_members_are_detected_with_an_exact_proof(seed):
    """Random arms of the family, each joint about a random axis of a randomly
    turned frame, with random signs and offsets, a random base placement and a
    random tool frame (exact rational rotations): the detection absorbs them
    all (B and E), the FK identity holds exactly, and the seven parameters'
    sizes are the generating ones (the canonical choices fix signs only)."""
    rng = np.random.default_rng(1000 + seed)
    ch, par = oc.random_member(rng, placement=seed % 3 != 0)
    d = opw.detect(ch)
    assert d.ok, d.refusal
    assert d.proof.exact
    p = d.params
    assert p.c2 == pytest.approx(float(par["c2"]), abs=1e-15)
    assert abs(p.a1) == pytest.approx(abs(float(par["a1"])), abs=1e-15)
    assert abs(p.b) == pytest.approx(abs(float(par["b"])), abs=1e-15)
    assert p.k == pytest.approx(math.hypot(float(par["a2"]), float(par["c3"])), abs=1e-15)
    assert p.c2 > 0 and p.c3 >= 0 and (p.a1 > 0 or float(par["a1"]) == 0)
    # the closed form's FK (its parameters) against the chain's, in double
    S = opw.OPWSolver(p, [-10] * 6, [10] * 6)
    fk = opw.ChainFK(ch)
    q = rng.uniform(-3, 3, 6)
    T = fk(q)
    sol = S.solve(T[:3, :3].ravel(), T[:3, 3], q)
    assert sol.status[opw.label(p, q)] >= 0
    assert np.max(np.abs(np.array(sol.q[opw.label(p, q)]) - q)) <= 1e-9


def test_inexact_constants_give_a_bound_not_a_refusal():
    """A chain whose constant rotation is the double's rational of Rz(0.3) (not
    exactly orthogonal): the reduced difference is not zero, and the sum of
    its coefficients bounds the FK discrepancy for every q (below 1e-15)."""
    F = list(oc.kr6_6axis()[0].joints)
    ch, *_ = oc.kr6_6axis()
    c, s = sp.Rational(math.cos(0.3)), sp.Rational(math.sin(0.3))
    J0 = ch.joints[0]
    J0 = SJoint("R", J0.axis, J0.sign, sp.ImmutableMatrix(hom(rot3(2, c, s), [0, 0, 0]) * J0.C))
    d = opw.detect(Serial([J0] + F[1:], ch.bodies, ch.end, ch.gravity))
    assert d.ok and not d.proof.exact
    # each entry of Rz(0.3) within u of cos, sin 0.3; the FK's terms carry
    # lengths below the arm's size: 64 u size covers the sum of coefficients
    assert 0 < d.proof.bound < 64 * 2.0 ** -53 * d.params.size
    assert d.params.offsets[0] == pytest.approx(0.3, abs=1e-15)


def _mutate(ch: Serial, j: int, C) -> Serial:
    J = ch.joints[j]
    joints = list(ch.joints)
    joints[j] = SJoint(J.kind, J.axis, J.sign, sp.ImmutableMatrix(C))
    return Serial(joints, ch.bodies, ch.end, ch.gravity)


def test_refusals_name_the_joint_and_the_property():
    ch, *_ = oc.kr6_6axis()
    J = ch.joints
    tilt = hom(rot3(0, sp.Rational(3, 5), sp.Rational(4, 5)), [0, 0, 0])  # 53 deg about x
    cases = [
        (Serial(J[:5], ch.bodies[:5], ch.end, ch.gravity), "joints", None, "6 joints"),
        (Serial(J[:2] + [SJoint("P", 2, 1, J[2].C)] + J[3:], ch.bodies, ch.end, ch.gravity),
         "prismatic", 3, "joint 3 is prismatic"),
        (_mutate(ch, 4, hom(sp.eye(3), [0, sp.Rational(1, 50), 0]) * J[4].C),
         "wrist_not_intersecting", 5, "joints 4 and 5: axes do not intersect"),
        (_mutate(ch, 5, J[5].C * hom(sp.eye(3), [sp.Rational(1, 20), 0, 0])),
         "wrist_offset", 6, "passes 0.05 m from the wrist centre"),
        (_mutate(ch, 4, J[4].C * hom(rot3(1, sp.Rational(3, 5), sp.Rational(4, 5)), [0, 0, 0])),
         "wrist_not_perpendicular", 5, "joints 4 and 5: axes not perpendicular"),
        (_mutate(ch, 1, J[1].C * hom(rot3(1, sp.Rational(3, 5), sp.Rational(4, 5)), [0, 0, 0])),
         "basis_not_perpendicular", 2,
         "joints 1 and 2: axes not perpendicular"),
        (_mutate(ch, 2, J[2].C * tilt), "basis_not_parallel", 3, "joints 2 and 3: axes not parallel"),
    ]
    for c, prop, joint, text in cases:
        d = opw.detect(c)
        assert not d.ok, text
        assert (d.refusal.prop, d.refusal.joint) == (prop, joint), d.refusal
        assert text in d.refusal.reason


def _erd(rel: str) -> Path:
    import sysconfig

    root = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
    p = root / rel
    if not p.is_file():
        pytest.skip(f"{rel} not found: pip install example-robot-data")
    return p


def test_ur5_is_refused_for_its_offset_wrist():
    """The UR5 of example-robot-data (Pinocchio's URDF parser): its wrist is not
    spherical, joint 6's axis passing 0.0947 m (wrist_3's origin) from where
    the axes of joints 4 and 5 meet."""
    pin = pytest.importorskip("pinocchio")
    from reference.pinocchio_chain import serial_from_pinocchio

    model = pin.buildModelFromUrdf(str(_erd("ur_description/urdf/ur5_robot.urdf")))
    d = opw.detect(serial_from_pinocchio(model))
    assert not d.ok
    assert (d.refusal.prop, d.refusal.joint) == ("wrist_offset", 6)
    assert "offset wrist" in d.refusal.reason and "0.09465 m" in d.refusal.reason
