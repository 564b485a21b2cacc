"""The runtime payload kernels against the baked ones: `kr6gen check`'s rows.

At each of a few payloads p of the declared range (kr6gen.payload.PayloadRange:
the heaviest at a corner of the centre-of-mass box, the lightest, a random one),
the compiled `<name>_payload` kernel at p must equal the same term of the model
with p as its [payload] (kr6gen.payload.baked), derived the way the baked kernels
are (kr6gen.derive.serial.serial_from_model merges the payload into the last
body; recursive Newton-Euler for tau and for c, composite rigid bodies for D)
and evaluated, un-CSE'd, by the interpreter.  Tolerance per output and sample:
1.01 (B_C + B_I), B_C the running error bound of the kernel's block in the
variant's precision at that input, B_I that of the baked block in double; both
bound the distance to the same exact value (the dynamics of the model with p
baked), so their sum bounds the difference; 1.01 the bounds' own rounding.
"""

from __future__ import annotations

import numpy as np

from ..codegen.ir import build_block
from ..codegen.variants import VARIANTS
from ..derive import recursive as rec
from ..derive.binder import Binder
from ..derive.drive import drive_terms
from ..derive.serial import serial_from_model
from ..kernels import Kernel, KernelSet, array_names, base_names, trig_prologue
from ..payload import baked
from . import cases
from .bounds import Evaluator
from .check import CKernels, Row

BAKED = {"mass_matrix_payload": "D", "gravity_payload": "c", "inverse_dynamics_payload": "tau"}


def baked_block(model, name: str):
    """The un-CSE'd block of the baked model's term for runtime kernel `name`."""
    ser = serial_from_model(model)
    qd, qdd = ser.qd, ser.qdd
    drive = drive_terms(model, qd)
    B = Binder()
    if name == "mass_matrix_payload":
        exprs = drive.mass_matrix(rec.crba(ser, B))
    elif name == "gravity_payload":  # Newton-Euler at rest (the kernel: composite moments)
        exprs = rec.rnea(ser, B, qd=False, qdd=False)
    else:
        exprs = drive.torques(rec.rnea(ser, B), qdd)
    names = {**base_names(ser), **array_names(qd, "qd"), **array_names(qdd, "qdd")}
    outs = [(f"{BAKED[name]}[{i}]", e) for i, e in enumerate(exprs)]
    return build_block(outs, names, prologue=trig_prologue(ser), cse=False, defs=B.defs)


def check_payload_baked(ck: CKernels, ks: KernelSet, k: Kernel, n: int,
                        payloads: int = 3) -> Row:
    """See the module docstring: n joint samples at each of `payloads` payloads."""
    m = ks.model
    v = ck.v
    pool = m.payload_range.samples(max(payloads, 17))
    chosen = [pool[0], pool[1], pool[-1]][:payloads]
    q = cases.joint_samples(m, n)
    qd, qdd = cases.velocity_samples(m, n, seed=31)
    state = {"q": q, "qd": qd, "qdd": qdd}
    ins_names = [a.name for a in k.args if not a.out]
    f64 = VARIANTS["f64"]
    errs, ratios, tols, ok = [], [], [], True
    for p in chosen:
        p = v.np_dtype(p).astype(float)  # what the C sees, and the payload baked
        ins = [np.tile(p, (n, 1)) if a == "payload" else v.np_dtype(state[a]).astype(float)
               for a in ins_names]
        got = ck.expr(k, ins)
        env = {f"{a}[{i}]": x[:, i] for a, x in zip(ins_names, ins) for i in range(x.shape[1])}
        bc = Evaluator(v, env, np.float64 if v.name == "f64" else v.np_dtype).block(k.block)
        ref_block = baked_block(baked(m, p), k.name)
        bi = Evaluator(f64, env, np.float64).block(ref_block)
        targets = [t for t, _ in k.block.outputs]
        ref = np.stack([np.broadcast_to(bi[t][0], (n,)) for t in targets], axis=1)
        tol = np.stack([np.broadcast_to(1.01 * (bc[t][1] + bi[t][1]), (n,))
                        for t in targets], axis=1)
        err = np.abs(got - ref)
        ok &= bool(np.isfinite(got).all() and (err <= tol).all())
        errs.append(float(err.max()))
        tols.append(float(tol.max()))
        ratios.append(float(np.max(np.where(tol > 0, err / np.where(tol > 0, tol, 1),
                                            np.where(err > 0, np.inf, 0)))))
    return Row(v.name, f"{k.name} = baked", n * len(chosen), max(errs),
               f"the model with the payload baked, at {len(chosen)} payloads of the range "
               f"(running error bounds, max {max(tols):.2e})", ok, max(ratios))
