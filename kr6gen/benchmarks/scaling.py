"""How the two derivations grow with the number of joints: random chains, n = 3..7.

For each n, a random serial chain (random_chain_toml: revolute and prismatic
joints about or along random axes, constant rotations by quarter turns and by
arbitrary angles between them, offsets along all three axes, box-shaped
bodies of random size, mass and orientation) is derived two ways, each in a
child process of its own with a time limit (kr6gen.benchmarks.generation.
run_python: wall time, CPU time and peak memory as /usr/bin/time reports them):

    lagrange   Fu's Lagrange-Euler expansion (kr6gen.symbolic.dynamics through
               kr6gen.kernels.Derivation with its Chain, whatever n): D and c
               expanded, tau = D qdd + h + c in the named D_ik and dD_ik/dq_j
               with the Christoffel form of h (kernels.LagrangeForm, the form
               the kernels take from this derivation)
    recursive  kr6gen.derive.recursive: D by composite rigid bodies, tau and c
               by Newton-Euler, over named intermediates (kernels.Derivation's
               recursive forms)

then CSE'd by kr6gen.codegen.ir.build_block as the kernels are (one sin and cos
per joint, no angle sums).  Reported per n and derivation: the derivation's
and the CSE's seconds, the operations of D, c and tau, the peak memory; a
derivation still running at the limit is killed and reported "over the limit"
(the Lagrange expansion's terms grow exponentially with n: minutes at n = 5),
and larger n are then not tried for it.

    python -m kr6gen.benchmarks.scaling [--limit S] [--n 3 4 5 6 7] [--json F]

(or `kr6gen bench --scaling`) writes the table as Markdown.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

DEFAULT_LIMIT = 600.0  # s per derivation and chain
DEFAULT_NS = (3, 4, 5, 6, 7)
SEED = 17
KERNELS = ("mass_matrix", "gravity", "inverse_dynamics")
DERIVATIONS = ("lagrange", "recursive")


def _r(x: float) -> str:
    return repr(float(x))


def _rotation(rng) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    return Q if np.linalg.det(Q) > 0 else -Q


def random_chain_toml(n: int, seed: int = SEED) -> str:
    """A valid kr6gen model file of a random n-joint chain (numpy's default_rng(seed
    + n): the same text for the same arguments)."""
    rng = np.random.default_rng(seed * 1000 + n)
    factors, joints, links = [], [], []
    for j in range(n):
        for _ in range(int(rng.integers(1, 3))):
            kind = str(rng.choice(["Rx", "Ry", "Rz", "Tx", "Ty", "Tz"]))
            if kind[0] == "R":
                arg = str(rng.choice(["pi/2", "-pi/2", _r(round(float(rng.uniform(-3, 3)), 4))]))
            else:
                arg = _r(round(float(rng.uniform(-0.4, 0.4)), 3))
            factors.append(f"{kind}({arg})")
        prismatic = j > 0 and rng.random() < 0.2
        axis = str(rng.choice(["x", "y", "z"]))
        factors.append(f"{'T' if prismatic else 'R'}{axis}(q{j + 1})")
        if prismatic:
            joints.append(f'[[joints]]\nname = "q{j + 1}"\ntype = "prismatic"\nlower_m = 0.0\n'
                          f'upper_m = 0.4\nmax_speed_m_s = 0.5\nmax_accel_m_s2 = 2.0\n'
                          f'source = "random chain"\n')
        else:
            joints.append(f'[[joints]]\nname = "q{j + 1}"\nlower_deg = -170.0\n'
                          f'upper_deg = 170.0\nmax_speed_deg_s = 120.0\n'
                          f'max_accel_deg_s2 = 300.0\nsource = "random chain"\n')
        m = round(float(rng.uniform(0.5, 10.0)), 3)
        com = [round(float(x), 3) for x in rng.uniform(-0.2, 0.2, 3)]
        a, b, c = rng.uniform(0.05, 0.5, size=3)
        Rb = _rotation(rng)
        I = Rb @ (m / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])) @ Rb.T
        comps = ", ".join(f"{k} = {_r(I[u, v])}" for k, (u, v) in
                          (("xx", (0, 0)), ("yy", (1, 1)), ("zz", (2, 2)),
                           ("xy", (0, 1)), ("xz", (0, 2)), ("yz", (1, 2))))
        links.append(f'[[links]]\nname = "link {j + 1}"\nform = "central"\nframe = "joint"\n'
                     f'mass = {_r(m)}\ncom = [{", ".join(_r(x) for x in com)}]\n'
                     f'inertia = {{ {comps} }}\nproducts = "tensor"\n'
                     f'source = "random box"\n')
    factors.append(f"Tx({_r(round(float(rng.uniform(0.05, 0.3)), 3))})")
    out = [f'[robot]\nname = "random chain n{n}"\nprefix = "chain{n}"\n'
           f'source = "kr6gen/benchmarks/scaling.py, n = {n}, seed = {seed}"\n',
           "[chain]\nfactors = [" + ", ".join(f'"{f}"' for f in factors) + "]\n"
           'source = "random chain"\n', *joints,
           '[gravity]\nvector = [0.0, 0.0, -9.81]\nsource = "floor mounting"\n', *links]
    return "\n".join(out)


def _model(text: str, n: int):
    from ..model import parse_model

    return parse_model(text, f"random_chain_n{n}.toml")


def derive(text: str, n: int, which: str) -> dict:
    """One derivation of one chain (run in a child process): seconds of the
    derivation and of the CSE, operations per kernel."""
    import sympy as sp

    from ..codegen.ir import build_block
    from ..derive import recursive as rec
    from ..derive.binder import Binder
    from ..derive.serial import serial_from_model
    from ..kernels import LagrangeForm, array_names, base_names, trig_prologue

    model = _model(text, n)
    t0 = time.perf_counter()
    ser = serial_from_model(model)
    qd, qdd = ser.qd, ser.qdd
    outs: dict = {}
    if which == "lagrange":
        from ..symbolic.chain import Chain
        from ..symbolic.dynamics import Dynamics

        ch = Chain(model)
        dyn = Dynamics(ch)
        D, c = dyn.D, dyn.c
        f = LagrangeForm.of(ch, D)
        tau = [sum((f.D[i, k] * qdd[k] for k in range(n)), hi + ci)
               for i, (hi, ci) in enumerate(zip(f.h(qd), c))]
        syms = ch
        outs["mass_matrix"] = ([D[i, k] for i in range(n) for k in range(n)], [])
        outs["gravity"] = (list(c), [])
        outs["inverse_dynamics"] = (tau, f.D_defs + f.dD_defs)
        terms = sum(len(sp.Add.make_args(e)) for e in D)
    else:
        syms = ser
        B = Binder()
        D = rec.crba(ser, B)
        outs["mass_matrix"] = ([D[i, k] for i in range(n) for k in range(n)], B.defs)
        B = Binder()
        outs["gravity"] = (rec.rnea(ser, B, qd=False, qdd=False), B.defs)
        B = Binder()
        outs["inverse_dynamics"] = (rec.rnea(ser, B), B.defs)
        terms = None
    t1 = time.perf_counter()
    names = {**base_names(syms), **array_names(qd, "qd"), **array_names(qdd, "qdd")}
    pro = trig_prologue(syms)
    ops, cse_s = {}, {}
    for k, (exprs, defs) in outs.items():
        t = time.perf_counter()
        b = build_block([(f"y[{i}]", e) for i, e in enumerate(exprs)], names, prologue=pro,
                        defs=defs)
        cse_s[k] = time.perf_counter() - t
        ops[k] = b.ops.as_dict()
    return {"derive_seconds": t1 - t0, "cse_seconds": cse_s, "ops": ops,
            "D_terms": terms}


def study(ns=DEFAULT_NS, limit: float = DEFAULT_LIMIT, log=print, seed: int = SEED) -> dict:
    """{"limit", "seed", "rows": [{n, derivation, ...}]}; larger n are not tried for
    a derivation once one was over the limit."""
    from .generation import run_python

    rows, over = [], set()
    for n in ns:
        text = random_chain_toml(n, seed)
        joints = " ".join(f.kind for f in _model(text, n).chain if f.joint is not None)
        for which in DERIVATIONS:
            row = {"n": n, "derivation": which, "joints": joints}
            if which in over:
                row["status"] = "not run"
                row["why"] = "over the limit at a smaller n"
                rows.append(row)
                continue
            log(f"  n = {n}, {which}: deriving (limit {limit:g} s) ...")
            r = run_python("kr6gen.benchmarks.scaling", "derive", [text, n, which], limit)
            row.update({"seconds": r["seconds"], "max_rss_bytes": r["max_rss_bytes"]})
            if r["timed_out"]:
                row["status"] = "over the limit"
                over.add(which)
            elif r["result"] is None:
                row["status"] = "failed"
                row["why"] = r.get("error", "")
            else:
                row["status"] = "ok"
                row.update(r["result"])
            log(f"    {row['status']} after {r['seconds']:.1f} s")
            rows.append(row)
    return {"limit": limit, "seed": seed, "ns": list(ns), "rows": rows,
            "kernels": list(KERNELS)}


def _ops(o: dict | None) -> str:
    if not o:
        return "-"
    return f"{o['total']} ({o['mul']}m {o['add']}a" + (f" {o['div']}d" if o.get("div") else "") \
        + (f" {o['trig']}t" if o.get("trig") else "") + ")"


def markdown(doc: dict) -> list[str]:
    """The study as a Markdown section."""
    L = ["## Derivations against the number of joints", "",
         f"Random chains (kr6gen/benchmarks/scaling.py, seed {doc['seed']}: joints about or "
         "along random axes, constant rotations by quarter turns and arbitrary angles, "
         "offsets, box-shaped bodies), each derivation in a child process of its own with a "
         f"time limit of {doc['limit']:g} s (wall clock); larger n are not tried once a "
         "derivation was over the limit. Operations after kr6gen's CSE (build_block; one "
         "sin and cos per joint), total (mul, add, div, trig). Seconds: the symbolic "
         "derivation, the CSE of the three kernels, wall clock of the whole child; memory: "
         "its peak resident set.", "",
         "| n | joints | derivation | status | D ops | c ops | tau ops | derivation s | CSE s "
         "| total s | peak MB | D terms (expanded) |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in doc["rows"]:
        ok = r["status"] == "ok"
        st = r["status"] + (f" ({r['why']})" if r.get("why") else "")
        if r["status"] == "over the limit":
            st = f"over the limit ({doc['limit']:g} s)"
        L.append("| " + " | ".join([
            str(r["n"]), r.get("joints", ""), r["derivation"], st,
            _ops(r.get("ops", {}).get("mass_matrix")) if ok else "-",
            _ops(r.get("ops", {}).get("gravity")) if ok else "-",
            _ops(r.get("ops", {}).get("inverse_dynamics")) if ok else "-",
            f"{r['derive_seconds']:.2f}" if ok else "-",
            f"{sum(r['cse_seconds'].values()):.2f}" if ok else "-",
            f"{r['seconds']:.1f}" if "seconds" in r else "-",
            f"{r['max_rss_bytes'] / 1e6:.0f}" if r.get("max_rss_bytes") else "-",
            str(r["D_terms"]) if ok and r.get("D_terms") is not None else "-"]) + " |")
    L.append("")
    return L


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m kr6gen.benchmarks.scaling",
                                description=__doc__.splitlines()[0])
    p.add_argument("--limit", type=float, default=DEFAULT_LIMIT,
                   help="seconds per derivation and chain (default %(default)g)")
    p.add_argument("--n", type=int, nargs="+", default=list(DEFAULT_NS))
    p.add_argument("--json", help="write the results here as JSON")
    p.add_argument("--markdown", help="write the Markdown section here")
    a = p.parse_args(argv)
    if any(not 1 <= n <= 7 for n in a.n) or not math.isfinite(a.limit) or a.limit <= 0:
        p.error("n from 1 to 7, a positive limit")
    doc = study(a.n, a.limit)
    text = "\n".join(markdown(doc))
    print(text)
    if a.json:
        Path(a.json).write_text(json.dumps(doc, indent=1) + "\n")
    if a.markdown:
        Path(a.markdown).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
