"""Fixed-seed inputs across the model's declared domain, plus the singular
configurations every check must cover."""

from __future__ import annotations

import numpy as np

from ..model import Model
from ..symbolic.ik import IKGeometry


def joint_samples(model: Model, n: int, seed: int = 20080630) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(model.lower, model.upper, size=(n, model.n))


def singular_configs(model: Model, geo: IKGeometry | None) -> np.ndarray:
    """Stretched arm, folded arm, wrist centre on the base axis (eq. 2 angles)."""
    if geo is None:
        return np.zeros((0, model.n))
    out = []
    for q1 in (0.0, 1.0, -2.5):
        for t1 in (0.0, 0.7, 1.4):
            out.append([q1, t1 - geo.alpha, 0.0 - geo.beta])  # stretched: t2 = 0
            out.append([q1, t1 - geo.alpha, np.pi - geo.beta])  # folded: t2 = pi
        # wrist centre on the base axis: r = L2 + L3 cos t1 + L4 cos(t1 + t2) = 0
        for t1 in (1.2, 1.6, 2.0):
            c = -(geo.L2 + geo.L3 * np.cos(t1)) / geo.L4
            if abs(c) <= 1:
                out.append([q1, t1 - geo.alpha, np.arccos(c) - t1 - geo.beta])
    return np.array(out)


def velocity_samples(model: Model, n: int, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    vmax = np.array([j.max_speed for j in model.joints])
    amax = np.array([j.max_accel for j in model.joints])
    return (rng.uniform(-vmax, vmax, size=(n, model.n)),
            rng.uniform(-amax, amax, size=(n, model.n)))
