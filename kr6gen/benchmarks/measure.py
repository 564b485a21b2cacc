"""Running the benchmark binary: timing, callgrind, checks, IK statistics."""

from __future__ import annotations

import re
import shutil
import statistics
import subprocess
from collections import defaultdict
from pathlib import Path


def run_time(binary: Path, reps: int, batch_ns: float, ids: list[str],
             timeout: float = 3000) -> dict[str, dict]:
    cmd = [str(binary), "time", str(reps), repr(float(batch_ns)), *ids]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[:4])} ... failed ({r.returncode}): {r.stderr[-2000:]}")
    out = {}
    for line in r.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[0] == "T":
            samples = [float(x) for x in parts[3:]]
            out[parts[1]] = summarize(samples, int(parts[2]))
    return out


def summarize(samples: list[float], calls: int) -> dict:
    s = sorted(samples)
    q = statistics.quantiles(s, n=4, method="inclusive") if len(s) >= 2 else [s[0]] * 3
    return {"median": statistics.median(s), "q1": q[0], "q3": q[2], "min": s[0],
            "max": s[-1], "batches": len(s), "calls_per_batch": calls}


def run_lines(binary: Path, mode: str, tag: str, timeout: float = 600) -> list[list[str]]:
    r = subprocess.run([str(binary), mode], capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0:
        raise RuntimeError(f"{binary} {mode} failed ({r.returncode}): {r.stderr[-2000:]}")
    return [ln.split() for ln in r.stdout.splitlines() if ln.startswith(tag + " ")]


def run_verify(binary: Path) -> dict[str, dict]:
    return {p[1]: {"ref": p[2], "max_rel": float(p[3]), "max_abs": float(p[4])}
            for p in run_lines(binary, "verify", "V")}


def run_stats(binary: Path) -> dict[str, float]:
    return {p[1]: float(p[2]) for p in run_lines(binary, "stats", "S")}


# ---------------------------------------------------------------------------
# callgrind


def valgrind_available() -> str | None:
    """None if valgrind can be used, else the reason."""
    if shutil.which("valgrind") is None:
        return "valgrind is not installed (apt-get install valgrind)"
    return None


def valgrind_version() -> str:
    try:
        return subprocess.run(["valgrind", "--version"], capture_output=True,
                              text=True).stdout.strip()
    except OSError:
        return ""


def run_callgrind(binary: Path, calls: int, out_file: Path, ids: list[str] = (),
                  env: dict | None = None, timeout: float = 1800):
    cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out_file}",
           str(binary), "callgrind", str(calls), *ids]
    if out_file.exists():
        out_file.unlink()
    full_env = None
    if env:
        import os
        full_env = {**os.environ, **env}
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=full_env)
    if r.returncode != 0 or not out_file.is_file():
        raise CallgrindError(r.returncode, r.stderr)
    return parse_callgrind(out_file)


class CallgrindError(RuntimeError):
    def __init__(self, code: int, stderr: str):
        self.unrecognised = "Unrecognised instruction" in stderr
        where = re.search(r"Unrecognised instruction at address \S+\s*\n==\d+==\s+at \S+: (.*)",
                          stderr)
        if self.unrecognised:
            fn = where.group(1).split(" (in ")[0].strip() if where else "?"
            fn = re.sub(r"<.*>", "<...>", fn)[:100]
            msg = (f"valgrind cannot decode an instruction (an AVX-512/EVEX encoding, from "
                   f"-march=native) in {fn}")
        else:
            lines = [ln for ln in stderr.strip().splitlines() if "==" in ln]
            msg = f"valgrind exited {code}: " + (lines[-1] if lines else "no output")
        super().__init__(msg)


_NAME = re.compile(r"^\((\d+)\)(?:\s+(.*))?$")


def parse_callgrind(path: Path) -> dict:
    """Self cost and calls (callee, count, inclusive cost) per function name.

    Follows the callgrind format: fn= starts a function's cost lines, cfn= names
    the callee of the next calls= line, whose following cost line is the
    inclusive cost of those calls.  Name compression "(id) name" / "(id)"."""
    names: dict[str, dict[str, str]] = defaultdict(dict)  # kind -> id -> name
    self_cost: dict[str, int] = defaultdict(int)
    calls: dict[str, dict[str, list[int]]] = defaultdict(lambda: defaultdict(lambda: [0, 0]))
    events = None
    fn = None
    cfn = None
    pending_calls = None

    def resolve(kind: str, text: str) -> str:
        m = _NAME.match(text.strip())
        if not m:
            return text.strip()
        i, nm = m.groups()
        if nm:
            names[kind][i] = nm
            return nm
        return names[kind].get(i, f"({i})")

    with open(path, encoding="utf-8", errors="replace") as fh:
        for raw in fh:
            line = raw.rstrip("\n")
            if not line or line.startswith("#"):
                continue
            c0 = line[0]
            if c0.isdigit() or c0 in "+-*":
                parts = line.split()
                cost = int(parts[1]) if len(parts) > 1 else 0
                if pending_calls is not None:
                    ent = calls[fn][cfn]
                    ent[0] += pending_calls
                    ent[1] += cost
                    pending_calls = None
                elif fn is not None:
                    self_cost[fn] += cost
                continue
            key, _, val = line.partition("=")
            if key == "fn":
                fn = resolve("fn", val)
            elif key == "cfn":
                cfn = resolve("fn", val)
            elif key == "calls":
                pending_calls = int(val.split()[0])
            elif key in ("fl", "fi", "fe", "cfi", "cfl", "ob", "cob"):
                resolve("fl" if key in ("fl", "fi", "fe", "cfi", "cfl") else "ob", val)
            elif line.startswith("events:"):
                events = line.split(":", 1)[1].split()
    if events and events[0] != "Ir":
        raise RuntimeError(f"callgrind events {events}: expected Ir first")
    return {"self": dict(self_cost),
            "calls": {f: {c: tuple(v) for c, v in d.items()} for f, d in calls.items()}}


def inclusive(cg: dict, fn: str) -> int | None:
    if fn not in cg["self"] and fn not in cg["calls"]:
        return None
    return cg["self"].get(fn, 0) + sum(v[1] for v in cg["calls"].get(fn, {}).values())


def breakdown(cg: dict, fn: str, per: int, caller: str | None = None) -> dict:
    """Self instructions and callees of fn, per call of the loop (per = N).

    callgrind's self cost of fn sums every caller (kr6_jacobian is also called by
    kr6_joint_velocity's loop); with `caller` (the loop function) the costs are
    scaled by the share of fn's calls made from it."""
    share = 1.0
    if caller is not None:
        total = sum(d[fn][0] for d in cg["calls"].values() if fn in d)
        mine = cg["calls"].get(caller, {}).get(fn, (0, 0))[0]
        if total > 0 and mine > 0:
            share = mine / total
    out = {"self": share * cg["self"].get(fn, 0) / per, "callees": {}}
    for callee, (count, cost) in sorted(cg["calls"].get(fn, {}).items(),
                                        key=lambda kv: -kv[1][1]):
        out["callees"][callee] = {"calls": share * count / per,
                                  "instructions": share * cost / per}
    return out
