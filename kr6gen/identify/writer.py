"""An identified arm as a model file.

The file is the prior model file (the one identification was given) with its
inertial data replaced: every [[links]] table becomes form = "pseudo" in
frame = "joint", Fu's pseudo-inertia J about the joint frame's origin of the
physically consistent standard parameters (estimate.consistent), and the
[payload] table goes (identification cannot tell a payload from the last
link: link n carries both).  Every other table (robot, lengths, chain, joints,
gravity, ik_newton, and whatever later versions add) is copied as the prior
has it, through tomllib, key for key; comments of the prior are not copied.
Each identified link's source names the data file and its sha256 and the
number of samples (a comment above it the method and what the data could not
identify): no timestamps, so identification rerun on the same data writes
the same bytes.  The identified base parameters (with
their standard deviations) and the drive parameters are listed in comment
lines at the end; the drive parameters are also written into each joint's
[joints.drive] (the prior's gear ratio kept, the rotor inertia the identified
inertia at the joint over its square).
"""

from __future__ import annotations

import math
import re
import tomllib

from .base import BaseParameters
from .estimate import Consistent, Estimate, pseudo_from_link

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")
_PLAIN = re.compile(r"^[A-Za-z0-9_.+-]{1,60}$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else _string(k)


def _string(s: str) -> str:
    out = ['"']
    for ch in s:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _number(x: float) -> str:
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"{x} cannot be written to a model file")
    if x == 0.0:
        return "0.0"  # no -0.0
    return repr(x)


def value(v) -> str:
    """A TOML value: strings, booleans, integers, floats, lists, inline tables."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return _number(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"{type(v).__name__} has no TOML form here")


def dumps(data: dict, comments: dict | None = None) -> str:
    """TOML text of a model file's dictionary: scalars and inline tables inside
    [table]s, lists of tables as [[table]]s, in the dictionary's order.
    `comments` maps a top-level key, or (key, index) of a list's table, to
    comment lines written before it."""
    comments = comments or {}
    out = []

    def note(key):
        for c in comments.get(key, ()):
            out.append(f"# {c}" if c else "#")

    for top, v in data.items():
        note(top)
        if isinstance(v, dict):
            out.append(f"[{_key(top)}]")
            out += [f"{_key(k)} = {value(x)}" for k, x in v.items()]
            out.append("")
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, item in enumerate(v):
                note((top, i))
                out.append(f"[[{_key(top)}]]")
                out += [f"{_key(k)} = {value(x)}" for k, x in item.items()]
                out.append("")
        else:
            raise ValueError(f"top-level key {top!r}: a model file holds tables only")
    return "\n".join(out)


def identified_text(prior_text: str, bp: BaseParameters, est: Estimate, cons: Consistent, *,
                    data_name: str, data_sha256: str, model_name: str,
                    method: str = "full") -> str:
    """The model file (module docstring).  prior_text: the prior model file's
    text; data_name: the data file's name as the user gave it (printed, so give
    it without machine-specific directories); method: "full" (q, qd, qdd, tau)
    or "q_tau" (q and tau, derivatives by filtering)."""
    data = tomllib.loads(prior_text)
    reg = bp.reg
    n = reg.n
    names = [p.name for p in reg.params]
    unid = {names[k] for k in bp.unidentifiable}
    how = {"full": "q, qd, qdd and tau",
           "q_tau": "q and tau (qd, qdd by zero-phase Butterworth and central differences)"}[method]
    # a source is printed into the generated headers: one short ASCII line
    # (kr6gen's text check: at most 200 characters, no quotes, backslashes or
    # comment delimiters), so it names the data file only when its name is
    # plain, and the sha256 always
    named = data_name if _PLAIN.match(data_name) else "data"
    origin = (f"identified by kr6gen identify from {named} (sha256 {data_sha256}), "
              f"{est.samples} samples")
    links, notes = [], {}
    old = data.get("links", [])
    payload = data.get("payload")
    for j in range(n):
        p = cons.pi[10 * j:10 * j + 10]
        J = pseudo_from_link(p)
        J = 0.5 * (J + J.T)
        keep = [nm for nm in names[10 * j:10 * j + 10] if nm in unid]
        lines = [f"link {j + 1}: identified from {how}; weighted least squares on {bp.r} base",
                 "parameters, physically consistent by a log-Cholesky fit to them."]
        if keep:
            lines += [f"Not identifiable from the data: {', '.join(keep)}: from the prior",
                      f"{model_name}, as far as consistency allows."]
        if j == n - 1 and payload is not None:
            lines.append("Includes the prior's payload, which the data cannot tell from the link.")
        notes[("links", j)] = lines
        table = {}
        if j < len(old) and "name" in old[j]:
            table["name"] = old[j]["name"]
        table.update({"form": "pseudo", "frame": "joint",
                      "J": [[float(x) for x in row] for row in J], "source": origin})
        links.append(table)
    out = {}
    for k, v in data.items():
        if k == "payload":
            continue
        out[k] = links if k == "links" else v
    if reg.drive:  # the identified drive parameters into each joint's [joints.drive]
        joints = [dict(t) for t in out.get("joints", [])]
        for j, t in enumerate(joints[:n]):
            Ia, Fv, Fc, Fo = (float(x) for x in cons.pi[10 * n + 4 * j:10 * n + 4 * j + 4])
            prior = dict(t.get("drive", {}))
            G = float(prior.get("gear_ratio", 1.0))
            g = G if t.get("type", "revolute") == "revolute" else 2 * math.pi * G
            drive = {"gear_ratio": G} if "gear_ratio" in prior else {}
            drive.update({"rotor_inertia": Ia / (g * g), "viscous": Fv, "coulomb": Fc,
                          "friction_offset": Fo, "source": origin})
            t["drive"] = drive
            notes[("joints", j)] = [
                f"q{j + 1}'s drive: identified from {how}; the rotor inertia is the identified",
                "inertia at the joint divided by the square of the gear ratio."]
        out["joints"] = joints
    if "links" not in out:
        out["links"] = links
    notes["robot"] = [
        f"Identified model of {data.get('robot', {}).get('name', 'the arm')}: the prior "
        f"{model_name} with its inertial data",
        f"{origin} of {how}.",
        "Regenerate the kernels from it: kr6gen generate --model THIS_FILE"]
    text = dumps(out, comments=notes)
    lines = ["", "# Base parameters (the combinations the data determine) and their weighted",
             "# least-squares estimates; 'consistent': those of the links above",
             f"# (cond of the weighted regressor {_g(est.cond)}; per-joint noise "
             f"{', '.join(_g(s) for s in est.sigma)}).",
             "#   name | unit | estimate | std | consistent"]
    for k in range(bp.r):
        lines.append(f"#   {bp.names[k]} | {bp.units[k]} | {_g(est.beta[k])} | "
                     f"{_g(est.std[k])} | {_g(cons.beta[k])}")
    if reg.drive:
        lines += ["#", "# Drive parameters per joint (in each joint's [joints.drive] above):",
                  "# rotor inertia at the joint I_a, viscous F_v, Coulomb F_c, offset F_o,",
                  "# physically consistent (I_a, F_v, F_c >= 0)."]
        for j in range(n):
            vals = cons.pi[10 * n + 4 * j:10 * n + 4 * j + 4]
            units = [reg.params[10 * n + 4 * j + k].unit for k in range(4)]
            lines.append(f"#   q{j + 1}: " + ", ".join(
                f"{kind} = {_g(v)} {u}" for kind, v, u in zip(("I_a", "F_v", "F_c", "F_o"),
                                                              vals, units)))
    return text + "\n".join(lines) + "\n"


def _g(x: float) -> str:
    x = float(x)
    return "0" if x == 0 else f"{x:.9g}"
