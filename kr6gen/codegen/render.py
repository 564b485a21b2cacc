"""Render a KernelSet into C through the Jinja2 templates of templates/.

Templates see only strings and numbers: every expression is printed here, by
the variant's printer, before the template is rendered.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import jinja2
import numpy as np

from ..kernels import STATUS, Kernel, KernelSet, LagrangeForm
from ..model import domain_box
from .. import encoders
from ..paths import TEMPLATE_DIR
from ..verify.trig_table import trig_ulps
from .ir import Block, Node
from .trig import RANGE, guard_lines, table_for
from .variants import FloatVariant, position_resolution, reach_band


# The static helpers of templates/helpers.c.j2 each procedural template calls.
USES = {
    "ik.c.j2": {"finite_n", "wrap", "atan2"},
    "ik_newton.c.j2": {"finite", "finite_n", "dls", "wrap"},
    "ik_pose_newton.c.j2": {"finite", "finite_n", "wrap", "atan2"},
    "joint_velocity.c.j2": {"finite_n", "dls"},
    "forward_dynamics.c.j2": {"finite_n"},
    # the closed-form pose IK writes its own helpers (kr6gen.ik.opw.USES, which
    # tests/test_six_axis.py holds equal to this entry)
    "ik_opw.c.j2": set(),
}


def _template_uses(template: str | None) -> set[str]:
    return set(USES.get(template, set()))


def uses(k: Kernel, model) -> set[str]:
    """The helpers a kernel's template calls (the Newton loop wraps angles only if
    the arm has a revolute joint)."""
    out = _template_uses(k.template)
    if k.template in ("ik_newton.c.j2", "ik_pose_newton.c.j2") and \
            not any(j.revolute for j in model.joints):
        out.discard("wrap")
    return out


def environment() -> jinja2.Environment:
    if not TEMPLATE_DIR.is_dir():
        raise RuntimeError(f"templates not found at {TEMPLATE_DIR} (the package's link to the "
                           "repository's templates/): reinstall kr6gen (pip install -e . from "
                           "its repository, or pip install of a wheel built from it)")
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATE_DIR)),
                              undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                              trim_blocks=True, lstrip_blocks=True, autoescape=False)


def _trig_base(sin_name: str | None, cos_name: str | None, used: set[str]) -> str:
    """The suffix naming a sin/cos expansion's temporaries: (s2, c2) -> 2,
    (None, c23) -> 23; the whole name if that suffix is taken."""
    one = sin_name or cos_name
    base = one[1:] if one[0] in "sc" and one[1:] else one
    if base in used or (sin_name and cos_name and sin_name[1:] != cos_name[1:]):
        base = one
    used.add(base)
    return base


def block_lines(b: Block, v: FloatVariant, table: str) -> list[str]:
    """The block's C. A temporary sin(x) or cos(x) (the blocks' trig prologue)
    becomes the inline table evaluation of kr6gen.codegen.trig, sin and cos of
    the same x sharing it; a sin or cos anywhere else would silently be
    libm's and is refused."""
    tab = table_for(v)
    trig: dict[Node, dict[str, str]] = {}
    for name, node in b.temps:
        if node[0] == "call" and node[1] in ("sin", "cos"):
            trig.setdefault(node[2], {})[node[1]] = name
    lines: list[str] = []
    done: set[Node] = set()
    bases: set[str] = set()
    temp_line: dict[str, list[str]] = {}
    for name, node in b.temps:
        if node[0] == "call" and node[1] in ("sin", "cos"):
            arg = node[2]
            if arg in done:
                continue
            done.add(arg)
            names = trig[arg]
            s, c = names.get("sin"), names.get("cos")
            what = ", ".join(x for x in (s, c) if x)
            fns = " and ".join(f for f, x in (("sin", s), ("cos", c)) if x)
            lines += tab.expand(table, v.expr(arg), _trig_base(s, c, bases), s, c,
                                f"{what} = {fns} of {v.expr(arg)}")
            continue
        if _has_trig(node):
            raise ValueError(f"{name}: sin/cos inside an expression; the blocks take them "
                             "from the trig prologue")
        if b.order:
            temp_line[name] = [f"{name} = {v.expr(node)};"]
        else:
            lines.append(f"const {v.ctype} {name} = {v.expr(node)};")
    for target, node in b.outputs:
        if _has_trig(node):
            raise ValueError(f"{target}: sin/cos inside an expression")
        temp_line[target] = [f"{target} = {v.expr(node)};"]
        if not b.order:
            lines += temp_line[target]
    if b.order:
        # the trig expansions first (the block's prologue), then the given order;
        # C89 (the f64 variant) declares before the first statement, so the
        # temporaries are declared here and assigned where the order puts them
        decl = [name for name in b.order if name in temp_line and not name.endswith("]")]
        row: list[str] = []
        for name in decl:
            if row and len(", ".join(row + [name])) > 80:
                lines.append(f"{v.ctype} {', '.join(row)};")
                row = []
            row.append(name)
        if row:
            lines.append(f"{v.ctype} {', '.join(row)};")
        for name in b.order:
            lines += temp_line.pop(name, [])
        if temp_line:
            raise ValueError(f"the block's order leaves out {sorted(temp_line)[:3]}")
    return lines


def _has_trig(n: Node) -> bool:
    if n[0] == "call" and n[1] in ("sin", "cos"):
        return True
    return any(isinstance(a, tuple) and _has_trig(a) for a in n[1:])


def c_param(a, v: FloatVariant, prefix: str) -> str:
    t = v.ctype if a.ctype == "real" else "int"
    if not a.pointer:
        return f"{t} {a.name}"
    if a.size == 1:
        return f"{t} *{a.name}"
    return f"{'' if a.out else 'const '}{t} {a.name}[{a.size}]"


_CALL_RE = re.compile(r"\b(sin|cos|sqrt|atan2|atan|floor|fabs)f?\s*\(")
_HELPER_RE = re.compile(r"\b\w+_(dls|ldl3|wrap|atan2|sincos)_\s*\(")
_BINOP_RE = re.compile(r"(?<=[\w\)\]])\s*([-+*/])=?\s*(?=[\w\(\.])")


def source_ops(c_text: str) -> dict[str, int]:
    """Arithmetic written in a template's C (comments stripped): binary + - * /
    (compound assignments included) and libm calls, each counted once as it
    stands in the source (a loop body counts once)."""
    text = re.sub(r"/\*.*?\*/", "", c_text, flags=re.S)
    text = re.sub(r"#.*", "", text)
    out = {"arith": len(_BINOP_RE.findall(text))}
    for m in _CALL_RE.finditer(text):
        out[m.group(1)] = out.get(m.group(1), 0) + 1
    for m in _HELPER_RE.finditer(text):
        out[m.group(1) + "_"] = out.get(m.group(1) + "_", 0) + 1
    return out


def ops_text(k: Kernel, template_c: str | None) -> str:
    if k.template is None:
        return k.ops.text()
    src = source_ops(template_c or "")
    parts = [f"{n} {f}" for f, n in sorted(src.items()) if f != "arith"]
    extra = f"{src['arith']} arithmetic operators" + (", " + ", ".join(parts) if parts else "")
    note = " (counted as written: loop bodies once, helpers_ by name, not expanded)"
    if k.blocks:
        return f"CSE'd blocks {k.ops.text()}; around them in the template: {extra}{note}"
    return f"template: {extra}{note}"


def stated(bound: float) -> str:
    """A computed bound as a header states it: times 1 + 2^-40 (the bound is itself
    computed in double, relative error far below that), rounded up to 2 digits."""
    return round_up(bound * (1.0 + 2.0 ** -40))


def round_out(lo: float, hi: float, digits: int = 6) -> str:
    """[lo, hi] printed to `digits` significant digits, rounded outwards: the printed
    interval contains the one computed."""
    from decimal import ROUND_CEILING, ROUND_FLOOR, Context, Decimal

    a = Context(prec=digits, rounding=ROUND_FLOOR).create_decimal(Decimal(repr(lo)))
    b = Context(prec=digits, rounding=ROUND_CEILING).create_decimal(Decimal(repr(hi)))
    return f"[{float(a):.{digits}g}, {float(b):.{digits}g}]"


def round_up(x: float, digits: int = 2) -> str:
    """x rounded UP to `digits` significant digits: a stated bound never understates."""
    from decimal import ROUND_CEILING, Context, Decimal

    d = Context(prec=digits, rounding=ROUND_CEILING).create_decimal(Decimal(repr(x)))
    return format(float(d), f".{digits}g")


def _n(x: float) -> str:
    """A model number as the headers print it: 10 significant digits (every digit a
    model file gives; the rounding noise of a derived value, 2.0000000000000004 from
    a pseudo-inertia, is not printed)."""
    return format(float(x), ".10g")


def model_lines(model) -> list[str]:
    """Every number of the model the header's kernels come from: the lengths and the
    chain, the declared domain of the accuracy statements (joint, speed and
    acceleration limits), gravity, each link's and the payload's mass, centre of
    mass and inertia, and the Newton IK's settings.  The strings printed here
    (names, chain factors) passed kr6gen.fields.text_problem."""
    from ..inertia import central_from_pseudo

    out = ["lengths " + ", ".join(f"{k} = {_n(v)} m" for k, v in sorted(model.lengths.items())),
           "chain " + " ".join(f.text for f in model.chain)]
    for i, j in enumerate(model.joints):
        u = "rad" if j.revolute else "m"
        out.append(f"q[{i}] in [{j.lower:.6g}, {j.upper:.6g}] {u} (joint limits), "
                   f"|qd[{i}]| <= {j.max_speed:.6g} {u}/s, |qdd[{i}]| <= {j.max_accel:.6g} {u}/s^2")
    out.append("gravity (" + ", ".join(_n(g) for g in model.gravity) + ") m/s^2 in the "
               "base frame")
    out.append("links (frame: joint = just after the joint's rotation, link = Fu's link "
               "frame, end = the end frame;")
    out.append("  inertia: the tensor about the centre of mass, off-diagonals -integral "
               "x y dm):")
    for li in list(model.links) + ([model.payload] if model.payload else []):
        m, c, Ic = central_from_pseudo(li.J)
        out.append(f"  {li.name}: {_n(m)} kg at ({', '.join(_n(x) for x in c)}) m, "
                   f"{li.frame} frame")
        out.append("    " + ("point mass" if not np.any(Ic) else "inertia " + ", ".join(
            f"{a} {_n(Ic[r, k])}" for a, r, k in (
                ("xx", 0, 0), ("yy", 1, 1), ("zz", 2, 2), ("xy", 0, 1), ("xz", 0, 2),
                ("yz", 1, 2))) + " kg m^2"))
    if model.payload is None:
        out.append("  no payload")
    if getattr(model, "payload_range", None) is not None:
        from ..payload import range_lines

        out.extend("  " + x for x in range_lines(model.payload_range))
    nt = model.newton
    out.append(f"Newton IK: tolerance {_n(nt.tolerance)} m, at most {nt.max_iterations} "
               f"iterations, steps of at most {_n(math.degrees(nt.max_step))} deg;")
    out.append(f"  damped below sigma_min(J) = {_n(nt.sigma_damping)} m/rad (lambda up to "
               f"{_n(nt.lambda_max)} m/rad), fading below a residual of "
               f"{_n(nt.damping_residual)} m")
    return out


def joint_macros(model, P: str, literal) -> list[dict]:
    """The header's joint macros: P N_JOINTS, and per joint i (as in q[i]) its limits
    Qi_MIN, Qi_MAX, its speed and acceleration bounds QDi_MAX, QDDi_MAX and, where the
    model gives one, its effort limit TAUi_MAX, in SI units (rad or m), each printed
    as a literal of the variant's type."""
    out = [{"name": f"{P}N_JOINTS", "value": str(model.n), "doc": "joints, the length of q"}]
    for i, j in enumerate(model.joints):
        u = "rad" if j.revolute else "m"
        what = f"q[{i}]" + (f" ({j.label})" if j.label else "")
        out += [{"name": f"{P}Q{i}_MIN", "value": literal(j.lower), "doc": f"{what} lower limit [{u}]"},
                {"name": f"{P}Q{i}_MAX", "value": literal(j.upper), "doc": f"{what} upper limit [{u}]"},
                {"name": f"{P}QD{i}_MAX", "value": literal(j.max_speed),
                 "doc": f"|qd[{i}]| bound [{u}/s]"},
                {"name": f"{P}QDD{i}_MAX", "value": literal(j.max_accel),
                 "doc": f"|qdd[{i}]| bound [{u}/s^2]"}]
        if j.max_effort is not None:
            out.append({"name": f"{P}TAU{i}_MAX", "value": literal(j.max_effort),
                        "doc": f"|tau[{i}]| effort limit [{'N m' if j.revolute else 'N'}]"})
    return out


def _memo(ks: KernelSet, key: tuple, fn):
    """fn(), once per derived kernels and declared domain (the bounds depend on
    nothing else): the header and the manifest (kr6gen.manifest) state the same
    bounds, computed once.  Kept in the kernel set's memo, so they go with it."""
    at = ("bounds", tuple(sorted(domain_box(ks.model).items())))
    entry = ks.memo.get(at)
    if entry is None or entry[0] is not ks.kernels:
        entry = ks.memo[at] = (ks.kernels, {})
    if key not in entry[1]:
        entry[1][key] = fn()
    return entry[1][key]


def block_bounds(k: Kernel, ks: KernelSet, v: FloatVariant) -> dict[str, float]:
    """{output element: sound bound on |computed - exact|} of an expression kernel
    over the declared domain."""
    return _block_analysis(k, ks, v)[0]


def block_peak(k: Kernel, ks: KernelSet, v: FloatVariant) -> float:
    """The largest magnitude any value of the block reaches over the domain
    (against the type's largest: no bound is stated where it overflows)."""
    return _block_analysis(k, ks, v)[1]


def _block_analysis(k: Kernel, ks: KernelSet, v: FloatVariant):
    from ..verify.bounds import domain_bounds, expression_split

    split = expression_split(k.block)
    return _memo(ks, ("block", k.name, v.name),
                 lambda: domain_bounds(k.block, v, domain_box(ks.model), split, with_peak=True))


def fd_bound(ks: KernelSet, v: FloatVariant):
    """The forward dynamics' FdBound (kr6gen.verify.solve_bounds), once per variant."""
    from ..verify.solve_bounds import forward_dynamics_bound

    return _memo(ks, ("forward_dynamics", v.name), lambda: forward_dynamics_bound(ks, v))


def accuracy_text(k: Kernel, ks: KernelSet, v: FloatVariant) -> str | None:
    """A sound bound on |output - exact| over the declared domain (expression kernels)."""
    if k.name == "forward_dynamics":
        return forward_dynamics_accuracy(ks, v)
    if k.accuracy_of is not None:
        return k.accuracy_of(v)
    if k.block is None:
        return None
    b, peak = block_bounds(k, ks, v), block_peak(k, ks, v)
    out = next(a for a in k.args if a.out)
    if peak >= v.max_value:
        return overflow_text(v, peak)
    return (f"|{out.name}[i] - exact| <= {stated(max(b.values()))} {out.unit} for every q within the joint "
            f"limits{', |qd| within the speed limits' if any(a.name == 'qd' for a in k.args) else ''}"
            f"{', |qdd| within the acceleration limits' if any(a.name == 'qdd' for a in k.args) else ''}"
            f"{', the payload within the declared range' if any(a.name == 'payload' for a in k.args) else ''}"
            f" (running error analysis over the domain; {trig_note(v)})")


def overflow_text(v: FloatVariant, peak: float) -> str:
    """The statement of a kernel whose values, over the declared domain, reach the
    type's largest value: none (the computed code may overflow to Inf there)."""
    return (f"not stated: over the declared domain its values (intermediates included) "
            f"reach {round_up(peak)}, beyond the largest {v.ctype} ({v.max_value:.3g}); "
            f"near there it overflows to Inf (narrower speed, acceleration or mass "
            f"limits, or the f64 variant, avoid that)")


def trig_note(v: FloatVariant) -> str:
    return (f"the table's sin and cos within {round_up(trig_ulps(v), 4)} * "
            f"2^-{53 if v.ctype == 'double' else 24} absolute")


def forward_dynamics_accuracy(ks: KernelSet, v: FloatVariant) -> str:
    """The forward dynamics' statement: block and L diag(d) L^T solve, over the
    joint and speed limits and the torques of the inverse dynamics over the domain."""
    fb = fd_bound(ks, v)
    taus = ", ".join(round_out(lo, hi) for lo, hi in fb.tau_box)
    if fb.bound is None:
        return f"not stated: {fb.reason}"
    return (f"|qdd[i] - exact| <= {stated(max(fb.bound))} rad/s^2 for every q within the "
            "joint limits, |qd| within the speed limits and tau within the torques of the "
            f"inverse dynamics over the domain ({taus} N m) (running error analysis over the "
            f"domain, the L diag(d) L^T solve included; {trig_note(v)})")


def unread_inputs(k: Kernel, body: list[str]) -> list[str]:
    """An expression kernel's body, opened by `(void)x;` for each input it does not
    read: a model can make an output constant (zero gravity: c = 0 whatever q),
    and an unused parameter would fail -Wextra -Werror."""
    unread = [a.name for a in k.args if not a.out
              and not any(re.search(rf"\b{a.name}\[", line) for line in body)]
    # after the block: C89 wants the block's declarations first
    return body + [f"(void){name}; /* this model's {k.name} does not depend on {name} */"
                   for name in unread]


def _rot_small(v: FloatVariant) -> float:
    """The largest power of 2 d with d^5/5! < u/10 (f64: 2^-10, f32: 2^-5)."""
    d = 1.0
    while d ** 5 / 120 >= v.u / 10:
        d /= 2
    return d


def kernel_context(k: Kernel, ks: KernelSet, v: FloatVariant) -> dict:
    kc = _kernel_context(k, ks, v)
    if k.context_of is not None:
        kc.update(k.context_of(v, ks.model.prefix))
    return kc


def _kernel_context(k: Kernel, ks: KernelSet, v: FloatVariant) -> dict:
    prefix = ks.model.prefix + "_"
    table = prefix + "sincos_"
    ret = "int" if k.returns_status else "void"
    params = ", ".join(c_param(a, v, prefix) for a in k.args)
    consts = {name: v.literal(val) for name, val in sorted(k.consts.items())}
    res = position_resolution(v, ks.geometry)
    consts["POS_RES"] = v.literal(res)
    consts["POS_RES2"] = v.literal(res * res)
    if k.name == "ik":
        for name, r2 in reach_band(v, ks.geometry).items():
            if r2 is not None:
                consts[f"R2_{name}"] = v.literal(r2)
    return {
        "name": prefix + k.name,
        "brief": k.brief,
        "doc": k.doc + LagrangeForm.doc_lines([k.block, *k.blocks.values()]),
        "ret": ret,
        "params": params,
        "args": [{"name": a.name, "doc": a.doc, "out": a.out, "size": a.size} for a in k.args],
        "statuses": [f"{ks.model.prefix.upper()}_{s}" for s in k.statuses],
        "ops": k.ops.text(),  # replaced for procedural kernels in render()
        "accuracy": accuracy_text(k, ks, v),
        "body": unread_inputs(k, block_lines(k.block, v, table)) if k.block else [],
        "blocks": {n: block_lines(b, v, table) for n, b in sorted(k.blocks.items())},
        "c": consts,
        "defines": [{"name": f"{ks.model.prefix.upper()}_{n}",
                     "value": str(val(v)) if is_int else v.literal(val(v)), "doc": doc}
                    for n, (val, is_int, doc) in sorted(k.defines.items())],
        "template": k.template,
        "n": ks.model.n,
        "rev": [j for j in range(ks.model.n) if ks.model.joints[j].revolute],
        "pri": [j for j in range(ks.model.n) if not ks.model.joints[j].revolute],
        "all_rev": all(j.revolute for j in ks.model.joints),
    }


def dls_context(ks: KernelSet, v: FloatVariant, table: str) -> dict:
    """The damped least-squares helper's blocks (kernels.dls_blocks), printed."""
    from ..kernels import dls_blocks

    d = dls_blocks(ks.model.n)
    return {"n": d["n"], "m": d["m"], "nc": d["nc"], "ng": d["ng"],
            **{part: block_lines(d[part], v, table) for part in ("measure", "regular", "frob",
                                                                  "damped")}}


def render(ks: KernelSet, v: FloatVariant) -> dict[str, str]:
    env = environment()
    m = ks.model
    P = m.prefix.upper()
    ctx = {
        "prefix": m.prefix + "_",
        "P": P + "_",
        "guard": f"{P}_{v.name.upper()}_H",
        # the other float variant's guard: the two declare the same names
        "other_guard": f"{P}_{'F32' if v.name == 'f64' else 'F64'}_H",
        "other_variant": "f32" if v.name == "f64" else "f64",
        "robot": m.name,
        "model_file": Path(m.path).name,
        "model_sha256": m.digest,
        "v": {"name": v.name, "title": v.title, "T": v.ctype, "std": v.std,
              "pos_res": v.literal(position_resolution(v, ks.geometry))},
        "f": {n: v.fn(n) for n in ("sin", "cos", "sqrt", "atan2", "atan", "floor", "fabs")},
        "statuses": [{"name": f"{P}_{n}", "value": val, "doc": d} for n, val, d in STATUS],
        "kernels": [kernel_context(k, ks, v) for k in ks.kernels],
        "notes": ks.notes,
        "model_lines": model_lines(m),
        "n_joints": m.n,
        "joint_macros": joint_macros(m, P + "_", v.literal),
        "encoder_macros": encoders.float_macros(m, P + "_", v),
        "header": f"{m.prefix}.h",
        "mant": 53 if v.ctype == "double" else 24,
        "lit": {"zero": v.literal(0.0), "one": v.literal(1.0), "two": v.literal(2.0),
                "half": v.literal(0.5), "pi": v.literal(math.pi), "half_pi": v.literal(math.pi / 2), "two_pi": v.literal(2 * math.pi),
                "inv_two_pi": v.literal(1 / (2 * math.pi)), "eps16": v.literal(16 * v.u),
                "pd_tol": v.literal(64 * v.u), "huge": v.literal(1e30),
                "max": "DBL_MAX" if v.ctype == "double" else "FLT_MAX",  # <float.h>
                "sixteenth": v.literal(1 / 16),
                "s3": v.literal(-1 / 6), "s5": v.literal(1 / 120), "s7": v.literal(-1 / 5040),
                "c2": v.literal(-1 / 2), "c4": v.literal(1 / 24), "c6": v.literal(-1 / 720),
                "c8": v.literal(1 / 40320),
                # Newton's short rotation, |d| <= rot_small: truncation d^5/5! (sin; cos:
                # d^6/6!, smaller) below u/10 of the variant (f64: 2^-10, f32: 2^-5)
                "rot_small": v.literal(_rot_small(v)),
                "rot_small_err": "below " + round_up(_rot_small(v) ** 5 / 120)},
        "uses": sorted(set().union(*(uses(k, m) for k in ks.kernels))),
        "dls": dls_context(ks, v, m.prefix + "_sincos_"),
    }
    # sin and cos in a template: the same inline table evaluation as the blocks'
    # (declarations: the template opens a block for them)
    tab = table_for(v)
    template_trig: list[str] = []

    counting = [False]

    def sincos(arg: str, base: str, s: str, c: str) -> list[str]:
        template_trig.append(arg)
        if counting[0]:  # one table evaluation, counted by name as the helpers are
            return [f"{m.prefix}_sincos_({arg});"]
        return tab.expand(m.prefix + "_sincos_", arg, base, s, c,
                          f"{s}, {c} = sin and cos of {arg}")

    ctx["sincos"] = sincos
    # procedural kernels: count what their template writes, outside the CSE'd blocks
    counting[0] = True
    for kc, k in zip(ctx["kernels"], ks.kernels):
        if k.template:
            body = env.get_template(k.template).render(**ctx, k={**kc, "blocks": {
                n: [] for n in kc["blocks"]}})
            kc["ops"] = ops_text(k, body)
    counting[0] = False
    uses_trig = bool(template_trig) or any(
        _has_trig(n) for k in ks.kernels
        for b in ([k.block] if k.block else []) + list(k.blocks.values())
        for _, n in b.temps + b.outputs)
    ctx["trig"] = {"table": tab.table_c(m.prefix + "_sincos_") if uses_trig else [],
                   "n": tab.n, "h": f"1/{round(1 / tab.h)}", "range": v.literal(RANGE).rstrip("F"),
                   "ulps": round_up(trig_ulps(v), 4), "bytes": tab.nbytes,
                   "guards": guard_lines(v, m.prefix + "_")}
    out = {}
    for tpl, fname in (("kernels.h.j2", f"{m.prefix}.h"), ("kernels.c.j2", f"{m.prefix}.c")):
        ctx["template"] = tpl
        out[fname] = env.get_template(tpl).render(**ctx)
    return out
