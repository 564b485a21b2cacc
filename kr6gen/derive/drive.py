"""The drive trains' terms in the joint-space dynamics (kr6gen.model.Drive).

Each joint's rotor, seen through its gear, adds the reflected inertia
I_a,j = G_j^2 I_m,j (kr6gen.model.Drive.reflected; (2 pi G_j)^2 I_m,j for a
prismatic joint) to D's diagonal, and its friction at the joint

    tau_f,j = F_v,j qd_j + F_c,j sign(qd_j) + F_o,j,    sign(0) = 0,

to the torque, so that

    tau = D(q) qdd + h(q, qd) + c(q) + diag(I_a) qdd + tau_f(qd)

(the rotors' kinetic energy qd^T diag(I_a) qd / 2).  Every coefficient is the
exact rational of the model's double, as everywhere in the derivations.  The
baked dynamics kernels (kr6gen.kernels), the runtime-payload kernels
(kr6gen.payload_kernels) and their check (kr6gen.verify.payload_check) all take
the terms from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp


@dataclass(frozen=True)
class DriveTerms:
    rotor: tuple  # I_a,j: the reflected rotor inertia [kg m^2; kg], exact, 0 without a drive
    friction: tuple  # tau_f,j(qd_j) [N m; N], 0 without friction

    @property
    def has_rotor(self) -> bool:
        return any(self.rotor)

    @property
    def has_friction(self) -> bool:
        return any(f != 0 for f in self.friction)

    def mass_entry(self, D, i: int, k: int):
        """D[i, k] of the arm's links plus the rotor inertia on the diagonal."""
        return D[i, k] + (self.rotor[i] if i == k else 0)

    def mass_matrix(self, D) -> list:
        """D with the rotor inertias, row-major (n * n entries)."""
        n = len(self.rotor)
        return [self.mass_entry(D, i, k) for i in range(n) for k in range(n)]

    def torques(self, tau, qdd) -> list:
        """tau_j + I_a,j qdd_j + tau_f,j for the links' torques tau."""
        return [t + self.rotor[i] * qdd[i] + self.friction[i] for i, t in enumerate(tau)]

    def kinetic(self, qd):
        """The rotors' kinetic energy qd^T diag(I_a) qd / 2."""
        return sum((self.rotor[i] * qd[i] ** 2 for i in range(len(self.rotor))),
                   sp.Integer(0)) / 2


def drive_terms(model, qd) -> DriveTerms:
    """The drive-train terms of `model` (kr6gen.model.Model: its reflected_inertia
    and friction_drives, None where a joint has no friction or [dynamics] friction
    is off) in the joint-velocity symbols qd."""
    rotor = tuple(sp.Rational(x) for x in model.reflected_inertia)
    friction = tuple(
        sp.Integer(0) if dr is None else
        sp.Rational(dr.viscous) * qd[i] + sp.Rational(dr.coulomb) * sp.sign(qd[i])
        + sp.Rational(dr.friction_offset) for i, dr in enumerate(model.friction_drives))
    return DriveTerms(rotor, friction)
