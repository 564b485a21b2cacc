"""generated/manifest.json: written by every generation, built from the KernelSet and
the FixedSet, deterministic, accepted by generate.LAYOUT, compared by
`generate --check` like any file, and in agreement with the headers it sits
beside (their kernels, stated bounds, Q-format and saturation macros).  And the
headers: every number of the model, in each variant's header.

Nothing is regenerated here: the session's kernel set and fixed-point set, and
the committed generated/ (which tests/test_determinism.py holds to a fresh
generation).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import shutil

import pytest

from conftest import GENERATED
from kr6gen import __version__
from kr6gen import generate as gen
from kr6gen.manifest import build_manifest, changes, dumps, fixed_macros, kernel_counts, read

MANIFEST = GENERATED / "manifest.json"


@pytest.fixture(scope="module")
def committed() -> dict:
    return json.loads(MANIFEST.read_text())


@pytest.fixture(scope="module")
def others() -> dict[str, str]:
    return {p.relative_to(GENERATED).as_posix(): p.read_text()
            for p in sorted(GENERATED.rglob("*")) if p.is_file() and p != MANIFEST}


def test_the_committed_manifest_is_what_the_kernels_give(ks, fs, others):
    """From the session's KernelSet and FixedSet and the other committed files: the
    same bytes (so generated/manifest.json is current), keys sorted, ASCII."""
    text = dumps(build_manifest(ks, fs, others))
    assert text == MANIFEST.read_text(), "generated/manifest.json is stale: kr6gen generate"
    assert text.isascii() and text.startswith(gen.MANIFEST_HEADER.decode())
    assert dumps(json.loads(text)) == text  # sorted keys, the one layout
    assert text == dumps(build_manifest(ks, fs, others))  # twice the same


def test_it_names_the_generator_and_the_model(committed, model, others):
    import hashlib

    assert committed["generator"] == {"name": "kr6gen", "version": __version__}
    m = committed["model"]
    assert m["name"] == model.name and m["file"] == "kr6.toml" and m["prefix"] == "kr6"
    assert m["sha256"] == hashlib.sha256(model.source_text.encode()).hexdigest()
    assert m["digest"] == model.digest == m["sha256"][:16]
    for rel, text in others.items():  # the digest every header states
        if rel.endswith(".h") and not rel.startswith("golden/"):
            assert f"sha256 {m['digest']}..." in text, rel
    assert committed["files"] == {rel: {"sha256": hashlib.sha256(t.encode()).hexdigest(),
                                        "bytes": len(t.encode())} for rel, t in others.items()}


def test_the_domain_is_the_models(committed, model):
    d = committed["domain"]
    assert d["q"] == [[j.lower, j.upper] for j in model.joints]
    assert d["qd"] == [j.max_speed for j in model.joints]
    assert d["qdd"] == [j.max_accel for j in model.joints]
    assert set(d["fixed_derived"]) == {"tau", "p", "v"}


def _prototypes(variant: str) -> dict[str, str]:
    from kr6gen.verify.build import prototypes

    text = (GENERATED / variant / "kr6.h").read_text()
    return {m[2]: m[3] for m in re.finditer(r"^(void|int) (kr6x?_\w+)\(([^)]*)\);",
                                            prototypes(text), flags=re.M)}


def test_each_variants_kernels_are_the_headers(committed):
    """Kernel symbols, returns and argument names, directions and shapes as the
    header's prototypes declare them; status codes as the header defines them."""
    for var in ("f64", "f32", "fixed"):
        protos = _prototypes(var)
        v = committed["variants"][var]
        assert v["files"] == [f"{var}/kr6.c", f"{var}/kr6.h"]
        for k in v["kernels"]:
            params = [p.strip() for p in protos.pop(k["symbol"]).split(",")]
            assert k["returns"] == ("int status" if any(
                re.match(rf"int {k['symbol']}\(", ln) for ln in
                (GENERATED / var / "kr6.h").read_text().splitlines()) else "void"), k["name"]
            assert len(params) == len(k["args"]), k["name"]
            for p, a in zip(params, k["args"]):
                name = re.search(r"\*?(\w+)(?:\[(\d+)\])?$", p)
                assert name[1] == a["name"], (k["name"], p)
                if name[2]:
                    assert a["shape"] == [int(name[2])], (k["name"], p)
                    assert p.startswith("const ") == (a["direction"] == "in"), (k["name"], p)
        if var == "fixed":  # what remains: its elementary functions
            assert set(protos) <= {"kr6x_sincos", "kr6x_atan2", "kr6x_sqrt"}, protos
        else:
            assert not protos, protos
    for var, P in (("f64", "KR6_"), ("f32", "KR6_"), ("fixed", "KR6X_")):
        h = (GENERATED / var / "kr6.h").read_text()
        statuses = committed["variants"][var]["statuses"]
        assert set(re.findall(rf"^#define {P}((?:E_)?[A-Z_]+) \((-?\d+)\) /\* (?:flag|error|"
                              r"success)", h, flags=re.M)) == \
            {(n, str(v)) for n, v in statuses.items()}, var
        for k in committed["variants"][var]["kernels"]:
            assert set(k["statuses"]) <= set(statuses), (var, k["name"])


def test_the_stated_bounds_are_the_headers(committed):
    """Each float kernel's stated bound is its header's "accuracy:" line; each fixed
    output's, its "|err| <=" line (the header prints %.3e)."""
    for var in ("f64", "f32"):
        h = (GENERATED / var / "kr6.h").read_text()
        for k in committed["variants"][var]["kernels"]:
            block = re.search(rf"/\* {k['symbol']}: (.*?)\*/", h, flags=re.S)[1]
            acc = re.search(r"accuracy: \|(\w+)\[i\] - exact\| <= (\S+) ", block)
            if k["accuracy"] is None or k["accuracy"]["bound"] is None:
                assert acc is None, k["name"]
                continue
            assert acc and acc[1] == k["accuracy"]["output"], k["name"]
            assert float(acc[2]) == k["accuracy"]["bound"], k["name"]
    h = (GENERATED / "fixed" / "kr6.h").read_text()
    for k in committed["variants"]["fixed"]["kernels"]:
        block = re.search(rf"/\* {k['symbol']}: (.*?)\*/", h, flags=re.S)[1]
        for a in k["args"]:
            for i, b in enumerate(a.get("bound", [])):
                m = re.search(rf"{a['name']}\[{i}\] {a['format']}: \|err\| <= (\S+)", block)
                assert m and float(m[1]) == b, (k["name"], a["name"], i)


def test_the_fixed_macros_are_the_headers(committed):
    """Every format, saturation limit and HAS_ macro the manifest lists is defined in
    fixed/kr6.h with that value, and the header defines no other of those kinds."""
    h = (GENERATED / "fixed" / "kr6.h").read_text()
    defined = dict(re.findall(r"^#define (KR6X_\w+) \((-?\d+)\)", h, flags=re.M))
    listed = committed["variants"]["fixed"]["macros"]
    for name, d in listed.items():
        assert defined.get(name) == str(d["value"]), name
    kinds = re.compile(r"KR6X_(?:\w+_FRAC|\w+\d_MIN|\w+\d_MAX|HAS_\w+)")
    assert {n for n in defined if kinds.fullmatch(n)} == set(listed)
    sat = [a for k in committed["variants"]["fixed"]["kernels"] for a in k["args"]
           if "saturation" in a]
    for a in sat:  # per kernel, the same limits as the macros (a format shared by name)
        for i, (lo, hi) in enumerate(a["saturation"]):
            A = a["name"].upper()
            if listed[f"KR6X_{A}_FRAC"]["value"] == a["frac"]:
                assert (listed[f"KR6X_{A}{i}_MIN"]["value"],
                        listed[f"KR6X_{A}{i}_MAX"]["value"]) == (lo, hi), (a["name"], i)


def test_left_out_kernels_and_counts(ks, fs, others):
    """A fixed variant without a kernel: the manifest lists it under left_out with the
    reason, and the counts per variant follow."""
    gone = fs.kernels[-1]
    short = dataclasses.replace(fs, kernels=fs.kernels[:-1],
                                skipped=[(gone.name, "its ranges need more than 32 bits")])
    m = build_manifest(ks, short, others)
    assert m["variants"]["fixed"]["left_out"] == [
        {"name": gone.name, "reason": "its ranges need more than 32 bits"}]
    assert f"KR6X_HAS_{gone.name.upper()}" not in m["variants"]["fixed"]["macros"]
    n = len(ks.kernels)
    assert kernel_counts(m) == {"f64": n, "f32": n, "fixed": n - 1}
    assert f"kernels: fixed {gone.name}: left out: its ranges need more than 32 bits" in \
        changes(build_manifest(ks, fs, others), m)


def test_layout_accepts_it_and_refuses_a_stranger(tmp_path):
    copy = tmp_path / "g"
    shutil.copytree(GENERATED, copy)
    assert gen.check_out(copy) == copy.resolve()
    (copy / "manifest.json").write_text('{"mine": 1}\n')
    with pytest.raises(gen.OutputError, match="holds manifest.json, which kr6gen did not"):
        gen.check_out(copy)
    assert read(copy) is None
    assert read(GENERATED)["format"] == 1


def test_generate_check_compares_the_manifest(tmp_path, ks, monkeypatch):
    """A manifest edited by hand is a difference like any other."""
    from test_generate_out import run

    files = {p.relative_to(GENERATED).as_posix(): p.read_text()
             for p in GENERATED.rglob("*") if p.is_file()}
    monkeypatch.setattr(gen, "generate_files", lambda *a, **k: (ks, files))
    copy = tmp_path / "g"
    shutil.copytree(GENERATED, copy)
    m = copy / "manifest.json"
    m.write_text(m.read_text().replace('"format": 1', '"format": 2'))
    rc, out, err = run(["generate", "--check", "--out", str(copy)])
    assert rc == 1, out + err
    assert "--- g/manifest.json" in out.splitlines() and '- "format": 2,' in out.splitlines()


def test_every_header_states_every_model_number(model):
    """The lengths, the chain, the joint limits, speeds and accelerations, gravity,
    every link's and the payload's mass, centre of mass and inertia, and the Newton
    settings: in the f64, f32 and fixed headers alike (10 significant digits)."""
    from kr6gen.inertia import central_from_pseudo

    def n(x):
        return format(float(x), ".10g")

    want = [f"{k} = {n(v)} m" for k, v in model.lengths.items()]
    want.append("chain " + " ".join(f.text for f in model.chain))
    for i, j in enumerate(model.joints):
        want.append(f"q[{i}] in [{j.lower:.6g}, {j.upper:.6g}] rad (joint limits), "
                    f"|qd[{i}]| <= {j.max_speed:.6g} rad/s, |qdd[{i}]| <= {j.max_accel:.6g}")
    want.append("gravity (" + ", ".join(n(g) for g in model.gravity) + ") m/s^2")
    for li in (*model.links, model.payload):
        m, c, Ic = central_from_pseudo(li.J)
        want.append(f"{li.name}: {n(m)} kg at ({', '.join(n(x) for x in c)}) m")
        if Ic.any():
            want.append(f"inertia xx {n(Ic[0, 0])}, yy {n(Ic[1, 1])}, zz {n(Ic[2, 2])}, "
                        f"xy {n(Ic[0, 1])}, xz {n(Ic[0, 2])}, yz {n(Ic[1, 2])} kg m^2")
    want.append(f"tolerance {n(model.newton.tolerance)} m, at most "
                f"{model.newton.max_iterations} iterations, steps of at most "
                f"{n(math.degrees(model.newton.max_step))} deg")
    for var in ("f64", "f32", "fixed"):
        h = (GENERATED / var / "kr6.h").read_text()
        head = h[:h.index("*/")]
        for w in want:
            assert w in head, (var, w)


def test_changes_lists_model_numbers_formats_limits_bounds_and_kernels(committed):
    """The summary's kinds, one synthetic change each (the CLI's output is tested in
    tests/test_generate_out.py)."""
    new = json.loads(json.dumps(committed))
    new["model"]["numbers"]["joints"][2]["upper"] = 3.5
    new["model"]["numbers"]["links"][0]["mass"] = 71.0
    mac = new["variants"]["fixed"]["macros"]
    mac["KR6X_QD_FRAC"]["value"] -= 1
    mac["KR6X_QD1_MAX"]["real"] = 3.0
    mac["KR6X_ENERGY_E_FRAC"]["value"] += 2
    new["variants"]["f32"]["kernels"][0]["accuracy"]["bound"] = 1.0
    assert changes(committed, committed) == []
    got = changes(committed, new)
    f = committed["variants"]["fixed"]["macros"]
    assert got == [
        "model: joints[2].upper: 3.787532989 rad (217.01 deg) -> 3.5 rad (200.535 deg)",
        "model: links[0].mass: 70 -> 71",
        f"fixed point: KR6X_QD_FRAC: {f['KR6X_QD_FRAC']['value']} -> "
        f"{f['KR6X_QD_FRAC']['value'] - 1} fraction bits (qd: {f['KR6X_QD_FRAC']['format']} "
        f"-> {f['KR6X_QD_FRAC']['format']})",
        f"fixed point: saturation limits of qd (KR6X_QD<i>_MIN, _MAX): [1] "
        f"[{f['KR6X_QD1_MIN']['real']}, {f['KR6X_QD1_MAX']['real']}] -> "
        f"[{f['KR6X_QD1_MIN']['real']}, 3.0]",
        f"fixed point: KR6X_ENERGY_E_FRAC: {f['KR6X_ENERGY_E_FRAC']['value']} -> "
        f"{f['KR6X_ENERGY_E_FRAC']['value'] + 2} fraction bits (energy output E: "
        f"{f['KR6X_ENERGY_E_FRAC']['format']} -> {f['KR6X_ENERGY_E_FRAC']['format']})",
        f"bound: f32 fk_pose: {committed['variants']['f32']['kernels'][0]['accuracy']['bound']:.3g}"
        f" -> 1 (1 for R, m for p)",
    ], got
    many = changes(committed, new, limit=2)
    assert len(many) == 3 and many[-1] == "... and 4 more (compare the two manifest.json files)"


def test_fixed_macros_follow_the_fixed_set(fs):
    m = fixed_macros(fs)
    assert m["KR6X_Q_FRAC"]["value"] == next(a.f for a in fs.kernels[0].args if a.name == "q")
