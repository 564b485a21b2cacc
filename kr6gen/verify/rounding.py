"""The running error recurrences of kr6gen.verify.bounds (see there), as classes
that know no sin and cos bound of their own: `kt`, the proven ulps of the
inline sin/cos table, is given by their subclasses in kr6gen.verify.bounds
(from kr6gen.verify.trig_table, whose proof evaluates blocks without sin and
cos with these classes).  So the table's proof sits between the recurrences
and the bounds that charge its result, and no module needs the one above it."""

from __future__ import annotations

import numpy as np

from ..codegen.ir import Block, Node
from ..codegen.trig import RANGE
from ..codegen.variants import FloatVariant


class _TrigK:
    @property
    def kt(self) -> float:
        raise TypeError("a block with sin or cos is bounded by kr6gen.verify.bounds, which "
                        "charges the table's proven ulps; kr6gen.verify.rounding has none")


class Evaluator(_TrigK):
    """Point by point. `peak`: the largest |value| + bound of any node, per point
    (where it reaches the type's largest value the computed code may overflow)."""

    def __init__(self, variant: FloatVariant, env: dict[str, np.ndarray], dtype=np.float64):
        self.v = variant
        self.u = variant.u
        self.k = variant.libm_ulps
        self.dtype = dtype
        self.env = {name: (np.asarray(val, dtype), np.zeros(np.shape(val))) for name, val in
                    env.items()}
        self.peak = np.zeros(np.shape(next(iter(env.values())))) if env else np.zeros(())
        for val, _ in self.env.values():
            self.peak = np.maximum(self.peak, np.abs(val.astype(float)))

    def node(self, n: Node):
        v, e = self._node(n)
        with np.errstate(over="ignore", invalid="ignore"):
            mag = np.abs(np.asarray(v).astype(float)) + e
        self.peak = np.maximum(self.peak, np.where(np.isfinite(mag), mag, np.inf))
        return v, e

    def _node(self, n: Node):
        kind = n[0]
        u = self.u
        if kind == "var":
            return self.env[n[1]]
        if kind == "const":
            # as IntervalBound: the printed double is itself the rounding of an
            # exact rational coefficient (of this block's form, which need not be
            # the spec's), so u_f64 |c| is charged unless it is an integer
            c = self.v.round(n[1])
            e = abs(c - n[1]) + (0.0 if float(n[1]).is_integer()
                                 else 2.0**-53 * abs(n[1]) + self.v.eta)
            return np.asarray(c, self.dtype), np.asarray(e, float)
        if kind == "neg":
            a, ea = self.node(n[1])
            return -a, ea
        if kind == "call":
            args = [self.node(a) for a in n[2:]]
            f = n[1]
            (a, ea) = args[0]
            if f in ("sin", "cos"):
                v = np.sin(a) if f == "sin" else np.cos(a)
                far = np.abs(a.astype(float)) + ea >= RANGE
                return v, ea + np.where(far, max(self.kt, self.k), self.kt) * u + self.v.eta
            if f == "sqrt":
                v = np.sqrt(a)
                af = np.abs(a.astype(float))
                den = np.sqrt(np.maximum(af - ea, 0.0)) + np.sqrt(af)
                prop = np.minimum(np.sqrt(ea),
                                  np.where(den > 0, ea / np.where(den > 0, den, 1.0), np.inf))
                return v, prop + u * np.abs(v.astype(float)) + self.v.eta
            if f == "sign":  # exact where the argument's sign is certain, else off by 2
                v = np.sign(a)
                return v, np.where((ea == 0) | (np.abs(a.astype(float)) > ea), 0.0, 2.0)
            if f == "atan2":
                (x, ex) = args[1]
                v = np.arctan2(a, x)
                ax, ay = np.abs(x.astype(float)), np.abs(a.astype(float))
                den = ax * ax + ay * ay - 2 * (ax * ex + ay * ea)
                prop = np.where(den > 0, (ax * ea + ay * ex) / np.maximum(den, 1e-300), np.pi)
                return v, prop + self.k * u * np.abs(v.astype(float)) + self.v.eta
            raise ValueError(f"no error model for {f}")
        (a, ea), (b, eb) = self.node(n[1]), self.node(n[2])
        af, bf = np.abs(a.astype(float)), np.abs(b.astype(float))
        if kind == "add":
            v = a + b
            prop = ea + eb
        elif kind == "sub":
            v = a - b
            prop = ea + eb
        elif kind == "mul":
            v = a * b
            prop = af * eb + bf * ea + ea * eb
        elif kind == "div":
            v = a / b
            room = bf - eb
            prop = np.where(room > 0, (af * eb + bf * ea) / np.maximum(bf * room, 1e-300), np.inf)
        else:
            raise ValueError(kind)
        return v, prop + u * (np.abs(v.astype(float)) + prop) + self.v.eta

    def block(self, b: Block) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Evaluate the block; returns {target: (value, bound)} for its outputs. A
        value may overflow the type (see peak): numpy's warning is not needed."""
        with np.errstate(over="ignore", invalid="ignore"):
            for name, n in b.temps:
                self.env[name] = self.node(n)
            return {t: self.node(n) for t, n in b.outputs}


# ---------------------------------------------------------------------------
# Domain-wide bounds: the same recurrences with every |value| replaced by an
# upper bound of |value| over a box of inputs (interval arithmetic).  The
# error recurrences are monotone in the magnitudes, so this bounds the error
# everywhere in the box: it is what the headers state.


def _sin_range(lo: float, hi: float) -> tuple[float, float]:
    import math

    if hi - lo >= 2 * math.pi:
        return -1.0, 1.0
    vals = [math.sin(lo), math.sin(hi)]
    k = math.ceil((lo - math.pi / 2) / math.pi)
    while math.pi / 2 + k * math.pi <= hi:
        vals.append(1.0 if k % 2 == 0 else -1.0)
        k += 1
    return min(vals), max(vals)


class IntervalBound(_TrigK):
    """(lo, hi, err) per node over a box of inputs."""

    def __init__(self, variant: FloatVariant, box: dict[str, tuple[float, float]]):
        self.v, self.u, self.k = variant, variant.u, variant.libm_ulps
        self.env = {name: (lo, hi, 0.0) for name, (lo, hi) in box.items()}

    def node(self, n: Node):
        import math

        kind, u = n[0], self.u
        if kind == "var":
            return self.env[n[1]]
        if kind == "const":
            # the printed double is itself the rounding of an exact rational
            # coefficient: charge u_f64 |c| unless it is an integer
            c = self.v.round(n[1])
            e = abs(c - n[1]) + (0.0 if float(n[1]).is_integer()
                                 else 2.0**-53 * abs(n[1]) + self.v.eta)
            return c, c, e
        if kind == "neg":
            lo, hi, e = self.node(n[1])
            return -hi, -lo, e
        if kind == "call":
            f = n[1]
            lo, hi, e = self.node(n[2])
            if f in ("sin", "cos"):
                shift = 0.0 if f == "sin" else math.pi / 2
                a, b = _sin_range(lo - e + shift, hi + e + shift)
                k = self.kt if max(abs(lo), abs(hi)) + e < RANGE else max(self.kt, self.k)
                return a, b, e + k * u + self.v.eta
            if f == "sign":
                a, b = float(np.sign(lo)), float(np.sign(hi))
                return a, b, 0.0 if e == 0 or lo - e > 0 or hi + e < 0 else 2.0
            if f == "sqrt":
                if lo - e < 0:
                    raise ValueError("sqrt of a possibly negative interval")
                a, b = math.sqrt(lo), math.sqrt(hi)
                prop = e / (math.sqrt(lo - e) + math.sqrt(lo)) if lo > e else math.sqrt(e)
                return a, b, prop + u * b + self.v.eta
            raise ValueError(f"no interval model for {f}")
        (al, ah, ea), (bl, bh, eb) = self.node(n[1]), self.node(n[2])
        A, B = max(abs(al), abs(ah)), max(abs(bl), abs(bh))
        if kind in ("add", "sub"):
            lo, hi = (al + bl, ah + bh) if kind == "add" else (al - bh, ah - bl)
            prop = ea + eb
        elif kind == "mul":
            p = [al * bl, al * bh, ah * bl, ah * bh]
            lo, hi = min(p), max(p)
            prop = A * eb + B * ea + ea * eb
        else:
            if bl - eb <= 0 <= bh + eb:
                raise ValueError("division by an interval that may contain 0")
            p = [al / bl, al / bh, ah / bl, ah / bh]
            lo, hi = min(p), max(p)
            bmin = min(abs(bl), abs(bh))
            prop = (A * eb + B * ea) / (bmin * (bmin - eb))
        M = max(abs(lo), abs(hi))
        return lo, hi, prop + u * (M + prop) + self.v.eta

    def block(self, b: Block) -> dict[str, tuple[float, float, float]]:
        for name, n in b.temps:
            self.env[name] = self.node(n)
        return {t: self.node(n) for t, n in b.outputs}


class BoxBound(_TrigK):
    """IntervalBound over many boxes at once: every node is (lo, hi, err), each an
    array with one entry per box. The same recurrences, operation for operation,
    as IntervalBound (tests/test_accuracy.py checks that the two agree box by box);
    numpy evaluates them for thousands of boxes in the time Python takes for a few.

    refine: {temporary name: (lo, hi)} enclosures of exact values known from
    elsewhere (arrays over the boxes); each is intersected with the interval the
    recurrences give, which stays sound because both enclose the same value."""

    def __init__(self, variant: FloatVariant, boxes: dict[str, tuple[np.ndarray, np.ndarray]],
                 refine: dict | None = None):
        self.v, self.u, self.k = variant, variant.u, variant.libm_ulps
        self.nb = len(next(iter(boxes.values()))[0])
        self.env = {name: (np.asarray(lo, float), np.asarray(hi, float), np.zeros(self.nb))
                    for name, (lo, hi) in boxes.items()}
        self.refine = refine or {}
        # the largest |value| + bound of any node over the boxes, inputs included: where
        # it reaches the type's largest value the computed code may overflow
        self.peak = max((float(np.max(np.maximum(np.abs(lo), np.abs(hi))))
                         for lo, hi, _ in self.env.values()), default=0.0)

    def _sin_range(self, lo: np.ndarray, hi: np.ndarray):
        # math.sin, point by point: the same roundings as IntervalBound's
        out_lo, out_hi = np.empty(self.nb), np.empty(self.nb)
        for i, (a, b) in enumerate(zip(lo.tolist(), hi.tolist())):
            out_lo[i], out_hi[i] = _sin_range(a, b)
        return out_lo, out_hi

    def node(self, n: Node):
        lo, hi, e = self._node(n)
        self.peak = max(self.peak, float(np.max(np.maximum(np.abs(lo), np.abs(hi)) + e)))
        return lo, hi, e

    def _node(self, n: Node):
        import math

        kind, u, nb = n[0], self.u, self.nb
        if kind == "var":
            return self.env[n[1]]
        if kind == "const":
            c = self.v.round(n[1])
            e = abs(c - n[1]) + (0.0 if float(n[1]).is_integer()
                                 else 2.0**-53 * abs(n[1]) + self.v.eta)
            return np.full(nb, c), np.full(nb, c), np.full(nb, e)
        if kind == "neg":
            lo, hi, e = self.node(n[1])
            return -hi, -lo, e
        if kind == "call":
            f = n[1]
            lo, hi, e = self.node(n[2])
            if f in ("sin", "cos"):
                shift = 0.0 if f == "sin" else math.pi / 2
                a, b = self._sin_range(lo - e + shift, hi + e + shift)
                far = np.maximum(np.abs(lo), np.abs(hi)) + e >= RANGE
                k = np.where(far, max(self.kt, self.k), self.kt)
                return a, b, e + k * u + self.v.eta
            if f == "sign":
                sure = (e == 0) | (lo - e > 0) | (hi + e < 0)
                return np.sign(lo), np.sign(hi), np.where(sure, 0.0, 2.0)
            if f == "sqrt":
                if np.any(lo - e < 0):
                    raise ValueError("sqrt of a possibly negative interval")
                a, b = np.sqrt(lo), np.sqrt(hi)
                prop = np.where(lo > e, e / (np.sqrt(np.maximum(lo - e, 0.0)) + np.sqrt(lo)),
                                np.sqrt(e))
                return a, b, prop + u * b + self.v.eta
            raise ValueError(f"no interval model for {f}")
        (al, ah, ea), (bl, bh, eb) = self.node(n[1]), self.node(n[2])
        A, B = np.maximum(np.abs(al), np.abs(ah)), np.maximum(np.abs(bl), np.abs(bh))
        if kind in ("add", "sub"):
            lo, hi = (al + bl, ah + bh) if kind == "add" else (al - bh, ah - bl)
            prop = ea + eb
        elif kind == "mul":
            p = np.array([al * bl, al * bh, ah * bl, ah * bh])
            lo, hi = p.min(axis=0), p.max(axis=0)
            prop = A * eb + B * ea + ea * eb
        else:
            bad = (bl - eb <= 0) & (0 <= bh + eb)
            if np.any(bad):
                i = int(np.argmax(bad))
                raise ValueError(f"division by an interval that may contain 0 (box {i}: "
                                 f"[{bl[i]:.4g}, {bh[i]:.4g}], error {eb[i]:.3g})")
            p = np.array([al / bl, al / bh, ah / bl, ah / bh])
            lo, hi = p.min(axis=0), p.max(axis=0)
            bmin = np.minimum(np.abs(bl), np.abs(bh))
            prop = (A * eb + B * ea) / (bmin * (bmin - eb))
        M = np.maximum(np.abs(lo), np.abs(hi))
        return lo, hi, prop + u * (M + prop) + self.v.eta

    def _set(self, name: str, val):
        if name in self.refine:
            lo, hi, e = val
            rlo, rhi = self.refine[name]
            lo, hi = np.maximum(lo, rlo), np.minimum(hi, rhi)
            if np.any(lo > hi):
                raise ValueError(f"refinement of {name} disjoint from its interval")
            val = (lo, hi, e)
        self.env[name] = val
        return val

    def block(self, b: Block) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        for name, n in b.temps:
            self._set(name, self.node(n))
        return {t: self.node(n) for t, n in b.outputs}


# The domain's joint coordinates an expression block reads are cut into equal
# pieces, at most 8 each and EXPR_BOXES pieces in all: 8 per joint costs 8^n
# boxes (2 M at n = 7, minutes per kernel); a 6-joint block reads 5 or 6
# coordinates (4 to 5 pieces each).  Unread coordinates are not cut (a cut
# there changes no bound).
