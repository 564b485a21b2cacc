"""kr6gen installed from a wheel (not editable) generates the same C as the
repository: the wheel carries the templates and the built-in model, and the
default output folder is ./generated in the working directory."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

from conftest import GENERATED, REPO


def test_a_wheel_install_generates_the_checked_in_kernels(tmp_path):
    # from a copy: setuptools' build/ folder in the checkout could hold stale files
    src = tmp_path / "src"
    shutil.copytree(REPO, src, symlinks=True, ignore=shutil.ignore_patterns(
        ".git", "build", "out", "*.egg-info", "__pycache__", ".pytest_cache", ".venv", "venv",
        "docs"))
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps",
                    "--no-build-isolation", "--disable-pip-version-check", "-q", "-w",
                    str(wheels)], check=True)
    (wheel,) = wheels.glob("kr6gen-*.whl")
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q",
                    "--disable-pip-version-check", "--target", str(site), str(wheel)],
                   check=True)
    work = tmp_path / "work"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    where = subprocess.run([sys.executable, "-c", "import kr6gen; print(kr6gen.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True, check=True)
    assert where.stdout.strip().startswith(str(site)), where.stdout
    run = subprocess.run([sys.executable, "-m", "kr6gen", "generate"], cwd=work, env=env,
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    made = sorted(p.relative_to(work / "generated") for p in (work / "generated").rglob("*")
                  if p.is_file())
    ours = sorted(p.relative_to(GENERATED) for p in GENERATED.rglob("*") if p.is_file())
    assert made == ours
    for rel in ours:
        assert (work / "generated" / rel).read_bytes() == (GENERATED / rel).read_bytes(), rel
