"""Closed-form inverse kinematics of six-axis arms with an ortho-parallel basis
and a spherical wrist (Brandstotter, Angerer and Hofbaur, "An analytical
solution of the inverse kinematics problem of industrial serial manipulators
with an ortho-parallel basis and a spherical wrist", Austrian Robotics
Workshop 2014): detection, parameters, proof, reference solution and the C
kernel's renderer.

The family (the paper's Fig. 1).  In the OPW base frame B (z along the axis of
joint 1, origin on it) and with the OPW angles theta, the arm is

    T_opw(theta) = Rz(t1) Tr(a1, b, c1) Ry(t2) Tz(c2) Ry(t3) Tr(a2, 0, c3)
                   Rz(t4) Ry(t5) Rz(t6) Tz(c4)

so at theta = 0 it points straight up: joint 2's axis is parallel to y at
height c1 and a1 in front of joint 1's axis, b to its side; joint 3's axis is c2
above joint 2's; joint 4's axis (the forearm) is parallel to z, a2 in front of
joint 3's axis; the wrist centre W is c3 up it; joint 5's axis is parallel to y
and joint 6's to z through W; the flange is c4 beyond W.  A chain belongs to
the family when its six revolute joints have this geometry: axes 1 and 2
perpendicular, 2 and 3 parallel, 3 and 4 perpendicular, axes 4, 5 and 6 meeting
in one point W with 4 perpendicular to 5 and 5 to 6.

The chain's own angles q (the model file's) and the OPW angles are related by a
sign and an offset per joint, theta_j = sigma_j q_j + o_j, and the chain's base
and end frames by two constant rigid transforms:

    T_chain(q) = B T_opw(theta(q)) E

B is the OPW base frame in the chain's base frame (the identity when the
chain's base z is joint 1's axis and its origin lies on it); E is the chain's
end frame in the OPW flange frame (the identity when the end frame's z is
joint 6's axis and its origin on it).  `detect` derives all of them from the
chain, exactly (sympy rationals), and `prove` shows the identity above
symbolically: both sides are polynomials in s_j = sin q_j, c_j = cos q_j with
rational coefficients, and their difference reduced modulo s_j^2 + c_j^2 - 1 is
the zero polynomial (where the chain's constant rotations are rationals of
doubles, not exactly orthogonal, the sum of the absolute values of the reduced
difference's coefficients bounds the discrepancy for every q).

Conventions chosen, so that the labels mean what they say:

* z_B along joint 1's axis, pointing along the chain base's z where it can
  (then B = identity for a floor-mounted model file);
* "forward" (the arm frame's x) is where the shoulder offset a1 points
  (a1 > 0; when a1 = 0, where the wrist centre lies at q = 0);
* c2 > 0, c3 >= 0 (joint 4's OPW axis points from the elbow to the wrist);
* o4 in [-pi/2, pi/2] (sigma_5 chosen so);
* joint 6's OPW axis points along the end frame's z where it can.

Labels of the 8 solutions, index i = bit 0 | bit 1 | bit 2:

* bit 1, shoulder: 0 front (the wrist centre in front of the arm plane's
  shoulder, t1 = atan2(cy, cx) - atan2(b, r)), 1 back (over the shoulder,
  reaching behind joint 1's axis);
* bit 0, elbow: 0 up, 1 down: the sign of the elbow angle beta = t3 + atan2(a2,
  c3) (0 stretched): up is beta > 0, the bend of the working posture in which
  the elbow lies above the shoulder-wrist line when the wrist centre is in
  front; a back solution with the same bend has its elbow below that line
  (KUKA's status bit for A3 is the same convention);
* bit 2, wrist: 0 t5 >= 0, 1 t5 < 0 (the flipped wrist, t4 + pi, -t5, t6 + pi).

The same bits as kr6_ik's branch (bit 0 elbow down, bit 1 over the shoulder),
with the wrist's added.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import sympy as sp

from ..derive.serial import Serial, rot3

# Statuses the kernels return.  The values of kr6gen/kernels.py's STATUS, plus
# WRIST_SINGULAR, a flag the list does not have yet (16 is the fixed-point
# variant's CLAMPED).
STATUS = {"OK": 0, "BOUNDARY": 1, "BASE_AXIS": 2, "LIMITS": 4, "WRIST_SINGULAR": 32,
          "E_UNREACHABLE": -1, "E_INPUT": -5}
STATUS_DOC = {
    "BOUNDARY": "flag: the wrist centre on a reach boundary within the position resolution "
                "(stretched or folded elbow, or on the cylinder |b| around joint 1's axis): "
                "the law of cosines' argument clamped",
    "BASE_AXIS": "flag: the wrist centre on joint 1's axis (shoulder singularity): q1 kept "
                 "from q_prev (clamped into its limits)",
    "LIMITS": "flag: the solution lies outside the joint limits (the 2 pi representative "
              "nearest them returned)",
    "WRIST_SINGULAR": "flag: |sin t5| at most the orientation resolution (wrist singular, "
                      "t5 = 0 or +-pi): only q4 + q6 (or q4 - q6) is determined; the split "
                      "nearest q_prev within the limits returned",
    "E_UNREACHABLE": "error: no solution on this shoulder side or elbow (the wrist centre "
                     "out of reach); q = q_prev",
    "E_INPUT": "error: non-finite input, or R not orthonormal within the stated tolerance; "
               "q = q_prev (0 where q_prev is not finite)",
}


# ---------------------------------------------------------------------------
# Detection
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Refusal:
    """Why a chain is not of the family: the property, the joint it concerns
    (1-based; None for the chain as a whole) and a sentence."""
    prop: str
    joint: int | None
    reason: str

    def __str__(self) -> str:
        return self.reason


@dataclass(frozen=True)
class Exact:
    """The parameters as the chain gives them, exactly (sympy numbers).

    d2 = (c2 sin o2, c2 cos o2): joint 3's axis from joint 2's in the arm
    plane (x1, z); the angle pairs are (cos o, sin o) of the offsets of joints
    1, 4, 5, 6 and of o23 = o2 + o3, the forearm's direction at q = 0."""
    a1: sp.Expr
    b: sp.Expr
    c1: sp.Expr
    a2: sp.Expr
    c3: sp.Expr
    c4: sp.Expr
    d2: tuple
    pairs: dict  # "o1", "o23", "o4", "o5", "o6" -> (cos, sin)
    B: sp.ImmutableMatrix  # 4x4
    E: sp.ImmutableMatrix  # 4x4
    signs: tuple


@dataclass(frozen=True)
class OPWParams:
    """The seven parameters [m], per joint the sign sigma_j and offset o_j [rad]
    with theta_j = sigma_j q_j + o_j, and the base and end transforms (4x4)."""
    a1: float
    a2: float
    b: float
    c1: float
    c2: float
    c3: float
    c4: float
    signs: tuple[int, ...]
    offsets: tuple[float, ...]
    base: np.ndarray
    tool: np.ndarray
    exact: Exact = field(repr=False)

    def as_dict(self) -> dict:
        return {"a1": self.a1, "a2": self.a2, "b": self.b, "c1": self.c1, "c2": self.c2,
                "c3": self.c3, "c4": self.c4, "signs": list(self.signs),
                "offsets": list(self.offsets), "base": self.base.tolist(),
                "tool": self.tool.tolist()}

    @property
    def k(self) -> float:
        """|joint 3 -> wrist centre| = hypot(a2, c3)."""
        return math.hypot(self.a2, self.c3)

    @property
    def base_identity(self) -> bool:
        return bool(np.array_equal(self.base, np.eye(4)))

    @property
    def tool_identity(self) -> bool:
        return bool(np.array_equal(self.tool, np.eye(4)))

    @property
    def size(self) -> float:
        """An upper bound on |W| and on every length the kernel handles [m]."""
        return (abs(self.a1) + abs(self.b) + abs(self.c1) + self.c2 + abs(self.a2)
                + abs(self.c3) + abs(self.c4) + float(np.linalg.norm(self.base[:3, 3]))
                + float(np.linalg.norm(self.tool[:3, 3])))


@dataclass(frozen=True)
class Proof:
    """The identity T_chain(q) = B T_opw(theta(q)) E, reduced modulo s^2 + c^2 = 1.

    terms: the number of monomials of the reduced difference, over the 12
    entries of [R | p] (0: the identity holds exactly); bound: the largest sum
    of |coefficient| over an entry, a bound on |entry difference| for every q
    (m for the position column, unitless for R)."""
    terms: int
    bound: float
    compared: int  # monomials of the chain's FK, for the record

    @property
    def exact(self) -> bool:
        return self.terms == 0


@dataclass(frozen=True)
class Detection:
    params: OPWParams | None
    refusal: Refusal | None
    proof: Proof | None = None

    @property
    def ok(self) -> bool:
        return self.params is not None and self.proof is not None


def _f(x) -> float:
    return float(sp.N(x, 30))


def _dot(a, b):
    return sum((a[i] * b[i] for i in range(3)), sp.Integer(0))


def _cross(a, b):
    return sp.Matrix([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                      a[0] * b[1] - a[1] * b[0]])


def _norm(a) -> float:
    return math.sqrt(sum(_f(x) ** 2 for x in a))


def _sgn(x: float) -> int:
    return 1 if x >= 0 else -1


def frames_at_zero(ch: Serial):
    """(axes, points, end) at q = 0, exactly: joint j's axis direction (with the
    joint's sign) and a point of it in the base frame, and the end frame (4x4)."""
    T = sp.eye(4)
    axes, points = [], []
    for J in ch.joints:
        T = T * sp.Matrix(J.C)
        axes.append(sp.Matrix([J.sign * T[i, J.axis] for i in range(3)]))
        points.append(sp.Matrix([T[i, 3] for i in range(3)]))
    return axes, points, T * sp.Matrix(ch.end)


def detect(ch: Serial, tol: float = 1e-12) -> Detection:
    """Whether ch is of the family; its parameters and the proof, or the reason
    it is not.  tol: the tolerance of the geometric tests (relative to the
    arm's size for lengths); the proof then decides exactly."""
    if ch.n != 6:
        return Detection(None, Refusal("joints", None, f"the closed form needs 6 joints; the "
                                                        f"chain has {ch.n}"))
    for j, J in enumerate(ch.joints):
        if J.kind != "R":
            return Detection(None, Refusal("prismatic", j + 1, f"joint {j + 1} is prismatic; "
                                                                "the closed form needs six "
                                                                "revolute joints"))
    z, P, Tend = frames_at_zero(ch)
    scale = max(1.0, sum(_norm(P[j + 1] - P[j]) for j in range(5)) + _norm(P[0])
                + _norm(Tend[:3, 3] - P[5]))
    ltol = tol * scale

    # the wrist: axes 4 and 5 meet in W, 6 passes through W, 4 _|_ 5 _|_ 6
    n45 = _cross(z[3], z[4])
    if _norm(n45) <= tol:
        return Detection(None, Refusal("wrist_parallel", 5, "joints 4 and 5: axes parallel; "
                                                            "the wrist is not spherical"))
    d45 = abs(_f(_dot(P[4] - P[3], n45))) / _norm(n45)
    if d45 > ltol:
        return Detection(None, Refusal("wrist_not_intersecting", 5,
                                       f"joints 4 and 5: axes do not intersect (they pass "
                                       f"{d45:.6g} m apart); the wrist is not spherical"))
    if abs(_f(_dot(z[3], z[4]))) > tol:
        ang = math.degrees(math.acos(max(-1.0, min(1.0, _f(_dot(z[3], z[4]))))))
        return Detection(None, Refusal("wrist_not_perpendicular", 5,
                                       f"joints 4 and 5: axes not perpendicular ({ang:.6g} "
                                       "deg); the closed form needs an orthogonal wrist"))
    # W: the point of axis 4 nearest axis 5 (they meet; exact for exact chains)
    w = P[4] - P[3]
    a, bb, c = _dot(z[3], z[3]), _dot(z[3], z[4]), _dot(z[4], z[4])
    d, e = _dot(z[3], w), _dot(z[4], w)
    t = (d * c - bb * e) / (a * c - bb * bb)
    W = P[3] + z[3] * t
    off6 = _cross(W - P[5], z[5])
    d6 = _norm(off6) / _norm(z[5])
    if d6 > ltol:
        return Detection(None, Refusal("wrist_offset", 6,
                                       f"joint 6: its axis passes {d6:.6g} m from the wrist "
                                       "centre (where the axes of joints 4 and 5 meet); the "
                                       "wrist is not spherical (an offset wrist)"))
    if abs(_f(_dot(z[4], z[5]))) > tol:
        ang = math.degrees(math.acos(max(-1.0, min(1.0, _f(_dot(z[4], z[5]))))))
        return Detection(None, Refusal("wrist_not_perpendicular", 6,
                                       f"joints 5 and 6: axes not perpendicular ({ang:.6g} "
                                       "deg); the closed form needs an orthogonal wrist"))
    # the basis
    if abs(_f(_dot(z[0], z[1]))) > tol:
        return Detection(None, Refusal("basis_not_perpendicular", 2,
                                       "joints 1 and 2: axes not perpendicular; the basis "
                                       "is not ortho-parallel"))
    if _norm(_cross(z[1], z[2])) > tol:
        return Detection(None, Refusal("basis_not_parallel", 3,
                                       "joints 2 and 3: axes not parallel; the basis is not "
                                       "ortho-parallel"))
    if abs(_f(_dot(z[2], z[3]))) > tol:
        return Detection(None, Refusal("forearm_not_perpendicular", 4,
                                       "joints 3 and 4: axes not perpendicular (the forearm "
                                       "does not lie in the arm plane)"))

    # -- parameters --------------------------------------------------------------
    ez = sp.Matrix([0, 0, 1])
    ex = sp.Matrix([1, 0, 0])
    s1 = _sgn(_f(_dot(z[0], ez))) if abs(_f(_dot(z[0], ez))) > tol else 1
    zB = z[0] * s1
    OB = P[0] - zB * _dot(P[0], zB)  # the point of axis 1 nearest the chain's origin
    xa = _cross(z[1], zB)  # x1 for sigma_2 = +1
    a1p = _dot(P[1] - OB, xa)
    if abs(_f(a1p)) > ltol:
        s2 = _sgn(_f(a1p))
    else:
        wx = _f(_dot(W - OB, xa))
        s2 = _sgn(wx) if abs(wx) > ltol else 1
    y1 = z[1] * s2
    x1 = _cross(y1, zB)
    a1 = _dot(P[1] - OB, x1)
    c1 = _dot(P[1] - OB, zB)
    b = _dot(W - OB, y1)
    s3 = _sgn(_f(_dot(z[2], y1)))
    d2x, d2z = _dot(P[2] - P[1], x1), _dot(P[2] - P[1], zB)
    if math.hypot(_f(d2x), _f(d2z)) <= ltol:
        return Detection(None, Refusal("no_upper_arm", 3, "joints 2 and 3: axes coincide "
                                                          "(c2 = 0)"))
    c3p = _f(_dot(W - P[2], z[3]))
    s4 = _sgn(c3p) if abs(c3p) > ltol else 1
    u4 = z[3] * s4
    x3 = _cross(y1, u4)
    a2 = _dot(W - P[2], x3)
    c3 = _dot(W - P[2], u4)
    if math.hypot(_f(a2), _f(c3)) <= ltol:
        return Detection(None, Refusal("no_forearm", 4, "the wrist centre lies on joint 3's "
                                                        "axis (hypot(a2, c3) = 0)"))
    o23 = (_dot(u4, zB), _dot(u4, x1))  # cos, sin of t2 + t3 at q = 0
    # sigma_5: the sign that puts o4 in [-pi/2, pi/2] (the other one moves o4,
    # and with it o6, by pi: t4 + pi, -t5, t6 + pi is the same wrist)
    o4 = (_dot(z[4], y1), -_dot(z[4], x3))
    s5 = -1 if (_f(o4[0]) < -tol or (abs(_f(o4[0])) <= tol and _f(o4[1]) < 0)) else 1
    u5 = z[4] * s5
    o4 = (o4[0] * s5, o4[1] * s5)
    x4 = x3 * o4[0] + y1 * o4[1]
    zE, xE, pE = Tend[:3, 2], Tend[:3, 0], Tend[:3, 3]
    ze6 = _f(_dot(z[5], zE))
    s6 = _sgn(ze6) if abs(ze6) > tol else 1
    u6 = z[5] * s6
    o5 = (_dot(u6, u4), _dot(u6, x4))
    x5 = x4 * o5[0] - u4 * o5[1]
    # B: identity when joint 1's axis is the chain's base z
    if _norm(zB - ez) <= tol:
        RB = sp.eye(3)
        o1 = (_dot(x1, ex), _dot(x1, sp.Matrix([0, 1, 0])))
    else:
        RB = sp.Matrix.hstack(x1, y1, zB)
        o1 = (sp.Integer(1), sp.Integer(0))
    # E: identity when the end frame's z is joint 6's axis
    if _norm(zE - u6) <= tol:
        o6 = (_dot(xE, x5), _dot(xE, u5))
        xF, yF = x5 * o6[0] + u5 * o6[1], u5 * o6[0] - x5 * o6[1]
        RF = sp.Matrix.hstack(xF, yF, u6)
        RE = sp.eye(3)
    else:
        o6 = (sp.Integer(1), sp.Integer(0))
        RF = sp.Matrix.hstack(x5, u5, u6)
        RE = RF.T * Tend[:3, :3]
    c4 = _dot(pE - W, u6)
    tE = RF.T * (pE - W - u6 * c4)
    B = sp.eye(4)
    B[:3, :3] = RB
    B[:3, 3] = OB
    E = sp.eye(4)
    E[:3, :3] = RE
    E[:3, 3] = tE
    signs = (s1, s2, s3, s4, s5, s6)
    ex_ = Exact(a1, b, c1, a2, c3, c4, (d2x, d2z),
                {"o1": o1, "o23": o23, "o4": o4, "o5": o5, "o6": o6},
                sp.ImmutableMatrix(B), sp.ImmutableMatrix(E), signs)
    params = numeric(ex_)
    proof = prove(ch, ex_)
    if proof.bound > 1e-12 * scale:
        return Detection(params, Refusal("proof", None,
                                         f"the closed form's FK differs from the chain's by up "
                                         f"to {proof.bound:.3g} ({proof.terms} terms left)"),
                         proof)
    return Detection(params, None, proof)


def _atan2p(pair) -> float:
    return math.atan2(_f(pair[1]), _f(pair[0]))


def _wrap_pi(a: float) -> float:
    return math.remainder(a, 2 * math.pi)


def numeric(ex: Exact) -> OPWParams:
    c2 = math.hypot(_f(ex.d2[0]), _f(ex.d2[1]))
    o2 = math.atan2(_f(ex.d2[0]), _f(ex.d2[1]))
    o23 = _atan2p(ex.pairs["o23"])
    offsets = (_atan2p(ex.pairs["o1"]), o2, _wrap_pi(o23 - o2), _atan2p(ex.pairs["o4"]),
               _atan2p(ex.pairs["o5"]), _atan2p(ex.pairs["o6"]))
    offsets = tuple(0.0 if o == 0 else o for o in offsets)
    B = np.array([[_f(x) for x in ex.B.row(i)] for i in range(4)])
    E = np.array([[_f(x) for x in ex.E.row(i)] for i in range(4)])
    return OPWParams(_f(ex.a1), _f(ex.a2), _f(ex.b), _f(ex.c1), c2, _f(ex.c3), _f(ex.c4),
                     ex.signs, offsets, B, E, ex)


# ---------------------------------------------------------------------------
# The proof
# ---------------------------------------------------------------------------

def _ring():
    from sympy.polys.domains import QQ
    from sympy.polys.rings import ring

    R, *g = ring(",".join([f"s{j}" for j in range(1, 7)] + [f"c{j}" for j in range(1, 7)]), QQ)
    return R, g[:6], g[6:]


def _q(R, x):
    from sympy.polys.domains import QQ

    x = sp.sympify(x)
    if not x.is_Rational:
        raise ValueError(f"not a rational constant: {x}")
    return R(QQ(int(x.p), int(x.q)))


def _mat(R, M) -> list:
    return [[_q(R, M[i, k]) for k in range(M.shape[1])] for i in range(M.shape[0])]


def _mul(A, B) -> list:
    n, m, p = len(A), len(B), len(B[0])
    return [[sum((A[i][k] * B[k][j] for k in range(m)), A[0][0] * 0) for j in range(p)]
            for i in range(n)]


def _rot(R, axis: int, c, s) -> list:
    one, zero = R(1), R(0)
    M = [[one, zero, zero, zero], [zero, one, zero, zero], [zero, zero, one, zero],
         [zero, zero, zero, one]]
    i, k = [(1, 2), (2, 0), (0, 1)][axis]
    M[i][i], M[i][k], M[k][i], M[k][k] = c, -s, s, c
    return M


def _trans(R, v) -> list:
    M = _rot(R, 0, R(1), R(0))
    for i in range(3):
        M[i][3] = v[i]
    return M


def opw_fk_poly(R, s, c, ex: Exact) -> list:
    """B T_opw(theta(q)) E as a 4x4 of polynomials in s_j, c_j (exact)."""
    sg = ex.signs

    def pair(key, j):
        co, so = (_q(R, x) for x in ex.pairs[key])
        return co * c[j] - sg[j] * so * s[j], so * c[j] + sg[j] * co * s[j]  # cos, sin

    C1, S1 = pair("o1", 0)
    # t2 + t3 = sigma2 q2 + sigma3 q3 + o23
    cq = c[1] * c[2] - sg[1] * sg[2] * s[1] * s[2]
    sq = sg[1] * s[1] * c[2] + sg[2] * c[1] * s[2]
    co, so = (_q(R, x) for x in ex.pairs["o23"])
    C23, S23 = co * cq - so * sq, so * cq + co * sq
    dx, dz = (_q(R, x) for x in ex.d2)
    c2s2 = dx * c[1] + sg[1] * dz * s[1]  # c2 sin t2
    c2c2 = dz * c[1] - sg[1] * dx * s[1]  # c2 cos t2
    C4, S4 = pair("o4", 3)
    C5, S5 = pair("o5", 4)
    C6, S6 = pair("o6", 5)
    zero = R(0)
    A = _mul(_rot(R, 2, C1, S1), _trans(R, [_q(R, ex.a1) + c2s2, _q(R, ex.b),
                                          _q(R, ex.c1) + c2c2]))
    A = _mul(A, _rot(R, 1, C23, S23))
    A = _mul(A, _trans(R, [_q(R, ex.a2), zero, _q(R, ex.c3)]))
    A = _mul(A, _rot(R, 2, C4, S4))
    A = _mul(A, _rot(R, 1, C5, S5))
    A = _mul(A, _rot(R, 2, C6, S6))
    A = _mul(A, _trans(R, [zero, zero, _q(R, ex.c4)]))
    return _mul(_mul(_mat(R, ex.B), A), _mat(R, ex.E))


def chain_fk_poly(R, s, c, ch: Serial) -> list:
    T = _rot(R, 0, R(1), R(0))
    for j, J in enumerate(ch.joints):
        T = _mul(_mul(T, _mat(R, J.C)), _rot(R, J.axis, c[j], J.sign * s[j]))
    return _mul(T, _mat(R, ch.end))


def prove(ch: Serial, ex: Exact) -> Proof:
    R, s, c = _ring()
    A = chain_fk_poly(R, s, c, ch)
    Bm = opw_fk_poly(R, s, c, ex)
    G = [s[j] ** 2 + c[j] ** 2 - 1 for j in range(6)]
    terms, bound, compared = 0, 0.0, 0
    for i in range(3):
        for k in range(4):
            compared += len(A[i][k].terms())
            d = (A[i][k] - Bm[i][k]).rem(G)
            t = d.terms()
            terms += len(t)
            bound = max(bound, float(sum(abs(cf) for _, cf in t)))
    return Proof(terms, bound, compared)
