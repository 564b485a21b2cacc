"""A Serial chain (kr6gen.derive.serial) from a factor list in the model file's
chain grammar, for the six-joint models the closed form is tested on.

The grammar is the model file's (README, "The model file"): factors
right-multiplied, `Rx(a)`, `Ry(a)`, `Rz(a)` with a number of radians or a
multiple of pi (`pi/2`, `-pi/2`, `2*pi/3`), `Tx(d)`, `Ty(d)`, `Tz(d)` with a
length name, its negation or a number of metres, and joints `Rz(qN)` in order,
here any number of them.  Constants are exact as kr6gen.derive.serial makes
them: multiples of pi/2 give 0 and +-1, lengths the exact binary values of
their doubles.  Bodies are left massless: the closed form reads the
kinematics only."""

from __future__ import annotations

import math
import re

import sympy as sp

from ..derive.serial import SBody, Serial, SJoint, exact_angle, hom, rot3

_FACTOR = re.compile(r"^\s*([RT])([xyz])\((.*)\)\s*$")


def _angle(text: str) -> float:
    t = text.replace(" ", "")
    m = re.fullmatch(r"(-?)(?:(\d+(?:\.\d*)?)\*)?pi(?:/(\d+(?:\.\d*)?))?", t)
    if m:
        v = math.pi * float(m.group(2) or 1) / float(m.group(3) or 1)
        return -v if m.group(1) else v
    return float(t)


def _length(text: str, lengths: dict) -> sp.Expr:
    t = text.replace(" ", "")
    neg = t.startswith("-")
    name = t[1:] if neg else t
    if name in lengths:
        v = sp.Rational(float(lengths[name]))
    else:
        v = sp.Rational(float(name))
    return -v if neg else v


def serial_from_factors(factors: list[str], lengths: dict | None = None) -> Serial:
    """The chain of a factor list; joints are the factors Rz(qN), in order."""
    lengths = lengths or {}
    joints, T = [], sp.eye(4)
    n = 0
    for f in factors:
        m = _FACTOR.match(f)
        if not m:
            raise ValueError(f"{f!r}: not a factor of the chain grammar")
        kind, ax, arg = m.group(1), "xyz".index(m.group(2)), m.group(3).strip()
        if kind == "R" and re.fullmatch(r"q\d+", arg):
            if int(arg[1:]) != n + 1 or ax != 2:
                raise ValueError(f"{f!r}: joints are Rz(q1), Rz(q2), ... in order")
            joints.append(SJoint("R", 2, 1, sp.ImmutableMatrix(T)))
            T, n = sp.eye(4), n + 1
        elif kind == "R":
            c, s = exact_angle(_angle(arg))
            T = T * hom(rot3(ax, sp.sympify(c), sp.sympify(s)), [0, 0, 0])
        else:
            p = [sp.Integer(0)] * 3
            p[ax] = _length(arg, lengths)
            T = T * hom(sp.eye(3), p)
    zero = SBody(sp.Integer(0), (sp.Integer(0),) * 3, sp.ImmutableMatrix(sp.zeros(3, 3)))
    return Serial(joints, [zero] * n, sp.ImmutableMatrix(T), (0, 0, 0))
