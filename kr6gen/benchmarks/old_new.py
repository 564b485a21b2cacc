"""The built-in KR 6's kernels of an earlier commit beside today's, in one binary:

    python -m kr6gen.benchmarks.old_new [--commit C] [--variants f64 f32]
                                        [--reps 41] [--batch-ms 4] [--json OUT]

For each variant, the generated/<variant>/kr6.{c,h} of commit C (`git show`; by
default BEFORE_ANY_N, the last commit of the 3-joint pipeline, before the
pipeline for any serial arm) and of this checkout are compiled as `kr6gen bench`
compiles kernels (-O2 -ffp-contract=off, the variant's C standard), the old ones
with every kr6_ identifier renamed old_kr6_ (a forced include of #defines), and
linked into one program with bench/driver.c: the same loops (kr6gen/benchmarks/
csrc.py), the same input sets (kr6gen/benchmarks/inputs.py), timed round robin
in the same rounds, so a change in machine load hits both alike.  The earlier
commit's generated/ has no manifest.json, so the signatures come from today's
manifest, and only the kernels whose declaration is the same text in both
headers are compared (a kernel whose signature changed is listed, not called); the check mode
first reports the largest relative difference between their outputs on every
input set (the two compute the same functions, up to their roundings).  Beside
the times: instructions per call under callgrind (exactly repeatable) and the
error bound each header states for the kernel (its `accuracy:` line; where that
line lists several numbers, the largest).

Prints a Markdown table; --json writes the figures.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from ..codegen.variants import VARIANTS
from ..model import load_model
from . import csrc, measure
from .build import COMMON, LDFLAGS, OPT_LEVELS, Toolchain
from .discover import find_variants
from .inputs import make_inputs

REPO = Path(__file__).resolve().parents[2]
BENCH_DIR = REPO / "bench"
# the last commit whose kernels the 3-joint pipeline wrote (2026-12-20), before
# kr6gen/derive and the pipeline for any serial arm
BEFORE_ANY_N = "4651523"

_DECL = re.compile(r"^(?:int|void) (kr6_\w+)\((.*)\);$", re.M)
_BOUND = re.compile(r"<= ([0-9][0-9.]*(?:e[-+]?[0-9]+)?)")


def declarations(header: str) -> dict[str, str]:
    """{C name: its declaration's text} of a generated header (one per line)."""
    return {m[1]: " ".join(m[0].split()) for m in _DECL.finditer(header)}


def stated_bounds(header: str) -> dict[str, float]:
    """{C name: the largest number of the `accuracy:` line in the kernel's comment}."""
    out, last = {}, None
    for line in header.splitlines():
        if "accuracy:" in line:
            nums = [float(x) for x in _BOUND.findall(line)]
            last = max(nums) if nums else None
        m = _DECL.match(line)
        if m:
            if last is not None:
                out[m[1]] = last
            last = None
    return out


def rename_header(sources: list[str], prefix: str) -> str:
    """#defines giving every kr6_ identifier of the sources the prefix (each of the four
    builds, old and new f64 and f32, under names of its own in one program)."""
    names = sorted(set().union(*(re.findall(r"\bkr6_\w+", s) for s in sources)))
    return "\n".join([f"/* the kernels under the names {prefix}kr6_* */"]
                     + [f"#define {n} {prefix}{n}" for n in names]) + "\n"


def old_files(commit: str, variant: str) -> tuple[str, str]:
    def show(rel):
        r = subprocess.run(["git", "-C", str(REPO), "show", f"{commit}:{rel}"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise SystemExit(f"old_new: git show {commit}:{rel}: {r.stderr.strip()}")
        return r.stdout
    return show(f"generated/{variant}/kr6.c"), show(f"generated/{variant}/kr6.h")


def compare(commit: str = BEFORE_ANY_N, variants=("f64", "f32"), reps: int = 41,
            batch_ms: float = 4.0, callgrind_calls: int = 2560,
            generated: Path | None = None, log=print) -> dict:
    """{variant: {kernel: {new_ns, old_ns, ratio, new_instr, old_instr, new_bound,
    old_bound, max_rel}}, "commit": commit, "changed": {variant: [kernels whose
    declaration differs or is new]}}."""
    generated = generated or REPO / "generated"
    model = load_model()
    data, _ = make_inputs(model)
    found = {v.name: v for v in find_variants(generated, model.prefix)}
    tc = Toolchain.detect()
    out: dict = {"commit": commit, "changed": {}}
    with tempfile.TemporaryDirectory(prefix="kr6gen-old-new-") as tmp:
        d = Path(tmp)
        items, checks, objs = [], [], []
        for vname in variants:
            v = found[vname]
            std = VARIANTS[vname].std
            oc, oh = old_files(commit, vname)
            od = d / f"old_{vname}"
            od.mkdir()
            (od / "kr6.c").write_text(oc)
            (od / "kr6.h").write_text(oh)
            new_h = v.header.read_text()
            nd, odl = declarations(new_h), declarations(oh)
            same = [p for p in v.protos if p.cname in odl and odl[p.cname] == nd.get(p.cname)]
            out["changed"][vname] = [p.name for p in v.protos if p not in same]
            for tag, folder, texts in (("new", v.dir, [v.source.read_text(), new_h]),
                                       ("old", od, [oc, oh])):
                ren = d / f"rename_{tag}_{vname}.h"
                ren.write_text(rename_header(texts, f"{tag}_{vname}_"))
                obj = d / f"{tag}_{vname}.o"
                subprocess.run([tc.cc, f"-std={std}", *OPT_LEVELS["O2"], *COMMON, "-include",
                                str(ren), "-I", str(folder), "-c", str(folder / "kr6.c"), "-o",
                                str(obj)], check=True)
                objs.append(obj)
            for p in same:
                new = csrc.Item(f"new-{vname}/{p.name}", f"new-{vname}", p.name, "today",
                                f"new_{vname}_{p.cname}", p)
                old = csrc.Item(f"old-{vname}/{p.name}", f"old-{vname}", p.name, commit,
                                f"old_{vname}_{p.cname}", p, ref=new.id)
                items += [new, old]
                checks.append((old, new))
            out[vname] = {"_bounds": (stated_bounds(new_h), stated_bounds(oh))}
        h, c, _ = csrc.data_sources(items, data)
        (d / "bench_data.h").write_text(h)
        (d / "bench_data.c").write_text(c)
        (d / "items.c").write_text(csrc.items_source(items, checks, [], False, model))
        hobjs = []
        for src in (d / "items.c", BENCH_DIR / "driver.c", d / "bench_data.c"):
            obj = d / f"harness_{src.stem}.o"
            subprocess.run([tc.cc, "-std=c99", *OPT_LEVELS["O2"], *COMMON, "-I", str(BENCH_DIR),
                            "-I", str(d), "-c", str(src), "-o", str(obj)], check=True)
            hobjs.append(obj)
        exe = d / "old_new"
        subprocess.run([tc.cc, *OPT_LEVELS["O2"], *map(str, objs + hobjs), "-o", str(exe),
                        *LDFLAGS, "-lm"], check=True)
        log(f"old_new: {len(items) // 2} kernels of commit {commit} beside today's; checking")
        verify = measure.run_verify(exe)
        log(f"old_new: timing {len(items)} items, {reps} rounds of >= {batch_ms:g} ms")
        timing = measure.run_time(exe, reps, batch_ms * 1e6, [])
        cg = None
        if shutil.which("valgrind"):
            log(f"old_new: callgrind, {callgrind_calls} calls per item")
            cg = measure.run_callgrind(exe, callgrind_calls, d / "cg.out")
        for it in items:
            if not it.impl.startswith("new-"):
                continue
            vname = it.impl.split("-", 1)[1]
            old = next(x for x in items if x.id == f"old-{vname}/{it.kernel}")
            nb, ob = out[vname]["_bounds"]
            row = {"new_ns": timing[it.id]["median"], "old_ns": timing[old.id]["median"],
                   "max_rel": verify.get(old.id, {}).get("max_rel"),
                   "new_bound": nb.get(it.proto.cname), "old_bound": ob.get(it.proto.cname)}
            row["ratio"] = row["old_ns"] / row["new_ns"]
            if cg is not None:
                row["new_instr"] = measure.inclusive(cg, it.run_fn) / callgrind_calls
                row["old_instr"] = measure.inclusive(cg, old.run_fn) / callgrind_calls
            out[vname][it.kernel] = row
    for vname in variants:
        out[vname].pop("_bounds")
    return out


def markdown(res: dict) -> str:
    def g(x, fmt):
        return "-" if x is None else format(x, fmt)

    lines = [f"The KR 6's kernels of commit {res['commit']} beside today's, one binary, one "
             "run (f64 and f32 -O2; ns: median over the rounds; instructions: callgrind).", ""]
    for vname, rows in res.items():
        if vname in ("commit", "changed"):
            continue
        lines += [f"**{vname}**", "",
                  "| kernel | old ns | new ns | old / new | old instr | new instr | old bound "
                  "| new bound | max rel. difference |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for k, r in rows.items():
            lines.append(f"| {k} | {r['old_ns']:.1f} | {r['new_ns']:.1f} | {r['ratio']:.2f} | "
                         f"{g(r.get('old_instr'), ',.0f')} | {g(r.get('new_instr'), ',.0f')} | "
                         f"{g(r['old_bound'], '.2g')} | {g(r['new_bound'], '.2g')} | "
                         f"{g(r['max_rel'], '.1e')} |")
        ch = res["changed"].get(vname)
        if ch:
            lines += ["", f"Not compared (declaration new or changed): {', '.join(ch)}."]
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m kr6gen.benchmarks.old_new",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--commit", default=BEFORE_ANY_N)
    ap.add_argument("--variants", nargs="+", default=["f64", "f32"], choices=["f64", "f32"])
    ap.add_argument("--reps", type=int, default=41)
    ap.add_argument("--batch-ms", type=float, default=4.0)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    res = compare(a.commit, a.variants, a.reps, a.batch_ms,
                  log=lambda s: print(s, file=sys.stderr))
    if a.json:
        a.json.write_text(json.dumps(res, indent=1, sort_keys=True))
    print(markdown(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
