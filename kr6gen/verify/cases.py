"""Fixed-seed inputs across the model's declared domain, plus the singular
configurations every check must cover."""

from __future__ import annotations

import math

import numpy as np

from ..model import Model
from ..symbolic.ik import IKGeometry


def joint_samples(model: Model, n: int, seed: int = 20080630) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(model.lower, model.upper, size=(n, model.n))


TWO_PI = 2.0 * math.pi


def representative(a: float, lo: float, hi: float) -> float:
    """The angle a + 2 pi k inside [lo, hi] nearest its middle, where one lies there;
    else the one nearest the range."""
    mid = 0.5 * (lo + hi)
    c = a + TWO_PI * round((mid - a) / TWO_PI)
    cands = [c - TWO_PI, c, c + TWO_PI]
    inside = [x for x in cands if lo <= x <= hi]
    if inside:
        return min(inside, key=lambda x: abs(x - mid))
    return min(cands, key=lambda x: max(lo - x, x - hi))


# where in each joint's range the singular postures are placed (fractions of it)
Q1_AT = (0.5, 0.8, 0.15)
Q2_AT = (0.5, 0.75, 0.25)


def singular_postures(model: Model, geo: IKGeometry | None) -> dict[str, np.ndarray]:
    """The singular postures of the arm, in eq. (2) angles, from the model's own
    geometry and limits: q1 and q2 at fixed fractions of their ranges (Q1_AT,
    Q2_AT), q3 the posture's representative inside q3's range where one lies
    there (else the one nearest it: the singularity is the same, the expression
    kernels and the damped solve are checked there anyway).

        stretched  t2 = 0:  q3 = -beta
        folded     t2 = pi: q3 = pi - beta
        base_axis  the wrist centre on the base axis, r = L2 + L3 cos t1 +
                   L4 cos(t1 + t2) = 0: for each q1, three q2 of a grid over
                   q2's range where a solution exists (q3 within its limits
                   preferred), spread over the grid

    9 of each (3 for the base axis when fewer exist, none when the arm cannot
    reach its base axis)."""
    if geo is None:
        return {}
    lo, hi = model.lower, model.upper
    q1s = [lo[0] + f * (hi[0] - lo[0]) for f in Q1_AT]
    q2s = [lo[1] + f * (hi[1] - lo[1]) for f in Q2_AT]
    q3 = {name: representative(t2 - geo.beta, lo[2], hi[2])
          for name, t2 in (("stretched", 0.0), ("folded", math.pi))}
    out = {name: np.array([[q1, q2, q3[name]] for q1 in q1s for q2 in q2s])
           for name in ("stretched", "folded")}
    base = []
    grid = [lo[1] + f * (hi[1] - lo[1]) for f in np.linspace(0.02, 0.98, 49)]
    cands = []
    for q2 in grid:
        t1 = q2 + geo.alpha
        c = -(geo.L2 + geo.L3 * math.cos(t1)) / geo.L4
        if abs(c) > 1:
            continue
        for t12 in (math.acos(c), -math.acos(c)):
            q3b = representative(t12 - t1 - geo.beta, lo[2], hi[2])
            cands.append((not (lo[2] <= q3b <= hi[2]), len(cands), q2, q3b))
    if cands:
        # those with q3 inside its limits first, then in grid order; three spread out
        cands.sort()
        inside = [c for c in cands if not c[0]]
        pool = inside if len(inside) >= 3 else cands
        picks = sorted({round(f * (len(pool) - 1)) for f in (0.2, 0.5, 0.8)})
        for q1 in q1s:
            base += [[q1, pool[k][2], pool[k][3]] for k in picks]
    out["base_axis"] = np.array(base).reshape(-1, 3)
    return out


def singular_configs(model: Model, geo: IKGeometry | None) -> np.ndarray:
    """Stretched arm, folded arm, wrist centre on the base axis (eq. 2 angles):
    singular_postures in that order."""
    if geo is None:
        return np.zeros((0, model.n))
    sp = singular_postures(model, geo)
    return np.vstack([sp["stretched"], sp["folded"], sp["base_axis"]])


def velocity_samples(model: Model, n: int, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    vmax = np.array([j.max_speed for j in model.joints])
    amax = np.array([j.max_accel for j in model.joints])
    return (rng.uniform(-vmax, vmax, size=(n, model.n)),
            rng.uniform(-amax, amax, size=(n, model.n)))
