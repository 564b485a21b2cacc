"""manifest.json: what a generated folder holds, for tools (never parse the C).

Written by every generation beside the sources (generated/manifest.json), built
from the KernelSet and the FixedSet as a plain dict:

    _generated_by   "kr6gen; do not edit" (the file's first key: kr6gen.generate
                    recognises its own manifest by it)
    format          this layout's version (FORMAT)
    generator       {"name": "kr6gen", "version"}
    model           name, file name, full sha256 and the 16-digit digest every
                    header states, the prefix, and every number of the model
                    (SI units: m, rad, kg, s)
    domain          the declared domain of the accuracy statements (q, qd, qdd;
                    the fixed-point variant's derived tau, p, v boxes)
    variants        f64, f32, fixed: files, prefix, C type and standard, the
                    status codes {name: value} (fixed point adds CLAMPED), and per
                    kernel: symbol, returns, arguments (direction, shape, unit,
                    C type; fixed point: Q format, fraction bits, range,
                    saturation limits, bound per output element), the status
                    codes it returns, operation count, the stated bound;
                    the fixed variant's header macros (formats, saturation
                    limits) and the kernels it left out with the reason
    golden          the golden vectors' files
    files           {relative path: {"sha256", "bytes"}} of every other file

Deterministic: keys sorted, floats printed by json as repr (shortest round
trip), no timestamp; the same model and kr6gen give the same bytes.
`kr6gen generate --check` compares it like any file, `kr6gen check` reads the
model it names, and `changes` turns two manifests into the summary
`kr6gen generate` prints.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from pathlib import Path

from . import __version__

FORMAT = 1
NAME = "manifest.json"

# a unit from an argument's doc when the kernel did not set one: "... [rad]"
_UNIT = re.compile(r"\[([^\[\]]+)\]")


def _unit(a) -> str:
    if a.unit:
        return a.unit
    found = _UNIT.findall(a.doc)
    return found[0] if found else ""


def _num(x) -> float | int:
    """A JSON number: ints stay ints; floats must be finite (json prints repr)."""
    if isinstance(x, bool):
        raise TypeError("manifest: a bool where a number belongs")
    if isinstance(x, int):
        return x
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"manifest: non-finite number {x}")
    return x


def _nums(xs) -> list:
    return [_num(x) for x in xs]


def _as_stated(x: float, fmt: str) -> float:
    """A computed number as the header prints it (e.g. ".3e"): the manifest states
    what the header states, not the last bits of an interval analysis, which may
    differ between numpy builds."""
    return _num(float(format(float(x), fmt)))


def _box6(lo: float, hi: float) -> list:
    """[lo, hi] rounded outwards to 6 significant digits: it contains the computed
    interval, and is the same on every machine."""
    from decimal import ROUND_CEILING, ROUND_FLOOR, Context, Decimal

    a = Context(prec=6, rounding=ROUND_FLOOR).create_decimal(Decimal(repr(float(lo))))
    b = Context(prec=6, rounding=ROUND_CEILING).create_decimal(Decimal(repr(float(hi))))
    return [_num(float(a)), _num(float(b))]


def model_numbers(m) -> dict:
    """Every number of the model, SI units."""
    from .inertia import central_from_pseudo

    def body(li) -> dict:
        mass, c, Ic = central_from_pseudo(li.J)
        return {"name": li.name, "frame": li.frame, "mass": _num(mass),
                "com": _nums(c), "inertia_com": [_nums(row) for row in Ic],
                "pseudo_inertia": [_nums(row) for row in li.pseudo]}

    return {
        "lengths": {k: _num(v) for k, v in m.lengths.items()},
        "chain": [f.text for f in m.chain],
        "joints": [{"name": j.name, "lower": _num(j.lower), "upper": _num(j.upper),
                    "max_speed": _num(j.max_speed), "max_accel": _num(j.max_accel),
                    "axis_name": j.axis_name, "axis_sign": _num(j.axis_sign),
                    "axis_offset": _num(j.axis_offset)} for j in m.joints],
        "gravity": _nums(m.gravity),
        "links": [body(li) for li in m.links],
        "payload": body(m.payload) if m.payload else None,
        "ik_newton": {"tolerance": _num(m.newton.tolerance),
                      "max_iterations": m.newton.max_iterations,
                      "max_step": _num(m.newton.max_step),
                      "sigma_damping": _num(m.newton.sigma_damping),
                      "lambda_max": _num(m.newton.lambda_max),
                      "damping_residual": _num(m.newton.damping_residual)},
        "units": {"length": "m", "angle": "rad", "mass": "kg", "time": "s",
                  "inertia": "kg m^2", "gravity": "m/s^2"},
    }


def _float_variant(ks, v, files: dict[str, str]) -> dict:
    from .codegen.render import block_bounds, block_peak, fd_bound, overflow_text, stated

    P = ks.model.prefix.upper()
    kernels = []
    for k in ks.kernels:
        out = next(a for a in k.args if a.out)
        acc = None
        if k.name == "forward_dynamics":
            fb = fd_bound(ks, v)
            acc = {"output": out.name, "unit": _unit(out), "bound": None,
                   "reason": fb.reason} if fb.bound is None else {
                "output": out.name, "unit": _unit(out), "bound": float(stated(max(fb.bound))),
                "tau_box": [_box6(lo, hi) for lo, hi in fb.tau_box]}
        elif k.block is not None and block_peak(k, ks, v) >= v.max_value:
            acc = {"output": out.name, "unit": _unit(out), "bound": None,
                   "reason": overflow_text(v, block_peak(k, ks, v))}
        elif k.block is not None:
            b = block_bounds(k, ks, v)
            acc = {"output": out.name, "unit": _unit(out),
                   "bound": float(stated(max(b.values())))}
        kernels.append({
            "name": k.name,
            "symbol": f"{ks.model.prefix}_{k.name}",
            "returns": "int status" if k.returns_status else "void",
            "args": [{"name": a.name, "direction": "out" if a.out else "in",
                      "shape": [a.size] if a.pointer else [],
                      "type": (v.ctype if a.ctype == "real" else "int"),
                      "unit": _unit(a)} for a in k.args],
            "statuses": list(k.statuses),
            "ops": k.ops.as_dict(),
            "template": k.template,
            "accuracy": acc,
            "defines": {f"{P}_{n}": (int(val(v)) if is_int else _num(val(v)))
                        for n, (val, is_int, _) in sorted(k.defines.items())},
        })
    from .kernels import STATUS

    return {"files": sorted(r for r in files if r.startswith(v.name + "/")),
            "prefix": ks.model.prefix + "_", "type": v.ctype, "std": v.std,
            "kernels": kernels, "statuses": {n: val for n, val, _ in STATUS}}


def fixed_macros(fs) -> dict[str, dict]:
    """The formats, saturation limits and HAS_ macros of the fixed header, named as
    kr6gen.fixedpoint.render.fixed_files names them (tests/test_manifest.py holds
    the two together): {macro: {"value", "what", and for an input "arg", "kind"
    (frac, min, max), "index", "real"; for an output "kernel", "arg"}}."""
    P = fs.prefix.upper()
    out: dict[str, dict] = {}
    seen = set()
    for k in fs.kernels:
        for a in k.args:
            if a.ctype != "q":
                continue
            if not a.out and a.name not in seen:
                seen.add(a.name)
                A = a.name.upper()
                out[f"{P}{A}_FRAC"] = {"value": a.f, "what": f"{a.name}: {a.qname}",
                                      "arg": a.name, "kind": "frac", "format": a.qname}
                for i in range(a.size):
                    for kind, n, rel in (("min", a.lo_int[i], ">="), ("max", a.hi_int[i], "<=")):
                        real = _as_stated(n / 2 ** a.f, ".6g")
                        out[f"{P}{A}{i}_{kind.upper()}"] = {
                            "value": int(n), "what": f"{a.name}[{i}] {rel} {real:.6g}",
                            "arg": a.name, "kind": kind, "index": i, "real": real}
            elif a.out:
                out[f"{P}{k.name.upper()}_{a.name.upper()}_FRAC"] = {
                    "value": a.f, "what": f"{k.name} output {a.name}: {a.qname}",
                    "kernel": k.name, "arg": a.name, "format": a.qname}
    for k in fs.kernels:
        out[f"{P}HAS_{k.name.upper()}"] = {"value": 1, "what": f"{fs.prefix}{k.name} is in "
                                                              f"this variant"}
    return out


def _fixed_variant(ks, fs, files: dict[str, str]) -> dict:
    from .fixedpoint.render import FIXED_STATUS

    units = {(k.name, a.name): _unit(a) for k in ks.kernels for a in k.args}
    kernels = []
    for k in fs.kernels:
        args = []
        for a in k.args:
            d = {"name": a.name, "direction": "out" if a.out else "in",
                 "shape": [a.size] if a.pointer else [], "unit": units.get((k.name, a.name), "")}
            if a.ctype == "q":
                d.update({"type": "int32_t", "format": a.qname, "frac": a.f,
                          "range": [_box6(lo, hi) for lo, hi in zip(a.lo, a.hi)]})
                if not a.out:
                    d["saturation"] = [[int(lo), int(hi)] for lo, hi in
                                       zip(a.lo_int, a.hi_int)]
                if a.bounds:
                    d["bound"] = [_as_stated(b, ".3e") for b in a.bounds]
            else:
                d["type"] = "int" if a.ctype == "int" else "int *"
            args.append(d)
        kernels.append({"name": k.name, "symbol": fs.prefix + k.name, "returns": "int status",
                        "args": args, "statuses": list(k.statuses),
                        "ops": {f: int(getattr(k.counts, f)) for f in
                                ("mul", "add", "shift", "sincos", "div")},
                        "template": k.template,
                        **({"guarantee": _as_stated(k.extra["guarantee"], ".3e")}
                           if "guarantee" in k.extra else {})})
    return {"files": sorted(r for r in files if r.startswith("fixed/")),
            "prefix": fs.prefix, "type": "int32_t", "std": "c99", "kernels": kernels,
            "statuses": {n: v for n, v, _ in FIXED_STATUS},
            "left_out": [{"name": n, "reason": why} for n, why in fs.skipped],
            "macros": fixed_macros(fs),
            "sincos": {"symbol": fs.sincos.name, "bound": _as_stated(fs.sincos.bound, ".3e"),
                       "angle_frac": fs.sincos.fa}}


def build_manifest(ks, fs, files: dict[str, str]) -> dict:
    """The manifest of one generation: `files` are the other generated files."""
    from .codegen.variants import VARIANTS

    m = ks.model
    dom = fs.domain
    derived = {k: [_box6(lo, hi) for lo, hi in box]
               for k, box in sorted((fs.derived or {}).items())}
    return {
        "_generated_by": "kr6gen; do not edit",
        "format": FORMAT,
        "generator": {"name": "kr6gen", "version": __version__},
        "model": {"name": m.name, "file": Path(m.path).name,
                  "sha256": hashlib.sha256(m.source_text.encode()).hexdigest(),
                  "digest": m.digest, "prefix": m.prefix, "numbers": model_numbers(m)},
        "domain": {"q": [[_num(lo), _num(hi)] for lo, hi in dom.q],
                   "qd": _nums(dom.qd), "qdd": _nums(dom.qdd),
                   "source": dom.source, "fixed_derived": derived},
        "variants": {**{name: _float_variant(ks, v, files) for name, v in VARIANTS.items()},
                     "fixed": _fixed_variant(ks, fs, files)},
        "golden": {"files": sorted(r for r in files if r.startswith("golden/"))},
        "files": {rel: {"sha256": hashlib.sha256(text.encode()).hexdigest(),
                        "bytes": len(text.encode())}
                  for rel, text in sorted(files.items()) if rel != NAME},
    }


def _scalar(x) -> str:
    return json.dumps(x, allow_nan=False, ensure_ascii=True)  # floats: repr


def _flat_list(x) -> bool:
    return isinstance(x, list) and all(
        not isinstance(v, (dict, list)) or (isinstance(v, list) and all(
            not isinstance(w, (dict, list)) for w in v)) for v in x)


def _dump(x, indent: int) -> str:
    pad = " " * (indent + 1)
    if isinstance(x, dict):
        if not x:
            return "{}"
        items = [f"{pad}{_scalar(str(k))}: {_dump(x[k], indent + 1)}" for k in sorted(x)]
        return "{\n" + ",\n".join(items) + "\n" + " " * indent + "}"
    if isinstance(x, list):
        if _flat_list(x):  # numbers, or rows of numbers, on one line
            return "[" + ", ".join(_dump(v, indent) for v in x) + "]"
        return "[\n" + ",\n".join(pad + _dump(v, indent + 1) for v in x) + "\n" + \
            " " * indent + "]"
    return _scalar(x)


def dumps(manifest: dict) -> str:
    """The manifest's text: JSON, keys sorted, one space of indent per level, lists
    of numbers (and of rows of numbers) on one line, floats as repr, ASCII."""
    return _dump(manifest, 0) + "\n"


def read(folder: Path) -> dict | None:
    """The manifest of a generated folder, or None (no manifest, or not one kr6gen
    wrote: an older kr6gen's output, a hand-made folder)."""
    p = Path(folder) / NAME
    try:
        if not p.is_file() or p.stat().st_size > 16 << 20:
            return None
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("_generated_by") != "kr6gen; do not edit":
        return None
    return doc


_STAMP = re.compile(r"^ \* Robot: (.*) \(model (.*), sha256 ([0-9a-f]{16})\.\.\.\)\.$",
                    flags=re.M)


def folder_model(folder: Path, prefix: str | None = None) -> dict | None:
    """{"name", "file", "digest"} of the model a generated folder was generated from:
    its manifest's, or (a folder of an older kr6gen) the stamp line every header
    opens with ("Robot: NAME (model FILE, sha256 DIGEST...)."); None if neither."""
    doc = read(folder)
    if doc is not None:
        mm = doc.get("model")
        mm = mm if isinstance(mm, dict) else {}
        return {"name": str(mm.get("name")), "file": str(mm.get("file")),
                "digest": str(mm.get("digest"))}
    folder = Path(folder)
    for var in ("f64", "f32", "fixed"):
        d = folder / var
        try:  # the model's prefix first, then any other's
            heads = sorted(d.glob("*.h"), key=lambda h: (h.stem != prefix, h.name))
        except OSError:
            continue
        for h in heads:
            try:
                with open(h, encoding="utf-8", errors="replace") as fh:
                    top = fh.read(2000)
            except OSError:
                continue
            m = _STAMP.search(top)
            if m:
                return {"name": m[1], "file": m[2], "digest": m[3]}
    return None


# --------------------------------------------------------------------------
# the change summary


def _flat(x, path: str, out: dict) -> None:
    if isinstance(x, dict):
        for k in sorted(x):
            _flat(x[k], f"{path}.{k}" if path else k, out)
    elif isinstance(x, list) and x and isinstance(x[0], (dict, list)):
        for i, v in enumerate(x):
            _flat(v, f"{path}[{i}]", out)
    else:
        out[path] = x


_ANGLE = re.compile(r"^joints\[\d+\]\.(lower|upper|max_speed|max_accel|axis_offset)$")


def _show(path: str, v) -> str:
    if v is None:
        return "none"
    if isinstance(v, float):
        text = f"{v:.10g}"
        if _ANGLE.match(path):
            unit = {"lower": "rad", "upper": "rad", "axis_offset": "rad",
                    "max_speed": "rad/s", "max_accel": "rad/s^2"}[path.rsplit(".", 1)[1]]
            return f"{text} {unit} ({math.degrees(v):.6g} deg{unit[3:]})"
        return text
    if isinstance(v, list):
        return "[" + ", ".join(_show("", x) for x in v) + "]"
    return str(v)


def _model_changes(old: dict, new: dict) -> list[str]:
    a, b = {}, {}
    _flat(old.get("numbers", {}), "", a)
    _flat(new.get("numbers", {}), "", b)
    lines = []
    for k in sorted(set(a) | set(b)):
        if k.startswith("units") or ".pseudo_inertia" in k:
            continue  # the pseudo-inertia follows from mass, com and inertia
        if a.get(k) != b.get(k):
            lines.append(f"model: {k}: {_show(k, a.get(k))} -> {_show(k, b.get(k))}"
                         if k in a and k in b else
                         f"model: {k}: {'new' if k in b else 'gone'}"
                         f" ({_show(k, b.get(k, a.get(k)))})")
    if old.get("name") != new.get("name"):
        lines.insert(0, f"model: robot.name: {old.get('name')} -> {new.get('name')}")
    return lines


def _bound_of(kern: dict, fixed: bool) -> tuple[float | None, str]:
    """A kernel's largest stated bound and its unit (None: no statement)."""
    if fixed:
        outs = [a for a in kern.get("args", []) if a.get("bound")]
        bs = [b for a in outs for b in a["bound"]]
        return (max(bs) if bs else None), (outs[0].get("unit", "") if len(outs) == 1 else "")
    acc = kern.get("accuracy") or {}
    return acc.get("bound"), acc.get("unit", "")


def _inputs(macros: dict) -> dict:
    out: dict = {}
    for name, d in macros.items():
        if "kind" not in d:
            continue
        e = out.setdefault(d["arg"], {"frac": None, "min": {}, "max": {}})
        if d["kind"] == "frac":
            e["frac"] = (name, d["value"], d.get("format", ""))
        else:
            e[d["kind"]][d["index"]] = d["real"]
    return out


def _fixed_changes(om: dict, nm: dict, gone: set[str]) -> list[str]:
    """The fixed header's formats and saturation limits that changed, one line per
    input (its format, then its limits) and per output format."""
    lines = []
    oi, ni = _inputs(om), _inputs(nm)
    for arg in sorted(set(oi) | set(ni)):
        a, b = oi.get(arg), ni.get(arg)
        if b is None:
            lines.append(f"fixed point: input {arg}: gone with its {a['frac'][0]} and "
                         f"saturation macros (no kernel of this variant reads it any more)")
            continue
        if a is None:
            lines.append(f"fixed point: input {arg}: new, {b['frac'][2]} ({b['frac'][0]} "
                         f"{b['frac'][1]})")
            continue
        if a["frac"][1] != b["frac"][1]:
            lines.append(f"fixed point: {b['frac'][0]}: {a['frac'][1]} -> {b['frac'][1]} "
                         f"fraction bits ({arg}: {a['frac'][2]} -> {b['frac'][2]})")
        moved = [f"[{i}] [{a['min'].get(i)}, {a['max'].get(i)}] -> "
                 f"[{b['min'].get(i)}, {b['max'].get(i)}]"
                 for i in sorted(set(a["min"]) | set(b["min"]))
                 if (a["min"].get(i), a["max"].get(i)) != (b["min"].get(i), b["max"].get(i))]
        if moved:
            P = b["frac"][0][:-len("_FRAC")]
            lines.append(f"fixed point: saturation limits of {arg} ({P}<i>_MIN, _MAX): "
                         + "; ".join(moved))
    for name in sorted(set(om) | set(nm)):
        a, b = om.get(name), nm.get(name)
        d = a or b
        if "kernel" not in d or (a and b and a["value"] == b["value"]):
            continue
        if b is None:
            if d["kernel"] not in gone:
                lines.append(f"fixed point: {name}: gone")
        elif a is None:
            lines.append(f"fixed point: {name}: new, {b['value']} fraction bits "
                         f"({b['format']})")
        else:
            lines.append(f"fixed point: {name}: {a['value']} -> {b['value']} fraction bits "
                         f"({d['kernel']} output {d['arg']}: {a['format']} -> {b['format']})")
    return lines


def changes(old: dict, new: dict, limit: int = 60) -> list[str]:
    """What changed from one manifest to the next, a line each: the model's
    numbers, the fixed point's formats and saturation limits (its header macros),
    the stated bounds (each kernel's largest), the kernels of each variant and
    those the fixed variant left out.  At most `limit` lines (then a count)."""
    lines = _model_changes(old.get("model", {}), new.get("model", {}))
    ov, nv = old.get("variants", {}), new.get("variants", {})
    kern = {var: ({k["name"] for k in (ov.get(var) or {}).get("kernels", [])},
                  {k["name"] for k in (nv.get(var) or {}).get("kernels", [])})
            for var in sorted(set(ov) | set(nv))}
    gone_fixed = kern.get("fixed", (set(), set()))
    lines += _fixed_changes((ov.get("fixed") or {}).get("macros", {}),
                            (nv.get("fixed") or {}).get("macros", {}),
                            gone_fixed[0] - gone_fixed[1])
    show = lambda x: "not stated" if x is None else f"{x:.3g}"  # noqa: E731
    for var, (okn, nkn) in kern.items():
        ok = {k["name"]: k for k in (ov.get(var) or {}).get("kernels", [])}
        nk = {k["name"]: k for k in (nv.get(var) or {}).get("kernels", [])}
        fixed = var == "fixed"
        for name in sorted(okn & nkn):
            (a, unit), (b, _) = _bound_of(ok[name], fixed), _bound_of(nk[name], fixed)
            if a != b:
                lines.append(f"bound: {var} {name}: {show(a)} -> {show(b)}"
                             f"{' ' + unit if unit else ''}"
                             f"{' (its largest output bound)' if fixed else ''}")
        why = {x["name"]: x["reason"] for x in (nv.get(var) or {}).get("left_out", [])}
        for name in sorted(okn - nkn):
            lines.append(f"kernels: {var} {name}: left out" + (f": {why[name]}" if name in why
                                                              else ""))
        for name in sorted(nkn - okn):
            lines.append(f"kernels: {var} {name}: new in this variant")
    if len(lines) > limit:
        lines = lines[:limit] + [f"... and {len(lines) - limit} more (compare the two "
                                 f"{NAME} files)"]
    return lines


def kernel_counts(manifest: dict) -> dict[str, int]:
    """{variant: number of kernels} of a manifest, f64, f32, fixed first."""
    vs = manifest.get("variants", {})
    order = [v for v in ("f64", "f32", "fixed") if v in vs] + sorted(
        v for v in vs if v not in ("f64", "f32", "fixed"))
    return {v: len(vs[v].get("kernels", [])) for v in order}
