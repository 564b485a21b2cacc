#!/usr/bin/env python3
"""Per-kernel code size and stack table of the Cortex-M4F build -> SIZES.md.

Reads what `make -C c_tests sizes` built under BUILD/arm/<variant>/:
  kernels.o, kernels-Os.o   the kernels at -O2 and -Os, -ffunction-sections:
                    the size of a function is the size of its own .text section
  kernels.su, .ci   -fstack-usage and -fcallgraph-info=su of the -O2 build:
                    each function's own frame and its calls
  kernels_only.elf  every kernel linked with newlib's libm: the frames and
                    calls of the library functions, from the disassembly

Worst-case stack of a kernel = its own frame + the deepest chain of callees.
Frames of kernel functions come from the .su files (the compiler's numbers);
frames of library functions are the sum of every push, vpush and sp
decrement in their disassembly (an upper bound: each runs at most once per
call, none sits in a loop). The two are cross-checked on the kernels.
"""

from __future__ import annotations

import argparse
import re
import subprocess
from pathlib import Path

OBJDUMP = "arm-none-eabi-objdump"
SIZE = "arm-none-eabi-size"
CC = "arm-none-eabi-gcc"
FLAGS = ("-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -ffp-contract=off "
         "-ffunction-sections -fstack-usage -fcallgraph-info=su")


def run(*cmd) -> str:
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def section_sizes(obj: Path) -> dict[str, int]:
    out = {}
    for line in run(SIZE, "-A", str(obj)).splitlines():
        m = re.match(r"\.text\.(\S+)\s+(\d+)", line)
        if m:
            out[m[1]] = int(m[2])
    return out


def rodata_size(obj: Path) -> int:
    """Bytes of read-only data (the sin/cos table and the constants gcc did not fold
    into instructions): flash beside the code."""
    return sum(int(m[1]) for line in run(SIZE, "-A", str(obj)).splitlines()
               if (m := re.match(r"\.rodata\S*\s+(\d+)", line)))


def stack_usage(su: Path) -> dict[str, tuple[int, str]]:
    out = {}
    for line in su.read_text().splitlines():
        loc, size, kind = line.rsplit("\t", 2)
        out[loc.rsplit(":", 1)[1]] = (int(size), kind)
    return out


def callgraph(ci: Path) -> dict[str, set[str]]:
    """caller -> callees, by function name, from a -fcallgraph-info file."""
    titles = {}
    edges: dict[str, set[str]] = {}
    text = ci.read_text()
    for m in re.finditer(r'node: \{ title: "([^"]+)"', text):
        titles[m[1]] = m[1].rsplit(":", 1)[-1]
    for m in re.finditer(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"', text):
        src, dst = titles.get(m[1], m[1]), titles.get(m[2], m[2])
        edges.setdefault(src, set()).add(dst)
    return edges


def _reglist_bytes(regs: str) -> int:
    n = 0
    for part in regs.split(","):
        part = part.strip()
        m = re.fullmatch(r"([rsd])(\d+)-[rsd](\d+)", part)
        if m:
            k = int(m[3]) - int(m[2]) + 1
            n += k * (8 if m[1] == "d" else 4)
        elif part.startswith("d"):
            n += 8
        elif part:
            n += 4
    return n


def image_functions(elf: Path) -> tuple[dict[str, int], dict[str, set[str]], set[str]]:
    """Frames (bytes), calls, and functions with indirect calls, from the disassembly."""
    frames: dict[str, int] = {}
    calls: dict[str, set[str]] = {}
    targets: dict[str, set[int]] = {}
    indirect: set[str] = set()
    at: dict[int, str] = {}  # address -> the name objdump heads the function with
    alias = ALIASES
    cur = None
    for line in run(OBJDUMP, "-d", "--no-show-raw-insn", str(elf)).splitlines():
        m = re.match(r"^([0-9a-f]+) <([^>]+)>:$", line)
        if m:
            cur = m[2]
            at[int(m[1], 16)] = cur
            frames[cur] = 0
            targets[cur] = set()
            continue
        if cur is None or "\t" not in line:
            continue
        ins = line.split("\t", 1)[1].strip().split(None, 1)
        op, args = ins[0], (ins[1] if len(ins) > 1 else "")
        op = op.split(".")[0]
        args = args.split(";")[0].split("@")[0].strip()
        if op in ("push", "vpush") or (op in ("stmdb", "vstmdb", "stmfd") and
                                       args.startswith("sp!")):
            frames[cur] += _reglist_bytes(args[args.index("{") + 1:args.index("}")])
        elif op in ("sub", "subw") and re.match(r"sp, (sp, )?#\d+", args):
            frames[cur] += int(args.rsplit("#", 1)[1])
        elif op in ("str", "strd") and re.search(r"\[sp, #-(\d+)\]!", args):
            frames[cur] += int(re.search(r"\[sp, #-(\d+)\]!", args)[1])
        elif op in ("bl", "b", "blx"):
            t = re.match(r"([0-9a-f]+) <([^>+]+)>", args)
            if t:
                targets[cur].add(int(t[1], 16))
            elif op == "blx":
                indirect.add(cur)
    for fn, addrs in targets.items():
        # calls (and tail calls) to the start of another function; aliases such
        # as __aeabi_dadd = __adddf3 resolve to the name the function is headed with
        calls[fn] = {at[a] for a in addrs if a in at and at[a] != fn}
    for line in run("arm-none-eabi-nm", str(elf)).splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1] in "tTwW":
            a = int(parts[0], 16) & ~1
            if a in at and parts[2] not in frames:
                alias[parts[2]] = at[a]
    return frames, calls, indirect


ALIASES: dict[str, str] = {}  # other names of a function in the image (nm)


# newlib's Payne-Hanek reduction, reached from sinf/cosf only for |x| > 2^7 pi/2
# (about 201 rad; from sin/cos for |x| > 2^20 pi/2): never for joint angles
LARGE_REDUCTION = {"__kernel_rem_pio2f", "__kernel_rem_pio2"}


def worst(fn: str, frame_of, calls, memo, stack=(), skip=frozenset()) -> tuple[int, list[str]]:
    if fn in memo:
        return memo[fn]
    if fn in stack:
        raise ValueError(f"recursion through {fn}: no static bound")
    best, path = 0, []
    for c in sorted(calls.get(fn, ())):
        if c in skip:
            continue
        w, p = worst(c, frame_of, calls, memo, stack + (fn,), skip)
        if w > best:
            best, path = w, p
    memo[fn] = (frame_of(fn) + best, [fn] + path)
    return memo[fn]


def variant_table(vdir: Path, variant: str) -> list[str]:
    o2 = section_sizes(vdir / "kernels.o")
    os_ = section_sizes(vdir / "kernels-Os.o")
    su = stack_usage(vdir / "kernels.su")
    cg = callgraph(vdir / "kernels.ci")
    # in the image, kernel functions keep their names; gcc's clones (.constprop.0)
    # are named like their sections
    su_by_section = {}
    for sec in o2:
        base = sec.split(".")[0]
        for name, v in su.items():
            if name == sec or (name.split(".")[0] == base and sec.startswith(name)):
                su_by_section[sec] = v
    local = set(o2)
    ALIASES.clear()
    frames, calls, indirect = image_functions(vdir / "kernels_only.elf")
    for fn in local:
        calls[fn] = {ALIASES.get(c, c) for c in cg.get(fn, set())} | calls.get(fn, set())

    mismatches = []

    def frame_of(fn):
        if fn in su_by_section:
            size = su_by_section[fn][0]
            if fn in frames and frames[fn] != size:
                mismatches.append(f"{fn}: .su {size} B, disassembly {frames[fn]} B")
            return size
        if fn not in frames:
            raise KeyError(f"{fn}: not in the image, no frame known")
        return frames[fn]

    memo: dict = {}
    memo_small: dict = {}
    lines = [f"### {variant}", "",
             "| function | code -O2 [B] | code -Os [B] | own frame [B] (.su) | "
             "worst-case stack [B] | stack, angles < 200 rad [B] | deepest call chain |",
             "|---|---:|---:|---:|---:|---:|---|"]
    kernels = [s for s in o2 if not s.split(".")[0].endswith("_")]
    helpers = [s for s in o2 if s.split(".")[0].endswith("_")]
    for sec in kernels + helpers:
        w, path = worst(sec, frame_of, calls, memo)
        ws, _ = worst(sec, frame_of, calls, memo_small, skip=LARGE_REDUCTION)
        own, kind = su_by_section[sec]
        if kind != "static":
            raise ValueError(f"{sec}: stack usage {kind}: no static bound")
        flag = "" if not (set(path) & indirect) else " (indirect call!)"
        name = sec if sec in kernels else f"{sec} (static helper)"
        lines.append(f"| {name} | {o2[sec]} | {os_.get(sec.split('.')[0], os_.get(sec, '-'))} | "
                     f"{own} | {w}{flag} | {ws} | {' > '.join(path)} |")
    lines.append(f"| **total .text** | {sum(o2.values())} | {sum(os_.values())} | | | | |")
    lines.append(f"| **.rodata** (sin/cos table, constants) | {rodata_size(vdir / 'kernels.o')} | "
                 f"{rodata_size(vdir / 'kernels-Os.o')} | | | | |")
    lines.append("")
    if mismatches:
        lines += ["Frame mismatches (.su vs disassembly):", ""] + [f"- {m}" for m in mismatches]
        lines.append("")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", required=True, help="BUILD/arm")
    ap.add_argument("--gen", required=True)
    ap.add_argument("--prefix", default="kr6")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    build = Path(args.build)
    version = run(CC, "--version").splitlines()[0]
    L = ["# Code size and stack of the kernels on a Cortex-M4F", "",
         "Written by `c_tests/arm/sizes.py` (`make -C c_tests sizes`); do not edit.", "",
         f"- compiler: `{version}`",
         f"- flags: `{FLAGS}`, with `-O2` (the tested build) and `-Os`; f64 adds",
         "  `-std=c89`, f32 `-std=c99`, both with the strict warning set",
         "- library: newlib (Debian libnewlib-arm-none-eabi) libm, linked into",
         "  `kernels_only.elf` (every kernel called once) for the library frames",
         "- code: size of each function's own `.text.<name>` section (static helpers",
         "  that gcc did not inline are listed on their own; inlined ones are counted in",
         "  their callers); `.rodata`: the read-only data beside it (the inline sin/cos",
         "  table and constants kept in memory), also flash",
         "- own frame: `-fstack-usage` (all static); worst-case stack: own frame plus",
         "  the deepest chain of callees (call graph from `-fcallgraph-info=su` and the",
         "  linked image's disassembly; library frames are the sum of all pushes and",
         "  sp decrements of each function, an upper bound); the next column leaves out",
         "  newlib's large-argument reduction (`__kernel_rem_pio2f`, reached only for",
         "  |angle| > 2^7 pi/2 = 201 rad; f64: 2^20 pi/2), which no joint angle of the",
         "  model's domain reaches",
         "- f64 runs on the M4F's integer core through newlib's soft-float",
         "  `__aeabi_d*` helpers: its sizes exclude those helpers' code, its stack",
         "  includes their frames", ""]
    import hashlib

    for variant in ("f32", "f64"):
        vdir = build / variant
        if (vdir / "kernels.o").exists():
            src = Path(args.gen) / variant / f"{args.prefix}.c"
            digest = hashlib.sha256(src.read_bytes()).hexdigest()[:16]
            table = variant_table(vdir, variant)
            L += table[:2] + [f"Kernels: `generated/{variant}/{args.prefix}.c`, sha256 `{digest}`.",
                              ""] + table[2:]
    Path(args.out).write_text("\n".join(L))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
