"""Model files: the built-in KR 6, and every validation error naming file, field, reason."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from kr6gen.fields import ModelError
from kr6gen.inertia import central_from_pseudo
from kr6gen.model import builtin_model_path, load_model, parse_model

BUILTIN = builtin_model_path().read_text()
N_MANGLED = int(os.environ.get("KR6_MANGLED", "2000"))  # KR6_MANGLED=20000: a longer run


def test_builtin_holds_eq2_and_errata_defaults(model):
    assert [f.text for f in model.chain] == ["Rz(q1)", "Tz(L1)", "Tx(L2)", "Rx(pi/2)",
                                             "Rz(pi/2)", "Rz(q2)", "Tx(L3)", "Rz(-pi/2)",
                                             "Rz(q3)", "Tx(L4)"]
    assert model.lengths == {"L1": 0.675, "L2": 0.260, "L3": 0.680,
                             "L4": math.hypot(0.670, 0.035)}
    assert model.gravity == (0.0, 0.0, -9.81)
    # KUKA ranges A1 +-185, A2 -155..35, A3 -130..154 deg mapped to eq. (2) angles
    for j, (lo, hi) in zip(model.joints, [(-185, 185), (-155, 35), (-130, 154)]):
        a = sorted([(j.lower - j.axis_offset) / j.axis_sign, (j.upper - j.axis_offset) / j.axis_sign])
        assert np.allclose(np.degrees(a), [lo, hi], atol=1e-12)
    assert model.payload.mass == 16.0
    # every number carries its source
    assert all(model.length_sources.values())
    assert all(link.source for link in model.links) and model.payload.source


def test_link2_from_tables_1_2(model):
    """docs/PAPER.md section 4: Table 1 read with products +integral(xy dm) gives central
    principal moments 0.852, 8.955, 9.053 kg m^2."""
    m, c, Ic = central_from_pseudo(model.links[1].J)
    assert m == pytest.approx(38.767, rel=1e-15)
    # docs/PAPER.md prints them to 3 decimals, each within one unit of the last digit: ours
    # are 0.85178, 8.95518, 9.05248, and the last sits next to a rounding tie (9.0525),
    # which the errata's arithmetic rounded up
    ev = np.linalg.eigvalsh(Ic)
    assert np.all(np.abs(ev - [0.852, 8.955, 9.053]) <= 1e-3)
    assert np.all(np.abs(ev[:2] - [0.852, 8.955]) <= 5e-4)  # correctly rounded there
    # the centroid is 0.2 m from the A2 axis point along the arm, 0.3661 m along the axis
    assert np.allclose(c, [0.2, 0.0, 0.3661], atol=1e-12)


def _mutate(old: str, new: str) -> str:
    assert old in BUILTIN, old
    return BUILTIN.replace(old, new, 1)


TABLE3 = """[[links]]
name = "link 2 as the paper's Table 3"
form = "pseudo"
frame = "joint"
J = [[2.295, 4.062, 7.170, 0.0], [4.062, 53.840, 22.715, 7.753],
     [7.170, 22.715, 1.111, 14.195], [0.0, 7.753, 14.195, 38.767]]
source = "paper Table 3"
"""


def _replace_link2(block: str) -> str:
    start = BUILTIN.index('[[links]]\nname = "link 2')
    end = BUILTIN.index("[[links]]", start + 5)
    return BUILTIN[:start] + block + "\n" + BUILTIN[end:]


BAD = [
    ("syntax", BUILTIN + "\n[[joints]\n", "(syntax)", "TOML syntax error"),
    ("unknown key", _mutate('[robot]\n', '[robot]\ncolour = "orange"\n'), "robot.colour",
     "unknown key"),
    ("missing key", _mutate('upper_deg = 185.0\n', ''), "joints[0].upper_deg", "missing"),
    ("wrong type", _mutate('L1 = { value = 0.675,', 'L1 = { value = "0.675",'),
     "lengths.L1.value", "expected a number"),
    ("non-finite", _mutate('L3 = { value = 0.680,', 'L3 = { value = inf,'), "lengths.L3.value",
     "finite"),
    ("nan", _mutate('vector = [0.0, 0.0, -9.81]', 'vector = [0.0, nan, -9.81]'),
     "gravity.vector[1]", "finite"),
    ("length < 0", _mutate('L2 = { value = 0.260,', 'L2 = { value = -0.26,'),
     "lengths.L2.value", ">= 0"),
    ("limits", _mutate('lower_deg = -125.0', 'lower_deg = 70.0'), "joints[1].lower_deg",
     "below upper"),
    ("factor", _mutate('"Tx(L3)"', '"Sx(L3)"'), "chain.factors[6]", "grammar"),
    ("unknown length", _mutate('"Tx(L3)"', '"Tx(L9)"'), "chain.factors[6]", "neither"),
    ("joint order", _mutate('"Rz(q2)", "Tx(L3)",\n           "Rz(-pi/2)", "Rz(q3)"',
                            '"Rz(q3)", "Tx(L3)",\n           "Rz(-pi/2)", "Rz(q2)"'),
     "chain.factors", "q1..qn in order"),
    ("mass", _mutate('mass = 25.0', 'mass = 0.0'), "links[2].mass", "> 0"),
    ("not PD", _mutate('xx = 0.08, yy = 0.975', 'xx = -0.08, yy = 0.975'), "links[2].inertia",
     "positive definite"),
    ("triangle", _mutate('xx = 0.08, yy = 0.975, zz = 0.975', 'xx = 0.08, yy = 0.975, zz = 2.5'),
     "links[2].inertia", "triangle inequality"),
    ("table 3", _replace_link2(TABLE3), "links[1].J", "not positive definite"),
    ("products as tensor", _mutate('products = "integral"', 'products = "tensor"'),
     "links[1].inertia_about_origin", "positive definite"),
    ("axes", _mutate('axes = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]',
                     'axes = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]'),
     "links[1].axes", "right-handed"),
    ("prefix", _mutate('prefix = "kr6"', 'prefix = "KR-6"'), "robot.prefix", "identifier"),
    ("angle / 0", _mutate('"Rx(pi/2)"', '"Rx(pi/0)"'), "chain.factors[3]", "multiple of pi"),
    ("degrees", _mutate('"Rx(pi/2)"', '"Rx(90)"'), "chain.factors[3]", "radians"),
    ("huge literal", _mutate('"Tx(L3)"', '"Tx(1e400)"'), "chain.factors[6]", "finite"),
    ("double sign", _mutate('"Tx(L2)"', '"Tx(+-L2)"'), "chain.factors[2]", "neither"),
    ("name in C comments", _mutate('name = "KUKA KR 6"', 'name = "KUKA */ KR 6"'), "robot.name",
     "closes the C comment"),
    ("damping residual", _mutate('damping_residual_m = 1e-3', 'damping_residual_m = 1e-300'),
     "ik_newton.damping_residual_m", "outside"),
    ("iterations", _mutate('max_iterations = 30', 'max_iterations = 99999999999'),
     "ik_newton.max_iterations", "16-bit"),
    ("com", _mutate('com = [0.13, 0.0, 0.45]', 'com = [1e200, 0.0, 0.45]'), "links[0].com",
     "beyond any robot"),
    ("gravity", _mutate('vector = [0.0, 0.0, -9.81]', 'vector = [0.0, 0.0, -1e300]'),
     "gravity.vector", "beyond any robot"),
    ("length", _mutate('L3 = { value = 0.680,', 'L3 = { value = 1e200,'), "lengths.L3.value",
     "at most 100 m"),
    # the documented maximum changed from 1000 m to 100 m: 1000 m arms failed
    # inside the generation (issue 16, bug 5), 100 m arms generate and pass check
    ("length 1000 m", _mutate('L3 = { value = 0.680,', 'L3 = { value = 1000.0,'),
     "lengths.L3.value", "at most 100 m"),
    ("length 100.1 m", _mutate('L4 = { value = 0.6709135562797938,',
                               'L4 = { value = 100.1,'), "lengths.L4.value", "at most 100 m"),
    ("fixed translation 101 m", _mutate('"Tx(L3)"', '"Tx(101)"'), "chain.factors[6]",
     "+-100 m"),
    ("400-digit integer", _mutate('L3 = { value = 0.680,', 'L3 = { value = ' + "9" * 400 + ','),
     "lengths.L3.value", "400 digits"),
    ("5000-digit integer", _mutate('L3 = { value = 0.680,', 'L3 = { value = ' + "9" * 5000 + ','),
     "(syntax)", "not readable"),
    ("nested 200000 deep", BUILTIN + "x = " + "[" * 200_000 + "]" * 200_000 + "\n",
     "(syntax)", "nested too deeply"),
    ("acceleration 1e308 deg/s^2", _mutate('max_accel_deg_s2 = 300.0', 'max_accel_deg_s2 = 1e308'),
     "joints[0].max_accel_deg_s2", "kr6gen serves dynamics up to 1e+30"),
    ("speed 1e20 deg/s", _mutate('max_speed_deg_s = 156.0', 'max_speed_deg_s = 1e20'),
     "joints[0].max_speed_deg_s", "the speed limits may add up to at most"),
    ("limits near 1e17 deg", _mutate('lower_deg = -185.0\nupper_deg = 185.0',
                                     'lower_deg = 1e17\nupper_deg = 1.0000000000000036e17'),
     "joints[0].lower_deg", "|angle| < 8 rad"),
    ("limits offset by 1e6 deg", _mutate('lower_deg = -185.0\nupper_deg = 185.0',
                                         'lower_deg = 1000000.0\nupper_deg = 1000090.0'),
     "joints[0].lower_deg", "|angle| < 8 rad"),
    ("upper limit 459 deg", _mutate('lower_deg = -185.0\nupper_deg = 185.0',
                                    'lower_deg = 100.0\nupper_deg = 459.0'),
     "joints[0].upper_deg", "|angle| < 8 rad"),
    ("range of 1e-300 deg", _mutate('lower_deg = -185.0\nupper_deg = 185.0',
                                    'lower_deg = 0.0\nupper_deg = 1e-300'),
     "joints[0].upper_deg", "below 0.1 deg"),
    ("range of 0.099 deg", _mutate('lower_deg = -125.0\nupper_deg = 65.0',
                                   'lower_deg = 10.0\nupper_deg = 10.099'),
     "joints[1].upper_deg", "below 0.1 deg"),
    ("axis offset", _mutate('axis_offset_deg = -90.0', 'axis_offset_deg = -1e9'),
     "joints[1].axis_offset_deg", "within +-360 deg"),
    ("prefix math", _mutate('prefix = "kr6"', 'prefix = "math"'), "robot.prefix",
     "shadow the standard header <math.h>"),
    ("prefix cmsis", _mutate('prefix = "kr6"', 'prefix = "cmsis"'), "robot.prefix",
     "vendor header <cmsis.h>"),
    ("prefix reserved by string.h", _mutate('prefix = "kr6"', 'prefix = "memo"'),
     "robot.prefix", "reserves for <string.h>"),
    ("point payload with products", _mutate('mass = 16.0\ncom = [0.0, 0.0, 0.0]\n',
                                            'mass = 16.0\ncom = [0.0, 0.0, 0.0]\n'
                                            'products = "tensor"\n'),
     "payload.products", "given without inertia"),
]


@pytest.mark.parametrize("label,text,fld,reason", BAD, ids=[b[0] for b in BAD])
def test_validation_names_file_field_reason(label, text, fld, reason):
    with pytest.raises(ModelError) as e:
        parse_model(text, "bad.toml")
    assert e.value.path == "bad.toml"
    assert e.value.field == fld
    assert reason in e.value.reason
    assert str(e.value).startswith(f"bad.toml: {fld}: ")


def test_table3_message_says_why():
    with pytest.raises(ModelError) as e:
        parse_model(_replace_link2(TABLE3), "t3.toml")
    msg = e.value.reason
    # eigenvalues -11.9, 3.8, 35.8, 68.3 (docs/PAPER.md section 4)
    assert "-11.9" in msg and "kinetic energy" in msg and "Table 3" in msg


def test_cli_bad_model_exits_nonzero_and_writes_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(_mutate('L2 = { value = 0.260,', 'L2 = { value = -0.1,'))
    out = tmp_path / "gen"
    out.mkdir()
    (out / "keep.txt").write_text("previous generation")
    r = subprocess.run([sys.executable, "-m", "kr6gen", "generate", "--model", str(bad),
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 2
    assert f"{bad}: lengths.L2.value: must be >= 0" in r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
    assert (out / "keep.txt").read_text() == "previous generation"


def test_missing_file():
    with pytest.raises(ModelError) as e:
        load_model("/nonexistent/robot.toml")
    assert e.value.field == "(file)"


def test_a_file_that_is_not_utf8_is_a_model_error(tmp_path):
    """Bytes that are not UTF-8 (a binary, a Latin-1 export): the file, (file) and the
    reason, not a UnicodeDecodeError traceback."""
    bad = tmp_path / "latin1.toml"
    bad.write_bytes('name = "Bras à 3 axes"\n'.encode("latin-1"))
    with pytest.raises(ModelError) as e:
        load_model(bad)
    assert e.value.field == "(file)" and "not UTF-8" in str(e.value)
    assert str(bad) in str(e.value)


def test_the_closed_form_ik_serves_the_chains_it_fits(tmp_path):
    """L2 = 0 (no offset between A1 and A2, as on many arms) keeps the closed-form
    IK; an arm the closed form does not fit is still a model (every other kernel,
    Newton IK for its IK), and its generation says why the closed form is left
    out: L3 = 0 (2 L3 L4 divides the law of cosines), another chain shape, q2 or
    q3 beyond 360 deg."""
    from kr6gen.pipeline import closed_form_ik

    flat = tmp_path / "no_offset.toml"
    flat.write_text(_mutate('L2 = { value = 0.260,', 'L2 = { value = 0.0,'))
    geo, _ = closed_form_ik(load_model(flat))
    assert geo.L2 == 0.0 and geo.L3 > 0 and geo.L4 > 0
    cases = {
        "no_upper_arm": (_mutate('L3 = { value = 0.680,', 'L3 = { value = 0.0,'),
                         "L3 > 0 and L4 > 0"),
        "ty": (_mutate('"Tx(L3)",', '"Tx(L3)", "Ty(0.1)",'), "needs a chain of the shape"),
        "joint_about_x": (_mutate('"Rz(q2)"', '"Rx(q2)"'), "needs a chain of the shape"),
        # a negated joint turns the other way than the closed form's angles
        "negated_q2": (_mutate('"Rz(q2)"', '"Rz(-q2)"'), "needs a chain of the shape"),
        "negated_q1": (_mutate('"Rz(q1)"', '"Rz(-q1)"'), "needs a chain of the shape"),
        "q2_600": (_mutate('lower_deg = -125.0\nupper_deg = 65.0',
                           'lower_deg = -300.0\nupper_deg = 300.0'), "wider than 360 deg"),
        "q3_361": (_mutate('lower_deg = -66.99034497516537', 'lower_deg = -143.99034497516537'),
                   "wider than 360 deg"),
    }
    for name, (text, why) in cases.items():
        f = tmp_path / f"{name}.toml"
        f.write_text(text)
        geo, reason = closed_form_ik(load_model(f))  # a model: no ModelError
        assert geo is None and why in reason, (name, reason)


def test_mangled_model_files_never_crash_the_parser():
    """Fixed-seed mutations of the built-in file (characters deleted, duplicated or
    replaced, numbers swapped for extreme or malformed ones): each either parses or
    raises a ModelError naming the file; never another exception."""
    import random

    rng = random.Random(2008)
    junk = ["0", "-1", "1e400", "nan", "inf", "-0.0", "1e-320", "\"x\"", "[]", "{}", "pi/0",
            "*/", "\n", "=", "[[links]]", "q4", "Rz(q1)", "true", "1e30"]
    for i in range(N_MANGLED):
        text = list(BUILTIN)
        for _ in range(rng.randint(1, 4)):
            pos = rng.randrange(len(text))
            op = rng.random()
            if op < 0.3:
                del text[pos]
            elif op < 0.5:
                text.insert(pos, text[pos])
            elif op < 0.8:
                text[pos:pos + rng.randint(1, 6)] = list(rng.choice(junk))
            else:
                text[pos] = chr(rng.randrange(32, 127))
        try:
            parse_model("".join(text), f"mangled-{i}.toml")
        except ModelError as e:
            assert e.path == f"mangled-{i}.toml" and e.field and e.reason


def test_named_frames_are_validated():
    """[[frames]]: a lower-case identifier, once each, not the end frame's kernels'
    names (fk_pose, fk_position); a joint q1..qn or "base"; constant factors only."""
    def frames(*tables):
        return BUILTIN.replace("[ik_newton]", "".join(
            f'[[frames]]\nname = "{n}"\njoint = "{j}"\nfactors = {fs}\n\n' for n, j, fs in tables)
            + "[ik_newton]", 1)

    m = parse_model(frames(("wrist", "q3", '["Tx(0.1)", "Rz(pi/2)"]'), ("stand", "base", "[]")),
                    "f.toml")
    assert [(f.name, f.joint, len(f.factors)) for f in m.frames] == [("wrist", 2, 2),
                                                                      ("stand", -1, 0)]
    bad = {
        "pose": ((("pose", "q3", "[]"),), "frames[0].name"),
        "position": ((("position", "q1", "[]"),), "frames[0].name"),
        "twice": ((("a", "q1", "[]"), ("a", "q2", "[]")), "frames[1].name"),
        "upper case": ((("Wrist", "q1", "[]"),), "frames[0].name"),
        "no such joint": ((("w", "q4", "[]"),), "frames[0].joint"),
        "a joint factor": ((("w", "q1", '["Rz(q2)"]'),), "frames[0].factors"),
    }
    for what, (tables, fld) in bad.items():
        with pytest.raises(ModelError) as e:
            parse_model(frames(*tables), "f.toml")
        assert e.value.field.startswith(fld), (what, e.value)


def test_drive_trains_and_encoders_are_read_and_validated():
    """[joints.drive], [joints.encoder] and [dynamics] (docs/MODEL_FILE.md): the numbers
    as written, the reflected inertia G^2 I_m ((2 pi G)^2 I_m for a prismatic joint),
    counts per unit sign counts_per_rev G / (2 pi); friction = false leaves the
    friction out of the model's dynamics; each bad value names its field."""
    from pathlib import Path

    scara = (Path(__file__).resolve().parent / "data" / "scara.toml").read_text()
    m = parse_model(scara, "scara.toml")
    d0, d2 = m.joints[0].drive, m.joints[2].drive
    assert (d0.gear_ratio, d0.rotor_inertia, d0.viscous, d0.coulomb, d0.friction_offset) == \
        (80.0, 3.3e-5, 0.9, 1.8, 0.05)
    assert m.reflected_inertia[0] == 80.0 ** 2 * 3.3e-5
    assert m.reflected_inertia[2] == (2 * math.pi * 50.0) ** 2 * 0.6e-5
    e1 = m.joints[1].encoder
    assert (e1.counts_per_rev, e1.sign, e1.offset) == (131072, -1, 52000)
    assert m.joints[1].counts_per_unit == -131072 * 50.0 / (2 * math.pi)
    assert m.joints[3].encoder is None and m.friction
    assert all(dr is not None for dr in m.friction_drives)
    off = parse_model(scara.replace("regressor = true", "regressor = true\nfriction = false", 1),
                      "scara.toml")
    assert not off.friction and off.friction_drives == [None] * 4
    assert off.reflected_inertia == m.reflected_inertia
    bad = {
        "rotor_inertia = 3.3e-5": ("rotor_inertia = -3.3e-5", "joints[0].drive.rotor_inertia"),
        "viscous = 0.9": ("viscous = -0.9", "joints[0].drive.viscous"),
        "gear_ratio = 80.0": ("gear_ratio = 0.0", "joints[0].drive.gear_ratio"),
        "coulomb = 1.8": ("coulomb = 1.8\nstiction = 2.0", "joints[0].drive.stiction"),
        "counts_per_rev = 1048576": ("counts_per_rev = 0", "joints[0].encoder.counts_per_rev"),
        "sign = -1": ("sign = 2", "joints[1].encoder.sign"),
        "offset = 52000": ("offset = 52000.5", "joints[1].encoder.offset"),
        "regressor = true": ("regressor = true\nfriction = 1", "dynamics.friction"),
    }
    for old, (new, fld) in bad.items():
        assert old in scara, old
        with pytest.raises(ModelError) as e:
            parse_model(scara.replace(old, new, 1), "scara.toml")
        assert e.value.field == fld, (old, e.value)
    with pytest.raises(ModelError) as e:  # a rotor no drive train has
        parse_model(scara.replace("rotor_inertia = 3.3e-5", "rotor_inertia = 300.0", 1),
                    "scara.toml")
    assert e.value.field == "joints[0].drive.rotor_inertia"
