"""Warnings for implausible model data, for any input form (URDF, DH, factors).

The model-file parser refuses what no real body can be (zero or negative mass,
an inertia that is not positive definite, the triangle inequality broken
unless the link says triangle_inequality = "warn").  What it accepts can still
be implausible: data copied between links, a simulator's placeholder, digits
lost on the way.  Each rule below names the link or factor and the number:

* mass: 0 kg, or below 1 g, where no link, motor or bearing weighs so little:
  a massless frame link written with a token mass (simulators need m > 0);
* density: a body of mass m whose density nowhere exceeds rho has
  tr(I_c) = 2 int |r - c|^2 dm >= (6/5) m r_b^2, r_b the radius of the
  uniform ball of mass m and density rho (mass packed as close to the centre
  of mass as the density allows).  With rho = 22590 kg/m^3 (osmium, the
  densest element) a smaller trace is no body at all: a tiny placeholder
  inertia beside a real mass;
* placeholders: the same inertia about every axis with a one-digit value
  (2 kg with I = 0.01 kg m^2, a simulator's default of 1), and identical
  principal moments on several links (one link's data copied to the next);
* triangle inequality: with principal moments I1 <= I2 <= I3 about the
  centre of mass, (I1 + I2 - I3) / I3 = 2 int z^2 dm / I3 (z along the third
  principal axis) is the body's thickness along that axis against its
  spread across it.  Below 1e-3 the body would be a lamina thinner than about
  2 % of its width, which no link is; and data printed to 3 significant
  digits (as published tables are) carry errors of up to 5e-4 I in each
  moment, so the sum I1 + I2 - I3 is then known only to about 1.5e-3 I3: a
  margin below 1e-3 does not even have a sign the data can vouch for.
  A negative margin breaks the inequality (the parser refuses the link
  unless it says triangle_inequality = "warn");
* angles: a constant angle within 1e-3 rad of a multiple of pi/2 but not
  equal to it (to the derivation's 1e-12 quarter turns, or an importer's
  snapping tolerance): 3.141 where pi is meant, 1.5708 for pi/2.  The
  derivation keeps such an angle as the number (its cosine ~1e-4 instead of
  0 adds terms to every kernel), and the frame is off by that angle times the
  lever arm.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .chain import HALF_PI, PARSER_SNAP_QUARTER_TURNS, pi_form, quarter_turns

MIN_MASS = 1e-3  # kg
MAX_DENSITY = 22590.0  # kg/m^3, osmium
TRIANGLE_MARGIN = 1e-3
ANGLE_NEAR = 1e-3  # rad
PARSER_EXACT_RAD = PARSER_SNAP_QUARTER_TURNS * HALF_PI


@dataclass(frozen=True)
class Finding:
    """One warning: the element it is about and what is implausible."""

    element: str
    message: str

    def __str__(self) -> str:
        return f"{self.element}: {self.message}"


def _g(x: float) -> str:
    return f"{x:.6g}"


def _one_digit(x: float) -> bool:
    return x > 0 and float(f"{x:.0e}") == x


def body_findings(bodies: Sequence[tuple[str, float, object]]) -> list[Finding]:
    """Warnings for bodies given as (element, mass [kg], inertia about the
    centre of mass [kg m^2], 3x3 in any axes)."""
    out: list[Finding] = []
    moments: dict[tuple, list[str]] = {}
    for element, m, I in bodies:
        m = float(m)
        I = np.asarray(I, float)
        if m == 0.0:
            out.append(Finding(element, "mass 0 kg: a body without mass"))
            continue
        if 0.0 < m < MIN_MASS:
            out.append(Finding(element, f"mass {_g(m)} kg, below 1 g: a massless frame "
                                        "written with a token mass?"))
        if not np.all(np.isfinite(I)) or m < 0:
            continue
        w = np.linalg.eigvalsh(0.5 * (I + I.T))
        if w[0] <= 0:
            continue  # not positive definite: the parser refuses it, with the moments
        tr = float(np.trace(I))
        rb = (3.0 * m / (4.0 * math.pi * MAX_DENSITY)) ** (1.0 / 3.0)
        least = 1.2 * m * rb * rb
        if tr < least:
            out.append(Finding(element, f"tr(I) = {_g(tr)} kg m^2 about the centre of mass "
                                        f"is below {_g(least)}, the least any body of "
                                        f"{_g(m)} kg can have (a ball of osmium, the densest "
                                        "element): a placeholder inertia?"))
        off = max(abs(I[0, 1]), abs(I[0, 2]), abs(I[1, 2]))
        if off == 0.0 and I[0, 0] == I[1, 1] == I[2, 2] and _one_digit(I[0, 0]):
            out.append(Finding(element, f"mass {_g(m)} kg with I = {_g(I[0, 0])} kg m^2 about "
                                        "every axis: the pattern of a default or placeholder, "
                                        "not of measured data"))
        margin = (w[0] + w[1] - w[2]) / w[2]
        pm = "[" + ", ".join(_g(x) for x in w) + "]"
        if margin < 0:
            out.append(Finding(element, f"principal moments {pm} kg m^2 violate the triangle "
                                        f"inequality: (I1 + I2 - I3) / I3 = {margin:.3g}; "
                                        "the parser refuses the link unless it says "
                                        "triangle_inequality = \"warn\""))
        elif margin < TRIANGLE_MARGIN:
            out.append(Finding(element, f"principal moments {pm} kg m^2: (I1 + I2 - I3) / I3 = "
                                        f"{margin:.3g}, below {TRIANGLE_MARGIN:g} (a lamina, "
                                        "or data rounded past the inequality's margin)"))
        key = tuple(float(f"{x:.12g}") for x in w)
        moments.setdefault(key, []).append(element)
    for key, elements in moments.items():
        if len(elements) > 1:
            out.append(Finding(", ".join(elements),
                               "identical principal moments [" + ", ".join(_g(x) for x in key)
                               + "] kg m^2 on " + f"{len(elements)} links: one link's data "
                               "copied to another?"))
    return out


def angle_findings(angles: Sequence[tuple[str, float]],
                   exact: float = PARSER_EXACT_RAD) -> list[Finding]:
    """Warnings for constant angles (element, value [rad]) within 1e-3 rad of a
    multiple of pi/2 but farther than `exact` from it."""
    out = []
    for element, v in angles:
        k, d = quarter_turns(float(v))
        if exact < d < ANGLE_NEAR:
            text = pi_form(k)[0]
            out.append(Finding(element, f"{float(v)!r} rad is {d:.3g} rad from {text}: "
                                        f"write {text} if that is meant (the derivation "
                                        "keeps the number, and the frame is off by that "
                                        "angle times its lever arm)"))
    return out


def chain_findings(chain) -> list[Finding]:
    """Warnings for a structured chain (kr6gen.importers.chain.Chain)."""
    bodies = [(f"links[{j}] ({b.name})", b.mass, b.inertia) for j, b in enumerate(chain.bodies)]
    angles = [(f"factor {i} {f}" + (f" ({f.source})" if f.source else ""), f.value)
              for i, f in enumerate(chain.factors) if f.joint is None and f.rotation]
    return body_findings(bodies) + angle_findings(angles)


# --------------------------------------------------------------------------
# A model file as tomllib reads it

_FACTOR = re.compile(r"^\s*R[xyz]\(\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*\)\s*$")


def _link_central(link: dict) -> tuple[float, np.ndarray] | None:
    from ..inertia import central_from_pseudo, tensor_from_components

    try:
        form = link.get("form")
        if form == "pseudo":
            m, _, Ic = central_from_pseudo(np.array(link["J"], float))
            return float(m), Ic
        m = float(link["mass"])
        if form == "central":
            if "inertia" not in link:
                return None  # a point-mass payload
            t = link["inertia"]
            return m, tensor_from_components(t["xx"], t["yy"], t["zz"], t["xy"], t["xz"],
                                             t["yz"], link.get("products", "tensor"))
        if form == "cad":
            t = link["inertia_about_origin"]
            IO = tensor_from_components(t["xx"], t["yy"], t["zz"], t["xy"], t["xz"], t["yz"],
                                        link["products"])
            c = np.array(link["centroid"], float)
            return m, IO - m * (c @ c * np.eye(3) - np.outer(c, c))  # parallel axes
    except (KeyError, TypeError, ValueError, IndexError):
        return None
    return None


def model_findings(data: dict) -> list[Finding]:
    """Warnings for a model file's data (a dict as tomllib gives it): its
    [[links]] and [payload], the constant angles of [chain], [tool] and
    [[frames]], and the alpha and theta of a [dh] table.  Entries the parser
    would refuse are passed over (the parser names them)."""
    bodies = []
    links = data.get("links", [])
    if isinstance(links, list):
        for i, link in enumerate(links):
            if isinstance(link, dict):
                got = _link_central(link)
                if got is not None:
                    bodies.append((f"links[{i}] ({link.get('name', '')})", *got))
    payload = data.get("payload")
    if isinstance(payload, dict):
        got = _link_central(payload)
        if got is not None:
            bodies.append(("payload", *got))
    angles = []

    def factors(lst, where):
        if isinstance(lst, list):
            for i, f in enumerate(lst):
                m = _FACTOR.match(f) if isinstance(f, str) else None
                if m:
                    angles.append((f"{where}[{i}] {f.strip()}", float(m.group(1))))

    chain = data.get("chain")
    if isinstance(chain, dict):
        factors(chain.get("factors"), "chain.factors")
    tool = data.get("tool")
    if isinstance(tool, dict):
        factors(tool.get("factors"), "tool.factors")
    frames = data.get("frames", [])
    if isinstance(frames, list):
        for k, fr in enumerate(frames):
            if isinstance(fr, dict):
                factors(fr.get("factors"), f"frames[{k}].factors")
    dh = data.get("dh")
    if isinstance(dh, dict) and isinstance(dh.get("rows"), list):
        for i, row in enumerate(dh["rows"]):
            if isinstance(row, dict):
                for key in ("alpha", "theta"):
                    v = row.get(key)
                    if isinstance(v, (int, float)) and not isinstance(v, bool):
                        angles.append((f"dh.rows[{i}].{key}", float(v)))
    return body_findings(bodies) + angle_findings(angles)
