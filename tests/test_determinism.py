"""generated/ is byte-for-byte reproducible and matches a fresh generation.

The session's generation (conftest's `generation`) is compared with generated/
and with one more generation in a subprocess under another hash seed (this
process's is random: PYTHONHASHSEED unset), which is also the second,
independent generation of the same model: every file, golden vectors and
the fixed-point variant included, must have the same bytes."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys

from kr6gen.generate import diff_tree

from conftest import GENERATED, REPO

DIGEST = ("import hashlib; from kr6gen.generate import generate_files; "
          "from kr6gen.model import load_model; _, f = generate_files(load_model()); "
          "print(hashlib.sha256(repr(sorted(f.items())).encode()).hexdigest())")


def digest(files) -> str:
    return hashlib.sha256(repr(sorted(files.items())).encode()).hexdigest()


def test_generated_matches_a_fresh_generation(generation):
    _, files = generation
    assert diff_tree(GENERATED, files) == [], "run `kr6gen generate` and commit generated/"


def test_generation_does_not_depend_on_hash_seed(generation):
    env = {**os.environ, "PYTHONHASHSEED": "4242"}
    r = subprocess.run([sys.executable, "-c", DIGEST], capture_output=True, text=True,
                       env=env, cwd=REPO, check=True)
    assert r.stdout.strip() == digest(generation[1]), "PYTHONHASHSEED=4242"


def test_check_flag_reports_a_stale_tree(tmp_path, generation, capsys):
    from kr6gen.cli import main

    out = tmp_path / "generated"
    shutil.copytree(GENERATED, out)
    assert main(["generate", "--check", "--out", str(out)]) == 0, capsys.readouterr()
    src = out / "f64" / "kr6.c"
    text = src.read_text()
    line = next(x for x in text.splitlines() if x.startswith("    const double s1 = "))
    src.write_text(text.replace(line, line.replace("sin(q[0])", "sin(q[1])"), 1))
    before = src.read_text()
    capsys.readouterr()
    assert main(["generate", "--check", "--out", str(out)]) == 1
    stdout = capsys.readouterr().out
    assert "-" + line.replace("sin(q[0])", "sin(q[1])") in stdout.splitlines()
    assert "+" + line in stdout.splitlines()
    assert src.read_text() == before  # --check writes nothing


def test_write_tree_restores_the_old_folder_on_failure(tmp_path, monkeypatch):
    from kr6gen import generate as gen

    out = tmp_path / "generated"
    out.mkdir()
    (out / "keep.c").write_text("previous")
    real = os.replace
    calls = []

    def failing_second_rename(a, b):
        calls.append((a, b))
        if len(calls) == 2:
            raise KeyboardInterrupt  # between the two renames
        return real(a, b)

    monkeypatch.setattr(gen.os, "replace", failing_second_rename)
    try:
        gen.write_tree(out, {"f64/kr6.c": "new"})
    except KeyboardInterrupt:
        pass
    monkeypatch.setattr(gen.os, "replace", real)
    assert sorted(p.name for p in out.iterdir()) == ["keep.c"]
    assert (out / "keep.c").read_text() == "previous"
    assert [p.name for p in tmp_path.iterdir()] == ["generated"]  # no leftovers


def test_write_tree_folder_mode_follows_the_umask(tmp_path):
    from kr6gen.generate import write_tree

    write_tree(tmp_path / "g", {"a/b.c": "x"})
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "g").stat().st_mode & 0o777 == 0o777 & ~umask
