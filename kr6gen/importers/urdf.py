"""URDF -> a structured chain and an editable kr6gen model file.

`import_urdf(path, base, tip, gravity, name, prefix)` walks the URDF's
kinematic tree from the base link to the tip link and returns the chain
(kr6gen.importers.chain.Chain) and the model file's text, in which every
number says which URDF element it comes from.

The chain.  For each joint on the path, its <origin> as Tx, Ty, Tz (xyz)
then Rz, Ry, Rx (rpy: URDF's fixed-axis roll, pitch, yaw, R = Rz(yaw)
Ry(pitch) Rx(roll)), factors that are zero left out; then, for a movable
joint, its motion along or about its <axis>: Rx, Ry, Rz(qN) for a revolute
or continuous joint, Tx, Ty, Tz(qN) for a prismatic one, -qN for a negative
axis.  An axis that is not a coordinate axis (URDF allows any unit vector) is
turned onto z by Rz(phi) Ry(theta) before the joint and back by Ry(-theta)
Rz(-phi) after it, and the joint moves along or about z.  The chain's end is
the tip link's frame.

Angles.  An angle within 1e-9 rad of a multiple of pi/2 is written as that
multiple (pi/2, -pi, ...) and taken as exact.  URDFs print pi/2 to the digits
their generator kept (xacro's 1.57079632679 is 4.9e-12 rad from pi/2,
1.570796327 2.1e-10 rad): within 1e-9 rad the difference moves a point 1 m
away by at most 1 nm, three orders below any arm's repeatability, while
keeping the printed number would leave a cosine of 5e-12 in place of 0 in
every kernel.  Each such angle's source states the URDF's number and the
distance.  Angles 1e-9 to 1e-3 rad from a multiple of pi/2 are kept and
warned about (kr6gen.importers.plausibility).  The same rule makes joint
limits of 6.28318530718 rad exactly 360 deg.

Bodies.  Joint j's body is its child link together with every link rigidly
attached to it through fixed joints (on the path or not: Pinocchio's and
every rigid-body library's reading of a fixed joint), merged in exact
rational arithmetic (parallel axes) and rounded once; its frame is the joint
frame, right after the joint's factor (the child link's frame, turned by the
axis rotation if there is one).  Links rigidly attached to the base are
fixed to the ground and do not enter; links beyond a movable joint off the
path (a gripper's fingers past the tip, another branch) and links above the
base are left out, with a warning naming them and their total mass.

The domain.  <limit> lower and upper become the joint's range (deg or m),
velocity its speed limit and effort its max_effort.  A continuous joint gets
-360..360 deg, the widest range the model file accepts (720 deg).  URDF has
no acceleration limit: the model file gets 10 times the speed limit per
second (full speed within 0.1 s), marked as an estimate to replace with the
drive's figure.  URDF has no gravity: (0, 0, -9.81) m/s^2 in the base
frame unless given.

Defaults.  The base is the root link.  The tip is the deepest link below the
base (most joints from it); among equally deep links, the one reached
through the fewest movable joints (a gripper finger's slide is not an arm
joint: the Panda's default tip is panda_hand_tcp, not a finger), then the one
the URDF lists first.  The name is the robot's; the prefix its lower-case
letters and digits (at most 16, starting with a letter; "arm" is appended to
a name of a standard C header, whose generated header would shadow it).

Parsing.  yourdfpy reads the document.  It composes each <origin> into a 4x4
matrix and so drops the rpy values the model file must cite, and it fills an
<inertia> attribute that is missing with 1.0; the importer therefore reads
<origin> xyz and rpy from the same document (lxml, yourdfpy's own XML
library), checks that they compose to yourdfpy's matrix, and refuses an
<inertial> without all of <mass value> and the six <inertia> attributes.

Errors (URDFImportError, naming the file and the element): XML that is not
well formed, a base or tip link that does not exist, a tip not below the
base, a mimic, floating or planar joint on the path, a movable joint whose
body has no mass or an inertia that is not positive definite, a joint without
the limits its domain needs, more than 7 joints.
"""

from __future__ import annotations

import hashlib
import io
import math
import re
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from .chain import (AXES, Body, Chain, ChainFactor, ExactPart, JointSpec, combine, feye,
                    fmat, fmm, fmv, frot, joint_factor, pi_form, quarter_turns, toml_float,
                    toml_str)
from .plausibility import Finding, angle_findings, body_findings

SNAP_RAD = 1e-9
CONTINUOUS_DEG = 360.0
ACCEL_PER_SPEED = 10.0  # 1/s: the acceleration limit written for a URDF joint
MAX_JOINTS = 7
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
# Standard C headers (C89 to C23): a prefix of one names the generated header
# math.h, stdint.h, ... and shadows the library's
C_HEADERS = frozenset("""assert complex ctype errno fenv float inttypes iso646 limits locale
    math setjmp signal stdalign stdarg stdatomic stdbit stdbool stdckdint stddef stdint stdio
    stdlib stdnoreturn string tgmath threads time uchar wchar wctype""".split())


class URDFImportError(ValueError):
    """A URDF the importer cannot turn into a model: names file, element, reason."""

    def __init__(self, path, element: str, reason: str):
        self.path, self.element, self.reason = str(path), element, reason
        super().__init__(f"{path}: {element}: {reason}")


@dataclass
class Imported:
    """What `import_urdf` returns: the model file's text, the warnings, and the
    structured chain with the names it was built from."""

    text: str
    warnings: list[Finding]
    chain: Chain
    name: str
    prefix: str
    base: str
    tip: str
    labels: tuple[str, ...]  # the URDF joints q1..qn
    left_out: tuple[str, ...] = ()  # links off the path


# --------------------------------------------------------------------------
# Reading


def _floats(text: str | None, n: int, default: list[float]) -> list[float] | None:
    if text is None:
        return list(default)
    parts = text.split()
    if len(parts) != n:
        return None
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        return None
    return vals if all(math.isfinite(v) for v in vals) else None


@dataclass
class _Origin:
    xyz: list[float]
    rpy: list[float]
    xyz_text: list[str]
    rpy_text: list[str]


class _Reader:
    def __init__(self, path, data: bytes):
        from lxml import etree

        self.path = str(path)
        try:
            root = etree.fromstring(data, parser=etree.XMLParser(remove_comments=True,
                                                                 resolve_entities=False))
        except etree.XMLSyntaxError as e:
            raise URDFImportError(path, "(XML)", f"not well-formed XML: {e}") from None
        if root.tag != "robot":
            self.fail("(XML)", f"the document's root element is <{root.tag}>, not <robot>")
        self.root = root
        self.xml_links, self.xml_joints = {}, {}
        for el in root.findall("link"):
            nm = el.get("name")
            if not nm:
                self.fail(f"<link> on line {el.sourceline}", "has no name")
            if nm in self.xml_links:
                self.fail(f"link {nm}", f"defined twice (lines {self.xml_links[nm].sourceline} "
                                        f"and {el.sourceline})")
            self.xml_links[nm] = el
        for el in root.findall("joint"):
            nm = el.get("name")
            if not nm:
                self.fail(f"<joint> on line {el.sourceline}", "has no name")
            if nm in self.xml_joints:
                self.fail(f"joint {nm}", "defined twice")
            for tag in ("parent", "child"):
                t = el.find(tag)
                if t is None or not t.get("link"):
                    self.fail(f"joint {nm}", f"has no <{tag} link=\"...\">")
                if t.get("link") not in self.xml_links:
                    self.fail(f"joint {nm} <{tag}>", f"link {t.get('link')!r} is not defined")
            self.xml_joints[nm] = el

        self._check_numbers()
        import yourdfpy

        try:
            self.urdf = yourdfpy.URDF.load(io.BytesIO(data), build_scene_graph=False,
                                           build_collision_scene_graph=False, load_meshes=False,
                                           load_collision_meshes=False)
        except Exception as e:  # yourdfpy raises what its parsing meets
            raise URDFImportError(path, "(URDF)", f"yourdfpy cannot read it: {e}") from None
        self.name = self.urdf.robot.name
        self.link_order = [ln.name for ln in self.urdf.robot.links]
        self.joints = {j.name: j for j in self.urdf.robot.joints}
        self.links = {ln.name: ln for ln in self.urdf.robot.links}
        self.parent_joint: dict[str, str] = {}
        self.child_joints: dict[str, list[str]] = {nm: [] for nm in self.link_order}
        for j in self.urdf.robot.joints:
            if j.child in self.parent_joint:
                self.fail(f"link {j.child}", f"is the child of two joints "
                                             f"({self.parent_joint[j.child]}, {j.name}): a URDF "
                                             "is a tree")
            self.parent_joint[j.child] = j.name
            self.child_joints[j.parent].append(j.name)

    def fail(self, element: str, reason: str):
        raise URDFImportError(self.path, element, reason)

    def _check_numbers(self):
        """Every number yourdfpy will read is one (it would stop with a Python
        error naming no element): origins, axes, limits, masses, inertias."""
        def number(el, attr, what):
            t = el.get(attr)
            if t is not None:
                try:
                    v = float(t)
                except ValueError:
                    v = math.nan
                if not math.isfinite(v):
                    self.fail(f"{what} <{el.tag} {attr}>", f"{t!r} is not a finite number")

        for nm, el in self.xml_joints.items():
            self.origin(el, f"joint {nm}")
            ax = el.find("axis")
            if ax is not None and _floats(ax.get("xyz"), 3, [1.0, 0.0, 0.0]) is None:
                self.fail(f"joint {nm} <axis>", f"{ax.get('xyz')!r} is not three finite numbers")
            for tag, attrs in (("limit", ("lower", "upper", "effort", "velocity")),
                               ("mimic", ("multiplier", "offset"))):
                t = el.find(tag)
                if t is not None:
                    for a in attrs:
                        number(t, a, f"joint {nm}")
        for nm, el in self.xml_links.items():
            inert = el.find("inertial")
            if inert is None:
                continue
            self.origin(inert, f"link {nm} <inertial>")
            for tag, attrs in (("mass", ("value",)),
                               ("inertia", ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))):
                t = inert.find(tag)
                if t is not None:
                    for a in attrs:
                        number(t, a, f"link {nm} <inertial>")

    def origin(self, el, what: str) -> _Origin:
        o = el.find("origin") if el is not None else None
        xt = o.get("xyz") if o is not None else None
        rt = o.get("rpy") if o is not None else None
        xyz = _floats(xt, 3, [0.0] * 3)
        rpy = _floats(rt, 3, [0.0] * 3)
        if xyz is None:
            self.fail(f"{what} <origin xyz>", f"{xt!r} is not three finite numbers")
        if rpy is None:
            self.fail(f"{what} <origin rpy>", f"{rt!r} is not three finite numbers")
        return _Origin(xyz, rpy, xt.split() if xt else ["0"] * 3, rt.split() if rt else ["0"] * 3)

    def check_origin(self, org: _Origin, M, what: str):
        """The rpy and xyz read from the document compose to yourdfpy's matrix."""
        if M is None:
            M = np.eye(4)
        R = _rz(org.rpy[2]) @ _ry(org.rpy[1]) @ _rx(org.rpy[0])
        if np.abs(R - M[:3, :3]).max() > 1e-12 or np.abs(np.array(org.xyz) - M[:3, 3]).max() \
                > 1e-12 * max(1.0, np.abs(org.xyz).max()):
            self.fail(f"{what} <origin>", "yourdfpy's transform differs from the xyz and rpy "
                                          "read from the document (internal error)")


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


# --------------------------------------------------------------------------
# Angles and factors


def _snap(v: float) -> tuple[str, float, str]:
    """(text, value, note) of a constant angle: a multiple of pi/2 within
    SNAP_RAD written as such, with a note of the distance."""
    k, d = quarter_turns(v)
    if d <= SNAP_RAD:
        text, value = pi_form(k)
        note = "" if d == 0.0 or value == v else f" ({text} to {d:.2g} rad)"
        return text, value, note
    return toml_float(v), float(v), ""


def _angle_factor(kind: str, v: float, source: str) -> ChainFactor | None:
    text, value, note = _snap(v)
    if value == 0.0:
        return None
    return ChainFactor(kind, None, 1, value, text, source + note)


def _fx(f: ChainFactor):
    """(R, p) of a constant factor in exact arithmetic, as the derivation takes it."""
    if f.rotation:
        return frot(f.axis, f.value), [Fraction(0)] * 3
    p = [Fraction(0)] * 3
    p[f.axis] = Fraction(f.value)
    return feye(), p


def _compose(factors: list[ChainFactor]):
    """(R, p): the exact transform of a list of constant factors."""
    R, p = feye(), [Fraction(0)] * 3
    for f in factors:
        Rf, pf = _fx(f)
        p = [a + b for a, b in zip(fmv(R, pf), p)]
        R = fmm(R, Rf)
    return R, p


def origin_factors(org: _Origin, what: str) -> list[ChainFactor]:
    out = []
    for i, ax in enumerate(AXES):
        if org.xyz[i] != 0.0:
            out.append(ChainFactor(f"T{ax}", None, 1, org.xyz[i], toml_float(org.xyz[i]),
                                   f"{what} <origin xyz> {ax}"))
    for i, ax, nm in ((2, "z", "yaw"), (1, "y", "pitch"), (0, "x", "roll")):
        if org.rpy[i] != 0.0:
            f = _angle_factor(f"R{ax}", org.rpy[i],
                              f"{what} <origin rpy> {nm} {org.rpy_text[i]}")
            if f is not None:
                out.append(f)
    return out


def axis_factors(r: _Reader, jname: str, j, jidx: int, prismatic: bool):
    """(pre, motion, post) factors of a joint's motion along its <axis>."""
    el = r.xml_joints[jname].find("axis")
    text = el.get("xyz") if el is not None else None
    what = f"URDF joint {jname} <axis>"
    src = f"{what} {text}" if text else f"{what} (none: URDF's default 1 0 0)"
    a = np.asarray(j.axis if j.axis is not None else [1.0, 0.0, 0.0], float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        r.fail(f"joint {jname} <axis>", f"{text!r} is not three finite numbers")
    norm = float(np.linalg.norm(a))
    if norm == 0.0:
        r.fail(f"joint {jname} <axis>", "the axis is the zero vector")
    a = a / norm
    kind = "T" if prismatic else "R"
    for i, ax in enumerate(AXES):
        others = math.hypot(*(a[k] for k in range(3) if k != i))
        if math.atan2(others, abs(a[i])) <= SNAP_RAD:
            sign = -1 if a[i] < 0 else 1
            note = "" if others == 0.0 else f" (the {ax} axis to {others:.2g} rad)"
            return [], joint_factor(f"{kind}{ax}", jidx, sign, src + note), []
    theta = math.acos(max(-1.0, min(1.0, float(a[2]))))
    phi = math.atan2(float(a[1]), float(a[0]))
    pre = [f for f in (_angle_factor("Rz", phi, f"{src}: azimuth atan2(y, x)"),
                       _angle_factor("Ry", theta, f"{src}: inclination acos(z)")) if f]
    post = [f for f in (_angle_factor("Ry", -theta, f"{src}: back from z"),
                        _angle_factor("Rz", -phi, f"{src}: back from z")) if f]
    return pre, joint_factor(f"{kind}z", jidx, 1, f"{src}, turned onto z"), post


# --------------------------------------------------------------------------
# Bodies


def _inertial_part(r: _Reader, lname: str) -> tuple[ExactPart, str] | None:
    """A link's <inertial> in its own frame (None without one), and its source."""
    el = r.xml_links[lname].find("inertial")
    if el is None:
        return None
    what = f"URDF link {lname} <inertial>"
    mass_el = el.find("mass")
    if mass_el is None or mass_el.get("value") is None:
        r.fail(f"link {lname} <inertial>", "has no <mass value=\"...\">")
    try:
        m = float(mass_el.get("value"))
    except ValueError:
        r.fail(f"link {lname} <inertial><mass>", f"{mass_el.get('value')!r} is not a number")
    if not math.isfinite(m) or m < 0:
        r.fail(f"link {lname} <inertial><mass>", f"{m} kg: a mass is finite and >= 0")
    iel = el.find("inertia")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    if iel is None:
        r.fail(f"link {lname} <inertial>", "has no <inertia>")
    vals = {}
    for k in keys:
        t = iel.get(k)
        if t is None:
            r.fail(f"link {lname} <inertial><inertia>", f"has no {k} (URDF requires all six; "
                                                          "the importer does not guess one)")
        try:
            vals[k] = float(t)
        except ValueError:
            r.fail(f"link {lname} <inertial><inertia {k}>", f"{t!r} is not a number")
        if not math.isfinite(vals[k]):
            r.fail(f"link {lname} <inertial><inertia {k}>", f"{t!r} is not finite")
    yl = r.links[lname].inertial
    if yl is not None and (yl.mass != m or np.abs(np.asarray(yl.inertia) - np.array(
            [[vals["ixx"], vals["ixy"], vals["ixz"]], [vals["ixy"], vals["iyy"], vals["iyz"]],
             [vals["ixz"], vals["iyz"], vals["izz"]]])).max() > 0):
        r.fail(f"link {lname} <inertial>", "yourdfpy's values differ from the document's "
                                           "(internal error)")
    org = r.origin(el, f"link {lname} <inertial>")
    r.check_origin(org, yl.origin if yl is not None else None, f"link {lname} <inertial>")
    I = fmat([[vals["ixx"], vals["ixy"], vals["ixz"]], [vals["ixy"], vals["iyy"], vals["iyz"]],
              [vals["ixz"], vals["iyz"], vals["izz"]]])
    part = ExactPart(Fraction(m), [Fraction(x) for x in org.xyz], I)
    rot = [f for f in origin_factors(_Origin([0.0] * 3, org.rpy, ["0"] * 3, org.rpy_text),
                                     f"{what}")]
    if rot:
        R, _ = _compose(rot)
        part = ExactPart(part.m, part.c, fmm(fmm(R, part.Ic), [list(x) for x in zip(*R)]))
    src = what + (" (inertia turned by its <origin rpy>)" if rot else "")
    return part, src


def _rigid_group(r: _Reader, link: str) -> list[tuple[str, list[str], list[ChainFactor]]]:
    """[(link, fixed joints from `link`, their origin factors)] of the links
    rigidly attached to `link` (itself first), in the URDF's order."""
    out = [(link, [], [])]
    k = 0
    while k < len(out):
        ln, via, fs = out[k]
        for jn in r.child_joints[ln]:
            j = r.joints[jn]
            if j.type == "fixed":
                org = r.origin(r.xml_joints[jn], f"joint {jn}")
                r.check_origin(org, j.origin, f"joint {jn}")
                out.append((j.child, via + [jn], fs + origin_factors(org, f"URDF joint {jn}")))
        k += 1
    return out


def _movable_below(r: _Reader, links: list[str]) -> list[str]:
    """Joints that are not fixed, hanging from the given links."""
    return [jn for ln in links for jn in r.child_joints[ln] if r.joints[jn].type != "fixed"]


def _subtree(r: _Reader, link: str) -> list[str]:
    out, stack = [], [link]
    while stack:
        ln = stack.pop()
        out.append(ln)
        stack.extend(r.joints[jn].child for jn in reversed(r.child_joints[ln]))
    return out


def _link_mass(r: _Reader, ln: str) -> float:
    inert = r.links[ln].inertial
    return float(inert.mass) if inert is not None and inert.mass is not None else 0.0


# --------------------------------------------------------------------------
# The import


def _fit(text: str) -> str:
    """A printed string within the model file's limit (kr6gen.fields.TEXT_MAX)."""
    from ..fields import TEXT_MAX

    return text if len(text) <= TEXT_MAX else text[:TEXT_MAX - 4].rstrip() + " ..."


def _fit_sources(srcs: list[str], room: int = 0) -> str:
    """The sources joined with "; ", as many as fit with `room` characters to
    spare; the rest counted (the comment above the link names them all)."""
    from ..fields import TEXT_MAX

    cap = TEXT_MAX - room
    for k in range(len(srcs), 0, -1):
        more = f"; and {len(srcs) - k} more (see the comment above)" if k < len(srcs) else ""
        text = "; ".join(srcs[:k]) + more
        if len(text) <= cap:
            return text
    return srcs[0][:cap - 4].rstrip() + " ..."


def default_prefix(name: str) -> str:
    p = re.sub(r"[^a-z0-9]", "", name.lower())
    p = re.sub(r"^[0-9]+", "", p)[:16] or "arm"
    if p in C_HEADERS:
        p = (p + "arm")[:16]
    return p


def _degrees(v: float) -> tuple[float, str]:
    """A limit in rad as degrees; a multiple of pi/2 within SNAP_RAD exactly."""
    k, d = quarter_turns(v)
    if d <= SNAP_RAD:
        deg = 90.0 * k
        text = pi_form(k)[0]
        return deg, "" if d == 0.0 else f" ({text} to {d:.2g} rad: {toml_float(deg)} deg)"
    return math.degrees(v), ""


def import_urdf(path, base: str | None = None, tip: str | None = None,
                gravity=None, name: str | None = None, prefix: str | None = None) -> Imported:
    """Import the chain from `base` to `tip` of the URDF at `path`."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise URDFImportError(path, "(file)", f"cannot read: {e.strerror}") from None
    r = _Reader(path, data)
    warnings: list[Finding] = []

    roots = [ln for ln in r.link_order if ln not in r.parent_joint]
    if base is None:
        if len(roots) != 1:
            r.fail("(tree)", f"{len(roots)} root links ({', '.join(roots) or 'none'}): "
                             "name the base with --base")
        base, base_how = roots[0], "the root link"
    else:
        if base not in r.links:
            r.fail(f"link {base} (--base)", "no link of that name in the URDF")
        base_how = "--base"
    if tip is None:
        tip = _default_tip(r, base)
        tip_how = "the deepest link below the base; of equally deep ones, the one behind " \
                  "the fewest movable joints, then the first in the URDF"
    else:
        if tip not in r.links:
            r.fail(f"link {tip} (--tip)", "no link of that name in the URDF")
        tip_how = "--tip"
    # the path, tip up to base
    path_joints = []
    ln = tip
    while ln != base:
        if ln not in r.parent_joint:
            r.fail(f"link {tip} (--tip)" if tip_how == "--tip" else f"link {tip}",
                   f"is not below the base link {base}: the chain from {base} does not reach "
                   f"it (its root is {ln})")
        path_joints.append(r.parent_joint[ln])
        ln = r.joints[path_joints[-1]].parent
    path_joints.reverse()

    # the factors, joint by joint
    factors: list[ChainFactor] = []
    movable = []  # (joint name, index of its factor, post factors)
    raw_angles = []
    for jn in path_joints:
        j = r.joints[jn]
        el = r.xml_joints[jn]
        if j.type not in ("revolute", "continuous", "prismatic", "fixed"):
            r.fail(f"joint {jn}", f"type {j.type!r}: a serial arm's joints are revolute, "
                                  "continuous, prismatic or fixed (floating and planar joints "
                                  "have several degrees of freedom)")
        if j.mimic is not None and j.type != "fixed":
            r.fail(f"joint {jn} <mimic>", f"follows joint {j.mimic.joint}: a mimic joint on the "
                                          "path couples two joints, which a serial chain of "
                                          "independent joints cannot express")
        org = r.origin(el, f"joint {jn}")
        r.check_origin(org, j.origin, f"joint {jn}")
        raw_angles += [(f"URDF joint {jn} <origin rpy> {nm}", org.rpy[i])
                       for i, nm in ((0, "roll"), (1, "pitch"), (2, "yaw"))]
        factors += origin_factors(org, f"URDF joint {jn}")
        if j.type == "fixed":
            continue
        if len(movable) == MAX_JOINTS:
            r.fail(f"joint {jn}", f"the path from {base} to {tip} has more than {MAX_JOINTS} "
                                  "movable joints, the most a model has: choose a nearer tip "
                                  "with --tip")
        pre, mot, post = axis_factors(r, jn, j, len(movable), j.type == "prismatic")
        factors += pre
        movable.append((jn, len(factors), post))
        factors.append(mot)
        factors += post
    if not movable:
        r.fail(f"link {tip}", f"no movable joint between the base {base} and the tip {tip}")

    # bodies
    ground = _rigid_group(r, base)
    covered = {ln for ln, _, _ in ground}
    bodies, specs = [], []
    body_elements, verbatim, raw_limits = [], [], {}
    for idx, (jn, fi, post) in enumerate(movable):
        j = r.joints[jn]
        group = _rigid_group(r, j.child)
        covered |= {ln for ln, _, _ in group}
        parts, srcs = [], []
        computed = False
        for ln, via, fs in group:
            got = _inertial_part(r, ln)
            via_s = f" via fixed joint{'s' if len(via) > 1 else ''} {', '.join(via)}" if via \
                else ""
            if got is None or (got[0].m == 0 and not any(x for row in got[0].Ic for x in row)):
                srcs.append(f"URDF link {ln}{via_s}: no mass")
                continue
            part, src = got
            computed |= "turned" in src
            if via:
                R, p = _compose(fs)
                part = part.moved(R, p)
                src += via_s
                computed = True
            parts.append(part)
            srcs.append(src)
        computed |= len(parts) != 1
        total = combine(parts)
        if post:
            computed = True
            R, _ = _compose(post)
            total = total.moved(R, [Fraction(0)] * 3)
            srcs.append("turned into the joint frame (the axis rotation)")
        label = f"joint {jn}"
        if total.m == 0:
            r.fail(f"link {j.child}", f"the body of movable {label} has no mass (with the "
                                      f"links fixed to it: "
                                      f"{', '.join(ln for ln, _, _ in group)}): its joint would "
                                      "have no inertia to drive")
        com = tuple(float(x) for x in total.c)
        Ic = tuple(tuple(float(x) for x in row) for row in total.Ic)
        w = np.linalg.eigvalsh(np.array(Ic))
        if not w[0] > 0:
            r.fail(f"link {j.child} <inertial><inertia>",
                   f"the inertia of joint {jn}'s body about its centre of mass is not positive "
                   f"definite: principal moments [{', '.join(f'{x:.6g}' for x in w)}] kg m^2")
        merged = [ln for ln, _, _ in group[1:]]
        bname = j.child + (f" (with {', '.join(merged)})" if merged else "")
        suffix = f" (the body of joint {jn}, q{idx + 1})"
        bodies.append(Body(_fit(bname), float(total.m), com, Ic,
                           _fit_sources(srcs, len(suffix))))
        verbatim.append(not computed)
        body_elements.append(f"URDF link {j.child} (body of joint {jn}, q{idx + 1})")
        specs.append(_joint_spec(r, jn, idx, raw_limits))

    # left out
    above = [ln for ln in r.link_order if ln not in set(_subtree(r, base))]
    off = [ln for ln in r.link_order if ln not in covered and ln not in above]
    left = []
    for what, lst in (("off the path from the base to the tip", off), ("above the base", above)):
        if lst:
            mass = sum(_link_mass(r, ln) for ln in lst)
            warnings.append(Finding("URDF links " + ", ".join(lst),
                                    f"left out ({what}): {len(lst)} link"
                                    f"{'s' if len(lst) > 1 else ''}, {mass:.6g} kg in total"))
            left += lst
    ground_mass = sum(_link_mass(r, ln) for ln, _, _ in ground)

    if gravity is None:
        g, g_src = DEFAULT_GRAVITY, "URDF has no gravity: kr6gen's default, (0, 0, -9.81) " \
                                    "m/s^2 in the base frame (the base link's z up)"
    else:
        g = tuple(float(x) for x in gravity)
        if len(g) != 3 or not all(math.isfinite(x) for x in g):
            raise URDFImportError(path, "--gravity", f"{gravity!r} is not three finite numbers")
        g_src = "given on import (--gravity), m/s^2 in the base frame"

    robot_name = name if name is not None else r.name
    if not robot_name or "*/" in robot_name or "/*" in robot_name \
            or not robot_name.isprintable():
        raise URDFImportError(path, "--name" if name is not None else "<robot name>",
                              f"{robot_name!r}: a model's name is printed in C comments: "
                              "non-empty, no '/*', '*/' or control characters"
                              + ("" if name is not None else " (give one with --name)"))
    if prefix is None:
        prefix = default_prefix(robot_name)
    elif not re.fullmatch(r"[a-z][a-z0-9]{0,15}", prefix):
        raise URDFImportError(path, "--prefix", f"{prefix!r} must be a lower-case letter then "
                                                "up to 15 lower-case letters or digits")
    elif prefix in C_HEADERS:
        raise URDFImportError(path, "--prefix", f"{prefix!r} names a standard C header "
                                                f"({prefix}.h): the generated header would "
                                                "shadow it")

    chain = Chain(tuple(factors), tuple(specs), tuple(bodies), g)
    warnings += body_findings([(el, b.mass, b.inertia) for el, b in zip(body_elements, bodies)])
    warnings += angle_findings(raw_angles, exact=SNAP_RAD)
    for s in specs:
        if s.max_effort is None:
            warnings.append(Finding(f"URDF joint {s.label} <limit effort>",
                                    "no positive effort limit: max_effort left out"))
    labels = tuple(jn for jn, _, _ in movable)
    info = dict(file=path.name, digest=hashlib.sha256(data).hexdigest()[:16], robot=r.name,
                base=base, base_how=base_how, tip=tip, tip_how=tip_how, left=left,
                ground=[ln for ln, _, _ in ground], ground_mass=ground_mass, g_src=g_src)
    text = _render(chain, robot_name, prefix, info, verbatim, raw_limits)
    return Imported(text, warnings, chain, robot_name, prefix, base, tip, labels, tuple(left))


def _default_tip(r: _Reader, base: str) -> str:
    best, key = base, None
    order = {ln: i for i, ln in enumerate(r.link_order)}
    stack = [(base, 0, 0)]
    while stack:
        ln, depth, mov = stack.pop()
        k = (-depth, mov, order[ln])
        if key is None or k < key:
            best, key = ln, k
        for jn in r.child_joints[ln]:
            j = r.joints[jn]
            stack.append((j.child, depth + 1, mov + (j.type != "fixed")))
    return best


def _joint_spec(r: _Reader, jn: str, idx: int, raw: dict) -> JointSpec:
    """The joint's domain; `raw` gets the URDF's own lower and upper values."""
    j = r.joints[jn]
    lim = j.limit
    what = f"URDF joint {jn}"
    prismatic = j.type == "prismatic"
    if lim is None or lim.velocity is None:
        r.fail(f"joint {jn} <limit velocity>", "missing: the model needs each joint's speed "
                                              "limit (the kernels' ranges and the fixed-point "
                                              "formats follow from it)")
    vel = float(lim.velocity)
    if not (math.isfinite(vel) and vel > 0):
        r.fail(f"joint {jn} <limit velocity>", f"{lim.velocity}: a speed limit is > 0")
    effort = float(lim.effort) if lim.effort is not None else None
    if effort is not None and not (math.isfinite(effort) and effort > 0):
        effort = None
    notes = []
    if j.type == "continuous":
        lo, hi = -math.radians(CONTINUOUS_DEG), math.radians(CONTINUOUS_DEG)
        notes.append(f"continuous: -{CONTINUOUS_DEG:g}..{CONTINUOUS_DEG:g} deg, kr6gen's range "
                     "for a joint without limits")
    else:
        for key in ("lower", "upper"):
            if getattr(lim, key) is None:
                r.fail(f"joint {jn} <limit {key}>", f"missing: a {j.type} joint's range needs it")
        lo, hi = float(lim.lower), float(lim.upper)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            r.fail(f"joint {jn} <limit>", f"lower {lim.lower} must be below upper {lim.upper}")
        raw[jn] = (lo, hi)
        if not prismatic:  # the range the model file states (a multiple of 90 deg exactly)
            lo, hi = (math.radians(_degrees(v)[0]) for v in (lo, hi))
            if hi - lo > 4 * math.pi * (1 + 1e-15):
                r.fail(f"joint {jn} <limit>", f"the range {math.degrees(lo):g}..{math.degrees(hi):g} "
                                              "deg is wider than 720 deg, the most a model has")
    return JointSpec(name=f"q{idx + 1}", type="prismatic" if prismatic else "revolute",
                     lower=lo, upper=hi, max_speed=vel, max_accel=ACCEL_PER_SPEED * vel,
                     max_effort=effort, label=jn,
                     source="; ".join([f"{what} <limit>"] + notes))


# --------------------------------------------------------------------------
# The model file's text


def _comment(s: str) -> str:
    return " ".join(s.split())


def _render(chain: Chain, name: str, prefix: str, info: dict, verbatim: list[bool],
            raw_limits: dict) -> str:
    L = []
    add = L.append
    add(f"# kr6gen model file, imported by `kr6gen import` from the URDF {info['file']}")
    add(f"# (robot {info['robot']!r}, sha256 {info['digest']}). Edit it freely: every number says")
    add("# which URDF element it comes from.")
    add("#")
    add(f"# Base link {info['base']} ({info['base_how']}); tip link {info['tip']}")
    add(f"# ({info['tip_how']}).")
    add("# The chain: each joint's <origin> as Tx Ty Tz (xyz) then Rz Ry Rx (rpy: URDF's")
    add("# fixed-axis roll, pitch, yaw, R = Rz(yaw) Ry(pitch) Rx(roll)), then the joint's motion")
    add("# along its <axis>; fixed joints merged (their origins in the chain, their links'")
    add("# inertia in the body before them). Angles within 1e-9 rad of a multiple of pi/2 are")
    add("# written as that multiple.")
    add("# Domain: <limit> lower, upper, velocity, effort; a continuous joint -360..360 deg.")
    add(f"# URDF has no acceleration limit: max_accel is {ACCEL_PER_SPEED:g} x the speed limit "
        "per second")
    add("# (full speed within 0.1 s), an estimate: replace it with the drive's figure.")
    if info["ground"]:
        add(f"# Fixed to the ground (their inertia does not enter): {', '.join(info['ground'])} "
            f"({info['ground_mass']:.6g} kg).")
    if info["left"]:
        add(f"# Left out (off the path, or above the base): {', '.join(info['left'])}.")
    add("")
    add("[robot]")
    add(f"name = {toml_str(name)}")
    add(f"prefix = {toml_str(prefix)}")
    robot_src = (f"URDF {info['file']}, robot {info['robot']}: base link {info['base']}, "
                 f"tip link {info['tip']}")
    add(f"source = {toml_str(robot_src)}")
    add("")
    add("[lengths]")
    add("# none: the chain writes each length in place, with its URDF source")
    add("")
    add("[chain]")
    add("factors = [")
    width = max(len(toml_str(str(f))) for f in chain.factors) + 1
    for f in chain.factors:
        add(f"    {(toml_str(str(f)) + ',').ljust(width)}  # {_comment(f.source)}")
    add("]")
    chain_src = (f"URDF {info['file']}: the joints from {info['base']} to {info['tip']}; "
                 f"the end frame is the tip link {info['tip']}")
    add(f"source = {toml_str(chain_src)}")
    for s in chain.joints:
        add("")
        add("[[joints]]")
        add(f"name = {toml_str(s.name)}")
        add(f"label = {toml_str(s.label)}")
        add(f"type = {toml_str(s.type)}")
        what = f"URDF joint {s.label}"
        if s.type == "revolute":
            if s.source.find("continuous") >= 0:
                add(f"lower_deg = {toml_float(-CONTINUOUS_DEG)}  # {what}: continuous, kr6gen's "
                    "range for a joint without limits")
                add(f"upper_deg = {toml_float(CONTINUOUS_DEG)}")
            else:
                for key, v in zip(("lower", "upper"), raw_limits[s.label]):
                    deg, note = _degrees(v)
                    add(f"{key}_deg = {toml_float(deg)}  # {what} <limit {key}> {v!r} rad{note}")
            add(f"max_speed_deg_s = {toml_float(math.degrees(s.max_speed))}  # {what} <limit "
                f"velocity> {s.max_speed!r} rad/s")
            add(f"max_accel_deg_s2 = {toml_float(math.degrees(s.max_accel))}  # estimate: "
                f"{ACCEL_PER_SPEED:g} x the speed limit per second (URDF has none)")
        else:
            add(f"lower_m = {toml_float(s.lower)}  # {what} <limit lower>")
            add(f"upper_m = {toml_float(s.upper)}  # {what} <limit upper>")
            add(f"max_speed_m_s = {toml_float(s.max_speed)}  # {what} <limit velocity>")
            add(f"max_accel_m_s2 = {toml_float(s.max_accel)}  # estimate: {ACCEL_PER_SPEED:g} x "
                "the speed limit per second (URDF has none)")
        if s.max_effort is not None:
            unit = "N m" if s.type == "revolute" else "N"
            add(f"max_effort = {toml_float(s.max_effort)}  # {what} <limit effort> [{unit}]")
        add(f"source = {toml_str(s.source + '; max_accel: estimate')}")
    add("")
    add("[gravity]")
    add(f"vector = [{', '.join(toml_float(x) for x in chain.gravity)}]")
    add(f"source = {toml_str(info['g_src'])}")
    add("")
    add("# Inertial data, each body in its joint's frame (right after the joint's factor):")
    add("# the child link and the links fixed to it, mass [kg], centre of mass [m] and the")
    add("# inertia tensor about it [kg m^2] (URDF's ixy, ixz, iyz are the tensor's")
    add("# off-diagonals: products = \"tensor\").")
    for b, s, verb in zip(chain.bodies, chain.joints, verbatim):
        I = b.inertia
        link = b.name.split(" (")[0]
        how = f"URDF link {link} <inertial>" if verb else "computed from the parts in source"
        add("")
        add("[[links]]")
        add(f"name = {toml_str(b.name)}")
        add("form = \"central\"")
        add("frame = \"joint\"")
        add(f"mass = {toml_float(b.mass)}  # {how}{'<mass>' if verb else ''}")
        add(f"com = [{', '.join(toml_float(x) for x in b.com)}]  # {how}"
            f"{'<origin xyz>' if verb else ''}")
        add(f"inertia = {{ xx = {toml_float(I[0][0])}, yy = {toml_float(I[1][1])}, "
            f"zz = {toml_float(I[2][2])}, xy = {toml_float(I[0][1])}, "
            f"xz = {toml_float(I[0][2])}, yz = {toml_float(I[1][2])} }}  # {how}"
            f"{'<inertia>' if verb else ''}")
        add("products = \"tensor\"")
        add(f"source = {toml_str(b.source + f' (the body of joint {s.label}, {s.name})')}")
    return "\n".join(L) + "\n"
