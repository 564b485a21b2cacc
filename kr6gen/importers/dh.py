"""Denavit-Hartenberg tables ([dh] in a model file) compiled to the chain's factors.

A table is a convention and one row per joint, each row with a, alpha, d,
theta and its joint qN (q1..qn in order); a and d are metres (a number or a
[lengths] name, optionally negated: "-L2"), alpha and theta radians (a number
or a pi form: "pi/2", "-pi/2", "3*pi/4").  Row i compiles to

    standard (Denavit and Hartenberg; Paul; Spong; Corke's DH):
        Rz(theta_i) Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
    modified (Craig; Khalil and Kleinfinger; Corke's MDH), a row holding
    a_(i-1), alpha_(i-1) of the link before joint i:
        Rx(alpha_(i-1)) Tx(a_(i-1)) Rz(theta_i) Rz(q_i) Tz(d_i)

with Tz(q_i) after Tz(d_i) instead of Rz(q_i) for a prismatic joint
(its [[joints]] type; then theta_i is constant and d_i + q_i the joint's
offset).  Constants that are exactly zero are left out (a named length is
kept whatever its value, so that editing [lengths] changes the chain).  DH
frame i, the frame of row i's inertia with frame = "dh", is the frame at the
end of row i: after Rx(alpha_i) (standard) or after Tz(d_i) (modified), the
factor `row_end[i]` of the compiled list.

The two conventions describe the same arm when a row's (a, alpha) moves to
the next row: modified (a, alpha)_1 = 0 and (a, alpha)_(i+1) = standard
(a, alpha)_i, with the standard table's last (a, alpha) as a [tool]
Tx(a_n) Rx(alpha_n), because Tx and Rx commute (tests/test_dh.py checks it on
the Puma 560).  Their DH frames differ: standard frame i is modified frame i
followed by Tx(a_i) Rx(alpha_i).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from ..fields import ModelError
from .chain import ChainFactor, angle_text, joint_factor, toml_float

CONVENTIONS = ("standard", "modified")
ROW_KEYS = ("a", "alpha", "d", "theta", "joint")
_ANGLE = re.compile(r"^([+-]?)(?:(\d+(?:\.\d*)?)\s*\*\s*)?pi(?:\s*/\s*(\d+(?:\.\d*)?))?$")
_NAME = re.compile(r"^([+-]?)\s*([A-Za-z_][A-Za-z0-9_]*)$")


@dataclass(frozen=True)
class DHChain:
    """A compiled table: the factors (structured, and as the chain grammar's
    strings), the index of each joint's factor and of the factor that ends
    each row (DH frame i)."""

    convention: str
    factors: tuple[ChainFactor, ...]
    joint_factor: tuple[int, ...]
    row_end: tuple[int, ...]
    types: tuple[str, ...]

    @property
    def strings(self) -> list[str]:
        return [str(f) for f in self.factors]


def dh_factor_strings(dh: dict, joint_types=None, lengths=None, path="<string>") -> list[str]:
    """The [dh] table (a dict as tomllib gives it) as factors in the chain grammar."""
    return compile_dh(dh, joint_types, lengths, path).strings


def compile_dh(dh: dict, joint_types: Mapping[str, str] | Sequence[str] | None = None,
               lengths: Mapping[str, float] | None = None,
               path: str = "<string>") -> DHChain:
    """Compile a [dh] table.  `joint_types`: "revolute" or "prismatic" per joint
    (a sequence in joint order or a mapping qN -> type; default revolute);
    `lengths`: the model's [lengths] values by name.  Errors are ModelErrors
    naming the file and the field (dh.rows[2].alpha)."""

    def fail(fld, reason):
        raise ModelError(path, fld, reason)

    if not isinstance(dh, dict):
        fail("dh", f"expected a table, got {type(dh).__name__}")
    for key in sorted(dh):
        if key not in ("convention", "rows", "source"):
            fail(f"dh.{key}", "unknown key (allowed: convention, rows, source)")
    conv = dh.get("convention")
    if conv not in CONVENTIONS:
        fail("dh.convention", f"{conv!r} is not one of {', '.join(map(repr, CONVENTIONS))}"
             if "convention" in dh else "missing required key (\"standard\" or \"modified\")")
    rows = dh.get("rows")
    if not isinstance(rows, list) or not rows:
        fail("dh.rows", "expected a non-empty array of rows "
                        "{ a, alpha, d, theta, joint }")
    lengths = dict(lengths or {})
    n = len(rows)
    if isinstance(joint_types, Mapping):
        types = [joint_types.get(f"q{i + 1}", "revolute") for i in range(n)]
    elif joint_types is None:
        types = ["revolute"] * n
    else:
        types = list(joint_types)
        if len(types) != n:
            fail("dh.rows", f"{n} rows for {len(types)} joints: one row per joint")
    for i, t in enumerate(types):
        if t not in ("revolute", "prismatic"):
            fail(f"joints[{i}].type", f"{t!r} is not \"revolute\" or \"prismatic\"")

    factors: list[ChainFactor] = []
    jidx, ends = [], []
    for i, row in enumerate(rows):
        fld = f"dh.rows[{i}]"
        if not isinstance(row, dict):
            fail(fld, f"expected a table {{ a, alpha, d, theta, joint }}, got {row!r}")
        for key in sorted(row):
            if key not in ROW_KEYS:
                fail(f"{fld}.{key}", f"unknown key (allowed: {', '.join(ROW_KEYS)})")
        for key in ROW_KEYS:
            if key not in row:
                fail(f"{fld}.{key}", "missing required key")
        if row["joint"] != f"q{i + 1}":
            fail(f"{fld}.joint", f"{row['joint']!r}: row {i + 1} moves joint q{i + 1} "
                                 "(the rows are the joints q1..qn in order)")

        def length(key):
            return _length(row[key], f"{fld}.{key}", lengths, fail)

        def angle(key):
            return _angle(row[key], f"{fld}.{key}", fail)

        a, alpha, d, theta = length("a"), angle("alpha"), length("d"), angle("theta")
        src = f"{fld}"
        prismatic = types[i] == "prismatic"
        mot = joint_factor("Tz" if prismatic else "Rz", i, 1, f"{src}.joint")
        row_f: list[ChainFactor | None]
        if conv == "standard":
            row_f = [_c("Rz", theta, f"{src}.theta"), mot, _c("Tz", d, f"{src}.d"),
                     _c("Tx", a, f"{src}.a"), _c("Rx", alpha, f"{src}.alpha")]
            if prismatic:
                row_f[1], row_f[2] = row_f[2], row_f[1]
        else:
            row_f = [_c("Rx", alpha, f"{src}.alpha"), _c("Tx", a, f"{src}.a"),
                     _c("Rz", theta, f"{src}.theta"), mot, _c("Tz", d, f"{src}.d")]
            if prismatic:
                row_f[3], row_f[4] = row_f[4], row_f[3]
        for f in row_f:
            if f is not None:
                if f.joint is not None:
                    jidx.append(len(factors))
                factors.append(f)
        ends.append(len(factors) - 1)
    return DHChain(conv, tuple(factors), tuple(jidx), tuple(ends), tuple(types))


def _c(kind: str, v: tuple[float, str, bool], source: str) -> ChainFactor | None:
    """A constant factor from (value, text, named); None for an unnamed zero."""
    value, text, named = v
    if value == 0.0 and not named:
        return None
    return ChainFactor(kind, None, 1, value, text, source)


def _length(v, fld, lengths, fail) -> tuple[float, str, bool]:
    if isinstance(v, bool):
        fail(fld, f"expected a length in m or a [lengths] name, got {v!r}")
    if isinstance(v, (int, float)):
        x = float(v)
        if not (math.isfinite(x) and abs(x) <= 1e3):
            fail(fld, f"{v!r}: a length must be finite and within +-1000 m")
        return x, toml_float(x), False
    if isinstance(v, str):
        m = _NAME.match(v.strip())
        if not m or m.group(2) == "pi" or re.fullmatch(r"q\d+", m.group(2)):
            fail(fld, f"{v!r} is neither a number nor a length name such as \"L2\" or \"-L2\"")
        name = m.group(2)
        if name not in lengths:
            fail(fld, f"{name!r} is not defined in [lengths]"
                      + (f" ({', '.join(sorted(lengths))})" if lengths else ""))
        sign = -1.0 if m.group(1) == "-" else 1.0
        return sign * float(lengths[name]), ("-" if sign < 0 else "") + name, True
    fail(fld, f"expected a length in m or a [lengths] name, got {type(v).__name__} {v!r}")


def _angle(v, fld, fail) -> tuple[float, str, bool]:
    if isinstance(v, bool):
        fail(fld, f"expected an angle in rad or a pi form, got {v!r}")
    if isinstance(v, (int, float)):
        x = float(v)
    elif isinstance(v, str):
        m = _ANGLE.match(v.replace(" ", ""))
        if not m:
            fail(fld, f"{v!r} is neither a number [rad] nor a multiple of pi such as "
                      "\"pi/2\", \"-pi/2\" or \"3*pi/4\"")
        num = float(m.group(2)) if m.group(2) else 1.0
        den = float(m.group(3)) if m.group(3) else 1.0
        if den == 0.0:
            fail(fld, f"{v!r} divides by zero")
        x = (-1.0 if m.group(1) == "-" else 1.0) * num * math.pi / den
        if abs(x) <= 4 * math.pi:
            return x, v.replace(" ", ""), False
    else:
        fail(fld, f"expected an angle in rad or a pi form, got {type(v).__name__} {v!r}")
    if not (math.isfinite(x) and abs(x) <= 4 * math.pi):
        fail(fld, f"{v!r}: an angle must be finite and within +-4 pi rad (angles are in "
                  "radians: write pi/2, not 90)")
    text, value = angle_text(x)
    return value, text, False
