"""The paper's printed errors, as docs/PAPER.md states them, measured.

docs/PAPER.md says, section by section, what Archila & Dutra (2008) print, what is
right, and which test checks it. Most corrections are checked where kr6gen uses
them (tests/test_kinematics.py, test_ik.py, test_model.py, test_dynamics.py, ...);
this module checks the statements about what the paper prints: that the printed
form is wrong, and by how much, so that the account in docs/PAPER.md stays true.
Plain numpy, no generation: the whole module takes about a second.

Tolerances: where a printed form is compared with a correct one, the test asserts
a gross difference (millimetres, tens of percent), many orders of magnitude above
the double rounding of either computation (below 1e-12 m and 1e-12 relative for
these few-operation formulas on an arm of 1.6 m).
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest


from kr6gen.reporting import document
from kr6gen.symbolic.ik import branch_of, fk_eq10, match_chain
from kr6gen.verify import cases

try:
    from tests.reference import rnea
except ImportError:  # tests/ itself on sys.path (pytest's rootdir-less "prepend" import)
    from reference import rnea

PAPER_MD = Path(__file__).resolve().parents[1] / "docs" / "PAPER.md"
SOLVED = 1e-9  # m: a residual this small is a solution (the kernels' f64 resolution)


@pytest.fixture(scope="module")
def geo(model):
    """The closed form's geometry of the built-in model (no kernel derivation)."""
    return match_chain(model)


def section(n: int) -> str:
    text = PAPER_MD.read_text(encoding="utf-8")
    m = re.search(rf"^## {n}\. .*?(?=^## \d+\. |\Z)", text, flags=re.M | re.S)
    assert m, f"docs/PAPER.md has no section {n}"
    return m.group(0)


# --------------------------------------------------------------------------
# section 1: the chain, eq. (10), the KUKA axes


def test_1_eq2_without_its_fixed_quarter_turns_is_eq10(model, geo):
    """Dropping Rz(pi/2) and Rz(-pi/2) from eq. (2) gives eq. (10) with t = q."""
    kept = [f for f in model.chain if not (f.kind == "Rz" and f.joint is None)]
    assert len(kept) == len(model.chain) - 2
    stripped = dataclasses.replace(model, chain=tuple(kept))
    for q in cases.joint_samples(model, 50, seed=1):
        assert np.abs(rnea.fk(stripped, q)[:3, 3] - fk_eq10(geo, q)).max() < 1e-12
        assert np.abs(rnea.fk(model, q)[:3, 3] - fk_eq10(geo, geo.q_to_t(q))).max() < 1e-12


def test_1_kuka_axes_in_eq10_angles(model, geo):
    """t0 = -A1, t1 = -A2, t2 = -A3 - delta, delta = atan2(0.035, 0.670), from the model's
    axis_sign and axis_offset: and the A-axis ranges map to t1 in [-35, 155] deg,
    t2 in [-157, 127] deg."""
    delta = math.atan2(0.035, 0.670)
    assert math.degrees(delta) == pytest.approx(2.99, abs=5e-3)
    A = np.radians([30.0, -70.0, 45.0])
    q = np.array([j.axis_sign * a + j.axis_offset for j, a in zip(model.joints, A)])
    t = geo.q_to_t(q)
    assert np.allclose(t, [-A[0], -A[1], -A[2] - delta], atol=1e-15)
    lo, hi = np.degrees(geo.q_to_t(model.lower)), np.degrees(geo.q_to_t(model.upper))
    d = math.degrees(delta)
    # A1 +-185, A2 -155..35, A3 -130..154 deg, each axis turned the other way
    assert np.allclose(lo, [-185.0, -35.0, -154.0 - d], atol=1e-9)
    assert np.allclose(hi, [185.0, 155.0, 130.0 - d], atol=1e-9)
    assert round(lo[2]) == -157 and round(hi[2]) == 127


# --------------------------------------------------------------------------
# section 2: the closed-form IK of eqs. (3)-(6)


def _quadratic(geo, p, signs, b_uses_D: bool, ending: str):
    """Eqs. (3)-(6) as printed (b = 4 Z L4 D) or corrected (b = 4 Z L4 d), ending in the
    printed asin or in atan2; signs = (sign in eq. 3, sign in eq. 5). None where the
    method has no real solution."""
    L1, L2, L3, L4 = geo.L1, geo.L2, geo.L3, geo.L4
    x, y, z = p
    t0 = math.atan2(y, x)
    X, Z = math.hypot(x, y) - L2, z - L1
    D = L4**2 - L3**2 - X**2 - Z**2
    A, B, C = 4 * X**2 * L3**2 + 4 * Z**2 * L3**2, 4 * Z * L3 * D, D**2 - 4 * X**2 * L3**2
    d = L3**2 - L4**2 - X**2 - Z**2
    a, c = 4 * X**2 * L4**2 + 4 * Z**2 * L4**2, d**2 - 4 * X**2 * L4**2
    b = 4 * Z * L4 * (D if b_uses_D else d)
    if B * B - 4 * A * C < 0 or b * b - 4 * a * c < 0:
        return None
    s1 = (-B + signs[0] * math.sqrt(B * B - 4 * A * C)) / (2 * A)
    s12 = (-b + signs[1] * math.sqrt(b * b - 4 * a * c)) / (2 * a)
    if ending == "asin":
        if abs(s1) > 1 or abs(s12) > 1:
            return None
        t1 = math.asin(s1)
        return np.array([t0, t1, math.asin(s12) - t1])
    t1 = math.atan2(s1, -(D + 2 * L3 * Z * s1) / (2 * L3 * X))
    return np.array([t0, t1, math.atan2(s12, -(d + 2 * L4 * Z * s12) / (2 * L4 * X)) - t1])


@pytest.fixture(scope="module")
def front_targets(model, geo):
    """Configurations within the joint limits whose target lies in front of the base
    axis (the family eqs. 3-6 describe), with their targets and elbows."""
    out = []
    for q in cases.joint_samples(model, 4000, seed=2008):
        if not branch_of(geo, q) & 2:
            t = geo.q_to_t(q)
            out.append((t, fk_eq10(geo, t), math.sin(t[2]) < 0))
    return out


def _residual(geo, t, p):
    return np.inf if t is None else float(np.linalg.norm(fk_eq10(geo, t) - p))


def test_2_printed_eq6_misses_every_target(geo, front_targets):
    """With b = 4 Z L4 D as printed no configuration is recovered, even ending in atan2:
    the solution misses its target by centimetres (the median) to most of a metre, and
    never comes within 0.01 mm."""
    res = np.array([_residual(geo, _quadratic(geo, p, (1, -1) if up else (-1, 1), True,
                                              "atan2"), p) for t, p, up in front_targets])
    assert (res > 1e-5).all()
    assert np.median(res) > 1e-2 and res.max() > 0.5


def test_2_asin_loses_the_quadrant(geo, front_targets):
    """Even with b corrected, the printed asin recovers only about half the
    configurations; atan2 recovers them all (but near X = 0, where c1 divides by X)."""
    by_asin = by_atan2 = 0
    for t, p, up in front_targets:
        signs = (1, -1) if up else (-1, 1)
        by_asin += _residual(geo, _quadratic(geo, p, signs, False, "asin"), p) < SOLVED
        by_atan2 += _residual(geo, _quadratic(geo, p, signs, False, "atan2"), p) < SOLVED
    n = len(front_targets)
    assert 0.45 < by_asin / n < 0.65
    assert by_atan2 >= n - 3


def test_2_the_sign_pairs_and_the_elbow(geo, front_targets):
    """(+ in eq. 3, - in eq. 5) and (-, +) give the two elbows, (+, +) and (-, -) nothing;
    which pair is elbow up depends on the side of the A2 axis the target lies on: elbow
    up (t2 < 0) for (+, -) where X > 0, elbow down where X < 0."""
    seen = set()
    for t, p, up in front_targets:
        X = math.hypot(p[0], p[1]) - geo.L2
        for signs in ((1, 1), (-1, -1)):
            assert _residual(geo, _quadratic(geo, p, signs, False, "atan2"), p) > SOLVED
        for signs in ((1, -1), (-1, 1)):
            sol = _quadratic(geo, p, signs, False, "atan2")
            if _residual(geo, sol, p) > SOLVED:
                continue  # X within rounding of 0
            sol_up = math.sin(sol[2]) < 0
            assert sol_up == ((signs == (1, -1)) == (X > 0)), (t, signs, X)
            seen.add((signs, X > 0))
    assert len(seen) == 4  # both sides of the A2 axis occur within the joint limits


# --------------------------------------------------------------------------
# section 3: eq. (7), Newton's method


def _jacobian_eq10(geo, t):
    t0, t1, t2 = t
    r = geo.L2 + geo.L3 * math.cos(t1) + geo.L4 * math.cos(t1 + t2)
    a = geo.L3 * math.sin(t1) + geo.L4 * math.sin(t1 + t2)
    s12, c12 = math.sin(t1 + t2), math.cos(t1 + t2)
    return np.array([[-r * math.sin(t0), -a * math.cos(t0), -geo.L4 * s12 * math.cos(t0)],
                     [r * math.cos(t0), -a * math.sin(t0), -geo.L4 * s12 * math.sin(t0)],
                     [0.0, geo.L3 * math.cos(t1) + geo.L4 * c12, geo.L4 * c12]])


def test_3_plain_newton_from_home_fails_where_the_kernel_converges(model, geo, c64):
    """Eq. (7) as printed (undamped, uncapped) from KUKA's HOME (A = (0, -90, 90) deg)
    reaches 1 nm within the model's 30 iterations on about 85% of targets (FK of
    configurations uniform within the joint limits); kr6_ik_newton from the same
    start, with its step cap and damping, on about 95%."""
    home = np.array([j.axis_sign * a + j.axis_offset
                     for j, a in zip(model.joints, np.radians([0.0, -90.0, 90.0]))])
    n_iter = model.newton.max_iterations
    plain = kernel = 0
    qs = cases.joint_samples(model, 1000, seed=89)
    for q in qs:
        p = fk_eq10(geo, geo.q_to_t(q))
        t = geo.q_to_t(home)
        for _ in range(n_iter + 1):
            f = fk_eq10(geo, t) - p
            if np.linalg.norm(f) <= SOLVED:
                plain += 1
                break
            with np.errstate(all="ignore"):
                try:
                    t = t - np.linalg.solve(_jacobian_eq10(geo, t), f)
                except np.linalg.LinAlgError:
                    break
        st, _, _ = c64.ik_newton(p, home, SOLVED, n_iter)
        kernel += st >= 0
    assert 0.75 < plain / len(qs) < 0.92
    assert kernel / len(qs) > 0.93 and kernel > plain + 50


# --------------------------------------------------------------------------
# section 4: Tables 1-3


TABLE1 = {"m": 38.767, "xx": 112.0126, "yy": 107.2872, "zz": 16.0, "xy": 7.1702,
          "xz": -22.7151, "yz": -30.4911, "c": (-0.3661, -0.505, 1.55)}
TABLE2 = (0.0, -0.505, 1.35)
TABLE3 = np.array([[2.295, 4.062, 7.170, 0.0], [4.062, 53.840, 22.715, 7.753],
                   [7.170, 22.715, 1.111, 14.195], [0.0, 7.753, 14.195, 38.767]])


def test_4_table1_is_physical_only_with_products_as_integrals():
    m, c = TABLE1["m"], np.array(TABLE1["c"])
    for sign, physical in ((-1.0, True), (1.0, False)):  # tensor entry = sign * printed
        P = np.array([[TABLE1["xx"], sign * TABLE1["xy"], sign * TABLE1["xz"]],
                      [sign * TABLE1["xy"], TABLE1["yy"], sign * TABLE1["yz"]],
                      [sign * TABLE1["xz"], sign * TABLE1["yz"], TABLE1["zz"]]])
        central = P - m * (c @ c * np.eye(3) - np.outer(c, c))  # parallel axis, O -> COM
        w = np.linalg.eigvalsh(central)
        assert (w.min() > 0 and w[0] + w[1] >= w[2]) == physical, (sign, w)
        if physical:
            assert np.abs(w - [0.852, 8.955, 9.053]).max() < 1e-3


def test_4_table3_is_not_a_pseudo_inertia_and_where_its_products_come_from():
    """Eigenvalues -11.9, 3.8, 35.8, 68.3; its products are Table 1's shifted to the A2
    axis point with the formula that holds for a shift from the centre of mass
    (P - m a_i a_j, as if the axis point were the centre of mass), in the axes
    (x', y', z') = (-Y, Z, -X); its last column is m times the centroid seen from the
    axis point in those axes."""
    w = np.linalg.eigvalsh(TABLE3)
    assert np.allclose(w, [-11.9, 3.8, 35.8, 68.3], atol=0.05)
    m, a = TABLE1["m"], np.array(TABLE2)
    shifted = {k: TABLE1[k] - m * a["xyz".index(k[0])] * a["xyz".index(k[1])]
               for k in ("xy", "xz", "yz")}
    # x' = -Y, y' = Z, z' = -X: x'y' = -YZ, x'z' = XY, y'z' = -XZ
    assert TABLE3[0, 1] == round(-shifted["yz"], 3)
    assert TABLE3[0, 2] == round(shifted["xy"], 3)
    assert TABLE3[1, 2] == round(-shifted["xz"], 3)
    cprime = np.array([-1.0, 1.0, -1.0]) * (np.array(TABLE1["c"]) - a)[[1, 2, 0]]
    # printed to 3 decimals; the paper's own product for z' is 14.195 where 38.767 *
    # 0.3661 = 14.193: 3 units of its last digit
    assert np.abs(TABLE3[:3, 3] - m * cprime).max() <= 3e-3


# --------------------------------------------------------------------------
# section 5: Fu's h_ikm without the sum over j


def _fu_coriolis(model, q, qd, full: bool) -> np.ndarray:
    """h_i = qd^T H_i qd from Fu's h_ikm, numerically on the model's link frames; with
    full=False, the KR 6 section's h_ikm = Tr(U_jkm J_j U_ji^T) at j = max(i, k, m) only."""
    joint_frames, link_frames = rnea.frames(model, q)
    A0 = [np.eye(4)] + link_frames
    Qz = np.zeros((4, 4))
    Qz[0, 1], Qz[1, 0] = -1.0, 1.0
    J = []
    for j, link in enumerate(model.links):
        Jj = np.array(link.pseudo)
        if link.frame == "joint":
            T = np.linalg.inv(link_frames[j]) @ joint_frames[j]
            Jj = T @ Jj @ T.T
        J.append(Jj)
    J[-1] = J[-1] + np.array(model.payload.pseudo)

    def A(i, j):
        return np.linalg.solve(A0[i], A0[j])

    def U(j, k):
        return A0[k - 1] @ Qz @ A(k - 1, j)

    def U2(j, k, m):
        a, b = min(k, m), max(k, m)
        return A0[a - 1] @ Qz @ A(a - 1, b - 1) @ Qz @ A(b - 1, j)

    n = model.n
    h = np.zeros(n)
    for i in range(1, n + 1):
        for k in range(1, n + 1):
            for m in range(1, n + 1):
                lo = max(i, k, m)
                js = range(lo, n + 1) if full else (lo,)
                hikm = sum(np.trace(U2(j, k, m) @ J[j - 1] @ U(j, i).T) for j in js)
                h[i - 1] += hikm * qd[k - 1] * qd[m - 1]
    return h


def test_5_h_ikm_needs_the_sum_over_j(model):
    """With the sum, Fu's h agrees with recursive Newton-Euler to rounding; without it,
    as the paper's KR 6 section prints h_ikm, it is off by more than 100% of |h|."""
    qs = cases.joint_samples(model, 60, seed=5)
    qds, _ = cases.velocity_samples(model, 60, seed=6)
    worst = 0.0
    for q, qd in zip(qs, qds):
        ref = rnea.coriolis(model, q, qd)
        full = _fu_coriolis(model, q, qd, True)
        # ~1e3 flops on terms up to |h| (the KR 6's |h| is ~1e2 N m): 1e-12 relative
        assert np.abs(full - ref).max() <= 1e-12 * np.abs(ref).max()
        worst = max(worst, np.linalg.norm(_fu_coriolis(model, q, qd, False) - full)
                    / np.linalg.norm(full))
    assert worst > 1.0


# --------------------------------------------------------------------------
# section 6: the paper's numbers the report quotes


def test_6_table5_arithmetic_and_the_quoted_numbers():
    pulses_per_s = 600.0 / 360.0 * 512
    assert round(pulses_per_s, 2) == 853.33
    assert round(1e3 / pulses_per_s, 2) == document.PERIOD_MS == 1.17
    assert round(360.0 / 512, 3) == 0.703 and round(math.radians(360.0 / 512), 4) == 0.0123
    text = section(6)
    for value in (*document.PAPER.values(), document.TABLE4["max_torque_Nm"],
                  document.TABLE4["max_speed_deg_s"], document.TABLE4["repeatability_mm"]):
        assert f"{value:g}" in text, value
    assert document.TABLE4["mass"] in text


# --------------------------------------------------------------------------
# section 7: the built-in model's defaults


def test_7_reach_and_the_sections_numbers(model, geo):
    text = section(7)
    reach = geo.L2 + geo.L3 + geo.L4
    assert f"{reach:.3f} m" in text
    for k in ("L1", "L2", "L3"):
        assert f"{k} = {model.lengths[k]:.3f}" in text
    assert f"{model.payload.mass:g} kg" in text
    assert f"{math.degrees(model.joints[0].max_speed):g} deg/s" in text


def test_every_test_docs_paper_names_exists():
    """Each test docs/PAPER.md cites as the check of a correction exists."""
    tests = Path(__file__).resolve().parent
    text = PAPER_MD.read_text(encoding="utf-8")
    cited = set(re.findall(r"`tests/(test_\w+\.py)::(test_\w+)", text))
    assert len(cited) >= 20
    for module, name in sorted(cited):
        source = (tests / module).read_text(encoding="utf-8")
        assert re.search(rf"^def {name}\(", source, flags=re.M), f"{module}::{name}"
