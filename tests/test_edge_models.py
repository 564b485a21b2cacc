"""Every model `kr6gen generate` accepts yields C that compiles warning-free and
passes `kr6gen check`: a family of edge models, not only the KR 6.

Three models carry the edge conditions between them (each generated once, in
process, as `kr6gen generate` does: every variant and the golden vectors):

* bench, a horizontal test bench: gravity 0 (the gravity kernel's outputs are
  constant), no shoulder offset (L2 = 0), q1 and q3 over exactly -360..360 deg,
  q1 up to 1e12 deg/s (about the largest speed the model validation accepts with
  these masses) and 1e-3 deg/s^2, q2 up to 1e-3 deg/s and 1e6 deg/s^2, a
  1e6 kg carousel and a 1 g forearm, no payload;
* restricted: a subnormal gravity (5e-324 m/s^2), links of 40 m and 20 m, a
  3000 kg payload, and joint limits that exclude every special posture of the KR 6
  (q3 in -30..80 deg: neither the stretched nor the folded arm; q2 in -70..-10
  deg: the wrist centre never on the base axis; q1 in -90..120 deg);
* wide: q2 over a 600 deg range, which the closed-form IK does not serve: the
  checks of ik_newton read no closed-form geometry.

For each: gcc and clang at the strict flags of tests/test_build.py, every
variant; the checks `kr6gen check` runs (f64 and f32 against the interpreter,
the fixed point against exact references), on the same KernelSet; and the
golden vectors through the pure-C runner of c_tests/ (f64 and f32). The
restricted model is the golden vectors' test of the issue: cases built on the
KR 6's postures (a stretched arm with q3 = 1.5608 rad whatever the limits) made
c_tests fail on a valid model.

A model the validation refuses is not part of the family (the test says so and
skips).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from kr6gen.codegen.variants import VARIANTS
from kr6gen.fields import ModelError
from kr6gen.model import builtin_model_path

from conftest import need_tool

REPO = Path(__file__).resolve().parents[1]
STD = {"f64": "c89", "f32": "c99", "fixed": "c99"}


def _sub(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


def _joint(text: str, name: str, **keys) -> str:
    i = text.index(f'name = "{name}"')
    end = text.index("[[", i)
    block = text[i:end]
    for key, value in keys.items():
        block, n = re.subn(rf"^{key} = .*$", f"{key} = {value!r}", block, flags=re.M)
        assert n == 1, key
    return text[:i] + block + text[end:]


def _link_mass(text: str, name: str, mass: float) -> str:
    """The link's mass, its inertia scaled alike (still positive definite, still
    meeting the triangle inequality)."""
    i = text.index(f'name = "{name}"')
    end = text.find("[[", i)
    end = len(text) if end < 0 else end
    block = text[i:end]
    k = mass / float(re.search(r"^mass = (.*)$", block, flags=re.M)[1])
    block = re.sub(r"^mass = .*$", f"mass = {mass!r}", block, flags=re.M)
    block = re.sub(r"\b(xx|yy|zz|xy|xz|yz) = ([-0-9.e+]+)",
                   lambda m: f"{m[1]} = {float(m[2]) * k!r}", block)
    return text[:i] + block + text[end:]


def bench() -> str:
    t = builtin_model_path().read_text()
    t = _sub(t, "vector = [0.0, 0.0, -9.81]", "vector = [0.0, 0.0, 0.0]")
    t = _sub(t, "L2 = { value = 0.260,", "L2 = { value = 0.0,")
    t = _joint(t, "q1", lower_deg=-360.0, upper_deg=360.0, max_speed_deg_s=1e12,
               max_accel_deg_s2=1e-3)
    t = _joint(t, "q2", max_speed_deg_s=1e-3, max_accel_deg_s2=1e6)
    t = _joint(t, "q3", lower_deg=-360.0, upper_deg=360.0)
    t = _link_mass(t, "link 1 (carousel)", 1e6)
    t = _link_mass(t, "link 3 (forearm with locked wrist)", 1e-3)
    return t[:t.index("[payload]")] + t[t.index("[ik_newton]"):]


def restricted() -> str:
    t = builtin_model_path().read_text()
    t = _sub(t, "vector = [0.0, 0.0, -9.81]", "vector = [0.0, 0.0, -5e-324]")
    t = _sub(t, "L3 = { value = 0.680,", "L3 = { value = 40.0,")
    t = _sub(t, "L4 = { value = 0.6709135562797938,", "L4 = { value = 20.0,")
    t = _joint(t, "q1", lower_deg=-90.0, upper_deg=120.0)
    t = _joint(t, "q2", lower_deg=-70.0, upper_deg=-10.0)
    t = _joint(t, "q3", lower_deg=-30.0, upper_deg=80.0)
    return _sub(t, "mass = 16.0\n", "mass = 3000.0\n")


def wide() -> str:
    """q2 over -300..300 deg (a 600 deg range): too wide for the closed-form IK (it
    has no previous angle for q2), so ik_newton is the arm's IK in every variant."""
    t = builtin_model_path().read_text()
    return _joint(t, "q2", lower_deg=-300.0, upper_deg=300.0)


MODELS = {"bench": bench, "restricted": restricted, "wide": wide}

@pytest.fixture(scope="module", params=list(MODELS))
def edge(request, tmp_path_factory):
    """(name, model, ks, folder with every variant and golden/) of one edge model."""
    from kr6gen.generate import generate_files
    from kr6gen.model import load_model

    name = request.param
    d = tmp_path_factory.mktemp(f"edge-{name}")
    path = d / f"{name}.toml"
    path.write_text(MODELS[name]())
    try:
        model = load_model(path)
    except ModelError as e:
        pytest.skip(f"{name}: refused by the model validation ({e}): not a model generate "
                    f"accepts")
    ks, files = generate_files(model)
    out = d / "out"
    for rel, text in files.items():
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_text(text)
    return name, model, ks, out


@pytest.mark.parametrize("variant", ["f64", "f32", "fixed"])
def test_compiles_warning_free(edge, variant, tmp_path):
    from kr6gen.verify.build import compile_strict

    name, model, _, out = edge
    src = out / variant / f"{model.prefix}.c"
    for cc in ("gcc", "clang"):
        need_tool(cc, cc)
        try:
            compile_strict(src, tmp_path / f"{cc}.o", std=STD[variant], opt="-O2", cc=cc)
        except RuntimeError as e:
            raise AssertionError(f"{name}/{variant} with {cc}: {e}") from None


@pytest.fixture(scope="module")
def checked(edge):
    """{variant: the rows of what `kr6gen check` runs, on the generation's own
    KernelSet, or the exception that stopped it}: each variant built and checked once."""
    from kr6gen.verify.build import build
    from kr6gen.verify.checks import check_all

    name, model, ks, out = edge
    rows = {}
    for variant in ("f64", "f32", "fixed"):
        try:
            if variant == "fixed":
                from kr6gen.fixedpoint.check import check_fixed

                rows[variant], skipped = check_fixed(ks, out / "fixed")
                header = (out / "fixed" / f"{model.prefix}.h").read_text()
                for kernel, why in skipped:  # left out with the reason, in the header too
                    assert why and kernel in header
            else:
                v = VARIANTS[variant]
                lib, ffi = build(out / variant, prefix=model.prefix, std=v.std)
                rows[variant] = check_all(ks, v, lib, ffi)
        except Exception as e:  # noqa: BLE001 - reported by the test of that variant
            rows[variant] = e
    return rows


@pytest.mark.parametrize("variant", ["f64", "f32", "fixed"])
def test_passes_check(edge, checked, variant):
    """What `kr6gen check` runs (f64 and f32 against the interpreter within the
    running bounds, fixed point against exact references within its header's)."""
    rows = checked[variant]
    if isinstance(rows, Exception):
        raise rows
    bad = [r for r in rows if not r.ok]
    assert rows and not bad, bad


def test_c_tests_pass_on_the_golden_vectors(edge):
    """The golden vectors come from the model's own geometry and limits: the pure-C
    runner passes them, f64 and f32 (gcc, the Makefile's strict flags)."""
    from test_c_tests import BUILD, closing_line, golden_counts, make

    need_tool("gcc", "gcc")
    need_tool("make", "make")
    name, model, _, out = edge
    for v in ("f64", "f32"):
        r = make(f"run-gcc-{v}", (out, out / "golden"), build=BUILD / f"edge-{name}",
                 extra=[f"PREFIX={model.prefix}"])
        passed, failed = closing_line(r.stdout)
        fails = [ln for ln in r.stdout.splitlines() if ln.startswith("FAIL")]
        assert failed == 0 and not fails and r.returncode == 0, "\n".join(fails[:20])
        assert passed == golden_counts(out / "golden", model.prefix)


def test_golden_cases_follow_the_limits(edge):
    """No case assumes the KR 6's postures: where the limits exclude the stretched, the
    folded arm and the base axis, their cases expect the LIMITS flag with BOUNDARY or
    BASE_AXIS; every q_prev the IK cases give lies within the limits (f32 values of
    them: 1e-6 rad to spare)."""
    name, model, ks, out = edge
    text = (out / "golden" / f"{model.prefix}_golden.h").read_text()
    rows = re.findall(r"^    \{\{\{(.*)\}, \"([^\"]*)\"\}", text, flags=re.M)
    ik = [(body, what) for body, what in rows if what.startswith(("boundary", "base axis",
                                                                   "round trip"))]
    if ks.geometry is None:
        # the closed form does not serve this chain (the generation's notes say why):
        # no closed-form IK cases, the Newton IK's cases still from the limits
        assert not ik and any("ik (closed form) left out" in n for n in ks.notes)
        assert "Newton IK." in text
        return
    assert ik
    if name == "restricted":
        boundary = [(b, w) for b, w in ik if w.startswith("boundary")]
        assert boundary and all("outside the q3 limits" in w for _, w in boundary)
        assert all(", 0, {5, 5}, 1," in b for b, _ in boundary)  # BOUNDARY | LIMITS
        assert all(", {6, 6}, 3," in b for b, w in ik if w.startswith("base axis"))
    lo, hi = model.lower, model.upper
    for body, what in ik:
        q_prev = [float(x) for x in re.search(r"\}\}, \{([^}]*)\}", body)[1].split(",")]
        assert all(lo[i] - 1e-6 <= q_prev[i] <= hi[i] + 1e-6 for i in range(3)), (what, q_prev)


def test_every_statement_holds_at_the_largest_accepted_speeds(edge, checked):
    """The bench's carousel of 1e6 kg at 1e12 deg/s, about the largest speed the
    model validation accepts (kr6gen.model.check_servable keeps the dynamics below
    1e30, far below float32's 3.4e38): both float headers state the energy's bound
    (none says "not stated: over the declared domain") and check compares every
    sample, leaving none out."""
    name, model, ks, out = edge
    if name != "bench":
        pytest.skip("the bench model has the largest speeds")
    for variant in ("f32", "f64"):
        header = (out / variant / f"{model.prefix}.h").read_text()
        i = header.index(f"/* {model.prefix}_energy:")
        doc = header[i:header.index("*/", i)]
        assert "accuracy: |E[i] - exact| <=" in doc and "not stated" not in doc, doc
    row = next(r for r in checked["f32"] if r.kernel == "energy")
    assert row.ok and "left out" not in row.tol_text