"""Every kernel of every test arm against Pinocchio (issue 17, section 4).

For each arm of tests/arms.py (the UR5, the Panda, a 2-link planar arm, a
SCARA with a prismatic joint, a 4-joint arm, the KR 6 with its forearm offset
as a factor, random chains of 1 to 7 joints, the built-in KR 6): the compiled
kernels against Pinocchio's model of the same URDF, loaded by Pinocchio's own
parser (its rnea, crba, aba, computeGeneralizedGravity, computeCoriolisMatrix,
energies, frame placement and frame Jacobian), at random states within the
model's domain.

Tolerances:
* f64: relative 1e-12 of the largest entry of the reference (h and C relative
  to |D| |qd|^2 and |D| |qd|, which can vanish), the issue's figure; the
  forward dynamics and the joint velocities solve a system, so their
  tolerance adds the solve's own rounding, the condition number of D (J)
  times (n (n + 1) + 16) u times the solution's size (the LDL^T backward
  error, Higham Thm 10.5), as kr6gen check charges it;
* f32: the bound the kernel's header states (its running error analysis over
  the declared domain; the manifest carries it) plus Pinocchio's own rounding,
  taken as 1e-12 of the scale.
Then the physics: D symmetric positive definite, forward(inverse(qdd)) = qdd,
and the energy conserved along free motion (RK4 with the kernels: the drift
falls by at least 8 when the step is halved, as it must for a 4th-order
method integrating a system that conserves it; 16 in theory).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from arms import ARMS, arm  # noqa: E402
from reference.chain_compare import pin_q  # noqa: E402

REL = 1e-12
SAMPLES = 12


def states(a, k: int, seed: int):
    rng = np.random.default_rng(seed)
    m = a.model
    lo, hi = m.lower, m.upper
    q = rng.uniform(lo, hi, size=(k, m.n))
    vmax = np.array([j.max_speed for j in m.joints])
    amax = np.array([j.max_accel for j in m.joints])
    return q, rng.uniform(-vmax, vmax, size=(k, m.n)), rng.uniform(-amax, amax, size=(k, m.n))


def pin_refs(a, q, qd, qdd) -> dict:
    model, fid = a.pin
    data = model.createData()
    qp = pin_q(model, q)
    # Pinocchio's rnea with the rotors (armature); the drives' friction added
    rnea = pin.rnea(model, data, qp, qd, qdd).copy()
    ref = {"inverse_dynamics": rnea + a.friction(qd), "rnea": rnea,
           "gravity": pin.computeGeneralizedGravity(model, data, qp).copy()}
    ref["coriolis"] = pin.rnea(model, data, qp, qd, np.zeros(model.nv)) - ref["gravity"]
    M = pin.crba(model, data, qp)
    M = np.triu(M) + np.triu(M, 1).T
    ref["mass_matrix"] = M.ravel()
    ref["forward_dynamics"] = pin.aba(model, data, qp, qd, rnea).copy()
    ref["energy"] = np.array([pin.computeKineticEnergy(model, data, qp, qd),
                              pin.computePotentialEnergy(model, data, qp)])
    pin.forwardKinematics(model, data, qp)
    pin.updateFramePlacements(model, data)
    oM = data.oMf[fid]
    ref["fk_pose"] = np.hstack([oM.rotation, oM.translation[:, None]]).ravel()
    ref["fk_position"] = oM.translation.copy()
    J6 = pin.computeFrameJacobian(model, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)
    ref["geometric_jacobian"] = J6.ravel()
    ref["jacobian"] = J6[:3].ravel()
    ref["C"] = pin.computeCoriolisMatrix(model, data, qp, qd).copy()
    ref["M"] = M
    return ref


def stated(a, variant: str, name: str) -> float | None:
    """The bound the variant's header states for the kernel (None: not stated)."""
    from kr6gen.codegen.render import block_bounds, block_peak, fd_bound

    k = next(k for k in a.ks.kernels if k.name == name)
    v = a.c(variant).v
    if name == "forward_dynamics":
        fb = fd_bound(a.ks, v)
        return None if fb.bound is None else max(fb.bound)
    if block_peak(k, a.ks, v) >= v.max_value:
        return None
    return max(block_bounds(k, a.ks, v).values())


@pytest.fixture(scope="module", params=ARMS)
def name(request):
    """One arm at a time (pytest orders the tests by this module-scoped parameter, and
    tests/conftest.py keeps each arm's tests here and in tests/test_golden_arms.py
    together): after the last of them the arm is let go (arms.release, called by
    tests/conftest.py), so the session holds one arm's derivation at a time."""
    return request.param


@pytest.mark.parametrize("variant", ["f64", "f32"])
def test_kernels_against_pinocchio(name, variant):
    a = arm(name)
    ck = a.c(variant)
    u = ck.v.u
    n = a.model.n
    q, qd, qdd = states(a, SAMPLES, seed=1)
    # the inputs as the variant's type holds them: the references see the same values
    q, qd, qdd = (ck.v.np_dtype(x).astype(float) for x in (q, qd, qdd))
    kern = {k.name: k for k in a.ks.kernels}
    for s in range(SAMPLES):
        ref = pin_refs(a, q[s], qd[s], qdd[s])
        inputs = {"q": q[s], "qd": qd[s], "qdd": qdd[s]}
        dq = max(np.max(np.abs(qd[s])), 1e-300)
        for kname in ("fk_pose", "fk_position", "jacobian", "geometric_jacobian",
                      "mass_matrix", "coriolis", "gravity", "inverse_dynamics", "energy"):
            k = kern[kname]
            ins = [inputs[x.name][None, :] for x in k.args if not x.out]
            got = ck.expr(k, ins)[0]
            r = ref[kname]
            scale = max(np.max(np.abs(r)), 1e-300)
            if kname == "coriolis":
                scale = max(scale, np.max(np.abs(ref["M"])) * dq * dq)
            if variant == "f64":
                tol = REL * scale
            else:
                b = stated(a, variant, kname)
                if b is None:
                    continue
                tol = b + REL * scale
            err = np.max(np.abs(got - r))
            assert err <= tol, f"{name} {variant} {kname}: error {err:.3e} > {tol:.3e} at q = {q[s].tolist()}"
        # the Christoffel symbols: C = sum_m H_ikm qd_m against Pinocchio's C(q, qd)
        H = ck.expr(kern["coriolis_matrices"], [q[s][None, :]])[0].reshape(n, n, n)
        C = np.einsum("ikm,m->ik", H, qd[s])
        scale = max(np.max(np.abs(ref["C"])), np.max(np.abs(ref["M"])) * dq)
        bH = REL * scale if variant == "f64" else (stated(a, variant, "coriolis_matrices") or 0) \
            * np.sum(np.abs(qd[s])) + REL * scale
        assert np.max(np.abs(C - ref["C"])) <= bH, f"{name} {variant} coriolis_matrices"
        # the forward dynamics: a solve, so the tolerance adds its rounding
        tau = ref["inverse_dynamics"].astype(ck.v.np_dtype).astype(float)
        out = ck.ffi.new(f"{ck.v.ctype}[{n}]")
        st = ck.fn("forward_dynamics")(ck.arr(q[s]), ck.arr(qd[s]), ck.arr(tau), out)
        got = np.array(list(out))
        M = ref["M"]
        refq = pin.aba(a.pin[0], a.pin[0].createData(), pin_q(a.pin[0], q[s]), qd[s],
                       tau - a.friction(qd[s]))
        sv = np.linalg.svd(M, compute_uv=False)
        kappa = sv[0] / sv[-1]
        x = np.max(np.abs(refq))
        b = stated(a, variant, "forward_dynamics")
        tol = 2 * 1.01 * kappa * (n * (n + 1) + 16) * u * x + REL * kappa * x
        if variant == "f32":
            bid = stated(a, variant, "inverse_dynamics") or 0.0
            tol = (b if b is not None else tol + np.max(np.abs(np.linalg.inv(M))) * n * bid) \
                + REL * kappa * x
        assert st == 0 and np.max(np.abs(got - refq)) <= tol, \
            f"{name} {variant} forward_dynamics: status {st}, error {np.max(np.abs(got - refq)):.3e} > {tol:.3e}"


def test_physics(name):
    """D symmetric positive definite; forward(inverse(qdd)) = qdd; energy conserved."""
    a = arm(name)
    ck = a.c("f64")
    kern = {k.name: k for k in a.ks.kernels}
    n = a.model.n
    u = ck.v.u
    q, qd, qdd = states(a, SAMPLES, seed=2)
    D = ck.expr(kern["mass_matrix"], [q]).reshape(-1, n, n)
    assert np.array_equal(D, np.transpose(D, (0, 2, 1))), "D is not symmetric"
    assert np.all(np.linalg.eigvalsh(D)[:, 0] > 0), "D is not positive definite"
    tau = ck.expr(kern["inverse_dynamics"], [q, qd, qdd])
    out = ck.ffi.new(f"double[{n}]")
    for s in range(SAMPLES):
        st = ck.fn("forward_dynamics")(ck.arr(q[s]), ck.arr(qd[s]), ck.arr(tau[s]), out)
        back = np.array(list(out))
        sv = np.linalg.svd(D[s], compute_uv=False)
        # the round trip's error: the inverse dynamics' rounding (its stated bound)
        # through D^-1, and the solve's (n (n + 1) + 16) u kappa |qdd|
        bid = stated(a, "f64", "inverse_dynamics")
        x = np.max(np.abs(qdd[s]))
        tol = 2 * 1.01 * (n * bid / sv[-1] + (n * (n + 1) + 16) * u * sv[0] / sv[-1] * x)
        assert st == 0 and np.max(np.abs(back - qdd[s])) <= tol, (name, s, back, qdd[s], tol)
    # free motion from rest (under gravity, the drives' friction cancelled by tau =
    # friction(qd) from the model file's numbers) for 0.2 s, RK4 at two step sizes
    x0 = np.concatenate([0.5 * (a.model.lower + a.model.upper), np.zeros(n)])

    def energy(x):
        return float(np.sum(ck.expr(kern["energy"], [x[None, :n], x[None, n:]])[0]))

    def f(x):
        st = ck.fn("forward_dynamics")(ck.arr(x[:n]), ck.arr(x[n:]), ck.arr(a.friction(x[n:])),
                                       out)
        assert st == 0
        return np.concatenate([x[n:], np.array(list(out))])

    def drift(steps, T=0.2):
        x, h = x0.copy(), T / steps
        for _ in range(steps):
            k1 = f(x)
            k2 = f(x + h / 2 * k1)
            k3 = f(x + h / 2 * k2)
            k4 = f(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return abs(energy(x) - energy(x0))

    d1, d2 = drift(40), drift(80)
    scale = abs(energy(x0)) + 1e-3
    assert d2 <= d1 / 8 or d2 <= 1e-12 * scale, (name, d1, d2)


FIXED_EXPR = ("fk_pose", "fk_position", "jacobian", "geometric_jacobian", "mass_matrix",
              "coriolis", "gravity", "inverse_dynamics", "energy")
# the kernels issue 17 requires proven in fixed point for every test arm
FIXED_REQUIRED = ("fk_pose", "fk_position", "jacobian", "gravity", "inverse_dynamics")


def test_fixed_point_against_pinocchio(name):
    """The fixed-point variant: FK, Jacobian, gravity and inverse dynamics are
    generated (proven: ranges and formats from the interval analysis) for every
    arm, and every expression kernel it has agrees with Pinocchio within the
    bound its header states per output (plus 1e-12 of the scale for Pinocchio's
    own rounding), at random inputs of the declared domain, quantised exactly as
    the kernel reads them; the kernels it leaves out say why."""
    a = arm(name)
    fl = a.fixed
    have = set(fl.by_name)
    missing = [k for k in FIXED_REQUIRED if k not in have]
    assert not missing, (missing, fl.fs.skipped)
    assert all(why for _, why in fl.fs.skipped)
    rng = np.random.default_rng(3)
    for kname in FIXED_EXPR:
        if kname not in have:
            continue
        fk = fl.by_name[kname]
        ins = [x for x in fk.args if not x.out]
        out = next(x for x in fk.args if x.out)
        cols = [rng.integers(np.array(x.lo_int), np.array(x.hi_int) + 1, size=(8, x.size))
                for x in ins]
        got, st = fl.call_expr(kname, cols)
        assert np.all((st & ~16) == 0), (kname, st)  # OK (inside the domain: no CLAMPED)
        for s in range(8):
            vals = {x.name: cols[i][s] * 2.0 ** -x.f for i, x in enumerate(ins)}
            n = a.model.n
            ref = pin_refs(a, vals["q"], vals.get("qd", np.zeros(n)),
                           vals.get("qdd", np.zeros(n)))[kname]
            value = got[s] * 2.0 ** -out.f
            tol = np.asarray(out.bounds) + REL * max(np.max(np.abs(ref)), 1e-300)
            err = np.abs(value - ref)
            assert np.all(err <= tol), (name, kname, float(np.max(err - tol)))



def test_fixed_forward_dynamics_against_pinocchio(name):
    """Where the fixed variant has forward_dynamics (its D proven positive definite over
    the domain, a constant D included: its L diag(d) L^T then multiplies constants,
    folded at generation), qdd at random inputs of the domain (q, qd and tau within
    the inverse dynamics' range, quantised exactly as the kernel reads them) is
    Pinocchio's aba of tau minus the drives' friction, within the bound the header
    states per output plus REL times kappa(D) of the scale for Pinocchio's own
    rounding; status OK. Where it is left out, the reason is given."""
    from kr6gen.fixedpoint.verify import call_kernel

    a = arm(name)
    fl = a.fixed
    if "forward_dynamics" not in fl.by_name:
        why = [w for k, w in fl.fs.skipped if k == "forward_dynamics"]
        assert why and why[0], fl.fs.skipped
        pytest.skip(f"{name}: fixed forward_dynamics left out: {why[0][:100]}")
    n = a.model.n
    fk = fl.by_name["forward_dynamics"]
    ins = [x for x in fk.args if not x.out]
    out = next(x for x in fk.args if x.out)
    assert [x.name for x in ins] == ["q", "qd", "tau"]
    rng = np.random.default_rng(7)
    cols = [rng.integers(np.array(x.lo_int), np.array(x.hi_int) + 1, size=(8, x.size))
            for x in ins]
    got, st = call_kernel(fl, "forward_dynamics", cols, nout=n)
    assert np.all(st == 0), st
    model = a.pin[0]
    for s in range(8):
        q, qd, tau = (cols[i][s] * 2.0 ** -x.f for i, x in enumerate(ins))
        qp = pin_q(model, q)
        ref = pin.aba(model, model.createData(), qp, qd, tau - a.friction(qd))
        M = pin.crba(model, model.createData(), qp)
        M = np.triu(M) + np.triu(M, 1).T
        sv = np.linalg.svd(M, compute_uv=False)
        value = got[s] * 2.0 ** -out.f
        tol = np.asarray(out.bounds) + REL * sv[0] / sv[-1] * max(np.max(np.abs(ref)), 1e-300)
        err = np.abs(value - ref)
        assert np.all(err <= tol), (name, float(np.max(err - tol)), out.bounds)

# named frames ([[frames]]): after a joint's factor (mid-chain, the last joint) and
# on the base, with turns that are not quarter turns
FRAMES = '''
[[frames]]
name = "quill_top"
joint = "q2"
factors = ["Rx(pi/2)", "Tx(0.05)", "Rz(0.3)"]
source = "test frame"

[[frames]]
name = "camera"
joint = "q4"
factors = ["Ty(-0.02)", "Ry(-pi/3)"]
source = "test frame"

[[frames]]
name = "stand"
joint = "base"
factors = ["Tz(0.4)", "Rz(pi/4)"]
source = "test frame"
'''


def _factor_np(text: str) -> np.ndarray:
    """A constant factor as a 4x4 matrix, parsed here (independent of kr6gen's)."""
    import re

    kind, arg = re.fullmatch(r"([RT][xyz])\((.*)\)", text).groups()
    v = float(eval(arg, {"pi": np.pi}))  # the test's own factor strings only
    M = np.eye(4)
    ax = "xyz".index(kind[1])
    if kind[0] == "T":
        M[ax, 3] = v
        return M
    c, s = np.cos(v), np.sin(v)
    i, j = (ax + 1) % 3, (ax + 2) % 3  # the cyclic pair: Ry has s at (z, x)
    M[i, i], M[i, j], M[j, i], M[j, j] = c, -s, s, c
    return M


def test_named_frames_against_pinocchio(tmp_path):
    """The SCARA with three named frames: each fk_<name> kernel (f64, generated,
    compiled, called) is Pinocchio's placement of a frame added with the same
    constant transform to the joint's frame (or the universe), relative 1e-12 of
    the arm's reach."""
    import pinocchio as pin

    from kr6gen.benchmarks.pin_model import pin_model, python_model
    from kr6gen.codegen.variants import VARIANTS
    from kr6gen.generate import fresh_files, forget_fresh
    from kr6gen.model import load_model
    from kr6gen.verify.build import build
    from kr6gen.verify.check import CKernels

    from arms import DATA

    path = tmp_path / "scara_frames.toml"
    path.write_text((DATA / ".." / "scara.toml").read_text() + FRAMES)
    model = load_model(path)
    assert [f.name for f in model.frames] == ["quill_top", "camera", "stand"]
    ks, files = fresh_files(model)
    try:
        out = tmp_path / "gen"
        for rel, text in files.items():
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            (out / rel).write_text(text)
        header = (out / "f64" / f"{model.prefix}.h").read_text()
        lib, ffi = build(out / "f64", prefix=model.prefix, std="c89")
        ck = CKernels(lib, ffi, VARIANTS["f64"], model.prefix)
        pm = python_model(pin_model(model))
        joint_of = {"quill_top": 2, "camera": 4, "stand": 0}  # Pinocchio joint ids
        texts = {"quill_top": ["Rx(pi/2)", "Tx(0.05)", "Rz(0.3)"],
                 "camera": ["Ty(-0.02)", "Ry(-pi/3)"], "stand": ["Tz(0.4)", "Rz(pi/4)"]}
        fids = {}
        for name, jid in joint_of.items():
            E = np.linalg.multi_dot([np.eye(4)] + [_factor_np(t) for t in texts[name]])
            fids[name] = pm.addFrame(pin.Frame(name, jid, 0, pin.SE3(E[:3, :3], E[:3, 3]),
                                               pin.FrameType.OP_FRAME))
        data = pm.createData()
        rng = np.random.default_rng(8)
        reach = 1.0 + sum(abs(f.value) for f in model.chain if f.joint is None and f.kind[0] == "T")
        for _ in range(20):
            q = rng.uniform(model.lower, model.upper)
            pin.framesForwardKinematics(pm, data, pin_q(pm, q))
            for name in texts:
                assert f"void {model.prefix}_fk_{name}(const double q[{model.n}], double T[12]);" \
                    in header
                k = next(k for k in ks.kernels if k.name == f"fk_{name}")
                got = ck.expr(k, [q[None, :]])[0].reshape(3, 4)
                M = data.oMf[fids[name]]
                ref = np.hstack([M.rotation, M.translation[:, None]])
                assert np.max(np.abs(got - ref)) <= 1e-12 * reach, (name, q, got, ref)
    finally:
        forget_fresh(model)


def test_joint_macros(name, tmp_path):
    """The f64 and f32 headers name each joint's limits, speed, acceleration and
    effort bounds as the model file gives them (N_JOINTS, Qi_MIN, Qi_MAX, QDi_MAX,
    QDDi_MAX, TAUi_MAX where the model has an effort limit), the fixed header its
    N_JOINTS: a program that includes each header prints them, and each equals the
    model's number rounded once to the variant's type."""
    import subprocess

    a = arm(name)
    m = a.model
    P = m.prefix.upper()
    for variant in ("f64", "f32", "fixed"):
        mp = P + ("X_" if variant == "fixed" else "_")
        names = [f"{mp}N_JOINTS"]
        want = [float(m.n)]
        if variant != "fixed":
            for i, j in enumerate(m.joints):
                names += [f"{mp}Q{i}_MIN", f"{mp}Q{i}_MAX", f"{mp}QD{i}_MAX", f"{mp}QDD{i}_MAX"]
                want += [j.lower, j.upper, j.max_speed, j.max_accel]
                if j.max_effort is not None:
                    names.append(f"{mp}TAU{i}_MAX")
                    want.append(j.max_effort)
        src = tmp_path / f"macros_{variant}.c"
        src.write_text(f'#include <stdio.h>\n#include "{m.prefix}.h"\nint main(void)\n{{\n'
                       + "".join(f'    printf("%.17g\\n", (double)({nm}));\n' for nm in names)
                       + "    return 0;\n}\n")
        exe = tmp_path / f"macros_{variant}"
        subprocess.run(["cc", "-std=c99", "-Wall", "-Werror", f"-I{a.out / variant}", str(src),
                        "-o", str(exe)], check=True)
        got = [float(x) for x in subprocess.run([str(exe)], check=True, capture_output=True,
                                                text=True).stdout.split()]
        rnd = np.float32 if variant == "f32" else np.float64
        assert got == [float(rnd(x)) for x in want], (variant, names)


def test_encoder_conversions(name, tmp_path):
    """Encoder counts <-> q in every header (kr6gen.encoders), for each joint with an
    [joints.encoder]: a C program converts counts spread over the joint's limits (and
    the limits' own counts) and back; against the model file's numbers, counts =
    offset + sign counts_per_rev G q / (2 pi) (G q for a prismatic joint), in exact
    rational arithmetic here:
    * f64: q within 2 ulps of |q| (one rounding of 1/K, of the difference, of the
      product), f32 within 3 float32 ulps plus the count's own 2^-24 rounding;
      counts from that q: the same count back (f32: within the header's 1 + |K q|
      2^-22 counts, float's 24 bits);
    * fixed: q within the bound its header states (in units of q's format), and the
      count back exact.
    An arm without encoders has no conversions."""
    import subprocess
    from fractions import Fraction

    a = arm(name)
    m = a.model
    enc = [(i, j) for i, j in enumerate(m.joints) if j.encoder is not None]
    if not enc:
        for v in ("f64", "f32", "fixed"):
            assert "_FROM_COUNTS" not in a.files[f"{v}/{m.prefix}.h"].upper()
        return
    P = m.prefix.upper()
    px = m.prefix + "x_"
    qf = int(next(line.split()[2].strip("()") for line in
                  a.files[f"fixed/{m.prefix}.h"].splitlines()
                  if line.startswith(f"#define {P}X_Q_FRAC ")))
    for i, j in enc:
        K = Fraction(j.encoder.sign * j.encoder.counts_per_rev) * Fraction(
            j.drive.gear_ratio if j.drive is not None else 1.0)
        if j.revolute:
            K /= 2 * Fraction(np.pi)
        c_lo = j.encoder.offset + float(K) * j.lower
        c_hi = j.encoder.offset + float(K) * j.upper
        lo, hi = sorted((int(np.ceil(c_lo)), int(np.floor(c_hi))) if K > 0 else
                        (int(np.ceil(c_hi)), int(np.floor(c_lo))))
        counts = sorted({lo, hi, j.encoder.offset, *np.linspace(lo, hi, 41).astype(int).tolist()})
        exact = [float((c - j.encoder.offset) / K) for c in counts]
        for variant in ("f64", "f32", "fixed"):
            if variant == "fixed":
                body = "".join(
                    f'    {{ int32_t q = {px}q{i}_from_counts({c}); printf("%ld %ld\\n", '
                    f'(long)q, (long){px}counts{i}_from_q(q)); }}\n' for c in counts)
            else:
                T = "double" if variant == "f64" else "float"
                body = "".join(
                    f'    {{ {T} q = {P}_Q{i}_FROM_COUNTS({c}L); printf("%.17g %ld\\n", '
                    f'(double)q, (long)({P}_COUNTS{i}_FROM_Q(q))); }}\n' for c in counts)
            src = tmp_path / f"enc_{variant}_{i}.c"
            src.write_text(f'#include <stdio.h>\n#include <stdint.h>\n#include "{m.prefix}.h"\n'
                           f"int main(void)\n{{\n{body}    return 0;\n}}\n")
            exe = tmp_path / f"enc_{variant}_{i}"
            subprocess.run(["cc", "-std=c99", "-Wall", "-Werror", f"-I{a.out / variant}",
                            str(src), "-o", str(exe), "-lm"], check=True)
            rows = [r.split() for r in subprocess.run([str(exe)], check=True,
                                                      capture_output=True,
                                                      text=True).stdout.splitlines()]
            for c, x, (qs, back) in zip(counts, exact, rows):
                if variant == "fixed":
                    hdr = a.files[f"fixed/{m.prefix}.h"]
                    doc = next(line for line in hdr.splitlines()
                               if line.startswith(f"/* {px}q{i}_from_counts:"))
                    bound = float(doc.split("within ")[1].split()[0])
                    assert abs(int(qs) - x * 2 ** qf) <= bound, (name, i, c, qs, x)
                else:
                    ulp = np.spacing(np.float64(abs(x))) if variant == "f64" else \
                        float(np.spacing(np.float32(abs(x))))
                    tol = 2 * ulp if variant == "f64" else 3 * ulp + 2.0 ** -24 * abs(x)
                    assert abs(float(qs) - x) <= tol, (name, variant, i, c, qs, x)
                # the count back: exact, except float's 24 bits beyond 2^22 counts (the
                # header's 1 + |K q| 2^-22)
                slack = 0 if variant != "f32" else 1 + abs(c - j.encoder.offset) * 2.0 ** -22
                assert abs(int(back) - c) <= slack, (name, variant, i, c, back)


def test_base_regressor(name):
    """The base regressor kernel ([dynamics] regressor = true) in f64 and f32: Y_b beta,
    beta = M pi the base parameters of the model's own standard parameters (links and
    drive trains; kr6gen.identify), equals Pinocchio's rnea plus the drives'
    friction from the model file's numbers (f64: REL of the largest torque; f32: the
    header's bound of Y_b times |beta|_1 plus REL); Y_b stacked over the samples has
    rank r, the number of base parameters (numpy's SVD rank, in f64).  An arm that
    does not ask for it has no such kernel."""
    a = arm(name)
    kern = {k.name: k for k in a.ks.kernels}
    if not a.model.regressor:
        assert "base_regressor" not in kern
        return
    from kr6gen.derive.serial import serial_from_model
    from kr6gen.identify.base import base_parameters
    from kr6gen.identify.chain import model_drive, model_pi
    from kr6gen.identify.regressor import regressor

    m = a.model
    n = m.n
    bp = base_parameters(regressor(serial_from_model(m), drive=True))
    beta = bp.beta(model_pi(m, model_drive(m)))
    q, qd, qdd = states(a, SAMPLES, seed=3)
    for variant in ("f64", "f32"):
        ck = a.c(variant)
        qv, qdv, qddv = (ck.v.np_dtype(x).astype(float) for x in (q, qd, qdd))
        Yb = ck.expr(kern["base_regressor"], [qv, qdv, qddv]).reshape(SAMPLES, n, bp.r)
        if variant == "f64":
            assert np.linalg.matrix_rank(Yb.reshape(-1, bp.r)) == bp.r
        bY = 0.0 if variant == "f64" else stated(a, variant, "base_regressor")
        for s in range(SAMPLES):
            ref = pin_refs(a, qv[s], qdv[s], qddv[s])["inverse_dynamics"]
            scale = np.max(np.abs(ref))
            tol = REL * scale + bY * np.sum(np.abs(beta)) * (1 + 1e-12)
            err = np.max(np.abs(Yb[s] @ beta - ref))
            assert err <= tol, (name, variant, s, err, tol)


def test_fixed_solves_against_pinocchio(name):
    """The fixed-point joint_velocity and ik_newton of every arm with n != 3 joints
    (kr6gen.fixedpoint.solve_n; n = 3: tests/test_fixed*.py), against Pinocchio:

    * joint_velocity at random inputs of its domain: where it returns OK, qd is the
      regular solution J^+ v of Pinocchio's J (minimum norm for n > 3, least squares
      for n < 3) within the Euclidean bound A |v| + B the header states, plus what Pinocchio's
      own rounding of J can move J^+ v (Wedin: mu |dJ| |v| / sigma_min^2, |dJ| <=
      1e-13 |J|_F, far above double rounding of a chain of products); its DAMPED flag
      is the exact test (kr6gen.fixedpoint.dls.sigma_fixed of Pinocchio's singular
      values) wherever the test's value lies outside the kernel's rounding margin
      (verify.jv_flag_expected); damped results within the stated maximum;
    * ik_newton from warm starts 2 deg off: every success lands within tol plus the
      stated guarantee of the target, by Pinocchio's forward kinematics (plus 1e-12
      of the reach for its rounding); most starts succeed."""
    from kr6gen.fixedpoint.dls import MU_WEDIN
    from kr6gen.kernels import STATUS
    from kr6gen.fixedpoint.verify import call_kernel, jv_flag_expected, to_int

    code = {c: v for c, v, _ in STATUS}
    DAMPED, NOT_CONVERGED = code["DAMPED"], code["E_NOT_CONVERGED"]
    a = arm(name)
    n = a.model.n
    fl = a.fixed
    have = set(fl.by_name)
    if n == 3:
        pytest.skip("the 3-joint fixed solves: tests/test_fixed.py, test_fixed_newton.py")
    missing = [k for k in ("joint_velocity", "ik_newton") if k not in have]
    assert not missing, (missing, fl.fs.skipped)
    fk = fl.by_name["joint_velocity"]
    qa, va = (x for x in fk.args if not x.out)
    oa = next(x for x in fk.args if x.out)
    dls = fk.extra["dls"]
    rng = np.random.default_rng(5)
    k = 24
    qi = rng.integers(np.array(qa.lo_int), np.array(qa.hi_int) + 1, size=(k, n))
    vi = rng.integers(np.array(va.lo_int), np.array(va.hi_int) + 1, size=(k, 3))
    got, st = call_kernel(fl, "joint_velocity", [qi, vi], nout=n)
    sd = a.model.newton.sigma_damping
    for s in range(k):
        q, v = qi[s] * 2.0 ** -qa.f, vi[s] * 2.0 ** -va.f
        J = pin_refs(a, q, np.zeros(n), np.zeros(n))["jacobian"].reshape(3, n)
        sv = np.linalg.svd(J, compute_uv=False)
        x = got[s] * 2.0 ** -oa.f
        want = jv_flag_expected(fk, J, sd)  # None: within the test's rounding margin
        if st[s] == 0:
            ref = np.linalg.pinv(J) @ v
            fro = float(np.linalg.norm(J))
            pin_err = MU_WEDIN * 1e-13 * fro * fro * np.linalg.norm(v) / sv[-1] ** 2
            A, B = fk.extra["affine"]  # the header's A |v| + B, at most its stated bound
            tol = min(oa.bounds[0], A * np.linalg.norm(v) + B) + pin_err
            assert np.linalg.norm(x - ref) <= tol, (name, s, np.linalg.norm(x - ref), tol)
            assert want in (0, None), (name, s)
        else:
            assert st[s] == DAMPED, (name, s, st[s])  # inside the domain: no CLAMPED
            assert np.all(np.abs(x) <= dls.xmax), (name, s)
            assert want in (1, None), (name, s)
    # ik_newton: warm starts
    nk = fl.by_name["ik_newton"]
    ta = next(x for x in nk.args if x.name == "target")
    E = nk.extra["guarantee"]
    FP, FQ = 2.0 ** ta.f, 2.0 ** qa.f
    tol = max(round(1e-6 * FP), int(np.ceil(2 * E * FP)))
    fn = getattr(fl.lib, fl.fs.prefix + "ik_newton")
    lo, hi = np.array(qa.lo_int), np.array(qa.hi_int)
    reach = 1.0 + float(np.max(np.abs(np.array(nk.extra["pbox"]))))
    succ, tries = 0, 8
    for s in range(tries):
        q = rng.uniform(a.model.lower, a.model.upper)
        p = to_int(pin_refs(a, q, np.zeros(n), np.zeros(n))["fk_position"], ta.f)
        q0 = np.clip(to_int(q + np.radians(2.0) * rng.choice([-1.0, 1.0], size=n), qa.f), lo, hi)
        qo, it = fl.ffi.new(f"int32_t[{n}]"), fl.ffi.new("int *")
        r = fn(fl.ffi.new("int32_t[3]", [int(c) for c in p]),
               fl.ffi.new(f"int32_t[{n}]", [int(c) for c in q0]), tol,
               a.model.newton.max_iterations, qo, it)
        assert r in (0, NOT_CONVERGED), (name, r)  # inside the domain: no CLAMPED
        if r != 0:
            continue
        succ += 1
        pd = pin_refs(a, np.array(list(qo), float) / FQ, np.zeros(n), np.zeros(n))["fk_position"]
        d = float(np.linalg.norm(pd - p / FP))
        assert d <= tol / FP + E + REL * reach, (name, s, d)
    assert succ > tries // 2, (name, succ)


# the small arms of each solver mode (least squares n = 1, 2; minimum norm n = 4): their
# fixed sources build with UBSan in a few seconds (the UR5's and the Panda's take 10 to
# 25 s); KR6GEN_FIXED_FUZZ_ALL=1 runs the harness on every arm with n != 3, 20000
# inputs each (pytest tests/test_arms.py -k sanitized)
FUZZ_ALL = os.environ.get("KR6GEN_FIXED_FUZZ_ALL") == "1"
SANITIZED = ("random1", "planar2", "scara")
FUZZ_C = r"""
#include <stdio.h>
#include <stdlib.h>
#include "%(h)s"
static unsigned long long s = 0x9E3779B97F4A7C15ull;
static unsigned long long nx(void) { s ^= s << 13; s ^= s >> 7; s ^= s << 17; return s; }
/* the box's ends, a few units inside them, anything at all (saturated), or inside */
static int32_t pick(int32_t lo, int32_t hi) {
    switch (nx() %% 8) {
    case 0: return lo;
    case 1: return hi;
    case 2: return (int32_t)(nx() >> 32);
    case 3: return (int32_t)((int64_t)lo + (int64_t)(nx() %% 3u));
    default: return (int32_t)((int64_t)lo + (int64_t)(nx() %% (unsigned long long)((int64_t)hi - lo + 1)));
    }
}
int main(void) {
    static const int32_t lo[%(n)d] = {%(lo)s}, hi[%(n)d] = {%(hi)s};
    static const int32_t vlo[3] = {%(vlo)s}, vhi[3] = {%(vhi)s};
    int32_t q[%(n)d], v[3], qd[%(n)d], p[3], t[3], q0[%(n)d];
    long i, damped = 0;
    int j, st, it;
    for (i = 0; i < %(iters)d; ++i) {
        for (j = 0; j < %(n)d; ++j) q[j] = pick(lo[j], hi[j]);
        for (j = 0; j < 3; ++j) v[j] = pick(vlo[j], vhi[j]);
        st = %(px)sjoint_velocity(q, v, qd);
        if ((st & ~(16 | 8)) != 0) { printf("status %%d\n", st); abort(); }
        damped += (st & 8) != 0;
        for (j = 0; j < %(n)d; ++j) if (qd[j] > %(dmax)d || qd[j] < -%(dmax)d) abort();
        if (i %% 8 == 0) {
            for (j = 0; j < %(n)d; ++j) q0[j] = pick(lo[j], hi[j]);
            (void)%(px)sfk_position(q0, p);
            for (j = 0; j < 3; ++j) t[j] = (i %% 32 == 0) ? (int32_t)(nx() >> 32) : p[j];
            for (j = 0; j < %(n)d; ++j) q0[j] = pick(lo[j], hi[j]);
            st = %(px)sik_newton(t, q0, (int32_t)(nx() %% 100000u) - 1000, (int)(nx() %% 40u) - 2, q, &it);
            if (st != 0 && st != 16 && st != %(nc)d) abort();
            for (j = 0; j < %(n)d; ++j) if (q[j] < lo[j] || q[j] > hi[j]) abort();
        }
    }
    printf("fuzz done: %%ld damped\n", damped);
    return 0;
}
"""


def test_fixed_solves_sanitized(name, tmp_path):
    """The fixed joint_velocity and ik_newton of a 3 x n J under UBSan with every int64 ->
    int32 narrowing checked (<P>X_CHECK_RANGE: an abort on overflow), on 4000 inputs at
    the domain's ends, just inside them, inside, and anywhere in int32 (saturated):
    statuses within OK, CLAMPED and DAMPED, damped results within the stated maximum,
    ik_newton's iterates within the joint limits whatever the target, tol and count."""
    import subprocess

    from conftest import need_tool
    from kr6gen.kernels import STATUS

    if name not in SANITIZED and not (FUZZ_ALL and arm(name).model.n != 3):
        pytest.skip(f"the sanitized run is over {', '.join(SANITIZED)} "
                    "(KR6GEN_FIXED_FUZZ_ALL=1: every arm with n != 3)")
    need_tool("gcc", "gcc")
    a = arm(name)
    fl = a.fixed
    fk = fl.by_name["joint_velocity"]
    qa, va = (x for x in fk.args if not x.out)
    oa = next(x for x in fk.args if x.out)
    px = fl.fs.prefix
    src = tmp_path / "fuzz.c"
    src.write_text(FUZZ_C % {
        "h": f"{a.model.prefix}.h", "n": a.model.n, "px": px,
        "lo": ", ".join(map(str, qa.lo_int)), "hi": ", ".join(map(str, qa.hi_int)),
        "vlo": ", ".join(map(str, va.lo_int)), "vhi": ", ".join(map(str, va.hi_int)),
        "dmax": round(fk.extra["dls"].xmax * 2 ** oa.f), "iters": 20000 if FUZZ_ALL else 4000,
        "nc": next(v for c, v, _ in STATUS if c == "E_NOT_CONVERGED")})
    exe = tmp_path / "fuzz"
    d = a.out / "fixed"
    r = subprocess.run(["gcc", "-std=c99", "-O1", "-fsanitize=undefined",
                        "-fno-sanitize-recover=all", f"-D{px.upper()}CHECK_RANGE", f"-I{d}",
                        str(src), str(d / f"{a.model.prefix}.c"), "-o", str(exe)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "fuzz done" in r.stdout, (r.stdout[-500:], r.stderr[-1500:])
