"""Benchmark of the closed-form six-axis IK kernels (f64 -O2), beside
py-opw-kinematics in the same run:

    python -m kr6gen.ik.opw_bench [--model kr6|random] [--calls 200000]

ns per call of opw_ik_pose_all (all 8 solutions) and opw_ik_pose (the nearest)
in a C loop over 256 precomputed poses (FK of configurations uniform in the
limits, q_prev 2 deg off the generating q, per joint a random sign), the
kernels in their own translation unit (no inlining into the loop), the
results summed into a volatile sink; the median of 15 rounds.  Beside it,
py-opw-kinematics' Robot.reach on the same poses (all 8 branches per pose,
one thread, a batch of 256 poses per call: the Python call's cost spread over
them) and its inverse (one pose per call, ranked by q_prev), through Python.
Also the operations the template writes (kr6gen.codegen.render.source_ops)
and, with valgrind, instructions per call."""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..codegen.render import source_ops
from ..codegen.variants import F64
from . import opw
from . import opw_check as oc

DRIVER = r"""
#include <stdio.h>
#include <time.h>
#include "opw.h"
#define NP 256
extern double poses[NP][18];
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
int main(int argc, char **argv)
{
    long n = argc > 1 ? atol(argv[1]) : 200000, it; int r, i; double q[48]; int st[8];
    int rounds = argc > 2 ? atoi(argv[2]) : 15;
    volatile double sink = 0.0;
    for (r = 0; r < rounds; ++r) {
        double t0 = now(), t1, t2;
        for (it = 0; it < n; ++it) { i = (int)(it & (NP - 1));
            opw_ik_pose_all(poses[i], poses[i] + 9, poses[i] + 12, q, st); sink += q[0] + q[47] + st[3]; }
        t1 = now();
        for (it = 0; it < n; ++it) { i = (int)(it & (NP - 1));
            sink += opw_ik_pose(poses[i], poses[i] + 9, poses[i] + 12, q) + q[5]; }
        t2 = now();
        printf("%.3f %.3f\n", (t1 - t0) / n * 1e9, (t2 - t1) / n * 1e9);
    }
    return 0;
}
"""


def _poses(K, rng) -> np.ndarray:
    Q = rng.uniform(K.lo, K.hi, size=(256, 6))
    T = K.fk.batch(Q)
    qp = Q + np.radians(2.0) * rng.choice([-1.0, 1.0], size=Q.shape)
    return np.hstack([T[:, :3, :3].reshape(256, 9), T[:, :3, 3], qp]), T


def run(model: str = "kr6", calls: int = 200000, seed: int = 1) -> dict:
    rng = np.random.default_rng(seed)
    if model == "kr6":
        ch, lo, hi, vm = oc.kr6_6axis()
    else:
        ch, _ = oc.random_member(rng)
        lo, hi, vm = oc.random_limits(rng)
    K = oc.Kernel(ch, lo, hi, vm, F64)
    data, T = _poses(K, rng)
    files = opw.render_standalone(K.params, lo, hi, vm, F64, "opw")
    out = {"model": model, "ops_written": source_ops(files["opw.c"])}
    with tempfile.TemporaryDirectory(prefix="kr6gen-opw-bench-") as d:
        d = Path(d)
        for n, t in files.items():
            (d / n).write_text(t)
        (d / "main.c").write_text("#define _POSIX_C_SOURCE 199309L\n#include <stdlib.h>\n" + DRIVER)
        rows = ",\n".join("{" + ", ".join(repr(float(x)) for x in row) + "}" for row in data)
        (d / "poses.c").write_text(f"double poses[256][18] = {{\n{rows}\n}};\n")
        cc = ["cc", "-O2", "-ffp-contract=off"]
        subprocess.run(cc + ["-std=c89", "-c", str(d / "opw.c"), "-o", str(d / "opw.o")], check=True)
        subprocess.run(cc + ["-std=c99", str(d / "main.c"), str(d / "poses.c"), str(d / "opw.o"),
                             "-o", str(d / "bench"), "-lm"], check=True)
        r = subprocess.run([str(d / "bench"), str(calls)], capture_output=True, text=True, check=True)
        vals = [tuple(float(x) for x in line.split()) for line in r.stdout.split("\n") if line]
        out["all_ns"] = statistics.median(v[0] for v in vals)
        out["nearest_ns"] = statistics.median(v[1] for v in vals)
        if shutil.which("valgrind"):
            # instructions per call: one round of 2560 calls of each kernel against
            # one of 0 calls (the program around them), callgrind's totals
            def total(calls: int) -> int:
                cg = d / f"cg{calls}.out"
                subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={cg}",
                                str(d / "bench"), str(calls), "1"], capture_output=True, check=True)
                for line in cg.read_text().splitlines():
                    if line.startswith("totals:") or line.startswith("summary:"):
                        return int(line.split()[1])
                raise RuntimeError("no totals in callgrind's output")

            out["both_instr_per_call_pair"] = (total(2560) - total(0)) / 2560
        out["sink"] = r.stdout.count("\n")
    try:
        import py_opw_kinematics as pk
    except ImportError:
        out["py_opw"] = "not installed (pip install py-opw-kinematics)"
        return out
    P = K.params
    if not (P.base_identity and P.tool_identity):
        out["py_opw"] = "skipped: the arm has a base or tool transform"
        return out
    km = pk.KinematicModel(a1=P.a1, a2=P.a2, b=P.b, c1=P.c1, c2=P.c2, c3=P.c3, c4=P.c4,
                           offsets=tuple(-o for o in P.offsets),
                           flip_axes=tuple(s < 0 for s in P.signs))
    rob = pk._internal.Robot(km, False)
    flat = np.ascontiguousarray(T.reshape(256, 16))
    ts = []
    for _ in range(15):
        t0 = time.perf_counter()
        for _ in range(20):
            rob.reach(flat, None, None, 1)
        ts.append((time.perf_counter() - t0) / (20 * 256) * 1e9)
    out["py_opw_reach_ns"] = statistics.median(ts)
    ts = []
    for _ in range(5):
        t0 = time.perf_counter()
        for i in range(256):
            rob.inverse(T[i], tuple(data[i, 12:]), None)
        ts.append((time.perf_counter() - t0) / 256 * 1e9)
    out["py_opw_inverse_ns"] = statistics.median(ts)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m kr6gen.ik.opw_bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", choices=["kr6", "random"], default="kr6")
    ap.add_argument("--calls", type=int, default=200000)
    a = ap.parse_args(argv)
    with open("/proc/loadavg") as f:
        load0 = f.read().split()[:3]
    r = run(a.model, a.calls)
    with open("/proc/loadavg") as f:
        load1 = f.read().split()[:3]
    print(f"load average at start / end: {' '.join(load0)} / {' '.join(load1)}")
    for k, v in r.items():
        print(f"{k}: {v:.1f}" if isinstance(v, float) else f"{k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
