"""The base regressor kernel's derivation and print order (kr6gen.identify.kernel)
on the UR5 and the Panda of example-robot-data, random chains of 1 to 7 joints
of every type, and the built-in KR 6.

Oracles: Pinocchio's computeJointTorqueRegressor (the chains are built from
Pinocchio's own models, tests/reference/pinocchio_chain.py), and
kr6gen.identify.regressor's form of Y in exact rational arithmetic (the two
forms are the same functions by vector identities alone, so they agree
exactly at every rational state, for any chain: no orthonormality of the
constant rotations is used).

Tolerance against Pinocchio: REL = 1e-12 of max |Y|, as in
tests/test_identify.py (each entry comes out of at most ~40 rounded named
intermediates, 40 * 2^-53 = 4.4e-15, a factor 200 below).  The print order is
checked bit for bit: the same operations in another order of statements give
the same doubles."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from kr6gen.codegen.ir import Block, build_block, reads
from kr6gen.identify import kernel as rk
from kr6gen.identify.base import _exact_state, base_parameters
from kr6gen.identify.bench import _py
from kr6gen.identify.chain import serial_from_model
from kr6gen.identify.evaluate import Compiled
from kr6gen.identify.regressor import regressor
from kr6gen.model import load_model

pin = pytest.importorskip("pinocchio")

from reference.arms import random_arm, urdf_arm  # noqa: E402
from reference.pinocchio_chain import serial_from_pinocchio  # noqa: E402

REL = 1e-12
ARMS = ["ur5", "panda"] + [f"random{n}" for n in range(1, 8)]

_CACHE: dict = {}


def chain(name: str):
    """(Pinocchio model or None, Serial)."""
    if name not in _CACHE:
        if name == "kr6":
            _CACHE[name] = (None, serial_from_model(load_model()))
        else:
            model = random_arm(int(name[6:]), seed=200 + int(name[6:])) \
                if name.startswith("random") else urdf_arm(name)
            _CACHE[name] = (model, serial_from_pinocchio(model))
    return _CACHE[name]


@pytest.mark.parametrize("name", ARMS)
def test_link_wrench_form_against_pinocchio(name):
    """Y in the link-wrench form: its link columns equal
    computeJointTorqueRegressor (relative REL), its drive columns are
    qdd_j, qd_j, sign(qd_j) and 1 in row j, zero elsewhere."""
    model, ch = chain(name)
    n = ch.n
    reg = rk.regressor(ch, drive=True)
    data = model.createData()
    rng = np.random.default_rng(30 + n)
    q = rng.uniform(-3, 3, (3, n))
    qd, qdd = rng.uniform(-2, 2, (3, n)), rng.uniform(-2, 2, (3, n))
    qd[0, 0] = 0.0  # sign(0) = 0
    Y = reg.numeric(q, qd, qdd)
    for k in range(3):
        ref = np.reshape(pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k]),
                         (n, 10 * n))
        err = np.max(np.abs(Y[k][:, :10 * n] - ref)) / np.max(np.abs(ref))
        assert err <= REL, f"{name}: relative {err:.2e}"
        drv = np.zeros((n, 4 * n))
        for j in range(n):
            drv[j, 4 * j:4 * j + 4] = [qdd[k, j], qd[k, j], np.sign(qd[k, j]), 1.0]
        assert np.array_equal(Y[k][:, 10 * n:], drv)


@pytest.mark.parametrize("name", ["kr6", "ur5", "random5", "random7"])
def test_the_same_entries_as_regressor_py_exactly(name):
    """Every entry of Y, link and drive columns, equals kr6gen.identify.regressor's
    exactly at random rational states (s_j, c_j a rational point of the unit
    circle); the UR5's rotations are not exactly orthonormal, which the
    identities do not need."""
    _, ch = chain(name)
    n = ch.n
    old, new = regressor(ch, drive=True), rk.regressor(ch, drive=True)
    P = len(old.params)
    assert new.params == old.params and new.sg == old.sg
    flat = [(i, k) for i in range(n) for k in range(P)]
    fo = Compiled(old.inputs, old.defs, [old.Y[i][k] for i, k in flat], mode="exact")
    fn = Compiled(new.inputs, new.defs, [new.Y[i][k] for i, k in flat], mode="exact")
    rnd = random.Random(n)
    for _ in range(2):
        x = _exact_state(old, rnd)
        a, b = fo(*x), fn(*x)
        bad = [flat[m] for m in range(len(flat)) if a[m] != b[m]]
        assert not bad, f"{name}: entries {bad[:4]} differ"


class _Math:
    """The calls of the op trees: libm's sin and cos, the exact sign."""
    sin, cos = math.sin, math.cos

    @staticmethod
    def sign(x):
        return float((x > 0) - (x < 0))


def _run(block: Block, order, env: dict) -> dict:
    """The block's statements in the given order, in double (Python floats,
    the nodes' operations one by one); a statement reading a temporary that
    is not yet computed raises NameError."""
    node = dict(block.temps)
    node.update(block.outputs)
    out = {}
    for name in order:
        val = eval(_py(node[name]), {"_m": _Math}, env)  # noqa: S307 - our own op trees
        if name in dict(block.outputs):
            out[name] = val
        else:
            env[name.replace("[", "_").replace("]", "_")] = val
            env[name] = val
    return out


@pytest.mark.parametrize("name", ["kr6", "ur5"])
def test_print_order(name):
    """base_regressor_block's order names every temporary and output once, each
    after what it reads, body by body (no output of body j + 1 before the last
    of body j); run in that order the block gives bit for bit the doubles of
    the default order (temporaries, then outputs); and the link-wrench form
    has fewer operations than regressor.py's form of the same columns."""
    _, ch = chain(name)
    n = ch.n
    bp = base_parameters(regressor(ch, drive=True))
    reg = rk.regressor(ch, drive=True)
    block, outs, defs, names, pro = rk.base_regressor_block(reg, bp.base, "Yb")
    temps = [t for t, _ in block.temps]
    targets = [t for t, _ in block.outputs]
    assert sorted(block.order) == sorted(temps + targets)
    pos = {nm: i for i, nm in enumerate(block.order)}
    node = dict(block.temps)
    node.update(block.outputs)
    for nm in block.order:
        for r_ in reads(node[nm]):
            if r_ in pos:
                assert pos[r_] < pos[nm], (nm, r_)
    owner = [reg.params[k].joint for k in bp.base]
    last = 0
    for t in (t for t in block.order if t in dict(block.outputs)):
        j = owner[int(t[3:-1]) % bp.r]
        assert j >= last, f"{t} (body {j}) after body {last}"
        last = j
    # bit for bit against the default order; inputs as the C kernel names them
    rng = np.random.default_rng(7)
    for _ in range(3):
        q, qd, qdd = ([float(x) for x in rng.uniform(-2, 2, n)] for _ in range(3))
        env = {f"q[{j}]": q[j] for j in range(n)}
        env.update({f"qd[{j}]": qd[j] for j in range(n)})
        env.update({f"qdd[{j}]": qdd[j] for j in range(n)})

        def run(order):
            e = {k.replace("[", "_").replace("]", "_"): v for k, v in env.items()}
            return _run(_renamed(block), [_c(x) for x in order], e)

        a = run(block.order)
        b = run(temps + targets)
        assert a.keys() == b.keys() and all(a[k] == b[k] for k in a)
    # regressor.py's form takes sg_j as inputs; the kernel computes them (n sign calls)
    old = regressor(ch, drive=True)
    plain = build_block(bp.outputs("Yb"), old.names(), prologue=old.prologue(), defs=old.defs)
    signs = dict(block.ops.calls).get("sign", 0)
    assert signs == n
    assert block.ops.total - signs < plain.ops.total


def _c(name: str) -> str:
    return name.replace("[", "_").replace("]", "_")


def _renamed(block: Block) -> Block:
    """The block with C array spellings (q[0], Yb[3]) as Python names (q_0_)."""
    def ren(n):
        if n[0] == "var":
            return ("var", _c(n[1]))
        if n[0] == "const":
            return n
        if n[0] == "call":
            return (n[0], n[1], *[ren(a) for a in n[2:]])
        return (n[0], *[ren(a) for a in n[1:]])

    return Block(temps=tuple((_c(t), ren(x)) for t, x in block.temps),
                 outputs=tuple((_c(t), ren(x)) for t, x in block.outputs))


def test_bench_row_and_target():
    """kr6gen bench's Pinocchio row gets the kernel's base columns
    (pin_regressor_source: r and the columns of base.py, r = 0 without the kernel),
    and the arm target `base regressor <= 3x inverse dynamics` holds at 3x and
    fails above it."""
    from types import SimpleNamespace

    from kr6gen import bench

    _, ch = chain("kr6")
    bp = base_parameters(regressor(ch, drive=True))
    with_k = SimpleNamespace(kernels=[SimpleNamespace(name="base_regressor")], serial=ch,
                             model=None)
    text = bench.pin_regressor_source(with_k)
    assert f"const int pin_reg_r = {bp.r};" in text
    assert "{" + ", ".join(str(c) for c in bp.base) + "}" in text
    without = SimpleNamespace(kernels=[SimpleNamespace(name="inverse_dynamics")], serial=ch,
                              model=None)
    assert "const int pin_reg_r = 0;" in bench.pin_regressor_source(without)
    target = [t for t in bench.ARM_TARGETS if t[0] == "arm_base_regressor_vs_inverse_dynamics"]
    assert len(target) == 1

    def met(id_ns, br_ns):
        doc = {"results": {"f64/inverse_dynamics": {"ns": {"O2": {"median": id_ns}}},
                           "f64/base_regressor": {"ns": {"O2": {"median": br_ns}}}}}
        return bench.evaluate_targets(doc, target)[0]["met"]

    assert met(50.0, 149.9) and not met(50.0, 150.1)
