"""Instructions per call on the Cortex-M4F, the firmware target: the generated
expression kernels of any arm, the closed-form pose IK of a six-axis arm (its
targets made on the target by the arm's fk_pose), and the trig floors (the
kernels' table sin/cos against newlib's sinf/cosf, sin/cos), cross-compiled
with arm-none-eabi-gcc and run on qemu's mps2-an386 with -icount shift=0.

With -icount shift=0 qemu advances its virtual clock by 1 ns per executed
instruction, and the SysTick timer (processor clock, 25 MHz on mps2-an386)
counts that clock: one tick is 40 instructions, and a loop of N calls is read
to 40/N instructions. These are instruction counts, exactly repeatable, not
cycles: the M4F's loads, branches and (for f64) the soft-float calls cost more
than one cycle each. The loop's own cost is the `loop` row.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
CALLS = 2048  # per kernel; 64 input sets cycled
TICK_INSNS = 40  # SysTick at mps2-an386's 25 MHz system clock, qemu's 1 ns per instruction


def unavailable(repo: Path) -> str | None:
    for tool, pkg in (("arm-none-eabi-gcc", "gcc-arm-none-eabi, libnewlib-arm-none-eabi"),
                      ("qemu-system-arm", "qemu-system-arm")):
        if shutil.which(tool) is None:
            return f"{tool} not found (Debian package {pkg})"
    lib = subprocess.run(["arm-none-eabi-gcc", *CPU, "-print-file-name=librdimon.a"],
                         capture_output=True, text=True).stdout.strip()
    if not Path(lib).is_file():
        return "newlib's librdimon.a not found (Debian package libnewlib-arm-none-eabi)"
    for f in ("startup.c", "mps2_an386.ld"):
        if not (repo / "c_tests" / "arm" / f).is_file():
            return f"c_tests/arm/{f} missing (needs a kr6gen checkout)"
    return None


_PROTO = re.compile(r"^void (\w+)\(([^;]*)\);$", re.M)


def _kernels(header: str, ctype: str, n: int):
    """(name, inputs, n_out) of the header's expression kernels: const arrays of
    q, qd, qdd (n joints) in, one array out."""
    out = []
    for name, params in _PROTO.findall(header):
        ps = [p.strip() for p in params.split(",")]
        ins = []
        for p in ps[:-1]:
            m = re.fullmatch(rf"const {ctype} (q|qd|qdd)\[{n}\]", p)
            if not m:
                break
            ins.append(m.group(1))
        else:
            m = re.fullmatch(rf"{ctype} \w+\[(\d+)\]", ps[-1])
            if m and ins:
                out.append((name, ins, int(m.group(1))))
    return out


def pose_ik(header: str, ctype: str, prefix: str) -> list[str]:
    """The closed-form pose IK kernels the header declares (a six-axis arm of the
    ortho-parallel family: ik_pose_all, ik_pose) where it also has fk_pose, which
    makes their targets."""
    if f"void {prefix}_fk_pose(const {ctype} q[6], {ctype} T[12]);" not in header:
        return []
    sig = {"ik_pose_all": f"const {ctype} q_prev[6], {ctype} q[48], int status[8]);",
           "ik_pose": f"const {ctype} q_prev[6], {ctype} q[6]);"}
    return [k for k, s in sig.items()
            if f"int {prefix}_{k}(const {ctype} R[9], const {ctype} p[3], {s}" in header]


def driver_source(kernels, floors, ctype: str, prefix: str, n: int,
                  pose_kernels: list[str] = ()) -> str:
    f = "f" if ctype == "float" else ""
    # the output buffer: the largest kernel output (an n^3 Coriolis tensor) or floor
    size = max([64] + [k for _, _, k in kernels] + [2 * k for _, k in floors])
    L = ["/* written by kr6gen/benchmarks/m4f.py: instructions per call on qemu */",
         "#include <stdio.h>", "#include <stdint.h>", f'#include "{prefix}.h"', "",
         "#define SYST_CSR (*(volatile uint32_t *)0xE000E010)",
         "#define SYST_RVR (*(volatile uint32_t *)0xE000E014)",
         "#define SYST_CVR (*(volatile uint32_t *)0xE000E018)",
         f"volatile {ctype} sink;",
         f"static {ctype} Q[64][{n}], QD[64][{n}], QDD[64][{n}];",
         "static uint32_t lcg = 12345u;",
         f"static {ctype} uni({ctype} lo, {ctype} hi)",
         "{",
         "    lcg = lcg * 1664525u + 1013904223u;",
         f"    return lo + (hi - lo) * ({ctype})(lcg >> 8) * ({ctype})(1.0 / 16777216.0);",
         "}"]
    L += [f"void {fn}(const {ctype} q[{n}], {ctype} out[{k}]);" for fn, k in floors]
    L += [f"#define N {CALLS}L",
          "#define TIME(name, body) do { uint32_t t0, t1; long i; " + ctype + " acc = 0; \\",
          "    t0 = SYST_CVR; for (i = 0; i < N; ++i) { int j = (int)(i & 63); body; } \\",
          "    t1 = SYST_CVR; sink = acc; \\",
          "    printf(\"I %s %lu\\n\", name, (unsigned long)((t0 - t1) & 0xFFFFFFu)); \\",
          "} while (0)",
          "int main(void)", "{", f"    static {ctype} o[{size}];", "    int i;",
          "    SYST_RVR = 0xFFFFFFu;", "    SYST_CVR = 0u;", "    SYST_CSR = 5u;",
          "    for (i = 0; i < 64; ++i) {",
          "        int k;",
          f"        for (k = 0; k < {n}; ++k) {{",
          f"            Q[i][k] = uni(-2.6{f}, 2.6{f});",
          f"            QD[i][k] = uni(-2{'.0' + f if f else '.0'}, 2.0{f});",
          f"            QDD[i][k] = uni(-5.0{f}, 5.0{f});",
          "        }", "    }",
          '    TIME("loop", acc += Q[j][0]);']
    if pose_kernels:
        # targets: the arm's own FK (R and p of fk_pose's [R | p]) at q uniform in
        # its joint limits (the header's Qk_MIN, Qk_MAX), q_prev 0.05 rad off, so the
        # closed form runs on reachable poses
        P = prefix.upper()
        L[L.index("int main(void)"):L.index("int main(void)")] = [
            f"static {ctype} RR[64][9], PP[64][3], QP[64][6];", "static int stt[8];", ""]
        L += ["    for (i = 0; i < 64; ++i) {", f"        {ctype} T[12], qt[6];", "        int k;",
              *[f"        qt[{k}] = uni({P}_Q{k}_MIN, {P}_Q{k}_MAX);" for k in range(6)],
              f"        {prefix}_fk_pose(qt, T);",
              "        for (k = 0; k < 3; ++k) {",
              "            RR[i][3 * k] = T[4 * k];",
              "            RR[i][3 * k + 1] = T[4 * k + 1];",
              "            RR[i][3 * k + 2] = T[4 * k + 2];",
              "            PP[i][k] = T[4 * k + 3];",
              "        }",
              f"        for (k = 0; k < 6; ++k) QP[i][k] = qt[k] + ({ctype})0.05;", "    }"]
        for k in pose_kernels:
            extra = ", stt" if k == "ik_pose_all" else ""
            L.append(f'    TIME("{k}", acc += ({ctype}){prefix}_{k}(RR[j], PP[j], QP[j], o{extra}) '
                     '+ o[0]);')
    arr = {"q": "Q[j]", "qd": "QD[j]", "qdd": "QDD[j]"}
    for name, ins, _ in kernels:
        short = name[len(prefix) + 1:]
        L.append(f'    TIME("{short}", {name}({", ".join(arr[a] for a in ins)}, o); acc += o[0]);')
    for fn, _ in floors:
        short = fn.split("_floor_", 1)[1].split("_", 1)[1]
        L.append(f'    TIME("floor/{short}", {fn}(Q[j], o); acc += o[0]);')
    L += ["    return 0;", "}", ""]
    return "\n".join(L)


def measure(repo: Path, generated: Path, build: Path, floor_specs, n: int,
            variants=("f32", "f64"), timeout: int = 300, prefix: str = "kr6") -> dict:
    """{"available", "reason", "qemu", "results": {variant: {name: instructions}}}:
    the expression kernels of generated/<variant>/<prefix>.{c,h} (an arm of n
    joints) and the trig floors of floor_specs."""
    from .baselines import floor_name, floor_source, has_table

    why = unavailable(repo)
    if why:
        return {"available": False, "reason": why}
    qemu = subprocess.run(["qemu-system-arm", "--version"], capture_output=True,
                          text=True).stdout.splitlines()[0]
    gcc = subprocess.run(["arm-none-eabi-gcc", "--version"], capture_output=True,
                         text=True).stdout.splitlines()[0]
    res: dict = {"available": True, "reason": "", "qemu": qemu, "cc": gcc,
                 "flags": CPU + ["-O2", "-ffp-contract=off"], "results": {}}
    arm = repo / "c_tests" / "arm"
    for v in variants:
        src_dir = generated / v
        if not (src_dir / f"{prefix}.c").is_file():
            continue
        ctype = "double" if v == "f64" else "float"
        std = "c89" if v == "f64" else "c99"
        d = build / f"m4f-{v}"
        if d.exists():
            shutil.rmtree(d)
        d.mkdir(parents=True)
        kernels = _kernels((src_dir / f"{prefix}.h").read_text(), ctype, n)
        specs = list(floor_specs)
        table = has_table((src_dir / f"{prefix}.c").read_text(), prefix)
        (d / "floor.c").write_text(floor_source(v, ctype, specs, n, table=table))
        floors = []
        for spec in specs:
            nm = floor_name(spec)
            floors += [(f"bench_floor_{v}_{nm}", len(spec))]
            if table:
                floors += [(f"bench_floor_{v}_libm_{nm}", len(spec))]
        poses = pose_ik((src_dir / f"{prefix}.h").read_text(), ctype, prefix)
        (d / "driver.c").write_text(driver_source(kernels, floors, ctype, prefix, n, poses))
        cc = ["arm-none-eabi-gcc", *CPU, "-O2", "-ffp-contract=off"]
        try:
            for src, obj, s in ((arm / "startup.c", "startup.o", "c99"),
                                (src_dir / f"{prefix}.c", "kernels.o", std),
                                (d / "floor.c", "floor.o", "c99"),
                                (d / "driver.c", "driver.o", "c99")):
                subprocess.run([*cc, f"-std={s}", "-I", str(src_dir), "-c", str(src), "-o",
                                str(d / obj)], check=True, capture_output=True, text=True)
            elf = d / "m4f.elf"
            subprocess.run([*cc, "-T", str(arm / "mps2_an386.ld"), "-nostartfiles",
                            "--specs=rdimon.specs", "-Wl,--gc-sections",
                            *[str(d / o) for o in ("startup.o", "driver.o", "kernels.o",
                                                   "floor.o")],
                            "-lm", "-o", str(elf)], check=True, capture_output=True, text=True)
            run = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nographic",
                                  "-monitor", "none", "-serial", "none", "-icount", "shift=0",
                                  "-semihosting-config", "enable=on,target=native",
                                  "-kernel", str(elf)], capture_output=True, text=True,
                                 timeout=timeout, check=True)
        except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as e:
            err = getattr(e, "stderr", None) or b""
            if isinstance(err, bytes):  # TimeoutExpired keeps bytes even with text=True
                err = err.decode(errors="replace")
            res["results"][v] = {"error": f"{e}: {err[-400:]}"}
            continue
        vals = {}
        for line in run.stdout.splitlines():
            if line.startswith("I "):
                _, name, ticks = line.split()
                if int(ticks) >= 0xFFFFFF:  # the 24-bit SysTick would have wrapped
                    res["results"][v] = {"error": f"{name}: SysTick wrapped; lower CALLS"}
                    break
                vals[name] = int(ticks) * TICK_INSNS / CALLS
        else:
            res["results"][v] = vals
        res["calls_per_item"] = CALLS
    return res
