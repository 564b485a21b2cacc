"""Static analysis of the generated C: cppcheck with its MISRA C:2012 addon,
and clang's static analyzer.

cppcheck runs over generated/f64 (C89), generated/f32 and generated/fixed (C99), on copies
under c_tests/build/ (cppcheck's addon writes dump files beside its input).
Every finding must be covered by a row of c_tests/MISRA_DEVIATIONS.md (same
id, flagged line matching the row's pattern); rows nothing matches any more
are stale and fail; "open" rows (template fixes requested) are reported as
an expected failure while they still match.
A missing tool skips naming its Debian package; with CI=true it fails.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CT = REPO / "c_tests"
# one work folder per xdist worker: two workers copying into and analysing the same
# folder would read each other's half-written dump files
BUILD = CT / "build" / "pytest" / ("static-" + os.environ.get("PYTEST_XDIST_WORKER", "main"))
DEVIATIONS = CT / "MISRA_DEVIATIONS.md"
IN_CI = os.environ.get("CI", "").lower() == "true"
STD = {"f64": "c89", "f32": "c99", "fixed": "c99"}
TEMPLATE = "{file}\t{line}\t{column}\t{severity}\t{id}\t{message}"


def need(tool: str, package: str) -> str:
    path = shutil.which(tool)
    if path is None:
        msg = f"{tool} not found: install the Debian package {package}"
        if IN_CI:
            pytest.fail(msg + " (CI=true: a missing tool fails)")
        pytest.skip(msg)
    return path


@dataclass(frozen=True)
class Row:
    id: str
    finding: str
    kind: str
    pattern: str
    where: str
    reason: str


@dataclass(frozen=True)
class Finding:
    variant: str
    file: str
    line: int
    id: str
    message: str
    text: str  # the flagged source line

    def __str__(self):
        return f"{self.variant}/{self.file}:{self.line}: {self.id}: {self.text.strip()}"


def deviation_rows() -> list[Row]:
    rows = []
    for ln in DEVIATIONS.read_text().splitlines():
        if not re.match(r"^\| [DO]\d+ \|", ln):
            continue
        cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", ln)[1:-1]]
        assert len(cells) == 6, ln
        rid, finding, kind, pattern, where, reason = cells
        assert pattern.startswith("`") and pattern.endswith("`"), ln
        rows.append(Row(rid, finding, kind, pattern[1:-1], where, reason))
    return rows


def gen_dir() -> Path:
    return REPO / "generated"


def run_cppcheck(src_dir: Path, std: str, work: Path) -> tuple[list[tuple], str]:
    """cppcheck + MISRA addon over a copy of src_dir/kr6.{c,h}: (findings, stderr)."""
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    for f in src_dir.iterdir():
        if f.suffix in (".c", ".h"):
            shutil.copy(f, work / f.name)
    cmd = ["cppcheck", "--addon=misra", f"--std={std}", "--language=c",
           "--enable=warning,style,performance,portability", "--inline-suppr",
           "--suppress=missingIncludeSystem", "--error-exitcode=0", "--quiet",
           f"--template={TEMPLATE}", f"-I{work}", str(work / "kr6.c")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    findings = []
    other = []
    for ln in r.stderr.splitlines():
        parts = ln.split("\t")
        if len(parts) == 6 and parts[1].isdigit():
            findings.append(tuple(parts))
        elif ln.strip():
            other.append(ln)
    return findings, "\n".join(other)


@pytest.fixture(scope="module")
def findings() -> list[Finding]:
    need("cppcheck", "cppcheck")
    out = []
    for v in STD:
        src = gen_dir() / v
        assert (src / "kr6.c").is_file(), src
        raw, other = run_cppcheck(src, STD[v], BUILD / v)
        # anything cppcheck says outside the template is an analysis problem
        # (addon crash, bailing out, internal error): it must not pass silently
        assert not other, other
        for file, line, col, sev, fid, msg in raw:
            name = Path(file).name
            lines = (BUILD / v / name).read_text().splitlines()
            text = lines[int(line) - 1] if 0 < int(line) <= len(lines) else ""
            out.append(Finding(v, name, int(line), fid, msg, text))
    return out


def covering(f: Finding, rows: list[Row]) -> Row | None:
    for r in rows:
        if r.finding == f.id and re.search(r.pattern, f.text):
            return r
    return None


def test_misra_addon_is_active():
    """A canary with known violations: the addon must report them."""
    need("cppcheck", "cppcheck")
    d = BUILD / "canary"
    d.mkdir(parents=True, exist_ok=True)
    (d / "kr6.c").write_text(
        "int canary(int a, int b);\n"
        "int canary(int a, int b)\n{\n    a = b;\n    if (b & 2) {\n        return a;\n    }\n"
        "    return 0;\n}\n")
    raw, other = run_cppcheck(d, "c99", BUILD / "canary-work")
    ids = {r[4] for r in raw}
    assert {"misra-c2012-17.8", "misra-c2012-14.4", "misra-c2012-15.5"} <= ids, (ids, other)


def test_deviation_file_is_well_formed():
    rows = deviation_rows()
    assert rows, "no rows parsed from c_tests/MISRA_DEVIATIONS.md"
    ids = [r.id for r in rows]
    assert len(ids) == len(set(ids))
    for r in rows:
        assert r.kind in ("deviation", "open"), r
        assert r.id[0] == ("D" if r.kind == "deviation" else "O"), r
        assert re.fullmatch(r"misra-c2012-\d+\.\d+|[a-zA-Z]+", r.finding), r
        re.compile(r.pattern)
        assert len(r.reason) > 40 and r.where, r


@pytest.mark.parametrize("variant", list(STD))
def test_cppcheck_findings_are_all_listed(findings, variant):
    rows = deviation_rows()
    mine = [f for f in findings if f.variant == variant]
    unlisted = [f for f in mine if covering(f, rows) is None]
    assert not unlisted, (
        f"{len(unlisted)} cppcheck finding(s) in generated/{variant} not covered by "
        "c_tests/MISRA_DEVIATIONS.md (fix the template, or add a justified deviation):\n"
        + "\n".join(f"  {f}  [{f.message}]" for f in unlisted[:50]))


def test_no_stale_deviation_rows(findings):
    rows = deviation_rows()
    used = {covering(f, rows).id for f in findings if covering(f, rows) is not None}
    stale = [r for r in rows if r.id not in used]
    assert not stale, ("rows of c_tests/MISRA_DEVIATIONS.md no finding matches any more "
                       "(delete them): " + ", ".join(f"{r.id} {r.finding}" for r in stale))


def test_misra_open_defects(findings):
    """Findings the templates should fix: an expected failure while they remain."""
    rows = deviation_rows()
    open_ = [(f, r) for f in findings for r in [covering(f, rows)] if r and r.kind == "open"]
    assert not open_, (f"{len(open_)} MISRA finding(s) awaiting a template fix: "
                       + "; ".join(sorted({f"{r.id} {r.finding}" for _, r in open_})))


@pytest.mark.parametrize("variant", list(STD))
def test_clang_static_analyzer(variant):
    need("clang", "clang")
    src = gen_dir() / variant
    out = BUILD / f"analyze-{variant}"
    out.mkdir(parents=True, exist_ok=True)
    cmd = ["clang", "--analyze", f"-std={STD[variant]}", "-Xclang", "-analyzer-output=text",
           "-Xanalyzer", "-analyzer-checker=core,deadcode,unix,security.FloatLoopCounter",
           f"-I{src}", str(src / "kr6.c"), "-o", str(out / "kr6.plist")]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=out, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "warning:" not in r.stderr, r.stderr
