"""The write step after a kill -9 (issue 16, bug 12): a generation killed while it
writes leaves `.NAME.new-PID-*` or `.NAME.old-PID` beside the output; the next
write removes those whose process is gone (and puts the previous output back if
the kill came between the two renames), keeps those of a live process, and
.gitignore covers them beside generated/.  A read-only previous output is
replaced (its folders are ours to make writable) without leaving a copy behind;
one that another user owns is refused before anything changes.

The killed processes are real: a child running kr6gen.generate.write_out is
sent SIGKILL by this test while it writes (polling for its temporary folder),
or sends itself SIGKILL at an exact point (between the two renames), so that no
`finally` of the write step runs.  No kernel is derived: the files written are
those of the committed generated/.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from conftest import GENERATED, REPO
from kr6gen import generate as gen

FILES = {p.relative_to(GENERATED).as_posix(): p.read_text()
         for p in sorted(GENERATED.rglob("*")) if p.is_file()}

# the child: write_out(out, files) after `prelude`, which arranges its death
CHILD = """
import os, signal, sys, time, json
from pathlib import Path
import kr6gen.generate as gen
out = Path(sys.argv[1])
files = json.loads(Path(sys.argv[2]).read_text())
{prelude}
gen.write_out(out, files)
"""
SLOW_WRITES = """
real_open = open
def slow_open(p, *a, **k):
    if ".new-" in str(p):
        time.sleep(0.2)  # a slow disk: the parent kills us meanwhile
    return real_open(p, *a, **k)
import builtins
builtins.open = slow_open
"""
DIE_BETWEEN_RENAMES = """
real_replace = os.replace
calls = []
def replace(a, b):
    calls.append(a)
    if len(calls) == 2:  # the previous output moved aside, the new one not yet in
        os.kill(os.getpid(), signal.SIGKILL)
    return real_replace(a, b)
gen.os.replace = replace
"""


def child(tmp: Path, out: Path, prelude: str) -> subprocess.Popen:
    data = tmp / "files.json"
    if not data.exists():
        import json

        data.write_text(json.dumps(FILES))
    script = tmp / "child.py"
    script.write_text(CHILD.format(prelude=prelude))
    return subprocess.Popen([sys.executable, str(script), str(out), str(data)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def leftovers(parent: Path, name: str) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(f".{name}."))


def files_in(root: Path) -> dict[str, str]:
    return {p.relative_to(root).as_posix(): p.read_text()
            for p in root.rglob("*") if p.is_file()}


def stale(files: dict[str, str]) -> dict[str, str]:
    """Another generation's files (the previous output of these tests)."""
    return {**files, "f64/kr6.c": files["f64/kr6.c"] + "/* an older generation */\n"}


def test_a_write_killed_while_writing_is_cleaned_up_by_the_next(tmp_path):
    out = tmp_path / "gen"
    gen.write_tree(out, stale(FILES))
    p = child(tmp_path, out, SLOW_WRITES)
    deadline = time.monotonic() + 60
    while not any(".new-" in n for n in leftovers(tmp_path, "gen")):
        assert p.poll() is None, p.communicate()
        assert time.monotonic() < deadline, "the child never started writing"
        time.sleep(0.01)
    time.sleep(0.3)  # a file or two into its temporary folder
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert p.returncode == -signal.SIGKILL
    (left,) = leftovers(tmp_path, "gen")
    assert left.startswith(f".gen.new-{p.pid}-")
    assert files_in(out) == stale(FILES)  # the output itself is whole, the old one
    notes = gen.write_out(out, FILES)
    assert leftovers(tmp_path, "gen") == []
    assert files_in(out) == FILES
    assert notes == [f"removed {tmp_path / left}, left by a kr6gen write (process {p.pid}) "
                     f"that was stopped"], notes


def test_a_write_killed_between_its_renames_puts_the_output_back(tmp_path):
    """Killed after the previous output was moved aside and before the new one came
    in: the output is missing; the next write puts it back from .gen.old-PID (so
    a failed write still leaves it as it was), then replaces it."""
    out = tmp_path / "gen"
    gen.write_tree(out, stale(FILES))
    p = child(tmp_path, out, DIE_BETWEEN_RENAMES)
    p.communicate(timeout=60)
    assert p.returncode == -signal.SIGKILL
    left = leftovers(tmp_path, "gen")
    assert f".gen.old-{p.pid}" in left and any(n.startswith(f".gen.new-{p.pid}-") for n in left)
    assert not out.exists()
    notes = gen.sweep_leftovers(out)
    assert files_in(out) == stale(FILES)  # the previous output, back in its place
    assert leftovers(tmp_path, "gen") == []
    assert any(n.startswith(f"put back {out}") for n in notes), notes
    gen.write_out(out, FILES)
    assert files_in(out) == FILES and leftovers(tmp_path, "gen") == []


def test_the_folders_of_a_live_write_are_kept(tmp_path):
    """A concurrent kr6gen write into the same place: its folders stay."""
    out = tmp_path / "gen"
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = tmp_path / f".gen.new-{sleeper.pid}-abcd1234"
        (live / "f64").mkdir(parents=True)
        gen.write_out(out, FILES)
        assert live.is_dir()
    finally:
        sleeper.kill()
        sleeper.wait()
    gen.write_out(out, FILES)
    assert not live.exists()


def test_gitignore_covers_the_write_steps_folders_beside_generated():
    names = [".generated.new-12345-abcd_123", ".generated.old-12345",
             ".generated.probe-abc123"]
    r = subprocess.run(["git", "-C", str(REPO), "check-ignore", "--no-index", *names],
                       capture_output=True, text=True)
    assert r.returncode == 0 and sorted(r.stdout.split()) == sorted(names), r.stdout + r.stderr


def _read_only(root: Path) -> None:
    for d, dirs, files in os.walk(root, topdown=False):
        for f in files:
            os.chmod(os.path.join(d, f), 0o444)
        os.chmod(d, 0o555)


def _as_user_nobody() -> bool:
    """Root removes read-only folders anyway: the case needs an ordinary user."""
    return hasattr(os, "geteuid") and os.geteuid() == 0


def _nobody_ids() -> tuple[int, int]:
    import pwd

    try:
        pw = pwd.getpwnam("nobody")
    except KeyError:
        pytest.skip("no user 'nobody' to write as")
    return pw.pw_uid, pw.pw_gid


def as_nobody(uid: int, gid: int, cwd: Path, call: str, out: Path, files_json: str):
    """`call` in a child that imports kr6gen as root (the interpreter may live where
    only root reads) and then becomes user nobody; `files` is read from stdin."""
    code = ("import sys, os, json; from pathlib import Path; import kr6gen.generate as g;"
            "files = json.loads(sys.stdin.read());"
            f"os.setgroups([]); os.setgid({gid}); os.setuid({uid});" + call)
    return subprocess.run([sys.executable, "-c", code, str(out)], input=files_json,
                          capture_output=True, text=True, timeout=60, cwd=cwd,
                          env={**os.environ, "PYTHONPATH": str(REPO)})


def test_a_read_only_previous_output_is_replaced_whole(tmp_path):
    """Folders 0555 and files 0444 (a checkout made read-only, a CI cache): the new
    output comes in and the old one goes, nothing is left beside it. Run as an
    ordinary user (as root, the case is run by user nobody)."""
    if not _as_user_nobody():
        out = tmp_path / "gen"
        gen.write_tree(out, stale(FILES))
        _read_only(out)
        notes = gen.write_out(out, FILES)
        assert files_in(out) == FILES and leftovers(tmp_path, "gen") == []
        assert notes == []
        return
    uid, gid = _nobody_ids()
    work = Path(tempfile.mkdtemp(prefix="kr6gen-ro-"))
    try:
        os.chown(work, uid, gid)
        out = work / "gen"
        gen.write_tree(out, stale(FILES))
        for d, dirs, files in os.walk(work):
            for n in dirs + files:
                os.chown(os.path.join(d, n), uid, gid)
        _read_only(out)
        import json

        r = as_nobody(uid, gid, work, "print(json.dumps(g.write_out(Path(sys.argv[1]), files)))",
                      out, json.dumps(FILES))
        assert r.returncode == 0, r.stderr
        assert files_in(out) == FILES
        assert leftovers(work, "gen") == []  # no copy of the old output left behind
        assert json.loads(r.stdout) == []  # and nothing to say
    finally:
        shutil.rmtree(work, ignore_errors=True)


def test_a_previous_output_another_user_owns_read_only_is_refused(tmp_path):
    """Read-only folders of another user: the old output could not be removed once
    replaced, so the write is refused before anything changes, saying why."""
    if not _as_user_nobody():
        pytest.skip("needs a folder of another user: run as root (the test then writes "
                    "as user nobody)")
    uid, gid = _nobody_ids()
    work = Path(tempfile.mkdtemp(prefix="kr6gen-ro-"))
    try:
        os.chown(work, uid, gid)  # nobody may write beside the output...
        out = work / "gen"
        gen.write_tree(out, stale(FILES))
        _read_only(out)  # ...but the output's folders are root's and read-only
        r = as_nobody(uid, gid, work, "g.write_out(Path(sys.argv[1]), files)", out,
                      '{"f64/kr6.c": "/* generated by kr6gen */"}')
        assert r.returncode != 0
        assert "is read-only and belongs to another user" in r.stderr, r.stderr
        assert "nothing was changed" in r.stderr
        assert files_in(out) == stale(FILES)
        assert leftovers(work, "gen") == []
    finally:
        for d, dirs, _ in os.walk(work):
            os.chmod(d, 0o755)
        shutil.rmtree(work, ignore_errors=True)
