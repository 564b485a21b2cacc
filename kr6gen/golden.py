"""Golden test vectors for the pure-C tests of c_tests/ (no Python needed there).

golden_files(ks) returns {"golden/<prefix>_golden.h": text}: one C89 header of
fixed-seed inputs, expected outputs from a high-precision reference, expected
statuses, and a sound tolerance per output and per variant (f64, f32).

Inputs.  Every input is a float32 number stored as a double, so the f64 and
the f32 kernels see exactly the same values (the C cast is exact) and one
reference serves both.  The exceptions are the IK edge cases whose geometry
must hold exactly in each variant's own arithmetic (the shoulder axis and the
stretched arm at full reach): those carry one input per variant.

Reference.  mpmath at DPS = 50 significant digits evaluates the SymPy
expressions of k.spec = (outputs, names, prologue) directly (not the IR, the
CSE or the printer), with their exact rational coefficients: the model's own
function, which the running error bounds of kr6gen.verify.bounds refer to
(they charge each printed coefficient its rounding from the exact rational of
the form the kernel computes, which need not be the spec's form; a reference
with the spec's coefficients rounded would differ from the exact function by
their roundings, which nothing charges: visible where large coefficients
cancel, a centre of mass 45 m out).  Every reference value is evaluated again at GUARD_DPS = 60 digits; the
two must agree to 1e-6 of the smallest tolerance they are used with (checked
here; measured: at most 4e-36 of it), so the reference's own error is
negligible and is not added.  The procedural kernels' references are exact
solves of the same expressions (mpmath lu_solve) or the closed-form IK in
mpmath.

Tolerances (expression kernels, forward dynamics, joint velocity regular):

    tol = 1.01 (B_v + 2^-53 |expected|)

B_v is the running error bound of the variant's arithmetic (evaluate_block of
the kernel's CSE'd block; for the two solves, the bound carried on through an
IR mirror of templates/helpers.c.j2's kr6_ldl3_ and kr6_dls_, see below);
2^-53 |expected| covers the rounding of the printed reference to a double
(2^-1074 more where that double is subnormal: printed_rounding);
1.01 covers the bound's own rounding (relative 1e-16) and the comparison in
the C runner.  IK and Newton are held to FK residuals (1e-9 m f64, 1e-6 m
f32, see the cases) and angles within 2 r_tol / sigma_min(J).

Byte-for-byte reproducible: fixed seeds, deterministic order, doubles printed
with 17 significant digits, no timestamps.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import mpmath
import numpy as np
import sympy as sp

from .codegen.variants import VARIANTS, position_resolution
from .kernels import STATUS, KernelSet, newton_tol
from .symbolic.ik import branch_of
from .verify import cases, damping
from .verify.bounds import Evaluator
from .kernels import dls_regular_block

VARIANT_ORDER = ("f64", "f32")  # index 0, 1 of every per-variant golden array
from .verify.ik_error import ik_error, residual_tolerance

DPS = 50
GUARD_DPS = 60
N_RANDOM = 20  # random joint samples per expression kernel (+ the singular configurations)
STATUS_VALUE = {name: value for name, value, _ in STATUS}
U53 = 2.0 ** -53
TINY = 2.0 ** -1074  # the smallest subnormal double


def printed_rounding(exp, exact) -> np.ndarray:
    """A bound on |exp - exact|, exp the double nearest the reference `exact`
    (mpf values): U53 |exp|, and where exp is below the smallest normal the
    rounding is absolute, half of TINY (a gravity of 5e-324 m/s^2 gives such
    torques); 0 where the reference is exactly 0."""
    exp = np.abs(np.asarray(exp, dtype=float))
    nonzero = np.array([x != 0 for x in np.ravel(exact)], dtype=bool).reshape(exp.shape)
    return U53 * exp + np.where(nonzero & (exp < 2.0 ** -1022), TINY, 0.0)

# poison kinds: replace one input scalar by a non-finite value in the C runner
NAN, PINF, MINF = 1, 2, 3


def sigma_min(J) -> float:
    """The smallest singular value of a small double matrix, from mpmath at 30
    digits: the same bits on every machine (LAPACK's last bits vary between
    numpy builds, and golden values are printed to 17 digits)."""
    J = np.asarray(J, dtype=float)
    with mpmath.workdps(30):
        sv = mpmath.svd_r(mpmath.matrix(J.tolist()), compute_uv=False)
        return float(min(sv))


def norm(x) -> float:
    """Euclidean norm, correctly summed (no BLAS: the same bits everywhere)."""
    return math.sqrt(math.fsum(float(a) * float(a) for a in np.ravel(x)))


def f32(x):
    """float32 rounding, returned as float64 (exactly representable in both)."""
    return np.asarray(x, dtype=np.float32).astype(np.float64)


# --------------------------------------------------------------------------
# mpmath evaluation of SymPy expressions


def _mp_eval(e: sp.Expr, env: dict, cache: dict):
    """Evaluate e at the current mpmath precision; env maps symbols to mpf."""
    try:
        return cache[e]
    except KeyError:
        pass
    if e.is_Symbol:
        v = env[e]
    elif e.is_Float:
        v = mpmath.mpf(e._mpf_)  # the exact binary value
    elif e.is_Rational:
        v = mpmath.mpf(e.p) / e.q
    elif e.is_Add:
        v = mpmath.fsum([_mp_eval(a, env, cache) for a in e.args])
    elif e.is_Mul:
        v = mpmath.fprod([_mp_eval(a, env, cache) for a in e.args])
    elif e.is_Pow:
        b, x = e.args
        bv = _mp_eval(b, env, cache)
        if x.is_Integer:
            v = bv ** int(x)
        elif x == sp.Rational(1, 2):
            v = mpmath.sqrt(bv)
        elif x == -sp.Rational(1, 2):
            v = 1 / mpmath.sqrt(bv)
        else:
            raise ValueError(f"golden: unsupported power {e}")
    elif e.func == sp.sin:
        v = mpmath.sin(_mp_eval(e.args[0], env, cache))
    elif e.func == sp.cos:
        v = mpmath.cos(_mp_eval(e.args[0], env, cache))
    elif e.func == sp.atan2:
        v = mpmath.atan2(_mp_eval(e.args[0], env, cache), _mp_eval(e.args[1], env, cache))
    else:
        raise ValueError(f"golden: no mpmath evaluation for {e.func}")
    cache[e] = v
    return v


_ARRAY_NAME = re.compile(r"(\w+)\[(\d+)\]")


class SpecRef:
    """High-precision reference of one expression spec (outputs, names, prologue)."""

    def __init__(self, spec):
        outs, names, pro = spec
        self.defs = [(sym, sp.sympify(e)) for sym, e in getattr(spec, "defs", ())]
        self.targets = [t for t, _ in outs]
        self.exprs = [sp.sympify(e) for _, e in outs]  # exact rational coefficients
        self.inputs = {}  # symbol -> (array name, index)
        self.by_name = {}
        for sym, cname in names.items():
            m = _ARRAY_NAME.fullmatch(cname)
            if m:
                self.inputs[sym] = (m[1], int(m[2]))
            self.by_name[cname] = sym
        self.prologue = [(self.by_name[n], e) for n, e in pro if n in self.by_name]

    def eval(self, values: dict, dps: int = DPS) -> list:
        """values: {array name: sequence of floats or mpf}; returns mpf outputs."""
        with mpmath.workdps(dps):
            env = {s: mpmath.mpf(values[a][i]) if isinstance(values[a][i], mpmath.mpf)
                   else mpmath.mpf(float(values[a][i]))
                   for s, (a, i) in self.inputs.items() if a in values}
            cache: dict = {}
            for sym, e in self.prologue:
                env[sym] = _mp_eval(e, env, cache)
            cache = {}
            for sym, e in self.defs:  # the recursive derivations' named intermediates
                env[sym] = _mp_eval(e, env, cache)
            return [+_mp_eval(e, env, cache) for e in self.exprs]


def _evaluator(variant, env):
    dtype = np.float64 if variant.name == "f64" else variant.np_dtype
    return Evaluator(variant, env, dtype)


# --------------------------------------------------------------------------
# Cases


@dataclass
class ExprKernel:
    name: str
    inputs: list[str]
    nout: int
    targets: list[str]
    expected: np.ndarray  # (N, nout)
    tol: dict[str, np.ndarray]  # variant -> (N, nout)
    doc: str


@dataclass
class Case:
    what: str
    fields: dict = field(default_factory=dict)


def _mp_list(xs):
    return [mpmath.mpf(float(x)) for x in xs]


class Golden:
    def __init__(self, ks: KernelSet):
        self.ks = ks
        self.m = ks.model
        self.geo = ks.geometry
        self.k = {k.name: k for k in ks.kernels}
        self.refs = {k.name: SpecRef(k.spec) for k in ks.kernels if k.spec is not None}
        self.worst_guard = 0.0  # worst (reference error / tolerance) seen

    # -- the reference, with its guard --------------------------------------
    def ref2(self, name: str, values: dict):
        """(value at DPS, |value at DPS - value at GUARD_DPS|) per output."""
        r = self.refs[name]
        v50 = r.eval(values, DPS)
        v60 = r.eval(values, GUARD_DPS)
        return v50, [float(abs(a - b)) for a, b in zip(v50, v60)]

    def guard(self, name, diffs, tols):
        """The reference's own error must be negligible against every tolerance."""
        for i, d in enumerate(diffs):
            t = min(float(tt[i]) for tt in tols)
            ok = d <= 1e-6 * t if t > 0 else d == 0.0
            if not ok:
                raise AssertionError(f"golden: {name} reference not converged: {d} vs tol {t}")
            if t > 0:
                self.worst_guard = max(self.worst_guard, d / t)

    def ref(self, name: str, values: dict) -> list:
        v, diffs = self.ref2(name, values)
        if not all(d <= 1e-40 * (1 + abs(float(x))) for d, x in zip(diffs, v)):
            raise AssertionError(f"golden: {name} reference not converged: {diffs}")
        return v

    # -- expression kernels ---------------------------------------------------
    def expr_inputs(self):
        m = self.m
        q = f32(np.vstack([cases.joint_samples(m, N_RANDOM),
                           cases.singular_configs(m, self.geo)]))
        qd, qdd = cases.velocity_samples(m, q.shape[0])
        qd, qdd = self.tame(q, f32(qd), f32(qdd),
                            [k.block for k in self.ks.kernels if k.block is not None])
        return {"q": q, "qd": qd, "qdd": qdd}

    def tame(self, q, qd, qdd, blocks):
        """(qd, qdd), each sample scaled by a power of 2 (exact in float32, and still
        inside the domain) until no block's float32 values may overflow there
        (Evaluator.peak below FLT_MAX): the header states no bound where the domain
        overflows a type (a speed limit of 1e20 deg/s with a 1e6 kg link), and a
        golden vector has to be one both variants can compute."""
        v = VARIANTS["f32"]
        qd, qdd = qd.copy(), qdd.copy()
        for _ in range(64):
            env = {f"{a}[{i}]": x[:, i] for a, x in (("q", q), ("qd", qd), ("qdd", qdd))
                   for i in range(3)}
            over = np.zeros(len(q), dtype=bool)
            for b in blocks:
                ev = _evaluator(v, {kk: vv.astype(np.float32) for kk, vv in env.items()})
                with np.errstate(over="ignore", invalid="ignore"):
                    ev.block(b)
                over |= np.broadcast_to(ev.peak >= v.max_value, over.shape)
            if not over.any():
                return qd, qdd
            qd[over] *= 2.0 ** -8
            qdd[over] *= 2.0 ** -8
        raise AssertionError("golden: no sample of speeds and accelerations the float32 "
                             "kernels can compute")

    def expr_kernels(self, pool) -> list[ExprKernel]:
        out = []
        n = pool["q"].shape[0]
        for k in self.ks.kernels:
            if k.block is None:
                continue
            ins = [a.name for a in k.args if not a.out]
            if ins != ["q", "qd", "qdd"][: len(ins)]:
                raise ValueError(f"golden: expression kernel {k.name} takes {ins}; the C runner "
                                 "calls expression kernels with a prefix of (q, qd, qdd)")
            oarg = next(a for a in k.args if a.out)
            env = {f"{a}[{i}]": pool[a][:, i] for a in ins for i in range(3)}
            targets = [t for t, _ in k.block.outputs]
            tol = {}
            bounds = {}
            for vn in VARIANT_ORDER:
                v = VARIANTS[vn]
                res = _evaluator(v, {kk: vv.astype(v.np_dtype) for kk, vv in env.items()}) \
                    .block(k.block)
                bounds[vn] = np.stack([np.broadcast_to(np.asarray(res[t][1], float), (n,))
                                       for t in targets], axis=1)
            exp = np.empty((n, oarg.size))
            diffs, refs = [], []
            for s in range(n):
                ref, d = self.ref2(k.name, {a: pool[a][s] for a in ins})
                exp[s] = [float(x) for x in ref]
                diffs.append(d)
                refs.append(ref)
            rounding = printed_rounding(exp, refs)
            for vn in VARIANT_ORDER:
                tol[vn] = 1.01 * (bounds[vn] + rounding)
            for s in range(n):
                self.guard(k.name, diffs[s], [tol[vn][s] for vn in VARIANT_ORDER])
            exp_order = [t for t, _ in k.spec.outs]
            assert exp_order == targets, (k.name, exp_order, targets)
            out.append(ExprKernel(k.name, ins, oarg.size, targets, exp, tol, k.brief))
        return out

    # -- geometry helpers -----------------------------------------------------
    def fk_mp(self, q) -> list:
        return self.refs["fk_position"].eval({"q": q})

    def jac_np(self, q) -> np.ndarray:
        return np.array([float(x) for x in self.refs["jacobian"].eval({"q": q})]).reshape(3, 3)

    def shoulder(self, q1):
        g = self.geo
        return np.array([g.L2 * math.cos(q1), g.L2 * math.sin(q1), g.L1])

    def wrap_mp(self, a, ref, lo, hi):
        """kr6_wrap_: the representative nearest ref, moved into [lo, hi] when that
        representative lies there; returns (a, out_of_limits)."""
        tp = 2 * mpmath.pi
        if abs(a - ref) > mpmath.pi:
            a = a + tp * mpmath.floor((ref - a) / tp + mpmath.mpf(0.5))
        if a > hi and a - tp >= lo:
            a -= tp
        elif a < lo and a + tp <= hi:
            a += tp
        return a, bool(a < lo or a > hi)

    def ik_mp(self, p, q_prev, branch):
        """The closed form in mpmath (regular targets): q (mpf) and the LIMITS flag."""
        g = self.geo
        with mpmath.workdps(DPS):
            x, y, z = _mp_list(p)
            L1, L2, L3, L4 = (mpmath.mpf(v) for v in (g.L1, g.L2, g.L3, g.L4))
            rho = mpmath.sqrt(x * x + y * y)
            flags = 0
            if rho == 0:
                # the kernel keeps q_prev's q1, clamped into its limits
                t0 = mpmath.mpf(min(max(float(q_prev[0]), self.m.lower[0]), self.m.upper[0]))
                X = x * mpmath.cos(t0) + y * mpmath.sin(t0) - L2
                flags |= STATUS_VALUE["BASE_AXIS"]
            elif branch & 2:
                t0 = mpmath.atan2(y, x) + mpmath.pi
                X = -rho - L2
            else:
                t0 = mpmath.atan2(y, x)
                X = rho - L2
            Z = z - L1
            c2 = (X * X + Z * Z - L3 * L3 - L4 * L4) / (2 * L3 * L4)
            assert abs(c2) < 1, c2
            s2 = mpmath.sqrt(1 - c2 * c2) * (1 if branch & 1 else -1)
            k1, k2 = L3 + L4 * c2, L4 * s2
            t1 = mpmath.atan2(Z * k1 - X * k2, X * k1 + Z * k2)
            t2 = mpmath.atan2(s2, c2)
            lo, hi = self.m.lower, self.m.upper
            mid = 0.5 * (lo + hi)
            q0, o0 = self.wrap_mp(t0, mpmath.mpf(float(q_prev[0])), lo[0], hi[0])
            q1, o1 = self.wrap_mp(t1 - mpmath.mpf(g.alpha), mpmath.mpf(mid[1]), lo[1], hi[1])
            q2, o2 = self.wrap_mp(t2 - mpmath.mpf(g.beta), mpmath.mpf(mid[2]), lo[2], hi[2])
            if o0 or o1 or o2:
                flags |= STATUS_VALUE["LIMITS"]
            return [q0, q1, q2], flags

    def regular_for_ik(self, q) -> bool:
        """q is well inside the joint limits and well away from every singularity,
        in the arm's own scale (R = L3 + L4): |sin t2| > 0.02, |r| > 0.015 R (the base
        axis), |(X, Z)| > 0.075 R (the A2 axis), sigma_min(J) > 0.037 R (which is
        0.05 m/rad for the KR 6; the round trips' angle tolerances divide by it).
        The cheap tests first: sigma_min needs the 50-digit Jacobian."""
        g, m = self.geo, self.m
        R = g.reach
        t = g.q_to_t(q)
        r = g.L2 + g.L3 * math.cos(t[1]) + g.L4 * math.cos(t[1] + t[2])
        X = abs(r) - g.L2 if r >= 0 else -abs(r) - g.L2
        Z = g.L3 * math.sin(t[1]) + g.L4 * math.sin(t[1] + t[2])
        inside = np.all(q > m.lower + 1e-3) and np.all(q < m.upper - 1e-3)
        return bool(inside and abs(math.sin(t[2])) > 0.02 and abs(r) > 0.015 * R
                    and X * X + Z * Z > (0.075 * R) ** 2
                    and sigma_min(self.jac_np(q)) > 0.037 * R)

    def one_of_each_singularity(self) -> list[np.ndarray]:
        """The first stretched, folded and base-axis posture of cases.singular_postures
        (the base axis only where the arm reaches it)."""
        post = cases.singular_postures(self.m, self.geo)
        return [post[k][0] for k in ("stretched", "folded", "base_axis") if len(post[k])]

    def inside(self, q) -> np.ndarray:
        """q clamped into the joint limits (float32 values)."""
        return f32(np.clip(np.asarray(q, dtype=float), self.m.lower, self.m.upper))

    def q_at(self, *fractions) -> np.ndarray:
        """Joint angles at fractions of each joint's range (float32 values)."""
        lo, hi = self.m.lower, self.m.upper
        return f32([lo[i] + f * (hi[i] - lo[i]) for i, f in enumerate(fractions)])

    def mp_angle(self, a: float):
        """An angle offset of the chain (alpha, beta) in mpmath: k pi / 2 exactly where
        the double is that multiple's rounding, else the double."""
        k = round(a / (math.pi / 2))
        if abs(a - k * math.pi / 2) <= 4 * U53 * max(1.0, abs(a)):
            return k * mpmath.pi / 2
        return mpmath.mpf(a)

    def limits_flag(self, q3: float, slack: float = 0.01):
        """LIMITS for a rim posture whose q3 the kernel computes within `slack` of q3
        (t2 = 0 or pi up to the band's sqrt: far below 0.01 rad): 0 or the flag where
        the answer cannot depend on that, None where it can (a q3 limit at the rim)."""
        lo, hi = self.m.lower[2], self.m.upper[2]
        reps = [q3 + k * 2 * math.pi for k in range(-2, 3)]
        if any(lo + slack <= x <= hi - slack for x in reps):
            return 0
        if all(x < lo - slack or x > hi + slack for x in reps):
            return STATUS_VALUE["LIMITS"]
        return None

    # -- IK ---------------------------------------------------------------------
    def ik_cases(self) -> list[Case]:
        """Round trips on every branch the joint limits allow, the stretched and the
        folded arm at the rims, beyond the reach, in the hole, on the shoulder and
        the base axis, non-finite inputs: every posture from the model's geometry
        and limits (no case assumes the KR 6's)."""
        g, m = self.geo, self.m
        out = []
        # round trips: fixed-seed samples in order, the first 12 regular ones and then
        # one of each branch not yet covered (a narrow shoulder range can rule out the
        # over-the-shoulder family): regular_for_ik's 50-digit test only where needed
        qs = f32(cases.joint_samples(m, 4000, seed=11))
        branches = set()
        picked = 0
        for q in qs:
            b = branch_of(g, q)
            if picked >= 12 and b in branches:
                continue
            if not self.regular_for_ik(q):
                continue
            p_exact = np.array([float(x) for x in self.fk_mp(q)])
            p = f32(p_exact)
            qe, flags = self.ik_mp(p, q, b)
            qe = [float(x) for x in qe]
            # the float32 rounding of the target moves the solution by at most
            # |dp| / sigma_min(J) to first order (regular_for_ik bounds sigma_min),
            # doubled for the second order; 2^-53 |q| for qe's own rounding
            # (modulo 2 pi: with a joint range wider than 2 pi the kernel returns the
            # representative nearest the middle of the range, which need not be q's)
            moved = norm(p - p_exact) + U53 * norm(p)
            turns = np.array(qe) - q
            turns -= 2 * math.pi * np.round(turns / (2 * math.pi))
            assert flags == 0 and norm(turns) <= \
                2.0 * moved / sigma_min(self.jac_np(q)) + 4 * U53 * (1 + norm(q)), (q, qe, flags)
            # p is exact in both variants and qe its exact solution: the kernel's
            # first-order bounds (kr6gen.verify.ik_error), the residual's plus that
            # of the runner's fk_ref in double
            te = g.q_to_t(np.array(qe))
            bounds = [ik_error(g, te, VARIANTS[v]) for v in VARIANT_ORDER]
            out.append(Case(f"round trip, branch {b}", dict(
                p=[p, p], q_prev=q, branch=b, status=[0, 0], mode=0, q=qe,
                ang_tol=[1.01 * bd.angle_norm for bd in bounds],
                res_tol=[residual_tolerance(g, te, VARIANTS[v]) for v in VARIANT_ORDER],
                poison=[0, 0, 0])))
            branches.add(b)
            picked += 1
            if picked >= 16 and len(branches) == 4:
                break
        # (none when the limits hold the arm near a singularity everywhere: the other
        # cases remain, and the Newton cases' converging ones go with these)

        zero = [0.0, 0.0, 0.0]
        out += self.rim_cases()
        mid = self.q_at(0.5, 0.5, 0.5)
        # unreachable: beyond full reach, and inside the folded-arm hole (radius
        # |L3 - L4|, half way in; none when the hole is not wider than 4 resolutions)
        res32 = position_resolution(VARIANTS["f32"], g)
        q1 = float(self.q_at(0.6, 0.5, 0.5)[0])
        unreachable = [(q1, 1.5, "1.5 x reach")]
        if abs(g.L3 - g.L4) > 4 * res32:
            unreachable.append((float(self.q_at(0.3, 0.5, 0.5)[0]), abs(g.L3 - g.L4) / 2 / g.reach,
                                "closer than L3 - L4 to A2"))
        for q1, scale, what in unreachable:
            d = np.array([math.cos(q1), math.sin(q1)])
            s = scale * g.reach
            p = f32([(g.L2 + s * 0.6) * d[0], (g.L2 + s * 0.6) * d[1], g.L1 + s * 0.8])
            out.append(Case(f"unreachable: {what}", dict(
                p=[p, p], q_prev=mid, branch=0, status=[STATUS_VALUE["E_UNREACHABLE"]] * 2,
                mode=2, q=zero, ang_tol=[0, 0], res_tol=[0, 0], poison=[0, 0, 0])))
        # shoulder axis X = Z = 0: p = A2's centre, exact in each variant
        for f in (0.35, 0.65):
            q1 = float(self.q_at(f, 0.5, 0.5)[0])
            p = self.shoulder(q1)
            qp = self.q_at(f + 0.1, 0.3, 0.7)
            out.append(Case(f"shoulder axis X = Z = 0 (q1 = {q1:.6g})", dict(
                p=[list(p), list(f32(p))], q_prev=qp, branch=0,
                status=[STATUS_VALUE["E_SHOULDER_AXIS"]] * 2, mode=2, q=zero,
                ang_tol=[0, 0], res_tol=[0, 0], poison=[0, 0, 0])))
        # base axis x = y = 0: q1 kept from q_prev (inside its limits)
        j = 0
        for qb in cases.singular_postures(m, g)["base_axis"]:
            if j == 2:
                break
            z = float(self.fk_mp(qb)[2])
            p = f32([0.0, 0.0, z])
            qp = self.q_at(0.3 if j == 0 else 0.7, 0.5, 0.5)
            qp = self.inside([qp[0], qb[1] + 0.05, qb[2] - 0.05])
            b = branch_of(g, qb) & 1
            qe, flags = self.ik_mp(p, qp, b)
            qe = [float(x) for x in qe]
            assert qe[0] == qp[0]
            # p exact in both variants; mode 3 compares q[1..2] only (q[0] is q_prev's):
            # the in-plane angles' bounds
            te = g.q_to_t(np.array(qe))
            bounds = [ik_error(g, te, VARIANTS[v]) for v in VARIANT_ORDER]
            if not all(math.isfinite(bd.angles[1]) and math.isfinite(bd.angles[2])
                       for bd in bounds):
                # too near the stretched or folded arm for a first-order claim in
                # some variant (ik_error): another base-axis configuration
                continue
            if flags & STATUS_VALUE["LIMITS"] and any(
                    min(abs(a - lim) for lim in (m.lower[i], m.upper[i])) < 1e-3
                    for i, a in ((1, qe[1]), (2, qe[2]))):
                continue  # a limit within rounding of the solution: LIMITS undecided
            j += 1
            out.append(Case(f"base axis x = y = 0, q1 kept ({float(qp[0]):.6g})", dict(
                p=[p, p], q_prev=qp, branch=b, status=[flags, flags], mode=3, q=qe,
                ang_tol=[1.01 * math.hypot(bd.angles[1], bd.angles[2]) for bd in bounds],
                res_tol=[residual_tolerance(g, te, VARIANTS[v]) for v in VARIANT_ORDER],
                poison=[0, 0, 0])))
        # non-finite inputs
        p = f32([float(x) for x in self.fk_mp(mid)])
        EIN = [STATUS_VALUE["E_INPUT"]] * 2
        for poison, what, mode in (([1, 0, NAN], "p[0] = NaN", 2), ([1, 2, PINF], "p[2] = +Inf", 2),
                                   ([1, 1, MINF], "p[1] = -Inf", 2),
                                   ([2, 1, NAN], "q_prev[1] = NaN: q = 0", 4)):
            out.append(Case(f"non-finite input: {what}", dict(
                p=[p, p], q_prev=mid, branch=0, status=EIN, mode=mode, q=zero,
                ang_tol=[0, 0], res_tol=[0, 0], poison=poison)))
        return out

    def rim_cases(self) -> list[Case]:
        """The stretched arm (t2 = 0) and, where the arm has a hole wider than 4
        resolutions, the folded arm (t2 = pi), exactly at the rim in 50 digits, p
        then rounded to each variant: BOUNDARY, and LIMITS where the posture's q3 lies
        outside q3's limits (decided with 0.01 rad to spare, else the posture is
        skipped). q1 and q2 are singular_postures' (inside their limits); two of each,
        away from the base axis."""
        g = self.geo
        res32 = position_resolution(VARIANTS["f32"], g)
        BND = STATUS_VALUE["BOUNDARY"]
        post = cases.singular_postures(self.m, g)
        out = []
        rims = [("stretched", "full reach", 0)]
        if abs(g.L3 - g.L4) > 4 * res32:
            rims.append(("folded", "the folded arm's rim", 1))
        for name, where, folded in rims:
            taken = 0
            q1_seen = set()
            for q in post[name]:
                if taken == 2:
                    break
                if float(q[0]) in q1_seen:
                    continue  # one per q1
                t1 = q[1] + g.alpha
                r = g.L2 + g.L3 * math.cos(t1) + (-1 if folded else 1) * g.L4 * math.cos(t1)
                if abs(r) < max(0.015 * g.reach, 100 * res32):
                    continue  # near the base axis
                lim = self.limits_flag(float(q[2]))
                if lim is None:
                    continue
                with mpmath.workdps(DPS):
                    t2 = mpmath.pi if folded else mpmath.mpf(0)
                    qx = [mpmath.mpf(float(q[0])), mpmath.mpf(float(q[1])),
                          t2 - self.mp_angle(g.beta)]
                p = [float(x) for x in self.refs["fk_position"].eval({"q": qx})]
                rim = abs(g.L3 - g.L4) if folded else g.reach
                sh = self.shoulder(float(q[0]))
                dist = math.dist(p, sh)
                # p rounded from 50 digits (u |p|), A2's centre in double (a few u |A2|),
                # the distance's own rounding (a few u of it)
                scale = norm(p) + norm(sh) + g.reach
                assert abs(dist - rim) <= 8 * U53 * scale, (name, dist, rim)
                b = branch_of(g, q) & 2
                qp = self.inside([q[0], q[1] + 0.01, q[2] - 0.01])
                # rounded to the variant, p may lie up to u |p| outside the rim; the
                # kernel's residual bound holds at t2 = 0 and pi (kr6gen.verify.ik_error)
                tb = np.array([q[0], t1, math.pi if folded else 0.0])
                tol = [residual_tolerance(g, tb, VARIANTS[v]) + VARIANTS[v].u * norm(p)
                       for v in VARIANT_ORDER]
                st = BND | lim
                out.append(Case(f"boundary: {name} arm at {where} (q1 = {float(q[0]):.6g}"
                                f"{', outside the q3 limits' if lim else ''})", dict(
                    p=[p, list(f32(p))], q_prev=qp, branch=b, status=[st, st], mode=1,
                    q=[0.0] * 3, ang_tol=[0, 0], res_tol=tol, poison=[0, 0, 0])))
                taken += 1
                q1_seen.add(float(q[0]))
        return out

    # -- Newton -------------------------------------------------------------------
    def newton_cases(self) -> list[Case]:
        g, m = self.geo, self.m
        fk = self.k["fk_position"].block
        ns = m.newton
        # tol argument: the header's recommended KR6_IK_NEWTON_TOL of each variant
        tol_arg = [newton_tol(m, VARIANTS[v]) for v in VARIANT_ORDER]
        tol_arg = [t if v == "f64" else float(f32(t)) for t, v in zip(tol_arg, VARIANT_ORDER)]
        out = []
        rng = np.random.default_rng(5)
        qs = f32(cases.joint_samples(m, 100, seed=13))
        for q in qs:
            if not self.regular_for_ik(q):
                continue
            p = f32([float(x) for x in self.fk_mp(q)])
            qe, flags = self.ik_mp(p, q, branch_of(g, q))
            qe = np.array([float(x) for x in qe])
            # the representative nearest q (Newton starts 2 deg from q; with a joint range
            # wider than 2 pi the closed form's may lie a turn away)
            qe -= 2 * math.pi * np.round((qe - q) / (2 * math.pi))
            q0 = f32(q + np.radians(2.0) * rng.choice([-1.0, 1.0], size=3))
            sig = sigma_min(self.jac_np(qe))
            res_tol, ang_tol = [], []
            for vi, vn in enumerate(VARIANT_ORDER):
                v = VARIANTS[vn]
                # B_FK: the running bound of the FK in the variant's arithmetic
                # (fk_position's block) at the solution: how far the kernel's own
                # residual can be from the true one
                env = {f"q[{i}]": np.asarray([qe[i]], v.np_dtype) for i in range(3)}
                b = _evaluator(v, env).block(fk)
                bfk = math.sqrt(sum(float(np.max(b[f"p[{i}]"][1])) ** 2 for i in range(3)))
                rt = 1.01 * (tol_arg[vi] + bfk)
                res_tol.append(rt)
                ang_tol.append(2 * rt / sig)
            out.append(Case("warm start 2 deg off: converges", dict(
                target=p, q_init=q0, tol=tol_arg, max_iter=ns.max_iterations,
                status=[0, 0], mode=0, q=list(qe), ang_tol=ang_tol, res_tol=res_tol,
                res_min=0.0, poison=[0, 0, 0])))
            if len(out) >= 10:
                break
        # 1% outside the reach, in the arm plane of q1: the distance to the
        # workspace is 0.01 reach, so no iterate can get closer than that
        for f, el in ((0.6, 0.3), (0.2, 1.1)):
            q1 = float(self.q_at(f, 0.5, 0.5)[0])
            d = np.array([math.cos(q1) * math.cos(el), math.sin(q1) * math.cos(el), math.sin(el)])
            target = f32(self.shoulder(q1) + 1.01 * g.reach * d)
            q0 = f32([q1, el - g.alpha + 0.1, -g.beta - 0.3])
            out.append(Case("target 1% outside the reach: not converged, finite", dict(
                target=target, q_init=q0, tol=tol_arg, max_iter=ns.max_iterations,
                status=[STATUS_VALUE["E_NOT_CONVERGED"]] * 2, mode=1, q=[0.0] * 3,
                ang_tol=[0, 0], res_tol=[0, 0], res_min=0.99 * 0.01 * g.reach,
                poison=[0, 0, 0])))
        q0 = self.q_at(0.5, 0.5, 0.5)
        target = f32([float(x) for x in self.fk_mp(self.q_at(0.4, 0.6, 0.3))])
        # a non-finite q_init cannot be the fallback: q = 0
        for poison, what, mode in (([1, 1, NAN], "target[1] = NaN", 2),
                                   ([2, 0, PINF], "q_init[0] = +Inf: q = 0", 3)):
            out.append(Case(f"non-finite input: {what}", dict(
                target=target, q_init=q0, tol=tol_arg, max_iter=ns.max_iterations,
                status=[STATUS_VALUE["E_INPUT"]] * 2, mode=mode, q=[0.0] * 3, ang_tol=[0, 0],
                res_tol=[0, 0], res_min=0.0, poison=poison)))
        return out

    # -- forward dynamics -------------------------------------------------------
    def fd_cases(self) -> list[Case]:
        m = self.m
        db = self.k["forward_dynamics"].blocks["db"]
        q = f32(np.vstack([cases.joint_samples(m, 12, seed=17),
                           *self.one_of_each_singularity()]))
        qd, qdd = cases.velocity_samples(m, q.shape[0], seed=19)
        qd, qdd = self.tame(q, f32(qd), f32(qdd), [
            k.block for k in self.ks.kernels if k.name in ("inverse_dynamics", "coriolis")])
        out = []
        for s in range(q.shape[0]):
            tau = f32([float(x) for x in self.ref("inverse_dynamics",
                                                  {"q": q[s], "qd": qd[s], "qdd": qdd[s]})])
            with mpmath.workdps(DPS):
                D = mpmath.matrix(3, 3)
                for i, x in enumerate(self.ref("mass_matrix", {"q": q[s]})):
                    D[i // 3, i % 3] = x
                h = self.ref("coriolis", {"q": q[s], "qd": qd[s]})
                c = self.ref("gravity", {"q": q[s]})
                b = mpmath.matrix([mpmath.mpf(float(tau[i])) - h[i] - c[i] for i in range(3)])
                x = mpmath.lu_solve(D, b)
                exp = [float(x[i]) for i in range(3)]
                rounding = printed_rounding(exp, [x[i] for i in range(3)])
                Dinv = np.array((D ** -1).tolist(), dtype=float)
            # the round trip: FD(ID(qdd)) = qdd + D^-1 dtau exactly, dtau the float32
            # rounding of tau (|dtau_i| <= 2^-24 |tau_i| (1 + 2^-23), from 50 digits
            # through double); exp's own rounding u |exp|; 1.01 for evaluating it
            dtau = (2.0 ** -24 + 2.0 ** -46) * np.abs(np.array(tau, dtype=float))
            lim = 1.01 * (np.abs(Dinv) @ dtau + rounding)
            assert np.all(np.abs(np.array(exp) - qdd[s]) <= lim), (exp, qdd[s], lim)
            tol = []
            for vn in VARIANT_ORDER:
                v = VARIANTS[vn]
                env = {**{f"q[{i}]": q[s:s + 1, i] for i in range(3)},
                       **{f"qd[{i}]": qd[s:s + 1, i] for i in range(3)},
                       **{f"tau[{i}]": np.array([tau[i]]) for i in range(3)}}
                ev = _evaluator(v, {kk: vv.astype(v.np_dtype) for kk, vv in env.items()})
                res = ev.block(db)
                for t, val in res.items():
                    ev.env[t] = val
                r2 = ev.block(self.k["forward_dynamics"].blocks["ldl"])
                bnd = np.array([float(np.max(r2[f"qdd[{i}]"][1])) for i in range(3)])
                tol.append(list(1.01 * (bnd + rounding)))
            out.append(Case("round trip tau = ID(q, qd, qdd)", dict(
                q=q[s], qd=qd[s], tau=tau, status=[0, 0], mode=0, qdd=exp, tol=tol,
                poison=[0, 0, 0])))
        for poison, what in (([3, 1, NAN], "tau[1] = NaN"), ([1, 2, PINF], "q[2] = +Inf"),
                             ([2, 0, MINF], "qd[0] = -Inf")):
            out.append(Case(f"non-finite input: {what}", dict(
                q=q[0], qd=qd[0], tau=[1.0, 2.0, 3.0], status=[STATUS_VALUE["E_INPUT"]] * 2,
                mode=1, qdd=[0.0] * 3, tol=[[0.0] * 3] * 2, poison=poison)))
        return out

    # -- joint velocity ---------------------------------------------------------
    def sigma_kernel(self, J: np.ndarray) -> float:
        """The float kernels' lower bound on sigma_min(J), |det J| / |adj J|_F, whose
        falling below sigma_d makes them damp (kr6gen.verify.damping; from an SVD
        at 30 digits: the same bits on every machine)."""
        return damping.sigma_bound(J, "f64", exact=True)

    def jv_cases(self) -> list[Case]:
        m, ns = self.m, self.m.newton
        jac = self.k["joint_velocity"].blocks["jac"]
        rng = np.random.default_rng(29)
        out = []
        for q in f32(cases.joint_samples(m, 100, seed=23)):
            J = self.jac_np(q)
            if self.sigma_kernel(J) < 1.5 * ns.sigma_damping:
                continue
            v = f32(rng.uniform(-1.0, 1.0, size=3))
            with mpmath.workdps(DPS):
                Jm = mpmath.matrix(3, 3)
                for i, x in enumerate(self.ref("jacobian", {"q": q})):
                    Jm[i // 3, i % 3] = x
                x = mpmath.lu_solve(Jm, mpmath.matrix(_mp_list(v)))
                exp = [float(x[i]) for i in range(3)]
                rounding = printed_rounding(exp, [x[i] for i in range(3)])
            tol = []
            for vn in VARIANT_ORDER:
                var = VARIANTS[vn]
                env = {**{f"q[{i}]": np.array([q[i]]) for i in range(3)},
                       **{f"v[{i}]": np.array([v[i]]) for i in range(3)}}
                ev = _evaluator(var, {kk: vv.astype(var.np_dtype) for kk, vv in env.items()})
                for t, val in ev.block(jac).items():
                    ev.env[t] = val
                r = ev.block(dls_regular_block(3, [f"qd[{i}]" for i in range(3)]))
                bnd = np.array([float(np.max(r[f"qd[{i}]"][1])) for i in range(3)])
                tol.append(list(1.01 * (bnd + rounding)))
            out.append(Case("regular J: J qd = v", dict(
                q=q, v=v, status=[0, 0], mode=0, qd=exp, tol=tol, norm_max=0.0,
                poison=[0, 0, 0])))
            if len(out) >= 10:
                break
        # singular J: the damped least-squares solution minimises |J qd - v|^2 +
        # lambda^2 |qd|^2, so |qd| <= |v| / (2 lambda) <= |v| / lambda_max while
        # lambda >= lambda_max / 2 (sigma / sigma_d <= 0.86; here sigma < 0.5 sigma_d)
        DMP = STATUS_VALUE["DAMPED"]
        for q, what in zip(self.one_of_each_singularity(),
                           ("stretched", "folded", "wrist centre on the base axis")):
            q = f32(q)
            v = f32([0.3, -0.2, 0.1])
            if not self.sigma_kernel(self.jac_np(q)) < 0.5 * ns.sigma_damping:
                # q's float32 rounding left J too far from singular for the bound below
                # (a very large arm): not a damped case
                continue
            out.append(Case(f"singular J ({what}): damped, bounded", dict(
                q=q, v=v, status=[DMP, DMP], mode=1, qd=[0.0] * 3, tol=[[0.0] * 3] * 2,
                norm_max=norm(v) / ns.lambda_max, poison=[0, 0, 0])))
        for poison, what in (([2, 0, NAN], "v[0] = NaN"), ([1, 1, PINF], "q[1] = +Inf")):
            out.append(Case(f"non-finite input: {what}", dict(
                q=self.q_at(0.5, 0.4, 0.6), v=f32([0.3, -0.2, 0.1]),
                status=[STATUS_VALUE["E_INPUT"]] * 2, mode=2, qd=[0.0] * 3,
                tol=[[0.0] * 3] * 2, norm_max=0.0, poison=poison)))
        return out


# --------------------------------------------------------------------------
# C text


def lit(x) -> str:
    x = float(x)
    if not math.isfinite(x):
        raise ValueError("golden: non-finite value in a golden file")
    text = format(x, ".17g")
    if "e" not in text and "." not in text:
        text += ".0"
    return text


def arr(xs) -> str:
    return "{" + ", ".join(lit(x) for x in xs) + "}"


def tol_lit(x) -> str:
    """A tolerance (an upper bound) printed rounded up to 4 significant digits:
    still a bound, and the same bytes on every machine (its last bits come from
    numpy's vectorised sin and cos, which differ between CPUs)."""
    from decimal import ROUND_CEILING, Context, Decimal

    x = float(x)
    if x == 0.0:
        return lit(0.0)
    return lit(float(Context(prec=4, rounding=ROUND_CEILING).create_decimal(Decimal(repr(x)))))


def low_lit(x) -> str:
    """A lower bound printed rounded down to 4 significant digits (see tol_lit)."""
    from decimal import ROUND_FLOOR, Context, Decimal

    x = float(x)
    if x == 0.0:
        return lit(0.0)
    return lit(float(Context(prec=4, rounding=ROUND_FLOOR).create_decimal(Decimal(repr(x)))))


def tarr(xs) -> str:
    return "{" + ", ".join(tol_lit(x) for x in xs) + "}"


def iarr(xs) -> str:
    return "{" + ", ".join(str(int(x)) for x in xs) + "}"


def cstr(s: str) -> str:
    assert '"' not in s and "\\" not in s and len(s) < 200
    return f'"{s}"'


def _rows(rows, indent="    ") -> list[str]:
    return [indent + r + ("," if i + 1 < len(rows) else "") for i, r in enumerate(rows)]


def render(ks: KernelSet) -> str:
    g = Golden(ks)
    m = ks.model
    P = m.prefix.upper()
    # the golden header's own names live in kr6gen's namespace (KR6G_, kr6g_),
    # whatever the model's prefix; the kernels are reached through KR6G_FN
    G = "KR6G"
    low = "kr6g"
    pool = g.expr_inputs()
    ek = g.expr_kernels(pool)
    ik = g.ik_cases() if ks.geometry is not None else []
    nw = g.newton_cases() if ks.geometry is not None else []
    fd = g.fd_cases()
    jv = g.jv_cases()
    n = pool["q"].shape[0]
    geo = ks.geometry
    L = []
    w = L.append
    w("/* generated by kr6gen from kr6gen/golden.py; do not edit.")
    w(f" * Robot: {m.name}. Golden vectors for the pure-C tests of c_tests/ (C89).")
    w(" *")
    w(" * Inputs are float32 numbers stored as doubles: the f64 and f32 kernels see")
    w(" * the same values (the cast to float is exact). Expected values come from")
    w(f" * mpmath at {DPS} digits (checked against {GUARD_DPS}: their difference is below 1e-6")
    w(" * of every tolerance, negligible) evaluating the SymPy expressions with the")
    w(" * model's exact rational coefficients. Tolerances, per output and per variant")
    w(" * ([0] f64, [1] f32): tol = 1.01 (B + 2^-53 |expected|), B the running error")
    w(" * bound of that variant's arithmetic (kr6gen.verify.bounds), 2^-53 |expected|")
    w(" * the rounding of the printed reference (2^-1074 more where it is subnormal),")
    w(" * 1.01 the bound's own rounding.")
    w(f" * Seeds: joint samples {N_RANDOM} (seed 20080630) + {n - N_RANDOM} singular configurations;")
    w(" * velocities seed 7; IK 11, Newton 13 (+5), FD 17/19, joint velocity 23/29.")
    w(" */")
    w(f"#ifndef {G}_GOLDEN_H")
    w(f"#define {G}_GOLDEN_H")
    w("")
    w(f"#define {G}_FN(name) {m.prefix}_##name")
    w(f"#define {G}_PREFIX \"{m.prefix}\"")
    w("/* which variant's header was included before this one */")
    w(f"#if defined({P}_F32_H)")
    w(f"#define {G}_KERNELS_F32 1")
    w(f"#elif defined({P}_F64_H)")
    w(f"#define {G}_KERNELS_F64 1")
    w("#endif")
    w(f"#define {G}_N {n} /* vectors of every expression kernel */")
    w(f"#define {G}_MAX_OUT {max(e.nout for e in ek)}")
    w("")
    w("/* status codes the golden expectations use: the runner checks the header agrees */")
    w(f"#define {G}_STATUS_CODES(X) \\")
    w(" \\\n".join(f"    X({P}_{name}, {value})" for name, value, _ in STATUS))
    w("")
    if geo is not None:
        w("/* geometry of eq. (10), for the runner's double-precision FK residuals [m, rad] */")
        for nm, val in (("L1", geo.L1), ("L2", geo.L2), ("L3", geo.L3), ("L4", geo.L4),
                        ("ALPHA", geo.alpha), ("BETA", geo.beta)):
            w(f"#define {G}_{nm} ({lit(val)})")
        w("")
    w("/* poison: {argument (1-based, 0 none), index, kind 1 NaN / 2 +Inf / 3 -Inf} */")
    w("")
    for name in ("q", "qd", "qdd"):
        w(f"static const double {low}_{name}[{G}_N][3] = {{")
        L.extend(_rows([arr(r) for r in pool[name]]))
        w("};")
        w("")
    xs = []
    for e in ek:
        w(f"/* {e.name}: {e.doc}; outputs {', '.join(e.targets[:3])}{', ...' if e.nout > 3 else ''} */")
        w(f"static const double {low}_{e.name}_out[{G}_N][{e.nout}] = {{")
        L.extend(_rows([arr(r) for r in e.expected]))
        w("};")
        w(f"static const double {low}_{e.name}_tol[2][{G}_N][{e.nout}] = {{")
        blocks = []
        for vn in VARIANT_ORDER:
            blocks.append("{\n" + ",\n".join("        " + tarr(r) for r in e.tol[vn]) + "\n    }")
        L.extend(_rows(blocks))
        w("};")
        w("")
        xs.append(f"    X({e.name}, {len(e.inputs)}, {e.nout})")
    w("/* X(name, number of inputs (a prefix of q, qd, qdd), number of outputs) */")
    w(f"#define {G}_EXPR_KERNELS(X) \\")
    w(" \\\n".join(xs))
    w("")

    def table(name, fields, rows, doc):
        w(f"/* {doc} */")
        w("typedef struct {")
        for decl in fields:
            w(f"    {decl};")
        w(f"}} {low}_{name}_case;")
        w(f"#define {G}_N_{name.upper()} {len(rows)}")
        w(f"static const {low}_{name}_case {low}_{name}_cases[{G}_N_{name.upper()}] = {{")
        L.extend(_rows(rows))
        w("};")
        w("")

    if ik:
        rows = []
        for c in ik:
            f = c.fields
            rows.append("{" + ", ".join([
                "{" + arr(f["p"][0]) + ", " + arr(f["p"][1]) + "}", arr(f["q_prev"]),
                str(f["branch"]), iarr(f["status"]), str(f["mode"]), arr(f["q"]),
                tarr(f["ang_tol"]), tarr(f["res_tol"]), iarr(f["poison"]), cstr(c.what)]) + "}")
        table("ik", ["double p[2][3]", "double q_prev[3]", "int branch", "int status[2]",
                           "int mode", "double q[3]", "double ang_tol[2]", "double res_tol[2]",
                           "int poison[3]", "const char *what"], rows,
              "closed-form IK. p per variant; mode 0 round trip (status, FK residual <= "
              "res_tol [m], |q - q_exp|_2 <= ang_tol [rad]), 1 status + residual, 2 status + "
              "q == q_prev exactly, 3 base axis: status, q[0] == q_prev[0], residual, "
              "|q[1..2] - q_exp[1..2]| <= ang_tol, 4 status and q == 0; res_tol and ang_tol: "
              "the kernel's first-order error bounds in the variant's arithmetic, plus "
              "fk_ref's in double (kr6gen/verify/ik_error.py)")
    if nw:
        rows = []
        for c in nw:
            f = c.fields
            rows.append("{" + ", ".join([
                arr(f["target"]), arr(f["q_init"]), arr(f["tol"]), str(f["max_iter"]),
                iarr(f["status"]), str(f["mode"]), arr(f["q"]), tarr(f["ang_tol"]),
                tarr(f["res_tol"]), low_lit(f["res_min"]), iarr(f["poison"]), cstr(c.what)]) + "}")
        table("newton", ["double target[3]", "double q_init[3]", "double tol[2]",
                               "int max_iter", "int status[2]", "int mode", "double q[3]",
                               "double ang_tol[2]", "double res_tol[2]", "double res_min",
                               "int poison[3]", "const char *what"], rows,
              "Newton IK. mode 0 converged (status, 1 <= iterations <= max_iter, residual <= "
              "res_tol = 1.01 (tol + |B_FK|) in double, angles within ang_tol), 1 not "
              "converged (status, iterations == max_iter, finite q, residual >= res_min), "
              "2 input error (status, q == q_init, iterations == 0), 3 status, "
              "iterations == 0 and q == 0")
    rows = []
    for c in fd:
        f = c.fields
        rows.append("{" + ", ".join([
            arr(f["q"]), arr(f["qd"]), arr(f["tau"]), iarr(f["status"]), str(f["mode"]),
            arr(f["qdd"]), "{" + tarr(f["tol"][0]) + ", " + tarr(f["tol"][1]) + "}",
            iarr(f["poison"]), cstr(c.what)]) + "}")
    table("fd", ["double q[3]", "double qd[3]", "double tau[3]", "int status[2]",
                       "int mode", "double qdd[3]", "double tol[2][3]", "int poison[3]",
                       "const char *what"], rows,
          "forward dynamics. mode 0: status, |qdd - qdd_exp| <= tol (running bound of the "
          "D, b block and the LDL^T solve); 1: status, qdd == 0")
    rows = []
    for c in jv:
        f = c.fields
        rows.append("{" + ", ".join([
            arr(f["q"]), arr(f["v"]), iarr(f["status"]), str(f["mode"]), arr(f["qd"]),
            "{" + tarr(f["tol"][0]) + ", " + tarr(f["tol"][1]) + "}", tol_lit(f["norm_max"]),
            iarr(f["poison"]), cstr(c.what)]) + "}")
    table("jv", ["double q[3]", "double v[3]", "int status[2]", "int mode",
                       "double qd[3]", "double tol[2][3]", "double norm_max", "int poison[3]",
                       "const char *what"], rows,
          "joint velocity. mode 0: status, |qd - J^-1 v| <= tol (running bound of the J "
          "block and the adjugate solve); 1 damped: "
          "status, |qd|_2 <= norm_max; 2: status, qd == 0")
    w(f"#endif /* {G}_GOLDEN_H */")
    return "\n".join(L) + "\n"


def golden_files(ks: KernelSet) -> dict[str, str]:
    """The golden files, relative to generated/."""
    return {f"golden/{ks.model.prefix}_golden.h": render(ks)}


def write_fresh(out, model_path=None) -> dict[str, str]:
    """A fresh generation of the f64 and f32 kernels and the golden files into `out`,
    which, as for `kr6gen generate --out`, must be new, empty or a previous kr6gen
    output (kr6gen.generate.OutputError otherwise: nothing else is replaced)."""
    from .generate import check_out, generate_files, write_out
    from .model import load_model

    model = load_model(model_path)
    check_out(out, "OUT_DIR")
    ks, files = generate_files(model, variants=list(VARIANT_ORDER))
    files = {**files, **golden_files(ks)}
    write_out(out, files, "OUT_DIR")
    return files


if __name__ == "__main__":  # python -m kr6gen.golden OUT_DIR
    import sys

    from .generate import OutputError

    if len(sys.argv) != 2:
        sys.exit("usage: python -m kr6gen.golden OUT_DIR")
    try:
        written = write_fresh(sys.argv[1])
    except OutputError as e:
        sys.exit(f"kr6gen.golden: error: {e}")
    for rel in sorted(written):
        print(f"wrote {sys.argv[1]}/{rel}")
