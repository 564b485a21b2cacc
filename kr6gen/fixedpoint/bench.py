"""Cost of the fixed-point variant beside f64 and f32 (issue 5, section 6).

For every kernel the fixed variant generates: ns/call on the host (-O2, a
timing loop over 64 in-domain inputs; ik_newton: 64 warm starts, 2 deg off the
joint sample whose FK is the target, to 1 um in at most 30 iterations), instructions/call on the host
(valgrind callgrind, inclusive Ir of the kernel, when valgrind is installed),
and code bytes on Cortex-M4F (arm-none-eabi-gcc -Os, symbol sizes, when the
cross compiler is installed; the float variants with -mfpu=fpv4-sp-d16
-mfloat-abi=hard, where f64 needs software double helpers not counted here).

    python -m kr6gen.fixedpoint.bench [--iters N]
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ..codegen.render import render
from ..codegen.variants import F32, F64
from ..kernels import KernelSet
from .render import build_fixed, fixed_files

NSETS = 64


def _driver(variant: str, fs, ks: KernelSet, rng) -> str:
    ctype = {"f64": "double", "f32": "float", "fixed": "int32_t"}[variant]
    pre = ks.model.prefix + ("x_" if variant == "fixed" else "_")
    lines = ["#include <stdint.h>", "#include <stdio.h>", "#include <stdlib.h>",
             "#include <string.h>", "#include <time.h>", f'#include "{ks.model.prefix}.h"',
             "static volatile int32_t sink_i; static volatile double sink_d;"]
    for fk in fs.kernels:
        ins = [a for a in fk.args if not a.out and a.ctype == "q"]
        if fk.name == "ik_newton":  # warm starts: FK of joint samples, q_init 2 deg off
            from ..symbolic.ik import fk_eq10
            geo = ks.geometry
            qa = next(a for a in fk.args if a.name == "q_init")
            ta = next(a for a in fk.args if a.name == "target")
            qs = rng.uniform(ks.model.lower, ks.model.upper, size=(NSETS, 3))
            q0 = np.clip(qs + np.radians(2.0) * rng.choice([-1.0, 1.0], size=qs.shape),
                         np.array(qa.lo_int) * 2.0 ** -qa.f, np.array(qa.hi_int) * 2.0 ** -qa.f)
            pv = fk_eq10(geo, geo.q_to_t(qs))
            for nm, v, f in (("target", pv, ta.f), ("q_init", q0, qa.f)):
                vi = np.round(v * 2.0 ** f).astype(np.int64)
                vals = ", ".join(str(int(x)) if variant == "fixed" else repr(float(x) * 2.0 ** -f)
                                 for x in vi.ravel())
                lines.append(f"static const {ctype} in_ik_newton_{nm}[{vi.size}] = {{{vals}}};")
            continue
        for a in ins:
            lo, hi = np.array(a.lo_int), np.array(a.hi_int)
            if fk.name == "ik" and a.name == "p":  # reachable targets: FK of joint samples
                from ..symbolic.ik import fk_eq10
                geo = ks.geometry
                qs = rng.uniform(ks.model.lower, ks.model.upper, size=(NSETS, 3))
                pv = fk_eq10(geo, geo.q_to_t(qs))
                v = np.clip(np.round(pv * 2.0 ** a.f).astype(np.int64), lo, hi)
                vals = ", ".join(str(int(x)) if variant == "fixed" else repr(float(x) * 2.0 ** -a.f)
                                 for x in v.ravel())
                lines.append(f"static const {ctype} in_{fk.name}_{a.name}[{v.size}] = {{{vals}}};")
                continue
            v = rng.integers(lo, hi + 1, size=(NSETS, a.size))
            if variant == "fixed":
                vals = ", ".join(str(int(x)) for x in v.ravel())
            else:
                vals = ", ".join(repr(float(x) * 2.0 ** -a.f) for x in v.ravel())
            lines.append(f"static const {ctype} in_{fk.name}_{a.name}[{v.size}] = {{{vals}}};")
    lines.append("static void run(int k, long n) {")
    lines.append("    long i;")
    for idx, fk in enumerate(fs.kernels):
        ins = [a for a in fk.args if not a.out]
        oa = next(a for a in fk.args if a.out)
        if fk.name == "ik_newton":  # to 1 um, at most 30 iterations
            tf = next(a for a in fk.args if a.name == "tol").f
            tol = str(round(1e-6 * 2 ** tf)) if variant == "fixed" else "1e-6"
            sink = "sink_i" if variant == "fixed" else "sink_d"
            lines.append(f"    if (k == {idx}) {{ {ctype} o[3]; int it; for (i = 0; i < n; ++i) "
                         f"{{ (void){pre}ik_newton(in_ik_newton_target + 3 * (i & {NSETS - 1}), "
                         f"in_ik_newton_q_init + 3 * (i & {NSETS - 1}), {tol}, 30, o, &it); "
                         f"{sink} = o[0]; sink_i = it; }} }}")
            continue
        args = ", ".join(f"in_{fk.name}_{a.name} + {a.size} * (i & {NSETS - 1})"
                         if a.ctype == "q" else "0" for a in ins)
        sink = "sink_i" if variant == "fixed" else "sink_d"
        lines.append(f"    if (k == {idx}) {{ {ctype} o[{oa.size}]; for (i = 0; i < n; ++i) "
                     f"{{ (void){pre}{fk.name}({args}, o); {sink} = o[0]; }} }}")
    lines.append("}")
    lines.append("""int main(int argc, char **argv) {
    int k = atoi(argv[1]);
    long n = atol(argv[2]);
    struct timespec t0, t1;
    run(k, n / 10 + 1);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    run(k, n);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    printf("%.3f\\n", ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / (double)n);
    return 0;
}""")
    return "\n".join(lines) + "\n"


def _m4_sizes(src: Path, std: str) -> dict[str, int]:
    cc = shutil.which("arm-none-eabi-gcc")
    if cc is None:
        return {}
    obj = src / "m4.o"
    r = subprocess.run([cc, "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                        "-mfloat-abi=hard", "-Os", f"-std={std}", "-c", str(src / "kr6.c"),
                        "-o", str(obj)], capture_output=True, text=True)
    if r.returncode:
        return {}
    out = subprocess.run(["arm-none-eabi-nm", "-S", "--size-sort", str(obj)],
                         capture_output=True, text=True).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4:
            sizes[parts[3]] = int(parts[1], 16)
    text = subprocess.run(["arm-none-eabi-size", str(obj)], capture_output=True,
                          text=True).stdout.splitlines()[1].split()[0]
    sizes["(total .text)"] = int(text)
    return sizes


def _callgrind(exe: Path, k: int, fn: str, n: int) -> float | None:
    if shutil.which("valgrind") is None:
        return None
    out = exe.parent / f"cg.{k}"
    r = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                        f"--toggle-collect={fn}", str(exe), str(k), str(n)],
                       capture_output=True, text=True)
    if r.returncode:
        return None
    ann = subprocess.run(["callgrind_annotate", str(out)], capture_output=True,
                         text=True).stdout
    m = re.search(r"^\s*([\d,]+)\s+(?:\(\s*[\d.]+%\)\s+)?PROGRAM TOTALS", ann, re.M)
    if not m:
        return None
    total = int(m.group(1).replace(",", ""))
    return total / (n + n // 10 + 1)


def run_bench(ks: KernelSet, iters: int = 200000, progress=None) -> list[dict]:
    fs = build_fixed(ks)
    rng = np.random.default_rng(99)
    tmp = Path(tempfile.mkdtemp(prefix="kr6-bench-"))
    variants = {"f64": (render(ks, F64), "c89"), "f32": (render(ks, F32), "c99"),
                "fixed": ({Path(k).name: v for k, v in fixed_files(ks).items()}, "c99")}
    rows = []
    for name, (files, std) in variants.items():
        d = tmp / name
        d.mkdir()
        for fname, text in files.items():
            (d / fname).write_text(text)
        (d / "bench.c").write_text(_driver(name, fs, ks, np.random.default_rng(99)))
        exe = d / "bench"
        r = subprocess.run(["cc", "-O2", f"-I{d}", str(d / "bench.c"), str(d / "kr6.c"), "-o",
                            str(exe), "-lm"], capture_output=True, text=True)
        if r.returncode:
            raise RuntimeError(r.stderr)
        sizes = _m4_sizes(d, std)
        pre = ks.model.prefix + ("x_" if name == "fixed" else "_")
        for idx, fk in enumerate(fs.kernels):
            ns = float(subprocess.run([str(exe), str(idx), str(iters)], capture_output=True,
                                      text=True).stdout)
            ir = _callgrind(exe, idx, pre + fk.name, 2000)
            # a kernel's body may sit in a static of its own (kr6x_joint_velocity_w_, with
            # the damping's weight, which kr6x_ik_newton also calls): counted with it
            own = sizes.get(pre + fk.name)
            rows.append({"kernel": fk.name, "variant": name, "ns_per_call": ns,
                         "instructions_per_call": ir,
                         "m4_bytes": None if own is None else
                         own + sizes.get(pre + fk.name + "_w_", 0)})
            if progress:
                progress(rows[-1])
        rows.append({"kernel": "(total .text)", "variant": name, "ns_per_call": None,
                     "instructions_per_call": None, "m4_bytes": sizes.get("(total .text)")})
    shutil.rmtree(tmp, ignore_errors=True)
    del rng
    return rows


def format_rows(rows: list[dict]) -> str:
    out = [f"{'kernel':18} {'variant':7} {'ns/call':>9} {'instr/call':>11} {'M4 bytes':>9}"]
    for r in rows:
        ns = "" if r["ns_per_call"] is None else f"{r['ns_per_call']:.1f}"
        ir = "" if r["instructions_per_call"] is None else f"{r['instructions_per_call']:.0f}"
        b = "" if r["m4_bytes"] is None else str(r["m4_bytes"])
        out.append(f"{r['kernel']:18} {r['variant']:7} {ns:>9} {ir:>11} {b:>9}")
    return "\n".join(out)


def main(argv=None) -> int:
    from ..pipeline import build_kernels
    from ..model import load_model

    ap = argparse.ArgumentParser(prog="python -m kr6gen.fixedpoint.bench")
    ap.add_argument("--model")
    ap.add_argument("--iters", type=int, default=200000)
    args = ap.parse_args(argv)
    ks = build_kernels(load_model(args.model))
    print(format_rows(run_bench(ks, args.iters)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
