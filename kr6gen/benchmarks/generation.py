"""Generation time and peak memory, measured as /usr/bin/time measures a command.

`kr6gen generate --model M --out DIR` runs in a child process of its own
(the same Python and the same kr6gen as the benchmark), and os.wait4 returns
its resource usage: wall-clock time from start to exit, user and system CPU
time, and the peak resident set size (ru_maxrss, the high-water mark of the
process's physical memory, in KiB on Linux), which is what `/usr/bin/time -v`
reports as "Maximum resident set size".  Nothing of the benchmark's own
memory is in it.  The child's output is kept for its per-step timings (the
"  kinematics: ... (0.50 s)" lines) and, if it fails, its last line.

The same mechanism runs any other Python function in a child with a time limit
(run_python): the derivation study of kr6gen.benchmarks.scaling.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parents[2]  # the folder holding kr6gen/


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(PACKAGE_ROOT) + (os.pathsep + env["PYTHONPATH"]
                                             if env.get("PYTHONPATH") else "")
    return env


def run_measured(cmd: list[str], timeout: float | None = None, cwd: Path | None = None) -> dict:
    """Run cmd; {"returncode", "seconds", "user_seconds", "system_seconds",
    "max_rss_bytes", "stdout", "stderr", "timed_out"}.  On the time limit the
    child's process group is killed and timed_out is True."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=out, stderr=err, cwd=cwd, env=_env(),
                             start_new_session=True)
        timed_out = False
        deadline = None if timeout is None else t0 + timeout
        while True:
            pid, status, ru = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if deadline is not None and time.perf_counter() > deadline:
                timed_out = True
                os.killpg(p.pid, signal.SIGKILL)
                pid, status, ru = os.wait4(p.pid, 0)
                break
            time.sleep(0.05)
        seconds = time.perf_counter() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return {"returncode": p.returncode, "seconds": seconds,
                "user_seconds": ru.ru_utime, "system_seconds": ru.ru_stime,
                "max_rss_bytes": ru.ru_maxrss * 1024, "stdout": out.read(),
                "stderr": err.read(), "timed_out": timed_out}


_STEP = re.compile(r"^  (.*) \(([\d.]+) s\)$")


def generate(model_path: str | None, out: Path, timeout: float = 3600) -> dict:
    """`kr6gen generate --model model_path --out out` measured (run_measured), with
    its steps [{"step", "seconds"}] and, on failure, "error" (its last line)."""
    cmd = [sys.executable, "-m", "kr6gen", "generate", "--out", str(out)]
    if model_path is not None:
        cmd += ["--model", str(model_path)]
    r = run_measured(cmd, timeout=timeout)
    steps = []
    for line in r["stdout"].splitlines():
        m = _STEP.match(line)
        if m:
            steps.append({"step": m.group(1), "seconds": float(m.group(2))})
    res = {k: v for k, v in r.items() if k not in ("stdout", "stderr")}
    res["command"] = "kr6gen generate" + (f" --model {Path(model_path).name}"
                                          if model_path else "") + " --out DIR"
    res["steps"] = steps
    if r["returncode"] != 0:
        lines = [ln for ln in (r["stderr"] + r["stdout"]).strip().splitlines() if ln.strip()]
        res["error"] = ("killed at the time limit of %g s" % timeout if r["timed_out"]
                        else (lines[-1] if lines else f"exit status {r['returncode']}"))
    return res


def run_python(module: str, func: str, args: list, timeout: float) -> dict:
    """module.func(*args) in a child process (JSON in, JSON out), measured; the
    result under "result" (None if it failed or ran over the time limit)."""
    code = ("import json, sys, importlib\n"
            "m = importlib.import_module(sys.argv[1])\n"
            "r = getattr(m, sys.argv[2])(*json.loads(sys.argv[3]))\n"
            "sys.stdout.write('\\nRESULT ' + json.dumps(r) + '\\n')\n")
    r = run_measured([sys.executable, "-c", code, module, func, json.dumps(args)],
                     timeout=timeout)
    res = {k: v for k, v in r.items() if k not in ("stdout", "stderr")}
    res["result"] = None
    for line in r["stdout"].splitlines():
        if line.startswith("RESULT "):
            res["result"] = json.loads(line[len("RESULT "):])
    if res["result"] is None and not r["timed_out"]:
        lines = [ln for ln in r["stderr"].strip().splitlines() if ln.strip()]
        res["error"] = lines[-1] if lines else f"exit status {r['returncode']}"
    return res


def write_generation(model_path: str | None, out: str) -> dict:
    """Generate the arm's kernels into `out` as `kr6gen generate` does (every
    variant, the golden vectors, manifest.json), for the benchmark to time (run
    it in a child with run_python to measure it).  Golden vectors the generator
    cannot compute for this arm are left out with the error, and the rest is
    written: they are test data, not what the benchmark times, and the
    manifest lists the files that are there.  Returns {"steps", "golden_error",
    "files"}."""
    from ..fixedpoint import build_fixed
    from ..generate import MANIFEST, generate_files
    from ..golden import golden_files
    from ..manifest import build_manifest, dumps
    from ..model import load_model

    model = load_model(model_path)
    msgs: list[str] = []
    ks, files = generate_files(model, progress=msgs.append, variants=("f64", "f32", "fixed"))
    golden_error = None
    t0 = time.perf_counter()
    try:
        files.update(golden_files(ks))
        msgs.append(f"golden vectors for c_tests ({time.perf_counter() - t0:.2f} s)")
    except Exception as e:  # noqa: BLE001 - reported, and the kernels are still timed
        golden_error = f"{type(e).__name__}: {e}"
    t0 = time.perf_counter()
    files[MANIFEST] = dumps(build_manifest(ks, build_fixed(ks), files))
    msgs.append(f"manifest ({time.perf_counter() - t0:.2f} s)")
    root = Path(out)
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    steps = []
    for m in msgs:
        mm = re.match(r"^(.*) \(([\d.]+) s\)$", m)
        steps.append({"step": mm.group(1) if mm else m,
                      "seconds": float(mm.group(2)) if mm else None})
    return {"steps": steps, "golden_error": golden_error, "files": sorted(files)}


def measure_generation(model_path: str | None, out: Path, timeout: float = 3600) -> dict:
    """write_generation in a child process, measured (run_measured): wall, user
    and system seconds, peak resident set, and the child's steps."""
    r = run_python(__name__, "write_generation",
                   [None if model_path is None else str(model_path), str(out)], timeout)
    res = {k: v for k, v in r.items() if k != "result"}
    res.update(r["result"] or {})
    if r["timed_out"]:
        res["error"] = f"killed at the time limit of {timeout:g} s"
    return res
