"""The closed-form IK's reach band at both rims of its annulus, in f64 and f32.

The band was a fixed width in cos t2: the position resolution at the stretched
rim, (L3 + L4) / |L3 - L4| = 149 times wider at the KR 6's folded rim, so a
target 1.5e-7 m (f64), 1.5e-4 m (f32) inside the hole came back as a success
with that residual. Now a target within the resolution res of either rim,
and only such a target, is on the boundary (kr6gen.codegen.variants.reach_band);
and 1 - |cos t2| is computed from the nearer rim, so the folded arm keeps its
precision (an arm with L3 = L4, no hole, lost up to 0.17 mm in f32 near the A2
axis).

Targets are placed at res x {0.5, 1 -+ 2 phi, 2} from each rim, both sides,
rounded to the variant's type, and classified by their exact distance
(mpmath) from the A2 axis. phi is the fuzz of the kernel's test, derived: the
rounding of its r^2 (X = rho - L2 and Z = z - L1, their squares and sum, and
the float variant's L1 and L2), and of the threshold, as a distance. Residuals
are held to the kernel's first-order bound (kr6gen.verify.ik_error), plus the
target's distance outside the annulus where it lies outside.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest

from kr6gen.codegen.variants import VARIANTS, position_resolution, reach_band
from kr6gen.symbolic.ik import fk_eq10
from kr6gen.verify.ik_error import residual_tolerance

BOUNDARY, LIMITS, E_UNREACHABLE, E_SHOULDER = 1, 4, -1, -2
OFFSETS = (0.5, 2.0)  # in resolutions; and the band's edge, 1 -+ (2 phi + rounding)


def target(geo, v, t0, elev, radius):
    """A point at `radius` from the A2 axis (front family, azimuth t0), rounded to
    the variant's type, and its exact (X, Z) in the arm plane."""
    X, Z = radius * math.cos(elev), radius * math.sin(elev)
    rho = X + geo.L2
    p = np.array([rho * math.cos(t0), rho * math.sin(t0), Z + geo.L1]).astype(v.np_dtype)
    p = p.astype(float)
    with mpmath.workdps(40):
        x, y, z = (mpmath.mpf(float(a)) for a in p)
        Xe = mpmath.sqrt(x * x + y * y) - mpmath.mpf(geo.L2)
        Ze = z - mpmath.mpf(geo.L1)
        return p, float(Xe), float(Ze), float(mpmath.sqrt(Xe * Xe + Ze * Ze))


def fuzz(geo, v, p, X, Z, r, rim) -> float:
    """How far the kernel's comparison of r^2 with (rim +- res)^2 can be off, as a
    distance [m]: dX = 2 u rho + u |X| and dZ = u |Z| (the module docstring of
    kr6gen.verify.ik_error), plus the variant's rounding of L2 and L1; r^2's own
    2 u r^2; the threshold's rounding u (rim + res)^2; over 2 r (d r^2 = 2 r d r),
    with 1% for the first order."""
    u = v.u
    lens = (abs(float(v.np_dtype(geo.L2)) - geo.L2), abs(float(v.np_dtype(geo.L1)) - geo.L1))
    rho = math.hypot(p[0], p[1])
    dX = 2 * u * rho + u * abs(X) + lens[0]
    dZ = u * abs(Z) + lens[1]
    res = position_resolution(v, geo)
    dr2 = 2 * (abs(X) * dX + abs(Z) * dZ) + 2 * u * r * r + u * (rim + res) ** 2
    return 1.01 * dr2 / (2 * r)


def rim_posture(geo, t0, X, Z, stretched: bool):
    """The stretched (t2 = 0) or folded (t2 = pi) arm pointing at (X, Z)."""
    t1 = math.atan2(Z, X) if stretched or geo.L3 >= geo.L4 else math.atan2(-Z, -X)
    return np.array([t0, t1, 0.0 if stretched else math.pi])


def solution_t(geo, t0, X, Z, elbow_down: bool):
    """The exact solution's eq. (10) angles (double: for the bounds' magnitudes)."""
    c = (X * X + Z * Z - geo.L3 ** 2 - geo.L4 ** 2) / (2 * geo.L3 * geo.L4)
    t2 = math.acos(max(-1.0, min(1.0, c))) * (1 if elbow_down else -1)
    t1 = math.atan2(Z, X) - math.atan2(geo.L4 * math.sin(t2), geo.L3 + geo.L4 * math.cos(t2))
    return np.array([t0, t1, t2])


def check_rims(geo, ck, v, places):
    """Every target of `places` = [(t0, elev)] at every offset from both rims:
    statuses and residuals (module docstring). Returns how many were decided."""
    res = position_resolution(v, geo)
    outer, inner = geo.L3 + geo.L4, abs(geo.L3 - geo.L4)
    decided = 0
    rims = [(outer, True, +1.0)] + ([(inner, False, -1.0)] if inner > 2.5 * res else [])
    for rim, stretched, outward in rims:
        for t0, elev in places:
            for k in OFFSETS + ("edge-in", "edge-out"):
                for side in (+1.0, -1.0):
                    p, X, Z, r = target(geo, v, t0, elev, rim + side * outward * res)
                    f = fuzz(geo, v, p, X, Z, r, rim)
                    assert f < 0.45 * res, (f, res)  # 0.5 and 2 resolutions are decided
                    # the band's edge, as near as the fuzz lets a test decide: phi = f / res,
                    # plus the target's rounding to the variant (a few u |p|)
                    near = 2.0 * f + 4.0 * v.u * float(np.linalg.norm(p))
                    if k == "edge-in":
                        off = res - near
                    elif k == "edge-out":
                        off = res + near
                    else:
                        off = k * res
                    p, X, Z, r = target(geo, v, t0, elev, rim + side * outward * off)
                    f = fuzz(geo, v, p, X, Z, r, rim)
                    d = (r - rim) * outward  # > 0: outside the annulus
                    st, q = ck.ik(p, [t0, 0.0, 0.0], 0)
                    assert np.all(np.isfinite(q))
                    t_c = geo.q_to_t(q)
                    resid = float(np.linalg.norm(fk_eq10(geo, t_c) - p))
                    what = (v.name, "stretched" if stretched else "folded", t0, elev, k, side, d / res)
                    if d > res + f:
                        assert st == E_UNREACHABLE, what
                    elif abs(d) < res - f:
                        assert st >= 0 and st & BOUNDARY, (what, st)
                        tb = rim_posture(geo, t0, X, Z, stretched) if d > 0 else \
                            solution_t(geo, t0, X, Z, elbow_down=False)
                        assert resid <= max(d, 0.0) + residual_tolerance(geo, tb, v), (what, resid)
                    elif d < -(res + f):
                        assert st >= 0 and not st & BOUNDARY, (what, st)
                        ts = solution_t(geo, t0, X, Z, elbow_down=False)
                        assert resid <= residual_tolerance(geo, ts, v), (what, resid)
                    else:
                        continue
                    decided += 1
    return decided


PLACES = [(0.4, 0.3), (-2.0, 1.2), (2.9, -0.6)]


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_kr6_band_is_the_resolution_at_both_rims(variant, geo, c64, c32):
    ck = c64 if variant == "f64" else c32
    n = check_rims(geo, ck, VARIANTS[variant], PLACES)
    assert n == 2 * len(PLACES) * 4 * 2  # two rims, every target decided


def test_reach_band_thresholds(geo):
    """The r^2 thresholds are the rims widened and narrowed by res (KR 6, f64)."""
    v = VARIANTS["f64"]
    b, res = reach_band(v, geo), position_resolution(v, geo)
    assert math.isclose(math.sqrt(b["MAX"]) - geo.reach, res, rel_tol=1e-6)
    assert math.isclose(geo.reach - math.sqrt(b["OUTER"]), res, rel_tol=1e-6)
    R_f = abs(geo.L3 - geo.L4)
    assert math.isclose(math.sqrt(b["INNER"]) - R_f, res, rel_tol=1e-6)
    assert math.isclose(R_f - math.sqrt(b["MIN"]), res, rel_tol=1e-6)


# -- arms of other proportions: the closed-form IK alone, rendered and built ----------


def ik_only(model_text: str, tmp_path, name: str):
    """{variant: CKernels} of a model's closed-form IK kernel alone (no dynamics to
    derive: the test costs a render and a compile per variant)."""
    from kr6gen.codegen.render import render
    from kr6gen.kernels import KernelSet, ik_kernels
    from kr6gen.model import parse_model
    from kr6gen.symbolic.chain import Chain
    from kr6gen.symbolic.ik import match_chain
    from kr6gen.verify.build import build
    from kr6gen.verify.check import CKernels

    model = parse_model(model_text, f"{name}.toml")
    ch = Chain(model)
    geo = match_chain(model)
    ks = KernelSet(model, ch, None, geo, ik_kernels(model, ch, geo), [])
    out = {}
    for vn, v in VARIANTS.items():
        d = tmp_path / f"{name}-{vn}"
        d.mkdir()
        for fname, text in render(ks, v).items():
            (d / fname).write_text(text)
        lib, ffi = build(d, prefix=model.prefix, std=v.std)
        out[vn] = CKernels(lib, ffi, v, model.prefix)
    return geo, out


def arm(L3: float, L4: float) -> str:
    from kr6gen.model import builtin_model_path

    text = builtin_model_path().read_text()
    for old, new in (("L3 = { value = 0.680,", f"L3 = {{ value = {L3!r},"),
                     ("L4 = { value = 0.6709135562797938,", f"L4 = {{ value = {L4!r},")):
        assert text.count(old) == 1
        text = text.replace(old, new)
    return text


def test_wide_hole_and_no_hole(tmp_path):
    """L3 = 2 L4 (a hole of radius L4 about A2) and L3 = L4 (none): the band is the
    resolution at both rims; with L3 = L4 a target a few resolutions to 1 mm from
    the A2 axis is solved to its residual bound (the folded arm within 1e-6 rad),
    where computing cos t2 and then 1 - cos^2 t2 lost up to 0.17 mm in f32 (the
    solution was the folded arm itself, at A2, for targets that close)."""
    geo_w, wide = ik_only(arm(0.9, 0.45), tmp_path, "wide")
    geo_n, none = ik_only(arm(0.7, 0.7), tmp_path, "none")
    for vn, v in VARIANTS.items():
        assert check_rims(geo_w, wide[vn], v, PLACES) == 2 * len(PLACES) * 4 * 2
        assert check_rims(geo_n, none[vn], v, PLACES) == len(PLACES) * 4 * 2
        res = position_resolution(v, geo_n)
        for radius in (3 * res, 10 * res, 1e-4, 1e-3):
            for t0, elev in PLACES:
                p, X, Z, r = target(geo_n, v, t0, elev, radius)
                st, q = none[vn].ik(p, [t0, 0.0, 0.0], 0)
                assert st >= 0 and not st & BOUNDARY, (vn, radius, st)
                ts = solution_t(geo_n, t0, X, Z, elbow_down=False)
                resid = float(np.linalg.norm(fk_eq10(geo_n, geo_n.q_to_t(q)) - p))
                assert resid <= residual_tolerance(geo_n, ts, v), (vn, radius, resid)
        # within the resolution of A2: the shoulder-axis error
        p, *_ = target(geo_n, v, 0.4, 0.3, 0.5 * res)
        assert none[vn].ik(p, [0.4, 0.0, 0.0], 0)[0] == E_SHOULDER
