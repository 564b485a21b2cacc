"""The command line through kr6gen.cli.main(): `kr6gen check` passes on the
committed generated/ and fails on a copy whose C no longer matches the
expressions or lacks a variant; `kr6gen bounds` prints the bounds the headers
state; every subcommand that `kr6gen --help` lists is wired to its handler.

Expected kernel names come from the headers' prototypes (and the kernel set),
expected bounds from the headers' "accuracy:" lines (f64, f32) and per-output
"|err| <=" lines (fixed): nothing numeric is written down here. `kr6gen check`
on generated/ and `kr6gen bounds` run once per module (about 5 s each).
"""

from __future__ import annotations

import contextlib
import importlib
import io
import math
import re
import shutil
import subprocess
import sys
from decimal import ROUND_CEILING, Context, Decimal

import pytest

from conftest import GENERATED, need_tool
from kr6gen import cli
from kr6gen.codegen.variants import VARIANTS
from kr6gen.verify.build import prototypes

# what `kr6gen check` checks: the float variants and the fixed-point one
CHECKED = (*VARIANTS, "fixed")
# the fixed header's public elementary functions, which are not kernels
FIXED_HELPERS = {"sincos", "atan2", "sqrt"}
CHECK_ROW = re.compile(r"^(\S+)\s+(\w+)\s+(\d+)\s+(\S+)\s+(yes|NO)\s+(\S+)\s+(.*)$")
CHECK_MISSING = re.compile(r"^(\S+)\s+\(not generated: (.*) missing\)$")
PASS_SUMMARY = "kr6gen check: every file matches and all kernels agree with the interpreter"
FILES_OK = re.compile(r"^files   all (\d+) files match a fresh generation byte for byte$", re.M)
FILE_LINE = re.compile(r"^files   (\S+): (.*)$", re.M)


def run_main(argv) -> tuple[int, str, str]:
    """kr6gen.cli.main(argv) in this process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(argv)
        except SystemExit as e:  # argparse: --help, usage errors
            rc = e.code
    return rc, out.getvalue(), err.getvalue()


def header_kernels(variant: str, prefix: str) -> list[str]:
    """The kernels a variant's header declares, without the prefix (the fixed
    variant's: prefix + "x_", less its elementary functions)."""
    text = (GENERATED / variant / f"{prefix}.h").read_text()
    px = prefix + ("x" if variant == "fixed" else "")
    names = re.findall(rf"^(?:void|int) {px}_(\w+)\(", prototypes(text), flags=re.M)
    assert names, f"no {px}_ prototypes in generated/{variant}/{prefix}.h"
    return [n for n in names if variant != "fixed" or n not in FIXED_HELPERS]


def parse_check(text: str) -> tuple[dict, dict]:
    """({variant: {kernel: [row groups]}}, {variant: missing path}) of `kr6gen check`."""
    rows: dict[str, dict[str, list]] = {}
    missing = {}
    for line in text.splitlines():
        if m := CHECK_MISSING.match(line):
            missing[m[1]] = m[2]
        elif (m := CHECK_ROW.match(line)) and m[1] in CHECKED:
            rows.setdefault(m[1], {}).setdefault(m[2], []).append(m)
    return rows, missing


def c_function(text: str, prefix: str, name: str) -> tuple[int, int]:
    """(start, end) offsets of the definition of prefix_name in a generated .c."""
    m = re.search(rf"^(?:void|int) {prefix}_{name}\([^)]*\)\n\{{\n.*?^\}}\n", text,
                  flags=re.M | re.S)
    assert m, f"{prefix}_{name} not defined"
    return m.start(), m.end()


# -- kr6gen check --------------------------------------------------------------


@pytest.fixture(scope="module")
def check_run():
    need_tool("cc", "gcc")
    return run_main(["check", "--out", str(GENERATED)])


def test_check_passes_every_kernel_of_every_variant(check_run, ks):
    rc, out, err = check_run
    assert rc == 0, out + err
    assert PASS_SUMMARY in out.splitlines(), out
    # every file generated/ holds was compared byte for byte with a fresh generation
    m = FILES_OK.search(out)
    assert m and int(m[1]) == sum(1 for p in GENERATED.rglob("*") if p.is_file()), out
    rows, missing = parse_check(out)
    assert not missing, missing
    assert set(rows) == set(CHECKED), out
    prefix = ks.model.prefix
    for name in CHECKED:
        declared = header_kernels(name, prefix)
        # the header and the kernel set agree, so neither list can hide a kernel
        assert sorted(declared) == sorted(k.name for k in ks.kernels), name
        assert sorted(rows[name]) == sorted(declared), (name, out)
        for kernel, found in rows[name].items():
            assert len(found) == 1, (name, kernel, out)
            m = found[0]
            assert m[5] == "yes", m[0]
            assert int(m[3]) > 0, m[0]
            assert math.isfinite(float(m[4])), m[0]
    # the KR 6's domain holds its singular postures: the fixed damped branch is exercised
    jv = next(line for line in out.splitlines() if line.startswith("fixed") and "joint_velocity" in line)
    damped = re.search(r"on (\d+) damped samples", jv)
    assert damped and int(damped[1]) > 0, jv


def test_check_names_the_kernel_whose_constant_was_changed(tmp_path, ks):
    need_tool("cc", "gcc")
    prefix = ks.model.prefix
    copy = tmp_path / "generated"
    shutil.copytree(GENERATED, copy)
    c_file = copy / "f64" / f"{prefix}.c"
    text = c_file.read_text()
    # the first expression kernel with a nonzero constant in an output assignment
    literal = re.compile(r"(?<![\w.])\d+\.\d+(?:e[-+]?\d+)?(?![\w.])")
    for k in ks.kernels:
        if k.block is None:
            continue
        out = next(a for a in k.args if a.out).name
        start, end = c_function(text, prefix, k.name)
        hit = None
        for line in re.finditer(rf"^\s+{out}\[\d+\] = [^\n]*;$", text[start:end], flags=re.M):
            hit = next((x for x in literal.finditer(line[0]) if float(x[0]) != 0.0), None)
            if hit:
                at = start + line.start() + hit.start()
                break
        if hit:
            break
    else:
        pytest.fail("no expression kernel of f64 has a constant in an output line")
    victim, old = k.name, hit[0]
    new = repr(float(old) * 1.001)
    assert new != old and text[at:at + len(old)] == old
    c_file.write_text(text[:at] + new + text[at + len(old):])

    rc, out, err = run_main(["check", "--out", str(copy)])
    assert rc != 0, out + err
    rows, missing = parse_check(out)
    assert not missing, missing
    assert set(rows) == set(CHECKED), out
    failed = [(v, kern) for v, kerns in rows.items() for kern, found in kerns.items()
              if any(m[5] == "NO" for m in found)]
    assert failed == [("f64", victim)], out
    # and the file comparison names the file and the line
    line = text[:at].count("\n") + 1
    assert FILE_LINE.findall(out) == [(f"f64/{prefix}.c", FILE_LINE.findall(out)[0][1])], out
    assert f"differs from a fresh generation at line {line}:" in out, out
    assert new in out, out
    assert "kr6gen check: 2 failure(s)" in out.splitlines(), out
    # the file in the repository is untouched
    assert old in (GENERATED / "f64" / f"{prefix}.c").read_text()


@pytest.mark.parametrize("gone", list(CHECKED))
def test_check_fails_when_a_variant_folder_is_missing(tmp_path, ks, gone):
    need_tool("cc", "gcc")
    copy = tmp_path / "generated"
    shutil.copytree(GENERATED, copy)
    shutil.rmtree(copy / gone)
    rc, out, err = run_main(["check", "--out", str(copy)])
    assert rc != 0, out + err
    rows, missing = parse_check(out)
    assert set(missing) == {gone}, out
    assert missing[gone] == str(copy / gone)
    others = set(CHECKED) - {gone}
    assert set(rows) == others, out
    for name in others:
        assert sorted(rows[name]) == sorted(header_kernels(name, ks.model.prefix)), out
        assert all(m[5] == "yes" for found in rows[name].values() for m in found), out
    # the file comparison says the same, one line per file of that folder
    gone_files = sorted(p.relative_to(GENERATED).as_posix() for p in (GENERATED / gone).iterdir())
    assert FILE_LINE.findall(out) == [(rel, "missing (a fresh generation writes it)")
                                      for rel in gone_files], out
    assert f"kr6gen check: {1 + len(gone_files)} failure(s)" in out.splitlines(), out


def test_check_reports_another_models_output_and_a_variant_that_does_not_compile(tmp_path, ks):
    """In one run: an f64 header whose model digest is not the model's is reported as
    generated from another model (neither compiled nor compared), an f32 source that
    does not compile as the check stopped (with the compiler's error), a fixed/ without
    the model's <prefix>.h as such; each one failure, no traceback."""
    need_tool("cc", "gcc")
    copy = tmp_path / "generated"
    shutil.copytree(GENERATED, copy)
    h = copy / "f64" / f"{ks.model.prefix}.h"
    text = h.read_text()
    stamp = f"sha256 {ks.model.digest}..."
    assert stamp in text
    h.write_text(text.replace(stamp, "sha256 " + "0" * 16 + "..."))
    c_file = copy / "f32" / f"{ks.model.prefix}.c"
    c_file.write_text(c_file.read_text() + "\nthis is not C;\n")
    # and a fixed/ of another prefix: no <prefix>.h to compile
    (copy / "fixed" / f"{ks.model.prefix}.h").rename(copy / "fixed" / "other.h")
    rc, out, err = run_main(["check", "--out", str(copy)])
    assert rc != 0, out + err
    f64 = [ln for ln in out.splitlines() if ln.startswith("f64 ")]
    assert len(f64) == 1 and "generated from another model" in f64[0], out
    f32 = [ln for ln in out.splitlines() if ln.startswith("f32 ")]
    assert len(f32) == 1 and "check stopped" in f32[0] and "error" in f32[0], out  # the compiler's
    fixed = [ln for ln in out.splitlines() if ln.startswith("fixed ")]
    assert len(fixed) == 1 and f"no {ks.model.prefix}.h" in fixed[0], out
    rows, _ = parse_check(out)
    assert not rows, out
    prefix = ks.model.prefix
    files = dict(FILE_LINE.findall(out))
    assert sorted(files) == sorted([f"f64/{prefix}.h", f"f32/{prefix}.c", f"fixed/{prefix}.h",
                                    "fixed/other.h"]), out
    assert files[f"fixed/{prefix}.h"].startswith("missing"), out
    assert files["fixed/other.h"].startswith("not a file kr6gen generates"), out
    assert files[f"f64/{prefix}.h"].startswith("differs from a fresh generation at line 2:"), out
    assert "kr6gen check: 7 failure(s)" in out.splitlines(), out


# (file, what is changed, into what): the tamperings of issue 16's bug 11, which
# only `generate --check` noticed; each changes what firmware compiles against
TAMPER = [
    ("fixed/kr6.h", re.compile(r"^#define KR6X_MASS_MATRIX_D_FRAC \((\d+)\)", re.M), "a Q format"),
    ("f32/kr6.h", re.compile(r"^#define KR6_E_INPUT \((-\d+)\)", re.M), "a status code"),
    ("f64/kr6.h", re.compile(r"^#define KR6_IK_NEWTON_TOL \(([-+.\deE]+)\)", re.M),
     "the Newton tolerance"),
]


def test_check_fails_on_every_tampering_naming_file_and_line(tmp_path, ks):
    """A Q-format macro, a status macro and the Newton tolerance macro changed, and the
    golden vectors deleted, in one copy of generated/: `kr6gen check` names each file
    and the first line that differs (the numerical checks alone passed them)."""
    need_tool("cc", "gcc")
    assert ks.model.prefix == "kr6"
    copy = tmp_path / "generated"
    shutil.copytree(GENERATED, copy)
    expect = {}
    for rel, pattern, _ in TAMPER:
        f = copy / rel
        text = f.read_text()
        m = pattern.search(text)
        assert m, (rel, pattern.pattern)
        old = m[1]
        new = str(int(old) + 1) if re.fullmatch(r"-?\d+", old) else repr(float(old) * 10)
        f.write_text(text[:m.start(1)] + new + text[m.end(1):])
        expect[rel] = text[:m.start()].count("\n") + 1
    (copy / "golden" / "kr6_golden.h").unlink()
    rc, out, err = run_main(["check", "--out", str(copy)])
    assert rc == 1, out + err
    files = dict(FILE_LINE.findall(out))
    assert sorted(files) == sorted([*expect, "golden/kr6_golden.h"]), out
    for rel, line in expect.items():
        assert files[rel].startswith(f"differs from a fresh generation at line {line}:"), out
    assert files["golden/kr6_golden.h"] == "missing (a fresh generation writes it)", out


def test_check_names_a_changed_golden_file_and_its_line(tmp_path):
    """The golden vectors are compared too: one changed digit is found at its line
    (compare_files, the comparison `kr6gen check` prints, on a copy)."""
    from kr6gen.generate import fresh_files
    from kr6gen.model import load_model
    from kr6gen.checking import compare_files

    _, files = fresh_files(load_model())
    copy = tmp_path / "generated"
    shutil.copytree(GENERATED, copy)
    assert compare_files(copy, files) == []
    g = copy / "golden" / "kr6_golden.h"
    lines = g.read_text().splitlines(keepends=True)
    i = next(n for n, ln in enumerate(lines) if re.search(r"\d\.\d{10}", ln))
    lines[i] = re.sub(r"(\d\.\d{9})(\d)", lambda m: m[1] + str((int(m[2]) + 1) % 10),
                      lines[i], count=1)
    g.write_text("".join(lines))
    bad = compare_files(copy, files)
    assert len(bad) == 1 and bad[0].startswith(
        f"golden/kr6_golden.h: differs from a fresh generation at line {i + 1}:"), bad


def test_check_fails_on_an_empty_folder_without_compiling(tmp_path):
    rc, out, err = run_main(["check", "--out", str(tmp_path / "nowhere")])
    assert rc != 0, out + err
    rows, missing = parse_check(out)
    assert not rows and set(missing) == set(CHECKED), out
    n_files = sum(1 for p in GENERATED.rglob("*") if p.is_file())
    assert len(FILE_LINE.findall(out)) == n_files, out
    assert f"kr6gen check: {len(CHECKED) + n_files} failure(s)" in out.splitlines(), out


# -- kr6gen bounds -------------------------------------------------------------


def ceil_2_digits(x: Decimal) -> Decimal:
    """x rounded up to 2 significant digits, how a header states a bound."""
    return Context(prec=2, rounding=ROUND_CEILING).plus(x)


def float_accuracy(variant: str, prefix: str) -> dict:
    """{kernel: (output, bound text, unit)} of the "accuracy:" lines of a header."""
    text = (GENERATED / variant / f"{prefix}.h").read_text()
    found = {}
    for block in re.finditer(rf"/\* {prefix}_(\w+): (.*?)\*/", text, flags=re.S):
        acc = re.findall(r"accuracy: \|(\w+)\[i\] - exact\| <= (\S+) ([^\n]*?) for every q",
                         block[2])
        assert len(acc) <= 1, block[1]
        if acc:
            found[block[1]] = acc[0]
    assert found, f"no accuracy: lines in generated/{variant}"
    return found


def fixed_bounds(header: str, prefix: str) -> tuple[dict, dict]:
    """({(kernel, output[i]): (Q format, bound text)}, {kernel: {other bounds}}) of the
    fixed header: per-output "|err| <=" lines, and every other "<= [tol +] x.xxxe-yy"."""
    text = (GENERATED / "fixed" / header).read_text()
    per_output, other = {}, {}
    for block in re.finditer(rf"/\* {prefix}(\w+): (.*?)\*/", text, flags=re.S):
        for out, fmt, b in re.findall(r"^\s*\*\s+(\w+\[\d+\]) (Q\d+\.\d+): \|err\| <= (\S+)",
                                      block[2], flags=re.M):
            assert (block[1], out) not in per_output, (block[1], out)
            per_output[block[1], out] = (fmt, b)
        other[block[1]] = {float(x) for x in re.findall(
            r"<= (?:tol \+ )?(\d\.\d+e[-+]\d+)(?!\S)", block[2])}
    assert per_output, "no |err| <= lines in generated/fixed"
    return per_output, other


@pytest.fixture(scope="module")
def bounds_run():
    return run_main(["bounds"])


def test_bounds_shows_its_progress_on_stderr(bounds_run, ks):
    """`kr6gen bounds` used to be 30 s of silence: each derivation step and each
    kernel's bounds are announced on stderr (stdout holds only the table)."""
    rc, out, err = bounds_run
    assert rc == 0, err
    steps = re.findall(r"^  \[(\d+)/(\d+)\] bounds of (\w+), ", err, flags=re.M)
    bounded = [k.name for k in ks.kernels if k.block is not None or k.name == "forward_dynamics"]
    assert [s[2] for s in steps] == bounded, err
    assert all(int(s[1]) == len(bounded) for s in steps), err
    assert re.search(r"^  kinematics: .*\(\d+\.\d+ s\)$", err, flags=re.M), err
    assert "fixed point: ranges, formats and bounds" in err
    assert "bounds of" not in out


@pytest.fixture(scope="module")
def bounds_rows(bounds_run):
    rc, out, err = bounds_run
    assert rc == 0, out + err
    lines = out.splitlines()
    assert lines and lines[0].startswith("kernel"), out
    names = "|".join(re.escape(v) for v in (*VARIANTS, "fixed"))
    row = re.compile(rf"^(\w+)\s+(.+?)\s+({names})\s+(\S+)\s+(\S+)(?:\s+(.*))?$")
    rows = []
    for line in lines[1:]:
        m = row.match(line)
        assert m, f"unparsed bounds line: {line!r}"
        rows.append(m.groups())
    keys = [(r[2], r[0], r[1]) for r in rows]
    assert len(set(keys)) == len(keys), "a bound is printed twice"
    return rows


def test_bounds_agree_with_the_float_headers(bounds_rows, ks):
    prefix = ks.model.prefix
    printed = {}
    for kernel, out, variant, fmt, b, unit in bounds_rows:
        if variant in VARIANTS:
            printed[variant, kernel] = (out, fmt, b, unit)
    for name, v in VARIANTS.items():
        stated = float_accuracy(name, prefix)
        ours = {kern for (var, kern) in printed if var == name}
        # every kernel with an accuracy line is printed, and nothing else
        assert ours == set(stated), (name, sorted(ours), sorted(stated))
        # the expression kernels, and the forward dynamics (block and solve)
        assert ours == {k.name for k in ks.kernels
                        if k.block is not None or k.name == "forward_dynamics"}, name
        for kernel, (out, b_header, unit_header) in stated.items():
            p_out, fmt, p, unit = printed[name, kernel]
            assert (p_out, unit) == (out, unit_header), (name, kernel)
            assert fmt == v.ctype, (name, kernel)
            # p is the bound to 4 digits (%.3e), the header's the bound rounded up
            # to 2: the header's must be the 2-digit ceiling of some value that
            # prints as p
            P, H = Decimal(p), Decimal(b_header)
            if P == 0:
                assert H == 0, (name, kernel, p, b_header)
                continue
            half = Decimal(5).scaleb(P.adjusted() - 4)
            lo, hi = ceil_2_digits(P - half), ceil_2_digits(P + half)
            assert lo <= H <= hi, (name, kernel, p, b_header)


def test_bounds_agree_with_the_fixed_header(bounds_rows, ks, fs):
    per_output, other = fixed_bounds(f"{ks.model.prefix}.h", fs.prefix)
    seen = set()
    fixed = [r for r in bounds_rows if r[2] == "fixed"]
    assert fixed, "kr6gen bounds prints no fixed-point row"
    for kernel, out, _, fmt, b, unit in fixed:
        assert unit is None, (kernel, out, unit)
        if re.fullmatch(r"\w+\[\d+\]", out):
            assert (kernel, out) in per_output, (kernel, out)
            h_fmt, h_b = per_output[kernel, out]
            assert fmt == h_fmt, (kernel, out, fmt, h_fmt)
            assert float(b) == float(h_b), (kernel, out, b, h_b)  # both %.3e
            seen.add((kernel, out))
        else:  # a kernel-wide bound (sincos, the Newton guarantee)
            assert float(b) in other.get(kernel, set()), (kernel, out, b, other.get(kernel))
    assert seen == set(per_output), sorted(set(per_output) - seen)


# -- dispatch ------------------------------------------------------------------


def subcommands() -> list[str]:
    rc, out, err = run_main(["--help"])
    assert rc == 0, out + err
    m = re.search(r"^usage: kr6gen .*?\{([\w,-]+)\}", out, flags=re.M | re.S)
    assert m, out
    return m[1].split(",")


def test_help_lists_subcommands_and_each_has_its_own_help():
    cmds = subcommands()
    assert {"check", "bounds"} <= set(cmds), cmds
    # the installed entry point (python -m kr6gen) prints the same list
    r = subprocess.run([sys.executable, "-m", "kr6gen", "--help"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "{" + ",".join(cmds) + "}" in r.stdout, r.stdout
    for cmd in cmds:
        rc, out, err = run_main([cmd, "--help"])
        assert rc == 0, (cmd, out + err)
        assert out.startswith(f"usage: kr6gen {cmd} "), (cmd, out)


def test_main_dispatches_each_subcommand_to_its_handler(monkeypatch):
    """Every subcommand reaches its own handler (cli.cmd_<name>, or kr6gen.<name>.run)
    and main() returns what it returns; nothing else runs."""
    cmds = subcommands()
    calls = []

    def recorder(cmd, code):
        def handler(args):
            calls.append((cmd, args.cmd))
            return code
        return handler

    def delegated_recorder(cmd, code):
        def main(argv):
            calls.append((cmd, cmd))
            assert argv == [], (cmd, argv)  # the subcommand's own arguments, its name off
            return code
        return main

    expected = {}
    for code, cmd in enumerate(cmds, start=10):
        if cmd in cli.DELEGATED:  # a subcommand with its own parser: its main(argv)
            owner, attr = importlib.import_module(cli.DELEGATED[cmd]), "main"
            fn = delegated_recorder(cmd, code)
            monkeypatch.setattr(owner, attr, fn)
            expected[cmd] = (fn, code)
            continue
        if hasattr(cli, f"cmd_{cmd}"):
            owner, attr = cli, f"cmd_{cmd}"
        else:
            owner, attr = importlib.import_module(f"kr6gen.{cmd}"), "run"
        assert callable(getattr(owner, attr)), cmd
        fn = recorder(cmd, code)
        monkeypatch.setattr(owner, attr, fn)
        expected[cmd] = (fn, code)

    # stop before dispatch if the parsed handler is not the expected one, so a
    # miswired subcommand cannot run the real thing (e.g. write generated/)
    import argparse

    real_parse = argparse.ArgumentParser.parse_args

    def parse_args(self, args=None, namespace=None):
        ns = real_parse(self, args, namespace)
        if ns.fn is not expected[ns.cmd][0]:  # only main() calls parse_args
            raise AssertionError(f"{ns.cmd} is wired to {ns.fn!r}")
        return ns

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse_args)
    for cmd in cmds:
        calls.clear()
        rc, out, err = run_main([cmd])
        assert rc == expected[cmd][1], (cmd, rc, out + err)
        assert calls == [(cmd, cmd)], (cmd, calls)


# -- the exit-status contract, --version, report's dependencies -----------------


def test_version_is_the_package_version():
    import tomllib

    import kr6gen
    from conftest import REPO

    rc, out, err = run_main(["--version"])
    assert rc == 0 and out == f"kr6gen {kr6gen.__version__}\n", out + err
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert kr6gen.__version__ == project["version"]


def test_an_internal_error_is_one_line_with_exit_3(monkeypatch, tmp_path):
    """A bug in kr6gen: exit 3, one line naming the exception and where it was raised,
    and how to see the traceback; KR6GEN_TRACEBACK=1 prints it too."""
    from kr6gen import generate

    def broken(*a, **k):
        return {}["no such key"]

    monkeypatch.setattr(generate, "generate_files", broken)
    monkeypatch.delenv("KR6GEN_TRACEBACK", raising=False)
    rc, out, err = run_main(["generate", "--out", str(tmp_path / "g")])
    assert rc == 3, err
    (line,) = err.splitlines()
    assert line.startswith("kr6gen: internal error: KeyError at tests/test_cli.py:"), line
    assert "in broken" in line and "KR6GEN_TRACEBACK=1" in line, line
    assert not (tmp_path / "g").exists()
    monkeypatch.setenv("KR6GEN_TRACEBACK", "1")
    rc, out, err = run_main(["generate", "--out", str(tmp_path / "g")])
    assert rc == 3 and "Traceback (most recent call last)" in err, err
    assert err.splitlines()[-1].startswith("kr6gen: internal error: KeyError"), err


def test_usage_errors_are_one_line_with_exit_2():
    for argv, fld in ((["generate", "--nope"], "kr6gen"), (["check", "--out"], "--out"),
                      (["report", "--repeats", "many"], "--repeats")):
        rc, out, err = run_main(argv)
        assert rc == 2 and out == "", (argv, out, err)
        (line,) = err.splitlines()
        assert line.startswith(f"kr6gen: error: (command line): {fld}: "), line


def test_report_without_matplotlib_says_what_to_install_at_once(monkeypatch, tmp_path):
    """Before any work (it used to die at the figures after a minute): exit 2, the
    missing module and the [report] extra to install; nothing written."""
    import time

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib fails
    out = tmp_path / "report"
    t0 = time.perf_counter()
    rc, stdout, err = run_main(["report", "--out", str(out)])
    took = time.perf_counter() - t0
    assert rc == 2, stdout + err
    (line,) = err.splitlines()
    assert line.startswith("kr6gen: error: (environment): matplotlib: not installed"), line
    assert "pip install 'kr6gen[report]'" in line, line
    assert stdout == "" and not out.exists()
    assert took < 2.0, took  # checked first: load the model, probe --out, import


def test_report_out_naming_a_file_is_refused_at_once(tmp_path):
    afile = tmp_path / "notes.txt"
    afile.write_text("mine\n")
    rc, out, err = run_main(["report", "--out", str(afile)])
    assert rc == 2 and out == "", out + err
    assert err.startswith(f"kr6gen: error: {afile}: --out: exists and is not a folder"), err
    assert afile.read_text() == "mine\n"
