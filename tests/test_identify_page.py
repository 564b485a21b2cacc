"""The identification page, `kr6gen identify --demo` (kr6gen/identify/page.py).

The page runs on a short excitation (3 harmonics, a 5 s period, one optimiser
start of 2 iterations) sampled at 50 Hz (full state, 500 samples) and 200 Hz
(q and tau, about 1700 samples after trimming): about 10 s.  What could fail:

* the command's files: the page, its JSON, four PNGs of the stated size, drawn
  (many colours), without Software or time metadata; the same arguments give
  the same numbers and figures;
* the Markdown's numbers are the JSON's: every parameter and joint row parsed
  back and compared to 6 significant digits (the page's format: a relative
  difference below 5e-6);
* recovery: under the noise model the z scores are standard normal, so all r
  of them stay below the Sidak bound Phi^-1((1 + 0.999^(1/r)) / 2) and chi^2
  below its 0.999 quantile with probability 0.999 (a correct estimator passes
  at that confidence; the seed makes the pass reproducible);
* the JSON's numbers against each other, computed along different paths: z =
  (estimate - true) / std, the 3 sigma interval, the drive parameters' true
  values against simulate.TRUE_DRIVE, and chi^2 (from the covariance) against
  the sum over joints of N (model vs noise-free RMS / estimated sigma)^2 (from
  the torque series), which are the same quadratic form;
* residuals: RMS / sigma within 1 +- 5 / sqrt(2 N) (five standard deviations of
  a mean of N squared standard normal scores);
* without matplotlib the command stops before any work with kr6gen report's
  message (exit 2, the module and the extra to install), nothing written.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
import struct
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from kr6gen import cli
from kr6gen.identify import page as P
from kr6gen.identify import simulate as S

SMALL = ["--starts", "1", "--iterations", "2", "--harmonics", "3", "--period", "5",
         "--rate", "200", "--state-rate", "50"]
FILES = ["REPORT.md", "report.json", *P.FIGURES]


def run_main(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(argv)
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """The page written by the command."""
    out = tmp_path_factory.mktemp("page") / "identification"
    rc, stdout, err = run_main(["identify", "--demo", "--out", str(out), *SMALL])
    assert rc == 0, stdout + err
    return out


def doc(out: Path) -> tuple[dict, str]:
    return (json.loads((out / "report.json").read_text(encoding="utf-8")),
            (out / "REPORT.md").read_text(encoding="utf-8"))


def test_the_command_writes_the_page(page):
    out = page
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)
    S_, md = doc(out)
    assert S_["command"].startswith("kr6gen identify --demo --out ")
    assert "--harmonics 3" in S_["command"] and S_["command"] in md
    for name in P.FIGURES:
        assert f"]({name})" in md, name
    assert S_["figures"] == list(P.FIGURES)


def test_figures_are_drawn_at_their_size_without_metadata(page):
    import matplotlib.image as mpimg

    out = page
    for name, (w, h) in P.FIGURES.items():
        img = mpimg.imread(out / name)
        assert img.shape[:2] == (round(h * P.DPI), round(w * P.DPI)), name
        packed = np.round(img * 255).astype(np.uint8).reshape(-1, img.shape[2])
        packed = np.ascontiguousarray(np.pad(packed, ((0, 0), (0, 4 - img.shape[2]))))
        assert len(np.unique(packed.view(np.uint32))) > 50, name  # not a blank canvas
        data = (out / name).read_bytes()
        i = 8
        while i < len(data):
            n, = struct.unpack(">I", data[i:i + 4])
            if data[i + 4:i + 8] in (b"tEXt", b"iTXt", b"zTXt"):
                key = data[i + 8:i + 8 + n].split(b"\0")[0]
                assert key not in (b"Software", b"Creation Time", b"date:create"), (name, key)
            i += 12 + n


def test_the_same_arguments_give_the_same_numbers_and_bytes(page, tmp_path):
    """The simulation and design are seeded: computed again in this process with
    the command's arguments, every number of report.json is the same, and a
    figure drawn again from them has the same bytes."""
    S_, _ = doc(page)
    again = P.compute(seed=0, periods=2, rate_full=50.0, rate_q=200.0, cutoff_hz=4.0,
                      design_kw={"period": 5.0, "harmonics": 3, "starts": 1, "iterations": 2})
    T = json.loads(json.dumps(P.summarize(again, S_["command"], S_["model"]["file"])))
    assert T == S_
    P._fig_histogram(again, T, tmp_path)
    name = "residual_histogram.png"
    assert (tmp_path / name).read_bytes() == (page / name).read_bytes()


def _num(cell: str) -> float:
    return float(cell.strip().strip("`"))


def _close(text: str, value: float) -> bool:
    """A 6-significant-digit cell against the JSON's float: relative 5e-6
    (half a unit of the 6th digit is at most 5e-6 of the value)."""
    x = _num(text)
    return abs(x - value) <= 5e-6 * abs(value) + 1e-300


def test_the_markdown_shows_the_json_numbers(page):
    S_, md = doc(page)
    lines = md.splitlines()
    for mode, title in (("full", "### Full state (`full`)"),
                        ("q_tau", "### Q and tau only (`q_tau`)")):
        i = lines.index(title)
        rows = [ln for ln in lines[i + 3:] if ln.startswith("| `")]
        rows = rows[:len(S_["modes"][mode]["parameters"])]
        params = S_["modes"][mode]["parameters"]
        assert len(params) == S_["base_parameters"] == 25
        for ln, p in zip(rows, params):
            cells = [c.strip() for c in ln.strip("|").split("|")]
            assert cells[0] == f"`{p['name']}`" and cells[1] == p["unit"], (cells, p)
            for cell, key in zip(cells[2:7], ("true", "estimate", "std", "lo_3sigma",
                                               "hi_3sigma")):
                assert _close(cell, p[key]), (p["name"], key, cell, p[key])
            assert abs(_num(cells[7]) - p["z"]) <= 0.005, (p["name"], cells[7], p["z"])
            assert _close(cells[8], p["consistent"]), (p["name"], cells[8])
        joint_rows = [ln for ln in lines if ln.startswith(f"| `{mode}` |")]
        assert len(joint_rows) == 3
        for ln, j in zip(joint_rows, S_["modes"][mode]["joints"]):
            cells = [c.strip() for c in ln.strip("|").split("|")]
            assert int(cells[1]) == j["joint"]
            for cell, key in ((cells[2], "noise_sigma"), (cells[3], "sigma_estimated"),
                              (cells[4], "residual_rms_consistent"),
                              (cells[6], "model_vs_true_rms"), (cells[7], "tau_max_abs")):
                assert _close(cell, j[key]), (mode, j["joint"], key, cell)
            assert abs(_num(cells[5]) - j["rms_over_sigma"]) <= 5e-5
    full, qt = S_["modes"]["full"], S_["modes"]["q_tau"]
    row = next(ln for ln in lines if ln.startswith("| max \\|z\\|"))
    got = [float(x) for x in re.findall(r"\| ([0-9.e+-]+)(?: \(`[^`]*`\))? ", row + " ")]
    assert len(got) == 3
    for x, v in zip(got, (full["max_abs_z"], qt["max_abs_z"], full["z_bound"])):
        assert abs(x - v) <= 5e-6 * v, (row, v)
    row = next(ln for ln in lines if ln.startswith("| chi^2 ("))
    cells = [c.strip() for c in row.strip("|").split("|")]
    for cell, v in zip(cells[1:4], (full["chi2"], qt["chi2"], full["chi2_bound"])):
        assert _close(cell, v), (row, v)
    row = next(ln for ln in lines if ln.startswith("| cond(weighted Y_b)"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert _close(cells[1], full["cond_weighted"]) and _close(cells[2], qt["cond_weighted"])


def test_recovered_parameters_lie_within_their_bounds(page):
    S_, md = doc(page)
    r = S_["base_parameters"]
    zb, c2 = S.z_threshold(r, 1e-3), S.chi2_threshold(r, 1e-3)
    assert 4.0 < zb < 4.2 and 50 < c2 < 55  # r = 25: 4.11 and 52.6
    for mode in P.MODES:
        M = S_["modes"][mode]
        assert M["z_bound"] == zb and M["chi2_bound"] == c2
        assert M["max_abs_z"] <= zb, mode
        assert M["chi2"] <= c2, mode
        assert M["passes"]
        z = []
        for p in M["parameters"]:
            # the JSON's z is (estimate - true) / std: rounding only (relative 1e-12)
            zz = (p["estimate"] - p["true"]) / p["std"]
            assert abs(zz - p["z"]) <= 1e-9 * max(1.0, abs(zz)), p
            assert math.isclose(p["lo_3sigma"], p["estimate"] - 3 * p["std"], rel_tol=1e-12,
                                abs_tol=1e-15)
            assert math.isclose(p["hi_3sigma"], p["estimate"] + 3 * p["std"], rel_tol=1e-12,
                                abs_tol=1e-15)
            z.append(zz)
        z = np.abs(np.array(z))
        assert math.isclose(float(np.max(z)), M["max_abs_z"], rel_tol=1e-9)
        inside = sum(p["lo_3sigma"] <= p["true"] <= p["hi_3sigma"] for p in M["parameters"])
        assert inside == M["within_3sigma"] == int(np.sum(z <= 3))
        assert "yes" in next(ln for ln in md.splitlines()
                             if ln.startswith("| recovered within the bounds"))
    # the drive parameters that stand alone as base parameters: their true values
    # are the simulation's TRUE_DRIVE (not recomputed by the page's code)
    truth = {p["name"]: p["true"] for p in S_["modes"]["full"]["parameters"]}
    for j in range(3):
        for i, nm in enumerate(("F_v", "F_c", "F_o")):
            assert truth[f"{nm}{j + 1}"] == S.TRUE_DRIVE[j, i + 1]
    assert truth["I_a3"] == S.TRUE_DRIVE[2, 0]
    assert [d["F_c"] for d in S_["drive_true"]] == list(S.TRUE_DRIVE[:, 2])


def test_chi2_is_the_prediction_error_in_noise_units(page):
    """Full state: the model is evaluated at the true state, so the error of its
    prediction, Y_b (beta - beta_true) per sample, weighted by the estimated
    noise, is the quadratic form chi^2 = dv^T cov^-1 dv (cov = (A^T A)^-1 of the
    weighted regressor A). The page computes one from the covariance and the
    other from the torque series; they differ by the consistency fit's move
    (at most max |z_consistent| std per parameter: at most r times that in the
    norm) and rounding."""
    S_, _ = doc(page)
    M = S_["modes"]["full"]
    N, r = M["samples"], M["dof"]
    q = sum(N * (j["model_vs_true_rms"] / j["sigma_estimated"]) ** 2 for j in M["joints"])
    slack = r * M["consistent_max_abs_move"] + 1e-8 * math.sqrt(M["chi2"])
    assert abs(math.sqrt(q) - math.sqrt(M["chi2"])) <= slack, (q, M["chi2"], slack)


def test_residuals_have_the_noise_level(page):
    S_, _ = doc(page)
    for mode in P.MODES:
        M = S_["modes"][mode]
        for j in M["joints"]:
            bound = 5 / math.sqrt(2 * M["samples"])
            assert j["rms_over_sigma_bound"] == bound
            assert abs(j["rms_over_sigma"] - 1) <= bound, (mode, j)
            # the noise estimate, by the same statistics
            assert abs(j["sigma_estimated"] / j["noise_sigma"] - 1) <= bound, (mode, j)


def _without(monkeypatch, module: str, argv: list[str]) -> tuple[int, str, str, float]:
    monkeypatch.setitem(sys.modules, module, None)  # import <module> fails
    t0 = time.perf_counter()
    rc, out, err = run_main(argv)
    return rc, out, err, time.perf_counter() - t0


def test_without_matplotlib_the_page_says_what_kr6gen_report_says(monkeypatch, tmp_path):
    out = tmp_path / "page"
    rc, stdout, err, took = _without(monkeypatch, "matplotlib",
                                     ["identify", "--demo", "--out", str(out)])
    assert rc == 2 and stdout == "", stdout + err
    (line,) = err.splitlines()
    assert line.startswith("kr6gen: error: (environment): matplotlib: not installed"), line
    assert "pip install 'kr6gen[report]'" in line, line
    assert not out.exists()
    assert took < 2.0, took  # checked first: load the model, probe --out, import
    rc2, _, err2 = run_main(["report", "--out", str(tmp_path / "report")])
    assert rc2 == 2
    assert line == err2.strip().replace("kr6gen report needs it",
                                        "kr6gen identify --demo needs it")


def test_without_scipy_the_page_names_the_identify_extra(monkeypatch, tmp_path):
    rc, stdout, err, _ = _without(monkeypatch, "scipy",
                                  ["identify", "--demo", "--out", str(tmp_path / "p")])
    assert rc == 2 and stdout == "", stdout + err
    (line,) = err.splitlines()
    assert line.startswith("kr6gen: error: (environment): scipy: not installed"), line
    assert "pip install 'kr6gen[identify]'" in line, line


@pytest.mark.parametrize("extra, message", [
    (["data.csv"], "--demo: DATA.csv does not go with it"),
    (["--no-drive"], "--demo: --no-drive does not go with it"),
    (["--rate", "0"], "--rate 0.0: out of range"),
    (["--cutoff", "150", "--rate", "200"], "--cutoff 150.0: out of range"),
    (["--model", "kr6_6axis"], "--demo simulates an arm of 3 joints"),
])
def test_bad_demo_arguments(tmp_path, extra, message):
    out = tmp_path / "p"
    rc, stdout, err = run_main(["identify", "--demo", "--out", str(out), *extra])
    assert rc == 2 and stdout == "", stdout + err
    (line,) = err.splitlines()
    assert line.startswith("kr6gen: error: ") and message in line, line
    assert not out.exists()


def test_out_naming_a_file_is_refused(tmp_path):
    afile = tmp_path / "notes.txt"
    afile.write_text("mine\n")
    rc, _, err = run_main(["identify", "--demo", "--out", str(afile)])
    assert rc == 2 and f"{afile}: --out: exists and is not a folder" in err, err
    assert afile.read_text() == "mine\n"
