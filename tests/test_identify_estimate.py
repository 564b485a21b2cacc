"""Identification (kr6gen.identify.estimate, excitation, simulate, writer, cli) on
the built-in KR 6 with simulated measurements.

The simulated torques come from kr6gen.derive.recursive.rnea (not from the
regressor that is identified) plus the drive terms, with Gaussian noise of
known standard deviation, so the estimate's errors can be held to
statistics:

* recovery: under the noise model each z_k = (beta_hat_k - beta_k) / std_k is
  standard normal (N = 4000 samples: the estimated standard deviations are
  exact to 1e-2), and the r = 25 scores all stay below
  z* = Phi^-1((1 + 0.999^(1/r)) / 2) = 4.11 with probability 0.999 (Sidak);
  jointly, chi^2 = dv^T cov^-1 dv follows chi^2_r, below its 0.999 quantile
  (52.6) with probability 0.999.  The runs are seeded, so a pass is
  reproducible; the thresholds are what a correct estimator passes at that
  confidence, not tuned to these seeds.
* noise estimates: sigma_hat_j^2 (N - h_j) / sigma_j^2 is chi^2 with N - h_j
  degrees of freedom, so sigma_hat_j / sigma_j - 1 has standard deviation
  1 / sqrt(2 (N - h_j)) = 0.011: within 5 of those (0.056).
* prediction: the consistent model's torques against the data have the
  noise's RMS: RMS^2 / sigma^2 averages N - r/n squared samples per joint, so
  it is within 1 +- 5 sqrt(2 / N) (= 0.11) of 1.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kr6gen.identify import estimate as E
from kr6gen.identify import simulate as S
from kr6gen.identify.base import base_parameters
from kr6gen.identify.chain import model_pi, serial_from_model
from kr6gen.identify.cli import main
from kr6gen.identify.excitation import Limits, design, random_excitation
from kr6gen.identify.regressor import regressor
from kr6gen.model import load_model, parse_model

from reference import rnea as float_rnea  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def model_torques(model, q, qd, qdd) -> np.ndarray:
    """The inverse dynamics of a parsed model file by the independent float
    Newton-Euler of tests/reference/rnea.py (it reads the factors and the
    link frames itself)."""
    return np.array([float_rnea.inverse_dynamics(model, q[k], qd[k], qdd[k])
                     for k in range(q.shape[0])])


@pytest.fixture(scope="module")
def kr6():
    model = load_model()
    ch = serial_from_model(model)
    bp = base_parameters(regressor(ch, drive=True))
    ex = random_excitation(Limits.from_model(model), seed=3)
    return model, ch, bp, ex


def test_full_data_recovers_the_base_parameters(kr6):
    model, _, bp, ex = kr6
    res = S.run(model, mode="full", excitation=ex, rate_hz=200.0, seed=11)
    r = res.r
    assert r == bp.r == 25 and res.samples == 4000
    zmax = S.z_threshold(r)
    assert 4.0 < zmax < 4.2
    assert np.max(np.abs(res.z)) <= zmax, dict(zip(res.names, np.round(res.z, 2)))
    assert res.chi2 <= S.chi2_threshold(r)
    sig = 1 / np.sqrt(2 * (res.samples - r / 3))
    assert np.all(np.abs(res.est.sigma / res.sigma_tau - 1) <= 5 * sig)
    # the consistent fit moves no base parameter: the estimate is consistent
    assert np.max(np.abs(res.cons.z)) <= 1e-3
    assert np.all(res.cons.min_eig > 0)
    # the consistent model predicts the noise-free torques far better than the noise
    assert np.all(res.prediction_rms <= 0.2 * res.sigma_tau)


def test_q_and_tau_alone(kr6):
    """From q (with 2e-5 rad encoder noise) and tau: the same criteria, and the
    filtered derivatives move the estimate by less than half a standard
    deviation from what exact q, qd, qdd give on the same samples (measured:
    0.01 to 0.04)."""
    model, _, bp, ex = kr6
    res = S.run(model, mode="q_tau", excitation=ex, rate_hz=500.0, seed=12)
    assert np.max(np.abs(res.z)) <= S.z_threshold(res.r)
    assert res.chi2 <= S.chi2_threshold(res.r)
    assert np.max(np.abs(res.path_z)) <= 0.5


def test_markdown_section(kr6):
    model, _, _, ex = kr6
    res = S.run(model, mode="full", excitation=ex, rate_hz=50.0, seed=1)
    text = S.markdown([res])
    assert text.startswith("## Identification of the KR 6")
    rows = [ln for ln in text.splitlines() if ln.startswith("| `")]
    assert len(rows) == res.r
    assert "| `mc_x2 + 0.68 m3` | kg m |" in text


def test_sign_deadband_matters(kr6):
    """Without the deadband (sign_margin = 0) the encoder noise flips sign(qd)
    near rest and biases the Coulomb estimates: the check above would fail
    there, so the deadband is what passes it."""
    model, ch, bp, ex = kr6
    meas = S.simulate(ch, ex, S.TRUE_DRIVE, rate_hz=500.0, sigma_q=S.SIGMA_Q, seed=12)
    zs = []
    for margin in (0.0, 4.0):
        der = E.derivatives(meas.t, meas.q, meas.tau, 4.0, sign_margin=margin)
        keep = np.isin(meas.t, der.t)
        est = E.wls(bp, der.q, der.qd, der.qdd, der.tau)
        ref = E.wls(bp, meas.q_true[keep], meas.qd[keep], meas.qdd[keep], meas.tau[keep])
        zs.append(np.max(np.abs(est.beta - ref.beta) / est.std))
    assert zs[0] > 1.0 > 0.5 > zs[1]


def test_consistency_is_enforced(kr6):
    """An estimate with a negative I_zz3 (no real body has one): the consistent
    set has positive definite pseudo-inertias, passes the model file's own
    validation (kr6gen.inertia: positive definite, triangle inequality), keeps
    I_a, F_v, F_c >= 0, and is at least as close to the estimate (chi^2 in the
    estimate's covariance) as the true parameters, which are consistent: the
    fit finds the nearest consistent point, not merely some consistent one."""
    model, ch, bp, ex = kr6
    meas = S.simulate(ch, ex, S.TRUE_DRIVE, rate_hz=100.0, seed=5)
    est = E.wls(bp, meas.q, meas.qd, meas.qdd, meas.tau)
    k = bp.names.index("I_zz3")
    beta = est.beta.copy()
    beta[k] = -1.0
    bad = E.Estimate(beta=beta, std=est.std, cov=est.cov, R=est.R, sigma=est.sigma,
                     residual_rms=est.residual_rms, cond=est.cond, cond_raw=est.cond_raw,
                     samples=est.samples)
    cons = E.consistent(bp, bad, model_pi(model, np.zeros((3, 4))))
    assert np.all(cons.min_eig > 0)
    assert cons.beta[k] > 0
    dv = bp.beta(model_pi(model, S.TRUE_DRIVE)) - beta
    assert cons.chi2 <= float(dv @ np.linalg.solve(est.cov, dv))
    drive = cons.pi[30:].reshape(3, 4)
    assert np.all(drive[:, :3] >= 0)
    from kr6gen.fields import Reader
    from kr6gen.inertia import central_from_pseudo, check_central, check_pseudo

    rd = Reader("<test>")
    for j in range(3):
        J = E.pseudo_from_link(cons.pi[10 * j:10 * j + 10])
        check_pseudo(rd, f"links[{j}]", J, point_mass_ok=False)
        m, _, Ic = central_from_pseudo(J)
        check_central(rd, f"links[{j}]", m, Ic, point_mass_ok=False)


def test_log_cholesky():
    """theta <-> J one to one; the analytic dJ/dtheta against central
    differences (step 1e-6: truncation ~1e-12, rounding ~1e-10 of |J|)."""
    rng = np.random.default_rng(0)
    for _ in range(5):
        th = rng.normal(size=10) * 0.5
        J = E.pseudo_from_theta(th)
        assert np.all(np.linalg.eigvalsh(J) > 0)
        assert np.allclose(E.theta_from_pseudo(J), th, rtol=0, atol=1e-12)
        for k, D in enumerate(E._dJ(th)):
            e = np.zeros(10)
            e[k] = 1e-6
            fd = (E.pseudo_from_theta(th + e) - E.pseudo_from_theta(th - e)) / 2e-6
            assert np.max(np.abs(fd - D)) <= 1e-8 * max(np.max(np.abs(J)), 1.0)
    p = np.array([3.0, 0.1, -0.2, 0.3, 0.5, 0.01, 0.4, -0.02, 0.03, 0.3])
    assert np.allclose(E.link_from_pseudo(E.pseudo_from_link(p)), p, rtol=0, atol=1e-15)


def test_excitation_limits_and_determinism(kr6):
    """The certified enclosures contain the series at 2e5 times per period and
    lie inside the limits; the slack over the sampled extremes is below 1e-3
    of the limits; at rest at t = 0; the same seed gives the same
    coefficients; the optimiser does not end worse than its start."""
    model, _, bp, _ = kr6
    lim = Limits.from_model(model)
    d = design(bp, lim, harmonics=3, starts=1, iterations=2, seed=4)
    ex = d.excitation
    assert ex.within(lim)
    t = np.linspace(0, ex.period, 200001)
    q, qd, qdd = ex.state(t)
    b = ex.certified_bounds()
    for key, v, cap in (("q", q, None), ("qd", qd, lim.speed), ("qdd", qdd, lim.accel)):
        lo, hi = b[key]
        assert np.all(v.min(axis=0) >= lo) and np.all(v.max(axis=0) <= hi)
        scale = (lim.upper - lim.lower) if cap is None else cap
        assert np.all(hi - v.max(axis=0) <= 1e-3 * scale)
        assert np.all(v.min(axis=0) - lo <= 1e-3 * scale)
    assert np.all(q.min(axis=0) >= lim.lower) and np.all(q.max(axis=0) <= lim.upper)
    q0, qd0, qdd0 = ex.state([0.0])
    assert np.max(np.abs(qd0)) < 1e-12 and np.max(np.abs(qdd0)) < 1e-12
    again = design(bp, lim, harmonics=3, starts=1, iterations=2, seed=4).excitation
    assert np.array_equal(again.a, ex.a) and np.array_equal(again.q0, ex.q0)
    assert d.cond <= d.cond_start


def test_derivatives_of_a_known_signal():
    """q = sin(w t), w = 2 pi 0.5 Hz, at 1 kHz without noise: the derived qd, qdd
    match the analytic ones to the central differences' truncation, (w h)^2 / 6
    = 1.6e-6 and (w h)^2 / 12 relative, plus the filter's attenuation at 0.5 Hz
    with a 5 Hz cutoff (|H|^2 = 1 / (1 + 0.1^8), 1e-8): within 1e-5 relative;
    non-uniform times are refused, naming t."""
    t = np.arange(5000) / 1000.0
    w = 2 * np.pi * 0.5
    q = np.sin(w * t)[:, None]
    der = E.derivatives(t, q, np.zeros_like(q), 5.0, sign_margin=0.0)
    assert np.max(np.abs(der.qd[:, 0] - w * np.cos(w * der.t))) <= 1e-5 * w
    assert np.max(np.abs(der.qdd[:, 0] + w * w * np.sin(w * der.t))) <= 1e-5 * w * w
    t2 = t.copy()
    t2[100] += 1e-4
    with pytest.raises(E.IdentificationError, match=r"\(t\)"):
        E.derivatives(t2, q, q, 5.0)


# ---------------------------------------------------------------------------
# model file and command line

def write_csv(path: Path, meas, columns=("q", "qd", "qdd", "tau")) -> None:
    n = meas.q.shape[1]
    arrs = {"q": meas.q, "qd": meas.qd, "qdd": meas.qdd, "tau": meas.tau}
    lines = ["# simulated KR 6", ",".join(["t"] + [f"{k}{j + 1}" for k in columns
                                                   for j in range(n)])]
    for i in range(meas.t.shape[0]):
        lines.append(",".join(repr(float(x)) for x in
                              [meas.t[i], *[arrs[k][i, j] for k in columns for j in range(n)]]))
    path.write_text("\n".join(lines) + "\n")


def test_identified_model_file(kr6, tmp_path):
    """kr6gen identify on simulated data writes a model file that kr6gen's own
    validator accepts and whose dynamics (tests/reference/rnea.py on the parsed
    file, with the drive trains its [joints.drive] tables hold, the numbers its
    comment lines list to 9 digits)
    predict the measured torques to the noise: RMS / sigma within
    1 +- 5 sqrt(2 / N) (module docstring; 0.32 for the 500 samples compared);
    identification rerun, also in a fresh process with
    another hash seed, writes the same bytes."""
    model, ch, bp, ex = kr6
    meas = S.simulate(ch, ex, S.TRUE_DRIVE, rate_hz=100.0, seed=21)
    data = tmp_path / "run1.csv"
    write_csv(data, meas)
    out1, out2, out3 = (tmp_path / f"id{k}.toml" for k in (1, 2, 3))
    assert main([str(data), "-o", str(out1)]) == 0
    assert main([str(data), "-o", str(out2), "--report", str(tmp_path / "r.md")]) == 0
    assert out1.read_bytes() == out2.read_bytes()
    env = dict(os.environ, PYTHONHASHSEED="12345")
    subprocess.run([sys.executable, "-m", "kr6gen.identify.cli", str(data), "-o", str(out3)],
                   check=True, env=env, cwd=REPO, capture_output=True)
    assert out3.read_bytes() == out1.read_bytes()
    text = out1.read_text()
    sha = hashlib.sha256(data.read_bytes()).hexdigest()
    assert f"run1.csv (sha256 {sha})" in text and "[payload]" not in text
    m2 = parse_model(text, out1)
    assert [ln.frame for ln in m2.links] == ["joint"] * 3 and m2.payload is None
    listed = []
    for line in text.splitlines():
        if line.startswith("#   q") and "I_a =" in line:
            listed.append([float(part.split("=")[1].split()[0]) for part in line.split(",")])
    # the drive parameters as the parsed file's [joints.drive] holds them (what its
    # regenerated kernels include), the same numbers the comment lines list
    drive = [[m2.reflected_inertia[j], j_.drive.viscous, j_.drive.coulomb,
              j_.drive.friction_offset] for j, j_ in enumerate(m2.joints)]
    # (printed to 9 significant digits: relative 5e-9 of each)
    assert np.allclose(drive, listed, rtol=5.1e-9, atol=0), (drive, listed)
    sub = slice(None, None, 4)  # 500 samples: the reference is a per-sample loop
    q, qd, qdd = meas.q[sub], meas.qd[sub], meas.qdd[sub]
    pred = model_torques(m2, q, qd, qdd) + S.drive_torque(drive, qd, qdd)
    rms = np.sqrt(np.mean((meas.tau[sub] - pred) ** 2, axis=0))
    assert np.all(np.abs(rms / meas.sigma_tau - 1) <= 5 * np.sqrt(2 / q.shape[0]))
    assert (tmp_path / "r.md").read_text().startswith("## Identification from run1.csv")


def test_no_drive_model_predicts_alone(kr6, tmp_path):
    """An arm without a drive train, identified with --no-drive from q and tau
    alone (200 Hz, encoder noise): the model file by itself predicts the
    torques to the noise (tests/reference/rnea.py on the parsed file)."""
    model, ch, bp, ex = kr6
    meas = S.simulate(ch, ex, np.zeros((3, 4)), rate_hz=200.0, sigma_q=S.SIGMA_Q, seed=22)
    data = tmp_path / "q_tau.csv"
    write_csv(data, meas, columns=("q", "tau"))
    out = tmp_path / "id.toml"
    assert main([str(data), "-o", str(out), "--no-drive"]) == 0
    text = out.read_text()
    assert "q and tau (qd, qdd by zero-phase Butterworth" in text and "I_a =" not in text
    m2 = parse_model(text, out)
    for link in m2.links:  # printed into the headers: one short ASCII line
        assert len(link.source) <= 200 and link.source.isascii()
    sub = slice(None, None, 8)  # 500 samples: the reference is a per-sample loop
    pred = model_torques(m2, meas.q_true[sub], meas.qd[sub], meas.qdd[sub])
    rms = np.sqrt(np.mean((meas.tau[sub] - pred) ** 2, axis=0))
    assert np.all(np.abs(rms / meas.sigma_tau - 1) <= 5 * np.sqrt(2 / pred.shape[0]))


BAD = [
    ("t,q1,q2,q3,tau1,tau2,tau3\n0,1,2,3,4,5,x\n", "line 2, column tau3: 'x' is not a number"),
    ("t,q1,q2,q3,tau1,tau2\n", "column tau3: missing"),
    ("t,q1,q2,q3,qd1,qd2,qd3,tau1,tau2,tau3\n", "column qdd1: missing"),
    ("q1,q2,q3,tau1,tau2,tau3\n1,2,3,4,5,6\n", "column t: missing"),
    ("t,q1,q2,q3,q4,tau1,tau2,tau3\n", "column 'q4': not a column of a 3-joint arm"),
    ("t,q1,q1,q2,q3,tau1,tau2,tau3\n", "column q1: named twice"),
    ("t,q1,q2,q3,tau1,tau2,tau3\n0,1,2,3,4,5\n", "line 2: 6 cells, the header (line 1)"),
    ("# only a comment\n", "no header line"),
    ("t,q1,q2,q3,tau1,tau2,tau3\n0,1,2,3,4,5,nan\n", "line 2, column tau3: 'nan' is not finite"),
    ("t,q1,q2,q3,qd1,qd2,qd3,qdd1,qdd2,qdd3,tau1,tau2,tau3\n" + "0,1,2,3,0,0,0,0,0,0,4,5,6\n" * 30,
     "the data do not excite every base parameter"),
]


@pytest.mark.parametrize("text, message", BAD)
def test_bad_data_files(tmp_path, capsys, text, message):
    data = tmp_path / "bad.csv"
    data.write_text(text)
    assert main([str(data), "-o", str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"kr6gen: error: {data}") and message in err, err
    assert not (tmp_path / "x.toml").exists()


def test_bad_arguments(tmp_path, capsys):
    assert main([]) == 2
    assert "DATA.csv: missing" in capsys.readouterr().err
    assert main([str(tmp_path / "none.csv"), "-o", str(tmp_path / "x.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err
    (tmp_path / "m.toml").write_text("[robot]\n")
    assert main(["--excite", str(tmp_path / "e.csv"), "--model", str(tmp_path / "m.toml")]) == 2
    assert "m.toml" in capsys.readouterr().err


def test_excite_command(tmp_path, kr6):
    """--excite writes t, q, qd, qdd at the rate asked, inside the limits, that
    identify then reads (after the torque columns are added)."""
    model = kr6[0]
    out = tmp_path / "ex.csv"
    assert main(["--excite", str(out), "--starts", "1", "--iterations", "1", "--rate", "20",
                 "--period", "5", "--harmonics", "3"]) == 0
    lines = [ln for ln in out.read_text().splitlines() if not ln.startswith("#")]
    assert lines[0] == "t,q1,q2,q3,qd1,qd2,qd3,qdd1,qdd2,qdd3"
    a = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    assert a.shape == (200, 10)
    lim = Limits.from_model(model)
    assert np.all(a[:, 1:4] >= lim.lower) and np.all(a[:, 1:4] <= lim.upper)
    assert np.all(np.abs(a[:, 4:7]) <= lim.speed) and np.all(np.abs(a[:, 7:10]) <= lim.accel)
