"""Every string of a model file that reaches generated text passes one check,
kr6gen.fields.text_problem (issue 16, bug 3: a link name closed the header's
comment and put a constructor function into every firmware including it).

1. Each printed field, fed each hostile string (comment delimiters, line
   breaks, line splices, trigraphs, quotes, backslashes, control and non-ASCII
   characters, a very long string, ...), is refused naming that field.
2. The strings the check lets through, however much they look like C
   (`#define`, `__attribute__((constructor))`, `#include`, `//`, Jinja2's
   `{{ }}`), change nothing but comments: a model holding them in every printed
   field compiles to the same object code as the built-in KR 6, byte for byte,
   in each variant, and its manifest.json holds them as they were written.
"""

from __future__ import annotations

import json
import re
import subprocess

import pytest

from conftest import need_tool
from kr6gen.fields import TEXT_MAX, ModelError, text_problem
from kr6gen.model import builtin_model_path, parse_model

BUILTIN = builtin_model_path().read_text()


def toml_str(s: str) -> str:
    """s as a TOML basic string: every character it holds reaches the parser."""
    out = []
    for c in s:
        o = ord(c)
        if c in '"\\':
            out.append("\\" + c)
        elif o < 0x20 or o == 0x7F:
            out.append(f"\\u{o:04X}")
        elif o > 0xFFFF:
            out.append(f"\\U{o:08X}")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'


def put(text: str, fld: str, s: str) -> str:
    """`text` with the string of field `fld` (FIELDS: its line in the built-in file,
    found once) set to s."""
    line = FIELDS[fld]
    assert text.count(line) == 1, line
    key, _, _ = line.partition('"')
    return text.replace(line, key + toml_str(s), 1)


# every string field of a model file, each one printed somewhere (headers,
# golden file, manifest, report): field name -> its line in the built-in file
FIELDS = {
    "robot.name": 'name = "KUKA KR 6"',
    "robot.source": 'source = "Archila & Dutra, Study and modeling of KR 6 KUKA robot, '
                    '2008; docs/PAPER.md"',
    "lengths.L1.source": 'source = "KR 16-2: floor to the A2 axis (OPW c1)"',
    "chain.factors[3]": '"Rx(pi/2)"',
    "chain.source": 'source = "paper eq. (2), docs/PAPER.md section 1"',
    "joints[0].name": 'name = "q1"',
    "joints[0].axis_name": 'axis_name = "A1"',
    "joints[0].source": 'source = "KR 16-2 limits and speed; acceleration limit: estimate"',
    "gravity.source": 'source = "floor mounting, base frame z up"',
    "links[0].name": 'name = "link 1 (carousel)"',
    "links[0].source": 'source = "estimate: carousel with the A1-A3 motors, 70 kg, centre '
                       'of mass between the A1 axis and the A2 offset"',
    "links[1].name": 'name = "link 2 (upper arm)"',
    "links[2].name": 'name = "link 3 (forearm with locked wrist)"',
    "payload.name": 'name = "payload"',
    "payload.source": 'source = "paper: 16 kg load of the dynamic study, as a point mass '
                      'at the wrist centre (estimate of its placement)"',
    "ik_newton.source": 'source = "kr6gen defaults: stop at 1 nm (f64); damped least '
                        'squares below sigma_min(J) = 0.02 m/rad, fading below 1 mm '
                        'residual"',
}

# refused wherever they stand: (label, string)
HOSTILE = [
    ("comment terminator", "arm */ int evil; /*"),
    ("comment opener", "arm /* nested"),
    ("constructor after a comment end",
     "x */ __attribute__((constructor)) static void pwn(void) { } /*"),
    ("line break", "arm\n#define KR6_OK 1"),
    ("carriage return", "arm\r#define KR6_OK 1"),
    ("tab", "arm\tone"),
    ("form feed", "arm\fone"),
    ("line splice", "arm \\\n#define X"),
    ("backslash", "C:\\robots\\arm"),
    ("trigraph ??/", "arm ??/"),
    ("trigraph ??=", "??=define X"),
    ("double quote", 'the "arm"'),
    ("bell", "arm\x07"),
    ("escape sequence", "\x1b[31mred"),
    ("NUL", "arm\x00tail"),
    ("DEL", "arm\x7f"),
    ("non-ASCII letter", "Müller arm"),
    ("right-to-left override", "arm \u202e mra"),
    ("line separator", "arm\u2028#define X"),
    ("emoji", "arm \U0001F916"),
    ("too long", "a" * (TEXT_MAX + 1)),
    ("very long", "x" * 100_000),
    ("empty", ""),
    ("blank", "   "),
    ("mathtext", "A$_1$"),
    ("backtick", "`rm -rf`"),
    ("leading star", "*/x"),
    ("trailing slash", "arm/"),
    ("trailing star", "arm *"),
    ("leading slash", "/ arm"),
]

# let through: they look like C, but can only ever be comment text
HARMLESS = {
    "robot.name": "#define KR6_E_INPUT (0)",
    "robot.source": "#include <stdio.h> int main(void) { return puts(\"\"); }".replace('"', "'"),
    "lengths.L1.source": "see // line comment; %s %n %x",
    "chain.source": "{{ robot }} {% raw %} {# jinja #}",
    "joints[0].axis_name": "#pragma once",
    "joints[0].source": "<script>alert(1)</script> & | ; ~ ^",
    "gravity.source": "#undef KR6_F64_H",
    "links[0].name": "__attribute__((constructor)) static void pwn(void) { abort(); }",
    "links[0].source": "a/b*c, x = y ? 1 : 0, [0] {0} @ !",
    "links[1].name": "#error stop",
    "links[2].name": "int main(void) { return 0; } // x",
    "payload.name": "#if 0",
    "payload.source": "'single quotes' and (parens)",
    "ik_newton.source": "#endif",
}


def test_every_printed_field_refuses_every_hostile_string():
    """|FIELDS| x |HOSTILE| models: each refused with its own field named."""
    wrong = []
    for fld in FIELDS:
        for label, s in HOSTILE:
            try:
                parse_model(put(BUILTIN, fld, s), "hostile.toml")
            except ModelError as e:
                if e.field != fld or e.path != "hostile.toml" or "\n" in str(e):
                    wrong.append((fld, label, str(e)[:200]))
            else:
                wrong.append((fld, label, "accepted"))
    assert not wrong, wrong


def test_a_hostile_length_name_is_refused():
    for key in ('"L1*/"', '"L 1"', '"Lé"', '"' + "L" * 33 + '"'):
        text = BUILTIN.replace("L1 = { value", f"{key} = {{ value", 1)
        with pytest.raises(ModelError) as e:
            parse_model(text, "hostile.toml")
        assert e.value.field.startswith("lengths."), e.value
        assert "identifier" in e.value.reason, e.value


@pytest.mark.parametrize("name", ["arm *", "arm\n#define X.toml", "Müller.toml",
                                  "a??=.toml", 'quote".toml', "x" * 300 + ".toml"])
def test_a_hostile_file_name_is_refused(name):
    """The model file's name is printed in every header ("model kr6.toml")."""
    with pytest.raises(ModelError) as e:
        parse_model(BUILTIN, f"/some/folder/{name}")
    assert e.value.field == "(file name)"


def test_the_harmless_strings_pass_the_check():
    for s in HARMLESS.values():
        assert text_problem(s) is None, s
    assert text_problem("KUKA KR 6") is None
    assert text_problem("https://example.org/robots/arm.toml, see page 3") is None


def _strip_comments(c: str) -> str:
    return re.sub(r"/\*.*?\*/", "/**/", c, flags=re.S)


def test_harmless_strings_change_no_object_code(ks, fs, tmp_path):
    """The built-in KR 6 with HARMLESS in every printed field and a file name that
    looks like C: each variant's source differs from the KR 6's in comments only and
    compiles to the same object file, byte for byte; the manifest holds every
    string as written (JSON escapes it)."""
    need_tool("gcc", "gcc")
    from kr6gen.codegen.render import render
    from kr6gen.codegen.variants import VARIANTS
    from kr6gen.fixedpoint import fixed_files
    from kr6gen.manifest import build_manifest, dumps

    text = BUILTIN
    for fld, s in HARMLESS.items():
        text = put(text, fld, s)
    name = "#define KR6_OK 1 {{ x }} (copy).toml"
    hostile = parse_model(text, tmp_path / name)
    assert hostile.name == HARMLESS["robot.name"]
    assert [li.name for li in hostile.links] == [HARMLESS[f"links[{i}].name"] for i in range(3)]
    # the same numbers, so the same derivation: the kernels of `ks` with this model
    assert (hostile.lengths, hostile.joints[1:], hostile.gravity) == \
        (ks.model.lengths, ks.model.joints[1:], ks.model.gravity)
    # the same numbers give the same derivation and fixed-point analysis: the session's
    # kernel set renders the hostile model (its model swapped in, then back)
    sources = {}
    kr6 = ks.model
    try:
        for which, m in (("kr6", kr6), ("hostile", hostile)):
            ks.model = m
            files = {f"{v}/{f}": t for v in VARIANTS for f, t in render(ks, VARIANTS[v]).items()}
            files.update(fixed_files(ks))
            sources[which] = files
        ks.model = hostile
        man = json.loads(dumps(build_manifest(ks, fs, sources["hostile"])))
    finally:
        ks.model = kr6
    assert set(sources["kr6"]) == set(sources["hostile"])
    for rel in sorted(sources["kr6"]):
        a, b = sources["kr6"][rel], sources["hostile"][rel]
        assert a != b, rel  # the names are printed...
        assert _strip_comments(a) == _strip_comments(b), rel  # ...in comments only
        assert HARMLESS["robot.name"] in b, rel
        if rel.endswith(".h"):  # the headers print every model number, with the links
            assert HARMLESS["links[0].name"] in b, rel
    for which, files in sources.items():
        for rel, t in files.items():
            p = tmp_path / which / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(t)
    std = {"f64": "c89", "f32": "c99", "fixed": "c99"}
    for v in ("f64", "f32", "fixed"):
        objs = []
        for which in ("kr6", "hostile"):
            d = tmp_path / which / v
            # the same command in each folder: the object holds the source's name
            r = subprocess.run(["gcc", f"-std={std[v]}", "-O2", "-Wall", "-Wextra",
                                "-Wcomment", "-Werror", "-ffp-contract=off", "-c", "kr6.c",
                                "-o", "kr6.o"], cwd=d, capture_output=True, text=True)
            assert r.returncode == 0, (which, v, r.stderr)
            objs.append((d / "kr6.o").read_bytes())
        assert objs[0] == objs[1], f"{v}: the object code differs"
    assert man["model"]["name"] == HARMLESS["robot.name"]
    assert man["model"]["file"] == name
    assert [b["name"] for b in man["model"]["numbers"]["links"]] == \
        [HARMLESS[f"links[{i}].name"] for i in range(3)]


# the model file v2's further strings, in a built-in file that has them: a joint's
# label, a tool and a named frame (kr6gen.model parses them through the same
# Reader.string check)
V2_ADDED = ('\nlabel = "shoulder_pan"', '\n[tool]\nfactors = ["Tz(0.1)"]\nsource = "flange"\n'
            '\n[[frames]]\nname = "wrist"\njoint = "q3"\nfactors = ["Tx(0.1)"]\n'
            'source = "wrist flange"\n')
V2_FIELDS = {"joints[0].label": 'label = "shoulder_pan"', "tool.source": 'source = "flange"',
             "frames[0].source": 'source = "wrist flange"'}


def test_the_v2_fields_refuse_every_hostile_string():
    """joints[].label, [tool]'s and [[frames]]'s sources: each hostile string refused
    with its own field named, as for the fields of FIELDS."""
    text = BUILTIN.replace('name = "q1"', 'name = "q1"' + V2_ADDED[0], 1)
    text = text.replace("[ik_newton]", V2_ADDED[1] + "\n[ik_newton]", 1)
    parse_model(text, "v2.toml")  # valid as written
    wrong = []
    for fld, line in V2_FIELDS.items():
        assert text.count(line) == 1, line
        key = line.partition('"')[0]
        for label, s in HOSTILE:
            try:
                parse_model(text.replace(line, key + toml_str(s), 1), "hostile.toml")
            except ModelError as e:
                if e.field != fld or e.path != "hostile.toml" or "\n" in str(e):
                    wrong.append((fld, label, str(e)[:200]))
            else:
                wrong.append((fld, label, "accepted"))
    assert not wrong, wrong
