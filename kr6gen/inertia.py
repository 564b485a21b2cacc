"""Inertial data of links and payload: CAD data, central data or a pseudo-inertia,
turned into Fu's pseudo-inertia (eq. 15) and checked for physical validity.

Conventions (docs/PAPER.md section 4):

* The inertia tensor I has diagonal moments and off-diagonals
  I_xy = -integral(x y dm).  CAD programs often report the products of
  inertia as P_xy = +integral(x y dm); the model file says which
  (`products = "integral"` or `"tensor"`).
* Fu's pseudo-inertia about a frame's origin is
      J = [[ integral(r r^T dm), m c ], [ m c^T, m ]],
  with integral(r r^T dm) = (tr(I_O)/2) 1 - I_O = Sigma_c + m c c^T, where
  Sigma_c = (tr(I_c)/2) 1 - I_c and I_c is the inertia about the centre of mass.
* The parallel-axis theorem goes through the centre of mass: from the CAD
  origin to the centroid, then (implicitly, through c) to the frame origin.
* Moving a pseudo-inertia from frame B to frame F: J_F = T J_B T^T, T = F <- B.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .fields import LENGTH_WHY, MAX_LENGTH, Reader

# Relative tolerance for symmetry and orthonormality checks of user data.
# Model files carry 4 to 17 significant digits; 1e-9 accepts rounding in the
# 9th digit and rejects anything that is not meant to be exact.
_REL = 1e-9
MAX_INERTIA = 1e6 * MAX_LENGTH ** 2  # kg m^2: the heaviest link at the farthest


@dataclass(frozen=True)
class LinkInertia:
    name: str
    frame: str  # "joint", "link" or "end"
    pseudo: tuple[tuple[float, ...], ...]  # 4x4 pseudo-inertia about the frame's origin
    source: str

    @property
    def J(self) -> np.ndarray:
        return np.array(self.pseudo)

    @property
    def mass(self) -> float:
        return self.pseudo[3][3]


def _q(x) -> Fraction:
    return Fraction(float(x))  # the exact binary value


def _mat(A) -> list[list[Fraction]]:
    return [[_q(x) for x in row] for row in np.asarray(A, float)]


def _mm(A, B):
    return [[sum((A[i][k] * B[k][j] for k in range(len(B))), Fraction(0))
             for j in range(len(B[0]))] for i in range(len(A))]


def _t(A):
    return [list(r) for r in zip(*A)]


def pseudo_from_central(m: float, c: np.ndarray, Ic: np.ndarray) -> np.ndarray:
    """Pseudo-inertia about the origin of a body with mass m, centre of mass c and
    inertia tensor Ic about the centre of mass (all in the same axes).

    Computed in exact rational arithmetic from the binary values of the inputs and
    rounded once, so the result does not depend on the machine's BLAS or FMA."""
    return _float4(_pseudo_exact(_q(m), [_q(x) for x in c], _mat(Ic)))


def _pseudo_exact(m: Fraction, c: list[Fraction], Ic: list[list[Fraction]]):
    tr = Ic[0][0] + Ic[1][1] + Ic[2][2]
    J = [[Fraction(0)] * 4 for _ in range(4)]
    for i in range(3):
        for j in range(3):
            J[i][j] = (tr / 2 if i == j else 0) - Ic[i][j] + m * c[i] * c[j]
        J[i][3] = J[3][i] = m * c[i]
    J[3][3] = m
    return J


def _float4(J) -> np.ndarray:
    return np.array([[float(x) for x in row] for row in J])


def central_from_pseudo(J: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Inverse of pseudo_from_central: (m, c, Ic)."""
    m = J[3, 3]
    c = J[:3, 3] / m
    sigma_c = J[:3, :3] - m * np.outer(c, c)
    Ic = np.trace(sigma_c) * np.eye(3) - sigma_c
    return m, c, Ic


def tensor_from_components(xx, yy, zz, xy, xz, yz, products: str) -> np.ndarray:
    s = -1.0 if products == "integral" else 1.0
    return np.array([[xx, s * xy, s * xz], [s * xy, yy, s * yz], [s * xz, s * yz, zz]])


def check_central(rd: Reader, fld: str, m: float, Ic: np.ndarray, point_mass_ok: bool,
                  triangle: str = "enforce"):
    """Mass > 0, inertia symmetric positive definite, triangle inequality.
    `fld` names the field the inertia came from.  triangle = "warn" keeps a
    body that violates the triangle inequality with a warning (published data
    sets do: the Puma 560's link 3)."""
    if not m > 0:
        rd.fail(fld, f"mass must be > 0, got {m}")
    scale = max(np.abs(Ic).max(), 1e-300)
    if np.abs(Ic - Ic.T).max() > _REL * scale:
        rd.fail(fld, "the inertia tensor is not symmetric")
    if point_mass_ok and np.abs(Ic).max() == 0.0:
        return
    w = np.linalg.eigvalsh(0.5 * (Ic + Ic.T))
    if w[0] <= 0:
        rd.fail(fld, "the inertia about the centre of mass is not positive "
                                  f"definite: principal moments {_fmt(w)} kg m^2")
    if w[0] + w[1] < w[2] * (1 - _REL):
        why = (f"the principal moments about the centre of mass {_fmt(w)} kg m^2 violate "
               "the triangle inequality (I1 + I2 >= I3 holds for every real body)")
        if triangle != "warn":
            rd.fail(fld, why + "; published data that does so can be kept with "
                               "triangle_inequality = \"warn\" in its [[links]] table")
        rd.warn(fld, why + " (kept: triangle_inequality = \"warn\")")


def check_pseudo(rd: Reader, fld: str, J: np.ndarray, point_mass_ok: bool,
                 triangle: str = "enforce"):
    if not np.all(np.isfinite(J)) or np.abs(J).max() > 1e12:
        rd.fail(fld, "the pseudo-inertia is not finite or beyond any robot's (entries up to "
                     f"{np.abs(J).max():.3g}): check the mass, centre of mass and inertia")
    if np.abs(J - J.T).max() > _REL * np.abs(J).max():
        rd.fail(fld, "the pseudo-inertia is not symmetric")
    w = np.linalg.eigvalsh(J)
    if point_mass_ok and w[0] >= -_REL * w[-1]:
        return
    if w[0] <= 0 and triangle == "warn":
        # a body that violates the triangle inequality has Sigma = tr(I)/2 1 - I with
        # a negative eigenvalue: its warning is check_central's
        return
    if w[0] <= 0:
        rd.fail(fld, f"the pseudo-inertia is not positive definite: eigenvalues {_fmt(w)}. "
                     "Fu's pseudo-inertia integral([r;1][r;1]^T dm) of a real body is positive "
                     "definite; with this one the kinetic energy 1/2 Tr(V J V^T) can be "
                     "negative. (The paper's Table 3 is such a matrix: see docs/PAPER.md "
                     "section 4; give the CAD data of Tables 1-2 instead.)")


def _fmt(w) -> str:
    return "[" + ", ".join(f"{x:.3g}" for x in w) + "]"


def _rotation(rd: Reader, data: dict, fld: str) -> np.ndarray:
    R = np.array(rd.matrix(data, "axes", fld, 3))
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
        rd.fail(f"{fld}.axes", "the rows (the frame's x, y, z axes in CAD coordinates) must "
                               "be orthonormal and right-handed")
    return R


def _components(rd: Reader, data: dict, key: str, fld: str, products: str) -> np.ndarray:
    t = rd.table(data.get(key), f"{fld}.{key}", {"xx", "yy", "zz", "xy", "xz", "yz"},
                 {"xx", "yy", "zz", "xy", "xz", "yz"})
    v = {k: rd.number(t, k, f"{fld}.{key}") for k in ("xx", "yy", "zz", "xy", "xz", "yz")}
    for k, x in v.items():
        if abs(x) > MAX_INERTIA:
            rd.fail(f"{fld}.{key}.{k}", f"{x:g} kg m^2 is beyond any robot's (at most "
                                        f"{MAX_INERTIA:g} kg m^2, 1e6 kg at {MAX_LENGTH:g} m)")
    return tensor_from_components(v["xx"], v["yy"], v["zz"], v["xy"], v["xz"], v["yz"],
                                  products)


_FORMS = {
    "central": ({"mass", "com", "inertia", "products"}, {"mass", "com"}),
    "cad": ({"mass", "centroid", "inertia_about_origin", "products", "axis_point", "axes"},
            {"mass", "centroid", "inertia_about_origin", "products", "axis_point", "axes"}),
    "pseudo": ({"J"}, {"J"}),
}


def parse_inertia(rd: Reader, data, fld: str, frames: tuple[str, ...]) -> LinkInertia:
    """Read one [[links]] table (or [payload]) and return its pseudo-inertia."""
    payload = frames == ("end",)
    if not isinstance(data, dict):
        rd.fail(fld, f"expected a table, got {type(data).__name__}")
    form = rd.string(data, "form", fld, choices=tuple(_FORMS))
    extra, required = _FORMS[form]
    rd.table(data, fld, {"name", "form", "frame", "source", "triangle_inequality"} | extra,
             {"form", "frame", "source"} | required)
    triangle = rd.string(data, "triangle_inequality", fld, default="enforce",
                         choices=("enforce", "warn"))
    name = rd.string(data, "name", fld, default=fld)
    frame = rd.string(data, "frame", fld, choices=frames)
    source = rd.string(data, "source", fld)

    if form == "pseudo":
        J = np.array(rd.matrix(data, "J", fld, 4))
        check_pseudo(rd, f"{fld}.J", J, point_mass_ok=payload, triangle=triangle)
        m, _, Ic = central_from_pseudo(J)
        check_central(rd, f"{fld}.J", m, Ic, point_mass_ok=payload, triangle=triangle)
    else:
        m = rd.number(data, "mass", fld, positive=True)
        if m > 1e6:
            rd.fail(f"{fld}.mass", f"{m} kg is beyond any robot link (at most 1e6 kg)")

        def point(key):
            v = np.array(rd.vector(data, key, fld, 3))
            if np.abs(v).max() > MAX_LENGTH:
                rd.fail(f"{fld}.{key}", f"{v.tolist()} m is beyond any robot, and what "
                                        f"kr6gen serves (at most {MAX_LENGTH:g} m: "
                                        f"{LENGTH_WHY})")
            return v

        if form == "central":
            c = point("com")
            if "inertia" in data:
                products = rd.string(data, "products", fld, choices=("tensor", "integral"))
                Ic = _components(rd, data, "inertia", fld, products)
            elif payload:
                if "products" in data:
                    rd.fail(f"{fld}.products", "given without inertia: a point-mass payload "
                                               "has no products of inertia (add inertia, or "
                                               "drop products)")
                Ic = np.zeros((3, 3))  # point mass
            else:
                rd.fail(f"{fld}.inertia", "missing required key (only a payload may be a "
                                          "point mass)")
        else:  # CAD data, Tables 1-2 of the paper
            products = rd.string(data, "products", fld, choices=("tensor", "integral"))
            I_O = _components(rd, data, "inertia_about_origin", fld, products)
            cc = point("centroid")
            p = point("axis_point")
            R = _rotation(rd, data, fld)
            # parallel axis: CAD origin -> centre of mass; then the frame's axes.
            # Exact rational arithmetic on the binary inputs, rounded once at the end.
            mq, ccq, pq, Rq = _q(m), [_q(x) for x in cc], [_q(x) for x in p], _mat(R)
            c2 = sum(x * x for x in ccq)
            Icq = [[_q(I_O[i][j]) - mq * ((c2 if i == j else 0) - ccq[i] * ccq[j])
                    for j in range(3)] for i in range(3)]
            check_central(rd, f"{fld}.inertia_about_origin", m, _float4(Icq)[:3, :3],
                          point_mass_ok=False, triangle=triangle)
            Icq = _mm(_mm(Rq, Icq), _t(Rq))
            cq = [sum((Rq[i][k] * (ccq[k] - pq[k]) for k in range(3)), Fraction(0))
                  for i in range(3)]
            Ic = _float4(Icq)
            check_central(rd, f"{fld}.inertia_about_origin", m, Ic, point_mass_ok=False,
                          triangle=triangle)
            J = _float4(_pseudo_exact(mq, cq, Icq))
        if form == "central":
            check_central(rd, f"{fld}.inertia", m, Ic, point_mass_ok=payload, triangle=triangle)
            J = pseudo_from_central(m, c, Ic)
        check_pseudo(rd, fld, J, point_mass_ok=payload, triangle=triangle)
    return LinkInertia(name=name, frame=frame, pseudo=tuple(map(tuple, J.tolist())),
                       source=source)
