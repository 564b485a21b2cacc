"""A kr6gen model (kr6gen.model.Model) as the identification reads it: its
Serial chain is kr6gen.derive.serial.serial_from_model's, the one every
derivation uses (revolute and prismatic joints, negated joints, link frames
moved into the joint frames, the payload merged into the last body, which
identification cannot tell from it), and its standard parameters with the
drive trains.
"""

from __future__ import annotations

import numpy as np

from ..derive.serial import serial_from_model
from ..model import Model
from .regressor import pi_from_serial

__all__ = ["model_drive", "model_pi", "serial_from_model"]


def model_drive(model: Model) -> np.ndarray:
    """(n, 4) [I_a, F_v, F_c, F_o] of the model's drive trains ([joints.drive]: the
    rotor inertia seen at the joint; 0 where a joint has none, and the friction 0
    with [dynamics] friction = false)."""
    out = np.zeros((model.n, 4))
    out[:, 0] = model.reflected_inertia
    for j, dr in enumerate(model.friction_drives):
        if dr is not None:
            out[j, 1:] = dr.viscous, dr.coulomb, dr.friction_offset
    return out


def model_pi(model: Model, drive=None) -> np.ndarray:
    """The model's standard parameters (regressor order, payload merged), with
    `drive` ((n, 4) [I_a, F_v, F_c, F_o]) appended when given."""
    return pi_from_serial(serial_from_model(model), drive)
