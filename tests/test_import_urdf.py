"""URDF import (kr6gen/importers/urdf.py, cli.py) against Pinocchio's own URDF parser.

For the UR5 and the Panda of example-robot-data and for synthetic URDFs
written here (a prismatic joint, a negative axis, axes off the coordinate
axes, fixed joints in the middle and at the end, a continuous joint, an
inertial frame turned by its rpy, a branch off the path), the importer's
chain, as a kr6gen.derive Serial, is held to Pinocchio's model of the same
file (pinocchio.buildModelFromUrdf, urdfdom: a parser independent of the
yourdfpy reading the importer uses), with the joints off the path locked and
their bodies without mass: FK and Jacobian of the tip frame, D, tau,
gravity, h and the energies, relative 1e-12 (tests/reference/chain_compare.py
derives that figure).

The UR5's URDF writes pi/2 as 1.57079632679, 4.9e-12 rad short; the importer
writes pi/2.  A constant rotation off by delta turns everything after it
rigidly about its origin: |R(delta) - 1| = 2 sin(delta/2) <= delta, so a
point at distance r moves by at most delta r and a unit vector by delta.
With L >= every distance between the chain's frame origins and the tip (the
sum of the path's <origin xyz> lengths: all joints are revolute), FK's
rotation entries move by at most sum(delta), its position by sum(delta) L;
the Jacobian's angular rows (the axes) by sum(delta), its linear rows
z_i x (p - o_i) by sum(delta) L (either all three turn together, or z_i and
o_i stay and p moves).  Those are the allowances on top of 1e-12.  The
dynamics are held to Pinocchio's model with the same snapping applied to its
placements (tests/reference/pinocchio_urdf.py: snap_rotations), at 1e-12.

Then the model file's text: TOML, a source on every [[joints]] and [[links]]
and a URDF citation on every factor, the same numbers as the structured
chain (read back here independently), byte-identical on re-import; the
warnings; every error; and `kr6gen import`'s exit codes."""

from __future__ import annotations

import math
import re
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from kr6gen.importers.chain import Body, Chain, ChainFactor, JointSpec
from kr6gen.importers.cli import main
from kr6gen.importers.plausibility import body_findings, chain_findings, model_findings
from kr6gen.importers.urdf import C_HEADERS, URDFImportError, default_prefix, import_urdf

pytest.importorskip("yourdfpy")
pin = pytest.importorskip("pinocchio")

from reference.chain_compare import compare, derive_all  # noqa: E402
from reference.pinocchio_urdf import arm_model, erd, snap_rotations  # noqa: E402

UR5 = "ur_description/urdf/ur5_robot.urdf"
PANDA = "panda_description/urdf/panda.urdf"
KERNELS = ("fk", "J", "D", "tau", "c", "h", "E")


# --------------------------------------------------------------------------
# synthetic URDFs


def inertial(m, xyz="0 0 0", rpy="0 0 0", I=(0.01, 0.012, 0.009, 0.0, 0.0, 0.0)):
    ixx, iyy, izz, ixy, ixz, iyz = I
    return (f'<inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{m}"/>'
            f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="{ixy}" ixz="{ixz}" '
            f'iyz="{iyz}"/></inertial>')


def link(name, body=""):
    return f'<link name="{name}">{body}</link>'


def joint(name, kind, parent, child, xyz="0 0 0", rpy="0 0 0", axis=None, limit=None,
          extra=""):
    ax = f'<axis xyz="{axis}"/>' if axis else ""
    lim = f"<limit {limit}/>" if limit else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}" rpy="{rpy}"/>{ax}{lim}{extra}</joint>')


LIM = 'lower="-2.5" upper="2.5" effort="40" velocity="2.0"'


def mixed_parts() -> dict:
    """A 5-joint arm with everything the importer handles, by part name."""
    return {
        "base": link("base", inertial(3.0)),
        "l1": link("l1", inertial(2.0, "0.01 0.02 0.1", I=(0.02, 0.025, 0.01, 0.001, 0.0, 0.002))),
        "cable": link("cable", inertial(0.5, "0 0 0.02", I=(0.001, 0.001, 0.0005, 0, 0, 0))),
        "l2": link("l2", inertial(4.0, "0.15 0 0", I=(0.01, 0.05, 0.05, 0.0, 0.001, 0.0))),
        "mid": link("mid", inertial(1.5, "0.02 0.01 0", "0.2 0.1 -0.3",
                                    (0.004, 0.003, 0.002, 0.0002, 0.0001, 0.0003))),
        "sensor": link("sensor", inertial(0.2)),
        "l3": link("l3", inertial(1.2, "0.1 0 0", I=(0.002, 0.01, 0.01, 0, 0, 0))),
        "l4": link("l4", inertial(0.8, "0 0.03 0.05", "0.3 -0.2 0.1",
                                  (0.003, 0.002, 0.0025, 0.0001, -0.0002, 0.0001))),
        "l5": link("l5", inertial(0.4, "0 0 0.02", I=(0.0008, 0.0008, 0.0005, 0, 0, 0))),
        "tool": link("tool", inertial(0.3, "0 0 0.04", I=(0.0004, 0.0004, 0.0002, 0, 0, 0))),
        "j1": joint("j1", "continuous", "base", "l1", "0 0 0.2", "0 0 0.3", "0 0 -1",
                    'effort="50" velocity="2.5"'),
        "f_cable": joint("f_cable", "fixed", "l1", "cable", "0 0.1 0"),
        "j2": joint("j2", "revolute", "l1", "l2", "0.05 0 0.1", "1.5707963267948966 0 0",
                    "0 1 0", LIM),
        "f_mid": joint("f_mid", "fixed", "l2", "mid", "0.3 0 0", "0.1 0.2 0.3"),
        "j_s": joint("j_s", "revolute", "l2", "sensor", "0 0.05 0", "0 0 0", "0 0 1", LIM),
        "j3": joint("j3", "prismatic", "mid", "l3", "0 0.1 0", "0 0 0", "1 0 0",
                    'lower="-0.1" upper="0.2" effort="100" velocity="0.5"'),
        "j4": joint("j4", "revolute", "l3", "l4", "0.2 0 0", "0 0.5 0", "0 0.6 0.8", LIM),
        "j5": joint("j5", "revolute", "l4", "l5", "0 0 0.1", "0 0 0", "0.48 0.6 0.64", LIM),
        "f_tool": joint("f_tool", "fixed", "l5", "tool", "0 0 0.08", "3.141592653589793 0 0"),
    }


def write(tmp_path: Path, parts: dict, name="mixed", fname=None) -> Path:
    p = tmp_path / (fname or f"{name}.urdf")
    p.write_text(f'<?xml version="1.0"?>\n<robot name="{name}">\n' + "\n".join(parts.values())
                 + "\n</robot>\n")
    return p


def check_against_pinocchio(urdf: Path, im, samples=2, seed=1, extra=None, snapped=False):
    model, frame = arm_model(urdf, list(im.labels), im.tip)
    ch = im.chain.serial()
    derived = derive_all(ch, christoffel=False)
    if snapped:
        compare(model, ch, samples, seed, frame=frame, kernels=("fk", "J"), derived=derived,
                extra=extra)
        compare(snap_rotations(model), ch, samples, seed, frame=frame, kernels=KERNELS,
                derived=derived)
    else:
        compare(model, ch, samples, seed, frame=frame, kernels=KERNELS, derived=derived)


# --------------------------------------------------------------------------
# against Pinocchio


def test_mixed_arm(tmp_path):
    urdf = write(tmp_path, mixed_parts())
    im = import_urdf(urdf)
    assert (im.base, im.tip) == ("base", "tool")
    assert im.labels == ("j1", "j2", "j3", "j4", "j5")
    assert [j.type for j in im.chain.joints] == ["revolute", "revolute", "prismatic", "revolute",
                                                 "revolute"]
    s = im.chain.strings()
    assert "Rz(-q1)" in s and "Ry(q2)" in s and "Tx(q3)" in s  # negative axis; prismatic
    i4 = s.index("Rz(q4)")
    assert s[i4 - 2].startswith("Rz(") and s[i4 - 1].startswith("Ry(")  # onto z and back
    assert s[i4 + 1].startswith("Ry(-") and s[i4 + 2].startswith("Rz(-")
    assert s[-1] == "Rx(pi)"  # the fixed tool's rpy, exactly
    assert im.chain.bodies[0].name == "l1 (with cable)"
    assert im.chain.bodies[1].name == "l2 (with mid)" and im.chain.bodies[4].name == "l5 (with tool)"
    left = [str(w) for w in im.warnings if "left out" in str(w)]
    assert left == ["URDF links sensor: left out (off the path from the base to the tip): "
                    "1 link, 0.2 kg in total"]
    assert im.left_out == ("sensor",)
    j1 = im.chain.joints[0]
    assert j1.lower == -2 * math.pi and j1.upper == 2 * math.pi and j1.max_speed == 2.5
    check_against_pinocchio(urdf, im, samples=2, seed=3)


def test_ur5(tmp_path):
    urdf = erd(UR5)
    im = import_urdf(urdf)
    assert (im.base, im.tip, im.name, im.prefix) == ("world", "ee_link", "ur5", "ur5")
    assert im.chain.n == 6 and im.left_out == ()
    assert im.chain.strings().count("Ry(pi/2)") == 2 and im.chain.strings()[-1] == "Rz(pi/2)"
    # the allowance for the snapped angles (module docstring), read from the URDF itself
    root = ET.parse(urdf).getroot()
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    deltas, reach, ln = [], 0.0, im.tip
    while ln in by_child:  # the path, tip to root
        j = by_child[ln]
        o = j.find("origin")
        if o is not None:
            reach += float(np.linalg.norm([float(x) for x in o.get("xyz", "0 0 0").split()]))
            for v in (float(x) for x in o.get("rpy", "0 0 0").split()):
                d = abs(v - round(v / (math.pi / 2)) * (math.pi / 2))
                if 0 < d <= 1e-9:
                    deltas.append(d)
        ln = j.find("parent").get("link")
    assert len(deltas) == 3  # shoulder_lift, wrist_1, ee_fixed_joint: 4.9e-12 rad each
    ds = sum(deltas)
    n = im.chain.n
    extra = {"fk": np.array([ds] * 9 + [ds * reach] * 3),
             "J": np.array([ds * reach] * (3 * n) + [ds] * (3 * n))}
    check_against_pinocchio(urdf, im, samples=2, seed=1, extra=extra, snapped=True)
    warned = [str(w) for w in im.warnings]
    assert any("wrist_1_link" in w and "wrist_2_link" in w and "identical principal moments"
               in w for w in warned), warned


def test_panda_fingers_left_out():
    urdf = erd(PANDA)
    im = import_urdf(urdf, tip="panda_hand")
    assert im.chain.n == 7 and im.labels == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert im.left_out == ("panda_leftfinger", "panda_rightfinger")
    assert any(str(w) == "URDF links panda_leftfinger, panda_rightfinger: left out (off the "
               "path from the base to the tip): 2 links, 0.03 kg in total" for w in im.warnings)
    # panda_link2's published inertia sits 5.5e-5 from the triangle inequality's edge
    assert any("panda_link2" in str(w) and "5.53e-05" in str(w) for w in im.warnings)
    check_against_pinocchio(urdf, im, samples=2, seed=2)
    # the default tip: panda_hand_tcp, finger and tcp being equally deep
    assert import_urdf(urdf).tip == "panda_hand_tcp"


# --------------------------------------------------------------------------
# the model file's text


_PI = re.compile(r"^(-?)(?:(\d+)\*)?pi(?:/(\d+))?$")


def chain_from_text(text: str) -> Chain:
    """The model file read back here, independently of the writer: factors,
    joints (deg -> rad), bodies (central, joint frame), gravity."""
    data = tomllib.loads(text)
    factors = []
    for f in data["chain"]["factors"]:
        kind, arg = re.fullmatch(r"([RT][xyz])\((.*)\)", f).groups()
        m = re.fullmatch(r"(-?)q(\d+)", arg)
        if m:
            factors.append(ChainFactor(kind, int(m.group(2)) - 1, -1 if m.group(1) else 1, 0.0,
                                       arg))
            continue
        m = _PI.fullmatch(arg)
        v = float(arg) if m is None else \
            (-1.0 if m.group(1) else 1.0) * float(m.group(2) or 1) * math.pi / float(m.group(3) or 1)
        factors.append(ChainFactor(kind, None, 1, v, arg))
    joints = []
    for j in data["joints"]:
        if j["type"] == "revolute":
            lo, hi = math.radians(j["lower_deg"]), math.radians(j["upper_deg"])
            sp_ = math.radians(j["max_speed_deg_s"])
        else:
            lo, hi, sp_ = j["lower_m"], j["upper_m"], j["max_speed_m_s"]
        joints.append(JointSpec(j["name"], j["type"], lo, hi, sp_, 0.0))
    bodies = []
    for ln in data["links"]:
        assert (ln["form"], ln["frame"], ln["products"]) == ("central", "joint", "tensor")
        t = ln["inertia"]
        bodies.append(Body(ln["name"], ln["mass"], tuple(ln["com"]),
                           ((t["xx"], t["xy"], t["xz"]), (t["xy"], t["yy"], t["yz"]),
                            (t["xz"], t["yz"], t["zz"]))))
    return Chain(tuple(factors), tuple(joints), tuple(bodies), tuple(data["gravity"]["vector"]))


@pytest.mark.parametrize("which", ["mixed", "ur5", "panda"])
def test_model_text(which, tmp_path):
    if which == "mixed":
        urdf, kw = write(tmp_path, mixed_parts()), {}
    else:
        urdf, kw = erd(UR5 if which == "ur5" else PANDA), ({"tip": "panda_hand"}
                                                          if which == "panda" else {})
    im = import_urdf(urdf, **kw)
    data = tomllib.loads(im.text)
    assert set(data) == {"robot", "lengths", "chain", "joints", "gravity", "links"}
    assert len(data["joints"]) == len(data["links"]) == im.chain.n
    for entry in data["joints"] + data["links"]:
        assert entry["source"].startswith("URDF "), entry
    for j, spec in zip(data["joints"], im.chain.joints):
        assert j["label"] == spec.label and j["source"].startswith(f"URDF joint {spec.label}")
    # every factor line cites its URDF element; every number line has a comment
    lines = im.text.splitlines()
    a = lines.index("factors = [")
    b = lines.index("]", a)
    assert b - a - 1 == len(im.chain.factors)
    for line in lines[a + 1:b]:
        assert re.fullmatch(r'    "[RT][xyz]\([^)]*\)",\s+# URDF (joint|link) \S+ .+', line), line
    for line in lines:
        if re.match(r"^(lower|upper|max_\w+|mass|com|inertia) = ", line):
            assert "  # " in line, line
    # the text says exactly what the chain computes
    back = chain_from_text(im.text)
    assert back.strings() == im.chain.strings()
    S, T = back.serial(), im.chain.serial()
    assert all(sp.simplify(x.C - y.C) == sp.zeros(4, 4) for x, y in zip(S.joints, T.joints))
    assert [(x.kind, x.axis, x.sign) for x in S.joints] == [(x.kind, x.axis, x.sign)
                                                             for x in T.joints]
    assert S.bodies == T.bodies and S.end == T.end and S.gravity == T.gravity
    for x, y in zip(back.joints, im.chain.joints):
        # deg -> rad and back: one rounding each way
        for u, v in ((x.lower, y.lower), (x.upper, y.upper), (x.max_speed, y.max_speed)):
            assert abs(u - v) <= 4e-16 * abs(v), (u, v)
    # byte-identical on re-import
    assert import_urdf(urdf, **kw).text == im.text


def test_options(tmp_path):
    urdf = write(tmp_path, mixed_parts())
    im = import_urdf(urdf, base="l1", tip="l4", gravity=(0, -9.81, 0), name="Test arm",
                     prefix="tarm")
    assert im.labels == ("j2", "j3", "j4") and (im.name, im.prefix) == ("Test arm", "tarm")
    data = tomllib.loads(im.text)
    assert data["gravity"]["vector"] == [0.0, -9.81, 0.0] and "--gravity" in \
        data["gravity"]["source"]
    above = [str(w) for w in im.warnings if "above the base" in str(w)]
    assert above == ["URDF links base: left out (above the base): 1 link, 3 kg in total"]
    # l4's fixed-on nothing; l5 and tool hang off the tip through j5: left out
    assert "l5" in im.left_out and "tool" in im.left_out and "cable" not in im.left_out
    assert default_prefix("UR5e-Robot") == "ur5erobot" and default_prefix("6dof") == "dof"
    assert default_prefix("math") == "matharm" and default_prefix("___") == "arm"
    assert "stdint" in C_HEADERS and default_prefix("A" * 30) == "a" * 16


def test_angle_warnings_and_snapping(tmp_path):
    parts = mixed_parts()
    parts["j2"] = joint("j2", "revolute", "l1", "l2", "0.05 0 0.1", "1.5708 0 3.141", "0 1 0",
                        LIM)
    parts["j4"] = joint("j4", "revolute", "l3", "l4", "0.2 0 0", "0 1.570796327 0", "0 0 1", LIM)
    im = import_urdf(write(tmp_path, parts))
    warned = [str(w) for w in im.warnings if "<origin rpy>" in str(w)]
    assert len(warned) == 2, warned
    assert "j2 <origin rpy> roll: 1.5708 rad is 3.67e-06 rad from pi/2" in warned[0]
    assert "j2 <origin rpy> yaw: 3.141 rad is 0.000593 rad from pi" in warned[1]
    s = im.chain.strings()
    assert "Rx(1.5708)" in s and "Rz(3.141)" in s and "Ry(pi/2)" in s  # 2.1e-10 rad: snapped
    src = [f.source for f in im.chain.factors if str(f) == "Ry(pi/2)"][0]
    assert src.endswith("pitch 1.570796327 (pi/2 to 2.1e-10 rad)")


def test_plausibility_rules():
    I = np.diag([0.1, 0.12, 0.09])
    assert body_findings([("a", 5.0, I)]) == []
    text = [str(f) for f in body_findings([
        ("zero", 0.0, I), ("token", 1e-4, np.diag([1e-9, 1e-9, 1e-9])),
        ("dense", 5.0, np.diag([1e-6, 1e-6, 1e-6])), ("default", 2.0, 0.01 * np.eye(3)),
        ("flat", 1.0, np.diag([0.01005, 0.99, 1.0])), ("broken", 1.0, np.diag([0.1, 0.2, 0.5])),
        ("copy1", 3.0, np.diag([0.2, 0.3, 0.4])), ("copy2", 3.5, np.diag([0.4, 0.3, 0.2]))])]
    assert text[0] == "zero: mass 0 kg: a body without mass"
    assert text[1].startswith("token: mass 0.0001 kg, below 1 g")
    assert any(t.startswith("dense: tr(I) = 3e-06 kg m^2") and "osmium" in t for t in text)
    assert any(t.startswith("default: mass 2 kg with I = 0.01 kg m^2 about every axis")
               for t in text)
    assert any(t.startswith("flat: principal moments") and "5e-05" in t for t in text)
    assert any(t.startswith("broken:") and "violate the triangle inequality" in t and "-0.4" in t
               for t in text)
    assert text[-1].startswith("copy1, copy2: identical principal moments [0.2, 0.3, 0.4]")
    # on a structured chain and on an imported model file alike
    im = import_urdf(erd(UR5))
    copied = "identical principal moments [0.111173, 0.111173, 0.21942] kg m^2 on 2 links"
    assert any(copied in str(f) for f in chain_findings(im.chain))
    assert any(str(f).startswith("links[3] (wrist_1_link), links[4] (wrist_2_link): " + copied)
               for f in model_findings(tomllib.loads(im.text)))
    # the built-in KR 6 model: nothing implausible
    from kr6gen.model import builtin_model_path

    assert model_findings(tomllib.loads(builtin_model_path().read_text())) == []


# --------------------------------------------------------------------------
# errors


def _mut(**changes):
    parts = mixed_parts()
    for k, v in changes.items():
        if v is None:
            del parts[k]
        else:
            parts[k] = v
    return parts


ERRORS = [
    ("mimic", _mut(j3=joint("j3", "prismatic", "mid", "l3", "0 0.1 0", "0 0 0", "1 0 0",
                            'lower="-0.1" upper="0.2" effort="100" velocity="0.5"',
                            '<mimic joint="j2" multiplier="0.1"/>')), {},
     "joint j3 <mimic>", "follows joint j2"),
    ("floating", _mut(j3=joint("j3", "floating", "mid", "l3")), {}, "joint j3", "floating"),
    ("planar", _mut(j3=joint("j3", "planar", "mid", "l3", axis="0 0 1")), {}, "joint j3",
     "planar"),
    ("no base", mixed_parts(), {"base": "plate"}, "link plate (--base)", "no link"),
    ("no tip", mixed_parts(), {"tip": "gripper"}, "link gripper (--tip)", "no link"),
    ("tip above base", mixed_parts(), {"base": "l3", "tip": "l1"}, "link l1 (--tip)",
     "is not below the base link l3"),
    ("off the path", mixed_parts(), {"base": "l3", "tip": "sensor"}, "link sensor (--tip)",
     "is not below the base link l3"),
    ("massless body", _mut(l5=link("l5"), tool=link("tool", inertial(0.0, I=(0,) * 6))), {},
     "link l5", "has no mass"),
    ("not positive definite", _mut(l3=link("l3", inertial(1.0, I=(0.01, 0.0, 0.01, 0, 0, 0)))),
     {}, "link l3 <inertial><inertia>", "not positive definite"),
    ("missing izz", _mut(l3=link("l3", '<inertial><mass value="1"/><inertia ixx="0.1" '
                                       'iyy="0.1" ixy="0" ixz="0" iyz="0"/></inertial>')), {},
     "link l3 <inertial><inertia>", "has no izz"),
    ("no velocity", _mut(j2=joint("j2", "revolute", "l1", "l2", axis="0 1 0",
                                  limit='lower="-1" upper="1" effort="10"')), {},
     "joint j2 <limit velocity>", "missing"),
    ("empty range", _mut(j2=joint("j2", "revolute", "l1", "l2", axis="0 1 0",
                                  limit='lower="1" upper="1" effort="10" velocity="1"')), {},
     "joint j2 <limit>", "must be below"),
    ("zero axis", _mut(j2=joint("j2", "revolute", "l1", "l2", axis="0 0 0", limit=LIM)), {},
     "joint j2 <axis>", "zero vector"),
    ("bad rpy", _mut(j2=joint("j2", "revolute", "l1", "l2", rpy="0 0", axis="0 1 0",
                              limit=LIM)), {}, "joint j2 <origin rpy>", "three finite numbers"),
    ("two roots", _mut(stand=link("stand")), {}, "(tree)", "2 root links (base, stand)"),
    ("two parents", _mut(extra=joint("extra", "fixed", "base", "l2")), {}, "link l2",
     "child of two joints"),
    ("prefix", mixed_parts(), {"prefix": "math"}, "--prefix", "standard C header"),
    ("bad prefix", mixed_parts(), {"prefix": "Arm_1"}, "--prefix", "lower-case letter"),
    ("name", mixed_parts(), {"name": "arm */ x"}, "--name", "C comments"),
    ("gravity", mixed_parts(), {"gravity": (0, float("nan"), 0)}, "--gravity", "finite"),
]


@pytest.mark.parametrize("what, parts, kw, element, words", ERRORS, ids=[e[0] for e in ERRORS])
def test_errors(what, parts, kw, element, words, tmp_path):
    urdf = write(tmp_path, parts)
    with pytest.raises(URDFImportError) as e:
        import_urdf(urdf, **kw)
    assert e.value.path == str(urdf) and e.value.element == element and words in e.value.reason, \
        str(e.value)


def test_errors_of_the_file(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="x"><link name="a"></robot>')
    with pytest.raises(URDFImportError) as e:
        import_urdf(bad)
    assert e.value.element == "(XML)" and "not well-formed" in e.value.reason
    with pytest.raises(URDFImportError) as e:
        import_urdf(tmp_path / "none.urdf")
    assert e.value.element == "(file)" and "cannot read" in e.value.reason
    # eight movable joints: more than a model has
    parts = {"l0": link("l0")}
    for i in range(1, 9):
        parts[f"l{i}"] = link(f"l{i}", inertial(1.0))
        parts[f"j{i}"] = joint(f"j{i}", "revolute", f"l{i - 1}", f"l{i}", "0 0 0.1", axis="0 0 1",
                               limit=LIM)
    with pytest.raises(URDFImportError) as e:
        import_urdf(write(tmp_path, parts, "long"))
    assert e.value.element == "joint j8" and "more than 7" in e.value.reason
    assert import_urdf(write(tmp_path, parts, "long"), tip="l7").chain.n == 7


# --------------------------------------------------------------------------
# kr6gen import


def test_cli(tmp_path, capsys):
    urdf = write(tmp_path, mixed_parts())
    out = tmp_path / "arm.toml"
    assert main([str(urdf), "-o", str(out)]) == 0
    assert out.read_text() == import_urdf(urdf).text
    cap = capsys.readouterr()
    assert "kr6gen: wrote" in cap.out and "5 joints (j1, j2, j3, j4, j5) from base to tool" in cap.out
    assert f"kr6gen: warning: {urdf}: URDF links sensor: left out" in cap.err
    assert main([str(urdf), "-o", str(out), "--tip", "l4"]) == 2
    assert capsys.readouterr().err == f"kr6gen: error: {out}: (output): exists: --force " \
                                      "overwrites it\n"
    assert main([str(urdf), "-o", str(out), "--tip", "l4", "--force"]) == 0
    factors = tomllib.loads(out.read_text())["chain"]["factors"]
    assert factors[-3:] == ["Rz(q4)", "Ry(-0.6435011087932843)", "Rz(-pi/2)"]  # j4's axis back
    capsys.readouterr()
    assert main([str(urdf), "-o", "-", "--gravity", "0", "0", "-9.80665"]) == 0
    assert "vector = [0.0, 0.0, -9.80665]" in capsys.readouterr().out
    assert main([str(urdf), "-o", str(tmp_path / "x.toml"), "--tip", "nowhere"]) == 2
    assert capsys.readouterr().err == (f"kr6gen: error: {urdf}: link nowhere (--tip): no link "
                                       "of that name in the URDF\n")
    assert not (tmp_path / "x.toml").exists()
    assert main([str(urdf), "-o", str(urdf), "--force"]) == 2
    with pytest.raises(SystemExit) as e:
        main([str(urdf)])  # no -o
    assert e.value.code == 2


def test_cli_internal_error(tmp_path, capsys, monkeypatch):
    import kr6gen.importers.cli as cli

    def broken(*a, **k):
        raise RuntimeError("a bug")

    monkeypatch.setattr(cli, "import_urdf", broken)
    urdf = write(tmp_path, mixed_parts())
    # `kr6gen import` reports a bug as every subcommand does: one line, exit 3
    from kr6gen.cli import main as kr6gen_main

    assert kr6gen_main(["import", str(urdf), "-o", str(tmp_path / "arm.toml")]) == 3
    assert not (tmp_path / "arm.toml").exists()
    err = capsys.readouterr().err
    assert "kr6gen: internal error: RuntimeError" in err and ": a bug" in err


def test_the_bench_model_of_issue_19_is_the_ur5_import_plus_its_three_tables(tmp_path):
    """bench/models/ur5_identify.toml (docs/IDENTIFICATION.md's speed figures) is what
    `kr6gen import` writes for example-robot-data's UR5 today, then [dynamics],
    [payload] and [payload_range]; nothing else edited."""
    from kr6gen.model import load_model

    path = Path(__file__).resolve().parents[1] / "bench" / "models" / "ur5_identify.toml"
    out = tmp_path / "ur5.toml"
    assert main([str(erd(UR5)), "-o", str(out)]) == 0
    text = path.read_text()
    body = text[text.index("# kr6gen model file, imported"):]
    imported = out.read_text()
    assert body.startswith(imported)
    added = body[len(imported):]
    assert re.findall(r"^\[(\w+)\]$", added, flags=re.M) == ["dynamics", "payload",
                                                             "payload_range"]
    m = load_model(path)
    assert m.regressor and m.payload is not None and m.payload_range is not None
    assert m.payload_range.mass == (0.0, 5.0) and m.n == 6
