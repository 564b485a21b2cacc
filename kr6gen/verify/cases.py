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


# --------------------------------------------------------------------------
# Any chain: the range ends and the configurations nearest a singularity


def range_ends(model: Model) -> np.ndarray:
    """Every joint at its lower limit, every joint at its upper limit, and the two
    alternations (lower, upper, lower, ...) and (upper, lower, ...): the corners
    of the joint box where the model's data meets its limits (one row for a
    single joint's two ends, each once)."""
    lo, hi = model.lower, model.upper
    alt = np.array([lo[i] if i % 2 == 0 else hi[i] for i in range(model.n)])
    tla = np.array([hi[i] if i % 2 == 0 else lo[i] for i in range(model.n)])
    rows = [lo, hi] + ([alt, tla] if model.n > 1 else [])
    return np.array(rows)


def _at(model: Model, x) -> list[float]:
    """Joint positions at fractions x of each joint's range (doubles)."""
    lo, hi = model.lower, model.upper
    return [float(lo[i] + x[i] * (hi[i] - lo[i])) for i in range(model.n)]


def near_singular(model: Model, measure, count: int = 3, starts: int = 3,
                  samples: int = 40, levels: int = 10, budget: int = 160,
                  seed: int = 31) -> list[tuple[np.ndarray, object]]:
    """Configurations where `measure` (a lower bound on the position Jacobian's
    smallest singular value, or any function of q to minimise) is smallest over
    the joint ranges: a deterministic pattern search.

    Candidates: `samples` fixed-seed joint samples, the range ends and the middle
    of the ranges, in that order; the `starts` best (ties: the earlier) are each
    refined by a coordinate pattern search in the fractions x_j of each joint's
    range (q_j = lo_j + x_j (hi_j - lo_j)): steps of 1/8 of every range, halved
    `levels` times; a step along +-e_j (clamped into [0, 1]) is taken when it
    lowers the measure, at most `budget` evaluations per start.  Every step is a
    dyadic fraction and every comparison one of measure's values, so the result
    is the same on every machine when measure is (mpmath: it is).

    Returns up to `count` distinct (q, measure(q)), smallest first."""
    n = model.n
    rng = np.random.default_rng(seed)
    xs = [list(map(float, r)) for r in rng.uniform(0.0, 1.0, size=(samples, n))]
    xs += [[0.0] * n, [1.0] * n, [float(i % 2) for i in range(n)],
           [float((i + 1) % 2) for i in range(n)], [0.5] * n]
    cache: dict = {}

    def f(x):
        key = tuple(x)
        if key not in cache:
            cache[key] = measure(_at(model, x))
        return cache[key]

    scored = sorted(((f(x), i) for i, x in enumerate(xs)), key=lambda t: (t[0], t[1]))
    found = []
    for _, i in scored[:starts]:
        x, best = list(xs[i]), f(xs[i])
        h, evals = 0.125, 0
        for _ in range(levels):
            improved = True
            while improved and evals < budget:
                improved = False
                for j in range(n):
                    for sgn in (1.0, -1.0):
                        y = list(x)
                        y[j] = min(1.0, max(0.0, x[j] + sgn * h))
                        if y[j] == x[j]:
                            continue
                        evals += (tuple(y) not in cache)
                        v = f(y)
                        if v < best:
                            x, best, improved = y, v, True
                            break
                    if evals >= budget:
                        break
            h *= 0.5
        if all(x != y for y, _ in found):
            found.append((x, best))
    found.sort(key=lambda t: t[1])
    return [(np.array(_at(model, x)), v) for x, v in found[:count]]


def _rotate(axis: int, k: int, v: list) -> list:
    """v turned by k quarter turns about a frame axis (exact for integer vectors)."""
    v = list(v)
    a, b = (axis + 1) % 3, (axis + 2) % 3
    for _ in range(k % 4):
        v[a], v[b] = -v[b], v[a]
    return v


def prismatic_directions(model: Model) -> list[list[int]] | None:
    """Each prismatic joint's axis in the base frame, where it is the same for every
    configuration: walking from the joint back to the base, every constant rotation
    a quarter turn (exact), every revolute joint before it turning about that
    axis itself.  None when some prismatic axis turns with the joints (or with a
    constant rotation that is not a quarter turn: no exact claim)."""
    out = []
    chain = list(model.chain)
    for i, f in enumerate(chain):
        if f.joint is None or f.kind[0] != "T":
            continue
        v = [0, 0, 0]
        v["xyz".index(f.kind[1])] = 1
        for g in reversed(chain[:i]):
            axis = "xyz".index(g.kind[1])
            if g.kind[0] == "T":
                continue
            if g.joint is not None:
                if any(v[a] != 0 for a in range(3) if a != axis):
                    return None  # the joint turns this axis
                continue
            k = g.value / (math.pi / 2)
            if abs(k - round(k)) >= 1e-12:
                return None
            v = _rotate(axis, int(round(k)), v)
        out.append(v)
    return out


def far_targets(model: Model) -> list[tuple[np.ndarray, float]]:
    """Targets no configuration reaches, even with the joints outside their limits
    (Newton's iteration is unconstrained), with a lower bound on their distance
    from every reachable position: (target, distance).

    Every reachable p is the sum of the chain's constant translations, turned
    (|d| each, P = their sum), and of the prismatic joints' motions along their
    axes.  Where those axes are fixed directions u_k in the base frame
    (prismatic_directions), p's component orthogonal to all of them has length at
    most P: a target t = 1.5 P d with d a unit vector orthogonal to every u_k is at
    least 0.5 P from each p.  Two such targets (directions spread apart), or none
    where the prismatic axes turn with the joints or span every direction, or
    P = 0."""
    P = sum(abs(f.value) for f in model.chain if f.joint is None and f.kind[0] == "T")
    dirs = prismatic_directions(model)
    if dirs is None or P <= 0:
        return []
    U = np.array(dirs, dtype=float).reshape(-1, 3)
    rank = int(np.linalg.matrix_rank(U)) if len(U) else 0
    if rank == 0:
        cands = [np.array([0.6, 0.0, 0.8]), np.array([-0.48, 0.6, -0.64])]
    elif rank == 1:
        u = U[0] / math.sqrt(float(U[0] @ U[0]))
        e = np.eye(3)[int(np.argmin(np.abs(u)))]
        d1 = np.cross(u, e)
        d1 /= math.sqrt(float(d1 @ d1))
        d2 = np.cross(u, d1)
        cands = [0.6 * d1 + 0.8 * d2, -0.8 * d1 + 0.6 * d2]
    elif rank == 2:
        i = next(k for k in range(1, len(U)) if np.linalg.matrix_rank(U[[0, k]]) == 2)
        d = np.cross(U[0], U[i])
        d /= math.sqrt(float(d @ d))
        cands = [d, -d]
    else:
        return []
    return [(1.5 * P * d, 0.5 * P) for d in cands]
