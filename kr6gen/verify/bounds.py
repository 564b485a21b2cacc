"""Running error analysis of IR blocks: sound bounds on the rounding error of
the generated straight-line code, evaluated point by point.

For every node the evaluator carries the computed value v and a bound e on
|v - exact| (exact: real arithmetic on the same, exactly known, inputs).
With unit roundoff u, for an operation o on operands (a, ea), (b, eb):

    add/sub : e = ea + eb                        + u (|v| + ea + eb)
    mul     : e = |a| eb + |b| ea + ea eb        + u (|v| + ...)
    div     : e = (|a| eb + |b| ea) / (|b| (|b| - eb)) + u (|v| + ...)
    sqrt    : e = ea / (sqrt(a - ea) + sqrt(a))  + u |v|         (correctly rounded)
    sin/cos : e = ea                             + k_t u         (the inline table, proven
                                                                  k_t ulp; libm's k beyond it)
    atan2   : e = (|x| ey + |y| ex) / (x^2 + y^2 - 2 (|x| ex + |y| ey)) + k u |v|
    sign    : e = 0 where ea = 0 or |a| > ea (the sign is certain), else 2
              (the drives' Coulomb friction takes the sign of an input, qd: exact)
    const c : e = |c - fl(c)| + u_f64 |c| + eta (fl: to the variant; u_f64 |c| + eta:
                                                 the coefficient's own rounding from its
                                                 exact rational, not charged for integers)

and every rounded operation adds eta (below).

Each rounding is bounded by u times the magnitude of the operation's exact
result, which is at most |v| + (the propagated bound), plus eta, the absolute
error of a result below the type's smallest normal (FloatVariant.eta: half its
smallest subnormal, f64 more, since these bounds are computed in double and
round absolutely there too); constants that are not integers carry eta as
well (the exact rational's rounding to a double, subnormal for a gravity of
5e-324 m/s^2).  So the bound is sound and no first-order term is dropped.
The bound itself is computed in double precision, a relative perturbation of
order 1e-16 of a bound (in the normal range; eta covers the subnormal one):
the golden tolerances multiply it by 1.01, the headers' statements by
1 + 2^-40 before rounding up to two digits (kr6gen.codegen.render.stated).
"""

from __future__ import annotations

import numpy as np

from ..codegen.ir import Block
from ..codegen.variants import FloatVariant
from . import rounding
from .trig_table import trig_ulps


class _TableK:
    @property
    def kt(self) -> float:
        """Proven ulps of the blocks' table sin and cos (computed once per variant)."""
        return trig_ulps(self.v)


class Evaluator(_TableK, rounding.Evaluator):
    __doc__ = rounding.Evaluator.__doc__


class IntervalBound(_TableK, rounding.IntervalBound):
    __doc__ = rounding.IntervalBound.__doc__


class BoxBound(_TableK, rounding.BoxBound):
    __doc__ = rounding.BoxBound.__doc__


def evaluate_block(b: Block, variant: FloatVariant, inputs: dict[str, np.ndarray], dtype=None):
    ev = Evaluator(variant, inputs, dtype or variant.np_dtype)
    return ev.block(b)


EXPR_BOXES = 4096


def angles_read(*blocks: Block) -> list[str]:
    """The joint coordinates q[i] the blocks read, in index order."""
    from ..codegen.ir import reads

    names: set = set()
    for b in blocks:
        for _, n in b.temps + b.outputs:
            reads(n, names)
    return sorted((x for x in names if x.startswith("q[")), key=lambda x: int(x[2:-1]))


def budget_split(coords: list[str], budget: int, most: int | None = None) -> dict[str, int]:
    """Equal pieces per coordinate, (pieces)^k <= budget, at most `most` each."""
    if not coords:
        return {}
    per = max(1, int(round(budget ** (1.0 / len(coords)))))
    while per > 1 and per ** len(coords) > budget:
        per -= 1
    if most is not None:
        per = min(per, most)
    return {a: per for a in coords}


def expression_split(*blocks: Block) -> dict[str, int]:
    """The split of the joint coordinates for an expression kernel's bounds."""
    return budget_split(angles_read(*blocks), EXPR_BOXES, most=8)


def split_boxes(box: dict[str, tuple[float, float]], split: dict[str, int]):
    """The box cut into equal pieces along `split`'s inputs, as BoxBound's arrays
    (the last input varies fastest, as itertools.product orders them)."""
    names = [n for n in split if split[n] > 1]
    edges = {n: np.linspace(box[n][0], box[n][1], split[n] + 1) for n in names}
    grids = np.meshgrid(*[np.arange(split[n]) for n in names], indexing="ij")
    idx = {n: g.ravel() for n, g in zip(names, grids)}
    nb = int(np.prod([split[n] for n in names])) if names else 1
    out = {}
    for name, (lo, hi) in box.items():
        if name in idx:
            out[name] = (edges[name][idx[name]], edges[name][idx[name] + 1])
        else:
            out[name] = (np.full(nb, float(lo)), np.full(nb, float(hi)))
    return out


def domain_bounds(b: Block, variant: FloatVariant, box: dict[str, tuple[float, float]],
                  split: dict[str, int], refine=None, with_peak: bool = False):
    """Sound error bound of every output over the box, the box's `split` inputs cut
    into equal pieces (a finer cut tightens the interval magnitudes). with_peak:
    (bounds, peak), peak the largest |value| + bound any node reaches (BoxBound):
    the bounds hold only where it stays below the type's largest value."""
    bb = BoxBound(variant, split_boxes(box, split), refine)
    res = bb.block(b)
    bounds = {t: float(np.max(e)) for t, (_, _, e) in res.items()}
    return (bounds, bb.peak) if with_peak else bounds


def domain_ranges(b: Block, variant: FloatVariant, box: dict[str, tuple[float, float]],
                  split: dict[str, int]) -> dict[str, tuple[float, float]]:
    """An enclosure of every output as computed (exact range widened by its error
    bound) over the box."""
    res = BoxBound(variant, split_boxes(box, split)).block(b)
    return {t: (float(np.min(lo - e)), float(np.max(hi + e))) for t, (lo, hi, e) in res.items()}
