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

import numpy as np
import sympy as sp

from ..derive.serial import Serial

# Statuses the kernels return: the values of kr6gen/kernels.py's STATUS (whose
# WRIST_SINGULAR, 32, is this kernel's; 16 is the fixed-point variant's CLAMPED);
# tests/test_six_axis.py holds the two lists equal.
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
    "E_INPUT": "error: non-finite input, or R not orthonormal within the stated tolerance, "
               "or a reflection (det R < 0); q = q_prev (0 where q_prev is not finite)",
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


# ---------------------------------------------------------------------------
# The solution: reference in Python (double, or mpmath for golden references)
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Resolution:
    """The kernel's bands.  pos [m]: the position resolution (the reach bands,
    the base-axis test); rot [rad]: the orientation resolution, below which
    |sin t5| counts as wrist singular; ortho: the largest |(R^T R - I)_ij| an
    input rotation may have."""
    pos: float
    rot: float
    ortho: float


def resolution(variant, params: OPWParams) -> Resolution:
    """The variant's bands for an arm: its position resolution (1e-9 m in f64,
    1e-6 m in f32), at least 4 units in the last place of the arm's size (the
    rounding of a target in the variant's type); the orientation resolution,
    the variant's position resolution over 1 m; and the orthonormality
    tolerance, 1e-9 (f64) or 1e-5 (f32): far above the few units of roundoff
    of a rotation computed in the variant's arithmetic, and the orientation
    error a rotation within it can cause (about its size) stays at the
    orientation resolution's scale."""
    size = params.size
    ulp = 2.0 * variant.u * 2.0 ** math.floor(math.log2(size)) if size > 0 else 0.0
    pos = max(variant.pos_res, 4.0 * ulp)
    return Resolution(pos, variant.pos_res, 1e-9 if variant.ctype == "double" else 1e-5)


class _Float:
    """Double-precision arithmetic (Python floats)."""
    pi = math.pi

    @staticmethod
    def num(x):
        return float(x)

    atan2 = staticmethod(math.atan2)
    sqrt = staticmethod(math.sqrt)
    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    floor = staticmethod(math.floor)
    ceil = staticmethod(math.ceil)

    @staticmethod
    def finite(x) -> bool:
        return math.isfinite(x)


class _MP:
    """mpmath at `dps` digits."""

    def __init__(self, dps: int = 50):
        import mpmath

        self.mp = mpmath.mp.clone() if hasattr(mpmath.mp, "clone") else mpmath.mp
        self.mp.dps = dps
        self.pi = self.mp.pi

    def num(self, x):
        if isinstance(x, sp.Basic):
            return self.mp.mpf(str(sp.N(x, self.mp.dps + 10)))
        return self.mp.mpf(x)

    def atan2(self, y, x):
        return self.mp.atan2(y, x)

    def sqrt(self, x):
        return self.mp.sqrt(x)

    def sin(self, x):
        return self.mp.sin(x)

    def cos(self, x):
        return self.mp.cos(x)

    def floor(self, x):
        return int(self.mp.floor(x))

    def ceil(self, x):
        return int(self.mp.ceil(x))

    def finite(self, x) -> bool:
        return bool(self.mp.isfinite(x))


@dataclass
class Solutions:
    """All 8 solutions: q[i] (6 angles, rad) and status[i], i the label bits;
    count the number with status >= 0 and inside the limits (or E_INPUT)."""
    q: list
    status: list
    count: int
    sin_beta: list = field(default_factory=lambda: [None, None])  # per shoulder side
    sin_t5: list = field(default_factory=lambda: [None] * 8)
    rho: object = None  # distance of the wrist centre from joint 1's axis [m]


class OPWSolver:
    """The closed form for one arm: parameters, joint limits [rad], speed
    limits [rad/s] (the weights of the distance; None: all 1) and bands.

    solve(R, p, q_prev): all 8 solutions (Solutions); nearest(R, p, q_prev):
    (status, q) of the in-limit solution a synchronous move reaches soonest,
    the smallest max_j |q_j - q_prev_j| / vmax_j (ties: the smaller
    sum_j ((q_j - q_prev_j) / vmax_j)^2); an out-of-limit solution (LIMITS)
    only where none is inside; E_UNREACHABLE (q = q_prev) where none exists.

    With exact=True the arithmetic is mpmath's at `dps` digits and the
    parameters are the chain's exact ones (golden references); the bands stay
    the variant's."""

    def __init__(self, params: OPWParams, lower, upper, vmax=None, res: Resolution | None = None,
                 exact: bool = False, dps: int = 50):
        self.params = params
        self.m = _MP(dps) if exact else _Float()
        m = self.m
        if res is None:
            from ..codegen.variants import F64

            res = resolution(F64, params)
        self.res = res
        ex = params.exact
        if exact:
            N = m.num
            d2x, d2z = N(ex.d2[0]), N(ex.d2[1])
            self.c2 = m.sqrt(d2x * d2x + d2z * d2z)
            o2 = m.atan2(d2x, d2z)
            op = {k: m.atan2(N(v[1]), N(v[0])) for k, v in ex.pairs.items()}
            o3 = op["o23"] - o2
            self.o = [op["o1"], o2, o3, op["o4"], op["o5"], op["o6"]]
            self.a1, self.b, self.c1 = N(ex.a1), N(ex.b), N(ex.c1)
            self.a2, self.c3, self.c4 = N(ex.a2), N(ex.c3), N(ex.c4)
            Bm, Em = [[N(ex.B[i, k]) for k in range(4)] for i in range(4)], \
                [[N(ex.E[i, k]) for k in range(4)] for i in range(4)]
        else:
            N = float
            self.c2 = params.c2
            self.o = list(params.offsets)
            self.a1, self.b, self.c1 = params.a1, params.b, params.c1
            self.a2, self.c3, self.c4 = params.a2, params.c3, params.c4
            Bm, Em = params.base.tolist(), params.tool.tolist()
        self.sg = list(params.signs)
        self.k = m.sqrt(self.a2 * self.a2 + self.c3 * self.c3)
        self.phi3 = m.atan2(self.a2, self.c3)
        self.cphi, self.sphi = self.c3 / self.k, self.a2 / self.k
        self.RB = [[Bm[i][k] for k in range(3)] for i in range(3)]
        self.tB = [Bm[i][3] for i in range(3)]
        RE = [[Em[i][k] for k in range(3)] for i in range(3)]
        self.RE = RE
        tz = [Em[0][3], Em[1][3], Em[2][3] + self.c4]
        # the wrist centre in the end frame: -R_E^T (t_E + c4 e_z)
        self.we = [-(RE[0][i] * tz[0] + RE[1][i] * tz[1] + RE[2][i] * tz[2]) for i in range(3)]
        self.lo = [m.num(x) for x in lower]
        self.hi = [m.num(x) for x in upper]
        self.w = [m.num(1) / m.num(v) for v in vmax] if vmax is not None else [m.num(1)] * 6
        one = m.num(1)
        pos = m.num(res.pos)
        # the reach annulus of the wrist centre about joint 2's axis, D = distance^2
        far, near = self.c2 + self.k, abs(self.c2 - self.k)
        self.dmax, self.dbhi = (far + pos) ** 2, (far - pos) ** 2
        self.dmin = (near - pos) ** 2 if near > pos else N(0)
        self.dblo = (near + pos) ** 2
        self.sum2, self.diff2 = far * far, (self.c2 - self.k) ** 2
        self.c2mk2 = (self.c2 - self.k) * (self.c2 + self.k)
        self.band_b = 2 * abs(self.b) * pos + pos * pos
        self.pos2 = pos * pos
        self.rot = m.num(res.rot)
        self.ortho = m.num(res.ortho)
        self.one = one

    # -- helpers (as templates/helpers.c.j2's clamp_ and wrap_) ------------------
    @staticmethod
    def _clamp(x, lo, hi):
        return lo if x < lo else (hi if x > hi else x)

    def _wrap(self, a, ref, lo, hi, flags):
        m = self.m
        two_pi = 2 * m.pi
        r = self._clamp(ref, lo, hi)
        if a - r > m.pi or r - a > m.pi:
            a = a + two_pi * m.floor((r - a) / two_pi + m.num(0.5))
        if a > hi and a - two_pi >= lo:
            a = a - two_pi
        elif a < lo and a + two_pi <= hi:
            a = a + two_pi
        if a < lo or a > hi:
            flags[0] |= STATUS["LIMITS"]
        return a

    def _split(self, a4, a6, psi, q_prev):
        """(q4, q6) on a4 q4 + a6 q6 = psi + 2 pi k (some k) inside the limits with
        the smallest max(w4 |q4 - p4|, w6 |q6 - p6|), p = q_prev clamped into the
        limits; None where no such line crosses the limits' box."""
        m = self.m
        two_pi = 2 * m.pi
        lo4, hi4, lo6, hi6 = self.lo[3], self.hi[3], self.lo[5], self.hi[5]
        w4, w6 = self.w[3], self.w[5]
        p4, p6 = self._clamp(q_prev[3], lo4, hi4), self._clamp(q_prev[5], lo6, hi6)
        mlo = min(a4 * lo4, a4 * hi4) + min(a6 * lo6, a6 * hi6)
        mhi = max(a4 * lo4, a4 * hi4) + max(a6 * lo6, a6 * hi6)
        best, bcost = None, None
        for kk in range(m.ceil((mlo - psi) / two_pi), m.floor((mhi - psi) / two_pi) + 1):
            delta = psi + two_pi * kk - a4 * p4 - a6 * p6
            q4s = p4 + a4 * delta * w6 / (w4 + w6)
            q6s = p6 + a6 * delta * w4 / (w4 + w6)
            slo, shi = lo4 - q4s, hi4 - q4s
            if a4 * a6 > 0:  # q6 = q6s - s
                slo, shi = max(slo, q6s - hi6), min(shi, q6s - lo6)
            else:  # q6 = q6s + s
                slo, shi = max(slo, lo6 - q6s), min(shi, hi6 - q6s)
            if slo > shi:
                continue
            s = self._clamp(0 * slo, slo, shi)
            # clamped, so that a split on a limit does not round across it
            q4 = self._clamp(q4s + s, lo4, hi4)
            q6 = self._clamp(q6s - s if a4 * a6 > 0 else q6s + s, lo6, hi6)
            cost = max(w4 * abs(q4 - p4), w6 * abs(q6 - p6))
            if bcost is None or cost < bcost:
                best, bcost = (q4, q6), cost
        if best is None:  # no line crosses the box: the nearest one, outside the limits
            delta = psi - a4 * p4 - a6 * p6
            delta = delta - two_pi * m.floor(delta / two_pi + m.num(0.5))
            best = (p4 + a4 * delta * w6 / (w4 + w6), p6 + a6 * delta * w4 / (w4 + w6))
        return best

    # -- the solution ----------------------------------------------------------
    def solve(self, R, p, q_prev) -> Solutions:
        m = self.m
        N = m.num
        R = [N(x) for x in np.asarray(R, dtype=object).ravel()] if not isinstance(R, list) \
            else [N(x) for x in R]
        p = [N(x) for x in p]
        qp = [N(x) for x in q_prev]
        E_INPUT, E_UNR = STATUS["E_INPUT"], STATUS["E_UNREACHABLE"]
        if not all(m.finite(x) for x in qp):
            return Solutions([[N(0)] * 6 for _ in range(8)], [E_INPUT] * 8, E_INPUT)
        bad = not all(m.finite(x) for x in R + p)
        if not bad:
            for i in range(3):
                for k in range(i, 3):
                    g = R[i] * R[k] + R[3 + i] * R[3 + k] + R[6 + i] * R[6 + k]
                    if abs(g - (1 if i == k else 0)) > self.ortho:
                        bad = True
            # and proper (det R = +-1 within 3 ortho): no reflection
            det = (R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6])
                   + R[2] * (R[3] * R[7] - R[4] * R[6]))
            bad = bad or not det > 0.5
        if bad:
            return Solutions([list(qp) for _ in range(8)], [E_INPUT] * 8, E_INPUT)
        Rm = [[R[3 * i + k] for k in range(3)] for i in range(3)]
        RB, RE, tB, we = self.RB, self.RE, self.tB, self.we
        # R_o = R_B^T R R_E^T, the wrist centre C = R_B^T (p + R w_e - t_B)
        RRE = [[sum(Rm[i][j] * RE[k][j] for j in range(3)) for k in range(3)] for i in range(3)]
        Ro = [[sum(RB[j][i] * RRE[j][k] for j in range(3)) for k in range(3)] for i in range(3)]
        wc = [p[i] + sum(Rm[i][j] * we[j] for j in range(3)) - tB[i] for i in range(3)]
        cx, cy, cz = (sum(RB[j][i] * wc[j] for j in range(3)) for i in range(3))
        a1, b, c1, c2, k = self.a1, self.b, self.c1, self.c2, self.k
        sg, o, lo, hi = self.sg, self.o, self.lo, self.hi
        rho2 = cx * cx + cy * cy
        r2 = rho2 - b * b
        out = Solutions([list(qp) for _ in range(8)], [E_UNR] * 8, 0)
        out.rho = m.sqrt(rho2)
        if r2 < -self.band_b:
            return out
        base = 0
        base_axis = rho2 <= self.pos2
        if base_axis:
            base |= STATUS["BASE_AXIS"]
            t1p = sg[0] * self._clamp(qp[0], lo[0], hi[0]) + o[0]
            cp, spn = m.cos(t1p), m.sin(t1p)
            xr = cp * cx + spn * cy
        else:
            if r2 <= self.band_b and b != 0:
                base |= STATUS["BOUNDARY"]
            # just inside the cylinder (its band): r = 0, and |(b cy, -b cx)| = |b| rho
            r, den = (m.sqrt(r2), rho2) if r2 > 0 else (N(0), m.sqrt(b * b * rho2))
        for side in (0, 1):
            sgn = 1 if side == 0 else -1
            if base_axis:
                cs, ss = sgn * cp, sgn * spn
                X = sgn * xr - a1
            else:
                cs = (sgn * r * cx + b * cy) / den
                ss = (sgn * r * cy - b * cx) / den
                X = sgn * r - a1
            th1 = m.atan2(ss, cs)
            Z = cz - c1
            D = X * X + Z * Z
            cb = (D - c2 * c2 - k * k) / (2 * c2 * k)
            if not (self.dmin <= D <= self.dmax):
                continue
            fl = base
            if D >= self.dbhi:
                fl |= STATUS["BOUNDARY"]
                cb = min(cb, N(1))
            elif D <= self.dblo:
                fl |= STATUS["BOUNDARY"]
                cb = max(cb, N(-1))
            # sin beta and K1 = c2 + k cos beta from D itself (the kernel's comment)
            sb = (self.sum2 - D) * (D - self.diff2)
            sb = m.sqrt(sb) / (2 * c2 * k) if sb > 0 else N(0)
            out.sin_beta[side] = sb
            beta = m.atan2(sb, cb)
            col = [[Ro[0][e], Ro[1][e], Ro[2][e]] for e in range(3)]
            h = [cs * v[0] + ss * v[1] for v in col]
            g = [-ss * v[0] + cs * v[1] for v in col]
            for el in (0, 1):
                sbe, be = (sb, beta) if el == 0 else (-sb, -beta)
                K1, K2 = (D + self.c2mk2) / (2 * c2), k * sbe
                if D <= self.pos2:  # on joint 2's axis (c2 = k, folded): t2 is free
                    th2 = sg[1] * self._clamp(qp[1], lo[1], hi[1]) + o[1]
                    st2, ct2 = m.sin(th2), m.cos(th2)
                else:
                    A, Bv = K1 * X - K2 * Z, K2 * X + K1 * Z
                    th2 = m.atan2(A, Bv)
                    # |(A, B)| = |(K1, K2)| sqrt(D) = D, but where cos beta was clamped
                    nrm = m.sqrt(A * A + Bv * Bv) if fl & STATUS["BOUNDARY"] else D
                    st2, ct2 = A / nrm, Bv / nrm
                sf, cf = st2 * cb + ct2 * sbe, ct2 * cb - st2 * sbe
                s23, c23 = sf * self.cphi - cf * self.sphi, cf * self.cphi + sf * self.sphi
                th3 = be - self.phi3
                M1 = [c23 * h[e] - s23 * col[e][2] for e in range(3)]
                M3z = s23 * h[2] + c23 * col[2][2]
                s5 = m.sqrt(M1[2] * M1[2] + g[2] * g[2])
                arm = [sg[0] * (th1 - o[0]), sg[1] * (th2 - o[1]), sg[2] * (th3 - o[2])]
                for wr in (0, 1):
                    i = el | (side << 1) | (wr << 2)
                    out.sin_t5[i] = s5 if wr == 0 else -s5
                    flags = [fl]
                    q = [None] * 6
                    if s5 > self.rot:
                        th4 = m.atan2(g[2], M1[2])
                        th5 = m.atan2(s5, M3z)
                        th6 = m.atan2(M1[2] * g[0] - g[2] * M1[0], M1[2] * g[1] - g[2] * M1[1])
                        if wr:
                            th4, th5, th6 = th4 + m.pi, -th5, th6 + m.pi
                        wq = [sg[3] * (th4 - o[3]), sg[4] * (th5 - o[4]), sg[5] * (th6 - o[5])]
                        for j in range(3):
                            q[j] = self._wrap(arm[j], qp[j], lo[j], hi[j], flags)
                        for j in range(3):
                            q[3 + j] = self._wrap(wq[j], qp[3 + j], lo[3 + j], hi[3 + j], flags)
                    else:
                        flags[0] |= STATUS["WRIST_SINGULAR"]
                        if M3z > 0:  # t5 = 0: t4 + t6 = phi
                            phi = m.atan2(g[0] - M1[1], M1[0] + g[1])
                            th5 = N(0)
                            a6 = sg[5]
                            psi = phi - o[3] - o[5]
                        else:  # t5 = +-pi: t4 - t6 = phi
                            phi = m.atan2(-M1[1] - g[0], g[1] - M1[0])
                            th5 = m.pi if wr == 0 else -m.pi
                            a6 = -sg[5]
                            psi = phi - o[3] + o[5]
                        q4, q6 = self._split(sg[3], a6, psi, qp)
                        for j in range(3):
                            q[j] = self._wrap(arm[j], qp[j], lo[j], hi[j], flags)
                        q[3], q[5] = q4, q6
                        if q4 < lo[3] or q4 > hi[3] or q6 < lo[5] or q6 > hi[5]:
                            flags[0] |= STATUS["LIMITS"]
                        q[4] = self._wrap(sg[4] * (th5 - o[4]), qp[4], lo[4], hi[4], flags)
                    out.q[i] = q
                    out.status[i] = flags[0]
        out.count = sum(1 for s in out.status if s >= 0 and not s & STATUS["LIMITS"])
        return out

    def distance(self, q, q_prev) -> tuple:
        d = [self.w[j] * abs(q[j] - q_prev[j]) for j in range(6)]
        return max(d), sum(x * x for x in d)

    def nearest(self, R, p, q_prev):
        sol = self.solve(R, p, q_prev)
        if sol.count == STATUS["E_INPUT"]:
            return STATUS["E_INPUT"], sol.q[0]
        qp = [self.m.num(x) for x in q_prev]
        best = None
        for i in range(8):
            s = sol.status[i]
            if s < 0:
                continue
            key = (1 if s & STATUS["LIMITS"] else 0, *self.distance(sol.q[i], qp))
            if best is None or key < best[0]:
                best = (key, i)
        if best is None:
            return STATUS["E_UNREACHABLE"], list(qp)
        return sol.status[best[1]], sol.q[best[1]]


def opw_angles(params: OPWParams, q) -> list[float]:
    """theta_j = sigma_j q_j + o_j."""
    return [params.signs[j] * q[j] + params.offsets[j] for j in range(6)]


def label(params: OPWParams, q) -> int:
    """The label bits of the solution that q is (module docstring)."""
    t = opw_angles(params, q)
    k = params.k
    phi3 = math.atan2(params.a2, params.c3)
    x_arm = params.a1 + params.c2 * math.sin(t[1]) + k * math.sin(t[1] + t[2] + phi3)
    beta = math.sin(t[2] + phi3)
    return (1 if beta < 0 else 0) | (2 if x_arm < 0 else 0) | (4 if math.sin(t[4]) < 0 else 0)


def conditioning(params: OPWParams, q) -> dict:
    """How far q is from each singularity: |sin beta| (stretched or folded
    elbow), |sin t5| (wrist), and the wrist centre's distance from the
    cylinder of radius |b| about joint 1's axis, r = sqrt(rho^2 - b^2) [m]
    (shoulder)."""
    t = opw_angles(params, q)
    phi3 = math.atan2(params.a2, params.c3)
    x_arm = params.a1 + params.c2 * math.sin(t[1]) + params.k * math.sin(t[1] + t[2] + phi3)
    return {"elbow": abs(math.sin(t[2] + phi3)), "wrist": abs(math.sin(t[4])),
            "shoulder": abs(x_arm)}


class ChainFK:
    """The chain's end frame (4x4) at q in double, from its own factors (not
    from the closed form's parameters): an oracle independent of them."""

    def __init__(self, ch: Serial):
        self.C = [np.array(J.C.evalf(), dtype=float) for J in ch.joints]
        self.ax = [(J.axis, J.sign) for J in ch.joints]
        self.end = np.array(ch.end.evalf(), dtype=float)

    def batch(self, Q) -> np.ndarray:
        """(N, 4, 4) end frames for an (N, 6) array of configurations."""
        Q = np.asarray(Q, dtype=float)
        T = np.broadcast_to(np.eye(4), (len(Q), 4, 4)).copy()
        for j, (axis, sign) in enumerate(self.ax):
            c, s = np.cos(Q[:, j]), sign * np.sin(Q[:, j])
            M = np.broadcast_to(np.eye(4), (len(Q), 4, 4)).copy()
            i, k = [(1, 2), (2, 0), (0, 1)][axis]
            M[:, i, i], M[:, i, k], M[:, k, i], M[:, k, k] = c, -s, s, c
            T = T @ self.C[j] @ M
        return T @ self.end

    def __call__(self, q) -> np.ndarray:
        T = np.eye(4)
        for j, (axis, sign) in enumerate(self.ax):
            c, s = math.cos(q[j]), sign * math.sin(q[j])
            M = np.eye(4)
            i, k = [(1, 2), (2, 0), (0, 1)][axis]
            M[i, i], M[i, k], M[k, i], M[k, k] = c, -s, s, c
            T = T @ self.C[j] @ M
        return T @ self.end

    def jacobian(self, q, L: float = 1.0) -> np.ndarray:
        """A = [J_v; L J_w] (6 x n) at q: the geometric Jacobian (linear velocity of
        the end frame's origin [m], angular velocity, both in the base frame) by
        central differences of this FK in double, step h = 1e-6 (a relative error
        near 1e-8; the golden vectors use its sigma_min against a threshold and
        in angle tolerances that carry a factor 2).  L scales the angular rows (a
        length [m]; 1 for J itself)."""
        h = 1e-6
        n = len(q)
        A = np.zeros((6, n))
        R0 = self(q)[:3, :3]
        for j in range(n):
            qa, qb = np.array(q, float), np.array(q, float)
            qa[j] += h
            qb[j] -= h
            Ta, Tb = self(qa), self(qb)
            A[:3, j] = (Ta[:3, 3] - Tb[:3, 3]) / (2 * h)
            dR = (Ta[:3, :3] - Tb[:3, :3]) / (2 * h) @ R0.T
            A[3:, j] = L * np.array([dR[2, 1], dR[0, 2], dR[1, 0]])
        return A


# ---------------------------------------------------------------------------
# The C kernel (templates/ik_opw.c.j2)
# ---------------------------------------------------------------------------

TEMPLATE = "ik_opw.c.j2"
# templates/helpers.c.j2's helpers the template calls: none, it writes its own
# (opw_atan2_, opw_clamp_, opw_wrap_ without a branch on the data).
USES: set[str] = set()

# The template's own atan2 (opw_atan2_): |result - atan2(y, x)| <= ATAN_ERR_U * u for
# every finite (y, x), u the variant's unit roundoff.  First order in u, with
# t = min(|x|, |y|) / max(|x|, |y|) = tau (1 + e), |e| <= u:
#   t's rounding moves atan t by tau u / (1 + tau^2) <= u / 2;
#   d = (t - c) / (1 + t c): t - c is exact (Sterbenz: c = j/32 and |t - c| <= 1/64
#   give c/2 <= t <= 2c for j >= 1; c = 0 for j = 0), t c, 1 + t c and the quotient
#   round, 3 u |d|; the series' sum rounds, u |d|: 4 u / 64 = u / 16; the series
#   stops at d^7, and the rest is below |d|^9 / 9 < 2^-57 = u / 16 (alternating,
#   decreasing terms);
#   the table entry (rounded to nearest: u/2 of atan c <= pi/4) and the sum: (u / 2 +
#   u) pi / 4 < 1.18 u;
#   the octant restored in one step, base + sign * a with base in {0, +-pi/2, +-pi}
#   (pi - (pi/2 - a) written as pi/2 + a): the constant (at most 2 u for pi) and
#   the sum (at most 2 u, the result below 4).
# 0.5 + 0.0625 + 0.0625 + 1.18 + 2 + 2 = 5.81 < 8.  The sign is exact.  In f32 the
# series stops at d^3 (the rest below |d|^5 / 5 < 2^-32, u / 256): the same sum.
# ATAN_ERR_U stays 8 (the figure of the earlier, two-step octant restoration,
# 7.74), so that fk_bound's ANGLE_ERR_U and the bounds stated from it do not move.
ATAN_ERR_U = 8.0


def atan_table(v) -> list[str]:
    """atan(j/32), j = 0..32, correctly rounded to the variant (mpmath at 40
    digits, then to nearest), as literals, four per line."""
    import mpmath

    with mpmath.workdps(40):
        vals = [v.literal(float(mpmath.atan(mpmath.mpf(j) / 32))) for j in range(33)]
    return [", ".join(vals[i:i + 4]) + ("," if i + 4 < 33 else "") for i in range(0, 33, 4)]


def kernel_signatures(T: str) -> dict[str, str]:
    """Parameter lists of the two kernels, for a real type T."""
    return {"ik_pose_all": f"const {T} R[9], const {T} p[3], const {T} q_prev[6], {T} q[48], "
                           "int status[8]",
            "ik_pose": f"const {T} R[9], const {T} p[3], const {T} q_prev[6], {T} q[6]"}


def frame_block(params: OPWParams):
    """The CSE'd IR block that takes the target (R, p) into the closed form's
    frames: e[] = R_B^T R R_E^T (row-major) and w[] = R_B^T (p + R w_e - t_B),
    w_e = -R_E^T (t_E + c4 e_z) the wrist centre in the end frame; exact
    constants (a rotation by a multiple of pi/2 costs nothing)."""
    from ..codegen.ir import build_block, floatify

    ex = params.exact
    Rs = sp.Matrix(3, 3, sp.symbols("R0:9", real=True))
    ps = sp.Matrix(sp.symbols("p0:3", real=True))
    RB, tB = ex.B[:3, :3], ex.B[:3, 3]
    RE, tE = ex.E[:3, :3], ex.E[:3, 3]
    we = -RE.T * (tE + sp.Matrix([0, 0, ex.c4]))
    Ro = RB.T * Rs * RE.T
    wc = RB.T * (ps + Rs * we - tB)
    names = {s: f"R[{i}]" for i, s in enumerate(Rs)}
    names.update({s: f"p[{i}]" for i, s in enumerate(ps)})
    outs = [(f"e[{i}]", floatify(sp.expand(Ro[i // 3, i % 3]))) for i in range(9)]
    outs += [(f"w[{i}]", floatify(sp.expand(wc[i]))) for i in range(3)]
    return build_block(outs, names, prefix="f")


def kernel_constants(params: OPWParams, lower, upper, vmax, variant) -> dict[str, str]:
    """The template's k.c: every constant as the variant's literal."""
    v = variant
    res = resolution(v, params)
    k = params.k
    lo, hi = list(lower), list(upper)
    w = [1.0 / x for x in vmax] if vmax is not None else [1.0] * 6
    vals = {"A1": params.a1, "B": params.b, "B2": params.b * params.b, "C1": params.c1,
            "C2": params.c2, "K": k, "SUMSQ": params.c2 ** 2 + k * k,
            "INV2C2K": 1.0 / (2 * params.c2 * k), "INV2C2": 0.5 / params.c2,
            "SUM2": (params.c2 + k) ** 2, "DIFF2": (params.c2 - k) ** 2,
            "C2MK2": (params.c2 - k) * (params.c2 + k), "PHI3": math.atan2(params.a2, params.c3),
            "CPHI": params.c3 / k, "SPHI": params.a2 / k,
            "POS2": res.pos ** 2, "BAND_B": 2 * abs(params.b) * res.pos + res.pos ** 2,
            "DMAX": (params.c2 + k + res.pos) ** 2,
            "DMIN": max(0.0, abs(params.c2 - k) - res.pos) ** 2,
            "DBHI": (params.c2 + k - res.pos) ** 2, "DBLO": (abs(params.c2 - k) + res.pos) ** 2,
            "ROT": res.rot,
            "ORTHO": res.ortho,
            "M4LO": min(params.signs[3] * lo[3], params.signs[3] * hi[3]),
            "M4HI": max(params.signs[3] * lo[3], params.signs[3] * hi[3]),
            "WSHARE4": w[5] / (w[3] + w[5]), "WSHARE6": w[3] / (w[3] + w[5])}
    for j in range(6):
        vals[f"SG{j}"] = float(params.signs[j])
        vals[f"O{j}"] = params.offsets[j]
        vals[f"LO{j}"], vals[f"HI{j}"] = lo[j], hi[j]
        vals[f"W{j}"] = w[j]
    vals["NSG5"], vals["NLO5"], vals["NHI5"] = -float(params.signs[5]), -lo[5], -hi[5]
    vals.update({"THIRTY_TWO": 32.0, "AT3": -1 / 3, "AT5": 1 / 5,
                 "AT7": -1 / 7})
    # read only by earlier versions of the template (its atan2 to d^9, its table
    # points converted), so that `opw_bench --against` still renders them
    vals.update({"AT9": 1 / 9, "ONE_32ND": 1 / 32})
    out = {n: v.literal(x) for n, x in vals.items()}
    out["ATAN_TABLE"] = atan_table(v)
    cs = [v.literal(j / 32) for j in range(33)]
    out["C_TABLE"] = [", ".join(cs[i:i + 4]) + ("," if i + 4 < 33 else "") for i in range(0, 33, 4)]
    f64 = v.ctype == "double"
    out["AT_DEGREE"], out["AT_REST"] = ("7", "9") if f64 else ("3", "5")
    out["ATAN_ERR_TEXT"] = f"{ATAN_ERR_U:g}"
    out["B_ZERO"] = params.b == 0.0
    # The template's wrap takes floor((r - a) / (2 pi) + 1/2) as the truncation of
    # that number plus an integer bias that makes it positive: |r - a| is below the
    # largest |limit| plus 3 pi (|t| <= pi from atan2, + pi for the back shoulder's t1
    # and the flipped wrist, |o_j| <= pi; |t3| = |beta - phi3 - o3| <= 5 pi / 2).
    span = max(max(abs(x) for x in lo), max(abs(x) for x in hi))
    if not (math.isfinite(span) and span <= 1e6):
        raise ValueError(f"the closed form needs finite joint limits within 1e6 rad (got {span})")
    bias = math.ceil((span + 3 * math.pi) / (2 * math.pi)) + 1
    out["WRAP_BIAS"], out["WRAP_BIAS_HALF"] = str(bias), v.literal(bias + 0.5)
    # its step into the limits, one compare each way (the template's comment)
    two_pi = 2 * math.pi
    out["WRAP_UP"], out["WRAP_DN"] = [], []
    # limits that span 2 pi and more (by far more than the roundings of the steps):
    # a representative lies inside them, and wrap returns it
    out["WRAP_INSIDE"] = [hi[j] - lo[j] >= two_pi + 1e-6 for j in range(6)]
    # limits symmetric about 0, tested as |x| > hi (the same test, exactly)
    out["SYMMETRIC"] = [lo[j] == -hi[j] for j in range(6)]
    for j in range(6):
        if hi[j] - lo[j] >= two_pi:
            out["WRAP_UP"].append(f"> {out[f'HI{j}']}")
            out["WRAP_DN"].append(f"< {out[f'LO{j}']}")
        else:
            out["WRAP_UP"].append(f">= {v.literal(lo[j] + two_pi)}")
            out["WRAP_DN"].append(f"<= {v.literal(hi[j] - two_pi)}")
    out["ORTHO_TEXT"] = f"{res.ortho:g}"
    out["SPLIT_LINES"] = str(int((hi[3] - lo[3] + hi[5] - lo[5]) / (2 * math.pi)) + 1)
    return out


def template_context(params: OPWParams, lower, upper, vmax, variant, prefix: str) -> dict:
    """The Jinja2 context templates/ik_opw.c.j2 and helpers.c.j2 read, as
    kr6gen.codegen.render builds it (prefix, P, v, f, lit, uses), and the two
    kernels' k (name, ret, params, c, blocks)."""
    from ..codegen.render import block_lines

    v = variant
    T = v.ctype
    sig = kernel_signatures(T)
    c = kernel_constants(params, lower, upper, vmax, v)
    frame = block_lines(frame_block(params), v, prefix + "_sincos_")
    ks = [{"name": f"{prefix}_{n}", "ret": "int", "params": sig[n], "c": c,
           "blocks": {"frame": frame}} for n in ("ik_pose_all", "ik_pose")]
    lit = {"zero": v.literal(0.0), "one": v.literal(1.0), "half": v.literal(0.5),
           "pi": v.literal(math.pi), "half_pi": v.literal(math.pi / 2),
           "two_pi": v.literal(2 * math.pi), "inv_two_pi": v.literal(1 / (2 * math.pi)),
           "max": "DBL_MAX" if T == "double" else "FLT_MAX"}
    return {"prefix": prefix + "_", "P": prefix.upper() + "_",
            "v": {"name": v.name, "T": T, "std": v.std},
            "f": {n: v.fn(n) for n in ("sin", "cos", "sqrt", "atan2", "atan", "floor", "fabs")},
            "lit": lit, "uses": sorted(USES), "kernels": ks}


STATUS_ALL = [("OK", 0), ("BOUNDARY", 1), ("BASE_AXIS", 2), ("LIMITS", 4),
              ("WRIST_SINGULAR", 32), ("E_UNREACHABLE", -1), ("E_INPUT", -5)]


def render_standalone(params: OPWParams, lower, upper, vmax, variant,
                      prefix: str = "opw") -> dict[str, str]:
    """{prefix.h, prefix.c}: the two kernels alone, with the helpers they call
    and the status macros, for tests and the benchmark (the generic pipeline
    renders the same template inside the model's kernels.c.j2)."""
    return _render_standalone(params, lower, upper, vmax, variant, prefix)


def _render_standalone(params: OPWParams, lower, upper, vmax, variant, prefix: str,
                       template_text: str | None = None, uses=None) -> dict[str, str]:
    """render_standalone, or with another version of the template (its text, and
    the helpers.c.j2 helpers it calls): the benchmark's comparison."""
    from ..codegen.render import environment

    env = environment()
    ctx = template_context(params, lower, upper, vmax, variant, prefix)
    if uses is not None:
        ctx["uses"] = sorted(uses)
    P = prefix.upper()
    T = variant.ctype
    head = [f"/* generated by kr6gen from template {TEMPLATE}; do not edit. */",
            f"#ifndef {P}_OPW_{variant.name.upper()}_H", f"#define {P}_OPW_{variant.name.upper()}_H",
            ""]
    head += [f"#define {P}_{n} ({val})" if val < 0 else f"#define {P}_{n} {val}"
             for n, val in STATUS_ALL]
    head += ["", f"int {prefix}_ik_pose_all({kernel_signatures(T)['ik_pose_all']});",
             f"int {prefix}_ik_pose({kernel_signatures(T)['ik_pose']});", "", "#endif", ""]
    helpers = env.get_template("helpers.c.j2").render(**ctx)
    tpl = env.get_template(TEMPLATE) if template_text is None else env.from_string(template_text)
    body = [tpl.render(**ctx, k=k) for k in ctx["kernels"]]
    src = (f"/* generated by kr6gen from template {TEMPLATE}; do not edit. */\n"
           "#include <float.h>\n#include <math.h>\n\n"
           f'#include "{prefix}.h"\n\n' + helpers + "\n" + "\n".join(body))
    return {f"{prefix}.h": "\n".join(head), f"{prefix}.c": src}


def build_standalone(params: OPWParams, lower, upper, vmax, variant, prefix: str = "opw",
                     opt: str = "-O2"):
    """Render, compile with the variant's strict flags and load through cffi:
    (lib, ffi) (kr6gen.verify.build)."""
    import tempfile
    from pathlib import Path

    from ..verify.build import build

    files = render_standalone(params, lower, upper, vmax, variant, prefix)
    with tempfile.TemporaryDirectory(prefix="kr6gen-opw-") as d:
        for name, text in files.items():
            (Path(d) / name).write_text(text)
        return build(Path(d), prefix=prefix, std=variant.std, opt=opt)


# ---------------------------------------------------------------------------
# What a returned solution's FK is held to
# ---------------------------------------------------------------------------

# Roundings counted per joint angle, in units of u: its atan2 (ATAN_ERR_U), the
# angle pair it was computed from off the unit circle (4: a product, a sum and
# a quotient of the normalisation), the offset subtracted and the 2 pi steps of
# wrap_ (19, as kr6gen/verify/ik_error.py counts them: the constant, the
# difference and at most two steps of 8 u); and what the frame block, the
# law of cosines and M's entries add to the quantities the angles are computed
# from (16 for the position of the wrist centre relative to the arm's size, 16
# for M's entries: each a dot product of three terms, twice).
ANGLE_ERR_U = ATAN_ERR_U + 4 + 19
FRAME_ERR_U = 16


def fk_bound(params: OPWParams, variant, status: int, res: Resolution | None = None,
             ortho_err: float = 0.0) -> tuple[float, float]:
    """(position [m], orientation [rad]) bounds on |FK(q) - target| for a
    solution the kernel returned with `status`, first order in u.

    Backward error: every joint angle the kernel returns is within ANGLE_ERR_U
    u of the angle its own sines and cosines stand for, and those reproduce
    the target's wrist centre and R_o within FRAME_ERR_U u (relative to the
    arm's size S) and FRAME_ERR_U u (entries).  An angle's error turns the end
    frame by as much and moves the flange by at most S times it; six of them,
    and the target's own roundings:

        orientation <= (6 ANGLE_ERR_U + FRAME_ERR_U) u
        position    <= (6 ANGLE_ERR_U + 2 FRAME_ERR_U) u S

    None of these divides by sin beta, sin t5 or rho: near a singularity the
    angles' errors grow, but the wrist centre and R_o the kernel reproduces do
    not (which needs sin beta and c2 + k cos beta taken from D, not from a cos
    beta near +-1: the kernel's comment).  The bands add: BOUNDARY (clamped at
    a reach boundary) and BASE_AXIS
    (the azimuth ignored within the position resolution) up to the position
    resolution twice; WRIST_SINGULAR (t5 set to 0 or pi) up to the orientation
    resolution, and as much times |c4| + |t_E| at the flange; an input R off
    orthonormal by ortho_err (max |(R^T R - I)_ij|, within the kernel's
    tolerance) adds 3 ortho_err to the orientation and as much times the
    flange's distance from the wrist."""
    res = res or resolution(variant, params)
    u, S = variant.u, params.size
    rot = (6 * ANGLE_ERR_U + FRAME_ERR_U) * u
    pos = (6 * ANGLE_ERR_U + 2 * FRAME_ERR_U) * u * S
    lever = abs(params.c4) + float(np.linalg.norm(params.tool[:3, 3]))
    if status & (STATUS["BOUNDARY"] | STATUS["BASE_AXIS"]):
        pos += 2 * res.pos
    if status & STATUS["WRIST_SINGULAR"]:
        rot += res.rot
        pos += res.rot * lever
    rot += 3 * ortho_err
    pos += 3 * ortho_err * lever
    return pos, rot
