"""`kr6gen identify`: a model file from measured joint data, or an excitation
trajectory to measure it on.

    kr6gen identify DATA.csv [--model ROBOT.toml] -o IDENTIFIED.toml
                    [--no-drive] [--cutoff HZ] [--report PAGE.md]
    kr6gen identify --excite TRAJECTORY.csv [--model ROBOT.toml]
                    [--period S] [--harmonics L] [--rate HZ] [--periods K] [--seed N]
                    [--starts K] [--iterations K]
    kr6gen identify --demo [--out DIR] [--model ROBOT.toml] [--seed N]
                    [--period S] [--harmonics L] [--periods K] [--starts K]
                    [--iterations K] [--rate HZ] [--state-rate HZ] [--cutoff HZ]

The data file (CSV, UTF-8).  Lines starting with '#' are comments; the first
other line names the columns, comma-separated, in any order:

    t                 time [s]: required when qd and qdd are absent, else optional
    q1 .. qn          joint positions [rad] (revolute) or [m] (prismatic), the
                      model's joint angles (not the controller's axis angles)
    qd1 .. qdn        joint speeds [rad/s or m/s]      } both sets, or neither:
    qdd1 .. qddn      joint accelerations [rad/s^2...] } then from q by filtering
    tau1 .. taun      joint torques [N m] or forces [N], motor side reflected to
                      the joint (what the dynamics kernels compute)

then one sample per line, every cell a number.  Without qd and qdd, q is
low-pass filtered (zero-phase Butterworth, 4th order, --cutoff, default 4 Hz:
choose 5 to 10 times the excitation's highest harmonic; the default
excitation's is 0.5 Hz) and differentiated by central differences; t must then
be uniformly sampled (kr6gen.identify.estimate.derivatives).

Identification: the base parameters by weighted least squares (per-joint
noise estimated from the residuals), a physically consistent set of standard
parameters fitted to them with the model file's inertias as the prior
(kr6gen.identify.estimate), written as a model file (kr6gen.identify.writer).
With --no-drive the drive train (rotor inertia, friction, offset) is left out
of the regressor.  The same data always give the same bytes.

--excite writes an excitation trajectory for the model's joint, speed and
acceleration limits (kr6gen.identify.excitation): columns t, q1.., qd1..,
qdd1.., the Fourier coefficients in its comment lines.  Run the arm along it,
add the measured tau1..taun columns, and identify from the result.

--demo writes the identification page (kr6gen.identify.page): the model's
arm (the built-in KR 6) with a drive train simulated along an excitation
designed as --excite designs it (--period, --harmonics, --starts,
--iterations, --seed), with torque noise, identified from the full state at
--state-rate (200 Hz) and from q (encoder noise) and tau alone at --rate
(1000 Hz), over --periods periods; REPORT.md, report.json and PNG figures in
--out (default docs/report/identification).  --seed seeds the design and
the noise: the same command writes the same bytes.  Needs the [identify] and
[report] extras (SciPy, matplotlib); says so before any work.

Exit status: 0 on success, 2 for unusable input (the message names the file,
the line or column, and the reason).
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

import numpy as np


class InputError(Exception):
    """Unusable input: the message names file, place and reason."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="kr6gen identify",
        description="Identify an arm's inertial and drive parameters from measured joint "
                    "data and write them as a model file, write an excitation "
                    "trajectory (--excite), or write the identification page of the arm "
                    "simulated with measurement noise (--demo).")
    p.add_argument("data", nargs="?", help="CSV of samples: t, q1.., qd1.., qdd1.., tau1.. "
                                           "(qd, qdd optional)")
    p.add_argument("--model", help="the prior model file (default: the built-in KR 6)")
    p.add_argument("-o", "--out", help="the identified model file to write (with --demo: the "
                                        "page's folder, default docs/report/identification)")
    p.add_argument("--no-drive", action="store_true",
                   help="leave rotor inertia, friction and offset out of the regressor")
    p.add_argument("--cutoff", type=float, default=4.0,
                   help="low-pass cutoff in Hz for data without qd, qdd (default 4)")
    p.add_argument("--report", help="also write the identification's figures as Markdown")
    p.add_argument("--excite", metavar="TRAJECTORY.csv",
                   help="write an excitation trajectory instead of identifying")
    p.add_argument("--demo", action="store_true",
                   help="simulate the arm with measurement noise, identify it and write the "
                        "identification page (REPORT.md, report.json, figures) into --out")
    p.add_argument("--state-rate", type=float, default=200.0,
                   help="--demo: samples per s of the full-state data (200)")
    p.add_argument("--period", type=float, default=10.0, help="excitation period, s (10)")
    p.add_argument("--harmonics", type=int, default=5, help="excitation harmonics (5)")
    p.add_argument("--rate", type=float, default=1000.0,
                   help="excitation samples per s (1000); --demo: of the q-and-tau data")
    p.add_argument("--periods", type=int, default=2, help="excitation periods written (2)")
    p.add_argument("--seed", type=int, default=0,
                   help="excitation optimiser seed (0); --demo: and the noise's")
    p.add_argument("--starts", type=int, default=4,
                   help="excitation optimiser: random starting points (4)")
    p.add_argument("--iterations", type=int, default=60,
                   help="excitation optimiser: iterations per start (60)")
    return p


def read_csv(path: str, n: int) -> dict[str, np.ndarray]:
    """The data file's columns {name: array}; InputError names line and column."""
    try:
        raw = Path(path).read_bytes()
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"{path}: byte {e.start}: not UTF-8 text") from None
    header, rows = None, []
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        cells = [c.strip() for c in s.split(",")]
        if header is None:
            header = cells
            hline = lineno
            continue
        if len(cells) != len(header):
            raise InputError(f"{path}: line {lineno}: {len(cells)} cells, the header "
                             f"(line {hline}) names {len(header)} columns")
        vals = []
        for name, c in zip(header, cells):
            try:
                v = float(c)
            except ValueError:
                raise InputError(f"{path}: line {lineno}, column {name}: {c!r} is not a "
                                 f"number") from None
            if not np.isfinite(v):
                raise InputError(f"{path}: line {lineno}, column {name}: {c!r} is not "
                                 f"finite")
            vals.append(v)
        rows.append(vals)
    if header is None:
        raise InputError(f"{path}: no header line (column names such as t, q1, tau1)")
    allowed = {"t"} | {f"{k}{j + 1}" for k in ("q", "qd", "qdd", "tau") for j in range(n)}
    seen = set()
    for name in header:
        if name not in allowed:
            raise InputError(f"{path}: line {hline}, column {name!r}: not a column of a "
                             f"{n}-joint arm (t, q1..q{n}, qd1..qd{n}, qdd1..qdd{n}, "
                             f"tau1..tau{n})")
        if name in seen:
            raise InputError(f"{path}: line {hline}, column {name}: named twice")
        seen.add(name)
    for k in ("q", "tau"):
        for j in range(n):
            if f"{k}{j + 1}" not in seen:
                raise InputError(f"{path}: column {k}{j + 1}: missing (a {n}-joint arm needs "
                                 f"{k}1..{k}{n})")
    have = {k: [f"{k}{j + 1}" in seen for j in range(n)] for k in ("qd", "qdd")}
    if any(have["qd"]) or any(have["qdd"]):
        for k in ("qd", "qdd"):
            for j in range(n):
                if not have[k][j]:
                    raise InputError(f"{path}: column {k}{j + 1}: missing (give qd1..qd{n} "
                                     f"and qdd1..qdd{n}, or neither)")
    elif "t" not in seen:
        raise InputError(f"{path}: column t: missing (without qd and qdd the times are "
                         f"needed to differentiate q)")
    if not rows:
        raise InputError(f"{path}: no samples after the header")
    a = np.array(rows)
    return {name: a[:, i] for i, name in enumerate(header)}


def _identify(args) -> int:
    from ..fields import ModelError
    from ..model import load_model
    from .base import base_parameters
    from .chain import model_drive, model_pi, serial_from_model
    from .estimate import IdentificationError, consistent, derivatives, wls
    from .regressor import regressor
    from .writer import identified_text

    if not args.out:
        raise InputError("-o IDENTIFIED.toml: missing (where to write the identified model)")
    try:
        model = load_model(args.model)
    except ModelError as e:
        raise InputError(str(e)) from None
    n = model.n
    cols = read_csv(args.data, n)
    q = np.column_stack([cols[f"q{j + 1}"] for j in range(n)])
    tau = np.column_stack([cols[f"tau{j + 1}"] for j in range(n)])
    method = "full" if "qd1" in cols else "q_tau"
    try:
        if method == "full":
            qd = np.column_stack([cols[f"qd{j + 1}"] for j in range(n)])
            qdd = np.column_stack([cols[f"qdd{j + 1}"] for j in range(n)])
        else:
            der = derivatives(cols["t"], q, tau, args.cutoff)
            q, qd, qdd, tau = der.q, der.qd, der.qdd, der.tau
        bp = base_parameters(regressor(serial_from_model(model), drive=not args.no_drive))
        est = wls(bp, q, qd, qdd, tau)
        prior = model_pi(model, None if args.no_drive else model_drive(model))
        cons = consistent(bp, est, prior)
    except IdentificationError as e:
        raise InputError(f"{args.data}: {e}") from None
    sha = hashlib.sha256(Path(args.data).read_bytes()).hexdigest()
    model_name = Path(args.model).name if args.model else "kr6.toml (built in)"
    text = identified_text(model.source_text, bp, est, cons, data_name=Path(args.data).name,
                           data_sha256=sha, model_name=model_name, method=method)
    Path(args.out).write_text(text, encoding="utf-8")
    print(f"kr6gen identify: {model.name}, {est.samples} samples ({method}), {bp.r} base "
          f"parameters, cond {est.cond:.4g} (weighted)")
    print("  per-joint noise: " + ", ".join(f"{s:.4g}" for s in est.sigma)
          + "; residual RMS: " + ", ".join(f"{s:.4g}" for s in est.residual_rms))
    width = max(len(nm) for nm in bp.names)
    for k in range(bp.r):
        rel = abs(est.std[k] / est.beta[k]) * 100 if est.beta[k] else float("inf")
        print(f"  {bp.names[k]:<{width}}  {est.beta[k]: .6g} +- {est.std[k]:.3g} "
              f"({rel:.3g} %)  consistent {cons.beta[k]: .6g}  [{bp.units[k]}]")
    print(f"  wrote {args.out}")
    if args.report:
        Path(args.report).write_text(report_markdown(bp, est, cons, Path(args.data).name, sha),
                                     encoding="utf-8")
        print(f"  wrote {args.report}")
    return 0


def report_markdown(bp, est, cons, data_name: str, sha: str) -> str:
    lines = [f"## Identification from {data_name}", "",
             f"sha256 {sha}; {est.samples} samples; {bp.r} base parameters; condition "
             f"number {est.cond:.4g} (weighted), {est.cond_raw:.4g} (unweighted).", "",
             "| base parameter | unit | estimate | std | consistent | z (consistent) |",
             "| --- | --- | --- | --- | --- | --- |"]
    for k in range(bp.r):
        lines.append(f"| `{bp.names[k]}` | {bp.units[k]} | {est.beta[k]:.6g} | "
                     f"{est.std[k]:.3g} | {cons.beta[k]:.6g} | {cons.z[k]:+.2f} |")
    lines += ["", "| joint | noise sigma | residual RMS |", "| --- | --- | --- |"]
    for j, (s, r) in enumerate(zip(est.sigma, est.residual_rms)):
        lines.append(f"| {j + 1} | {s:.4g} | {r:.4g} |")
    return "\n".join(lines) + "\n"


def _excite(args) -> int:
    from ..fields import ModelError
    from ..model import load_model
    from .base import base_parameters
    from .chain import serial_from_model
    from .excitation import Limits, design
    from .regressor import regressor

    try:
        model = load_model(args.model)
    except ModelError as e:
        raise InputError(str(e)) from None
    for name, v, ok in (("--period", args.period, args.period > 0),
                        ("--harmonics", args.harmonics, args.harmonics >= 2),
                        ("--rate", args.rate, args.rate > 0),
                        ("--periods", args.periods, args.periods >= 1),
                        ("--starts", args.starts, args.starts >= 1),
                        ("--iterations", args.iterations, args.iterations >= 0)):
        if not ok:
            raise InputError(f"{name} {v}: out of range (period, rate > 0; harmonics >= 2; "
                             f"periods, starts >= 1; iterations >= 0)")
    n = model.n
    bp = base_parameters(regressor(serial_from_model(model), drive=True))
    d = design(bp, Limits.from_model(model), period=args.period, harmonics=args.harmonics,
               seed=args.seed, starts=args.starts, iterations=args.iterations)
    ex = d.excitation
    N = int(round(args.periods * ex.period * args.rate))
    t = np.arange(N) / args.rate
    q, qd, qdd = ex.state(t)
    b = ex.certified_bounds()
    out = [f"# excitation trajectory for {model.name} by kr6gen identify --excite "
           f"(seed {args.seed}): a finite Fourier series per joint,",
           f"# period {ex.period!r} s, {ex.harmonics} harmonics, cond(Y_b) = {d.cond:.6g} "
           f"along it; q_j(t) = q0_j + sum_l a_jl/(w l) sin(w l t) - b_jl/(w l) cos(w l t),",
           "# w = 2 pi / period; at rest at t = 0. Certified over all t (not only the samples):"]
    for j in range(n):
        out.append(f"#   q{j + 1}: q0 = {ex.q0[j]!r}, a = {[float(x) for x in ex.a[j]]}, "
                   f"b = {[float(x) for x in ex.b[j]]}")
        out.append(f"#       q in [{b['q'][0][j]:.6g}, {b['q'][1][j]:.6g}] rad, |qd| <= "
                   f"{max(-b['qd'][0][j], b['qd'][1][j]):.6g} rad/s, |qdd| <= "
                   f"{max(-b['qdd'][0][j], b['qdd'][1][j]):.6g} rad/s^2")
    out.append(",".join(["t"] + [f"{k}{j + 1}" for k in ("q", "qd", "qdd") for j in range(n)]))
    for k in range(N):
        out.append(",".join(repr(float(x)) for x in
                            [t[k], *q[k], *qd[k], *qdd[k]]))
    Path(args.excite).write_text("\n".join(out) + "\n", encoding="utf-8")
    print(f"kr6gen identify: excitation for {model.name}, cond(Y_b) {d.cond:.4g} "
          f"(best random start {d.cond_start:.4g}); wrote {args.excite} ({N} samples)")
    return 0

# what --demo imports beyond kr6gen's own dependencies: (module, what it does
# here, the extra that brings it); checked before any work, as kr6gen report does
DEMO_NEEDS = (("scipy", "identifies the arm", "identify"),
              ("matplotlib", "draws the figures", "report"))


def check_demo_dependencies(needs=DEMO_NEEDS, what: str = "kr6gen identify --demo") -> None:
    import importlib

    from ..fields import InputError as FieldError

    for module, why, extra in needs:
        try:
            importlib.import_module(module)
        except ImportError as e:
            raise InputError(str(FieldError("(environment)", module, (
                f"not installed ({e}); {what} needs it ({why}): pip install "
                f"'kr6gen[{extra}]' (in a checkout of the repository: pip install -e "
                f"'.[{extra}]')")))) from None


def _demo_command(args, out: Path) -> str:
    """The command line that writes this page, as the page quotes it."""
    from ..paths import shown

    parts = ["kr6gen identify --demo", f"--out {shown(out)}"]
    if args.model:
        parts.append(f"--model {args.model}")
    for k, d in (("seed", 0), ("period", 10.0), ("harmonics", 5), ("periods", 2),
                 ("starts", 4), ("iterations", 60), ("rate", 1000.0), ("state_rate", 200.0),
                 ("cutoff", 4.0)):
        v = getattr(args, k)
        if v != d:
            parts.append(f"--{k.replace('_', '-')} {v:g}")
    return " ".join(parts)


def _demo(args) -> int:
    import math
    import time

    from ..fields import InputError as FieldError
    from ..fields import ModelError, one_line
    from ..model import load_model
    from ..paths import default_dir
    from ..report import check_out_dir

    t0 = time.perf_counter()
    for name, v, ok in (("--period", args.period, args.period > 0),
                        ("--harmonics", args.harmonics, args.harmonics >= 2),
                        ("--rate", args.rate, args.rate > 0),
                        ("--state-rate", args.state_rate, args.state_rate > 0),
                        ("--periods", args.periods, args.periods >= 1),
                        ("--starts", args.starts, args.starts >= 1),
                        ("--iterations", args.iterations, args.iterations >= 0),
                        ("--cutoff", args.cutoff, 0 < args.cutoff < args.rate / 2)):
        if not (ok and math.isfinite(v)):
            raise InputError(f"{name} {v}: out of range (period, rates > 0; harmonics >= 2; "
                             f"periods, starts >= 1; iterations >= 0; 0 < cutoff < rate / 2)")
    try:
        model = load_model(args.model)
    except ModelError as e:
        raise InputError(one_line(e)) from None
    if model.n != 3:
        raise InputError(f"{args.model}: --demo simulates an arm of 3 joints (the KR 6's "
                         f"drive train and noise levels, kr6gen.identify.simulate); this "
                         f"model has {model.n}")
    out = Path(args.out) if args.out else default_dir("docs/report/identification")
    try:
        check_out_dir(out)
    except FieldError as e:
        raise InputError(one_line(e)) from None
    check_demo_dependencies()
    from .page import compute, write_page

    model_file = args.model or "kr6gen/robots/kr6.toml (built-in)"
    print(f"kr6gen identify --demo: {model.name} from {model_file}", flush=True)
    page = compute(model, seed=args.seed, periods=args.periods, rate_full=args.state_rate,
                   rate_q=args.rate, cutoff_hz=args.cutoff,
                   design_kw={"period": args.period, "harmonics": args.harmonics,
                              "starts": args.starts, "iterations": args.iterations})
    S = write_page(out, page, _demo_command(args, out), model_file,
                   note=lambda s: print(f"  {s}", flush=True))
    for mode in ("full", "q_tau"):
        M = S["modes"][mode]
        print(f"  {mode}: {M['samples']} samples, max |z| {M['max_abs_z']:.3g} (bound "
              f"{M['z_bound']:.3g}), chi^2 {M['chi2']:.3g} (bound {M['chi2_bound']:.3g}), "
              f"cond {M['cond_weighted']:.4g}")
    print(f"kr6gen identify: {out / 'REPORT.md'} ({time.perf_counter() - t0:.1f} s)")
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.demo:
            for given, what in ((args.data, "DATA.csv"), (args.excite, "--excite"),
                                (args.no_drive, "--no-drive"), (args.report, "--report")):
                if given:
                    raise InputError(f"--demo: {what} does not go with it (the demo simulates "
                                     f"its data, identifies the drive train and writes its "
                                     f"own page)")
            return _demo(args)
        if args.excite:
            if args.data:
                raise InputError("give either DATA.csv (identify) or --excite (write a "
                                 "trajectory), not both")
            check_demo_dependencies(DEMO_NEEDS[:1], "kr6gen identify --excite")
            return _excite(args)
        if not args.data:
            raise InputError("DATA.csv: missing (or --excite TRAJECTORY.csv)")
        check_demo_dependencies(DEMO_NEEDS[:1], "kr6gen identify")
        return _identify(args)
    except InputError as e:
        print(f"kr6gen: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
