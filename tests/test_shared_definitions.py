"""The algorithms that several parts of kr6gen read from one definition, each against
an oracle of its own: the exact constant rotations (kr6gen.derive.serial), the drive
trains' terms (kr6gen.derive.drive), the ten standard parameters and their
pseudo-inertia (kr6gen.parameters), the 3R closed form in mpmath
(kr6gen.verify.ik_exact) and the finite-difference geometric Jacobian
(kr6gen.ik.opw.ChainFK.jacobian)."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from fractions import Fraction
from pathlib import Path

import mpmath
import numpy as np
import pytest
import sympy as sp

from kr6gen.derive.drive import drive_terms
from kr6gen.derive.serial import constant_factor, exact_angle, is_quarter_turn
from kr6gen.model import Factor, load_model
from kr6gen.parameters import INERTIA_INDEX, PARAMETERS, inertia_tensor, pseudo_inertia
from kr6gen.symbolic.ik import IKGeometry, match_chain
from kr6gen.verify.ik_exact import law_of_cosines_mp

DATA = Path(__file__).resolve().parent / "data"
U = 2.0 ** -53


# -- exact constant rotations ----------------------------------------------------


def test_quarter_turns_exact_other_angles_the_doubles():
    """k pi/2 (as the double the model file's text gives) is exactly (cos, sin) in
    {0, +-1}; 1e-9 rad off it is not snapped; another angle is the exact rational
    of libm's double, within 1 ulp (2^-52 below 1) of cos and sin in mpmath."""
    table = [(1, 0), (0, 1), (-1, 0), (0, -1)]
    for k in range(-8, 9):
        v = k * math.pi / 2
        assert is_quarter_turn(v) and exact_angle(v) == table[k % 4]
        assert not is_quarter_turn(v + 1e-9)
    for v in (0.3, -1.234, 2.5, 1e-9, math.pi / 2 + 1e-9):
        c, s = exact_angle(v)
        assert isinstance(c, sp.Rational) and c == sp.Rational(math.cos(v))
        with mpmath.workdps(30):
            assert abs(mpmath.mpf(c.p) / c.q - mpmath.cos(v)) <= 2.0 ** -52
            assert abs(mpmath.mpf(s.p) / s.q - mpmath.sin(v)) <= 2.0 ** -52


def test_constant_factor_matrices():
    """Rx(pi/2), Ry(-pi/2), Rz(pi) as their integer matrices written out; a
    translation holds the double's exact value."""
    cases = {("Rx", math.pi / 2): [[1, 0, 0], [0, 0, -1], [0, 1, 0]],
             ("Ry", -math.pi / 2): [[0, 0, -1], [0, 1, 0], [1, 0, 0]],
             ("Rz", math.pi): [[-1, 0, 0], [0, -1, 0], [0, 0, 1]]}
    for (kind, v), R in cases.items():
        M = constant_factor(Factor(kind, None, v, ""))
        assert M[:3, :3] == sp.Matrix(R) and M[:3, 3] == sp.zeros(3, 1)
        assert M[3, :] == sp.Matrix([[0, 0, 0, 1]])
    T = constant_factor(Factor("Ty", None, 0.3, "0.3"))
    assert T[1, 3] == sp.Rational(Fraction(0.3)) and T[:3, :3] == sp.eye(3)


# -- drive trains ----------------------------------------------------------------


def test_drive_terms_from_the_model_file():
    """The SCARA's rotor inertias and friction against its model file read here
    (tomllib): I_a = G^2 I_m, (2 pi G)^2 I_m for the prismatic quill; tau_f = F_v qd +
    F_c sign(qd) + F_o with sign(0) = 0.  Both sides from the same doubles: the
    exact rationals against float arithmetic of at most 4 roundings, relative 8 u."""
    model = load_model(DATA / "scara.toml")
    raw = tomllib.loads((DATA / "scara.toml").read_text())["joints"]
    qd = sp.symbols("v1:5", real=True)
    dr = drive_terms(model, qd)
    assert dr.has_rotor and dr.has_friction
    for vel in ([0.7, -1.3, 0.0, 2.0], [-0.2, 0.0, 0.4, -3.0]):
        sub = dict(zip(qd, vel))
        for j, t in enumerate(raw):
            d = t["drive"]
            g = d["gear_ratio"] * (2 * math.pi if t.get("type") == "prismatic" else 1.0)
            ia = g * g * d["rotor_inertia"]
            assert abs(float(dr.rotor[j]) - ia) <= 8 * U * ia
            want = (d["viscous"] * vel[j] + d["coulomb"] * float(np.sign(vel[j]))
                    + d.get("friction_offset", 0.0))
            got = float(dr.friction[j].subs(sub))
            assert abs(got - want) <= 8 * U * (abs(d["viscous"] * vel[j]) + d["coulomb"] + 0.1)
    D = sp.Matrix(4, 4, lambda i, k: sp.Symbol(f"D{i}{k}"))
    M = dr.mass_matrix(D)
    assert all(M[4 * i + k] - D[i, k] == (dr.rotor[i] if i == k else 0)
               for i in range(4) for k in range(4))
    qdd = sp.symbols("a1:5")
    assert dr.torques([0] * 4, qdd) == [dr.rotor[i] * qdd[i] + dr.friction[i] for i in range(4)]
    off = drive_terms(dataclasses.replace(model, friction=False), qd)  # [dynamics] friction = false
    assert not off.has_friction and off.rotor == dr.rotor


# -- the ten standard parameters ---------------------------------------------------


def _point_masses(rng, n=5):
    pts = [(Fraction(int(rng.integers(1, 9)), 4),
            [Fraction(int(rng.integers(-40, 41)), 64) for _ in range(3)]) for _ in range(n)]
    return pts


def test_pseudo_inertia_of_point_masses():
    """A body of point masses: its ten parameters from the definitions (m = sum m_i,
    mc = sum m_i r_i, I = sum m_i (|r_i|^2 1 - r_i r_i^T), I_xy = -sum m x y) and
    its pseudo-inertia sum m_i [r_i; 1] [r_i; 1]^T, both in exact rationals: equal.
    The same in doubles within the rounding of tr(I)/2 - I_aa (three roundings of
    terms at most sum |I_aa|: 3.01 u sum |I_aa|) and exact elsewhere."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        pts = _point_masses(rng)
        m = sum(w for w, _ in pts)
        mc = [sum(w * r[a] for w, r in pts) for a in range(3)]
        I = [[sum(w * ((sum(x * x for x in r) if a == b else 0) - r[a] * r[b]) for w, r in pts)
              for b in range(3)] for a in range(3)]
        p = [m, *mc] + [I[a][b] for a, b in INERTIA_INDEX.values()]
        J = [[sum(w * ([*r, 1][a]) * ([*r, 1][b]) for w, r in pts) for b in range(4)]
             for a in range(4)]
        assert pseudo_inertia(p) == J
        assert inertia_tensor(p) == I
        Jf = pseudo_inertia([float(x) for x in p])
        tol = 3.01 * U * float(sum(abs(I[a][a]) for a in range(3)))
        for a in range(4):
            for b in range(4):
                assert abs(Jf[a][b] - float(J[a][b])) <= (tol if a == b < 3 else 0.0)


def test_payload_and_regressor_share_the_order():
    """A payload's ten parameters (kr6gen.payload.payload_parameters, from m, c, I_c)
    read back by the regressor's pi_from_serial from a one-body chain built from
    their pseudo-inertia: the same ten doubles, in the same order (exactly: the
    pseudo-inertia and the body from it are exact rationals of those doubles)."""
    from kr6gen.derive.serial import SJoint, Serial, body_from_pseudo
    from kr6gen.identify.regressor import LINK_KINDS, pi_from_serial
    from kr6gen.payload import PARAMETERS as P2, payload_parameters, pseudo_exact

    assert LINK_KINDS == PARAMETERS == P2
    Ic = np.array([[0.02, -0.001, 0.003], [-0.001, 0.03, 0.0005], [0.003, 0.0005, 0.025]])
    p = payload_parameters(1.7, [0.01, -0.02, 0.05], Ic)
    J = sp.Matrix([[sp.Rational(x) for x in row] for row in pseudo_exact(p)])
    ser = Serial([SJoint("R", 2, 1, sp.ImmutableMatrix(sp.eye(4)))], [body_from_pseudo(J)],
                 sp.ImmutableMatrix(sp.eye(4)), (0, 0, 0))
    assert pi_from_serial(ser).tolist() == p.tolist()


# -- the 3R closed form in mpmath ------------------------------------------------------


def _fk_mp(geo, q):
    """The wrist centre of the 3R shape (kr6gen.symbolic.ik.match_chain's chain),
    written from the chain here: t = q + (0, alpha, beta), the arm's radius
    r = L2 + L3 cos t1 + L4 cos(t1 + t2) along (cos t0, sin t0), height
    L1 + L3 sin t1 + L4 sin(t1 + t2)."""
    t0, t1, t2 = q[0], q[1] + mpmath.mpf(geo.alpha), q[2] + mpmath.mpf(geo.beta)
    r = geo.L2 + geo.L3 * mpmath.cos(t1) + geo.L4 * mpmath.cos(t1 + t2)
    return [r * mpmath.cos(t0), r * mpmath.sin(t0),
            geo.L1 + geo.L3 * mpmath.sin(t1) + geo.L4 * mpmath.sin(t1 + t2)]


def _circ(a, b):
    d = abs(mpmath.fmod(a - b, 2 * mpmath.pi))
    return min(d, 2 * mpmath.pi - d)


def test_law_of_cosines_round_trip_in_mpmath():
    """The KR 6's closed form at the 50-digit FK of random q with |sin t2| >= 0.05 and
    the arm's radius |r| >= 0.05 m: q back on the circle within 1e-40 (50 digits,
    conditioned by 1/|sin t2| <= 20 and 1/|r| <= 20); the target beyond the reach
    None; on the base axis t0 the caller's."""
    geo = match_chain(load_model())
    rng = np.random.default_rng(11)
    n = 0
    with mpmath.workdps(50):
        while n < 40:
            q = [mpmath.mpf(float(x)) for x in rng.uniform(-3, 3, 3)]
            t1, t2 = q[1] + mpmath.mpf(geo.alpha), q[2] + mpmath.mpf(geo.beta)
            r = geo.L2 + geo.L3 * mpmath.cos(t1) + geo.L4 * mpmath.cos(t1 + t2)
            if abs(mpmath.sin(t2)) < 0.05 or abs(r) < 0.05:
                continue
            n += 1
            branch = (1 if mpmath.sin(t2) > 0 else 0) | (2 if r < 0 else 0)
            got = law_of_cosines_mp(_fk_mp(geo, q), geo, branch, 50)
            assert got is not None and not got.base_axis
            assert max(_circ(a, b) for a, b in zip(got.q, q)) <= 1e-40, (q, branch)
        far = [mpmath.mpf(geo.L2 + geo.L3 + geo.L4 + 0.1), mpmath.mpf(0), mpmath.mpf(geo.L1)]
        assert law_of_cosines_mp(far, geo, 0, 50) is None
        axis = law_of_cosines_mp([0, 0, mpmath.mpf(geo.L1 + 0.5)], geo, 2, 50, base_angle=0.25)
        assert axis is not None and axis.base_axis and axis.q[0] == mpmath.mpf(0.25)


def test_law_of_cosines_with_the_kernels_constants():
    """cos t2 from SUMSQ = L3^2 + L4^2 and INV2L3L4 = 1 / (2 L3 L4) (the fixed-point
    kernel's form) is the same closed form: with L3 = 0.5, L4 = 1 both constants
    are exact doubles (1.25 and 1), and the angles agree within 1e-45 (50 digits)."""
    geo = IKGeometry(0.4, 0.025, 0.5, 1.0, -math.pi / 2, 0.1)
    rng = np.random.default_rng(12)
    with mpmath.workdps(50):
        for _ in range(10):
            q = [mpmath.mpf(float(x)) for x in rng.uniform(-2, 2, 3)]
            p = _fk_mp(geo, q)
            for branch in range(4):
                a = law_of_cosines_mp(p, geo, branch, 50)
                b = law_of_cosines_mp(p, geo, branch, 50, c2_constants=(1.25, 1.0))
                assert (a is None) == (b is None)
                if a is not None:
                    assert max(abs(x - y) for x, y in zip(a.q, b.q)) <= 1e-45


# -- the finite-difference geometric Jacobian --------------------------------------------


def test_chain_fk_jacobian_against_pinocchio():
    """ChainFK.jacobian of the UR5 (example-robot-data, Pinocchio's URDF parser and
    its joint placements as the Serial) against Pinocchio's joint Jacobian of the
    last joint, LOCAL_WORLD_ALIGNED, with the angular rows scaled by L = 0.7 m.
    Tolerance per entry: truncation h^2 M3 / 6 plus rounding 16 n u M / h, h = 1e-6,
    n = 6 factors, M = M3 = 1 + the sum of the joint offsets (a bound on every FK
    entry and on its third derivatives): 1.1e-8 M."""
    pin = pytest.importorskip("pinocchio")
    from reference.pinocchio_chain import serial_from_pinocchio
    from reference.pinocchio_urdf import erd

    from kr6gen.ik.opw import ChainFK

    model = pin.buildModelFromUrdf(str(erd("ur_description/urdf/ur5_robot.urdf")))
    data = model.createData()
    fk = ChainFK(serial_from_pinocchio(model))
    M = 1.0 + sum(float(np.linalg.norm(model.jointPlacements[j].translation))
                  for j in range(1, model.njoints))
    h, n, L = 1e-6, 6, 0.7
    tol = h * h * M / 6 + 16 * n * U * M / h
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.uniform(-3, 3, model.nq)
        pin.computeJointJacobians(model, data, q)
        Jp = pin.getJointJacobian(model, data, model.njoints - 1, pin.LOCAL_WORLD_ALIGNED)
        A = fk.jacobian(q, L)
        assert np.max(np.abs(A[:3] - Jp[:3])) <= tol
        assert np.max(np.abs(A[3:] - L * Jp[3:])) <= L * tol
