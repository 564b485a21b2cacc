"""Per-arm figures of the any-arm pipeline: for each arm of tests/arms.py, its
generation time, the f64 kernels' errors against Pinocchio (max |kr6gen - Pinocchio| /
max |Pinocchio| over 50 random states within the limits), operation counts and the
kernels each variant has. One JSON line per arm:

    cd tests && python arm_figures.py > arms.jsonl
"""
import sys, time, json
sys.path.insert(0, '.')
import numpy as np
import arms as A
from test_arms import pin_refs, states

out = []
for name in A.ARMS:
    t0 = time.perf_counter()
    a = A.arm(name)
    gen = time.perf_counter() - t0
    ck = a.c("f64")
    kern = {k.name: k for k in a.ks.kernels}
    q, qd, qdd = states(a, 50, seed=11)
    worst = {}
    for s in range(50):
        ref = pin_refs(a, q[s], qd[s], qdd[s])
        inputs = {"q": q[s], "qd": qd[s], "qdd": qdd[s]}
        for kn in ("fk_pose", "geometric_jacobian", "mass_matrix", "gravity", "inverse_dynamics"):
            k = kern[kn]
            ins = [inputs[x.name][None, :] for x in k.args if not x.out]
            got = ck.expr(k, ins)[0]
            r = ref[kn]
            e = np.max(np.abs(got - r)) / max(np.max(np.abs(r)), 1e-300)
            worst[kn] = max(worst.get(kn, 0.0), float(e))
    ops = {kn: kern[kn].ops.as_dict()["total"] for kn in ("mass_matrix", "gravity", "inverse_dynamics", "forward_dynamics") if kern[kn].ops is not None}
    man = json.loads(a.files["manifest.json"])
    counts = {v: len(man["variants"][v]["kernels"]) for v in ("f64", "f32", "fixed")}
    left = [(x["name"], x["reason"][:90]) for x in man["variants"]["fixed"]["left_out"]]
    row = dict(arm=name, n=a.model.n, kinds="".join(j.kind[0].upper() if hasattr(j, "kind") else "?" for j in a.model.joints),
               gen_s=round(gen, 1), ik=a.ks.geometry is not None, rel_err_f64=worst, ops=ops, kernels=counts, fixed_left_out=left)
    print(json.dumps(row), flush=True)
    A.release(name)
