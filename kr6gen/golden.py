"""Golden test vectors for the pure-C tests of c_tests/ (no Python needed there).

golden_files(ks) returns {"golden/<prefix>_golden.h": text}: one C89 header of
fixed-seed inputs, expected outputs from a high-precision reference, expected
statuses, and a sound tolerance per output and per variant (f64, f32), for a
chain of any n joints (revolute or prismatic, about or along any axis).

Everything comes from the model itself: its joint limits, speed and
acceleration limits, its chain and its own size; no case assumes the KR 6.

Configurations.  The expression kernels see fixed-seed joint samples within
the limits, then the special configurations (Golden.special_configs): for a
chain of the closed-form IK's 3R shape the stretched, folded and base-axis
postures of its geometry and limits (kr6gen.verify.cases.singular_postures);
for every chain the configurations where the kernels' lower bound on the
position Jacobian's smallest singular value is smallest (a deterministic
search over the joint ranges, kr6gen.verify.cases.near_singular) and the range
ends (kr6gen.verify.cases.range_ends).

Inputs.  Every input is a float32 number stored as a double, so the f64 and
the f32 kernels see exactly the same values (the C cast is exact) and one
reference serves both.  The exceptions carry one input per variant: the IK
edge cases whose geometry must hold exactly in each variant's own arithmetic
(the shoulder axis and the stretched arm at full reach), and the Newton
targets of a chain of fewer than 3 joints, whose reachable positions form a
surface that a float32 rounding of a target leaves (by up to 2^-24 of its
size, far above the f64 tolerance).

Reference.  mpmath at DPS = 50 significant digits evaluates the SymPy
expressions of k.spec (outputs, names, prologue and the named intermediates
defs) directly (not the IR, the CSE or the printer), with their exact rational
coefficients: the model's own function, which the running error bounds of
kr6gen.verify.bounds refer to (they charge each printed coefficient its
rounding from the exact rational of the form the kernel computes, which need
not be the spec's form; a reference with the spec's coefficients rounded would
differ from the exact function by their roundings, which nothing charges:
visible where large coefficients cancel, a centre of mass 45 m out).  Every
reference value of an expression kernel is evaluated again at GUARD_DPS = 60
digits; the two must agree to 1e-6 of the smallest tolerance they are used with
(checked here; measured: at most 4e-36 of it), so the reference's own error is
negligible and is not added.  The procedural kernels' references are exact
solves of the same expressions at 50 digits (mpmath's lu_solve: no LAPACK), the
closed-form IK in mpmath, and the Newton iteration in mpmath.

Tolerances (expression kernels, forward dynamics, joint velocity regular):

    tol = 1.01 (B_v + 2^-53 |expected|)

B_v is the running error bound of the variant's arithmetic (evaluate_block of
the kernel's CSE'd block; for the two solves, the bound carried on through the
kernel's own solve blocks: k.blocks["ldl"] after the forward dynamics' "db"
block, kernels.dls_regular_block(n, ...) after the joint velocity's "jac"
block); 2^-53 |expected| covers the rounding of the printed reference to a
double (2^-1074 more where that double is subnormal: printed_rounding); 1.01
covers the bound's own rounding (relative 1e-16) and the comparison in the C
runner.  IK and Newton are held to FK residuals and, where the solution is
locally unique, to angles within 2 r_tol / sigma_min(J); the runner computes
the residuals with an FK of its own in double, the product of the chain's
factors from the header's table (fk_table_error bounds its rounding).

Byte-for-byte reproducible: fixed seeds, deterministic order; every printed
input and expected value, and every choice between candidate configurations,
computed in mpmath or in correctly rounded IEEE operations (no LAPACK, no numpy
sin and cos; the tolerances, which take their last bits from numpy's sin and
cos, are printed rounded up to 4 digits); doubles printed with 17 significant
digits, no timestamps.
"""

from __future__ import annotations

import math
import re
import textwrap
from dataclasses import dataclass, field
from functools import cached_property

import mpmath
import numpy as np
import sympy as sp

from .codegen.variants import VARIANTS, position_resolution
from .kernels import STATUS, KernelSet, arm_size, dls_regular_block, newton_tol
from .symbolic.ik import branch_of
from .verify import cases, damping
from .verify.bounds import Evaluator
from .verify.ik_error import ik_error
from .verify.ik_exact import law_of_cosines_mp

VARIANT_ORDER = ("f64", "f32")  # index 0, 1 of every per-variant golden array

DPS = 50
GUARD_DPS = 60
SEARCH_DPS = 20  # the search for near-singular configurations (its choices only)
N_RANDOM = 20  # random joint samples per expression kernel (+ the special configurations)
N_NEAR = 3  # near-singular configurations from the search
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
    """The smallest singular value of a small double matrix (3 x n: the smallest of
    its min(n, 3)), from mpmath at 30 digits: the same bits on every machine
    (LAPACK's last bits vary between numpy builds, and golden values are printed
    to 17 digits)."""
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


def fk_table_error(model) -> float:
    """A bound [m] on the rounding error of the runner's FK in double (c_tests/
    runner.c's fk_ref: the product of the chain's factors of the header's table,
    R <- R F, p <- p + R e_a d, from R = I, p = 0).

    With u = 2^-53: each rotation's cos and sin come from libm within 1 ulp (u
    for |x| < 1; the model's own constant rotations are the doubles' cos and sin
    or, for quarter turns, exact, so a constant's entries are within 2u of the
    model's), |F^ - F|_F <= 4u; the two columns it changes are sums of two
    rounded products, |Delta|_F <= sqrt(6) gamma_2 (1 + e) |R|: so the computed
    rotation's error e = |R^ - R|_F grows by at most 9u (1 + e) per rotation,
    e <= 9.001 K_R u after K_R of them.  A translation by d adds e |d| +
    u (1 + e) |d| and a rounding u |p| of the sum, with |p| <= P = arm_size
    (kr6gen.kernels.arm_size: every translation's |d|, a prismatic joint's
    largest |q|, summed) at every stage, for q within the joint limits (the
    residuals are taken there: a converged Newton case's solution lies inside
    them by 1% of each range).  So |p^ - p| <= P u (9.001 K_R + 1.001
    + 1.001 K_T) <= 12 K u P for K = K_R + K_T >= 1 factors.  The residual's own
    evaluation, sqrt of a sum of squared differences, adds a relative 4u that the
    tolerances' factor 1.01 covers."""
    return 12.0 * len(model.chain) * U53 * arm_size(model)


def chain_table(model) -> list[tuple[int, int, int, int, float]]:
    """The chain as the runner's FK reads it: (kind 0 rotation / 1 translation,
    axis 0 x / 1 y / 2 z, joint index or -1 for a constant, sign, value: rad or m,
    0 for a joint), factor by factor from the base frame."""
    rows = []
    for f in model.chain:
        kind = 0 if f.kind[0] == "R" else 1
        axis = "xyz".index(f.kind[1])
        if f.joint is None:
            rows.append((kind, axis, -1, 1, float(f.value)))
        else:
            rows.append((kind, axis, int(f.joint), int(f.sign), 0.0))
    return rows


def joint_step(model) -> np.ndarray:
    """A few degrees, or millimetres for a prismatic joint: 2 deg and 2 mm, at most
    a twentieth of the joint's range (the Newton cases' warm starts)."""
    out = []
    for j in model.joints:
        step = math.radians(2.0) if j.revolute else 2e-3
        out.append(min(step, (j.upper - j.lower) / 20.0))
    return np.array(out)


# --------------------------------------------------------------------------
# mpmath evaluation of SymPy expressions

_IN, _CONST, _FLOAT, _ADD, _MUL, _POW, _SQRT, _RSQRT, _SIN, _COS, _ATAN2, _SIGN = range(12)
_RND = mpmath.libmp.round_nearest


class _Program:
    """SymPy expressions compiled once into a list of operations on mpmath's raw
    numbers (mpmath.libmp), evaluated at any precision: each operation correctly
    rounded to the working precision (a product of several factors rounded after
    each factor, a sum of several terms once), as mpmath's fprod and fsum do.
    Assignments (symbol, expression) are evaluated in order before the outputs and
    may be read by later expressions; every other symbol is an input."""

    def __init__(self, assigns, outputs, inputs: dict):
        self.ops: list = []
        self.slot: dict = {}
        self.inputs = inputs  # symbol -> (array name, index)
        self._consts: dict = {}
        for sym, e in assigns:
            self.slot[sym] = self._compile(e)
        self.outs = [self._compile(e) for e in outputs]

    def _add(self, op) -> int:
        self.ops.append(op)
        return len(self.ops) - 1

    def _compile(self, e) -> int:
        try:
            return self.slot[e]
        except KeyError:
            pass
        if e.is_Symbol:
            if e not in self.inputs:
                raise ValueError(f"golden: {e} is neither an input nor defined before its use")
            i = self._add((_IN, self.inputs[e]))
        elif e.is_Float:
            i = self._add((_FLOAT, e._mpf_))  # the exact binary value
        elif e.is_Rational:
            i = self._add((_CONST, (int(e.p), int(e.q))))
        elif e.is_Add:
            i = self._add((_ADD, [self._compile(a) for a in e.args]))
        elif e.is_Mul:
            i = self._add((_MUL, [self._compile(a) for a in e.args]))
        elif e.is_Pow:
            b, x = e.args
            if x.is_Integer:
                i = self._add((_POW, (self._compile(b), int(x))))
            elif x == sp.Rational(1, 2):
                i = self._add((_SQRT, self._compile(b)))
            elif x == -sp.Rational(1, 2):
                i = self._add((_RSQRT, self._compile(b)))
            else:
                raise ValueError(f"golden: unsupported power {e}")
        elif e.func == sp.sin:
            i = self._add((_SIN, self._compile(e.args[0])))
        elif e.func == sp.cos:
            i = self._add((_COS, self._compile(e.args[0])))
        elif e.func == sp.atan2:
            i = self._add((_ATAN2, (self._compile(e.args[0]), self._compile(e.args[1]))))
        elif e.func == sp.sign:  # the drives' Coulomb friction
            i = self._add((_SIGN, self._compile(e.args[0])))
        else:
            raise ValueError(f"golden: no mpmath evaluation for {e.func}")
        self.slot[e] = i
        return i

    def consts(self, prec: int) -> dict:
        """The constants rounded to prec bits, computed once per precision."""
        L = mpmath.libmp
        if prec not in self._consts:
            self._consts[prec] = {
                k: (L.from_rational(a[0], a[1], prec, _RND) if code == _CONST
                    else L.mpf_pos(a, prec, _RND))
                for k, (code, a) in enumerate(self.ops) if code in (_CONST, _FLOAT)}
        return self._consts[prec]

    def run(self, values: dict, dps: int) -> list:
        """values: {array name: sequence of floats or mpf}; the outputs as mpf."""
        L = mpmath.libmp
        with mpmath.workdps(dps):
            prec = mpmath.mp.prec
            consts = self.consts(prec)
            v: list = [None] * len(self.ops)
            for k, (code, a) in enumerate(self.ops):
                if code == _ADD:
                    v[k] = L.mpf_sum([v[j] for j in a], prec, _RND)
                elif code == _MUL:
                    r = v[a[0]]
                    for j in a[1:]:
                        r = L.mpf_mul(r, v[j], prec, _RND)
                    v[k] = r
                elif code == _IN:
                    x = values[a[0]][a[1]]
                    v[k] = (L.mpf_pos(x._mpf_, prec, _RND) if isinstance(x, mpmath.mpf)
                            else L.mpf_pos(L.from_float(float(x)), prec, _RND))
                elif code in (_CONST, _FLOAT):
                    v[k] = consts[k]
                elif code == _POW:
                    v[k] = L.mpf_pow_int(v[a[0]], a[1], prec, _RND)
                elif code == _SQRT:
                    v[k] = L.mpf_sqrt(v[a], prec, _RND)
                elif code == _RSQRT:
                    v[k] = L.mpf_div(L.fone, L.mpf_sqrt(v[a], prec, _RND), prec, _RND)
                elif code == _SIN:
                    v[k] = L.mpf_sin(v[a], prec, _RND)
                elif code == _COS:
                    v[k] = L.mpf_cos(v[a], prec, _RND)
                elif code == _SIGN:
                    v[k] = L.from_int(L.mpf_sign(v[a]))
                else:  # _ATAN2
                    v[k] = L.mpf_atan2(v[a[0]], v[a[1]], prec, _RND)
            return [mpmath.mpf(v[j]) for j in self.outs]


_ARRAY_NAME = re.compile(r"(\w+)\[(\d+)\]")


class SpecRef:
    """High-precision reference of one expression spec (outputs, names, prologue and
    the named intermediates defs), compiled once (_Program)."""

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
        self.prologue = [(self.by_name[n], sp.sympify(e)) for n, e in pro if n in self.by_name]
        self.program = _Program(self.prologue + self.defs, self.exprs, self.inputs)

    def eval(self, values: dict, dps: int = DPS) -> list:
        """values: {array name: sequence of floats or mpf}; returns mpf outputs."""
        return self.program.run(values, dps)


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
    payload: bool = False  # takes the runtime payload after its (q, qd, qdd) prefix

    @property
    def n_joint_inputs(self) -> int:
        return len(self.inputs) - self.payload


@dataclass
class Case:
    what: str
    fields: dict = field(default_factory=dict)


def _mp_list(xs):
    return [mpmath.mpf(float(x)) for x in xs]


def _rows_of(flat, n: int) -> list[list]:
    """A 3 x n row-major list as rows."""
    return [list(flat[n * i:n * i + n]) for i in range(3)]


def regular_solution(J: mpmath.matrix, v: mpmath.matrix) -> mpmath.matrix:
    """The joint velocities' regular solution of J x = v for a 3 x n J, as the
    kernels define it (kr6gen.derive.linalg): J^-1 v for n = 3, the minimum-norm
    J^T (J J^T)^-1 v for n > 3, the least-squares (J^T J)^-1 J^T v for n < 3;
    exact solves at the working precision (mpmath's lu_solve)."""
    n = J.cols
    if n == 3:
        return mpmath.lu_solve(J, v)
    if n > 3:
        return J.T * mpmath.lu_solve(J * J.T, v)
    return mpmath.lu_solve(J.T * J, J.T * v)


class Golden:
    def __init__(self, ks: KernelSet):
        self.ks = ks
        self.m = ks.model
        self.n = ks.model.n
        self.geo = ks.geometry
        self.k = {k.name: k for k in ks.kernels}
        self.refs = {k.name: SpecRef(k.spec) for k in ks.kernels if k.spec is not None}
        self.worst_guard = 0.0  # worst (reference error / tolerance) seen
        self.fk_err = fk_table_error(self.m)
        self.notes: list[str] = []  # what the header says about left-out cases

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

    # -- configurations -----------------------------------------------------------
    def measure_mp(self, q, dps: int = SEARCH_DPS):
        """The kernels' lower bound on sigma_min(J) at q (damping.bound_mp), from the
        Jacobian's spec at `dps` digits."""
        J = self.refs["jacobian"].eval({"q": q}, dps)
        with mpmath.workdps(dps):
            return damping.bound_mp(_rows_of(J, self.n))

    @cached_property
    def near_singular(self) -> list[np.ndarray]:
        """Float32 configurations where the kernels' bound on sigma_min(J) is smallest
        over the joint ranges (cases.near_singular's search), each inside the limits."""
        found = cases.near_singular(self.m, self.measure_mp, count=N_NEAR)
        return [self.inside(q) for q, _ in found]

    def special_configs(self) -> np.ndarray:
        """The configurations every expression kernel is checked at besides the
        samples: the 3R shape's singular postures (when the chain has it), the
        near-singular configurations of the search, the range ends."""
        rows = [cases.singular_configs(self.m, self.geo)]
        rows += [np.array(self.near_singular).reshape(-1, self.n)]
        rows += [np.array([self.inside(r) for r in cases.range_ends(self.m)])]
        return np.vstack(rows)

    def expr_inputs(self):
        """The vectors of every expression kernel: q, qd, qdd (and the runtime
        payload, for a model with [payload_range]: its samples (the heaviest and the
        lightest at the com box's corners, then random ones), rounded to float32),
        all float32 numbers."""
        m = self.m
        q = f32(np.vstack([cases.joint_samples(m, N_RANDOM), self.special_configs()]))
        qd, qdd = cases.velocity_samples(m, q.shape[0])
        pool = {"q": q}
        if any(_takes_payload(k) for k in self.ks.kernels):
            pool["payload"] = f32(m.payload_range.samples(q.shape[0]))
        qd, qdd = self.tame(pool, f32(qd), f32(qdd),
                            [k.block for k in self.ks.kernels if k.block is not None])
        return {**pool, "qd": qd, "qdd": qdd}

    def tame(self, pool, qd, qdd, blocks):
        """(qd, qdd), each sample scaled by a power of 2 (exact in float32, and still
        inside the domain) until no block's float32 values may overflow there
        (Evaluator.peak below FLT_MAX): the header states no bound where the domain
        overflows a type (a speed limit of 1e20 deg/s with a 1e6 kg link), and a
        golden vector has to be one both variants can compute."""
        v = VARIANTS["f32"]
        q = pool["q"]
        qd, qdd = qd.copy(), qdd.copy()
        for _ in range(64):
            env = {f"{a}[{i}]": x[:, i] for a, x in (("q", q), ("qd", qd), ("qdd", qdd))
                   for i in range(self.n)}
            if "payload" in pool:
                env.update({f"payload[{i}]": pool["payload"][:, i] for i in range(10)})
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

    # -- expression kernels ---------------------------------------------------
    def expr_kernels(self, pool) -> list[ExprKernel]:
        out = []
        N = pool["q"].shape[0]
        for k in self.ks.kernels:
            if k.block is None:
                continue
            ins = [a.name for a in k.args if not a.out]
            pl = _takes_payload(k)
            joint_ins = ins[:-1] if pl else ins
            if joint_ins != ["q", "qd", "qdd"][: len(joint_ins)] or (pl and ins[-1] != "payload"):
                raise ValueError(f"golden: expression kernel {k.name} takes {ins}; the C runner "
                                 "calls expression kernels with a prefix of (q, qd, qdd), "
                                 "then the payload if they take one")
            oarg = next(a for a in k.args if a.out)
            env = {f"{a}[{i}]": pool[a][:, i] for a in ins
                   for i in range(pool[a].shape[1])}
            targets = [t for t, _ in k.block.outputs]
            tol = {}
            bounds = {}
            for vn in VARIANT_ORDER:
                v = VARIANTS[vn]
                res = _evaluator(v, {kk: vv.astype(v.np_dtype) for kk, vv in env.items()}) \
                    .block(k.block)
                bounds[vn] = np.stack([np.broadcast_to(np.asarray(res[t][1], float), (N,))
                                       for t in targets], axis=1)
            exp = np.empty((N, oarg.size))
            diffs, refs = [], []
            for s in range(N):
                ref, d = self.ref2(k.name, {a: pool[a][s] for a in ins})
                exp[s] = [float(x) for x in ref]
                diffs.append(d)
                refs.append(ref)
            rounding = printed_rounding(exp, refs)
            for vn in VARIANT_ORDER:
                tol[vn] = 1.01 * (bounds[vn] + rounding)
            for s in range(N):
                self.guard(k.name, diffs[s], [tol[vn][s] for vn in VARIANT_ORDER])
            exp_order = [t for t, _ in k.spec.outs]
            assert exp_order == targets, (k.name, exp_order, targets)
            out.append(ExprKernel(k.name, ins, oarg.size, targets, exp, tol, k.brief, pl))
        return out

    # -- geometry helpers -----------------------------------------------------
    def fk_mp(self, q, dps: int = DPS) -> list:
        return self.refs["fk_position"].eval({"q": q}, dps)

    def jac_mp(self, q, dps: int = DPS) -> mpmath.matrix:
        """The position Jacobian at q, a 3 x n mpmath matrix at `dps` digits."""
        J = self.refs["jacobian"].eval({"q": q}, dps)
        with mpmath.workdps(dps):
            return mpmath.matrix(_rows_of(J, self.n))

    def jac_np(self, q) -> np.ndarray:
        return np.array([float(x) for x in self.refs["jacobian"].eval({"q": q})]) \
            .reshape(3, self.n)

    def sigma_kernel(self, J: np.ndarray) -> float:
        """The float kernels' lower bound on sigma_min(J) (kr6gen.verify.damping: n = 3
        |det J| / |adj J|_F, else sqrt(det G / |adj G|_F)), whose falling below sigma_d
        makes them damp; from an SVD at 30 digits: the same bits on every machine."""
        return damping.sigma_bound(J, "f64", exact=True)

    def inside(self, q) -> np.ndarray:
        """q clamped into the joint limits (float32 values; a limit that float32 does
        not hold is replaced by the nearest float32 value inside it)."""
        q = f32(np.clip(np.asarray(q, dtype=float), self.m.lower, self.m.upper))
        lo, hi = self.m.lower, self.m.upper
        for i in range(self.n):
            if q[i] < lo[i]:
                q[i] = float(np.nextafter(np.float32(q[i]), np.float32(np.inf)))
            elif q[i] > hi[i]:
                q[i] = float(np.nextafter(np.float32(q[i]), np.float32(-np.inf)))
        return q

    def q_at(self, *fractions) -> np.ndarray:
        """Joint positions at fractions of each joint's range (float32 values); one
        fraction per joint, the last repeated for the joints beyond those given."""
        lo, hi = self.m.lower, self.m.upper
        fr = list(fractions) + [fractions[-1]] * (self.n - len(fractions))
        return self.inside([lo[i] + fr[i] * (hi[i] - lo[i]) for i in range(self.n)])

    def index(self, i: int) -> int:
        """Joint index i, or the last joint's for a chain of fewer joints."""
        return min(i, self.n - 1)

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
        """The closed form in mpmath (regular targets; kr6gen.verify.ik_exact), wrapped
        as the kernel wraps: q (mpf) and the BASE_AXIS and LIMITS flags."""
        with mpmath.workdps(DPS):
            # on the base axis the kernel keeps q_prev's q1, clamped into its limits
            keep = mpmath.mpf(min(max(float(q_prev[0]), self.m.lower[0]), self.m.upper[0]))
            r = law_of_cosines_mp(_mp_list(p), self.geo, branch, DPS, base_angle=keep)
            assert r is not None and abs(r.c2) < 1, p
            flags = STATUS_VALUE["BASE_AXIS"] if r.base_axis else 0
            lo, hi = self.m.lower, self.m.upper
            mid = 0.5 * (lo + hi)
            q0, o0 = self.wrap_mp(r.q[0], mpmath.mpf(float(q_prev[0])), lo[0], hi[0])
            q1, o1 = self.wrap_mp(r.q[1], mpmath.mpf(mid[1]), lo[1], hi[1])
            q2, o2 = self.wrap_mp(r.q[2], mpmath.mpf(mid[2]), lo[2], hi[2])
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
                res_tol=[self.residual_tol(te, VARIANTS[v]) for v in VARIANT_ORDER],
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
                res_tol=[self.residual_tol(te, VARIANTS[v]) for v in VARIANT_ORDER],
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
                tol = [self.residual_tol(tb, VARIANTS[v]) + VARIANTS[v].u * norm(p)
                       for v in VARIANT_ORDER]
                st = BND | lim
                out.append(Case(f"boundary: {name} arm at {where} (q1 = {float(q[0]):.6g}"
                                f"{', outside the q3 limits' if lim else ''})", dict(
                    p=[p, list(f32(p))], q_prev=qp, branch=b, status=[st, st], mode=1,
                    q=[0.0] * 3, ang_tol=[0, 0], res_tol=tol, poison=[0, 0, 0])))
                taken += 1
                q1_seen.add(float(q[0]))
        return out

    def residual_tol(self, t, v) -> float:
        """Tolerance [m] of the runner's FK residual of the IK's solution (angles t) of
        an exact target: the kernel's first-order residual bound
        (kr6gen.verify.ik_error) plus the rounding of the runner's FK in double
        (fk_table_error), times 1.01."""
        return 1.01 * (ik_error(self.geo, t, v).residual + self.fk_err)

    # -- Newton -------------------------------------------------------------------
    def newton_step_cap(self, dq):
        """The kernel's cap on a step (templates/ik_newton.c.j2): no revolute joint
        moves more than max_step, no prismatic one more than max_step_m."""
        ns = self.m.newton
        lim = [ns.max_step if j.revolute else ns.max_step_m for j in self.m.joints]
        m = max(abs(d) / mpmath.mpf(x) for d, x in zip(dq, lim))
        return 1 / m if m > 1 else mpmath.mpf(1)

    def newton_mp(self, target, q0, dps: int = 30, steps: int = 60):
        """The kernel's iteration in exact arithmetic (to `dps` digits) where J stays
        regular: x <- x - a J^+(x) f(x), f = p(x) - target, J^+ f the regular
        solution (regular_solution), a the step cap, until the step is below
        10^(8 - dps). Returns (x, |f| at each iterate, the first before any
        step, the smallest sigma bound of J met at an iterate), or None when
        `steps` steps do not converge."""
        with mpmath.workdps(dps):
            x = _mp_list(q0)
            t = _mp_list(target)
            path = []
            lowest = mpmath.inf
            for _ in range(steps):
                p = self.fk_mp(x, dps)
                f = mpmath.matrix([p[i] - t[i] for i in range(3)])
                J = self.jac_mp(x, dps)
                lowest = min(lowest, damping.bound_mp(J))
                path.append(mpmath.norm(f))
                dq = regular_solution(J, f)
                a = self.newton_step_cap(dq)
                x = [x[i] - a * dq[i] for i in range(self.n)]
                if mpmath.norm(dq) * a < mpmath.mpf(10) ** (8 - dps):
                    break
            else:
                return None
            p = self.fk_mp(x, dps)
            path.append(mpmath.norm(mpmath.matrix([p[i] - t[i] for i in range(3)])))
            return x, path, lowest

    def fk_bound(self, q, v) -> float:
        """B_FK: the 2-norm of the running bound of the fk_position block in variant v
        at q: how far the kernel's own residual can be from the exact one."""
        env = {f"q[{i}]": np.asarray([q[i]], v.np_dtype) for i in range(self.n)}
        b = _evaluator(v, env).block(self.k["fk_position"].block)
        return math.sqrt(sum(float(np.max(b[f"p[{i}]"][1])) ** 2 for i in range(3)))

    def newton_cases(self) -> list[Case]:
        """Warm starts a few degrees (mm) from a configuration q within the limits,
        the target the FK of q: converged, the residual within its tolerance and, where
        the solution is locally unique (n <= 3, J of full rank), the angles too;
        targets out of the arm's reach even outside its limits (cases.far_targets;
        for the 3R shape also 1% outside its reach): not converged; non-finite
        inputs."""
        m, n = self.m, self.n
        ns = m.newton
        # tol argument: the header's recommended IK_NEWTON_TOL of each variant
        tol_arg = [newton_tol(m, VARIANTS[v]) for v in VARIANT_ORDER]
        tol_arg = [t if v == "f64" else float(f32(t)) for t, v in zip(tol_arg, VARIANT_ORDER)]
        sd = ns.sigma_damping
        lo, hi = m.lower, m.upper
        width = hi - lo
        step = joint_step(m)
        out = []
        rng = np.random.default_rng(5)
        for q in f32(cases.joint_samples(m, 400, seed=13)):
            if len(out) >= 10:
                break
            # q well inside its limits (5% of each range), J regular there (2 sigma_d)
            if not (np.all(q >= lo + 0.05 * width) and np.all(q <= hi - 0.05 * width)):
                continue
            if not self.measure_mp(q) >= 2 * sd:
                continue
            p = self.fk_mp(q)
            # one float32 target for both (n >= 3); for n < 3 the double nearest p in
            # f64, whose target then lies on the reachable surface to within 2^-53 |p|
            targets = [f32([float(x) for x in p])] * 2
            if n < 3:
                targets[0] = np.array([float(x) for x in p])
            q0 = self.inside(q + step * rng.choice([-1.0, 1.0], size=n))
            sols, ok = [], True
            for vi, vn in enumerate(VARIANT_ORDER):
                if vi == 1 and n >= 3:
                    sols.append(sols[0])
                    continue
                r = self.newton_mp(targets[vi], q0)
                if r is None:
                    ok = False
                    break
                x, path, lowest = r
                xs = np.array([float(a) for a in x])
                # regular all the way (the kernel's dls_ does not damp: bound >= sigma_d,
                # with half of it to spare), converged well within max_iter, and the
                # solution inside its limits by 1% of each range (the float iterations
                # end within rounding of it: no LIMITS flag can depend on that)
                inside = np.all(xs >= lo + 0.01 * width) and np.all(xs <= hi - 0.01 * width)
                fast = next((i for i, r_ in enumerate(path) if r_ <= tol_arg[vi] / 4),
                            None)
                if not (lowest >= 1.5 * sd and inside and fast is not None
                        and fast <= ns.max_iterations // 2):
                    ok = False
                    break
                dist = float(path[-1])  # |p(x) - target|: 0 unless n < 3
                sols.append((xs, dist))
            if not ok:
                continue
            res_tol, ang_tol, qe = [], [], []
            for vi, vn in enumerate(VARIANT_ORDER):
                v = VARIANTS[vn]
                xs, dist = sols[vi]
                bfk = self.fk_bound(xs, v)
                if n < 3 and not dist + bfk <= 0.5 * tol_arg[vi]:
                    ok = False  # the kernel's stopping rule might not be met near x
                    break
                # on success the kernel's computed |f| <= tol, so the exact residual is
                # within tol + B_FK; the runner's FK adds its own rounding
                rt = 1.01 * (tol_arg[vi] + bfk + self.fk_err)
                res_tol.append(rt)
                qe.append(list(xs))
                if n <= 3:
                    # locally unique: |p(q) - p(x)| <= rt + dist moves q by at most
                    # (rt + dist) / sigma_min(J(x)) to first order, doubled for the second
                    ang_tol.append(2 * (rt + dist) / sigma_min(self.jac_np(xs)))
                else:
                    ang_tol.append(0.0)
            if not ok:
                continue
            what = ("warm start a few deg/mm off: converges" if n <= 3 else
                    "warm start a few deg/mm off: converges (redundant: residual only)")
            out.append(Case(what, dict(
                target=targets, q_init=q0, tol=tol_arg, max_iter=ns.max_iterations,
                status=[0, 0], mode=0 if n <= 3 else 4, q=qe, ang_tol=ang_tol,
                res_tol=res_tol, res_min=0.0, poison=[0, 0, 0])))
        if not out:
            self.notes.append("no converging Newton case: no sample of the limits is regular "
                              "(sigma bound >= 2 sigma_d) with its solution inside the limits")
        zero = [[0.0] * n] * 2
        NC = [STATUS_VALUE["E_NOT_CONVERGED"]] * 2
        # far from every position the chain reaches, even outside its limits (the
        # iteration is unconstrained): cases.far_targets, each at least `dist` away
        far = cases.far_targets(m)
        for (t, dist), frac in zip(far, (0.5, 0.3)):
            target = f32(t)
            out.append(Case("target out of the arm's reach: not converged, finite", dict(
                target=[target, target], q_init=self.q_at(frac), tol=tol_arg,
                max_iter=ns.max_iterations, status=NC, mode=1, q=zero, ang_tol=[0, 0],
                res_tol=[0, 0], res_min=0.99 * dist, poison=[0, 0, 0])))
        if not far:
            self.notes.append("no unreachable Newton target: the prismatic joints' axes turn "
                              "with the joints or span every direction, so every position is "
                              "reachable with the joints outside their limits")
        if self.geo is not None:
            g = self.geo
            # 1% outside the reach, in the arm plane of q1: the distance to the
            # workspace is 0.01 reach, so no iterate can get closer than that
            for f, el in ((0.6, 0.3), (0.2, 1.1)):
                q1 = float(self.q_at(f, 0.5, 0.5)[0])
                d = np.array([math.cos(q1) * math.cos(el), math.sin(q1) * math.cos(el),
                              math.sin(el)])
                target = f32(self.shoulder(q1) + 1.01 * g.reach * d)
                q0 = f32([q1, el - g.alpha + 0.1, -g.beta - 0.3])
                out.append(Case("target 1% outside the reach: not converged, finite", dict(
                    target=[target, target], q_init=q0, tol=tol_arg,
                    max_iter=ns.max_iterations, status=NC, mode=1, q=zero, ang_tol=[0, 0],
                    res_tol=[0, 0], res_min=0.99 * 0.01 * g.reach, poison=[0, 0, 0])))
        q0 = self.q_at(0.5)
        target = f32([float(x) for x in self.fk_mp(self.q_at(0.4, 0.6, 0.3))])
        # a non-finite q_init cannot be the fallback: q = 0
        for poison, what, mode in (([1, 1, NAN], "target[1] = NaN", 2),
                                   ([2, 0, PINF], "q_init[0] = +Inf: q = 0", 3)):
            out.append(Case(f"non-finite input: {what}", dict(
                target=[target, target], q_init=q0, tol=tol_arg, max_iter=ns.max_iterations,
                status=[STATUS_VALUE["E_INPUT"]] * 2, mode=mode, q=zero, ang_tol=[0, 0],
                res_tol=[0, 0], res_min=0.0, poison=poison)))
        return out

    # -- forward dynamics -------------------------------------------------------
    def fd_cases(self) -> list[Case]:
        m, n = self.m, self.n
        db = self.k["forward_dynamics"].blocks["db"]
        ldl = self.k["forward_dynamics"].blocks["ldl"]
        extra = self.one_of_each_singularity() if self.geo is not None else []
        extra = [*extra, *self.near_singular[:1], *(self.inside(r) for r in cases.range_ends(m)[:2])]
        q = f32(np.vstack([cases.joint_samples(m, 12, seed=17), *extra]))
        qd, qdd = cases.velocity_samples(m, q.shape[0], seed=19)
        qd, qdd = self.tame({"q": q}, f32(qd), f32(qdd), [
            k.block for k in self.ks.kernels if k.name in ("inverse_dynamics", "coriolis")])
        S = q.shape[0]
        taus, exps, roundings = [], [], []
        for s in range(S):
            tau = f32([float(x) for x in self.ref("inverse_dynamics",
                                                  {"q": q[s], "qd": qd[s], "qdd": qdd[s]})])
            with mpmath.workdps(DPS):
                Dl = self.ref("mass_matrix", {"q": q[s]})
                D = mpmath.matrix([Dl[n * i:n * i + n] for i in range(n)])
                # h + c (+ the drives' friction): the inverse dynamics at qdd = 0
                hc = self.ref("inverse_dynamics", {"q": q[s], "qd": qd[s], "qdd": [0.0] * n})
                b = mpmath.matrix([mpmath.mpf(float(tau[i])) - hc[i] for i in range(n)])
                x = mpmath.lu_solve(D, b)
                exp = [float(x[i]) for i in range(n)]
                rounding = printed_rounding(exp, [x[i] for i in range(n)])
                Dinv = D ** -1
                Dinv = [[float(abs(Dinv[i, k])) for k in range(n)] for i in range(n)]
            # the round trip: FD(ID(qdd)) = qdd + D^-1 dtau exactly, dtau the float32
            # rounding of tau (|dtau_i| <= 2^-24 |tau_i| (1 + 2^-23), from 50 digits
            # through double); exp's own rounding u |exp|; 1.01 for evaluating it
            dtau = [(2.0 ** -24 + 2.0 ** -46) * abs(float(t)) for t in tau]
            for i in range(n):
                lim = 1.01 * (math.fsum(Dinv[i][k] * dtau[k] for k in range(n)) + rounding[i])
                assert abs(exp[i] - qdd[s][i]) <= lim, (exp, qdd[s], lim)
            taus.append(tau)
            exps.append(exp)
            roundings.append(rounding)
        taus = np.array(taus)
        # the bounds of every case at once: the db block, then the kernel's own solve
        bnd = {}
        for vn in VARIANT_ORDER:
            v = VARIANTS[vn]
            env = {**{f"q[{i}]": q[:, i] for i in range(n)},
                   **{f"qd[{i}]": qd[:, i] for i in range(n)},
                   **{f"tau[{i}]": taus[:, i] for i in range(n)}}
            ev = _evaluator(v, {kk: vv.astype(v.np_dtype) for kk, vv in env.items()})
            for t, val in ev.block(db).items():
                ev.env[t] = val
            r2 = ev.block(ldl)
            bnd[vn] = np.stack([np.broadcast_to(np.asarray(r2[f"qdd[{i}]"][1], float), (S,))
                                for i in range(n)], axis=1)
        out = []
        for s in range(S):
            tol = [list(1.01 * (bnd[vn][s] + roundings[s])) for vn in VARIANT_ORDER]
            out.append(Case("round trip tau = ID(q, qd, qdd)", dict(
                q=q[s], qd=qd[s], tau=taus[s], status=[0, 0], mode=0, qdd=exps[s], tol=tol,
                poison=[0, 0, 0])))
        zero = [0.0] * n
        for poison, what in (([3, self.index(1), NAN], f"tau[{self.index(1)}] = NaN"),
                             ([1, self.index(2), PINF], f"q[{self.index(2)}] = +Inf"),
                             ([2, 0, MINF], "qd[0] = -Inf")):
            out.append(Case(f"non-finite input: {what}", dict(
                q=q[0], qd=qd[0], tau=[float(i + 1) for i in range(n)],
                status=[STATUS_VALUE["E_INPUT"]] * 2, mode=1, qdd=zero, tol=[zero, zero],
                poison=poison)))
        return out

    # -- joint velocity ---------------------------------------------------------
    def jv_cases(self) -> list[Case]:
        m, n, ns = self.m, self.n, self.m.newton
        jac = self.k["joint_velocity"].blocks["jac"]
        regular = dls_regular_block(n, [f"qd[{i}]" for i in range(n)])
        rng = np.random.default_rng(29)
        out = []
        zero = [0.0] * n
        picked = []
        for q in f32(cases.joint_samples(m, 100, seed=23)):
            J = self.jac_np(q)
            if self.sigma_kernel(J) < 1.5 * ns.sigma_damping:
                continue
            v = f32(rng.uniform(-1.0, 1.0, size=3))
            with mpmath.workdps(DPS):
                x = regular_solution(self.jac_mp(q), mpmath.matrix(_mp_list(v)))
                exp = [float(x[i]) for i in range(n)]
                rounding = printed_rounding(exp, [x[i] for i in range(n)])
            picked.append((q, v, exp, rounding))
            if len(picked) >= 10:
                break
        # the bounds of every case at once: the J block, then the regular solve
        bnd = {}
        if picked:
            qs = np.array([c[0] for c in picked])
            vs = np.array([c[1] for c in picked])
            for vn in VARIANT_ORDER:
                var = VARIANTS[vn]
                env = {**{f"q[{i}]": qs[:, i] for i in range(n)},
                       **{f"v[{i}]": vs[:, i] for i in range(3)}}
                ev = _evaluator(var, {kk: vv.astype(var.np_dtype) for kk, vv in env.items()})
                for t, val in ev.block(jac).items():
                    ev.env[t] = val
                r = ev.block(regular)
                bnd[vn] = np.stack([np.broadcast_to(np.asarray(r[f"qd[{i}]"][1], float),
                                                    (len(picked),)) for i in range(n)], axis=1)
        what = ("regular J: J qd = v" if n == 3 else
                "regular J: minimum-norm J qd = v" if n > 3 else
                "regular J: least-squares J qd = v")
        for s, (q, v, exp, rounding) in enumerate(picked):
            tol = [list(1.01 * (bnd[vn][s] + rounding)) for vn in VARIANT_ORDER]
            out.append(Case(what, dict(
                q=q, v=v, status=[0, 0], mode=0, qd=exp, tol=tol, norm_max=0.0,
                poison=[0, 0, 0])))
        # near-singular J: the damped least-squares solution minimises |J qd - v|^2 +
        # lambda^2 |qd|^2, so |qd| <= |v| / (2 lambda) <= |v| / lambda_max while
        # lambda >= lambda_max / 2 (sigma / sigma_d <= 0.86; here sigma < 0.5 sigma_d)
        DMP = STATUS_VALUE["DAMPED"]
        named = []
        if self.geo is not None:
            named = list(zip(self.one_of_each_singularity(),
                             ("stretched", "folded", "wrist centre on the base axis")))
        named += [(q, "the search's smallest sigma bound") for q in self.near_singular]
        damped, lowest = 0, math.inf
        for q, what in named:
            q = f32(q)
            v = f32([0.3, -0.2, 0.1])
            sig = self.sigma_kernel(self.jac_np(q))
            lowest = min(lowest, sig)
            if not sig < 0.5 * ns.sigma_damping:
                # too far from singular for the bound below (the model's limits keep
                # the arm away from its singularities, or q's float32 rounding did)
                continue
            damped += 1
            out.append(Case(f"singular J ({what}): damped, bounded", dict(
                q=q, v=v, status=[DMP, DMP], mode=1, qd=zero, tol=[zero, zero],
                norm_max=norm(v) / ns.lambda_max, poison=[0, 0, 0])))
        if not damped:
            self.notes.append(
                f"no damped joint-velocity case: the smallest sigma bound the search found, "
                f"{lowest:.4g} m/rad, is not below sigma_d / 2 = {0.5 * ns.sigma_damping:g} m/rad "
                f"(the limits keep J away from singular)")
        for poison, what in (([2, 0, NAN], "v[0] = NaN"),
                             ([1, self.index(1), PINF], f"q[{self.index(1)}] = +Inf")):
            out.append(Case(f"non-finite input: {what}", dict(
                q=self.q_at(0.5, 0.4, 0.6), v=f32([0.3, -0.2, 0.1]),
                status=[STATUS_VALUE["E_INPUT"]] * 2, mode=2, qd=zero,
                tol=[zero, zero], norm_max=0.0, poison=poison)))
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


def _pair(xs, fmt=arr) -> str:
    """A per-variant pair {f64, f32} of arrays."""
    return "{" + fmt(xs[0]) + ", " + fmt(xs[1]) + "}"


def _takes_payload(k) -> bool:
    """A runtime payload kernel (kr6gen.payload_kernels): the runner calls it with its
    (q, qd, qdd) prefix and a payload of the golden pool (KR6G_PAYLOAD_KERNELS)."""
    return any(a.name == "payload" and not a.out for a in k.args)


def render(ks: KernelSet) -> str:
    g = Golden(ks)
    m = ks.model
    n = m.n
    P = m.prefix.upper()
    # the golden header's own names live in kr6gen's namespace (KR6G_, kr6g_),
    # whatever the model's prefix; the kernels are reached through KR6G_FN
    G = "KR6G"
    low = "kr6g"
    pool = g.expr_inputs()
    ek = g.expr_kernels(pool)
    ik = g.ik_cases() if ks.geometry is not None else []
    nw = g.newton_cases()
    fd = g.fd_cases()
    jv = g.jv_cases()
    N = pool["q"].shape[0]
    n_special = N - N_RANDOM
    table = chain_table(m)
    kinds = ["revolute" if j.revolute else "prismatic" for j in m.joints]
    L = []
    w = L.append
    w("/* generated by kr6gen from kr6gen/golden.py; do not edit.")
    w(f" * Robot: {m.name}, {n} joint{'s' if n != 1 else ''} ({', '.join(kinds)}).")
    w(" * Golden vectors for the pure-C tests of c_tests/ (C89).")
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
    special = (["the 3R shape's stretched, folded and base-axis postures"]
               if g.geo is not None else []) + [
        f"the {len(g.near_singular)} where the kernels' bound on sigma_min(J) is smallest (a "
        "deterministic search over the joint ranges)", "the range ends"]
    text = (f"Configurations: {N_RANDOM} joint samples within the limits (seed 20080630), "
            f"then {n_special} special ones from the model itself: " + ", ".join(special)
            + ". Seeds: velocities 7; IK 11, Newton 13 (+5), FD 17/19, joint velocity 23/29.")
    L.extend(textwrap.wrap(text, 82, initial_indent=" * ", subsequent_indent=" * ",
                           break_on_hyphens=False))
    if any(k.name == "ik_pose_newton" for k in ks.kernels) and n != 6:
        g.notes.append("ik_pose_newton: with more than six joints the poses near q_init are "
                       "reached by a manifold of solutions, so no golden angles exist; kr6gen "
                       "check holds its residuals")
    elif any(k.name == "ik_pose_newton" for k in ks.kernels) and \
            not all(j.revolute for j in m.joints):
        g.notes.append("ik_pose_newton: the pose cases' reference FK (kr6gen/ik/opw_golden.py) "
                       "turns revolute joints only; kr6gen check holds this arm's residuals")
    for note in g.notes:
        L.extend(textwrap.wrap(f"Left out: {note}.", 82, initial_indent=" * ",
                               subsequent_indent=" * ", break_on_hyphens=False))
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
    w(f"#define {G}_NJ {n} /* joints */")
    w(f"#define {G}_N {N} /* vectors of every expression kernel */")
    w(f"#define {G}_MAX_OUT {max(e.nout for e in ek)}")
    w("")
    w("/* status codes the golden expectations use: the runner checks the header agrees */")
    w(f"#define {G}_STATUS_CODES(X) \\")
    w(" \\\n".join(f"    X({P}_{name}, {value})" for name, value, _ in STATUS))
    w("")
    w("/* argument sizes (scalars) of every kernel, as the kernels' header declares them */")
    for k in ks.kernels:
        for a in k.args:
            w(f"#define {G}_SIZE_{k.name}_{a.name} {a.size}")
    w("")
    w("/* X(name, number of inputs (a prefix of q, qd, qdd), number of outputs) */")
    w(f"#define {G}_EXPR_KERNELS(X) \\")
    w(" \\\n".join(f"    X({e.name}, {e.n_joint_inputs}, {e.nout})" for e in ek
                    if not e.payload))
    w("")
    pek = [e for e in ek if e.payload]
    w("/* the runtime payload kernels, X as above: each called with its prefix of (q, qd,")
    w(" * qdd), then the payload of the same vector (kr6g_payload, ten parameters in the")
    w(" * order of kr6gen.payload.PARAMETERS) */")
    w(f"#define {G}_PAYLOAD_KERNELS(X)" + "".join(
        f" \\\n    X({e.name}, {e.n_joint_inputs}, {e.nout})" for e in pek))
    w(f"#define {G}_NPAYLOAD 10 /* parameters of a payload */")
    if pek:
        w(f"#define {G}_HAS_PAYLOAD 1")
    w("")
    w(f"/* {G}_SIZES_ONLY defined before the header: its macros alone, without its data")
    w(" * (c_tests/arm/kernels_only.c) */")
    w(f"#ifndef {G}_SIZES_ONLY")
    w("")
    w("/* poison: {argument (1-based, 0 none), index, kind 1 NaN / 2 +Inf / 3 -Inf} */")
    w("")
    w("/* joint kinds: 0 revolute [rad], 1 prismatic [m] */")
    w(f"static const int {low}_joint_kind[{G}_NJ] = "
      + iarr([0 if j.revolute else 1 for j in m.joints]) + ";")
    w("")
    w("/* The chain, for the runner's FK residuals in double (an FK of its own, not the")
    w(" * kernels'): the factors right-multiplied from the base frame, each {kind (0 a")
    w(" * rotation Rx/Ry/Rz, 1 a translation Tx/Ty/Tz), axis (0 x, 1 y, 2 z), joint (its")
    w(" * index, the factor's argument sign * q[joint]; -1 a constant), sign, value (the")
    w(" * constant's angle [rad] or length [m])}. FK_ERROR bounds that FK's rounding [m]")
    w(" * (kr6gen.golden.fk_table_error; included in every residual tolerance). */")
    w("typedef struct {")
    w("    int kind;")
    w("    int axis;")
    w("    int joint;")
    w("    int sign;")
    w("    double value;")
    w(f"}} {low}_factor;")
    w(f"#define {G}_NFACTORS {len(table)}")
    w(f"#define {G}_FK_ERROR ({tol_lit(g.fk_err)})")
    w(f"static const {low}_factor {low}_chain[{G}_NFACTORS] = {{")
    L.extend(_rows(["{" + f"{kd}, {ax}, {jt}, {sg}, {lit(val)}" + "}"
                    for kd, ax, jt, sg, val in table]))
    w("};")
    w("")
    for name in ("q", "qd", "qdd"):
        w(f"static const double {low}_{name}[{G}_N][{G}_NJ] = {{")
        L.extend(_rows([arr(r) for r in pool[name]]))
        w("};")
        w("")
    if pek:
        pr = m.payload_range
        w("/* payloads of [payload_range] (m in [%s, %s] kg, largest central moment <= %s"
          % (lit(pr.mass[0]), lit(pr.mass[1]), lit(pr.inertia_max)))
        w(" * kg m^2): m, m c [kg m], the inertia about the end frame's origin [kg m^2] */")
        w(f"static const double {low}_payload[{G}_N][{G}_NPAYLOAD] = {{")
        L.extend(_rows([arr(r) for r in pool["payload"]]))
        w("};")
        w("")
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

    def table_of(name, fields, rows, doc):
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
        table_of("ik", ["double p[2][3]", "double q_prev[3]", "int branch", "int status[2]",
                        "int mode", "double q[3]", "double ang_tol[2]", "double res_tol[2]",
                        "int poison[3]", "const char *what"], rows,
                 "closed-form IK. p per variant; mode 0 round trip (status, FK residual <= "
                 "res_tol [m], |q - q_exp|_2 <= ang_tol [rad]), 1 status + residual, 2 status + "
                 "q == q_prev exactly, 3 base axis: status, q[0] == q_prev[0], residual, "
                 "|q[1..2] - q_exp[1..2]| <= ang_tol, 4 status and q == 0; res_tol and ang_tol: "
                 "the kernel's first-order error bounds in the variant's arithmetic "
                 "(kr6gen/verify/ik_error.py), plus the runner's FK's in double")
    rows = []
    for c in nw:
        f = c.fields
        rows.append("{" + ", ".join([
            _pair(f["target"]), arr(f["q_init"]), arr(f["tol"]), str(f["max_iter"]),
            iarr(f["status"]), str(f["mode"]), _pair(f["q"]), tarr(f["ang_tol"]),
            tarr(f["res_tol"]), low_lit(f["res_min"]), iarr(f["poison"]), cstr(c.what)]) + "}")
    table_of("newton", ["double target[2][3]", f"double q_init[{G}_NJ]", "double tol[2]",
                        "int max_iter", "int status[2]", "int mode", f"double q[2][{G}_NJ]",
                        "double ang_tol[2]", "double res_tol[2]", "double res_min",
                        "int poison[3]", "const char *what"], rows,
             "Newton IK. target and q per variant; mode 0 converged (status, 1 <= iterations "
             "<= max_iter, residual <= res_tol = 1.01 (tol + |B_FK| + FK_ERROR) in double, "
             "|q - q_exp|_2 <= ang_tol: the solution is locally unique), 4 the same without "
             "the angles (a redundant chain: the solutions near q_init form a manifold), "
             "1 not converged (status, iterations == max_iter, finite q, residual >= res_min), "
             "2 input error (status, q == q_init, iterations == 0), 3 status, "
             "iterations == 0 and q == 0")
    rows = []
    for c in fd:
        f = c.fields
        rows.append("{" + ", ".join([
            arr(f["q"]), arr(f["qd"]), arr(f["tau"]), iarr(f["status"]), str(f["mode"]),
            arr(f["qdd"]), _pair(f["tol"], tarr), iarr(f["poison"]), cstr(c.what)]) + "}")
    table_of("fd", [f"double q[{G}_NJ]", f"double qd[{G}_NJ]", f"double tau[{G}_NJ]",
                    "int status[2]", "int mode", f"double qdd[{G}_NJ]",
                    f"double tol[2][{G}_NJ]", "int poison[3]", "const char *what"], rows,
             "forward dynamics. mode 0: status, |qdd - qdd_exp| <= tol (running bound of the "
             "D, b block and the L diag(d) L^T solve); 1: status, qdd == 0")
    rows = []
    for c in jv:
        f = c.fields
        rows.append("{" + ", ".join([
            arr(f["q"]), arr(f["v"]), iarr(f["status"]), str(f["mode"]), arr(f["qd"]),
            _pair(f["tol"], tarr), tol_lit(f["norm_max"]), iarr(f["poison"]),
            cstr(c.what)]) + "}")
    table_of("jv", [f"double q[{G}_NJ]", "double v[3]", "int status[2]", "int mode",
                    f"double qd[{G}_NJ]", f"double tol[2][{G}_NJ]", "double norm_max",
                    "int poison[3]", "const char *what"], rows,
             "joint velocity. mode 0: status, |qd - J^+ v| <= tol (running bound of the J "
             "block and the regular solve: J^-1 v, n = 3; minimum-norm, n > 3; least squares, "
             "n < 3); 1 damped: status, |qd|_2 <= norm_max; 2: status, qd == 0")
    if any(k.name == "ik_pose_newton" for k in ks.kernels) and n == 6 and \
            all(j.revolute for j in m.joints):
        from .ik import pose_newton_golden

        L.extend(pose_newton_golden.table_lines(ks, [VARIANTS[vn] for vn in VARIANT_ORDER],
                                                g.fk_err, low, G, lit, tarr, iarr, cstr, _rows))
    if "ik_pose_all" in ks.solved:
        from .ik import opw_golden

        L.extend(opw_golden.table_lines(ks, [VARIANTS[vn] for vn in VARIANT_ORDER], g.fk_err,
                                        low, G, lit, tarr, iarr, cstr, _rows))
    w(f"#endif /* {G}_SIZES_ONLY */")
    w(f"#endif /* {G}_GOLDEN_H */")
    return "\n".join(L) + "\n"


def golden_files(ks: KernelSet) -> dict[str, str]:
    """The golden files, relative to generated/."""
    return {f"golden/{ks.model.prefix}_golden.h": render(ks)}
