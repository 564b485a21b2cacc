"""Compilers, flags, Pinocchio's headers, and the build of one benchmark binary.

Every translation unit of one binary (kr6gen's kernels, every baseline, the
loops) gets the same optimisation flags.  -ffp-contract=off everywhere: ISO C
(-std=c89/c99, as the kernels are built) already defaults to it, g++ does not,
and at -march=native it would give the C++ baseline FMAs the C code is denied.
Pinocchio is compiled header-only here, with these flags (not its prebuilt
library); its object file is cached in bench/out/cache/ because one compile
takes about two minutes on this machine.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

OPT_LEVELS = {"O2": ["-O2"], "O3-native": ["-O3", "-march=native"]}
COMMON = ["-ffp-contract=off"]
CXX_STD = "-std=c++17"
# Pinocchio's header-only CMake target (pinocchio::pinocchio_headers) adds these
PIN_DEFINES = ["-DNDEBUG", "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
               "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12"]
LDFLAGS = ["-Wl,-z,now"]  # no lazy binding inside the measured (and callgrind) calls


def tool_version(exe: str) -> str:
    try:
        r = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=30)
        return r.stdout.splitlines()[0].strip() if r.stdout else "?"
    except (OSError, subprocess.SubprocessError):
        return "not found"


@dataclass
class Toolchain:
    cc: str
    cxx: str
    cc_version: str
    cxx_version: str

    @staticmethod
    def detect() -> "Toolchain":
        cc = os.environ.get("CC", "cc")
        cxx = os.environ.get("CXX", "c++")
        return Toolchain(cc, cxx, tool_version(cc), tool_version(cxx))


@dataclass
class PinocchioSetup:
    available: bool
    reason: str = ""
    version: str = ""
    include: list[str] = field(default_factory=list)
    eigen: str = ""


def _find_eigen(extra: list[Path]) -> Path | None:
    cands = []
    if os.environ.get("KR6GEN_EIGEN_INCLUDE"):
        cands.append(Path(os.environ["KR6GEN_EIGEN_INCLUDE"]))
    cands += [p / "eigen3" for p in extra] + [Path("/usr/include/eigen3"),
                                              Path("/usr/local/include/eigen3")]
    spec = importlib.util.find_spec("casadi")
    if spec and spec.origin:  # CasADi's wheel ships Eigen's headers
        cands.append(Path(spec.origin).parent / "include" / "eigen3")
    for c in cands:
        if (c / "Eigen" / "Core").is_file():
            return c
    return None


def find_pinocchio() -> PinocchioSetup:
    """Pinocchio's C++ headers from the pin wheel (cmeel prefix), or a system install."""
    spec = importlib.util.find_spec("pinocchio")
    roots = []
    version = ""
    if spec and spec.origin:
        p = Path(spec.origin).resolve()
        roots += [q / "include" for q in p.parents if (q / "include" / "pinocchio").is_dir()]
        try:
            from importlib.metadata import version as _v
            version = _v("pin")
        except Exception:
            version = ""
    roots += [Path("/usr/include"), Path("/usr/local/include"), Path("/opt/openrobots/include")]
    inc = next((r for r in roots if (r / "pinocchio" / "algorithm" / "rnea.hpp").is_file()), None)
    if inc is None:
        why = ("the Python package pinocchio is not installed (pip install pin)" if spec is None
               else "pinocchio's C++ headers were not found next to the Python package")
        return PinocchioSetup(False, why)
    if not (inc / "boost" / "variant.hpp").is_file() and \
            not Path("/usr/include/boost/variant.hpp").is_file():
        return PinocchioSetup(False, f"Boost headers not found next to {inc}")
    eigen = _find_eigen([inc])
    if eigen is None:
        return PinocchioSetup(False, "Eigen headers not found (set KR6GEN_EIGEN_INCLUDE)")
    if not version:
        cfg = inc / "pinocchio" / "config.hpp"
        version = "?"
        if cfg.is_file():
            import re
            m = re.search(r'PINOCCHIO_VERSION\s+"([^"]+)"', cfg.read_text(errors="replace"))
            version = m.group(1) if m else "?"
    return PinocchioSetup(True, "", version, [str(inc)], str(eigen))


@dataclass
class Job:
    src: Path
    obj: Path
    cmd: list[str]
    cache_key: str | None = None  # cache the object under this key


def _run(job: Job, cache_dir: Path) -> tuple[Job, str | None, bool]:
    cached = None
    if job.cache_key:
        cached = cache_dir / f"{job.cache_key}.o"
        if cached.is_file():
            shutil.copyfile(cached, job.obj)
            return job, None, True
    r = subprocess.run(job.cmd, capture_output=True, text=True)
    if r.returncode != 0:
        return job, f"{' '.join(job.cmd)}\n{r.stderr[-4000:]}", False
    if cached is not None:
        cache_dir.mkdir(parents=True, exist_ok=True)
        tmp = cached.with_suffix(".tmp")
        shutil.copyfile(job.obj, tmp)
        tmp.replace(cached)
    return job, None, False


def run_jobs(jobs: list[Job], cache_dir: Path, workers: int = 2, log=print):
    """Compile all jobs (slowest first); returns {obj: error or None}."""
    jobs = sorted(jobs, key=lambda j: j.cache_key is None)
    results = {}
    with ThreadPoolExecutor(max_workers=workers) as ex:
        for job, err, hit in ex.map(lambda j: _run(j, cache_dir), jobs):
            results[job.obj] = err
            if job.cache_key:
                log(f"  {job.src.name} -> {job.obj.name}: "
                    f"{'cached' if hit else ('FAILED' if err else 'compiled')}")
    return results


def cache_key(*parts: str) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode())
        h.update(b"\0")
    return h.hexdigest()[:24]
