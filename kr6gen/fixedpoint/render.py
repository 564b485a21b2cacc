"""The fixed-point variant: lower every kernel, render templates/fixed/, report bounds.

Entry points (the lead wires them into kr6gen.generate and the CLI):

    fixed_files(ks, domain=None)   -> {"fixed/<prefix>.h": ..., "fixed/<prefix>.c": ...}
    fixed_bounds_table(ks, domain=None) -> [(kernel, output, Q format, bound), ...]

Both are deterministic: no timestamps, no hashing-dependent order (the Blocks
are already canonical; everything here iterates lists in kernel order).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import jinja2

from .. import encoders
from ..codegen.render import model_lines
from ..kernels import STATUS, KernelSet, LagrangeForm
from ..paths import TEMPLATE_DIR as _TEMPLATES
from .analysis import Counts, FixedPointError
from .domain import FixedDomain
from .elementary import Atan2, SinCos, make_atan2, make_sincos
from .ik import S_MIN, analyse_ik, ik_args
from .newton import lower_ik_newton
from .solve import lower_forward_dynamics, lower_joint_velocity, tau_domain, v_domain
from .solve_n import lower_joint_velocity_n, v_domain_n
from .expr import FxArg, FxKernel, angle_format, lower_expr_kernel

TEMPLATE_DIR = _TEMPLATES / "fixed"

CLAMPED = ("CLAMPED", 16, "flag: an input lay outside the declared domain and was saturated "
                          "to it")
# the float variants' E_INPUT text names non-finite inputs, which int32_t arguments
# cannot be: here it is an integer selector outside its documented set
E_INPUT_FIXED = "error: invalid input (an int selector outside its documented values, e.g. " \
                "the IK branch); outputs: see the function"
FIXED_STATUS = [(n, v, E_INPUT_FIXED if n == "E_INPUT" else d)
                for n, v, d in list(STATUS[:4]) + [CLAMPED] + list(STATUS[4:])]


@dataclass
class FixedSet:
    prefix: str  # C symbol prefix, e.g. "kr6x_"
    domain: FixedDomain
    sincos: SinCos
    kernels: list[FxKernel]
    skipped: list[tuple[str, str]]  # (kernel, reason) not generated in fixed point
    atan2: Atan2 | None = None
    derived: dict | None = None  # derived input domains: tau, v, p


def build_fixed(ks: KernelSet, domain: FixedDomain | None = None) -> FixedSet:
    """The fixed-point set of the kernels over the domain (the model's when None),
    once per kernel set and domain: kept in the kernel set's memo, so it goes with it."""
    key = ("fixed", domain)
    if key in ks.memo and ks.memo[key][0] is ks.kernels:
        return ks.memo[key][1]
    dom = domain or FixedDomain.from_model(ks.model)
    intervals = {a: dom.intervals(a) for a in ("q", "qd", "qdd")}
    if ks.model.payload_range is not None:  # the runtime payload kernels' argument
        intervals["payload"] = ks.model.payload_range.parameter_box()
    fq = angle_format(intervals["q"])
    px = ks.model.prefix + "x_"
    sc = make_sincos(fq, px + "sincos")
    at = make_atan2(px + "atan2")
    kernels, skipped = [], []
    by, derived = {}, {}

    def lower(k, fn, *args):
        """fn(*args), or the kernel skipped with the analysis's reason: a model
        whose ranges one fixed-point kernel cannot hold (a longer arm, a heavier
        payload) still gets the others, and the header and `kr6gen generate`
        say which is missing and why."""
        try:
            fk = fn(*args)
        except FixedPointError as e:
            why = str(e)
            skipped.append((k.name, why if why.startswith(f"kernel {k.name}") else
                            f"kernel {k.name}: {why}"))
            return None
        kernels.append(fk)
        by[fk.name] = fk
        return fk

    for k in ks.kernels:
        if k.block is not None:
            # one sin and cos per joint (an angle sum can leave the Q2.29 angles)
            kp = dataclasses.replace(k, block=k.block_per_joint) if k.block_per_joint else k
            kp = dataclasses.replace(kp, doc=kp.doc + LagrangeForm.doc_lines([kp.block]))
            lower(k, lower_expr_kernel, kp, intervals, sc)
    names = {k.name for k in ks.kernels}
    for k in ks.kernels:
        if k.block is not None:
            continue
        if k.blocks_per_joint:  # as above: one sin and cos per joint
            k = dataclasses.replace(k, blocks={**k.blocks, **k.blocks_per_joint})
        k = dataclasses.replace(k, doc=k.doc + LagrangeForm.doc_lines(k.blocks.values()))
        if k.name == "forward_dynamics":
            if "inverse_dynamics" not in by:
                skipped.append((k.name, "needs the fixed-point inverse dynamics' tau box"))
                continue
            try:
                intervals["tau"] = tau_domain(by["inverse_dynamics"])
            except FixedPointError as e:
                skipped.append((k.name, f"kernel {k.name}: {e}"))
                continue
            derived["tau"] = intervals["tau"]
            lower(k, lower_forward_dynamics, k, intervals, sc)
        elif k.name == "ik":
            if "fk_position" not in by:
                skipped.append((k.name, "needs the fixed-point forward kinematics' box"))
                continue
            if lower(k, lower_ik, k, by["fk_position"], at):
                derived["p"] = by["ik"].extra["pbox"]
        elif k.name == "joint_velocity" and ks.model.n != 3:
            # a 3 x n J: the Gram-matrix solve and the damped QR (kr6gen.fixedpoint.solve_n)
            try:
                intervals["v"] = v_domain_n(k, ks.model.n, intervals, sc)
            except FixedPointError as e:
                why = str(e).replace("kernel joint_velocity (v domain): ", "")
                skipped.append((k.name, f"kernel {k.name}: the wrist velocities' box: {why}"))
                continue
            derived["v"] = intervals["v"]
            lower(k, lower_joint_velocity_n, k, intervals, sc)
        elif k.name == "joint_velocity":
            try:
                intervals["v"] = v_domain(k, intervals, sc)
            except FixedPointError as e:
                why = str(e).replace("kernel joint_velocity (v domain): ", "")
                skipped.append((k.name, f"kernel {k.name}: the wrist velocities' box: {why}"))
                continue
            derived["v"] = intervals["v"]
            lower(k, lower_joint_velocity, k, intervals, sc)
        elif k.name == "ik_newton" and {"fk_position", "joint_velocity"} <= names:
            continue  # lowered below, once joint_velocity is
        elif k.name == "ik_pose_newton":
            from ..ik.pose_newton import FIXED_POINT_REASON

            skipped.append((k.name, FIXED_POINT_REASON))
        else:
            skipped.append((k.name, k.fixed_reason
                            or "procedural kernel: not yet generated in fixed point"))
    for k in ks.kernels:
        if k.name == "ik_newton" and {"fk_position", "joint_velocity"} <= names:
            missing = [n for n in ("fk_position", "joint_velocity") if n not in by]
            if missing:
                skipped.append((k.name, f"needs the fixed-point {' and '.join(missing)}, "
                                        f"which this variant leaves out"))
                continue
            if lower(k, lower_ik_newton, k, by["fk_position"], by["joint_velocity"],
                     ks.model.newton.max_iterations) and "p" not in derived:
                derived["p"] = by["ik_newton"].extra["pbox"]
    order = {k.name: i for i, k in enumerate(ks.kernels)}
    kernels.sort(key=lambda k: order[k.name])
    fs = FixedSet(px, dom, sc, kernels, skipped, at, derived)
    ks.memo[key] = (ks.kernels, fs)
    return fs


def lower_ik(k, fkp: FxKernel, at: Atan2) -> FxKernel:
    qa = next(a for a in fkp.args if a.name == "q")
    qlim = list(zip(qa.lo_int, qa.hi_int))
    oa = next(a for a in fkp.args if a.out)
    info = analyse_ik(k, list(zip(oa.lo, oa.hi)), qlim, at, qa.f)
    pp = info.parts
    # the band in cos t2 as a band in r: d cos t2 / dr = r / (L3 L4) at each rim
    L3, L4 = k.consts["L3"], k.consts["L4"]
    rim_s = pp["band"] * L3 * L4 / (L3 + L4)
    rim_f = (f"{pp['band'] * L3 * L4 / abs(L3 - L4):.3g} m at the folded arm's rim"
             if L3 != L4 else  # r^2 = 2 L3 L4 (1 + cos t2): the band is sqrt(2 L3 L4 band)
             f"{math.sqrt(2 * L3 * L4 * pp['band']):.3g} m at the folded arm's rim")
    # the fixed variant's own text (the float doc speaks of non-finite inputs): the
    # statuses and outputs of templates/fixed/ik.c.j2
    doc = [
        "Joint angles q (eq. 2) that put the wrist centre at p.",
        "branch: bit 0 = 1 elbow down (t2 > 0), 0 elbow up (t2 < 0, KUKA's working posture);",
        "        bit 1 = 1 over the shoulder (t0 = atan2(y, x) + pi).",
        "Angles are wrapped into the joint limits where possible: q1 to the representative",
        "nearest q_prev[0] (saturated to the joint limits). q_prev also gives q1 on the base",
        "axis and the outputs on E_UNREACHABLE and E_SHOULDER_AXIS: q = q_prev, saturated",
        "to the joint limits. branch outside 0..3: E_INPUT, q = q_prev as given (nothing",
        "saturated, no flag), as in the f64 and f32 variants.",
        "Returns 0, a sum of flags (>0), or an error (<0).",
        "Integer law-of-cosines form (kr6gen.fixedpoint.ik): exact rho, r2, correctly",
        "rounded square roots and divisions, the proven kr6x_atan2.",
        "Bounds below (angles on the circle, modulo 2 pi) hold on the sub-domain S (q[0]'s",
        "at every target with a status >= 0 without BASE_AXIS, atan2 of the exact p):",
        f"target reachable with |sin t2| >= {S_MIN:g} (not within {math.degrees(math.asin(S_MIN)):.2f} deg of the",
        f"stretched or folded arm) and rho = |(x, y)| > {pp['POS_RES']:g} m + 2^-31 m (off the",
        "base axis). Outside S the statuses and angles are those of the f64 and f32 variants'",
        f"method without an accuracy claim. Position resolution {pp['POS_RES']:g} m: base axis",
        "rho <= it (BASE_AXIS), shoulder axis r <= it (E_SHOULDER_AXIS), boundary band",
        f"|cos t2| >= 1 - {pp['band']:.3g} (BOUNDARY): in position, the band's width is",
        f"{rim_s:.3g} m at the stretched arm's rim (r = L3 + L4) and {rim_f}",
        "(r = |L3 - L4|): a target that far inside the hole is served with BOUNDARY and",
        "that residual. p and q_prev outside their boxes",
        "are saturated (CLAMPED). On LIMITS the angle is the representative nearest the",
        "reference (q_prev[0] for q1, the middle of the range for q2, q3), moved by whole",
        f"turns into [-{2.0 ** (31 - qa.f):g}, {2.0 ** (31 - qa.f):g}) rad if it lies beyond the angle format {qa.qname}.",
        "A target farther than L2 + L3 + L4 + 2^-10 m from the base axis is out of reach in",
        "both families: E_UNREACHABLE before any arithmetic."]
    fk = FxKernel(k.name, k.brief, doc, ik_args(k, info, qlim, qa.f), [], Counts(),
                  ["OK", "BOUNDARY", "BASE_AXIS", "LIMITS", "CLAMPED", "E_UNREACHABLE",
                   "E_SHOULDER_AXIS", "E_INPUT"], template="ik.c.j2")
    fk.extra = {"consts": info.consts, "pbox": info.pbox, "parts": info.parts,
                "bounds_title": "error bounds on S, |result - exact| on the circle [rad]:"}
    return fk


def environment() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATE_DIR)),
                              undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                              trim_blocks=True, lstrip_blocks=True, autoescape=False)


def _g(x: float) -> str:
    return format(x, ".3e")


def _num(x: float) -> str:
    return format(x, ".6g")


def c_param(a: FxArg) -> str:
    if a.ctype == "int":
        return f"int {a.name}"
    if a.ctype == "intp":
        return f"int *{a.name}"
    if not a.pointer:
        return f"int32_t {a.name}"
    return f"{'' if a.out else 'const '}int32_t {a.name}[{a.size}]"


def arg_doc(a: FxArg) -> list[str]:
    if a.ctype in ("int", "intp"):
        return [f"{'out' if a.out else 'in '} {a.name}: {a.doc}"]
    dim = f"[{a.size}]" if a.size > 1 else ""
    if not a.out:
        rng = ", ".join(f"[{_num(lo)}, {_num(hi)}]" for lo, hi in zip(a.lo, a.hi))
        return [f"in  {a.name}{dim}: {a.doc}",
                f"      {a.qname} (int32 = value * 2^{a.f}); domain {rng}; saturated"]
    return [f"out {a.name}{dim}: {a.doc}",
            f"      {a.qname} (value = int32 * 2^-{a.f})"]


def bound_lines(a: FxArg) -> list[str]:
    out = []
    const = a.constant or [False] * len(a.bounds)
    for i, (b, lo, hi, c) in enumerate(zip(a.bounds, a.lo, a.hi, const)):
        out.append(f"{a.name}[{i}] {a.qname}: |err| <= {_g(b)}   range [{_num(lo)}, {_num(hi)}]"
                   + ("   (a constant: its rounding to the format, the same at every input)"
                      if c else ""))
    return out


def fix_prefix(text: str, px: str) -> str:
    return text.replace("kr6x_", px).replace("KR6X_", px.upper())


def kernel_ctx(k: FxKernel, px: str, fs=None) -> dict:
    argdoc = [line for a in k.args for line in arg_doc(a)]
    text = ""
    if k.template:
        P = px.upper()
        text = environment().get_template(k.template).render(
            prefix=px, P=P, c=k.extra["consts"], header=f"{px[:-2]}.h",
            atan2=fs.atan2.name, k={"name": px + k.name, "brief": k.brief})
        text = fix_prefix(text, px)
    return {
        "text": text,
        "bounds_title": k.extra.get("bounds_title", "error bounds over the domain, |result - "
                                                    "exact|, in the output's units:"),
        "name": px + k.name,
        "brief": k.brief,
        "doc": k.doc,
        "argdoc": argdoc,
        "statuses": [px.upper() + s for s in k.statuses],
        "bounds": [line for a in k.args if a.out and a.bounds for line in bound_lines(a)],
        "ops": k.counts.text() if not k.template else "integer control flow in templates/fixed/"
                + k.template + (f" ({k.extra['cost']})" if "cost" in k.extra else ""),
        "ret": "int",
        "params": ", ".join(c_param(a) for a in k.args),
        "body": [fix_prefix(line, px) for line in k.lines],
        "statics": [fix_prefix(line, px) for line in k.statics],
    }


def fixed_files(ks: KernelSet, domain: FixedDomain | None = None) -> dict[str, str]:
    """The fixed-point variant's files, relative to generated/."""
    fs = build_fixed(ks, domain)
    m = ks.model
    px = fs.prefix
    P = px.upper()
    sc = fs.sincos
    dom = fs.domain
    dlines = [f"q[{i}] in [{_num(lo)}, {_num(hi)}] rad (joint limits)"
              for i, (lo, hi) in enumerate(dom.q)]
    dlines += [f"|qd[{i}]| <= {_num(v)} rad/s (max speed)" for i, v in enumerate(dom.qd)]
    dlines += [f"|qdd[{i}]| <= {_num(v)} rad/s^2 (max acceleration)"
               for i, v in enumerate(dom.qdd)]
    der = fs.derived or {}
    if "tau" in der:
        dlines.append("tau[i] within " + ", ".join(f"[{_num(lo)}, {_num(hi)}]" for lo, hi in
                                                       der["tau"]) + " N m: the interval")
        dlines.append("  bound of the inverse dynamics D qdd + h + c over the (q, qd, qdd) domain")
    if "p" in der:
        dlines.append("p[i] within " + ", ".join(f"[{_num(lo)}, {_num(hi)}]" for lo, hi in
                                                  der["p"]) + " m: the interval bound")
        dlines.append("  of the forward kinematics over the joint limits (the workspace box)")
    if "v" in der:
        dlines.append("v[i] within " + ", ".join(f"[{_num(lo)}, {_num(hi)}]" for lo, hi in
                                                  der["v"]) + " m/s: the interval bound")
        dlines.append("  of J(q) qd over the (q, qd) domain")
    for name, why in fs.skipped:
        dlines.append(f"not in this variant: {name} ({why})")
    macros, seen = [(f"{P}N_JOINTS", str(m.n), "joints, the length of q")], {}
    if any(dr is not None for dr in m.friction_drives):
        macros.append((f"{P}TAU_FRICTION", "1", "inverse_dynamics' tau includes the drives' "
                       "friction tau_f(qd) (the model's [joints.drive]), forward_dynamics "
                       "subtracts it"))
    for k in fs.kernels:
        for a in k.args:
            if a.ctype != "q":
                continue
            if not a.out and a.name in seen and seen[a.name] != (a.f, a.lo_int, a.hi_int):
                # one macro set per input name: every kernel that takes it must agree
                raise AssertionError(f"input {a.name} of {k.name}: another format or box "
                                     f"than in the kernels before it")
            if not a.out and a.name not in seen:
                seen[a.name] = (a.f, a.lo_int, a.hi_int)
                A = a.name.upper()
                macros.append((f"{P}{A}_FRAC", str(a.f), f"{a.name}: {a.qname}"))
                for i in range(a.size):
                    macros.append((f"{P}{A}{i}_MIN", str(a.lo_int[i]), f"{a.name}[{i}] >= "
                                   f"{_num(a.lo_int[i] / 2 ** a.f)}"))
                    macros.append((f"{P}{A}{i}_MAX", str(a.hi_int[i]), f"{a.name}[{i}] <= "
                                   f"{_num(a.hi_int[i] / 2 ** a.f)}"))
            elif a.out:
                KO = f"{P}{k.name.upper()}_{a.name.upper()}"
                macros.append((f"{KO}_FRAC", str(a.f), f"{k.name} output {a.name}: {a.qname}"))
                # the stated bounds as integers, for run-time checks and tests
                for i, b in enumerate(a.bounds):
                    macros.append((f"{KO}{i}_ERR", str(math.ceil(b * 2 ** a.f)),
                                   f"|{a.name}[{i}] - exact| <= this 2^-{a.f}"
                                   + (" on S (q[0]: at every success off the base axis)"
                                      if k.name == "ik" else
                                      " (regular branch)" if k.name == "joint_velocity" else "")))
                if k.name == "joint_velocity":
                    dls = k.extra["dls"]
                    macros.append((f"{KO}_DAMPED_MAX", str(round(dls.xmax * 2 ** a.f)),
                                   f"|{a.name}[i]| <= this 2^-{a.f} on DAMPED (saturated there)"))
        if "guarantee" in k.extra:
            ta = next(a for a in k.args if a.name == "target")
            macros.append((f"{P}{k.name.upper()}_GUARANTEE", str(math.ceil(k.extra["guarantee"]
                                                                          * 2 ** ta.f)),
                           f"on success |FK(q) - target| <= tol + this 2^-{ta.f}"))
    # which kernels this model's variant has (a kernel whose ranges the integers
    # cannot hold is left out, see "not in this variant" above): for #if in callers
    for k in fs.kernels:
        macros.append((f"{P}HAS_{k.name.upper()}", "1", f"{px}{k.name} is in this variant"))
    ctx = {
        "macros": [{"name": n, "value": v, "doc": d} for n, v, d in macros],
        "conversions": conversions(fs),
        "encoders": encoders.fixed_functions(m, px, q_frac(fs)),
        "prefix": px,
        "P": P,
        "guard": f"{P}FIXED_H",
        "robot": m.name,
        "model_file": Path(m.path).name,
        "model_sha256": m.digest,
        "model_lines": model_lines(m),
        "n_joints": m.n,
        "header": f"{m.prefix}.h",
        "domain_source": dom.source,
        "domain": dlines,
        "statuses": [{"name": f"{P}{n}", "value": v,
                      "doc": d if any(n in k.statuses for k in fs.kernels) else
                      d + " (no kernel of this variant returns it; defined as in the f64 "
                          "and f32 variants)"} for n, v, d in FIXED_STATUS],
        "sincos": {"name": sc.name, "fin": f"Q{31 - sc.fa}.{sc.fa}", "bound": _g(sc.bound),
                   "e_red": _g(sc.parts["reduction"]),
                   "e_approx": _g(sc.parts["taylor_and_coefficients"]),
                   "e_horner": _g(sc.parts["horner"]), "ops": sc.counts.text(),
                   "c": sc.consts, "lines": [fix_prefix(x, px) for x in sc.lines]},
        "kernels": [kernel_ctx(k, px, fs) for k in fs.kernels],
        "atan2": None if fs.atan2 is None or not any(k.name == "ik" for k in fs.kernels) else {
            "name": fs.atan2.name, "bound": _g(fs.atan2.bound), "c": fs.atan2.consts,
            "lines": [fix_prefix(x, px) for x in fs.atan2.lines], "ops": fs.atan2.counts.text(),
            "parts": {k: _g(v) for k, v in fs.atan2.parts.items()}},
    }
    env = environment()
    out = {}
    ctx["uses"] = _used_helpers(env, ctx, px)
    for tpl, fname in (("fixed.h.j2", f"{m.prefix}.h"), ("fixed.c.j2", f"{m.prefix}.c")):
        ctx["template"] = f"fixed/{tpl}"
        out[f"fixed/{fname}"] = env.get_template(tpl).render(**ctx)
    return out


# which output feeds which input: (kernel, output) -> the inputs of the same quantity
FEEDS = {("fk_position", "p"): ("p", "target"), ("ik", "q"): ("q", "q_prev", "q_init"),
         ("ik_newton", "q"): ("q", "q_prev", "q_init"), ("inverse_dynamics", "tau"): ("tau",),
         ("forward_dynamics", "qdd"): ("qdd",), ("joint_velocity", "qd"): ("qd",)}


def q_frac(fs: FixedSet) -> int:
    """The fraction bits of q, the joint coordinates every kernel takes alike."""
    return next(a.f for k in fs.kernels for a in k.args if a.name == "q" and not a.out)


def conversions(fs: FixedSet) -> dict:
    """The header's conversion macros: SI to and from every argument's format, and from
    each output to every input of the same quantity (forward dynamics' qdd, Q9.22 for
    the KR 6, to the inverse dynamics' qdd, Q3.28) through kr6x_rescale."""
    P = fs.prefix.upper()
    ins, outs = {}, []
    for k in fs.kernels:
        for a in k.args:
            if a.ctype != "q":
                continue
            if a.out:
                outs.append((k.name, a))
            else:
                ins.setdefault(a.name, a)
    si = []
    for name, a in ins.items():
        A = f"{P}{name.upper()}"
        si.append({"from": f"{A}_FROM_SI(x)", "to": f"{A}_TO_SI(n)", "scale": float(2 ** a.f),
                   "doc": f"{name}: {a.qname}"})
    for kname, a in outs:
        A = f"{P}{kname.upper()}_{a.name.upper()}"
        si.append({"from": None, "to": f"{A}_TO_SI(n)", "scale": float(2 ** a.f),
                   "doc": f"{kname} output {a.name}: {a.qname}"})
    chain = []
    for kname, a in outs:
        for dst in FEEDS.get((kname, a.name), ()):
            if dst not in ins:
                continue
            d = ins[dst]
            src = f"{P}{kname.upper()}_{a.name.upper()}_FRAC"
            how = ("the same format: exact" if d.f == a.f else
                   f"{a.qname} to {d.qname}: " +
                   (f"exact within +-{2.0 ** (31 - d.f):g}, saturated beyond" if d.f > a.f
                    else "rounded once"))
            chain.append({"name": f"{P}{dst.upper()}_FROM_{kname.upper()}_{a.name.upper()}(n)",
                          "body": f"{fs.prefix}rescale((n), {src}, {P}{dst.upper()}_FRAC)",
                          "doc": f"output {a.name} of {kname} as input {dst}: {how}"})
    return {"si": si, "chain": chain}


HELPERS = ("sat_", "div_", "recip_", "isqrt_")  # static helpers of fixed.c.j2 emitted only if called


def _used_helpers(env, ctx, px: str) -> set[str]:
    """The static helpers the source calls: a model whose variant leaves out the
    solves (speeds of 1e20 deg/s, 1000 m links) must not define unused static
    functions (-Wunused-function under -Werror). Rendered with all of them, then
    without those nobody calls, until none is dropped (recip_ calls div_)."""
    uses = set(HELPERS)
    while True:
        text = env.get_template("fixed.c.j2").render(**{**ctx, "uses": uses,
                                                          "template": "fixed/fixed.c.j2"})
        called = {h for h in uses if text.count(f"{px}{h}(") > 1}  # more than its definition
        if called == uses:
            return uses
        uses = called


def fixed_bounds_table(ks: KernelSet, domain: FixedDomain | None = None) -> list:
    """[(kernel, output, Q format, bound), ...] for every output of every fixed kernel."""
    fs = build_fixed(ks, domain)
    rows = [("sincos", "sin, cos", "Q1.30", fs.sincos.bound)]
    if fs.atan2 is not None and any(k.name == "ik" for k in fs.kernels):
        rows.append(("atan2", "angle", "Q2.29", fs.atan2.bound))  # emitted with the IK
    for k in fs.kernels:
        for a in k.args:
            if a.out and a.bounds:
                for i, b in enumerate(a.bounds):
                    rows.append((k.name, f"{a.name}[{i}]", a.qname, b))
        if "guarantee" in k.extra:  # ik_newton: |FK(q) - target| - tol on a success [m]
            fmt = next(a.qname for a in k.args if a.name == "target")  # tol's and p's format
            rows.append((k.name, "|FK(q) - target| - tol", fmt, k.extra["guarantee"]))
    return rows
