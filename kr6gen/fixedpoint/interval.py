"""Vectorised interval arithmetic with outward rounding, over a batch of boxes.

An interval is a pair (lo, hi) of float64 arrays of one shape (one entry per
box of the subdivided domain).  Every operation computes the endpoints in
double precision and then widens them outward by `widen`, which covers the
rounding of the endpoint computation itself (relative 2^-52 plus an absolute
2^-1000 for results near zero): each result interval encloses the exact
real range of the operation over the operand intervals.
"""

from __future__ import annotations

import math

import numpy as np

_REL = 2.0 ** -50
_ABS = 2.0 ** -1000


def widen(lo, hi):
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    return lo - np.abs(lo) * _REL - _ABS, hi + np.abs(hi) * _REL + _ABS


def up(x):
    """An upper bound of a nonnegative double computed with a few roundings."""
    return np.asarray(x, float) * (1.0 + _REL) + _ABS


def add(a, b):
    return widen(a[0] + b[0], a[1] + b[1])


def sub(a, b):
    return widen(a[0] - b[1], a[1] - b[0])


def neg(a):
    return -a[1], -a[0]


def mul(a, b):
    p = [a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]]
    return widen(np.minimum.reduce(p), np.maximum.reduce(p))


def sqr(a):
    lo, hi = a
    m = np.maximum(np.abs(lo), np.abs(hi))
    mn = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
    return widen(mn * mn, m * m)


def mag(a):
    return np.maximum(np.abs(a[0]), np.abs(a[1]))


def _contains(lo, hi, phase):
    """1 where some phase + 2 pi k lies in [lo, hi]."""
    k = np.ceil((lo - phase) / (2 * math.pi))
    return phase + 2 * math.pi * k <= hi


def sin(a):
    """Range of sin over [lo, hi], endpoints widened by 1e-15 (libm's error)."""
    lo, hi = a
    vlo, vhi = np.sin(lo), np.sin(hi)
    mn = np.minimum(vlo, vhi) - 1e-15
    mx = np.maximum(vlo, vhi) + 1e-15
    # the extremum tests are widened by 1e-12 rad: a maximum near an endpoint counts
    top = _contains(lo - 1e-12, hi + 1e-12, math.pi / 2)
    bot = _contains(lo - 1e-12, hi + 1e-12, -math.pi / 2)
    wide = (hi - lo) >= 2 * math.pi
    mx = np.where(top | wide, 1.0, np.minimum(mx, 1.0))
    mn = np.where(bot | wide, -1.0, np.maximum(mn, -1.0))
    return mn, mx


def cos(a):
    lo, hi = a
    vlo, vhi = np.cos(lo), np.cos(hi)
    mn = np.minimum(vlo, vhi) - 1e-15
    mx = np.maximum(vlo, vhi) + 1e-15
    top = _contains(lo - 1e-12, hi + 1e-12, 0.0)
    bot = _contains(lo - 1e-12, hi + 1e-12, math.pi)
    wide = (hi - lo) >= 2 * math.pi
    mx = np.where(top | wide, 1.0, np.minimum(mx, 1.0))
    mn = np.where(bot | wide, -1.0, np.maximum(mn, -1.0))
    return mn, mx
