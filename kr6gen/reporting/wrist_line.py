"""A straight Cartesian line at constant orientation through a wrist singularity,
followed point by point with a six-axis arm's closed-form pose IK (ik_pose).

The arm is one of the ortho-parallel family with a spherical wrist
(kr6gen.ik.opw): in its OPW angles theta_j = sigma_j q_j + o_j the wrist is
singular where theta5 = 0 (axes 4 and 6 aligned; theta5 = +-pi is the other
one).  The line is built from the arm's own geometry, so that every arm of the
family gets the same kind of line:

* the singular posture q*: theta* = (azimuth, THETA2, THETA3, 0, 0, 0), the
  upper arm leaning back by 10 deg and the forearm pointing forward and 35 deg
  down, the wrist straight (q4*, q5*, q6* are the q of theta4 = theta5 =
  theta6 = 0); R*, p* = FK(q*), the flange's orientation and position there;
* the line p(s) = p* + s u, s in [-L/2, L/2], at the constant orientation R*,
  its direction u = normalise(U_SIDE h + U_UP z_B + U_ALONG z*) (h horizontal
  and perpendicular to the flange axis z*, z_B joint 1's axis): the wrist
  centre moves sideways, up and along the tool, so that q1, q2 and q3 all
  turn and the forearm axis sweeps across the flange axis;
* the samples: s_i = (i - i_s) ds, ds = speed * period, so that the singular
  posture is the sample i_s exactly (the middle one).

Along such a line the forearm axis, seen from the flange, traces a curve on the
unit sphere through the flange axis (the pole).  Through the pole theta5
changes sign with theta4 and theta6 continuous: the solution of the other wrist
label continues the motion, and the nearest-solution rule (ik_pose: the
smallest max_j |q_j - q_prev_j| / vmax_j) picks it.  At the singular sample
itself only sigma4 q4 + sigma6 q6 (theta4 + theta6) is determined, and ik_pose
splits the change of that sum between q4 and q6 in the ratio of their speed
limits (templates/ik_opw.c.j2, the wrist-singular branch), nearest q_prev.

A line that misses the singularity by a distance d sends the forearm axis past
the pole at an angle of the order of d / (arm length): theta4 and theta6 must
turn by about 180 deg while the flange covers a few d, so their speed peaks
grow like 1 / d (`miss_sweep`: lines parallel to the first, offset by d along
n = u x z* normalised).

Every sample is solved by a kernel with `nearest(R, p, q_prev) -> (status,
q)` (kr6gen.ik.opw_check.Kernel: the generated kr6w_ik_pose through cffi), with
q_prev the previous sample's solution (q* for the first).  What the page states
about it is computed here with oracles independent of the closed form's
algebra: the flange pose from the chain's own factors (kr6gen.ik.opw.ChainFK),
|sin theta5| of each target as the sine of the angle between joint 4's axis
(placed by the returned q1..q3) and joint 6's axis (placed by the target's
orientation), both from the chain's own frames (`wrist_sine`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..ik import opw

THETA2_DEG = -10.0  # the singular posture's OPW theta2: the upper arm leaning back
THETA3_DEG = 125.0  # theta3: the forearm 35 deg below the horizontal
U_SIDE, U_UP, U_ALONG = 0.7, 0.5, 0.3  # the line's direction (module docstring)
LENGTH = 0.5  # m, the line's length (rounded to a whole number of steps)
# miss distances of the parallel lines [m]
MISS = (1e-10, 1e-6, 1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)
STATUS = opw.STATUS


@dataclass(frozen=True)
class WristLine:
    """The line: targets p[i] at the constant orientation R (flange in the base
    frame), sample i_s the singular posture q_star."""
    R: np.ndarray  # (3, 3)
    p_star: np.ndarray  # (3,)
    u: np.ndarray  # unit direction
    n: np.ndarray  # unit offset direction of the parallel lines, u x z* normalised
    q_star: np.ndarray  # (6,) rad
    speed: float  # m/s
    dt: float  # s
    ds: float  # m
    i_s: int
    s: np.ndarray  # (N,) signed arc length from p* [m]
    offset: float = 0.0  # m, distance from the singular line along n

    @property
    def p(self) -> np.ndarray:
        return self.p_star + self.offset * self.n + self.s[:, None] * self.u

    @property
    def t(self) -> np.ndarray:
        return (self.s - self.s[0]) / self.speed

    @property
    def n_points(self) -> int:
        return len(self.s)

    def shifted(self, d: float) -> "WristLine":
        return WristLine(self.R, self.p_star, self.u, self.n, self.q_star, self.speed,
                         self.dt, self.ds, self.i_s, self.s, d)

    def to_json(self) -> dict:
        return {"R": self.R.tolist(), "p_star": self.p_star.tolist(), "u": self.u.tolist(),
                "n": self.n.tolist(), "q_star_deg": np.degrees(self.q_star).tolist(),
                "speed_m_s": self.speed, "dt_s": self.dt, "ds_m": self.ds,
                "n_points": self.n_points, "i_singular": self.i_s,
                "length_m": float(self.s[-1] - self.s[0]), "offset_m": self.offset}


class LineError(ValueError):
    """The arm's limits or reach do not admit the designed line."""


def q_of_theta(params: opw.OPWParams, theta, lower, upper) -> np.ndarray:
    """q with sigma_j q_j + o_j = theta_j, each the 2 pi representative nearest
    the middle of its limits."""
    q = np.empty(6)
    for j in range(6):
        x = (theta[j] - params.offsets[j]) / params.signs[j]
        mid = 0.5 * (lower[j] + upper[j])
        q[j] = x + 2 * math.pi * round((mid - x) / (2 * math.pi))
    return q


def design(params: opw.OPWParams, fk: opw.ChainFK, lower, upper, speed: float, period: float,
           azimuth: float, length: float = LENGTH) -> WristLine:
    """The line through the singular posture of azimuth `azimuth` [rad]
    (module docstring); LineError where q* lies outside the joint limits."""
    theta = [azimuth, math.radians(THETA2_DEG), math.radians(THETA3_DEG), 0.0, 0.0, 0.0]
    q_star = q_of_theta(params, theta, lower, upper)
    lo, hi = np.asarray(lower), np.asarray(upper)
    out = [j + 1 for j in range(6) if not lo[j] <= q_star[j] <= hi[j]]
    if out:
        raise LineError(f"the wrist-singular posture theta = {np.degrees(theta).round(3).tolist()}"
                        f" deg puts joints {out} outside their limits")
    T = fk(q_star)
    R, p_star = T[:3, :3].copy(), T[:3, 3].copy()
    z_star = R[:, 2]
    zb = params.base[:3, 2]
    h = np.cross(zb, z_star)
    if np.linalg.norm(h) < 1e-6:  # the flange along joint 1's axis: any horizontal
        h = np.cross(zb, params.base[:3, 0])
    h /= np.linalg.norm(h)
    u = U_SIDE * h + U_UP * zb + U_ALONG * z_star
    u /= np.linalg.norm(u)
    n = np.cross(u, z_star)
    n /= np.linalg.norm(n)
    ds = speed * period
    half = int(round(0.5 * length / ds))
    s = np.arange(-half, half + 1) * ds
    return WristLine(R, p_star, u, n, q_star, speed, period, ds, half, s)


def _joint_frames(chain, Q):
    """(axes, T_end) at each row of Q (N, 6): every joint's unit axis (with its
    sign) in the base frame, (N, 3) each, and the end frame (N, 4, 4), from the
    chain's own factors (kr6gen.derive.serial.Serial: C_j, then the joint)."""
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    N = len(Q)
    T = np.broadcast_to(np.eye(4), (N, 4, 4)).copy()
    axes = []
    for j, J in enumerate(chain.joints):
        T = T @ np.array(J.C.evalf(), dtype=float)
        axes.append(J.sign * T[:, :3, J.axis])
        c, s = np.cos(Q[:, j]), J.sign * np.sin(Q[:, j])
        M = np.broadcast_to(np.eye(4), (N, 4, 4)).copy()
        i, k = [(1, 2), (2, 0), (0, 1)][J.axis]
        M[:, i, i], M[:, i, k], M[:, k, i], M[:, k, k] = c, -s, s, c
        T = T @ M
    return axes, T @ np.array(chain.end.evalf(), dtype=float)


def wrist_sine(chain, Q, R) -> np.ndarray:
    """|sin theta5| of the target orientation R (3x3, the end frame's) for the
    arm posture of each row of Q: the sine of the angle between joint 4's axis,
    which q1..q3 alone place, and joint 6's axis as R places it (its direction
    in the end frame is a constant of the chain).  Neither q4..q6 nor the
    closed form's parameters enter."""
    axes, _ = _joint_frames(chain, Q)
    a0, T0 = _joint_frames(chain, np.zeros((1, 6)))
    a6_end = T0[0, :3, :3].T @ a0[5][0]
    return np.linalg.norm(np.cross(axes[3], np.asarray(R) @ a6_end), axis=1)


def pose_errors(fk: opw.ChainFK, Q, p, R) -> tuple[np.ndarray, np.ndarray]:
    """(position [m], orientation [rad]) distance of FK(q_i) from (R, p_i)."""
    T = fk.batch(Q)
    dp = np.linalg.norm(T[:, :3, 3] - p, axis=1)
    M = np.einsum("ji,njk->nik", R, T[:, :3, :3])
    w = np.stack([M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]],
                 axis=1) / 2
    c = (np.trace(M, axis1=1, axis2=2) - 1) / 2
    return dp, np.arctan2(np.linalg.norm(w, axis=1), c)


@dataclass
class Run:
    """One variant's solutions along a line, and what the oracles say of them."""
    variant: str
    q: np.ndarray  # (N, 6) rad
    status: np.ndarray  # (N,) int
    qd: np.ndarray  # (N - 1, 6) rad/s, (q[i + 1] - q[i]) / dt: the speed over step i
    over: np.ndarray  # (N - 1, 6) bool: |q[i + 1] - q[i]| > vmax dt
    sin5: np.ndarray  # (N,) |sin theta5| of the target at the returned arm posture (wrist_sine)
    err_pos: np.ndarray  # (N,) m
    err_rot: np.ndarray  # (N,) rad
    bound_pos: np.ndarray  # (N,) m, kr6gen.ik.opw.fk_bound for the sample's status
    bound_rot: np.ndarray  # (N,) rad
    wrist_bit: np.ndarray  # (N,) the label's wrist bit (1: theta5 < 0)
    nan: int = 0
    extra: dict = field(default_factory=dict)


def follow(kernel, line: WristLine, chain, vmax, variant, tick=None) -> Run:
    """Solve every sample with kernel.nearest, q_prev the previous solution."""
    fk = opw.ChainFK(chain)
    params = kernel.params
    N = line.n_points
    P = line.p
    Q = np.empty((N, 6))
    S = np.empty(N, dtype=int)
    q = line.q_star.copy()
    for i in range(N):
        s, q = kernel.nearest(line.R, P[i], q)
        Q[i], S[i] = q, s
        if tick:
            tick(i, N)
    nan = int(np.count_nonzero(~np.isfinite(Q)))
    step = np.diff(Q, axis=0)
    vm = np.asarray(vmax, dtype=float)
    ep, er = pose_errors(fk, Q, P, line.R)
    res = opw.resolution(variant, params)
    bp, br = np.empty(N), np.empty(N)
    for st in np.unique(S):
        pos, rot = opw.fk_bound(params, variant, int(st), res) if st >= 0 else (np.nan, np.nan)
        bp[S == st], br[S == st] = pos, rot
    bits = np.array([opw.label(params, qi) >> 2 & 1 for qi in Q])
    return Run(variant.name, Q, S, step / line.dt, np.abs(step) > vm * line.dt,
               wrist_sine(chain, Q, line.R), ep, er, bp, br, bits, nan)


@dataclass(frozen=True)
class Miss:
    """A line parallel to the singular one, offset by d: its peak speeds."""
    offset: float  # m
    min_sin5: float  # the smallest |sin theta5| along it
    peak: np.ndarray  # (6,) rad/s, max |qd_j|
    i_peak: np.ndarray  # (6,) the step of each peak
    over_steps: np.ndarray  # (6,) how many steps exceed vmax_j dt
    over_ms: np.ndarray  # (6,) the time from the first to the last step above [s]
    flips: int  # changes of the wrist label along the line
    statuses: dict  # {status: count}


def miss_sweep(kernel, line: WristLine, chain, vmax, variant, offsets=MISS) -> list[Miss]:
    out = []
    for d in offsets:
        r = follow(kernel, line.shifted(d), chain, vmax, variant)
        peak = np.max(np.abs(r.qd), axis=0)
        ip = np.argmax(np.abs(r.qd), axis=0)
        span = np.zeros(6)
        for j in range(6):
            idx = np.flatnonzero(r.over[:, j])
            if len(idx):
                span[j] = (idx[-1] - idx[0] + 1) * line.dt
        u, c = np.unique(r.status, return_counts=True)
        out.append(Miss(d, float(np.min(r.sin5)), peak, ip, r.over.sum(axis=0), span,
                        int(np.count_nonzero(np.diff(r.wrist_bit))),
                        {int(a): int(b) for a, b in zip(u, c)}))
    return out


def limit_crossing(misses: list[Miss], vmax, j: int) -> float | None:
    """The miss distance [m] below which joint j's peak speed exceeds its limit:
    log-log interpolation between the swept offsets that bracket it; None where
    the sweep does not bracket it."""
    d = np.array([m.offset for m in misses])
    r = np.array([m.peak[j] / vmax[j] for m in misses])
    order = np.argsort(d)
    d, r = d[order], r[order]
    for k in range(len(d) - 1):
        if r[k] > 1.0 >= r[k + 1]:
            a = (math.log(r[k])) / (math.log(r[k]) - math.log(r[k + 1]))
            return float(math.exp(math.log(d[k]) + a * (math.log(d[k + 1]) - math.log(d[k]))))
    return None
