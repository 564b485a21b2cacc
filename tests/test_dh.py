"""DH tables (kr6gen/importers/dh.py) against each other and against a known arm.

The Puma 560 of tests/data/puma560_dh.toml (standard DH, Corke's table and
the inertial data of Armstrong, Khatib and Burdick) and its modified-DH twin
tests/data/puma560_mdh.toml:

* the published facts, from an independent numpy product of the DH matrices
  (not the compiler): at q = 0 the end frame sits at (0.4521, -0.15005,
  0.4318) m with the base frame's orientation, and the twin's FK equals the
  standard table's for every q;
* each compiled table, with its links read in DH frames, as a Serial against
  Pinocchio built in code from the standard table and Corke's numbers
  (link 1: m = 0, I = [0, 0.35, 0], the data the model file's placeholders
  must not change): FK, Jacobian, D, tau, gravity, h, relative 1e-12 (the
  derivation is exact; the evaluation rounds each named intermediate to
  double, about 20 levels deep: below 1e-13 of the entries' scale);
* a prismatic row in both conventions against Pinocchio;
* the factor strings, the row ends (frame = "dh"), and every error.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from kr6gen.fields import ModelError
from kr6gen.importers.chain import Body, Chain, ChainFactor, JointSpec
from kr6gen.importers.dh import compile_dh, dh_factor_strings
from kr6gen.importers.plausibility import model_findings

DATA = Path(__file__).parent / "data"
PI = math.pi

STD = dict(a=[0, 0.4318, 0.0203, 0, 0, 0], d=[0, 0, 0.15005, 0.4318, 0, 0],
           alpha=[PI / 2, 0, -PI / 2, PI / 2, -PI / 2, 0])
# Corke's m, r, I (I about the centre of mass, DH frame i)
CORKE = [(0.0, [0, 0, 0], [0, 0.35, 0]),
         (17.4, [-0.3638, 0.006, 0.2275], [0.13, 0.524, 0.539]),
         (4.8, [-0.0203, -0.0141, 0.070], [0.066, 0.086, 0.0125]),
         (0.82, [0, 0.019, 0], [1.8e-3, 1.3e-3, 1.8e-3]),
         (0.34, [0, 0, 0], [0.3e-3, 0.4e-3, 0.3e-3]),
         (0.09, [0, 0, 0.032], [0.15e-3, 0.15e-3, 0.04e-3])]


# --------------------------------------------------------------------------
# independent numpy FK of DH tables and of factor strings


def _R(axis, a):
    c, s = math.cos(a), math.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    T = np.eye(4)
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def _T(axis, x):
    T = np.eye(4)
    T[axis, 3] = x
    return T


def fk_standard(a, d, alpha, q):
    T = np.eye(4)
    for i in range(len(q)):
        T = T @ _R(2, q[i]) @ _T(2, d[i]) @ _T(0, a[i]) @ _R(0, alpha[i])
    return T


def fk_modified(a, d, alpha, q):
    T = np.eye(4)
    for i in range(len(q)):
        T = T @ _R(0, alpha[i]) @ _T(0, a[i]) @ _R(2, q[i]) @ _T(2, d[i])
    return T


_F = re.compile(r"^([RT])([xyz])\((.*)\)$")


def fk_strings(factors: list[str], q, lengths: dict) -> np.ndarray:
    """FK of factors in the chain grammar, read here independently of the compiler."""
    T = np.eye(4)
    for f in factors:
        kind, ax, arg = _F.match(f).groups()
        axis = "xyz".index(ax)
        m = re.fullmatch(r"(-?)q(\d+)", arg)
        if m:
            v = (-1 if m.group(1) else 1) * q[int(m.group(2)) - 1]
        elif kind == "R":
            m = re.fullmatch(r"(-?)(?:(\d+)\*)?pi(?:/(\d+))?", arg)
            v = (float(arg) if m is None else
                 (-1 if m.group(1) else 1) * int(m.group(2) or 1) * PI / int(m.group(3) or 1))
        else:
            name = arg.lstrip("-")
            v = (-1 if arg.startswith("-") else 1) * (lengths[name] if name in lengths
                                                      else float(name))
        T = T @ (_R(axis, v) if kind == "R" else _T(axis, v))
    return T


def load(name: str) -> dict:
    return tomllib.loads((DATA / name).read_text())


def chain_of(data: dict) -> tuple[Chain, object]:
    """The model file's chain: [dh] compiled, [[links]] (central, frame dh or
    joint) read as the model-file format says."""
    lengths = {k: v["value"] for k, v in data.get("lengths", {}).items()}
    types = [j.get("type", "revolute") for j in data["joints"]]
    dh = compile_dh(data["dh"], types, lengths)
    joints = tuple(JointSpec(j["name"], t, 0.0, 1.0, 1.0, 1.0) for j, t in
                   zip(data["joints"], types))
    bodies = []
    for i, ln in enumerate(data["links"]):
        assert ln["form"] == "central" and ln.get("products", "tensor") == "tensor"
        t = ln["inertia"]
        I = ((t["xx"], t["xy"], t["xz"]), (t["xy"], t["yy"], t["yz"]), (t["xz"], t["yz"], t["zz"]))
        bodies.append(Body(ln["name"], ln["mass"], tuple(ln["com"]), I,
                           frame_factor=dh.row_end[i] if ln["frame"] == "dh" else None))
    return Chain(dh.factors, joints, tuple(bodies), tuple(data["gravity"]["vector"])), dh


# --------------------------------------------------------------------------
# the published facts


def test_puma_standard_table_at_zero():
    T = fk_standard(STD["a"], STD["d"], STD["alpha"], np.zeros(6))
    # the three products of cos(+-pi/2) ~ 6e-17 with lengths below 0.5 m: 1e-16
    assert np.abs(T[:3, 3] - [0.4521, -0.15005, 0.4318]).max() < 1e-15
    assert np.abs(T[:3, :3] - np.eye(3)).max() < 1e-15


def test_modified_twin_agrees_for_every_q_and_the_quoted_table_does_not():
    a_m = [0] + STD["a"][:5]
    al_m = [0] + STD["alpha"][:5]
    assert al_m == [0, PI / 2, 0, -PI / 2, PI / 2, -PI / 2]
    assert STD["a"][5] == STD["alpha"][5] == 0  # no tool transform left over
    rng = np.random.default_rng(5)
    for q in [np.zeros(6)] + [rng.uniform(-PI, PI, 6) for _ in range(20)]:
        A = fk_standard(STD["a"], STD["d"], STD["alpha"], q)
        B = fk_modified(a_m, STD["d"], al_m, q)
        assert np.abs(A - B).max() < 1e-15  # the same products in another order
    # Craig's textbook alphas (0, -pi/2, 0, -pi/2, pi/2, -pi/2) with these a and d
    # turn joint 2's axis over: the end frame at q = 0 is the x-axis mirror image
    B = fk_modified(a_m, STD["d"], [0, -PI / 2, 0, -PI / 2, PI / 2, -PI / 2], np.zeros(6))
    assert np.abs(B[:3, 3] - [0.4521, 0.15005, -0.4318]).max() < 1e-15
    assert np.abs(B[:3, :3] - np.diag([1, -1, -1])).max() < 1e-15


def test_files_compile_to_the_published_fk():
    rng = np.random.default_rng(7)
    for name in ("puma560_dh.toml", "puma560_mdh.toml"):
        data = load(name)
        lengths = {k: v["value"] for k, v in data["lengths"].items()}
        strings = dh_factor_strings(data["dh"], None, lengths)
        for q in [np.zeros(6)] + [rng.uniform(-PI, PI, 6) for _ in range(10)]:
            ref = fk_standard(STD["a"], STD["d"], STD["alpha"], q)
            assert np.abs(fk_strings(strings, q, lengths) - ref).max() < 1e-15, name


def test_puma_factor_strings_and_row_ends():
    data = load("puma560_dh.toml")
    lengths = {k: v["value"] for k, v in data["lengths"].items()}
    dh = compile_dh(data["dh"], None, lengths)
    assert dh.strings == ["Rz(q1)", "Rx(pi/2)", "Rz(q2)", "Tx(a2)", "Rz(q3)", "Tz(d3)", "Tx(a3)",
                          "Rx(-pi/2)", "Rz(q4)", "Tz(d4)", "Rx(pi/2)", "Rz(q5)", "Rx(-pi/2)",
                          "Rz(q6)"]
    assert dh.joint_factor == (0, 2, 4, 8, 11, 13)
    assert dh.row_end == (1, 3, 7, 10, 12, 13)
    mdh = compile_dh(load("puma560_mdh.toml")["dh"], None, lengths)
    assert mdh.strings == ["Rz(q1)", "Rx(pi/2)", "Rz(q2)", "Tx(a2)", "Rz(q3)", "Tz(d3)",
                           "Rx(-pi/2)", "Tx(a3)", "Rz(q4)", "Tz(d4)", "Rx(pi/2)", "Rz(q5)",
                           "Rx(-pi/2)", "Rz(q6)"]
    assert mdh.row_end == (0, 2, 5, 9, 11, 13)
    # the values behind the names and pi forms are the parser's doubles
    assert [f.value for f in dh.factors if f.joint is None] == \
        [PI / 2, 0.4318, 0.15005, 0.0203, -PI / 2, 0.4318, PI / 2, -PI / 2]


# --------------------------------------------------------------------------
# against Pinocchio


def puma_pinocchio(links=CORKE):
    """Pinocchio's Puma 560 from the standard table (its own SE3 algebra):
    joint i+1 placed at Tz(d_i) Tx(a_i) Rx(alpha_i) of joint i, body i at the
    same placement (DH frame i), the end frame likewise after joint 6."""
    pin = pytest.importorskip("pinocchio")
    model = pin.Model()
    model.gravity.linear = np.array([0, 0, -9.81])

    def dh_se3(i):
        return (pin.SE3(np.eye(3), np.array([STD["a"][i], 0, STD["d"][i]]))
                * pin.SE3(pin.utils.rotate("x", STD["alpha"][i]), np.zeros(3)))

    parent, place = 0, pin.SE3.Identity()
    for i in range(6):
        parent = model.addJoint(parent, pin.JointModelRZ(), place, f"j{i + 1}")
        m, r, I = links[i]
        model.appendBodyToJoint(parent, pin.Inertia(m, np.array(r, float), np.diag(I)),
                                dh_se3(i))
        place = dh_se3(i)
    frame = model.addFrame(pin.Frame("end", parent, 0, place, pin.FrameType.OP_FRAME))
    return model, frame


@pytest.fixture(scope="module")
def puma_derived():
    from reference.chain_compare import derive_all

    out = {}
    for name in ("puma560_dh.toml", "puma560_mdh.toml"):
        ch = chain_of(load(name))[0].serial()
        out[name] = (ch, derive_all(ch, christoffel=False))
    return out


@pytest.mark.parametrize("name", ["puma560_dh.toml", "puma560_mdh.toml"])
def test_puma_against_pinocchio(name, puma_derived):
    from reference.chain_compare import compare

    model, frame = puma_pinocchio()
    ch, derived = puma_derived[name]
    compare(model, ch, samples=3, seed=11, frame=frame, derived=derived,
            kernels=("fk", "J", "D", "tau", "c", "h"))


def test_prismatic_rows_against_pinocchio():
    """A cylindrical arm R P P: the prismatic rows' d + q, both conventions."""
    from reference.chain_compare import compare

    pin = pytest.importorskip("pinocchio")
    a, d, al, th = [0.1, 0.0, 0.05], [0.3, 0.2, 0.1], [0.0, -PI / 2, 0.0], [0.0, 0.4, PI / 2]
    types = ["revolute", "prismatic", "prismatic"]
    links = [(3.0, [0.05, 0.0, -0.1], [0.02, 0.03, 0.025]),
             (2.0, [0.0, 0.1, 0.0], [0.01, 0.004, 0.01]),
             (1.0, [0.0, 0.0, -0.05], [0.002, 0.002, 0.001])]
    rows = [{"a": a[i], "alpha": al[i], "d": d[i], "theta": th[i], "joint": f"q{i + 1}"}
            for i in range(3)]
    model = pin.Model()
    model.gravity.linear = np.array([0.0, -2.0, -9.81])
    parent, place = 0, pin.SE3.Identity()
    kinds = [pin.JointModelRZ, pin.JointModelPZ, pin.JointModelPZ]
    for i in range(3):
        # standard row: Rz(theta) [Rz(q) | Tz(d) Tz(q)] Tx(a) Rx(alpha)
        pre = pin.SE3(pin.utils.rotate("z", th[i]), np.array([0, 0, d[i] if i else 0.0]))
        parent = model.addJoint(parent, kinds[i](), place * pre, f"j{i + 1}")
        post = (pin.SE3(np.eye(3), np.array([a[i], 0, 0 if i else d[i]]))
                * pin.SE3(pin.utils.rotate("x", al[i]), np.zeros(3)))
        m, r, I = links[i]
        model.appendBodyToJoint(parent, pin.Inertia(m, np.array(r, float), np.diag(I)), post)
        place = post
    frame = model.addFrame(pin.Frame("end", parent, 0, place, pin.FrameType.OP_FRAME))
    std = {"convention": "standard", "rows": rows}
    dh = compile_dh(std, types)
    assert dh.strings[:7] == ["Rz(q1)", "Tz(0.3)", "Tx(0.1)", "Rz(0.4)", "Tz(0.2)", "Tz(q2)",
                              "Rx(-pi/2)"]
    bodies = tuple(Body(f"l{i}", m, tuple(map(float, r)), tuple(tuple(float(I[k]) if k == c
                                                                      else 0.0 for c in range(3))
                                                                for k in range(3)),
                        frame_factor=dh.row_end[i]) for i, (m, r, I) in enumerate(links))
    joints = tuple(JointSpec(f"q{i + 1}", t, 0.0, 1.0, 1.0, 1.0) for i, t in enumerate(types))
    ch = Chain(dh.factors, joints, bodies, (0.0, -2.0, -9.81)).serial()
    compare(model, ch, samples=3, seed=3, frame=frame, q_range=0.5,
            kernels=("fk", "J", "D", "tau", "c", "h", "E"))
    # the modified table of the same arm: (a, alpha) one row down, the last as a tool
    mrows = [dict(rows[i], a=(a[i - 1] if i else 0.0), alpha=(al[i - 1] if i else 0.0))
             for i in range(3)]
    mdh = compile_dh({"convention": "modified", "rows": mrows}, types)
    tool = [ChainFactor("Tx", None, 1, a[2], repr(a[2]))]
    rng = np.random.default_rng(2)
    for q in rng.uniform(-0.5, 0.5, (5, 3)):
        A = fk_strings(dh.strings, q, {})
        B = fk_strings(mdh.strings + [str(f) for f in tool], q, {})
        assert np.abs(A - B).max() < 1e-15


def test_link1_placeholders_enter_no_kernel(puma_derived):
    """The model file's link 1 (1 kg, 0.35 kg m^2 about every axis) against Corke's
    (m = 0, only Iyy = 0.35): the same dynamics (the Pinocchio comparison above
    uses Corke's), and a heavier, more lopsided placeholder too."""
    from reference.chain_compare import compare

    links = [(25.0, [0, 0, 0], [0.9, 0.35, 0.6])] + CORKE[1:]
    model, frame = puma_pinocchio(links)
    ch, derived = puma_derived["puma560_dh.toml"]
    compare(model, ch, samples=2, seed=4, frame=frame, derived=derived,
            kernels=("D", "tau", "c", "h"))


# --------------------------------------------------------------------------
# warnings and errors


def test_puma_warnings():
    for name in ("puma560_dh.toml", "puma560_mdh.toml"):
        data = load(name)
        assert data["links"][2]["triangle_inequality"] == "warn"
        found = model_findings(data)
        text = [str(f) for f in found]
        assert any(t.startswith("links[2] (link 3)") and "violate the triangle" in t
                   and "-0.0872" in t for t in text), text  # (0.0125 + 0.066 - 0.086) / 0.086
        assert not any("links[1]" in t for t in text), text


def test_angle_text_follows_the_parser():
    rows = [{"a": 0.0, "alpha": 1.5707963267948966, "d": 0.0, "theta": 3.141, "joint": "q1"},
            {"a": 0.0, "alpha": "3*pi/4", "d": 0.0, "theta": -1.5707963, "joint": "q2"},
            {"a": 0.0, "alpha": 0.0, "d": 0.0, "theta": 1.5707963267949, "joint": "q3"}]
    dh = compile_dh({"convention": "standard", "rows": rows})
    assert dh.strings == ["Rz(3.141)", "Rz(q1)", "Rx(pi/2)", "Rz(-1.5707963)", "Rz(q2)",
                          "Rx(3*pi/4)", "Rz(pi/2)", "Rz(q3)"]  # 3.4e-15 rad off: the parser snaps it
    found = [str(f) for f in model_findings({"dh": {"rows": rows}})]
    assert len(found) == 2 and "dh.rows[0].theta" in found[0] and "from pi" in found[0]
    assert "dh.rows[1].theta" in found[1] and "-pi/2" in found[1]


@pytest.mark.parametrize("dh, fld, words", [
    ({"convention": "craig", "rows": []}, "dh.convention", "not one of"),
    ({"rows": [{}]}, "dh.convention", "missing"),
    ({"convention": "standard", "rows": []}, "dh.rows", "non-empty"),
    ({"convention": "standard", "rows": [{"a": 0, "alpha": 0, "d": 0, "joint": "q1"}]},
     "dh.rows[0].theta", "missing"),
    ({"convention": "standard", "rows": [{"a": 0, "alpha": 0, "d": 0, "theta": 0,
                                          "joint": "q2"}]}, "dh.rows[0].joint", "q1..qn"),
    ({"convention": "standard", "rows": [{"a": "L9", "alpha": 0, "d": 0, "theta": 0,
                                          "joint": "q1"}]}, "dh.rows[0].a", "not defined"),
    ({"convention": "standard", "rows": [{"a": 0, "alpha": 90, "d": 0, "theta": 0,
                                          "joint": "q1"}]}, "dh.rows[0].alpha", "radians"),
    ({"convention": "standard", "rows": [{"a": 0, "alpha": "pi/0", "d": 0, "theta": 0,
                                          "joint": "q1"}]}, "dh.rows[0].alpha", "zero"),
    ({"convention": "standard", "rows": [{"a": 0, "alpha": "half", "d": 0, "theta": 0,
                                          "joint": "q1"}]}, "dh.rows[0].alpha", "multiple of pi"),
    ({"convention": "standard", "rows": [{"a": 0, "alpha": 0, "d": 0, "theta": 0,
                                          "joint": "q1", "offset": 1}]}, "dh.rows[0].offset",
     "unknown key"),
    ({"convention": "standard", "rows": [{"a": True, "alpha": 0, "d": 0, "theta": 0,
                                          "joint": "q1"}]}, "dh.rows[0].a", "length"),
    ({"convention": "standard", "rows": [{"a": 2e3, "alpha": 0, "d": 0, "theta": 0,
                                          "joint": "q1"}]}, "dh.rows[0].a", "1000 m"),
])
def test_errors_name_the_field(dh, fld, words):
    with pytest.raises(ModelError) as e:
        compile_dh(dh, lengths={"L1": 0.1}, path="arm.toml")
    assert e.value.path == "arm.toml" and e.value.field == fld and words in e.value.reason, e.value
