"""Benchmark of the closed-form six-axis IK kernels (-O2), beside
py-opw-kinematics in the same run:

    python -m kr6gen.ik.opw_bench [--model kr6|random] [--variant f64 f32]
                                  [--calls 2560] [--rounds 801] [--poses 256]
                                  [--against OTHER_ik_opw.c.j2]

ns per call of PREFIX_ik_pose_all (all 8 solutions) and PREFIX_ik_pose (the
nearest) in a C loop over 256 precomputed poses (FK of configurations uniform
in the limits, q_prev 2 deg off the generating q, per joint a random sign),
the kernels in their own translation unit compiled as the project compiles
them (-O2 -ffp-contract=off, C89 for f64, C99 for f32), called through a
pointer (no inlining into the loop), the results summed into a volatile sink;
rounds of `calls` calls, the median of the rounds and their minimum (a round
of 2,560 calls takes well under a millisecond, so on a shared machine some run
with the core to themselves: the minimum is the kernel's own speed, the median
includes whatever else the machine runs).  The poses repeat, so the branch
predictor learns them; --poses 4096 makes that harder.  With --against, the same kernels rendered from
another version of templates/ik_opw.c.j2 (for instance
`git show main:templates/ik_opw.c.j2 > /tmp/before.j2`) are linked into the
same program under another prefix and timed in the same rounds, interleaved,
so that both see the same load.  Instructions per call: callgrind with
--toggle-collect on the kernel (its helpers included), over one pass of 2,560
calls.  Beside them, py-opw-kinematics' Robot.reach on the same poses (all 8
branches per pose, one thread, a batch of 256 poses per call: the Python
call's cost spread over them) and its inverse (one pose per call, ranked by
q_prev), through Python; and the textbook closed form in C with libm (TEXTBOOK,
below: what the usual implementations compute), compiled into one program with
the f64 all-8 kernel and timed in interleaved rounds, its rows checked against
the kernel's solutions.  Also the operations the template writes
(kr6gen.codegen.render.source_ops)."""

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
from ..codegen.variants import F32, F64
from . import opw
from . import opw_check as oc

VARIANTS = {"f64": F64, "f32": F32}

DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
{includes}
#define NP {np}
typedef {T} real;
extern real poses[NP][18];
typedef int (*all_fn)(const real *, const real *, const real *, real *, int *);
typedef int (*near_fn)(const real *, const real *, const real *, real *);
static all_fn ALL[] = {{{alls}}};
static near_fn NEAR[] = {{{nears}}};
#define NK {nk}
static double now(void) {{ struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }}
static volatile double sink = 0.0;
/* each kernel's rounds go on through the poses where its last round stopped */
static long pos_all[NK], pos_near[NK];
static void run_all(int s, long n) {{ long it; int i, st[8]; real q[48]; all_fn f = ALL[s];
    for (it = 0; it < n; ++it) {{ i = (int)((pos_all[s] + it) & (NP - 1));
        sink += f(poses[i], poses[i] + 9, poses[i] + 12, q, st) + q[0] + q[47] + st[3]; }}
    pos_all[s] += n; }}
static void run_near(int s, long n) {{ long it; int i; real q[6]; near_fn f = NEAR[s];
    for (it = 0; it < n; ++it) {{ i = (int)((pos_near[s] + it) & (NP - 1));
        sink += f(poses[i], poses[i] + 9, poses[i] + 12, q) + q[5]; }}
    pos_near[s] += n; }}
/* bench N ROUNDS: after ROUNDS / 4 rounds untimed, the timings, a line per round
 * (all, nearest per kernel set);
 * bench N 1 K: only kernel K (2 s: all of set s, 2 s + 1: its nearest), untimed */
int main(int argc, char **argv)
{{
    long n = argc > 1 ? atol(argv[1]) : 200000;
    int rounds = argc > 2 ? atoi(argv[2]) : 15, r, s;
    if (argc > 3) {{
        int k = atoi(argv[3]);
        if (k % 2 == 0) run_all(k / 2, n); else run_near(k / 2, n);
        return 0;
    }}
    for (r = 0; r < rounds / 4; ++r) {{ /* warm-up: caches, predictors, clock */
        for (s = 0; s < NK; ++s) {{
            run_all(s, n);
            run_near(s, n);
        }}
    }}
    for (r = 0; r < rounds; ++r) {{
        for (s = 0; s < NK; ++s) {{
            double t0 = now(), t1, t2;
            run_all(s, n);
            t1 = now();
            run_near(s, n);
            t2 = now();
            printf("%.3f %.3f ", (t1 - t0) / n * 1e9, (t2 - t1) / n * 1e9);
        }}
        printf("\n");
    }}
    return 0;
}}
"""


# The textbook closed form, as the usual implementations write it (Brandstotter,
# Angerer, Hofbaur 2014, eqs. for theta_1..theta_6): libm's atan2, acos, sqrt, sin
# and cos, the seven parameters read at run time, all 8 branches, no joint limits,
# no choice among the 2 pi equivalents, no singular case; a branch that does not
# exist comes out NaN.  A baseline only: kr6gen never generates it.  theta_j =
# sign_j q_j + offset_j (kr6gen/ik/opw.py), so q_j = sign_j (theta_j - offset_j).
TEXTBOOK = r"""
#include <math.h>
typedef struct {{ double a1, a2, b, c1, c2, c3, c4, off[6], sgn[6]; }} tb_params;
static const tb_params tb_P = {{ {params} }};
int tb_ik_pose_all(const double *R, const double *p, const double *q_prev, double *q, int *st)
{{
    const tb_params *P = &tb_P;
    const double pi = 3.14159265358979323846;
    double cx = p[0] - P->c4 * R[2], cy = p[1] - P->c4 * R[5], cz = p[2] - P->c4 * R[8];
    double nx1 = sqrt(cx * cx + cy * cy - P->b * P->b) - P->a1, zc = cz - P->c1;
    double s1_2 = nx1 * nx1 + zc * zc;
    double s2_2 = (nx1 + 2.0 * P->a1) * (nx1 + 2.0 * P->a1) + zc * zc;
    double k_2 = P->a2 * P->a2 + P->c3 * P->c3, c2_2 = P->c2 * P->c2;
    double s1 = sqrt(s1_2), s2 = sqrt(s2_2), k = sqrt(k_2);
    double az = atan2(cy, cx), ab = atan2(P->b, nx1 + P->a1);
    double A = acos((s1_2 + c2_2 - k_2) / (2.0 * s1 * P->c2)), B = atan2(nx1, zc);
    double C = acos((s2_2 + c2_2 - k_2) / (2.0 * s2 * P->c2)), D = atan2(nx1 + 2.0 * P->a1, zc);
    double E = acos((s1_2 - c2_2 - k_2) / (2.0 * P->c2 * k));
    double F = acos((s2_2 - c2_2 - k_2) / (2.0 * P->c2 * k)), ph = atan2(P->a2, P->c3);
    double t1[4], t2[4], t3[4];
    int i, j;
    (void)q_prev;
    t1[0] = t1[1] = az - ab;
    t1[2] = t1[3] = az + ab - pi;
    t2[0] = -A + B; t2[1] = A + B; t2[2] = -C - D; t2[3] = C - D;
    t3[0] = E - ph; t3[1] = -E - ph; t3[2] = F - ph; t3[3] = -F - ph;
    for (i = 0; i < 4; ++i) {{
        double sn1 = sin(t1[i]), cs1 = cos(t1[i]), s23 = sin(t2[i] + t3[i]), c23 = cos(t2[i] + t3[i]);
        double m = R[2] * s23 * cs1 + R[5] * s23 * sn1 + R[8] * c23;
        double t4 = atan2(R[5] * cs1 - R[2] * sn1, R[2] * c23 * cs1 + R[5] * c23 * sn1 - R[8] * s23);
        double t5 = atan2(sqrt(1.0 - m * m), m);
        double t6 = atan2(R[1] * s23 * cs1 + R[4] * s23 * sn1 + R[7] * c23,
                          -R[0] * s23 * cs1 - R[3] * s23 * sn1 - R[6] * c23);
        double th[2][6];
        th[0][0] = th[1][0] = t1[i];
        th[0][1] = th[1][1] = t2[i];
        th[0][2] = th[1][2] = t3[i];
        th[0][3] = t4; th[1][3] = t4 + pi;
        th[0][4] = t5; th[1][4] = -t5;
        th[0][5] = t6; th[1][5] = t6 - pi;
        for (j = 0; j < 6; ++j) {{
            q[6 * i + j] = P->sgn[j] * (th[0][j] - P->off[j]);
            q[6 * (i + 4) + j] = P->sgn[j] * (th[1][j] - P->off[j]);
        }}
        st[i] = st[i + 4] = 0;
    }}
    return 8;
}}
"""

TB_DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "opw.h"
#define NP {np}
extern double poses[NP][18];
int tb_ik_pose_all(const double *R, const double *p, const double *q_prev, double *q, int *st);
typedef int (*all_fn)(const double *, const double *, const double *, double *, int *);
static all_fn ALL[2] = {{opw_ik_pose_all, tb_ik_pose_all}};
static double now(void) {{ struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }}
static volatile double sink = 0.0;
static long pos[2];
static void run(int s, long n) {{ long it; int i, st[8]; double q[48]; all_fn f = ALL[s];
    for (it = 0; it < n; ++it) {{ i = (int)((pos[s] + it) & (NP - 1));
        sink += f(poses[i], poses[i] + 9, poses[i] + 12, q, st) + q[0] + q[47] + st[3]; }}
    pos[s] += n; }}
/* tb N ROUNDS: the two kernels' rounds interleaved, "ns_kr6gen ns_textbook" a line;
 * tb dump: every pose's 8 solutions of both, "k s i q0..q5" (s = 0 kr6gen with
 * status, 1 the textbook) */
int main(int argc, char **argv)
{{
    int r, s;
    if (argc > 1 && argv[1][0] == 'd') {{
        int i, k, j, st[8];
        double q[48];
        for (k = 0; k < NP; ++k) {{
            for (s = 0; s < 2; ++s) {{
                ALL[s](poses[k], poses[k] + 9, poses[k] + 12, q, st);
                for (i = 0; i < 8; ++i) {{
                    printf("%d %d %d", k, s, st[i]);
                    for (j = 0; j < 6; ++j) printf(" %.17g", q[6 * i + j]);
                    printf("\n");
                }}
            }}
        }}
        return 0;
    }}
    {{
        long n = atol(argv[1]);
        int rounds = atoi(argv[2]);
        for (r = 0; r < rounds / 4; ++r) for (s = 0; s < 2; ++s) run(s, n);
        for (r = 0; r < rounds; ++r) {{
            for (s = 0; s < 2; ++s) {{
                double t0 = now();
                run(s, n);
                printf("%.3f ", (now() - t0) / n * 1e9);
            }}
            printf("\n");
        }}
    }}
    return 0;
}}
"""


def textbook(P, lo, hi, vm, data, calls: int = 2560, rounds: int = 401) -> dict:
    """The f64 kernel's all-8 (the arm's OPWParams P, limits lo, hi and speed
    limits vm, rendered standalone) beside TEXTBOOK in one program, their rounds
    interleaved: textbook_ns, kr6gen_all_ns (medians), their ratio, and the
    agreement on `data`'s poses: the textbook's rows that are not NaN, and how
    many of them are one of the kernel's returned solutions (modulo 2 pi, 1e-9
    rad).  {"textbook": reason} for an arm with a base or tool transform (the
    textbook has none)."""
    if not (P.base_identity and P.tool_identity):
        return {"textbook": "skipped: the arm has a base or tool transform"}
    vals = [P.a1, P.a2, P.b, P.c1, P.c2, P.c3, P.c4]
    params = ", ".join(repr(float(x)) for x in vals)
    params += ", {" + ", ".join(repr(float(o)) for o in P.offsets) + "}"
    params += ", {" + ", ".join(repr(float(s)) for s in P.signs) + "}"
    with tempfile.TemporaryDirectory(prefix="kr6gen-opw-textbook-") as d:
        d = Path(d)
        files = opw._render_standalone(P, lo, hi, vm, F64, "opw", None, None)
        for n, t in files.items():
            (d / n).write_text(t)
        (d / "tb.c").write_text(TEXTBOOK.format(params=params))
        (d / "main.c").write_text(TB_DRIVER.format(np=len(data)))
        objs = []
        for src, std in (("opw.c", F64.std), ("tb.c", "c99")):
            obj = d / (src + ".o")
            subprocess.run(["cc", "-O2", "-ffp-contract=off", f"-std={std}", "-c", str(d / src),
                            "-o", str(obj)], check=True)
            objs.append(str(obj))
        exe, vals = _link_and_time(d, objs, data, F64, "tb", calls, rounds)
        dump = subprocess.run([str(exe), "dump"], capture_output=True, text=True, check=True)
    out = {"kr6gen_all_ns": statistics.median(v[0] for v in vals),
           "textbook_ns": statistics.median(v[1] for v in vals)}
    out["textbook_over_kr6gen"] = out["textbook_ns"] / out["kr6gen_all_ns"]
    ours: dict = {}
    theirs: dict = {}
    for line in dump.stdout.split("\n"):
        if not line.strip():
            continue
        f = line.split()
        k, s, st = int(f[0]), int(f[1]), int(f[2])
        q = np.array([float(x) for x in f[3:]])
        if s == 0 and st >= 0:
            ours.setdefault(k, []).append(q)
        elif s == 1 and np.all(np.isfinite(q)):
            theirs.setdefault(k, []).append(q)

    def near(a, b):
        dq = a - b
        return float(np.max(np.abs(dq - 2 * np.pi * np.round(dq / (2 * np.pi))))) <= 1e-9

    out["textbook_rows"] = 8 * len(data)
    out["textbook_finite_rows"] = sum(len(v) for v in theirs.values())
    out["textbook_rows_matched"] = sum(1 for k, v in theirs.items() for r in v
                                       if any(near(r, o) for o in ours.get(k, [])))
    return out


def _poses(K, rng, n: int = 256) -> tuple[np.ndarray, np.ndarray]:
    Q = rng.uniform(K.lo, K.hi, size=(n, 6))
    T = K.fk.batch(Q)
    qp = Q + np.radians(2.0) * rng.choice([-1.0, 1.0], size=Q.shape)
    return np.hstack([T[:, :3, :3].reshape(n, 9), T[:, :3, 3], qp]), T


def _link_and_time(d: Path, objs: list, data, variant, exe_name: str, calls: int,
                   rounds: int) -> tuple[Path, list]:
    """poses.c from data (rounded to the variant), the program d/exe_name linked from
    d/main.c, poses.c and objs, and its timing rounds: (exe, one list of ns per line)."""
    rows = ",\n".join("{" + ", ".join(repr(float(variant.round(x))) for x in row) + "}"
                      for row in data)
    (d / "poses.c").write_text(f"{variant.ctype} poses[{len(data)}][18] = {{\n{rows}\n}};\n")
    exe = d / exe_name
    subprocess.run(["cc", "-O2", "-std=c99", str(d / "main.c"), str(d / "poses.c"), *objs,
                    "-o", str(exe), "-lm"], check=True)
    r = subprocess.run([str(exe), str(calls), str(rounds)], capture_output=True, text=True,
                       check=True)
    return exe, [[float(x) for x in line.split()] for line in r.stdout.split("\n") if line.strip()]


def _instructions(exe: Path, d: Path, k: int, fn: str, calls: int = 2560) -> float:
    """Instructions per call of kernel k (named fn) under callgrind, its callees
    included."""
    cg = d / f"cg{k}.out"
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={cg}",
                    f"--toggle-collect={fn}", str(exe), str(calls), "1", str(k)],
                   capture_output=True, check=True)
    for line in cg.read_text().splitlines():
        if line.startswith("totals:") or line.startswith("summary:"):
            return int(line.split()[1]) / calls
    raise RuntimeError("no totals in callgrind's output")


def time_kernels(K, lo, hi, vm, variant, data, calls: int, rounds: int,
                 against: str | None = None) -> dict:
    """{"this": {...}, "against": {...}}: all_ns, nearest_ns (medians over the
    rounds), all_ns_min, nearest_ns_min (their minima), all_instr, nearest_instr (callgrind, where valgrind is installed)
    and ops_written, for the template in templates/ and for `against` (the text
    of another version of it)."""
    sets = [("this", "opw", None, None)]
    if against is not None:
        sets.append(("against", "old", against, {"finite", "finite_n", "wrap"}))
    out: dict = {}
    with tempfile.TemporaryDirectory(prefix="kr6gen-opw-bench-") as d:
        d = Path(d)
        objs = []
        for name, prefix, text, uses in sets:
            files = opw._render_standalone(K.params, lo, hi, vm, variant, prefix, text, uses)
            for n, t in files.items():
                (d / n).write_text(t)
            out[name] = {"ops_written": source_ops(files[f"{prefix}.c"])}
            obj = d / f"{prefix}.o"
            subprocess.run(["cc", "-O2", "-ffp-contract=off", f"-std={variant.std}", "-c",
                            str(d / f"{prefix}.c"), "-o", str(obj)], check=True)
            objs.append(str(obj))
        prefixes = [s[1] for s in sets]
        (d / "main.c").write_text(DRIVER.format(
            T=variant.ctype, nk=len(sets), np=len(data),
            includes="\n".join(f'#include "{p}.h"' for p in prefixes),
            alls=", ".join(f"{p}_ik_pose_all" for p in prefixes),
            nears=", ".join(f"{p}_ik_pose" for p in prefixes)))
        exe, vals = _link_and_time(d, objs, data, variant, "bench", calls, rounds)
        for s, (name, prefix, _, _) in enumerate(sets):
            out[name]["all_ns"] = statistics.median(v[2 * s] for v in vals)
            out[name]["nearest_ns"] = statistics.median(v[2 * s + 1] for v in vals)
            out[name]["all_ns_min"] = min(v[2 * s] for v in vals)
            out[name]["nearest_ns_min"] = min(v[2 * s + 1] for v in vals)
            if shutil.which("valgrind"):
                out[name]["all_instr"] = _instructions(exe, d, 2 * s, f"{prefix}_ik_pose_all")
                out[name]["nearest_instr"] = _instructions(exe, d, 2 * s + 1, f"{prefix}_ik_pose")
    return out


def py_opw(K, data, T) -> dict:
    """py-opw-kinematics on the same poses: reach (all branches, batches of 256)
    and inverse (one pose, ranked by q_prev), ns per pose."""
    try:
        import py_opw_kinematics as pk
    except ImportError:
        return {"py_opw": "not installed (pip install py-opw-kinematics)"}
    P = K.params
    if not (P.base_identity and P.tool_identity):
        return {"py_opw": "skipped: the arm has a base or tool transform"}
    km = pk.KinematicModel(a1=P.a1, a2=P.a2, b=P.b, c1=P.c1, c2=P.c2, c3=P.c3, c4=P.c4,
                           offsets=tuple(-o for o in P.offsets),
                           flip_axes=tuple(s < 0 for s in P.signs))
    rob = pk._internal.Robot(km, False)
    T = T[:256]
    flat = np.ascontiguousarray(T.reshape(256, 16))
    out = {}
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


def run(model: str = "kr6", calls: int = 2560, seed: int = 1, variants=("f64",),
        rounds: int = 801, against: str | None = None, poses: int = 256) -> dict:
    """The figures for one arm: per variant name, time_kernels' dict; at the top
    level, f64's figures under the keys all_ns, nearest_ns, all_instr,
    nearest_instr, ops_written, and py-opw-kinematics' (py_opw_reach_ns,
    py_opw_inverse_ns)."""
    rng = np.random.default_rng(seed)
    if model == "kr6":
        ch, lo, hi, vm = oc.kr6_6axis()
    else:
        ch, _ = oc.random_member(rng)
        lo, hi, vm = oc.random_limits(rng)
    out: dict = {"model": model}
    data = T = None
    for name in variants:
        K = oc.Kernel(ch, lo, hi, vm, VARIANTS[name])
        if data is None:
            data, T = _poses(K, rng, poses)
        out[name] = time_kernels(K, lo, hi, vm, VARIANTS[name], data, calls, rounds, against)
    if "f64" in out:
        f = out["f64"]["this"]
        out.update(f)
        if "all_instr" in f:  # the figure the earlier version of this bench printed
            out["both_instr_per_call_pair"] = f["all_instr"] + f["nearest_instr"]
    out.update(py_opw(K, data, T))
    if "f64" in out:
        out.update(textbook(K.params, lo, hi, vm, data, calls, min(rounds, 401)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m kr6gen.ik.opw_bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", choices=["kr6", "random"], default="kr6")
    ap.add_argument("--variant", nargs="+", choices=sorted(VARIANTS), default=["f64", "f32"])
    ap.add_argument("--calls", type=int, default=2560, help="calls per round")
    ap.add_argument("--rounds", type=int, default=801)
    ap.add_argument("--poses", type=int, default=256, help="distinct poses (a power of 2)")
    ap.add_argument("--against", metavar="TEMPLATE",
                    help="another version of templates/ik_opw.c.j2, timed in the same run")
    a = ap.parse_args(argv)
    against = Path(a.against).read_text() if a.against else None
    with open("/proc/loadavg") as f:
        load0 = f.read().split()[:3]
    if a.poses < 256 or a.poses & (a.poses - 1):
        ap.error("--poses: a power of 2, at least 256")
    r = run(a.model, a.calls, variants=tuple(a.variant), rounds=a.rounds, against=against,
            poses=a.poses)
    with open("/proc/loadavg") as f:
        load1 = f.read().split()[:3]
    print(f"model: {r['model']}, {a.poses} poses, {a.rounds} rounds of {a.calls} calls; "
          f"load average at start / end: {' '.join(load0)} / {' '.join(load1)}")
    cols = ("all_ns", "all_ns_min", "nearest_ns", "nearest_ns_min", "all_instr", "nearest_instr")
    print(f"{'variant':8} {'template':9} " + " ".join(f"{c:>14}" for c in cols))
    for name in a.variant:
        for which, fig in r[name].items():
            label = "templates" if which == "this" else "against"
            print(f"{name:8} {label:9} " + " ".join(
                f"{fig[c]:14.1f}" if c in fig else f"{'-':>14}" for c in cols))
    for name in a.variant:
        for which, fig in r[name].items():
            print(f"ops written ({name}, {'templates' if which == 'this' else 'against'}): "
                  f"{fig['ops_written']}")
    if "textbook_ns" in r:
        print(f"textbook closed form (libm), one program with the f64 kernel: "
              f"{r['textbook_ns']:.1f} ns against {r['kr6gen_all_ns']:.1f} ns "
              f"({r['textbook_over_kr6gen']:.2f}x); rows not NaN {r['textbook_finite_rows']} of "
              f"{r['textbook_rows']}, of them one of ours: {r['textbook_rows_matched']}")
    elif "textbook" in r:
        print(f"textbook: {r['textbook']}")
    for k in ("py_opw_reach_ns", "py_opw_inverse_ns", "py_opw"):
        if k in r:
            print(f"{k}: {r[k]:.1f}" if isinstance(r[k], float) else f"{k}: {r[k]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
