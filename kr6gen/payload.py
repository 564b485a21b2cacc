"""The runtime payload's declared range ([payload_range] in the model file).

With [payload_range], kr6gen generates dynamics kernels that take the payload
as an argument (kr6gen.payload_kernels): the body fixed to the end frame (the
tool frame with a [tool]), as ten standard parameters in the order the
regressor's link parameters share (kr6gen.parameters; kr6gen.identify.regressor,
docs/IDENTIFICATION.md):

    payload = (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz)

m the mass [kg], c its centre of mass in the end frame [m], I its inertia
tensor about the end frame's origin [kg m^2] (not about c: the dynamics are
linear in these ten), with the tensor's off-diagonal elements I_xy =
-integral x y dm.  I about the origin is I_c + m (|c|^2 1 - c c^T), I_c the
inertia about the centre of mass; `payload_parameters` converts.

The range declares what the error bounds and the fixed-point formats cover:
the mass in [m_lo, m_hi], the centre of mass in a box of the end frame, the
central inertia's largest principal moment at most I_max.  `parameter_box`
encloses every payload of that range in a box of the ten parameters
(interval arithmetic, rounded outwards), which is the box the analysis runs
over; it is a superset (its corners need not be physical bodies), so every
bound over it holds for every payload in the range.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .fields import MAX_LENGTH, Reader
from .parameters import INERTIA_INDEX, inertia_tensor, pseudo_inertia
from .parameters import PARAMETERS  # noqa: F401 (re-exported: the argument's order)

UNITS = ("kg", "kg m", "kg m", "kg m", "kg m^2", "kg m^2", "kg m^2", "kg m^2", "kg m^2",
         "kg m^2")  # of PARAMETERS
MAX_MASS = 1e6  # kg, as a link's (kr6gen.inertia)
MAX_INERTIA = 1e10  # kg m^2, as a link's inertia components
# the sampled payloads' grid, 2^-GRID: sums and halves of such numbers below 2^16 are
# exact in double, so E = tr(I_o)/2 1 - I_o of a baked payload is
GRID = 36


@dataclass(frozen=True)
class PayloadRange:
    mass: tuple[float, float]  # kg, 0 <= lo <= hi
    com: tuple[tuple[float, float], ...]  # 3 intervals, m, in the end frame
    inertia_max: float  # kg m^2, >= 0: the central inertia's largest principal moment
    source: str = ""

    def parameter_box(self) -> list[tuple[float, float]]:
        """Intervals of the ten parameters that enclose every payload in the range."""
        m = self.mass
        c = self.com
        L = self.inertia_max
        box = [m] + [_mul(m, ci) for ci in c]
        sq = [_sq(ci) for ci in c]
        for r, k in INERTIA_INDEX.values():
            if r == k:  # I_c,rr in [0, L]; m (c_a^2 + c_b^2) for the other two axes
                a, b = [i for i in range(3) if i != r]
                lo, hi = _mul(m, (sq[a][0] + sq[b][0], sq[a][1] + sq[b][1]))
                box.append((lo, hi + L))
            else:  # |I_c,rk| <= L / 2 (eigenvalues in [0, L]); - m c_r c_k
                lo, hi = _mul(m, _mul(c[r], c[k]))
                box.append((-hi - L / 2, -lo + L / 2))
        return [(_down(lo), _up(hi)) for lo, hi in box]

    def contains(self, p, rel: float = 0.0) -> bool:
        """Whether the ten parameters p are those of a payload of the range: mass and
        centre of mass within their intervals, the central inertia positive
        semidefinite with its largest principal moment at most inertia_max (each
        widened by rel of its scale)."""
        m, c, Ic = central(p)
        if not (self.mass[0] - rel * self.mass[1] <= m <= self.mass[1] * (1 + rel)):
            return False
        if m > 0:
            for (lo, hi), x in zip(self.com, c):
                w = rel * max(abs(lo), abs(hi), 1e-300)
                if not lo - w <= x <= hi + w:
                    return False
        ev = np.linalg.eigvalsh(Ic)
        tol = rel * max(self.inertia_max, 1e-300)
        return bool(ev[0] >= -tol and ev[-1] <= self.inertia_max + tol)

    def samples(self, n: int, seed: int = 19) -> np.ndarray:
        """n payloads of the range as (n, 10) parameters: the heaviest and the
        lightest at the com box's corners first, then random ones (uniform mass and
        centre of mass, a random rotation of principal moments in [0, I_max] that
        satisfy the triangle inequality)."""
        rng = np.random.default_rng(seed)
        out = []
        corners = [(a, b, cc) for a in self.com[0] for b in self.com[1] for cc in self.com[2]]
        for k in range(n):
            if k < 2 * len(corners):
                mass = self.mass[1] if k % 2 == 0 else self.mass[0]
                c = np.array(corners[k // 2])
                moments = np.array([0.5, 0.5, 1.0]) * self.inertia_max
            else:
                mass = rng.uniform(*self.mass)
                c = np.array([rng.uniform(lo, hi) for lo, hi in self.com])
                a, b = rng.uniform(0, 1, 2)
                moments = np.sort(np.array([a, b, a + b]) / max(1.0, a + b)) * self.inertia_max
            Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            Ic = Q @ np.diag(moments) @ Q.T
            out.append(payload_parameters(mass, c, (Ic + Ic.T) / 2))
        return self._dyadic(np.array(out))

    def _dyadic(self, p: np.ndarray) -> np.ndarray:
        """p on the grid of 2^-GRID, moved inwards into the parameter box: the model
        with such a payload baked (`baked`) holds its pseudo-inertia exactly."""
        box = self.parameter_box()
        s = 2.0 ** GRID
        out = np.trunc(p * s)
        for i, (lo, hi) in enumerate(box):
            out[:, i] = np.clip(out[:, i], math.ceil(lo * s), math.floor(hi * s))
        return out / s


def payload_parameters(mass: float, com, Ic) -> np.ndarray:
    """The ten parameters (PARAMETERS) of a payload of mass m [kg], centre of mass
    com [m] in the end frame and inertia tensor Ic [kg m^2] about the centre of mass
    (3 x 3, off-diagonal elements -integral x y dm)."""
    c = np.asarray(com, dtype=float)
    Io = np.asarray(Ic, dtype=float) + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([mass, *(mass * c)] + [Io[r, k] for r, k in INERTIA_INDEX.values()])


def pseudo_exact(p) -> list[list[Fraction]]:
    """Fu's pseudo-inertia [[E, m c], [m c^T, m]], E = tr(I_o)/2 1 - I_o, of the ten
    parameters p, exactly (the doubles' rationals; kr6gen.parameters.pseudo_inertia)."""
    return pseudo_inertia([Fraction(float(x)) for x in p])


def baked(model, p):
    """The model with the payload p (ten parameters) as its [payload] (frame "end"),
    what the runtime payload kernels must equal at p.  Raises ValueError unless the
    pseudo-inertia is exact in doubles (p on the 2^-GRID grid, PayloadRange.samples)."""
    from .inertia import LinkInertia

    J = pseudo_exact(p)
    pseudo = tuple(tuple(float(x) for x in row) for row in J)
    if any(Fraction(x) != y for rx, ry in zip(pseudo, J) for x, y in zip(rx, ry)):
        raise ValueError(f"payload {list(map(float, p))}: its pseudo-inertia is not exact "
                         f"in doubles (use parameters on the 2^-{GRID} grid)")
    return dataclasses.replace(model, payload=LinkInertia(
        "runtime payload", "end", pseudo, "the runtime payload kernels' argument"))


def central(p) -> tuple[float, np.ndarray, np.ndarray]:
    """(m, c, I_c) of the ten parameters p (c = 0 for a zero mass)."""
    p = np.asarray(p, dtype=float)
    m = float(p[0])
    c = p[1:4] / m if m > 0 else np.zeros(3)
    Io = np.array(inertia_tensor(p), dtype=float)
    return m, c, Io - m * (c @ c * np.eye(3) - np.outer(c, c))


def _mul(a, b):
    ps = [x * y for x in a for y in b]
    return min(ps), max(ps)


def _sq(a):
    lo, hi = a
    if lo <= 0.0 <= hi:
        return 0.0, max(lo * lo, hi * hi)
    return min(lo * lo, hi * hi), max(lo * lo, hi * hi)


def _down(x: float) -> float:
    """x rounded outwards by a few ulps: the interval products above round to nearest."""
    return 0.0 if x == 0.0 else float(np.nextafter(x - 4e-16 * abs(x), -np.inf))


def _up(x: float) -> float:
    return 0.0 if x == 0.0 else float(np.nextafter(x + 4e-16 * abs(x), np.inf))


def parse_payload_range(rd: Reader, data) -> PayloadRange:
    """The [payload_range] table: `mass = [lo, hi]` (kg, 0 <= lo <= hi <= 1e6, hi > 0),
    `com = [[x_lo, x_hi], [y_lo, y_hi], [z_lo, z_hi]]` (m, in the end frame, each
    within +-MAX_LENGTH), `inertia_max` (kg m^2, >= 0), `source`."""
    fld = "payload_range"
    rd.table(data, fld, {"mass", "com", "inertia_max", "source"},
             {"mass", "com", "inertia_max", "source"})
    source = rd.string(data, "source", fld)

    def interval(v, name, lo_min, hi_max, unit):
        if not isinstance(v, list) or len(v) != 2:
            rd.fail(name, f"expected [lower, upper] in {unit}, got {v!r}")
        lo, hi = (rd._num(x, f"{name}[{i}]") for i, x in enumerate(v))
        if lo > hi:
            rd.fail(name, f"lower {lo:g} is above upper {hi:g}")
        if lo < lo_min or hi > hi_max:
            rd.fail(name, f"[{lo:g}, {hi:g}] {unit} is outside [{lo_min:g}, {hi_max:g}] {unit}")
        return lo, hi

    mass = interval(data["mass"], f"{fld}.mass", 0.0, MAX_MASS, "kg")
    if mass[1] <= 0.0:
        rd.fail(f"{fld}.mass", "the upper mass must be > 0 (a range of only 0 kg is no payload)")
    com = data["com"]
    if not isinstance(com, list) or len(com) != 3:
        rd.fail(f"{fld}.com", "expected three [lower, upper] intervals (x, y, z) in m")
    com = tuple(interval(v, f"{fld}.com[{i}]", -MAX_LENGTH, MAX_LENGTH, "m")
                for i, v in enumerate(com))
    inertia_max = rd.number(data, "inertia_max", fld)
    if not 0.0 <= inertia_max <= MAX_INERTIA:
        rd.fail(f"{fld}.inertia_max", f"{inertia_max:g} kg m^2 is outside [0, {MAX_INERTIA:g}] "
                                      f"(the largest principal moment about the centre of mass)")
    return PayloadRange(mass, com, inertia_max, source)


def range_lines(pr: PayloadRange) -> list[str]:
    """The range as the headers state it."""
    (xl, xh), (yl, yh), (zl, zh) = pr.com
    return [f"runtime payload: {pr.mass[0]:g} to {pr.mass[1]:g} kg, centre of mass in the end",
            f"  frame's [{xl:g}, {xh:g}] x [{yl:g}, {yh:g}] x [{zl:g}, {zh:g}] m, principal",
            f"  moments about it in [0, {pr.inertia_max:g}] kg m^2"]

