"""The per-run C sources: input data, benchmark loops, checks, the item table.

Every item's loop is written from the C prototype of the function it calls
(kr6gen's kernels as the header declares them, the baselines with the f64
kernel's signature), so all implementations of a kernel go through the same
loop: inputs cycle through BENCH_NIN sets, and every output object is handed to
BENCH_KEEP (an empty asm statement that reads it), so the call and its stores
stay while the loop adds no arithmetic of its own: a kernel with 348 outputs
(a six-joint arm's base regressor) is not charged 348 additions that one with
six outputs is spared.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ..model import Model
from .discover import CArg, Proto
from .inputs import NIN, extra_input, scalar_value


@dataclass
class Item:
    id: str  # "<impl>/<kernel>"
    impl: str  # "f64", "f32", "casadi", "sympy", "pinocchio", "floor-f64", "noop-f64"
    kernel: str  # the kr6gen kernel it is compared with ("" for noop)
    label: str
    func: str  # the C function called
    proto: Proto  # its signature (types as called)
    ref: str | None = None  # item id it is checked against
    extra: dict = field(default_factory=dict)

    @property
    def cid(self) -> str:
        return re.sub(r"[^A-Za-z0-9]", "_", self.id.replace("/", "__"))

    @property
    def run_fn(self) -> str:
        return f"bench_run_{self.cid}"


def _lit(x: float, ctype: str) -> str:
    s = repr(float(x))
    if "e" not in s and "." not in s and "inf" not in s and "nan" not in s:
        s += ".0"
    return s + ("f" if ctype == "float" else "")


def real_type(p: Proto) -> str:
    types = {a.ctype for a in p.args} - {"int"}
    return types.pop() if len(types) == 1 else "double"


def _arr(name: str, ctype: str, frac: int | None = None) -> str:
    if ctype == "float":
        return "BINF_" + name
    if ctype == "double":
        return "BIN_" + name
    return f"BINQ{frac}_{name}"


def call_expr(p: Proto, func: str, model: Model, prefix: str,
              k: str = "k") -> tuple[list[str], str, list[tuple[str, bool, int | None]]]:
    """(declarations, call statement, outputs as (C expression, is a number output,
    fraction bits if fixed point)); statuses and int outputs are flagged False."""
    decls, args, outs = [], [], []
    for a in p.args:
        if a.out:
            v = f"{prefix}{a.name}"
            num = a.ctype != "int"
            if a.size is not None:
                decls.append(f"{a.ctype} {v}[{a.size}];")
                args.append(v)
                outs += [(f"{v}[{i}]", num, a.frac) for i in range(a.size)]
            else:
                decls.append(f"{a.ctype} {v};")
                args.append(f"&{v}")
                outs.append((v, num, a.frac))
        elif a.size is not None:
            args.append(f"{_arr(a.name, a.ctype, a.frac)}[{k}]")
        else:
            args.append(f"({a.ctype}){scalar_value(a.name, a.ctype, model)}")
    call = f"{func}({', '.join(args)})"
    if p.ret == "int":
        decls.append(f"int {prefix}st;")
        call = f"{prefix}st = {call};"
        outs.append((f"{prefix}st", False, None))
    else:
        call += ";"
    return decls, call, outs


def run_loop(item: Item, model: Model) -> str:
    decls, call, _ = call_expr(item.proto, item.func, model, "o_")
    kept = []
    for a in item.proto.args:
        if a.out:
            kept.append(f"o_{a.name}" if a.size is not None else f"&o_{a.name}")
    if item.proto.ret == "int":
        kept.append("&o_st")
    body = [f"void {item.run_fn}(long n)", "{", "    long i;",
            "    for (i = 0; i < n; ++i) {", "        const long k = i & BENCH_MASK;"]
    body += [f"        {d}" for d in decls]
    body += [f"        {call}"] + [f"        BENCH_KEEP({v});" for v in kept]
    body += ["    }", "}", ""]
    return "\n".join(body)


def check_fn(item: Item, ref: Item, model: Model) -> str:
    """max relative (2-norm over all real outputs) and absolute difference."""
    d1, c1, o1 = call_expr(item.proto, item.func, model, "o_")
    d2, c2, o2 = call_expr(ref.proto, ref.func, model, "r_")
    # compare the number outputs only (not statuses, not iteration counts); fixed
    # point scaled to its value
    real1 = [o if f is None else f"ldexp((double){o}, -{f})" for o, num, f in o1 if num]
    real2 = [o for o, num, _ in o2 if num]
    lines = [f"static void check_{item.cid}(double *max_rel, double *max_abs)", "{",
             "    long k;", "    double mr = 0.0, ma = 0.0;",
             "    for (k = 0; k < BENCH_NIN; ++k) {", "        double num = 0.0, den = 0.0, d;"]
    lines += [f"        {x}" for x in d1 + d2]
    lines += [f"        {c1}", f"        {c2}"]
    for a, b in zip(real1, real2):
        lines += [f"        d = (double)({a}) - (double)({b});",
                  "        num += d * d;", f"        den += (double)({b}) * (double)({b});",
                  "        if (fabs(d) > ma || d != d) ma = d != d ? 1e300 : fabs(d);"]
    lines += ["        d = den > 0.0 ? sqrt(num / den) : sqrt(num);",
              "        if (d > mr || d != d) mr = d != d ? 1e300 : d;", "    }",
              "    *max_rel = mr;", "    *max_abs = ma;", "}", ""]
    return "\n".join(lines)


def stats_fn(variant: str, protos: dict[str, Proto], ref_fk: Item | None, model: Model) -> str:
    """IK statistics of one variant: convergence and FK residual (f64 FK as referee)."""
    lines = [f"static void stats_{variant}(void)", "{"]
    nt = protos.get("ik_newton")
    ik = protos.get("ik")
    body = []
    if ref_fk is None:
        return "\n".join(lines + ["}", ""])

    def resid(qexpr_prefix: str, target_arr: str, T: str) -> list[str]:
        return ["        {", "            double qq[3], pp[3], e2 = 0.0; int j;",
                f"            for (j = 0; j < 3; ++j) qq[j] = (double){qexpr_prefix}[j];",
                f"            {ref_fk.func}(qq, pp);",
                f"            for (j = 0; j < 3; ++j) e2 += (pp[j] - (double){target_arr}[k][j]) "
                "* (pp[j] - (double){}[k][j]);".format(target_arr),
                "            if (sqrt(e2) > res) res = sqrt(e2);", "        }"]

    if nt is not None and {"q", "iterations"} <= {a.name for a in nt.outputs} and \
            any(a.name == "target" for a in nt.inputs):
        T = real_type(nt)
        d, c, _ = call_expr(nt, f"bench_{variant}_{nt.cname}", model, "o_")
        body += ["    {", "    long k, conv = 0, itsum = 0, itmax = 0; double res = 0.0;",
                 "    for (k = 0; k < BENCH_NIN; ++k) {"]
        body += [f"        {x}" for x in d] + [f"        {c}"]
        body += ["        if (o_st == 0) ++conv;", "        itsum += o_iterations;",
                 "        if (o_iterations > itmax) itmax = o_iterations;"]
        body += resid("o_q", _arr("target", T), T)
        body += ["    }",
                 f'    printf("S {variant}/ik_newton.solves %d\\n", BENCH_NIN);',
                 f'    printf("S {variant}/ik_newton.converged %ld\\n", conv);',
                 f'    printf("S {variant}/ik_newton.mean_iterations %.4f\\n", '
                 '(double)itsum / BENCH_NIN);',
                 f'    printf("S {variant}/ik_newton.max_iterations %ld\\n", itmax);',
                 f'    printf("S {variant}/ik_newton.max_residual_m %.3e\\n", res);', "    }"]
    if ik is not None and any(a.name == "q" for a in ik.outputs) and \
            any(a.name == "p" for a in ik.inputs):
        T = real_type(ik)
        d, c, _ = call_expr(ik, f"bench_{variant}_{ik.cname}", model, "o_")
        body += ["    {", "    long k, ok = 0; double res = 0.0;",
                 "    for (k = 0; k < BENCH_NIN; ++k) {"]
        body += [f"        {x}" for x in d] + [f"        {c}", "        if (o_st >= 0) ++ok;",
                                               "        if (o_st >= 0)"]
        body += resid("o_q", _arr("p", T), T)
        body += ["    }",
                 f'    printf("S {variant}/ik.solves %d\\n", BENCH_NIN);',
                 f'    printf("S {variant}/ik.ok %ld\\n", ok);',
                 f'    printf("S {variant}/ik.max_residual_m %.3e\\n", res);', "    }"]
    return "\n".join(lines + body + ["}", ""])


def data_sources(items: list[Item], data: dict[str, np.ndarray]) -> tuple[str, str, list[str]]:
    """(bench_data.h, bench_data.c, notes)."""
    need: dict[tuple[str, str, int | None], int] = {}
    for it in items:
        for a in it.proto.inputs:
            if a.size is not None:
                need[(a.name, a.ctype, a.frac)] = a.size
    notes = []
    h = ["/* written by kr6gen/benchmarks/csrc.py: the benchmark's input sets */",
         "#ifndef KR6GEN_BENCH_DATA_H", "#define KR6GEN_BENCH_DATA_H", "#include <stdint.h>"]
    c = ['#include "bench.h"', '#include "bench_data.h"', ""]
    for (name, ctype, frac), size in sorted(need.items(), key=lambda kv: (kv[0][0], kv[0][1],
                                                                         kv[0][2] or 0)):
        arr = data.get(name)
        if arr is None or arr.shape[1] != size:
            notes.append(f"input {name}[{size}]: no rule, uniform in [-1, 1]")
            arr = extra_input(name, size)
        decl = f"const {ctype} {_arr(name, ctype, frac)}[BENCH_NIN][{size}]"
        h.append(f"extern {decl};")
        if ctype in ("double", "float"):
            fmt = lambda x: _lit(x if ctype == "double" else float(np.float32(x)), ctype)  # noqa: E731
        else:
            lim = 2**31 - 1
            fmt = lambda x: str(int(max(-lim, min(lim, round(x * 2.0**frac)))))  # noqa: E731
        rows = ["    {" + ", ".join(fmt(x) for x in row) + "}" for row in arr[:NIN]]
        c += [f"{decl} = {{", ",\n".join(rows), "};", ""]
    h += ["#endif", ""]
    return "\n".join(h), "\n".join(c), notes


def items_source(items: list[Item], checks: list[tuple[Item, Item]], stats: list[str],
                 pin_init: bool, model: Model) -> str:
    decl = set()
    out = ["/* written by kr6gen/benchmarks/csrc.py: benchmark loops, checks, item table */",
           "#include <math.h>", "#include <stdint.h>", "#include <stdio.h>", "#include <stdlib.h>",
           '#include "bench.h"',
           '#include "bench_data.h"', ""]
    protos = []
    for it in items:
        if it.func not in decl:
            decl.add(it.func)
            protos.append(it.proto.signature(it.func) + ";")
    for it, ref in checks:
        for x in (it, ref):
            if x.func not in decl:
                decl.add(x.func)
                protos.append(x.proto.signature(x.func) + ";")
    out += protos + [""]
    if pin_init:
        out += ["void bench_pin_init(void);", ""]
    out += [run_loop(it, model) for it in items]
    out += [check_fn(it, ref, model) for it, ref in checks]
    out += stats
    out += ["const bench_item bench_items[] = {"]
    out += [f'    {{"{it.id}", {it.run_fn}}},' for it in items]
    out += ["    {0, 0}", "};", f"const int bench_n_items = {len(items)};", ""]
    out += ["const bench_check bench_checks[] = {"]
    out += [f'    {{"{it.id}", "{ref.id}", check_{it.cid}}},' for it, ref in checks]
    out += ["    {0, 0, 0}", "};", f"const int bench_n_checks = {len(checks)};", ""]
    # KR6GEN_BENCH_NO_PINOCCHIO: lets callgrind run the C items of a binary whose
    # Pinocchio code it cannot decode (AVX-512 at -march=native)
    out += ["void bench_init(void)", "{",
            '    if (!getenv("KR6GEN_BENCH_NO_PINOCCHIO")) bench_pin_init();' if pin_init else "",
            "}", ""]
    out += ["void bench_stats(void)", "{"]
    out += [f"    {s.split('(')[0].split()[-1]}();" for s in stats]
    out += ["}", ""]
    return "\n".join(out)


def rename_header(variant: str, protos) -> str:
    lines = [f"/* written by kr6gen/benchmarks/csrc.py: {variant} kernels under unique names */"]
    lines += [f"#define {p.cname} bench_{variant}_{p.cname}" for p in protos]
    return "\n".join(lines) + "\n"


def floor_proto(variant: str, ctype: str, name: str, n_out: int, n: int = 3,
                frac: int | None = None) -> Proto:
    return Proto("void", name, f"bench_floor_{variant}_{name}",
                 (CArg("q", ctype, True, n, frac=frac), CArg("out", ctype, False, n_out)))


def noop_proto(variant: str, ctype: str, n: int = 3, frac: int | None = None) -> Proto:
    return Proto("void", "noop", f"bench_noop_{variant}",
                 (CArg("q", ctype, True, n, frac=frac), CArg("out", ctype, False, n)))
