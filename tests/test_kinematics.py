"""Symbolic kinematics: eq. (2) against eq. (10), the Jacobian against derivatives."""

from __future__ import annotations

import casadi as ca
import numpy as np
import sympy as sp

from kr6gen.codegen.ir import build_block
from kr6gen.codegen.variants import F64
from kr6gen.symbolic import kinematics as kin
from kr6gen.symbolic.chain import Chain
from kr6gen.verify import cases
from kr6gen.verify.bounds import evaluate_block
from kr6gen.verify.interp import block_function, call


def test_eq2_equals_eq10_under_the_angle_mapping(model):
    """Symbolically, with the lengths as symbols: t0 = q1, t1 = q2 + pi/2, t2 = q3 - pi/2."""
    ch = Chain(model, numeric=False)
    p = kin.fk_position(ch).subs(ch.trig_subs())
    L = [ch.length_symbols[k] for k in ("L1", "L2", "L3", "L4")]
    q1, q2, q3 = ch.q
    p10 = kin.eq10_position(*L, q1, q2 + sp.pi / 2, q3 - sp.pi / 2)
    assert all(sp.simplify(sp.expand_trig(a - b)) == 0 for a, b in zip(p, p10))
    # and eq. (2) literally, as docs/PAPER.md section 1 writes it
    br = L[1] - L[2] * sp.sin(q2) + L[3] * sp.cos(q2 + q3)
    lit = [sp.cos(q1) * br, sp.sin(q1) * br, L[0] + L[2] * sp.cos(q2) + L[3] * sp.sin(q2 + q3)]
    assert all(sp.simplify(sp.expand_trig(a - b)) == 0 for a, b in zip(p, lit))


def test_jacobian_is_the_derivative_of_fk(model):
    ch = Chain(model, numeric=False)
    subs = ch.trig_subs()
    p = kin.fk_position(ch).subs(subs)
    J = kin.jacobian(ch).subs(subs)
    assert sp.simplify(J - p.jacobian(ch.q)) == sp.zeros(3, 3)


def test_jacobian_against_errata_and_det(model, geo):
    """docs/PAPER.md section 1: J in eq. (10) angles and det J = -L3 L4 r sin t2."""
    ch = Chain(model, numeric=False)
    L1, L2, L3, L4 = (ch.length_symbols[k] for k in ("L1", "L2", "L3", "L4"))
    J = kin.jacobian(ch).subs(ch.trig_subs())
    t0, t1, t2 = sp.symbols("t0 t1 t2", real=True)
    Jt = J.subs({ch.q[0]: t0, ch.q[1]: t1 - sp.pi / 2, ch.q[2]: t2 + sp.pi / 2})
    r = L2 + L3 * sp.cos(t1) + L4 * sp.cos(t1 + t2)
    a = L3 * sp.sin(t1) + L4 * sp.sin(t1 + t2)
    s12, c12 = sp.sin(t1 + t2), sp.cos(t1 + t2)
    ref = sp.Matrix([[-r * sp.sin(t0), -a * sp.cos(t0), -L4 * s12 * sp.cos(t0)],
                     [r * sp.cos(t0), -a * sp.sin(t0), -L4 * s12 * sp.sin(t0)],
                     [0, L3 * sp.cos(t1) + L4 * c12, L4 * c12]])
    assert sp.simplify(sp.expand_trig(Jt - ref)) == sp.zeros(3, 3)
    assert sp.simplify(sp.expand_trig(Jt.det() + L3 * L4 * r * sp.sin(t2))) == 0


def test_jacobian_against_the_exact_derivative_of_the_fk(model, ks):
    """The generated Jacobian's spec, evaluated in double, within its running error bound
    of the exact derivative of the FK spec: mpmath differentiates the FK numerically at
    40 digits (its own error near 1e-30, far below the bounds), independently of
    SymPy's symbolic diff that produced the Jacobian."""
    import mpmath
    import sympy as sp

    k_fk = next(k for k in ks.kernels if k.name == "fk_position")
    k_j = next(k for k in ks.kernels if k.name == "jacobian")
    outs, names, pro = k_fk.spec
    sym = {str(s): s for s in names}
    trig = {sym[name]: e for name, e in pro}
    qsym = [s for s, c in names.items() if c.startswith("q[")]
    fk = [sp.lambdify(qsym, e.subs(trig), modules="mpmath") for _, e in outs]
    qs = np.vstack([cases.joint_samples(model, 60), cases.singular_configs(model, ks.geometry)])
    outs_j, names_j, pro_j = k_j.spec
    ours = build_block(outs_j, names_j, prologue=pro_j, cse=False)
    mine = call(block_function("j", ours, {"q": 3}, "J", 9), qs)
    b = evaluate_block(ours, F64, {f"q[{i}]": qs[:, i] for i in range(3)})
    worst = 0.0
    with mpmath.workdps(40):
        for n, q in enumerate(qs):
            x = [mpmath.mpf(float(v)) for v in q]
            for i in range(3):
                for j in range(3):
                    def along(t, i=i, j=j):
                        y = list(x)
                        y[j] = t
                        return fk[i](*y)
                    exact = mpmath.diff(along, x[j])
                    err = abs(float(mine[n, 3 * i + j] - exact))
                    bound = float(np.broadcast_to(b[f"J[{3 * i + j}]"][1], (len(qs),))[n])
                    assert err <= 1.01 * bound + 1e-300, (q, i, j, err, bound)
                    worst = max(worst, err / bound if bound else 0.0)
    print(f"J against the exact derivative: max err / bound {worst:.3f}")


def test_jacobian_against_casadi_ad(model, ks):
    """CasADi differentiates the FK graph itself; our Jacobian must agree within the
    sum of the two evaluations' running error bounds (ours, and the AD graph's,
    bounded by 4x ours: AD's graph is the FK graph plus one chain-rule layer)."""
    k_fk = next(k for k in ks.kernels if k.name == "fk_position")
    k_j = next(k for k in ks.kernels if k.name == "jacobian")
    outs, names, pro = k_fk.spec
    fk = block_function("fk", build_block(outs, names, prologue=pro, cse=False), {"q": 3}, "p", 3)
    q = ca.SX.sym("q", 3)
    jac_ad = ca.Function("jad", [q], [ca.jacobian(fk(q), q).T.reshape((9, 1))])
    qs = np.vstack([cases.joint_samples(model, 500), cases.singular_configs(model, ks.geometry)])
    ad = call(jac_ad, qs)  # column-major reshape of J^T = row-major J
    outs, names, pro = k_j.spec
    ours = build_block(outs, names, prologue=pro, cse=False)
    fj = block_function("j", ours, {"q": 3}, "J", 9)
    mine = call(fj, qs)
    env = {f"q[{i}]": qs[:, i] for i in range(3)}
    b = evaluate_block(ours, F64, env)
    bound = np.stack([np.broadcast_to(b[f"J[{i}]"][1], (len(qs),)) for i in range(9)], axis=1)
    assert np.all(np.abs(ad - mine) <= 1.01 * 5 * bound + 1e-300)
