"""A rigid body's ten standard parameters, and its pseudo-inertia from them.

The inverse dynamics are linear in each body's

    p = (m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz)

m the mass [kg], mc = m c the first moment [kg m], I the inertia tensor about
the frame's origin [kg m^2] (not about the centre of mass), with the
off-diagonal elements of the tensor, I_xy = -integral(x y dm) (Pinocchio's
order and sign).  This one order is shared by the regressor's link parameters
(kr6gen.identify.regressor, LINK_KINDS) and the runtime payload argument
(kr6gen.payload, payload_kernels), so an identified payload or link feeds either.

Fu's pseudo-inertia about the same origin (docs/PAPER.md section 4, kr6gen.inertia):

    J = [[E, m c], [m c^T, m]],   E = integral(r r^T dm) = tr(I)/2 1 - I.
"""

from __future__ import annotations

PARAMETERS = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
# (row, column) in I of each inertia parameter, in PARAMETERS order
INERTIA_INDEX = {"I_xx": (0, 0), "I_xy": (0, 1), "I_yy": (1, 1), "I_xz": (0, 2),
                 "I_yz": (1, 2), "I_zz": (2, 2)}


def inertia_tensor(p) -> list[list]:
    """I (3x3, symmetric) of the ten parameters p, as p's own numbers."""
    I = [[None] * 3 for _ in range(3)]
    for (r, k), v in zip(INERTIA_INDEX.values(), p[4:10]):
        I[r][k] = I[k][r] = v
    return I


def pseudo_inertia(p) -> list[list]:
    """Fu's pseudo-inertia J (4x4 rows) of the ten parameters p, in p's own
    arithmetic: exact for Fractions (kr6gen.payload.pseudo_exact), each entry
    rounded once for floats (kr6gen.identify.estimate.pseudo_from_link).  The
    diagonal of E is tr(I)/2 - I_aa and its off-diagonal tr(I)/2 * 0 - I_ab,
    numpy's tr(I)/2 eye(3) - I element by element, signed zeros included."""
    I = inertia_tensor(p)
    half = (I[0][0] + I[1][1] + I[2][2]) / 2
    J = [[half * (a == b) - I[a][b] for b in range(3)] + [p[1 + a]] for a in range(3)]
    J.append([p[1], p[2], p[3], p[0]])
    return J
