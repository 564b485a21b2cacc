"""Which order of derivation, numeric substitution and CSE gives the fewest
operations (DESIGN.md pitfall: substituting numbers before CSE can raise the
multiply count). Measured, not assumed: `python -m kr6gen.symbolic.orders`.

    A  numeric parameters from the start (exact rationals), CSE      <- kr6gen's choice
    B  lengths as symbols through the derivation, substituted before CSE
    C  as B, then expanded after the substitution, CSE
"""

from __future__ import annotations

import time

import sympy as sp

from ..codegen.ir import build_block
from ..model import Model, load_model
from .chain import Chain
from .dynamics import Dynamics


def _ops(ch: Chain, dyn: Dynamics, subs=None, expand=False) -> dict[str, int]:
    from ..kernels import array_names, base_names, trig_prologue

    qd, qdd = sp.symbols("qd1:4"), sp.symbols("qdd1:4")
    names = {**base_names(ch), **array_names(qd, "qd"), **array_names(qdd, "qdd")}
    tau = dyn.D * sp.Matrix(qdd) + dyn.h(qd) + dyn.c

    def prep(e):
        if subs:
            e = e.xreplace(subs)
        return sp.expand(e) if expand else e

    out = {}
    for label, exprs in (("inverse_dynamics", list(tau)), ("mass_matrix", list(dyn.D))):
        b = build_block([(f"o[{i}]", prep(e)) for i, e in enumerate(exprs)], names,
                        prologue=trig_prologue(ch))
        out[label] = b.ops.total
    return out


def compare_orders(model: Model) -> list[tuple[str, dict[str, int], float]]:
    rows = []
    t0 = time.perf_counter()
    ch = Chain(model)
    rows.append(("A numeric from the start", _ops(ch, Dynamics(ch)), time.perf_counter() - t0))
    t0 = time.perf_counter()
    chs = Chain(model, numeric=False)
    dyn = Dynamics(chs)
    subs = {chs.length_symbols[k]: sp.Rational(v) for k, v in model.lengths.items()}
    rows.append(("B symbolic lengths, substituted before CSE", _ops(chs, dyn, subs),
                 time.perf_counter() - t0))
    t0 = time.perf_counter()
    rows.append(("C as B, expanded after substitution", _ops(chs, dyn, subs, expand=True),
                 time.perf_counter() - t0))
    return rows


if __name__ == "__main__":
    for label, ops, secs in compare_orders(load_model()):
        print(f"{label:45} " + "  ".join(f"{k} {v} ops" for k, v in ops.items())
              + f"  ({secs:.1f} s)")
