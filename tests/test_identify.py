"""The joint-torque regressor and the base parameters (kr6gen.identify.regressor,
kr6gen.identify.base) on the UR5 and the Panda of example-robot-data, random
chains of 1 to 7 joints of every type, and the built-in KR 6.

Oracles: Pinocchio's computeJointTorqueRegressor and rnea (the chains are
built from Pinocchio's own models, tests/reference/pinocchio_chain.py),
kr6gen.derive.recursive.rnea (the verified Newton-Euler derivation), the
drive terms written out here, and, for the KR 6's chain, the independent
float Newton-Euler of tests/reference/rnea.py.

Tolerances.  A comparison of Y (or of Y pi) is relative to the natural scale
of the entries: max |Y_pinocchio| for Y, and max_i sum_k |Y_ik pi_k| for
torques (tau_i = sum_k Y_ik pi_k can cancel; its rounding error scales with
the sum of the magnitudes, not with |tau_i|).  Each entry of Y comes out of
at most ~40 rounded named intermediates (7 joints), and a torque sums at
most 98 products, so the error stays below (40 + 98) 2^-53 = 1.5e-14 of that
scale: REL = 1e-12 leaves a factor 60."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from kr6gen.derive import recursive as rc
from kr6gen.derive.binder import Binder
from kr6gen.identify import base as basemod
from kr6gen.identify.base import base_parameters
from kr6gen.identify.chain import model_pi, serial_from_model
from kr6gen.identify.evaluate import Compiled
from kr6gen.identify.regressor import pi_from_serial, regressor, state_inputs
from kr6gen.model import load_model

pin = pytest.importorskip("pinocchio")

from reference import rnea as float_rnea  # noqa: E402
from reference.arms import random_arm, urdf_arm  # noqa: E402
from reference.pinocchio_chain import serial_from_pinocchio  # noqa: E402

REL = 1e-12

ARMS = ["ur5", "panda"] + [f"random{n}" for n in range(1, 8)]


def arm(name: str):
    if name.startswith("random"):
        n = int(name[6:])
        return random_arm(n, seed=200 + n)
    return urdf_arm(name)


_CACHE: dict = {}


def derived(name: str, drive: bool = True):
    """(pinocchio model, Serial, Regressor), derived once per session."""
    key = (name, drive)
    if key not in _CACHE:
        model = arm(name)
        ch = serial_from_pinocchio(model)
        _CACHE[key] = (model, ch, regressor(ch, drive=drive))
    return _CACHE[key]


def states(n: int, count: int, seed: int):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-3, 3, (count, n))
    qd, qdd = rng.uniform(-2, 2, (count, n)), rng.uniform(-2, 2, (count, n))
    qd[0, :] = 0.0  # sign(0) = 0: the Coulomb column vanishes at rest
    return q, qd, qdd


def rnea_numeric(ch, q, qd, qdd) -> np.ndarray:
    """kr6gen.derive.recursive.rnea evaluated at samples (N, n)."""
    B = Binder()
    tau = rc.rnea(ch, B)
    fn = Compiled((*ch.q, *ch.s, *ch.c, *ch.qd, *ch.qdd), B.defs, tau)
    cols, _ = state_inputs(ch, q, qd, qdd)
    return fn.array(*cols)


def drive_terms(drive, qd, qdd) -> np.ndarray:
    """I_a qdd + F_v qd + F_c sign(qd) + F_o, per joint, written out."""
    d = np.asarray(drive)
    return d[:, 0] * qdd + d[:, 1] * qd + d[:, 2] * np.sign(qd) + d[:, 3]


def torque_scale(Y, pi) -> float:
    return float(np.max(np.sum(np.abs(Y * pi), axis=-1)))


@pytest.mark.parametrize("name", ARMS)
def test_regressor_against_pinocchio(name):
    """Y's link columns equal computeJointTorqueRegressor (same parameter order)
    and Pinocchio's rnea is Y pi."""
    model, ch, reg = derived(name)
    n = ch.n
    data = model.createData()
    q, qd, qdd = states(n, 4, seed=n)
    Y = reg.numeric(q, qd, qdd)
    pi = pi_from_serial(ch)
    for k in range(q.shape[0]):
        ref = np.reshape(pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k]),
                         (n, 10 * n))
        err = np.max(np.abs(Y[k][:, :10 * n] - ref)) / np.max(np.abs(ref))
        assert err <= REL, f"{name}: Y against Pinocchio's regressor, relative {err:.2e}"
        tau = pin.rnea(model, data, q[k], qd[k], qdd[k])
        err = np.max(np.abs(Y[k][:, :10 * n] @ pi - tau)) / torque_scale(Y[k][:, :10 * n], pi)
        assert err <= REL, f"{name}: Y pi against Pinocchio's rnea, relative {err:.2e}"


@pytest.mark.parametrize("name", ARMS)
@pytest.mark.parametrize("drive", [False, True])
def test_Y_pi_is_the_inverse_dynamics(name, drive):
    """Y pi = rnea (+ the drive terms), the Coulomb term with the exact sign."""
    _, ch, reg = derived(name, drive)
    n = ch.n
    q, qd, qdd = states(n, 5, seed=10 + n)
    Y = reg.numeric(q, qd, qdd)
    rng = np.random.default_rng(n)
    dr = rng.uniform(0.1, 2.0, (n, 4)) * np.array([1, 1, 1, rng.choice([-1, 1])])
    pi = pi_from_serial(ch, dr if drive else None)
    assert Y.shape == (5, n, len(pi))
    ref = rnea_numeric(ch, q, qd, qdd)
    if drive:
        ref = ref + drive_terms(dr, qd, qdd)
    for k in range(5):
        err = np.max(np.abs(Y[k] @ pi - ref[k])) / torque_scale(Y[k], pi)
        assert err <= REL, f"{name}, drive={drive}: relative {err:.2e} at sample {k}"
    if drive:  # at rest the Coulomb columns are exactly 0
        cols = [10 * n + 4 * j + 2 for j in range(n)]
        assert np.all(Y[0][:, cols] == 0.0)


def test_kr6_chain_from_the_model_file():
    """serial_from_model (joint frames, Fu's link frames, the payload merged)
    gives the torques of the independent float Newton-Euler of
    tests/reference/rnea.py, which reads the model file's factors itself."""
    model = load_model()
    ch = serial_from_model(model)
    reg = regressor(ch, drive=False)
    q, qd, qdd = states(3, 6, seed=3)
    Y = reg.numeric(q, qd, qdd)
    pi = model_pi(model)
    for k in range(6):
        ref = float_rnea.inverse_dynamics(model, q[k], qd[k], qdd[k])
        err = np.max(np.abs(Y[k] @ pi - ref)) / torque_scale(Y[k], pi)
        assert err <= REL


def test_parameter_order_and_units():
    _, ch, reg = derived("random3")
    names = [p.name for p in reg.params]
    assert names[:10] == ["m1", "mc_x1", "mc_y1", "mc_z1", "I_xx1", "I_xy1", "I_yy1",
                          "I_xz1", "I_yz1", "I_zz1"]
    assert names[30:34] == ["I_a1", "F_v1", "F_c1", "F_o1"]
    for p in reg.params:
        kind = ch.joints[p.joint - 1].kind
        if p.kind == "F_c":
            assert p.unit == ("N m" if kind == "R" else "N")
    assert {p.unit for p in reg.params[:30]} == {"kg", "kg m", "kg m^2"}


def test_seven_joints_derive_in_seconds():
    """The Binder keeps the derivation linear in n: 7 joints well under 10 s
    (about 0.3 s on the reference machine; a fully expanded derivation takes
    minutes)."""
    import time

    model = arm("random7")
    t0 = time.process_time()
    reg = regressor(serial_from_pinocchio(model))
    assert time.process_time() - t0 < 10.0
    assert len(reg.defs) < 400


# ---------------------------------------------------------------------------
# base parameters

_BASE: dict = {}


def based(name: str):
    if name not in _BASE:
        _BASE[name] = base_parameters(derived(name)[2])
    return _BASE[name]


def pinocchio_rank(model, count: int, seed: int) -> int:
    """The rank of Pinocchio's regressor beside the drive columns written out
    (qdd_j, qd_j, sign(qd_j), 1 in joint j's row), stacked at random states:
    the number of identifiable combinations, from an independent code."""
    data = model.createData()
    n = model.nq
    q, qd, qdd = states(n, count + 1, seed)
    rows = []
    for k in range(1, count + 1):
        drive = np.zeros((n, 4 * n))
        for j in range(n):
            drive[j, 4 * j:4 * j + 4] = [qdd[k, j], qd[k, j], np.sign(qd[k, j]), 1.0]
        Yp = pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k])
        rows.append(np.hstack([np.reshape(Yp, (n, 10 * n)), drive]))
    W = np.vstack(rows)
    nrm = np.linalg.norm(W, axis=0)
    W = W[:, nrm > 1e-12 * nrm.max()]  # identically zero columns (rounding noise)
    s = np.linalg.svd(W / np.linalg.norm(W, axis=0), compute_uv=False)
    return int(np.sum(s > 1e-9 * s[0]))


@pytest.mark.parametrize("name", ARMS)
def test_base_parameters(name):
    """rank(Y_b) = r at fresh states; the link part of r equals the rank of
    Pinocchio's stacked regressor; Y_b (M pi) = Y pi for random pi."""
    model, ch, reg = derived(name)
    bp = based(name)
    n, r = ch.n, bp.r
    q, qd, qdd = states(n, 3 * r // n + 10, seed=99)
    q, qd, qdd = q[1:], qd[1:], qdd[1:]  # away from qd = 0
    Yb = bp.numeric(q, qd, qdd)
    s = np.linalg.svd((Yb / np.linalg.norm(Yb, axis=(0, 1))).reshape(-1, r), compute_uv=False)
    # full column rank, with the gap the numeric step saw: the weakest base
    # column is far above rounding (1e-9), every dropped one at rounding level
    assert s[-1] / s[0] > 1e-9, f"{name}: Y_b is rank deficient"
    assert bp.rank_gap[0] > 1e-6 > 1e-12 > bp.rank_gap[1]
    assert r == pinocchio_rank(model, 3 * r // n + 10, 5)
    Y = reg.numeric(q, qd, qdd)
    rng = np.random.default_rng(7)
    for _ in range(3):
        pi = rng.normal(size=len(reg.params))
        lhs = np.einsum("kir,r->ki", Yb, bp.beta(pi))
        rhs = np.einsum("kip,p->ki", Y, pi)
        scale = max(torque_scale(Y[k], pi) for k in range(len(q)))
        assert np.max(np.abs(lhs - rhs)) / scale <= REL
    # the standard parameters are partitioned
    assert sorted(bp.base + bp.dependent + bp.unidentifiable) == list(range(len(reg.params)))


def test_exact_regrouping_of_the_kr6():
    """The KR 6 (exact chain: its turns are multiples of pi/2): the grouping is
    the textbook one for two parallel axes at distance L3 (Khalil & Dombre):
    m3 regroups into body 2 as a point mass at (L3, 0, 0) of frame 2, so
        mc_x2 + L3 m3,   I_zz2 + L3^2 m3,   I_xx2 - I_yy2 - L3^2 m3
    with L3 and L3^2 the exact binary values; I_a1 joins I_zz1 (both multiply
    qdd_1 alone); and the counts are 15 link and 10 drive parameters."""
    model = load_model()
    reg = regressor(serial_from_model(model))
    bp = base_parameters(reg)
    L3 = Fraction(model.lengths["L3"])
    names = [p.name for p in reg.params]
    col = {nm: i for i, nm in enumerate(names)}
    M = bp.map_exact
    row = {names[b]: M[k] for k, b in enumerate(bp.base)}
    assert row["mc_x2"][col["m3"]] == L3
    assert row["I_zz2"][col["m3"]] == L3 * L3
    assert row["I_xx2"][col["m3"]] == -L3 * L3 and row["I_xx2"][col["I_yy2"]] == -1
    assert row["I_zz1"][col["I_a1"]] == 1
    assert bp.r == 25 and sum(1 for b in bp.base if b < 30) == 15
    assert bp.defect == 0.0
    assert "mc_x2 + 0.68 m3" in bp.names


def test_exact_check_by_chain():
    """Chains of exact rotations (the Panda's and the random chain with turns by
    multiples of pi/2) pass the exact check with residual 0; the UR5's rpy
    rotations are orthonormal only to ~1e-23, random turns of 0.3 rad to
    ~1e-16, and their residual stays below DEFECT_FACTOR n delta."""
    for name in ("panda", "random2"):
        bp = based(name)
        assert bp.defect == 0.0 and bp.residual == 0.0
    bp = based("ur5")
    assert 0 < bp.defect < 1e-20
    for name in ("ur5", "random7"):
        bp = based(name)
        n = derived(name)[1].n
        assert bp.residual <= float(basemod.DEFECT_FACTOR) * n * bp.defect


def test_a_wrong_selection_is_caught(monkeypatch):
    """The exact step refuses a numeric selection that keeps a dependent column
    (here: the rank tolerance loosened until rounding noise counts as rank)."""
    _, ch, reg = derived("random3")
    monkeypatch.setattr(basemod, "RANK_TOL", 1e-18)
    with pytest.raises(basemod.BaseError):
        base_parameters(reg)


def test_base_regressor_as_an_ir_block():
    """The base regressor's (defs, entries) go through kr6gen.codegen.ir.build_block
    as the C kernels will (prologue s_j, c_j; sg_j computed before the block):
    the block, evaluated operation by operation, equals Y_b, relative 1e-12
    (both in double; CSE and re-association change the rounding only, a few
    ulps of the entries' scale), and has fewer operations than the
    unCSE'd block."""
    from kr6gen.codegen.ir import build_block
    from kr6gen.identify.bench import block_function

    model = load_model()
    reg = regressor(serial_from_model(model))
    bp = base_parameters(reg)
    names, pro = reg.names(), reg.prologue()
    blk = build_block(bp.outputs("Yb"), names, prologue=pro, defs=reg.defs)
    plain = build_block(bp.outputs("Yb"), names, prologue=pro, defs=reg.defs, cse=False)
    assert blk.ops.total < plain.ops.total
    f = block_function(blk, "Yb", 3 * bp.r, [(s, f"qd[{j}]") for j, (s, _) in
                                             enumerate(reg.sign_inputs())])
    q, qd, qdd = states(3, 6, seed=8)
    Yb = bp.numeric(q, qd, qdd)
    for k in range(6):
        got = np.array(f(*(list(map(float, x[k])) for x in (q, qd, qdd)))).reshape(3, bp.r)
        assert np.max(np.abs(got - Yb[k])) <= REL * np.max(np.abs(Yb[k]))
