"""The declared input domain of the fixed-point kernels, from the model file.

    q      joint angles within the model's joint limits [rad]
    qd     |qd_i|  <= max_speed_i  [rad/s]
    qdd    |qdd_i| <= max_accel_i  [rad/s^2]
    tau    |tau_i| <= TAU_MAX_i [N m]: the interval-arithmetic bound of the inverse
           dynamics tau = D qdd + h + c over the (q, qd, qdd) domain (sound: every
           torque the arm can need inside the domain lies within it), derived by
           kr6gen.fixedpoint.solve.tau_domain
    v      joint_velocity's wrist velocities: the interval bound of J(q) qd over the
           (q, qd) domain (kr6gen.fixedpoint.solve.v_domain)
    p      IK targets within the workspace box: the interval bound of the forward
           kinematics over the joint limits, which encloses every reachable target

The user can narrow every interval (FixedDomain.narrow); widening beyond the
model's limits is refused.  Each kernel saturates inputs outside its domain to
the domain and returns the CLAMPED flag.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..model import Model


@dataclass(frozen=True)
class FixedDomain:
    q: tuple[tuple[float, float], ...]
    qd: tuple[float, ...]
    qdd: tuple[float, ...]
    source: str = "model file"

    @staticmethod
    def from_model(m: Model) -> "FixedDomain":
        return FixedDomain(q=tuple((j.lower, j.upper) for j in m.joints),
                           qd=tuple(j.max_speed for j in m.joints),
                           qdd=tuple(j.max_accel for j in m.joints))

    def narrow(self, q=None, qd=None, qdd=None) -> "FixedDomain":
        """A sub-domain; raises ValueError if any interval is not inside this one."""
        q = tuple(tuple(map(float, x)) for x in q) if q is not None else self.q
        qd = tuple(map(float, qd)) if qd is not None else self.qd
        qdd = tuple(map(float, qdd)) if qdd is not None else self.qdd
        for i, ((lo, hi), (l0, h0)) in enumerate(zip(q, self.q)):
            if not (l0 <= lo < hi <= h0):
                raise ValueError(f"q[{i}] in [{lo}, {hi}] is not inside the declared "
                                 f"[{l0}, {h0}] rad")
        for name, new, old in (("qd", qd, self.qd), ("qdd", qdd, self.qdd)):
            for i, (a, b) in enumerate(zip(new, old)):
                if not (0 < a <= b):
                    raise ValueError(f"|{name}[{i}]| <= {a} is not inside the declared "
                                     f"<= {b}")
        return replace(self, q=q, qd=qd, qdd=qdd, source="narrowed by the user")

    def intervals(self, arg: str) -> list[tuple[float, float]]:
        if arg == "q":
            return list(self.q)
        if arg == "qd":
            return [(-v, v) for v in self.qd]
        if arg == "qdd":
            return [(-v, v) for v in self.qdd]
        raise KeyError(arg)
