"""What the base regressor costs beside the inverse dynamics: operation counts
of the CSE'd IR blocks and Python-side evaluation times, with Pinocchio's
regressor and RNEA in the same run.

For a Serial, both blocks are built by kr6gen.codegen.ir.build_block from the
named intermediates (the base regressor as the generated kernel builds it,
kr6gen.identify.kernel: base.py's columns in the link-wrench form, drive
columns and their n sign calls included; the inverse dynamics from
kr6gen.derive.recursive.rnea on the chain's own bodies, without the grouping
the generated inverse dynamics kernel may choose), with the sine and cosine
of each revolute joint as the prologue.  The times are of each block compiled to one
straight-line Python function (scalar floats and math.sin/cos, one statement
per temporary: the same evaluator for both, so their ratio estimates the C
kernels' ratio, interpreter overhead per operation included), and of
Pinocchio's computeJointTorqueRegressor and rnea through its Python
bindings (C++; their absolute times are not comparable with Python's, the
ratio between the two is).  The C-side measurement comes with the generated
kernel (`kr6gen bench`).

    python -m kr6gen.identify.bench [ur5 panda kr6]
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..codegen.ir import Block, OpCount, build_block
from ..derive import recursive as rc
from ..derive.binder import Binder
from ..derive.serial import Serial
from .base import base_parameters
from .regressor import regressor


def _py(node) -> str:
    kind = node[0]
    if kind == "var":
        return node[1]
    if kind == "const":
        return repr(node[1])
    if kind == "neg":
        return f"(-{_py(node[1])})"
    if kind in ("add", "sub", "mul", "div"):
        op = {"add": "+", "sub": "-", "mul": "*", "div": "/"}[kind]
        return f"({_py(node[1])} {op} {_py(node[2])})"
    if kind == "call":
        return f"_m.{node[1]}(" + ", ".join(_py(a) for a in node[2:]) + ")"
    raise ValueError(f"unknown node {kind}")


class _Calls:
    """The op trees' calls: libm's, and sign with sign(0) = 0."""
    sin, cos, sqrt, atan2, acos = math.sin, math.cos, math.sqrt, math.atan2, math.acos

    @staticmethod
    def sign(x):
        return (x > 0) - (x < 0)


def block_function(block: Block, out: str, size: int, signs: list[tuple[str, str]] = ()):
    """f(q, qd, qdd) -> list of `size` outputs named out[k], from the block's op
    trees; signs: (name, qd lvalue) pairs computed as sign(qd) first."""
    lines = ["def f(q, qd, qdd):", f"    {out} = [0.0] * {size}"]
    for name, qd in signs:
        lines.append(f"    {name} = ({qd} > 0) - ({qd} < 0)")
    for name, node in block.temps:
        lines.append(f"    {name} = {_py(node)}")
    for target, node in block.outputs:
        lines.append(f"    {target} = {_py(node)}")
    lines.append(f"    return {out}")
    env = {"_m": _Calls}
    exec(compile("\n".join(lines), "<kr6gen.identify.bench>", "exec"), env)
    return env["f"]


@dataclass
class ArmFigures:
    name: str
    n: int
    base_count: int
    base_ops: OpCount
    id_ops: OpCount
    build_s: tuple  # (base regressor, inverse dynamics) build_block seconds
    py_us: tuple  # (base regressor, inverse dynamics) per call, microseconds
    pin_us: tuple | None  # (computeJointTorqueRegressor, rnea) per call

    @property
    def op_ratio(self) -> float:
        return self.base_ops.total / self.id_ops.total


def _per_call(f, args, repeats: int) -> float:
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for a in args[:repeats]:
            f(*a)
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best * 1e6


def measure(name: str, ch: Serial, pin_model=None, repeats: int = 200, seed: int = 0) -> ArmFigures:
    from . import kernel

    reg = regressor(ch, drive=True)
    bp = base_parameters(reg)
    names, pro = reg.names(), reg.prologue()
    t0 = time.perf_counter()
    bblock = kernel.base_regressor_block(kernel.regressor(ch, drive=True), bp.base, "Yb")[0]
    t1 = time.perf_counter()
    B = Binder()
    tau = rc.rnea(ch, B)
    iblock = build_block([(f"tau[{i}]", e) for i, e in enumerate(tau)], names, prologue=pro,
                         defs=B.defs)
    t2 = time.perf_counter()
    n = ch.n
    fb = block_function(bblock, "Yb", n * bp.r)
    fi = block_function(iblock, "tau", n)
    rng = np.random.default_rng(seed)
    args = [tuple([float(x) for x in rng.uniform(-2, 2, n)] for _ in range(3))
            for _ in range(repeats)]
    py = (_per_call(fb, args, repeats), _per_call(fi, args, repeats))
    pinf = None
    if pin_model is not None:
        import pinocchio as pin

        data = pin_model.createData()
        nargs = [tuple(np.array(x) for x in a) for a in args]
        pinf = (_per_call(lambda q, v, a: pin.computeJointTorqueRegressor(pin_model, data, q, v, a),
                          nargs, repeats),
                _per_call(lambda q, v, a: pin.rnea(pin_model, data, q, v, a), nargs, repeats))
    return ArmFigures(name, n, bp.r, bblock.ops, iblock.ops, (t1 - t0, t2 - t1), py, pinf)


def arm(name: str):
    """(Serial, Pinocchio model or None) of a named arm: ur5, panda (example-robot-
    data through Pinocchio's URDF parser, fingers left out) or kr6 (built in).
    The URDF arms use the tests' chain builder (tests/reference/), so the
    benchmark runs from a checkout, as `kr6gen bench` does."""
    if name == "kr6":
        from ..model import load_model
        from .chain import serial_from_model

        return serial_from_model(load_model()), None
    from ..paths import IN_CHECKOUT, REPO

    if not IN_CHECKOUT:
        raise RuntimeError("the URDF arms need the repository's tests/reference (run from a "
                           "checkout)")
    sys.path.insert(0, str(REPO / "tests"))
    from reference.arms import urdf_arm
    from reference.pinocchio_chain import serial_from_pinocchio

    model = urdf_arm(name)
    return serial_from_pinocchio(model), model


def markdown(figs: list[ArmFigures]) -> str:
    lines = ["| arm | n | base parameters | base regressor ops | inverse dynamics ops | ratio | "
             "Python us (Y_b / ID) | Pinocchio us (regressor / rnea) | build s (Y_b / ID) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for f in figs:
        pin_ = "-" if f.pin_us is None else f"{f.pin_us[0]:.2f} / {f.pin_us[1]:.2f}"
        lines.append(f"| {f.name} | {f.n} | {f.base_count} | {f.base_ops.text()} | "
                     f"{f.id_ops.text()} | {f.op_ratio:.2f} | {f.py_us[0]:.1f} / "
                     f"{f.py_us[1]:.1f} | {pin_} | {f.build_s[0]:.1f} / {f.build_s[1]:.1f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    names = (argv if argv is not None else sys.argv[1:]) or ["ur5", "panda", "kr6"]
    figs = []
    for nm in names:
        ch, pm = arm(nm)
        figs.append(measure(nm, ch, pm))
        print(f"{nm}: done", file=sys.stderr, flush=True)
    print(markdown(figs), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
