"""kr6gen.benchmarks.old_new: the KR 6's kernels of a commit beside today's in one
binary. Against HEAD's own generated/ (the same files under other names) every kernel
is compared, the two builds agree exactly, state the same bounds and take the same
instructions; the parsing of declarations and bounds is held to a header of its own."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from kr6gen.benchmarks import old_new

REPO = Path(__file__).resolve().parents[1]


def test_declarations_and_stated_bounds_are_read_per_kernel():
    h = "\n".join([
        "/* fk: ...", " *   accuracy: |p[i] - exact| <= 1.3e-15 m for every q", " */",
        "void kr6_fk_position(const double q[3], double p[3]);",
        "/* no statement */", "int kr6_ik(const double p[3], const double q_prev[3], int branch,"
        " double q[3]);",
        " *   accuracy: |qdd[i]| <= 8.6e-12 rad/s^2 ... ([-1266.57, 1266.57], <= 2.5e-3",
        "int kr6_forward_dynamics(const double q[3], const double qd[3], const double tau[3], "
        "double qdd[3]);"])
    d = old_new.declarations(h)
    assert set(d) == {"kr6_fk_position", "kr6_ik", "kr6_forward_dynamics"}
    assert d["kr6_ik"] == ("int kr6_ik(const double p[3], const double q_prev[3], int branch, "
                           "double q[3]);")
    b = old_new.stated_bounds(h)
    # a line stating several bounds: the largest
    assert b == {"kr6_fk_position": 1.3e-15, "kr6_forward_dynamics": 2.5e-3}
    ren = old_new.rename_header(["kr6_a(kr6_b); KR6_C"], "old_f64_")
    assert "#define kr6_a old_f64_kr6_a" in ren and "#define kr6_b old_f64_kr6_b" in ren
    assert "KR6_C" not in ren


def test_head_against_itself_is_the_same_in_every_figure_but_time():
    if shutil.which("cc") is None or shutil.which("git") is None:
        pytest.skip("needs cc and git")
    r = subprocess.run(["git", "-C", str(REPO), "cat-file", "-e", "HEAD:generated/f64/kr6.c"],
                       capture_output=True)
    if r.returncode != 0:
        pytest.skip("no git history in this checkout (a shallow clone or an sdist)")
    dirty = subprocess.run(["git", "-C", str(REPO), "diff", "--quiet", "HEAD", "--",
                            "generated"], capture_output=True).returncode
    if dirty:
        pytest.skip("generated/ differs from HEAD's: not the same files")
    res = old_new.compare("HEAD", ("f64",), reps=3, batch_ms=0.2, callgrind_calls=64,
                          log=lambda s: None)
    rows = res["f64"]
    assert res["changed"]["f64"] == [] and len(rows) >= 13
    for k, r in rows.items():
        assert r["max_rel"] == 0.0, k  # the same C: the same bits
        assert r["old_bound"] == r["new_bound"], k
        assert r["old_ns"] > 0 and r["new_ns"] > 0
        if "new_instr" in r:
            assert r["old_instr"] == r["new_instr"], k
    assert "| inverse_dynamics |" in old_new.markdown(res)
