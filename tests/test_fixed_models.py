"""The fixed-point variant beyond the KR 6: its stated bounds across the accepted sizes,
masses and limits, one joint-angle format, and the domains that broke the C.

Two models made from the built-in file with a few numbers changed, several edge
conditions in each (a derivation costs 10 to 20 s here), only the fixed-point variant
generated and compiled:

  small  7 mm links and L2 = 0, 1e6 kg links and payload, q1 from -100 to 400 deg
         (the angles in Q3.28), q2 and q3 within 2 deg, gravity 5e-324 m/s^2
  big    L1 = L2 = 100 m (the largest length a model may have), a 40 m upper arm and
         a 100 m forearm, 1 g links and payload, q1 from -360 to 360 deg

and domains of the KR 6's own kernels (no new derivation: the fixed variant reads the
limits, speeds and accelerations only through its domain): q3 up to 235 deg (Q3.28,
the joint range that made kr6x_ik read q_prev in the wrong format), q1 up to 500 deg
(Q4.27: beyond what a model file may declare, 8 rad, but a domain may), speeds of
1e-3 and 1e12 deg/s, accelerations of 1e-6 and 1e20 deg/s^2.

Every stated bound is held by kr6gen.fixedpoint.check (what `kr6gen check` runs, here
on fewer random points and corners): each output's error bound and range at random
points, the domain's corners and the singular configurations (exact mpmath
references), the damped joint velocities' maximum near the singular configurations
with v at the corners of its box, the IK's bounds on its sub-domain, the Newton IK's
guarantee.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from kr6gen.fixedpoint import FixedDomain, build_fixed, fixed_files
from kr6gen.fixedpoint.check import check_fixed
from kr6gen.fixedpoint.expr import angle_format
from kr6gen.fixedpoint.verify import FixedLib, call_ik, call_kernel, dls_error_bound, \
    jacobian_f64, jv_damped_points, to_int
from kr6gen.pipeline import build_kernels
from kr6gen.model import builtin_model_path, load_model
from kr6gen.symbolic.ik import branch_of, fk_eq10
from kr6gen.verify.build import build

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Werror"]
# random points per kernel and corners of its domain (besides the singular configurations):
# a tenth of `kr6gen check`'s, the extremes kept
N_CHECK, CORNERS = 20, 16


def _lengths(text: str, **kw) -> str:
    for k, v in kw.items():
        text, n = re.subn(rf"^{k} = {{ value = [0-9.e+-]+,", f"{k} = {{ value = {v},", text,
                          flags=re.M)
        assert n == 1, k
    return text


def _joints(text: str, field: str, values) -> str:
    it = iter(values)
    text, n = re.subn(rf"^{field} = .*$", lambda m: f"{field} = {next(it)}", text, flags=re.M)
    assert n == 3, field
    return text


def _masses(text: str, mass: str, links=("70.0", "25.0", "16.0")) -> str:
    """The central-form links' and the payload's masses (the CAD link keeps its own:
    its inertia about the CAD origin holds its mass)."""
    for old in links:
        assert text.count(f"mass = {old}\n") == 1, old
        text = text.replace(f"mass = {old}\n", f"mass = {mass}\n")
    return text


def _small(t):
    t = _lengths(t, L1=0.00675, L2=0.0, L3=0.0068, L4=0.0067)
    t = _joints(t, "lower_deg", [-100.0, -46.0, 44.0])
    t = _masses(_joints(t, "upper_deg", [400.0, -44.0, 46.0]), "1e6")
    return t.replace("vector = [0.0, 0.0, -9.81]", "vector = [0.0, 0.0, -5e-324]")


def _big(t):
    t = _lengths(t, L1=100.0, L2=100.0, L3=40.0, L4=100.0)
    t = _joints(_joints(t, "lower_deg", [-360.0, -125.0, -66.99034497516537]), "upper_deg",
                [360.0, 65.0, 217.00965502483463])
    return _masses(t, "0.001")


MODELS = {"small": _small, "big": _big}


class Built:
    """One model's kernels, its fixed-point variant and that variant compiled."""

    def __init__(self, ks, src: Path, domain=None):
        self.ks, self.src, self.domain = ks, src, domain
        self.fs = build_fixed(ks, domain)
        lib, ffi = build(src, prefix="kr6", std="c99")
        self.flib = FixedLib(lib, ffi, self.fs)

    def kernel(self, name):
        return next(k for k in self.fs.kernels if k.name == name)


def _generate(ks, d: Path, domain=None) -> Built:
    d.mkdir(parents=True, exist_ok=True)
    for rel, text in fixed_files(ks, domain).items():
        (d / Path(rel).name).write_text(text)
    return Built(ks, d, domain)


_CACHE: dict = {}


@pytest.fixture(scope="module", autouse=True)
def _let_go():
    """The models and domains built here serve this file's tests only: let them go
    (their kernel sets, some hundreds of megabytes each) after the last of them."""
    yield
    _CACHE.clear()


def _built_model(name, tmp_path_factory) -> Built:
    """Each model derived and built once per session."""
    if name not in _CACHE:
        d = tmp_path_factory.mktemp(f"fixed-{name}")
        (d / "model.toml").write_text(MODELS[name](builtin_model_path().read_text()))
        _CACHE[name] = _generate(build_kernels(load_model(d / "model.toml")), d / "fixed")
    return _CACHE[name]


@pytest.fixture(params=list(MODELS))
def built(request, tmp_path_factory):
    return _built_model(request.param, tmp_path_factory)


# -- the KR 6's kernels over other domains ------------------------------------------------

DEG = math.pi / 180


def _domain(model, q=None, qd=None, qdd=None, source="") -> FixedDomain:
    dom = FixedDomain.from_model(model)
    return FixedDomain(q=dom.q if q is None else tuple(q), qd=dom.qd if qd is None else qd,
                       qdd=dom.qdd if qdd is None else qdd, source=source)


def _limits(m, **kw):
    """The model's joint limits [rad], with some replaced: {joint index: (lo, hi)}."""
    q = [(lo, hi) for lo, hi in zip(m.lower, m.upper)]
    for i, lim in kw.items():
        q[int(i[1:])] = lim
    return q


DOMAINS = {
    # q3 up to 235 deg: the angles need Q3.28 (kr6x_ik kept Q2.29 for q_prev and q)
    # (the same domain as tests/test_c_tests_fixed.py's, so one session builds it once)
    "q3 to 235 deg": lambda m: _domain(m, q=_limits(m, q2=(m.lower[2], math.radians(235.0))),
                                       source="the KR 6 with q3 up to 235 deg"),
    # q1 up to 500 deg: Q4.27 (a model file may not declare it: limits stay within 8 rad)
    "q1 to 500 deg": lambda m: _domain(m, q=_limits(m, q0=(m.lower[0], math.radians(500.0))),
                                       source="the KR 6 with q1 up to 500 deg"),
    # 1e-3 deg/s: operands 2^40 apart, pre-rounded into `h[1]_r` (not a C name); q1
    # +-360 deg; accelerations beyond 32 bits leave the inverse and forward dynamics out
    "slow, 1e20 deg/s^2": lambda m: _domain(m, q=_limits(m, q0=(-2 * math.pi, 2 * math.pi)),
                                           qd=(1e-3 * DEG,) * 3, qdd=(1e20 * DEG,) * 3,
                                           source="1e-3 deg/s, 1e20 deg/s^2"),
    # 1e12 deg/s (the fastest a model file may declare is about 1e13): every kernel of qd
    # left out, and with them the solves' static helpers
    "1e12 deg/s, 1e-6 deg/s^2": lambda m: _domain(m, qd=(1e12 * DEG,) * 3, qdd=(1e-6 * DEG,) * 3,
                                                  source="1e12 deg/s, 1e-6 deg/s^2"),
}


def _built_domain(name, ks, tmp_path_factory) -> Built:
    """Each domain of the KR 6's kernels built once per session."""
    if name not in _CACHE:
        _CACHE[name] = _generate(ks, tmp_path_factory.mktemp("fixed-domain"),
                                 DOMAINS[name](ks.model))
    return _CACHE[name]


@pytest.fixture(params=list(DOMAINS))
def domain_built(request, ks, tmp_path_factory):
    return request.param, _built_domain(request.param, ks, tmp_path_factory)


# -- what every model and domain must give ------------------------------------------------------

def _compiles_strictly(src: Path, tmp_path: Path):
    for cc in ("gcc", "clang"):
        if shutil.which(cc) is None:
            continue
        r = subprocess.run([cc, "-O2", *STRICT, "-c", str(src / "kr6.c"), "-o",
                            str(tmp_path / f"{cc}.o")], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr[-3000:]


def _every_stated_bound_holds(b: Built):
    rows, skipped = check_fixed(b.ks, b.src, n=N_CHECK, domain=b.domain, corners=CORNERS)
    bad = [r for r in rows if not r.ok]
    assert not bad, bad
    assert {r.kernel for r in rows} == {k.name for k in b.fs.kernels}
    for name, why in skipped:  # a kernel left out says which and why
        assert why.startswith((f"kernel {name}:", "needs the fixed-point")), (name, why)
    return rows


def _one_angle_format(b: Built):
    fa = angle_format(b.fs.domain.intervals("q"))
    got = {(k.name, a.name): a.f for k in b.fs.kernels for a in k.args
           if a.name in ("q", "q_prev", "q_init") and not (a.out and k.name not in ("ik",
                                                                                 "ik_newton"))}
    assert got and set(got.values()) == {fa}, got
    assert b.fs.sincos.fa == fa
    h = (b.src / "kr6.h").read_text()
    for i in range(3):  # the q_prev and q_init boxes are the joint limits, not a rescaled copy
        for arg in ("Q_PREV", "Q_INIT"):
            if f"#define KR6X_{arg}{i}_MIN" in h:
                for e in ("MIN", "MAX"):
                    want = re.search(rf"#define KR6X_Q{i}_{e} \((-?\d+)\)", h)[1]
                    assert re.search(rf"#define KR6X_{arg}{i}_{e} \({want}\)", h), (arg, i, e)


def test_models_compile_and_every_stated_bound_holds(built, tmp_path):
    _compiles_strictly(built.src, tmp_path)
    _one_angle_format(built)
    _every_stated_bound_holds(built)


def test_domains_compile_and_every_stated_bound_holds(domain_built, tmp_path):
    name, b = domain_built
    _compiles_strictly(b.src, tmp_path)
    _one_angle_format(b)
    _every_stated_bound_holds(b)
    c = (b.src / "kr6.c").read_text()
    assert not re.search(r"int32_t \w+\[\d+\]_r\b", c)  # every temporary is a C identifier
    made = {k.name for k in b.fs.kernels}
    if name.startswith("1e12 deg/s"):
        assert not made & {"coriolis", "inverse_dynamics", "energy", "joint_velocity",
                           "forward_dynamics", "ik_newton"}
        assert "kr6x_recip_" not in c and "kr6x_dls_" not in c  # no unused static helper


# -- bug 1: the angle format of the closed-form IK ----------------------------------------------

@pytest.fixture
def wide_q3(ks, tmp_path_factory):
    return _built_domain("q3 to 235 deg", ks, tmp_path_factory)


def _ik_check(b: Built, q) -> int:
    """kr6x_ik at the exactly represented FK of q (rounded to Q2.29), q_prev = q, the
    branch of q: each angle within the header's bound of the exact closed form at that
    target, on the circle (mpmath, kr6gen.fixedpoint.verify.ik_reference; q lies in the
    sub-domain S), and q1 the representative nearest q_prev[0] (within pi of q1, not a
    turn away). Returns the status."""
    from kr6gen.fixedpoint.ik import S_MIN
    from kr6gen.fixedpoint.verify import circ, ik_reference

    geo = b.ks.geometry
    k = next(k for k in b.ks.kernels if k.name == "ik")
    ik = b.kernel("ik")
    fq = next(a for a in ik.args if a.name == "q_prev").f
    bounds = next(a for a in ik.args if a.out).bounds
    p = to_int(fk_eq10(geo, geo.q_to_t(np.asarray(q, float))), 29)
    br = branch_of(geo, q)
    st, out = call_ik(b.flib, p, to_int(np.asarray(q, float), fq), br)
    got = out * 2.0 ** -fq
    ref, s2 = ik_reference(k, p, br)
    assert s2 >= S_MIN
    for j in range(3):
        assert circ(got[j], ref[j]) <= bounds[j], (q, j, got, bounds)
    assert abs(got[0] - q[0]) < math.pi, (q, got)
    return st


def test_ik_with_a_joint_range_beyond_4_rad(wide_q3):
    """The issue's case: with q3's upper limit at 235 deg the angles are Q3.28 in every
    kernel, kr6x_ik's q_prev and q included; a reachable target at azimuth 2.5 rad comes
    back as q1 = 2.5 with status OK (it came back as -3.78 with LIMITS | CLAMPED)."""
    ik = wide_q3.kernel("ik")
    assert [a.qname for a in ik.args if a.name in ("q_prev", "q")] == ["Q3.28", "Q3.28"]
    for q in ([2.5, -0.5, 1.0], [-2.0, -1.2, 4.05]):  # the second: q3 beyond 4 rad
        assert _ik_check(wide_q3, q) == 0, q


def test_ik_and_newton_with_angles_in_q3_28_and_q4_27(ks, tmp_path_factory):
    """q1 from -100 to 400 deg (a 7 mm arm: Q3.28) and the KR 6 with q1 up to 500 deg
    (8.7 rad: Q4.27): the closed-form IK returns q1 as the representative nearest
    q_prev[0] (the angles the target came from), every angle within its bound; the
    Newton IK takes and returns angles in the same format (its convergence and
    guarantee are checked with the other kernels, above)."""
    small = _built_model("small", tmp_path_factory)
    wide = _built_domain("q1 to 500 deg", ks, tmp_path_factory)
    for b, fmt, q1s in ((small, "Q3.28", (-1.5, 2.5, 4.0, 6.9)),
                        (wide, "Q4.27", (-1.5, 2.5, 4.78, 8.6))):  # -1.5 and 4.78: a turn apart
        ik, nt = b.kernel("ik"), b.kernel("ik_newton")
        assert {a.qname for k in (ik, nt) for a in k.args if a.name.startswith("q")} == {fmt}
        mid = [(lo + hi) / 2 for lo, hi in b.fs.domain.q]
        for q1 in q1s:
            assert _ik_check(b, [q1, mid[1], mid[2]]) == 0, (fmt, q1)


# -- bug 10: the damped joint velocities' stated maximum ----------------------------------------

@pytest.fixture(params=["kr6", "big"])
def damped_case(request, ks, fs, flib, src, tmp_path_factory):
    if request.param == "kr6":  # the session's KR 6
        b = Built.__new__(Built)
        b.ks, b.src, b.domain, b.fs, b.flib = ks, src, None, fs, flib
        return request.param, b
    return request.param, _built_model(request.param, tmp_path_factory)


def test_damped_joint_velocity_within_its_stated_maximum(damped_case):
    """For 40 m and 100 m links the damped least-squares branch returned 131072 and
    262144 rad/s, the limits of its Q17.14 and Q18.13 formats, where the header states
    |qd_i| <= 4.369e4 and 1.092e5 rad/s: its normal equations J J^T + lambda^2 I lost
    every digit (condition (|J| / lambda)^2 ~ 1e7 to 1e8). Now Givens QR of the damped
    system itself, each component saturated at the stated maximum: near every
    singular configuration, v at the corners of its box, |qd_i| <= the maximum, and
    the result is the damped solution within its derived error bound."""
    name, b = damped_case
    jv = b.kernel("joint_velocity")
    oa = next(a for a in jv.args if a.out)
    pts = jv_damped_points(b.ks, jv, 1500, seed=3)
    got, st = call_kernel(b.flib, "joint_velocity", pts)
    d = st == 8
    assert d.sum() > 300
    xmax = jv.extra["dls"].xmax
    qd = got * 2.0 ** -oa.f
    assert np.abs(qd[d]).max() <= xmax, (np.abs(qd[d]).max(), xmax)
    assert f"|qd_i| <= {xmax:.4g} rad/s always" in (b.src / "kr6.h").read_text()
    # the damped solution itself: against the exact damped least-squares solution of the
    # exact J (lambda from the exact r) within dls_error_bound, whose terms are the
    # kernel's J errors (its block's bounds), lambda's from the computed det J and
    # |J|_F^2, and the rotations' and roundings' (kr6gen.fixedpoint.verify); the
    # reference is computed in double by QR of [J; lambda I] (relative error about
    # cond 2^-53 <= 1e4 2^-53, below 1e-11 of |x|, negligible against the bound)
    qa, va = [a for a in jv.args if not a.out]
    q, v = pts[0][d] * 2.0 ** -qa.f, pts[1][d] * 2.0 ** -va.f
    J = jacobian_f64(b.ks.geometry, q)
    sd, lm = (next(k for k in b.ks.kernels if k.name == "joint_velocity").consts[c]
              for c in ("SIGMA_D", "LAMBDA_MAX"))
    fro2 = (J ** 2).sum(axis=(1, 2))
    r = np.minimum(1.0, 2 * np.abs(np.linalg.det(J)) / (sd * fro2))
    lam = lm * np.sqrt(1 - r ** 2)
    A = np.concatenate([J, lam[:, None, None] * np.eye(3)], axis=1)
    Q, R = np.linalg.qr(A)
    rhs = np.einsum("nki,nk->ni", Q[:, :3, :], v)
    x = np.linalg.solve(R, rhs[..., None])[..., 0]
    err = np.linalg.norm(qd[d] - x, axis=1)
    tol = dls_error_bound(jv, np.linalg.norm(v, axis=1))
    print(f"{name}: damped joint velocities: max |qd| = {np.abs(qd[d]).max():.4g} rad/s "
          f"(stated <= {xmax:.4g}), |fixed - exact damped| <= {err.max():.3g} rad/s, "
          f"bound {tol.min():.3g} to {tol.max():.3g}")
    assert np.all(err <= tol), (err.max(), tol.min())
