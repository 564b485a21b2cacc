"""Baseline implementations of the same expressions, as C sources.

* CasADi's own C code generator: a CasADi SX Function is built from the IR op
  trees of the un-CSE'd block (kr6gen.codegen.ir.build_block(..., cse=False) on
  the kernel's spec: the trig of each joint is still computed once, as the
  prologue says), with CasADi's own common-subexpression elimination
  (Function option "cse", CasADi >= 3.6) where the installed CasADi has it,
  then written by casadi.CodeGenerator(..., {"with_header": True}).
* CasADi from the model: what a CasADi user would write without kr6gen. The
  robot as its URDF describes it (kr6gen.benchmarks.pin_model: joint
  placements, masses, centres of mass, central inertias), the chain of
  transforms multiplied out in CasADi SX, and the textbook Lagrangian built
  with CasADi's automatic differentiation: Jv_j = jacobian(p_cj, q), Jw_j from
  the joint axes, D = sum m Jv^T Jv + Jw^T R I R^T Jw, c = gradient(P, q),
  h = jacobian(D qd, q) qd - gradient(K, q), tau = D qdd + h + c; the same
  Function option "cse" and CodeGenerator options.
* SymPy's plain ccode: every output expression printed by
  sympy.printing.c.ccode with s_j, c_j replaced by sin(q_j), cos(q_j); no CSE.
* The floor: sin and cos of the joint angles a kernel needs, nothing else.

Each baseline is wrapped in a function with the f64 kernel's C signature, so
all implementations run through the same benchmark loop.
"""

from __future__ import annotations

from pathlib import Path

import sympy as sp

from ..codegen.ir import floatify
from ..kernels import Kernel
from .discover import Proto


def expression_kernel_ok(k: Kernel, proto: Proto | None) -> str | None:
    """None if the kernel can have expression baselines, else the reason."""
    if proto is None:
        return "not in generated/f64"
    if k.spec is None:
        return "procedural kernel (control flow in a template), no expression to hand over"
    outs = proto.outputs
    if len(outs) != 1 or outs[0].size is None or outs[0].ctype not in ("double",):
        return "not a single real output array"
    if any(a.size is None or a.ctype != "double" for a in proto.inputs):
        return "scalar or non-real inputs"
    targets = {t.split("[")[0] for t, _ in k.spec.outs}
    if targets != {outs[0].name}:
        return "spec targets do not match the prototype"
    return None


def unfused_block(k: Kernel):
    return k.spec.block()


# ---------------------------------------------------------------------------
# CasADi


def _casadi_options(notes: list[str]) -> dict:
    import casadi as ca

    try:
        x = ca.SX.sym("x")
        ca.Function("probe", [x], [ca.sin(x) + ca.sin(x)], {"cse": True})
        return {"cse": True}
    except Exception as e:  # older CasADi: no CSE
        notes.append(f"CasADi {ca.__version__} has no Function option cse ({e}); built without")
        return {}


def _casadi_write(stem: str, impl: str, made: list, outdir: Path, info: dict) -> None:
    """Generate <stem>.{c,h} from the (kernel, proto, Function) list and the
    wrappers bench_<impl>_<kernel> with the kr6gen signatures in <stem>_wrap.c."""
    import casadi as ca

    cg = ca.CodeGenerator(stem, {"with_header": True})
    wrap = [f"/* written by kr6gen/benchmarks/baselines.py: {impl} baselines with the",
            " * signatures of the kr6gen f64 kernels */", f'#include "{stem}.h"', ""]
    for k, proto, f in made:
        cg.add(f)
        name = f.name()
        out = proto.outputs[0]
        info["kernels"][k.name] = {"function": name, "instructions": int(f.n_instructions()),
                                   "sz_w": int(f.sz_w()), "sz_iw": int(f.sz_iw())}
        sig = proto.signature(f"bench_{impl}_{k.name}")
        body = [f"{sig}", "{",
                f"    const casadi_real *arg[{max(1, f.sz_arg())}];",
                f"    casadi_real *res[{max(1, f.sz_res())}];",
                f"    casadi_int iw[{max(1, f.sz_iw())}];",
                f"    casadi_real w[{max(1, f.sz_w())}];"]
        body += [f"    arg[{i}] = {a.name};" for i, a in enumerate(proto.inputs)]
        body += [f"    res[0] = {out.name};", f"    {name}(arg, res, iw, w, 0);", "}", ""]
        wrap += body
    cg.generate(str(outdir) + "/")
    (outdir / f"{stem}_wrap.c").write_text("\n".join(wrap))


def casadi_sources(kernels: list[tuple[Kernel, Proto]], outdir: Path) -> dict:
    """Write kr6_casadi.{c,h} and kr6_casadi_wrap.c (CasADi on kr6gen's expressions);
    return info for the report."""
    import casadi as ca

    from ..verify.interp import node_to_casadi

    notes: list[str] = []
    fn_opts = _casadi_options(notes)
    info = {"version": ca.__version__, "function_options": fn_opts,
            "codegen_options": {"with_header": True}, "kernels": {}}
    made = []
    for k, proto in kernels:
        b = unfused_block(k)
        syms = {a.name: ca.SX.sym(a.name, a.size) for a in proto.inputs}
        env = {f"{a.name}[{i}]": syms[a.name][i] for a in proto.inputs for i in range(a.size)}
        for t, n in b.temps:
            env[t] = node_to_casadi(n, env)
        out = proto.outputs[0]
        vals = [ca.SX(0)] * out.size
        for target, n in b.outputs:
            vals[int(target.split("[")[1].rstrip("]"))] = node_to_casadi(n, env)
        f = ca.Function(f"cs_{k.name}", [syms[a.name] for a in proto.inputs],
                        [ca.vertcat(*vals)], [a.name for a in proto.inputs], [out.name], fn_opts)
        made.append((k, proto, f))
    _casadi_write("kr6_casadi", "casadi", made, outdir, info)
    info["notes"] = notes
    return info


# The kernels the model-built CasADi baseline provides (the list:
# FK, Jacobians, D, h, c, inverse dynamics; and the energies)
CASADI_MODEL_KERNELS = ("fk_pose", "fk_position", "jacobian", "geometric_jacobian",
                        "mass_matrix", "coriolis", "gravity", "inverse_dynamics", "energy")


def casadi_model_exprs(model) -> dict:
    """The arm built natively in CasADi from its URDF-level description (joint
    placements, joint kinds and axes, masses, centres of mass, central inertias:
    kr6gen.benchmarks.pin_model): SX expressions of every kernel in
    CASADI_MODEL_KERNELS, with kr6gen's output layouts (row-major), keyed by
    kernel name; and the SX inputs.  Any serial chain: a revolute joint turns
    about its unit axis (Rodrigues' formula, so an axis along x, y or z gives
    the plain rotation), a prismatic one slides along it."""
    import casadi as ca
    import numpy as np

    from .pin_model import pin_model

    pm = pin_model(model)
    n = len(pm.bodies)
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)

    def motion(b, x):
        T = ca.SX.eye(4)
        ax = [float(v) for v in b.axis]
        if b.kind == "P":
            for i in range(3):
                if ax[i]:
                    T[i, 3] = ax[i] * x
            return T
        K = ca.DM([[0.0, -ax[2], ax[1]], [ax[2], 0.0, -ax[0]], [-ax[1], ax[0], 0.0]])
        K2 = ca.DM(np.array(K) @ np.array(K))
        T[:3, :3] = ca.DM.eye(3) + ca.sin(x) * K + (1 - ca.cos(x)) * K2  # Rodrigues
        return T

    T = ca.SX.eye(4)
    frames = []
    for j, b in enumerate(pm.bodies):
        T = ca.mtimes(ca.mtimes(T, ca.DM(b.placement)), motion(b, q[j]))
        frames.append(T)
    end = ca.mtimes(T, ca.DM(pm.end))
    p = end[:3, 3]
    g = ca.DM(pm.gravity)
    zs = [ca.mtimes(frames[j][:3, :3], ca.DM(b.axis)) if b.kind == "R" else ca.SX.zeros(3, 1)
          for j, b in enumerate(pm.bodies)]
    D = ca.SX.zeros(n, n)
    P = ca.SX(0)
    for j, b in enumerate(pm.bodies):
        F = frames[j]
        R = F[:3, :3]
        pc = ca.mtimes(F, ca.DM(np.append(b.com, 1.0)))[:3]
        Jv = ca.jacobian(pc, q)
        Jw = ca.horzcat(*[zs[i] if i <= j else ca.SX.zeros(3, 1) for i in range(n)])
        Iw = ca.mtimes(ca.mtimes(R, ca.DM(b.inertia)), R.T)
        D += b.mass * ca.mtimes(Jv.T, Jv) + ca.mtimes(ca.mtimes(Jw.T, Iw), Jw)
        P -= b.mass * ca.dot(g, pc)
    K = 0.5 * ca.dot(qd, ca.mtimes(D, qd))
    c = ca.gradient(P, q)
    h = ca.mtimes(ca.jacobian(ca.mtimes(D, qd), q), qd) - ca.gradient(K, q)
    rows = lambda M: ca.vertcat(*[M[i, k] for i in range(M.shape[0])  # noqa: E731
                                  for k in range(M.shape[1])])
    Jp = ca.jacobian(p, q)
    return {"inputs": {"q": q, "qd": qd, "qdd": qdd},
            "fk_pose": rows(end[:3, :]), "fk_position": p, "jacobian": rows(Jp),
            "geometric_jacobian": rows(ca.vertcat(Jp, ca.horzcat(*zs))),
            "mass_matrix": rows(D), "coriolis": h, "gravity": c,
            "inverse_dynamics": ca.mtimes(D, qdd) + h + c, "energy": ca.vertcat(K, P)}


def casadi_model_sources(kernels: list[tuple[Kernel, Proto]], model, outdir: Path) -> dict:
    """Write kr6_casadi_model.{c,h} and kr6_casadi_model_wrap.c; return info."""
    import casadi as ca

    notes: list[str] = []
    fn_opts = _casadi_options(notes)
    info = {"version": ca.__version__, "function_options": fn_opts,
            "codegen_options": {"with_header": True}, "kernels": {}}
    ex = casadi_model_exprs(model)
    made = []
    for k, proto in kernels:
        if k.name not in CASADI_MODEL_KERNELS:
            continue
        names = [a.name for a in proto.inputs]
        if any(nm not in ex["inputs"] for nm in names):
            notes.append(f"casadi_model {k.name}: unexpected inputs {names}; left out")
            continue
        out = ca.densify(ex[k.name])
        if out.numel() != proto.outputs[0].size or any(
                ex["inputs"][nm].numel() != a.size for nm, a in zip(names, proto.inputs)):
            notes.append(f"casadi_model {k.name}: sizes differ from the kr6gen kernel's; "
                         "left out")
            continue
        # dense: CasADi's C writes only the structural nonzeros of a sparse output
        # (the Jacobian's d p_z / d q1 is one), and the kr6gen layout has them all
        f = ca.Function(f"cm_{k.name}", [ex["inputs"][nm] for nm in names], [out], names,
                        [proto.outputs[0].name], fn_opts)
        made.append((k, proto, f))
    _casadi_write("kr6_casadi_model", "casadi_model", made, outdir, info)
    info["notes"] = notes
    return info


# ---------------------------------------------------------------------------
# SymPy ccode


def sympy_source(kernels: list[tuple[Kernel, Proto]], outdir: Path) -> dict:
    lines = ["/* written by kr6gen/benchmarks/baselines.py: SymPy's plain ccode of the",
             " * kernels' expressions, no CSE, sin/cos of the joint angles */",
             "#include <math.h>", ""]
    info = {"version": sp.__version__, "kernels": {}}
    for k, proto in kernels:
        outs, names, pro = k.spec
        pro_exprs = dict(pro)
        subs, ren = {}, {}
        for sym, cname in names.items():
            if cname in pro_exprs:
                subs[sym] = pro_exprs[cname]
            else:
                ren[sym] = sp.Symbol(cname)
        body = []
        for sym, e in k.spec.defs:  # the recursive derivations' named intermediates
            e2 = floatify(sp.sympify(e)).xreplace(subs).xreplace(ren)
            body.append("    const double " + sp.ccode(e2, assign_to=str(sym), standard="C99")
                        .strip())
            ren[sym] = sp.Symbol(str(sym))
        for target, e in outs:
            e2 = floatify(sp.sympify(e)).xreplace(subs).xreplace(ren)
            body.append("    " + sp.ccode(e2, assign_to=target, standard="C99"))
        lines += [proto.signature(f"bench_sympy_{k.name}"), "{", *body, "}", ""]
        info["kernels"][k.name] = {"chars": sum(len(x) for x in body)}
    (outdir / "sympy_ccode.c").write_text("\n".join(lines))
    return info


# ---------------------------------------------------------------------------
# The floor


def _angle_joints(node) -> tuple[int, ...] | None:
    """(i,) for q[i], (i, j) for q[i] + q[j]; None for anything else."""
    if node[0] == "var" and node[1].startswith("q["):
        return (int(node[1][2:-1]),)
    if node[0] == "add":
        a, b = _angle_joints(node[1]), _angle_joints(node[2])
        if a and b:
            return tuple(sorted(a + b))
    return None


def trig_spec(k: Kernel, per_joint: bool = False) -> tuple | None:
    """The sin and cos calls of the kernel's blocks, ((fn, joints), ...), e.g.
    (("sin", (1,)), ("cos", (1,))) for sin and cos of q2, (("sin", (1,)), ("cos",
    (1, 2))) for sin q2 and cos(q2 + q3); per_joint: the block the fixed-point
    variant lowers (one sin and cos per joint). None without such calls."""
    main = (k.block_per_joint if per_joint and k.block_per_joint else k.block)
    calls = set()
    for b in ([main] if main else []) + list(k.blocks.values()):
        for _, node in b.temps:
            if node[0] == "call" and node[1] in ("sin", "cos"):
                js = _angle_joints(node[2])
                if js:
                    calls.add((node[1], js))
    return tuple(sorted(calls, key=_spec_key)) or None


def _spec_key(call):
    # by angle, sin before cos: the floor stores out[] in this order, and glibc's
    # merged sincos runs 26% slower when the cosine is stored first (measured)
    return (call[1], call[0] != "sin")


def joints_spec(joints) -> tuple:
    """sin and cos of each joint."""
    return tuple((fn, (j,)) for j in sorted(joints) for fn in ("sin", "cos"))


def spec_joints(spec) -> tuple[int, ...]:
    return tuple(sorted({j for _, js in spec for j in js}))


def trig_joints(k: Kernel) -> tuple[int, ...] | None:
    """Joints (0-based) whose angles the kernel's sin and cos take."""
    spec = trig_spec(k)
    return spec_joints(spec) if spec else None


def floor_name(spec) -> str:
    """sincos_q2q3 for sin and cos of each of q2, q3; else e.g. sin_q2_cos_q2q3."""
    if spec == joints_spec(spec_joints(spec)):
        return "sincos_" + "".join(f"q{j + 1}" for j in spec_joints(spec))
    return "_".join(f"{fn}_" + "".join(f"q{j + 1}" for j in js) for fn, js in spec)


def floor_what(spec) -> str:
    if spec == joints_spec(spec_joints(spec)):
        return "sin+cos of " + ", ".join(f"q{j + 1}" for j in spec_joints(spec))
    return ", ".join(f"{fn}(" + " + ".join(f"q{j + 1}" for j in js) + ")" for fn, js in spec)


def _angle_name(js) -> str:
    return "".join(f"q{j + 1}" for j in js)


def has_table(source_text: str, prefix: str) -> bool:
    """Whether generated float kernels compute sin and cos from kr6gen's table
    (older generations, and other generators, call libm)."""
    return f"{prefix}_sincos_[" in source_text


def floor_source(variant: str, ctype: str, specs: list[tuple], n: int,
                 sincos: str | None = None, table: bool = True) -> str:
    """The sin and cos of each trig spec (trig_spec) as the kernels compute them:
    for float variants the inline table evaluation kr6gen prints into the
    kernels (kr6gen.codegen.trig), and libm's sin/cos (sinf/cosf) as a reference
    (bench_floor_<variant>_libm_<name>); with table=False (kernels that call
    libm) libm's under both names; for fixed point the variant's own sincos
    function (e.g. kr6x_sincos) of each joint."""
    f = "f" if ctype == "float" else ""
    lines = [f"/* written by kr6gen/benchmarks/baselines.py: the trig floor ({variant}) */",
             "#include <math.h>", "#include <stdint.h>", ""]
    if sincos:
        lines += [f"void {sincos}({ctype} a, {ctype} *s, {ctype} *c);", ""]
        for spec in specs:
            js = spec_joints(spec)
            lines += [f"void bench_floor_{variant}_{floor_name(spec)}(const {ctype} q[{n}], "
                      f"{ctype} out[{2 * len(js)}])", "{"]
            lines += [f"    {sincos}(q[{j}], &out[{2 * i}], &out[{2 * i + 1}]);"
                      for i, j in enumerate(js)]
            lines += ["}", ""]
        specs = []
    elif table:
        from ..codegen.trig import table_for
        from ..codegen.variants import F32, F64

        tab = table_for(F64 if ctype == "double" else F32)
        lines += tab.table_c("bench_sincos_tab_") + [""]
    for spec in (specs if table else []):
        js = spec_joints(spec)
        lines += [f"void bench_floor_{variant}_{floor_name(spec)}(const {ctype} q[{n}], "
                  f"{ctype} out[{len(spec)}])", "{"]
        lines += [f"    const {ctype} x{j} = q[{j}];" for j in js]
        by_angle: dict = {}
        for fn, angle in spec:
            by_angle.setdefault(angle, set()).add(fn)
        for angle, fns in by_angle.items():
            nm = _angle_name(angle)
            lines += ["    " + line for line in tab.expand(
                "bench_sincos_tab_", " + ".join(f"x{j}" for j in angle), nm,
                f"s_{nm}" if "sin" in fns else None, f"c_{nm}" if "cos" in fns else None,
                f"{', '.join(sorted(fns))} of {nm}")]
        for i, (fn, angle) in enumerate(spec):
            lines += [f"    out[{i}] = {fn[0]}_{_angle_name(angle)};"]
        lines += ["}", ""]
    for spec, name in [(sp_, f"libm_{floor_name(sp_)}") for sp_ in specs] + \
            ([] if table else [(sp_, floor_name(sp_)) for sp_ in specs]):
        js = spec_joints(spec)
        lines += [f"void bench_floor_{variant}_{name}(const {ctype} q[{n}], "
                  f"{ctype} out[{len(spec)}])", "{"]
        # read q first: a store to out could alias q, which would keep the compiler
        # from merging sin and cos of one angle into one sincos call
        lines += [f"    const {ctype} x{j} = q[{j}];" for j in js]
        for i, (fn, angle) in enumerate(spec):
            arg = " + ".join(f"x{j}" for j in angle)
            lines += [f"    out[{i}] = {fn}{f}({arg});"]
        lines += ["}", ""]
    lines += [f"void bench_noop_{variant}(const {ctype} q[{n}], {ctype} out[{n}])", "{"]
    lines += [f"    out[{i}] = q[{i}];" for i in range(n)] + ["}", ""]
    return "\n".join(lines)
