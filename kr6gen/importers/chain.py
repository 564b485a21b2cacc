"""The structured chain that the URDF and DH importers produce.

A chain is what a model file's [chain] (or [dh]), [[joints]] and [[links]]
say, before any text: the factor list (kinds, axes, joint indices and the
exact values the model file's text parses to), per joint its limits, speed,
acceleration and effort and the arm's own name for it, per body its mass,
centre of mass and inertia about the centre of mass in a frame of the chain
(the joint frame, right after the joint's factor, unless a body names
another factor), and gravity.  Every item carries its source.

`Chain.serial()` hands the derivations (kr6gen.derive) exactly that data as a
Serial: rotations by multiples of pi/2 exact, every other constant the
rational value of its double.

Angles: the chain grammar writes a multiple of pi/2 as pi/2, -pi/2, pi,
3*pi/2, ...; kr6gen.derive.serial.exact_angle treats an angle within 1e-12
quarter turns (1.6e-12 rad) of such a multiple as exact.  `angle_text` writes
an angle in that form exactly when the derivation would snap it, so a model
file says what the derivation computes with.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

from ..derive.serial import (QUARTER_TURN_TOL, SBody, Serial, SJoint, exact_angle, hom,
                             is_quarter_turn, rot3)

HALF_PI = math.pi / 2
PARSER_SNAP_QUARTER_TURNS = QUARTER_TURN_TOL  # kr6gen.derive.serial.exact_angle's
AXES = "xyz"
KINDS = ("Rx", "Ry", "Rz", "Tx", "Ty", "Tz")


# --------------------------------------------------------------------------
# Angles and numbers as the model file writes them


def quarter_turns(v: float) -> tuple[int, float]:
    """(k, d): the nearest multiple k pi/2 of v and the distance |v - k pi/2| [rad]."""
    k = round(v / HALF_PI)
    return int(k), abs(v - k * HALF_PI)


def pi_form(k: int) -> tuple[str, float]:
    """k quarter turns as the chain grammar writes them, and the value the
    model-file parser computes from that text (sign * num * pi / den)."""
    if k == 0:
        return "0", 0.0
    sign = "-" if k < 0 else ""
    a = abs(k)
    if a % 2 == 0:
        num, den = a // 2, 1
    else:
        num, den = a, 2
    text = sign + ("" if num == 1 else f"{num}*") + "pi" + ("" if den == 1 else f"/{den}")
    value = (-1.0 if k < 0 else 1.0) * float(num) * math.pi / float(den)
    return text, value


def snaps_in_parser(v: float) -> bool:
    """True where kr6gen.derive.serial.exact_angle takes v as a multiple of pi/2."""
    return is_quarter_turn(v)


def angle_text(v: float) -> tuple[str, float]:
    """(text, value) of a constant angle: a pi form where the derivation snaps v
    anyway, else the number itself."""
    if snaps_in_parser(v):
        return pi_form(quarter_turns(v)[0])
    return toml_float(v), float(v)


def toml_float(x: float) -> str:
    """A float as a TOML literal that reads back as the same double."""
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"{x} has no TOML literal in a model file")
    if x == 0.0:
        return "0.0"
    t = repr(x)
    return t if any(c in t for c in ".en") else t + ".0"


def toml_str(s: str) -> str:
    """A TOML basic string (JSON's escapes are TOML's)."""
    return json.dumps(s, ensure_ascii=False)


# --------------------------------------------------------------------------
# The structured chain


@dataclass(frozen=True)
class ChainFactor:
    """One factor: a joint's motion Rx/Ry/Rz(+-qN), Tx/Ty/Tz(+-qN), or a constant
    rotation [rad] or translation [m].  `text` is the argument as the model
    file writes it, `value` the double the parser reads from it (0.0 for a
    joint factor)."""

    kind: str
    joint: int | None  # 0-based joint index for a joint factor
    sign: int  # +1, or -1 for Rz(-qN); +1 for constants
    value: float
    text: str
    source: str = ""

    @property
    def axis(self) -> int:
        return AXES.index(self.kind[1])

    @property
    def rotation(self) -> bool:
        return self.kind[0] == "R"

    def __str__(self) -> str:
        return f"{self.kind}({self.text})"


def joint_factor(kind: str, j: int, sign: int, source: str = "") -> ChainFactor:
    return ChainFactor(kind, j, sign, 0.0, ("-" if sign < 0 else "") + f"q{j + 1}", source)


def constant_factor(kind: str, value: float, source: str = "") -> ChainFactor:
    """A constant factor with its value written as the model file writes it."""
    if kind[0] == "R":
        text, v = angle_text(value)
    else:
        text, v = toml_float(value), float(value)
    return ChainFactor(kind, None, 1, v, text, source)


@dataclass(frozen=True)
class JointSpec:
    """A joint's domain: radians for a revolute joint, metres for a prismatic one."""

    name: str  # q1..qn
    type: str  # "revolute" | "prismatic"
    lower: float
    upper: float
    max_speed: float  # rad/s | m/s
    max_accel: float  # rad/s^2 | m/s^2
    max_effort: float | None = None  # N m | N
    label: str = ""  # the arm's own name (URDF joint name)
    source: str = ""


@dataclass(frozen=True)
class Body:
    """Mass [kg], centre of mass [m] and inertia about it [kg m^2] (the tensor,
    off-diagonals -integral(x y dm)), in the axes of the body's frame: the
    joint frame, or the frame right after factor `frame_factor`."""

    name: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]
    source: str = ""
    frame_factor: int | None = None


@dataclass
class Chain:
    factors: tuple[ChainFactor, ...]
    joints: tuple[JointSpec, ...]
    bodies: tuple[Body, ...]
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)

    @property
    def n(self) -> int:
        return len(self.joints)

    def strings(self) -> list[str]:
        """The factor list in the chain grammar."""
        return [str(f) for f in self.factors]

    def joint_factor_index(self, j: int) -> int:
        for i, f in enumerate(self.factors):
            if f.joint == j:
                return i
        raise ValueError(f"joint q{j + 1} has no factor")

    def serial(self) -> Serial:
        """The chain as kr6gen.derive reads it (exact values)."""
        joints = []
        C = sp.eye(4)
        for f in self.factors:
            if f.joint is not None:
                if f.joint != len(joints):
                    raise ValueError(f"factor {f}: the joints must be q1..qn in order")
                joints.append(SJoint("R" if f.rotation else "P", f.axis, f.sign,
                                     sp.ImmutableMatrix(C)))
                C = sp.eye(4)
            else:
                C = C * exact_factor(f)
        if len(joints) != self.n or len(self.bodies) != self.n:
            raise ValueError(f"{len(joints)} joint factors, {self.n} joints and {len(self.bodies)} bodies")
        bodies = []
        for j, b in enumerate(self.bodies):
            m = sp.Rational(b.mass)
            c = sp.Matrix([sp.Rational(x) for x in b.com])
            Ic = sp.Matrix(3, 3, lambda a, k: sp.Rational(b.inertia[a][k]))
            if b.frame_factor is not None:
                T = self.body_frame(j, b.frame_factor)
                R, p = T[:3, :3], T[:3, 3]
                c, Ic = R * c + p, R * Ic * R.T
            Io = Ic + m * ((c.T * c)[0] * sp.eye(3) - c * c.T)
            bodies.append(SBody(m, tuple(m * x for x in c), sp.ImmutableMatrix(Io)))
        g = tuple(sp.Rational(x) for x in self.gravity)
        return Serial(joints, bodies, sp.ImmutableMatrix(C), g)

    def body_frame(self, j: int, frame_factor: int) -> sp.Matrix:
        """Exact transform from the frame after factor `frame_factor` to joint j's
        frame: the constant factors between them."""
        i0 = self.joint_factor_index(j)
        if frame_factor < i0:
            raise ValueError(f"body {j + 1}'s frame (after factor {frame_factor}) lies before "
                             f"its joint's factor ({i0})")
        T = sp.eye(4)
        for f in self.factors[i0 + 1:frame_factor + 1]:
            if f.joint is not None:
                raise ValueError(f"body {j + 1}'s frame lies beyond joint {f.joint + 1}")
            T = T * exact_factor(f)
        return T


def exact_factor(f: ChainFactor) -> sp.Matrix:
    """The 4x4 of a constant factor, exactly as the derivation takes it."""
    if f.rotation:
        c, s = exact_angle(f.value)
        return hom(rot3(f.axis, c, s), [0, 0, 0])
    p = [sp.Integer(0)] * 3
    p[f.axis] = sp.Rational(f.value)
    return hom(sp.eye(3), p)


# --------------------------------------------------------------------------
# Exact rational 3x3 algebra for merging and rotating bodies (rounded once)


def fmat(rows) -> list[list[Fraction]]:
    return [[Fraction(float(x)) for x in r] for r in rows]


def fmm(A, B):
    return [[sum((A[i][k] * B[k][j] for k in range(3)), Fraction(0)) for j in range(3)]
            for i in range(3)]


def fmv(A, v):
    return [sum((A[i][k] * v[k] for k in range(3)), Fraction(0)) for i in range(3)]


def ft(A):
    return [list(r) for r in zip(*A)]


def feye():
    return [[Fraction(int(i == j)) for j in range(3)] for i in range(3)]


def _frac(x) -> Fraction:
    if isinstance(x, int):
        return Fraction(x)
    return Fraction(int(x.p), int(x.q))  # a sympy Rational


def frot(axis: int, value: float):
    """The rotation about one axis by `value` exactly as the derivation takes it
    (multiples of pi/2 exact, else the doubles' cos and sin)."""
    return [[_frac(x) for x in row] for row in rot3(axis, *exact_angle(value)).tolist()]


@dataclass
class ExactPart:
    """A rigid part in exact arithmetic: mass, centre of mass and inertia about it."""

    m: Fraction
    c: list[Fraction]
    Ic: list[list[Fraction]]

    def moved(self, R, p) -> "ExactPart":
        """The part seen from a frame in which its frame has rotation R, origin p."""
        return ExactPart(self.m, [a + b for a, b in zip(fmv(R, self.c), p)],
                         fmm(fmm(R, self.Ic), ft(R)))


def combine(parts: list[ExactPart]) -> ExactPart:
    """Parts rigidly joined: total mass, common centre of mass, inertia about it
    (parallel axes)."""
    m = sum((p.m for p in parts), Fraction(0))
    if m == 0:
        return ExactPart(m, [Fraction(0)] * 3, [[Fraction(0)] * 3 for _ in range(3)])
    c = [sum((p.m * p.c[i] for p in parts), Fraction(0)) / m for i in range(3)]
    Ic = [[Fraction(0)] * 3 for _ in range(3)]
    for p in parts:
        d = [p.c[i] - c[i] for i in range(3)]
        d2 = sum(x * x for x in d)
        for i in range(3):
            for j in range(3):
                Ic[i][j] += p.Ic[i][j] + p.m * ((d2 if i == j else 0) - d[i] * d[j])
    return ExactPart(m, c, Ic)
