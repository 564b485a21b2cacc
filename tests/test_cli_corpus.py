"""A corpus of malformed and hostile model files, output folders and command lines
(issue 16, bug 5): for each, `kr6gen` exits 2 with one line

    kr6gen: error: <file>: <field>: <reason>

naming the file (or option), the field and the reason; prints nothing else,
writes nothing, raises no traceback, and finishes within a few seconds (a FIFO
must not hang, /dev/zero must not be read whole).  Every case is refused before
the derivation: the kernel builder is replaced by one that fails the test.

The corpus is built here, programmatically: every number of the built-in model
set to values no arm has, every string field to hostile text, broken TOML and
structure, files that are not files, folders that cannot be written, and bad
command lines.  The command line runs in this process (cli.main, under an alarm)
except a few cases that only a real process shows (a FIFO, /dev/zero), which run
`python -m kr6gen` with a timeout.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from kr6gen import cli
from kr6gen.model import builtin_model_path

from test_model_text import FIELDS, HOSTILE, put

BUILTIN = builtin_model_path().read_text()
LINE = re.compile(r"kr6gen: error: (.+?): ((?:\S+?)|\(\w+(?: \w+)?\)): (.+)")
TIMEOUT = 10  # s per case: parsing takes milliseconds; a hang is a failure


def _mut(old: str, new: str) -> str:
    assert old in BUILTIN, old
    return BUILTIN.replace(old, new, 1)


# every number of the built-in file: (its text in the file, the field it is)
NUMBERS = [
    ("L1 = { value = 0.675,", "L1 = { value = {x},", "lengths.L1.value"),
    ("L3 = { value = 0.680,", "L3 = { value = {x},", "lengths.L3.value"),
    ("lower_deg = -185.0", "lower_deg = {x}", "joints[0].lower_deg"),
    ("upper_deg = 65.0", "upper_deg = {x}", "joints[1].upper_deg"),
    ("max_speed_deg_s = 156.0", "max_speed_deg_s = {x}", "joints[0].max_speed_deg_s"),
    ("max_accel_deg_s2 = 300.0", "max_accel_deg_s2 = {x}", "joints[0].max_accel_deg_s2"),
    ("vector = [0.0, 0.0, -9.81]", "vector = [0.0, 0.0, {x}]", "gravity.vector"),
    ("mass = 70.0", "mass = {x}", "links[0].mass"),
    ("com = [0.13, 0.0, 0.45]", "com = [{x}, 0.0, 0.45]", "links[0].com"),
    ("xx = 2.0, yy = 2.2", "xx = {x}, yy = 2.2", "links[0].inertia"),
    ("mass = 16.0", "mass = {x}", "payload.mass"),
    ("tolerance_m = 1e-9", "tolerance_m = {x}", "ik_newton.tolerance_m"),
]
# values no number of a model may take, and what every refusal must say of them
BAD_VALUES = ["nan", "inf", "-inf", "1e308", "-1e308", "9" * 400, '"0.5"', "[]", "true",
              "{ x = 1 }"]


def number_cases():
    for old, template, fld in NUMBERS:
        for x in BAD_VALUES:
            yield (f"{fld} = {x[:12]}", _mut(old, template.replace("{x}", x)), fld)


def string_cases():
    for fld in FIELDS:
        for label, s in HOSTILE[::3]:  # a third of the hostile strings in every field
            yield (f"{fld}: {label}", put(BUILTIN, fld, s), fld)


def domain_cases():
    """Physical-looking models the kernels cannot serve (the servability stage)."""
    yield ("acceleration 1e308 deg/s^2",
           _mut("max_accel_deg_s2 = 300.0", "max_accel_deg_s2 = 1e308"),
           "joints[0].max_accel_deg_s2")
    yield ("speed 1e20 deg/s", _mut("max_speed_deg_s = 156.0", "max_speed_deg_s = 1e20"),
           "joints[0].max_speed_deg_s")
    yield ("limits near 1e17 deg",
           _mut("lower_deg = -185.0\nupper_deg = 185.0",
                "lower_deg = 1e17\nupper_deg = 1.0000000000000036e17"), "joints[0].lower_deg")
    yield ("limits offset by 1e6 deg",
           _mut("lower_deg = -185.0\nupper_deg = 185.0",
                "lower_deg = 1000000.0\nupper_deg = 1000090.0"), "joints[0].lower_deg")
    yield ("range 1e-300 deg", _mut("lower_deg = -185.0\nupper_deg = 185.0",
                                    "lower_deg = 0.0\nupper_deg = 1e-300"), "joints[0].upper_deg")
    yield ("L3 = L4 = 1000 m", _mut("L3 = { value = 0.680,", "L3 = { value = 1000.0,")
           .replace("L4 = { value = 0.6709135562797938,", "L4 = { value = 1000.0,"),
           "lengths.L3.value")
    yield ("lower above upper", _mut("lower_deg = -125.0", "lower_deg = 70.0"),
           "joints[1].lower_deg")
    yield ("800 deg on q1", _mut("lower_deg = -185.0\nupper_deg = 185.0",
                                 "lower_deg = -400.0\nupper_deg = 400.0"), "joints[0].upper_deg")
    yield ("gravity 1e4", _mut("vector = [0.0, 0.0, -9.81]", "vector = [0.0, 0.0, -1e4]"),
           "gravity.vector")
    yield ("mass 1e7 kg", _mut("mass = 70.0", "mass = 1e7"), "links[0].mass")
    yield ("Newton 40000 iterations", _mut("max_iterations = 30", "max_iterations = 40000"),
           "ik_newton.max_iterations")
    for p in ("math", "float", "stdint", "stdio", "string", "limits", "assert", "errno",
              "cmsis", "stm32f4xx", "windows", "unistd", "strobe", "isaac", "e2", "int8",
              "sig", "time", "threads", "tgmath"):
        yield (f"prefix {p}", _mut('prefix = "kr6"', f'prefix = "{p}"'), "robot.prefix")


def structure_cases():
    yield ("empty file", "", "gravity")
    yield ("TOML syntax", BUILTIN + "\n[[joints]\n", "(syntax)")
    yield ("nested 200000 deep", BUILTIN + "x = " + "[" * 200_000 + "]" * 200_000 + "\n",
           "(syntax)")
    yield ("5000-digit integer", _mut("mass = 70.0", "mass = " + "9" * 5000), "(syntax)")
    yield ("byte order mark", "\ufeff" + BUILTIN, "(syntax)")
    yield ("unknown top-level table", BUILTIN + "\n[colour]\nred = 1\n", "colour")
    yield ("unknown key with a line break", _mut("[robot]\n", '[robot]\n"a\\nb" = 1\n'),
           "robot.")
    yield ("robot is a string", _mut("[robot]\n", "robot = 'x'\n[robot2]\n"), "robot2")
    yield ("no links", re.sub(r"\[\[links\]\].*?(?=\[\[links\]\]|\[payload\])", "", BUILTIN,
                              count=1, flags=re.S), "links")
    yield ("four joints", _mut("[[joints]]\nname = \"q1\"",
                               "[[joints]]\nname = \"q1\"\nlower_deg = 0\n[[joints]]\n"
                               "name = \"q1\""), "joints[0]")
    yield ("a hundred joints", BUILTIN + "".join(
        "\n[[joints]]\nname = 'q9'\n" for _ in range(100)), "joints")
    yield ("joints out of order", _mut('name = "q2"', 'name = "q7"'), "joints")
    yield ("chain of 1000 factors", _mut('"Tx(L4)"]', '"Tx(L4)"' + ', "Rx(0)"' * 1000 + "]"),
           "chain.factors")
    yield ("table 3 pseudo-inertia", re.sub(
        r'form = "cad".*?source = "paper Tables 1-2[^\n]*\n',
        'form = "pseudo"\nframe = "joint"\nJ = [[2.295, 4.062, 7.170, 0.0], [4.062, 53.840, '
        '22.715, 7.753], [7.170, 22.715, 1.111, 14.195], [0.0, 7.753, 14.195, 38.767]]\n'
        'source = "paper Table 3"\n', BUILTIN, count=1, flags=re.S), "links[1].J")
    yield ("triangle inequality", _mut("xx = 0.08, yy = 0.975, zz = 0.975",
                                       "xx = 0.08, yy = 0.975, zz = 2.5"), "links[2].inertia")
    yield ("a 200-row matrix", _mut("axes = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, "
                                    "0.0]]", "axes = [" + "[1.0], " * 200 + "]"),
           "links[1].axes")


def model_cases():
    yield from number_cases()
    yield from string_cases()
    yield from domain_cases()
    yield from structure_cases()


MODEL_CASES = list(model_cases())


def _file_cases(tmp: Path):
    """(label, argv, the file the error names, the field): files that are not model
    files, folders that are not output folders, and bad command lines."""
    good = tmp / "arm.toml"
    good.write_text(BUILTIN)
    folder = tmp / "a_folder.toml"
    folder.mkdir()
    fifo = tmp / "pipe.toml"
    os.mkfifo(fifo)
    dangling = tmp / "dangling.toml"
    dangling.symlink_to(tmp / "nowhere.toml")
    zero = tmp / "zero.toml"
    zero.symlink_to("/dev/zero")
    big = tmp / "big.toml"
    big.write_bytes(BUILTIN.encode() + b"#" * (1 << 20) + b"\n")
    binary = tmp / "binary.toml"
    binary.write_bytes(bytes(range(256)) * 4)
    latin = tmp / "latin1.toml"
    latin.write_bytes(BUILTIN.replace("KUKA KR 6", "Bras \xe0 3 axes").encode("latin-1"))
    nul = tmp / "nul.toml"
    nul.write_bytes(BUILTIN.encode().replace(b"KR 6", b"KR\x006", 1))
    weird = tmp / "arm\n#define X.toml"
    weird.write_text(BUILTIN)
    afile = tmp / "afile"
    afile.write_text("firmware notes\n")
    foreign = tmp / "fw"
    foreign.mkdir()
    (foreign / "main.c").write_text("int main(void) { return 0; }\n")
    out = str(tmp / "out")
    g = ["generate", "--model", str(good), "--out"]
    cases = [
        ("model: a folder", ["generate", "--model", str(folder), "--out", out], folder, "(file)"),
        ("model: a FIFO", ["generate", "--model", str(fifo), "--out", out], fifo, "(file)"),
        ("model: /dev/zero", ["generate", "--model", "/dev/zero", "--out", out], "/dev/zero",
         "(file)"),
        ("model: /dev/null", ["generate", "--model", "/dev/null", "--out", out], "/dev/null",
         "(file)"),
        ("model: a link to /dev/zero", ["generate", "--model", str(zero), "--out", out], zero,
         "(file)"),
        ("model: a dangling link", ["generate", "--model", str(dangling), "--out", out],
         dangling, "(file)"),
        ("model: missing", ["generate", "--model", str(tmp / "missing.toml"), "--out", out],
         tmp / "missing.toml", "(file)"),
        ("model: empty path", ["generate", "--model", "", "--out", out], ".", "(file)"),
        ("model: larger than 1 MiB", ["generate", "--model", str(big), "--out", out], big,
         "(file)"),
        ("model: binary", ["generate", "--model", str(binary), "--out", out], binary, "(file)"),
        ("model: Latin-1", ["generate", "--model", str(latin), "--out", out], latin, "(file)"),
        ("model: a NUL byte", ["generate", "--model", str(nul), "--out", out], nul, "(syntax)"),
        ("model: a line break in its name", ["generate", "--model", str(weird), "--out", out],
         weird, "(file name)"),
        ("out: a file", g + [str(afile)], afile, "--out"),
        ("out: below a file", g + [str(afile / "gen")], afile / "gen", "--out"),
        ("out: a folder of the user's", g + [str(foreign)], foreign, "--out"),
        ("out: a name longer than 255 bytes", g + [str(tmp / ("x" * 300))], tmp / ("x" * 300),
         "--out"),
        ("check: a model that is a FIFO", ["check", "--model", str(fifo), "--out", out], fifo,
         "(file)"),
        ("bounds: a model nested too deeply", ["bounds", "--model", str(tmp / "deep.toml")],
         tmp / "deep.toml", "(syntax)"),
        ("usage: an unknown option", ["generate", "--colour"], "(command line)", "kr6gen"),
        ("usage: --out without a value", ["generate", "--out"], "(command line)", "--out"),
        ("usage: no subcommand", [], "(command line)", "kr6gen"),
        ("usage: an unknown subcommand", ["frobnicate"], "(command line)", "cmd"),
        ("usage: --against and --check", ["generate", "--check", "--against", str(tmp)],
         "(command line)", "--against"),
        ("usage: --against a file", g + [out, "--against", str(afile)], "(command line)",
         "--against"),
        ("usage: --against a folder without a manifest", g + [out, "--against", str(folder)],
         "(command line)", "--against"),
        ("report: --out a file", ["report", "--out", str(afile)], afile, "--out"),
        ("report: --speed 0", ["report", "--speed", "0", "--out", out], "(command line)",
         "--speed"),
        ("report: --speed nan", ["report", "--speed", "nan", "--out", out], "(command line)",
         "--speed"),
        ("report: --repeats 0", ["report", "--repeats", "0", "--out", out], "(command line)",
         "--repeats"),
        ("report: a model that is a folder", ["report", "--model", str(folder), "--out", out],
         folder, "(file)"),
    ]
    (tmp / "deep.toml").write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    if unwritable("/sys"):
        cases.append(("out: in a read-only place", g + ["/sys/kr6gen-out"], "/sys/kr6gen-out",
                      "--out"))
    return cases


def unwritable(folder: str) -> bool:
    """True if no file can be made in `folder` (even as root: /sys is read-only)."""
    import tempfile

    try:
        fd, name = tempfile.mkstemp(dir=folder)
    except OSError:
        return os.path.isdir(folder)
    os.close(fd)
    os.unlink(name)
    return False


@pytest.fixture
def no_derivation(monkeypatch):
    """Every case must be refused before the kernels are derived."""
    import kr6gen.pipeline
    from kr6gen import generate

    def too_late(*a, **k):
        raise AssertionError("the derivation started: the refusal came too late")

    monkeypatch.setattr(kr6gen.pipeline, "build_kernels", too_late)
    monkeypatch.setattr(generate, "generate_files", too_late)


class Hang(Exception):
    pass


def run_main(argv) -> tuple[int, str, str, float]:
    """cli.main(argv) in this process under an alarm: (status, stdout, stderr, seconds)."""
    def alarm(signum, frame):
        raise Hang()

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(TIMEOUT)
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = cli.main(argv)
            except SystemExit as e:
                rc = e.code
    except Hang:
        rc = "hang"
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return rc, out.getvalue(), err.getvalue(), time.perf_counter() - t0


def listing(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def check_refusal(label, argv, named_file, fld, root: Path) -> list[str]:
    """What is wrong with the run of one case (empty: refused as it must be)."""
    before = listing(root)
    rc, out, err, dt = run_main(argv)
    wrong = []
    lines = err.splitlines()
    if rc != 2:
        wrong.append(f"exit {rc}")
    if len(lines) != 1:
        wrong.append(f"{len(lines)} lines on stderr")
    m = LINE.fullmatch(lines[0]) if lines else None
    if not m:
        wrong.append(f"not 'kr6gen: error: <file>: <field>: <reason>': {err[:200]!r}")
    else:
        if m[1] != cli.one_line(str(named_file)):
            wrong.append(f"names the file {m[1][:80]!r}, not {str(named_file)[:80]!r}")
        if not m[2].startswith(fld):
            wrong.append(f"names the field {m[2]!r}, not {fld!r}")
        if len(m[3]) < 10:
            wrong.append(f"no reason: {m[3]!r}")
    if "Traceback" in err or "Traceback" in out:
        wrong.append("a traceback")
    if out:
        wrong.append(f"printed {out[:100]!r}")
    if listing(root) != before:
        wrong.append("wrote " + ", ".join(sorted(set(listing(root)) - set(before)))[:200])
    if dt > 5:
        wrong.append(f"took {dt:.1f} s")
    return [f"{label}: {w}" for w in wrong]


def test_the_corpus_is_large():
    assert len(MODEL_CASES) >= 150, len(MODEL_CASES)


def test_every_malformed_model_file_is_refused(tmp_path, no_derivation):
    """MODEL_CASES (about 200 model files): each refused with exit 2 and one line
    naming the file, the field and the reason; nothing written."""
    wrong = []
    for i, (label, text, fld) in enumerate(MODEL_CASES):
        d = tmp_path / f"case{i}"
        d.mkdir()
        model = d / "model.toml"
        model.write_text(text, encoding="utf-8")
        wrong += check_refusal(label, ["generate", "--model", str(model), "--out",
                                       str(d / "out")], model, fld, d)
    assert not wrong, "\n".join(wrong[:40])


def test_every_bad_file_folder_and_command_line_is_refused(tmp_path, no_derivation):
    """Files that are not model files, output folders that cannot be written, bad
    command lines: exit 2, one line, nothing written, nothing hangs."""
    root = tmp_path / "work"
    root.mkdir()
    wrong = []
    for label, argv, named, fld in _file_cases(root):
        wrong += check_refusal(label, argv, named, fld, root)
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize("what", ["fifo", "dev-zero", "deep"])
def test_a_real_process_does_not_hang_or_trace(tmp_path, what):
    """As a user runs it: `python -m kr6gen generate --model <it>` returns exit 2 in
    seconds for a FIFO (no writer: reading it would block forever), /dev/zero
    (endless) and an array nested 200,000 deep (the parser's recursion)."""
    if what == "fifo":
        model = tmp_path / "pipe.toml"
        os.mkfifo(model)
    elif what == "dev-zero":
        model = Path("/dev/zero")
    else:
        model = tmp_path / "deep.toml"
        model.write_text("x = " + "[" * 200_000 + "]" * 200_000 + "\n")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "kr6gen", "generate", "--model", str(model),
                        "--out", str(tmp_path / "out")], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.splitlines()) == 1 and LINE.fullmatch(r.stderr.strip()), r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert not (tmp_path / "out").exists()
    assert time.perf_counter() - t0 < 30
