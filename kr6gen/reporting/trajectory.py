"""The validation trajectory and what the generated kernels make of it.

The paper validates its models on "oblique trajectories passing through two
singularities of the robot" at constant speed with a 16 kg load (its Figs.
12-16), but gives neither the line nor the speed.  Ours is derived from the
model's geometry, so that any 3R arm of the closed-form shape gets the same
kind of line:

* A line through the base axis (x = y = 0) lies in a vertical plane through
  that axis, so the arm can follow it with q1 constant: the wrist centre
  moves in the arm plane from behind the base axis (r < 0, the
  over-the-shoulder family) to in front of it (r > 0).  There det J =
  -L3 L4 r sin t2 vanishes (r = 0): singularity 1, crossed at C.
* In that plane the reachable set is the disc of radius R = L3 + L4 about the
  A2 axis, which is convex: a straight line can only meet its rim (the
  stretched arm, sin t2 = 0) at an end.  The line ends there, at B:
  singularity 2.

Numbers (R = L3 + L4, the arm plane at azimuth `azimuth`):

    C = (0, 0, L1 + CROSS_HEIGHT R)                 on the base axis
    B = A2 axis point + R (cos e, 0, sin e) in the arm plane, e = END_ELEVATION
    A = C - BEHIND R u,  u = (B - C) / |B - C|       the start, behind the base axis

For the KR 6 these give a 1.84 m line descending at 27 deg, at least 23 deg
from every joint limit, whose joint speeds at 0.5 m/s stay within the model's
limits except on the last ~3 cm before B (no constant-speed line can avoid
that: the elbow rate grows like 1/sqrt(distance to the rim)).  The start A is
kept close to the base axis because behind it the elbow-up arm needs a large
t1 (the A2 limit) and the line climbs back towards the rim.

The wrist centre moves from A to B at constant speed v; samples are spaced
so that C and B are samples exactly (the time step is the requested period,
rounded so that |CB| is a whole number of steps).

Following the line: joint positions from the closed-form IK (kr6_ik) with
q_prev = the previous solution; the branch keeps the elbow up and sets the
over-the-shoulder bit when the target lies behind the base axis as seen in
the current arm plane (x cos q1_prev + y sin q1_prev < 0): so q1 stays
constant through the base axis instead of turning by 180 degrees.  Joint
velocities from kr6_joint_velocity (J^-1 v, damped near singular J),
accelerations by numerical differentiation of those velocities (second-order
central differences, second-order one-sided at the ends: numpy.gradient with
edge_order=2), torques from kr6_inverse_dynamics with the model's payload.
Newton's method (kr6_ik_newton, the paper's DSP algorithm) runs along the
same line warm-started from its previous solution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kernels import STATUS
from ..model import Model
from ..symbolic.ik import IKGeometry, fk_eq10
from ..verify import damping
from .cvariant import CVariant, resolution

CROSS_HEIGHT = 0.86  # C: height above A2 on the base axis, in units of R
END_ELEVATION_DEG = 15.0  # B: direction of the stretched arm above the horizontal
BEHIND = 0.06  # A: distance behind the base axis along the line, in units of R
ELBOW_UP = 0  # branch bit 0 clear: t2 < 0, KUKA's working posture

# status codes: the header's (CVariant.statuses); these are kr6gen.kernels.STATUS's
DEFAULT_STATUS = {v: n for n, v, _ in STATUS}
BOUNDARY, BASE_AXIS, DAMPED = 1, 2, 8


def status_text(st: int, names: dict[int, str] | None = None) -> str:
    """"OK", an error's name, or the flags of a positive status joined by '|'."""
    names = names or DEFAULT_STATUS
    if st <= 0:
        return names.get(st, str(st))
    flags = [names.get(b, str(b)) for b in sorted(names) if b > 0 and st & b]
    rest = st & ~sum(b for b in names if b > 0)
    return "|".join(flags + ([str(rest)] if rest else [])) or str(st)


@dataclass(frozen=True)
class Line:
    A: np.ndarray
    C: np.ndarray
    B: np.ndarray
    u: np.ndarray  # unit direction A -> B
    speed: float  # m/s
    dt: float  # s, time step
    period: float  # s, the requested period (dt is rounded from it)
    azimuth: float  # rad, the arm plane
    ds: float  # m, sample spacing: p[i] = C + ((i - i_axis) ds) u, p[-1] = B
    p: np.ndarray  # (N, 3) targets
    s: np.ndarray  # (N,) arc length from A [m]
    i_axis: int  # index of C
    i_end: int  # index of B (the last sample)

    @property
    def t(self) -> np.ndarray:
        return self.s / self.speed

    @property
    def v(self) -> np.ndarray:
        return self.speed * self.u

    @property
    def n(self) -> int:
        return len(self.s)

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def to_json(self) -> dict:
        return {"A": self.A.tolist(), "C": self.C.tolist(), "B": self.B.tolist(),
                "u": self.u.tolist(), "speed_m_s": self.speed, "dt_s": self.dt,
                "period_s": self.period, "azimuth_deg": math.degrees(self.azimuth),
                "n": self.n, "i_axis": self.i_axis, "i_end": self.i_end,
                "length_m": self.length, "ds_m": self.ds}


def design_line(geo: IKGeometry, speed: float, period: float, azimuth: float) -> Line:
    R = geo.reach
    e = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
    z = np.array([0.0, 0.0, 1.0])
    el = math.radians(END_ELEVATION_DEG)
    C = np.array([0.0, 0.0, geo.L1 + CROSS_HEIGHT * R])
    B = geo.L2 * e + geo.L1 * z + R * (math.cos(el) * e + math.sin(el) * z)
    L_CB = float(np.linalg.norm(B - C))
    u = (B - C) / L_CB
    n_cb = max(2, round(L_CB / (speed * period)))
    ds = L_CB / n_cb
    n_ac = max(1, round(BEHIND * R / ds))
    k = np.arange(-n_ac, n_cb + 1)
    p = C + (k * ds)[:, None] * u  # k = 0 gives C exactly: x = y = 0
    p[-1] = B  # the rim, computed directly
    s = (k + n_ac) * ds
    return Line(A=p[0].copy(), C=C, B=B, u=u, speed=speed, dt=ds / speed, period=period,
                azimuth=azimuth, ds=ds, p=p, s=s, i_axis=n_ac, i_end=len(k) - 1)


def damping_test(cv: CVariant) -> str:
    """The variant whose DAMPED test (kr6gen.verify.damping.TEXT) cv's kernels use: the
    fixed-point one for a fixed-point build (real arguments in Q formats), else the
    float variants'."""
    a = cv.param("joint_velocity", "q")
    return "f64" if a.ctype in ("double", "float") else "fixed"


def damping_text(cv: CVariant) -> str:
    """The DAMPED test cv's kernels use, as the report states it."""
    return damping.TEXT[damping_test(cv)]


def branch_for(p, q_prev) -> int:
    """Elbow up; over the shoulder when p lies behind the base axis in the current arm plane."""
    back = p[0] * math.cos(q_prev[0]) + p[1] * math.sin(q_prev[0]) < 0.0
    return ELBOW_UP | (2 if back else 0)


def start_guess(model: Model, line: Line) -> np.ndarray:
    """q_prev of the first sample: q1 in the arm plane, q2, q3 mid-range (the IK ignores them)."""
    mid = 0.5 * (model.lower + model.upper)
    return np.array([line.azimuth, mid[1], mid[2]])


def newton_tolerance(model: Model, cv: CVariant, geo: IKGeometry) -> float:
    """The tol the header recommends (<PREFIX>_IK_NEWTON_TOL, kr6gen.kernels.newton_tol:
    the model's, at least the variant's position resolution and its residual's rounding
    floor; 1 um in float32 for the KR 6). The fixed-point header recommends none (it says
    tol below ~1e-8 m may not be reachable): the model's, at least 16 units of the
    target's resolution."""
    from ..codegen.variants import VARIANTS
    from ..kernels import newton_tol

    if cv.name in VARIANTS:
        return newton_tol(model, VARIANTS[cv.name])
    a = cv.param("ik_newton", "target")
    res = resolution(a) * (geo.reach if a.ctype in ("double", "float") else 1.0)
    return max(model.newton.tolerance, 16.0 * res)


@dataclass
class Run:
    """One variant along the line; arrays have one row per sample."""
    variant: str
    title: str
    q: np.ndarray  # closed-form IK
    q_prev: np.ndarray  # its q_prev input
    branch: np.ndarray
    st_ik: np.ndarray
    err_ik: np.ndarray  # |FK(q) - target| [m], FK in double (eq. 10)
    q_nt: np.ndarray | None  # Newton
    q_init: np.ndarray | None
    st_nt: np.ndarray | None
    it_nt: np.ndarray | None
    err_nt: np.ndarray | None
    tol_nt: float | None
    qd: np.ndarray
    st_jv: np.ndarray
    jv_res: np.ndarray  # |J qd - v| / |v| with the variant's own J
    qd_exact: np.ndarray  # pinv(J) v in double with that J: the exact (minimum-norm) rates
    sv: np.ndarray  # (N, 3) singular values of that J [m/rad], descending
    sv_bound: np.ndarray  # the kernel's lower bound on sigma_min (kr6gen.verify.damping), whose
    # falling below sigma_d makes it return DAMPED: |det J| / |adj J|_F (f64, f32)
    qdd: np.ndarray
    tau: np.ndarray
    st_id: np.ndarray | None  # inverse dynamics' statuses (fixed point: CLAMPED), or None
    err_fk: np.ndarray | None  # |kr6_fk_position(q) - target| in the variant [m], q as above
    own: dict  # stage -> True if this variant computed it, False if it took f64's inputs
    status_names: dict

    def to_arrays(self) -> dict:
        return {k: v for k, v in vars(self).items() if isinstance(v, np.ndarray)}


def follow(cv: CVariant, line: Line, model: Model, geo: IKGeometry, ref: Run | None = None,
           tick=None) -> Run:
    """Run the variant's kernels along the line (see the module doc).

    A stage whose kernel the variant lacks takes its inputs from `ref` (the f64 run)."""
    N, v = line.n, line.v
    tick = tick or (lambda stage, i, n: None)
    own = {}
    if cv.has("ik"):
        q, q_prev_log = np.zeros((N, 3)), np.zeros((N, 3))
        br, st_ik = np.zeros(N, int), np.zeros(N, int)
        q_prev = start_guess(model, line)
        for i, p in enumerate(line.p):
            b = branch_for(p, q_prev)
            st, (qi,) = cv.call("ik", p, q_prev, b)
            q[i], q_prev_log[i], br[i], st_ik[i] = qi, q_prev, b, st
            if st >= 0:
                q_prev = qi
            tick("closed-form IK", i, N)
        own["ik"] = True
    else:
        q, q_prev_log, br, st_ik = ref.q, ref.q_prev, ref.branch, ref.st_ik
        own["ik"] = False
    err_ik = np.linalg.norm(fk_eq10(geo, geo.q_to_t(q)) - line.p, axis=1)

    q_nt = q_init_log = st_nt = it_nt = err_nt = tol = None
    if cv.has("ik_newton"):
        tol = newton_tolerance(model, cv, geo)
        q_nt, q_init_log = np.zeros((N, 3)), np.zeros((N, 3))
        st_nt, it_nt = np.zeros(N, int), np.zeros(N, int)
        q_init = q[0]
        for i, p in enumerate(line.p):
            st, (qn, it) = cv.call("ik_newton", p, q_init, tol, model.newton.max_iterations)
            q_nt[i], q_init_log[i], st_nt[i], it_nt[i] = qn, q_init, st, it
            q_init = qn
            tick("Newton IK", i, N)
        err_nt = np.linalg.norm(fk_eq10(geo, geo.q_to_t(q_nt)) - line.p, axis=1)
        own["ik_newton"] = True

    if cv.has("joint_velocity"):
        qd, st_jv, jv_res = np.zeros((N, 3)), np.zeros(N, int), np.zeros(N)
        qd_exact = np.full((N, 3), np.nan)
        sv, sv_bound = np.full((N, 3), np.nan), np.full(N, np.nan)
        for i in range(N):
            st, (qdi,) = cv.call("joint_velocity", q[i], v)
            qd[i], st_jv[i] = qdi, st
            if cv.has("jacobian"):
                _, (J,) = cv.call("jacobian", q[i])
                J = J.reshape(3, 3)
                jv_res[i] = np.linalg.norm(J @ qdi - v) / line.speed
                qd_exact[i] = np.linalg.pinv(J) @ v
                sv[i] = np.linalg.svd(J, compute_uv=False)
                sv_bound[i] = damping.bound_from_singular_values(sv[i], damping_test(cv))
            tick("joint velocities", i, N)
        own["joint_velocity"] = True
    else:
        qd, st_jv, jv_res, qd_exact = ref.qd, ref.st_jv, ref.jv_res, ref.qd_exact
        sv, sv_bound = ref.sv, ref.sv_bound
        own["joint_velocity"] = False
    qdd = np.gradient(qd, line.dt, axis=0, edge_order=2)

    st_id = None
    if cv.has("inverse_dynamics"):
        tau, st_id = np.zeros((N, 3)), np.zeros(N, int)
        for i in range(N):
            st, (tau[i],) = cv.call("inverse_dynamics", q[i], qd[i], qdd[i])
            st_id[i] = 0 if st is None else st
            tick("inverse dynamics", i, N)
        own["inverse_dynamics"] = True
    else:
        tau = ref.tau
        own["inverse_dynamics"] = False
    err_fk = None
    if cv.has("fk_position"):
        err_fk = np.array([np.linalg.norm(cv.call("fk_position", qi)[1][0] - p)
                           for qi, p in zip(q, line.p)])
    return Run(cv.name, cv.title, q, q_prev_log, br, st_ik, err_ik, q_nt, q_init_log, st_nt,
               it_nt, err_nt, tol, qd, st_jv, jv_res, qd_exact, sv, sv_bound, qdd, tau, st_id,
               err_fk, own,
               cv.statuses or DEFAULT_STATUS)


def fk_sweep(model: Model, n: int = 361) -> np.ndarray:
    """The joint-space input of Fig. 11: every joint ramps from its lower to its upper limit."""
    tau = np.linspace(0.0, 1.0, n)[:, None]
    return model.lower + (model.upper - model.lower) * tau


def fk_errors(cv: CVariant, geo: IKGeometry, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """kr6_fk_position along the sweep, and its distance from eq. (10) in double [m]."""
    p = np.array([cv.call("fk_position", q)[1][0] for q in qs])
    return p, np.linalg.norm(p - fk_eq10(geo, geo.q_to_t(qs)), axis=1)


def followable(run: Run, model: Model) -> tuple[np.ndarray, np.ndarray]:
    """(over, mask): samples with a joint speed over the model's limit, and the longest
    contiguous run of samples the arm can follow (speeds within limits, IK without error)."""
    vmax = np.array([j.max_speed for j in model.joints])
    over = (np.abs(run.qd) > vmax).any(axis=1)
    good = ~over & (run.st_ik >= 0)
    idx = np.flatnonzero(np.diff(np.r_[0, good.astype(int), 0]))
    mask = np.zeros_like(good)
    if len(idx):
        a, b = max(zip(idx[::2], idx[1::2]), key=lambda ab: ab[1] - ab[0])
        mask[a:b] = True
    return over, mask


def arm_points(geo: IKGeometry, q) -> np.ndarray:
    """Base, A2 axis point, elbow, wrist centre (eq. 10), for drawing the arm."""
    t0, t1, t2 = geo.q_to_t(q)
    e = np.array([math.cos(t0), math.sin(t0), 0.0])
    z = np.array([0.0, 0.0, 1.0])
    shoulder = geo.L2 * e + geo.L1 * z
    elbow = shoulder + geo.L3 * (math.cos(t1) * e + math.sin(t1) * z)
    wrist = elbow + geo.L4 * (math.cos(t1 + t2) * e + math.sin(t1 + t2) * z)
    return np.array([[0.0, 0.0, 0.0], [0.0, 0.0, geo.L1], shoulder, elbow, wrist])
