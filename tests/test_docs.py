"""What the README and docs/ tell a user is true of the code.

* every relative link and in-page anchor resolves;
* every test a document names as a check exists;
* the README's example model file is a valid model, and its example error line is
  what kr6gen prints for that mistake;
* the README's CMake snippet, with docs/cmake/kr6gen.cmake, and its plain compiler
  commands build the checked-in generated/ into a program that links and runs.

No generation: the builds use generated/ as committed (a few seconds in all).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from kr6gen.fields import ModelError
from kr6gen.model import builtin_model_path, parse_model

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
DOCS = [README, REPO / "docs" / "PAPER.md", REPO / "docs" / "DESIGN_NOTES.md",
        REPO / "docs" / "FIXED_POINT_COST.md", REPO / "c_tests" / "README.md"]
IN_CI = os.environ.get("CI", "").lower() == "true"


def need(tool: str, package: str) -> str:
    path = shutil.which(tool)
    if path is None:
        msg = f"{tool} not found: install the Debian package {package}"
        if IN_CI:
            pytest.fail(msg + " (CI=true: a missing tool fails)")
        pytest.skip(msg)
    return path


def slug(heading: str) -> str:
    """GitHub's anchor for a Markdown heading."""
    s = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return s.replace(" ", "-")


def blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", text, flags=re.M | re.S)


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(REPO)))
def test_links_and_anchors_resolve(doc):
    text = doc.read_text(encoding="utf-8")
    anchors = {slug(h) for h in re.findall(r"^#+ (.*)$", text, flags=re.M)}
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    assert links or doc != README, doc
    for link in links:
        if re.match(r"[a-z]+:", link):
            continue  # a web address
        path, _, anchor = link.partition("#")
        if path:
            assert (doc.parent / path).exists(), f"{doc.name}: {link}"
        elif anchor:
            assert anchor in anchors, f"{doc.name}: #{anchor} (anchors: {sorted(anchors)})"


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_cited_test_exists(doc):
    text = doc.read_text(encoding="utf-8")
    for module, name in sorted(set(re.findall(r"tests/(test_\w+\.py)::(test_\w+)", text))):
        source = (REPO / "tests" / module).read_text(encoding="utf-8")
        assert re.search(rf"^def {name}\(", source, flags=re.M), f"{doc.name}: {module}::{name}"
    for module in sorted(set(re.findall(r"`tests/(test_\w+\.py)`", text))):
        assert (REPO / "tests" / module).is_file(), f"{doc.name}: tests/{module}"


def test_the_readme_example_model_is_valid():
    text = README.read_text(encoding="utf-8")
    (example,) = blocks(text, "toml")
    model = parse_model(example, "weld.toml")
    assert model.prefix == "weld" and model.n == 3 and model.payload.mass == 8.0
    assert f"`{model.prefix}x_fk_pose`" in text and f"{model.prefix}_gen/f64/{model.prefix}.h" in text


def test_the_readme_error_line_is_what_kr6gen_prints():
    text = README.read_text(encoding="utf-8")
    line = re.search(r"^    (kr6gen: error: my_arm\.toml: .*)$", text, flags=re.M)[1]
    builtin = builtin_model_path().read_text(encoding="utf-8")
    old = "xx = 0.08, yy = 0.975, zz = 0.975"
    assert old in builtin
    with pytest.raises(ModelError) as e:
        parse_model(builtin.replace(old, "xx = 0.08, yy = 0.975, zz = 2.5"), "my_arm.toml")
    assert f"kr6gen: error: {e.value}" == line


MAIN_C = r"""
#include <stdio.h>
#include "f32/kr6.h"
#include "fixed/kr6.h"

int main(void)
{
    const float q[3] = {0.0F, 0.0F, 0.0F};
    const int32_t qx[3] = {0, 0, 0};
    float p[3];
    int32_t px[3];
    double scale = 1.0;
    int i;
    kr6_fk_position(q, p);
    if (kr6x_fk_position(qx, px) != KR6X_OK) {
        return 1;
    }
    for (i = 0; i < KR6X_FK_POSITION_P_FRAC; i++) {
        scale *= 0.5;
    }
    printf("%.9e %.9e %.9e\n", (double)p[0], (double)p[1], (double)p[2]);
    printf("%.9e %.9e %.9e\n", px[0] * scale, px[1] * scale, px[2] * scale);
    return 0;
}
"""


def _check_output(out: str, model) -> None:
    """Both lines are the wrist centre at q = 0, (L2 + L4, 0, L1 + L3), within the
    headers' stated fk_position bounds (f32 and fixed) plus the 9 digits printed."""
    L = model.lengths
    exact = (L["L2"] + L["L4"], 0.0, L["L1"] + L["L3"])
    gen = REPO / "generated"
    bounds = []
    for v, pat in (("f32", r"accuracy: \|p\[i\] - exact\| <= ([0-9.e+-]+) m"),
                   ("fixed", r"p\[\d\] Q\d+\.\d+: \|err\| <= ([0-9.e+-]+)")):
        header = (gen / v / "kr6.h").read_text(encoding="utf-8")
        doc = header.split("kr6_fk_position:" if v == "f32" else "kr6x_fk_position:", 1)[1]
        bounds.append(max(float(b) for b in re.findall(pat, doc.split("*/", 1)[0])))
    lines = out.split("\n")
    assert len([ln for ln in lines if ln]) == 2, out
    for ln, bound in zip(lines, bounds):
        got = [float(x) for x in ln.split()]
        for g, e in zip(got, exact):
            assert abs(g - e) <= bound + 1e-9 * max(1.0, abs(e)), (ln, exact, bound)


def test_the_readme_cmake_snippet_builds_and_runs(tmp_path):
    need("cmake", "cmake")
    need("cc", "gcc")
    from kr6gen.model import load_model

    (snippet,) = blocks(README.read_text(encoding="utf-8"), "cmake")
    (tmp_path / "cmake").mkdir()
    shutil.copy(REPO / "docs" / "cmake" / "kr6gen.cmake", tmp_path / "cmake")
    shutil.copytree(REPO / "generated", tmp_path / "generated")
    (tmp_path / "CMakeLists.txt").write_text(snippet)
    (tmp_path / "main.c").write_text(MAIN_C)
    build = tmp_path / "build"
    for cmd in (["cmake", "-S", str(tmp_path), "-B", str(build), "-DKR6GEN_STRICT=ON"],
                ["cmake", "--build", str(build)]):
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
    # only what the program links is built, each in its ISO standard
    assert not list(build.glob("**/libkr6gen_f64.a"))
    r = subprocess.run([str(build / "firmware")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    _check_output(r.stdout, load_model())


def test_the_readme_compiler_commands_build_and_run(tmp_path):
    need("cc", "gcc")
    from kr6gen.model import load_model

    text = README.read_text(encoding="utf-8")
    section = text.split("**Without CMake**", 1)[1].split("**", 1)[0]
    commands = [ln.strip() for ln in section.splitlines() if ln.startswith("    cc ")]
    assert len(commands) == 3, section
    shutil.copytree(REPO / "generated", tmp_path / "generated")
    (tmp_path / "main.c").write_text(MAIN_C)
    for cmd in commands:
        r = subprocess.run(cmd, shell=True, cwd=tmp_path, capture_output=True, text=True,
                           timeout=300)
        assert r.returncode == 0, cmd + "\n" + r.stderr
    r = subprocess.run([str(tmp_path / "firmware")], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    _check_output(r.stdout, load_model())


def test_the_readme_names_the_test_command_ci_runs():
    """The README's second set-up command, `bash .ci/run`, runs the test command the
    README states: the same pytest line in both."""
    run = (REPO / ".ci" / "run").read_text()
    cmds = [ln.strip() for ln in run.splitlines() if ln.strip().startswith("python3 -m pytest")]
    assert len(cmds) == 1, cmds
    assert f"`{cmds[0]}`" in README.read_text().replace("\n", " "), cmds[0]
    assert "    bash .ci/run\n" in README.read_text()
