"""Typed reads of model-file fields; every failure names file, field and reason.

Every string of a model file that reaches generated text (the C headers and
sources, the golden vectors, manifest.json, the report) passes through one
check, `text_problem`: model files travel between people and tools, and a
name that closed a C comment could put code into every firmware that includes
the header.  The rule is a whitelist, so nothing printed can escape the
comment or line it is printed in, whatever the template around it:

* printable ASCII only (C's basic source character set; no line breaks, tabs,
  control or non-ASCII characters);
* none of  "  \\  $  `  (string literals, escapes and line splices, matplotlib's
  mathematics, Markdown code);
* no "/*", "*/" (comments) and no "??" (trigraphs: "??/" is a backslash in C89
  to C17), and no "/" or "*" at either end, which a template's own "*" or "/"
  next to it would join into a comment delimiter;
* not blank, at most TEXT_MAX characters.
"""

from __future__ import annotations

import math
import re
import unicodedata
from pathlib import Path

TEXT_MAX = 200
# every length, fixed translation and centre of mass of a model [m]
MAX_LENGTH = 100.0
LENGTH_WHY = ("the longest serial arms, concrete-pump booms, reach about 70 m; float32 "
              "resolves a position to 4 units in the last place of the arm's size, "
              "1.2e-4 m at 4 x 100 m, and the kernels' accuracy statements are verified "
              "up to that size")
_FORBIDDEN = {'"': "a C string delimiter", "\\": "a C escape and line splice",
              "$": "a mathematics delimiter in the report's figures",
              "`": "a Markdown code delimiter in the report"}
_SEQUENCES = (("/*", "opens a C comment"), ("*/", "closes the C comment it is printed in"),
              ("??", "starts a C trigraph (\"??/\" reads as a backslash)"))


class InputError(ValueError):
    """Invalid input or environment (exit status 2): the message names the file (or
    option), the field and the reason."""

    def __init__(self, path: str | Path, fld: str, reason: str):
        self.path, self.field, self.reason = str(path), fld, reason
        super().__init__(f"{path}: {fld}: {reason}")


class ModelError(InputError):
    """A model file is not valid: the message names file, field and reason."""


def one_line(text) -> str:
    """text with every line break and control character escaped: an error is one
    line whatever a file name or a model file holds."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in str(text))


def shown(v, limit: int = 60) -> str:
    """repr(v), cut to about `limit` characters: values quoted in messages stay short
    (a model file may hold a 400-digit number or a list nested 1000 deep)."""
    try:
        r = repr(v)
    except (RecursionError, ValueError):  # ValueError: int beyond sys.get_int_max_str_digits
        r = f"<{type(v).__name__}>"
    return r if len(r) <= limit else r[:limit - 5] + "...." + r[-1:]


def _char(ch: str) -> str:
    name = unicodedata.name(ch, "")
    return f"U+{ord(ch):04X}" + (f" ({name.lower()})" if name else "")


def text_problem(s: str) -> str | None:
    """Why the string s may not be printed into generated text, or None if it may.
    The single check every printed string of a model file passes (module doc)."""
    if not s.strip():
        return "is blank: say what it is"
    if len(s) > TEXT_MAX:
        return (f"is {len(s)} characters long: at most {TEXT_MAX} (it is printed on one "
                f"line of the generated headers)")
    for i, ch in enumerate(s):
        o = ord(ch)
        if o > 126:
            return (f"character {i + 1} is {_char(ch)}: generated C is plain ASCII (C's "
                    f"basic source character set), so every printed text is too")
        if o < 32 or o == 127:
            return (f"character {i + 1} is {_char(ch)}, a control character: each text is "
                    f"printed on one line of a C comment")
        if ch in _FORBIDDEN:
            return (f"character {i + 1} is {ch!r}, {_FORBIDDEN[ch]}: printed texts may not "
                    f"hold any of {' '.join(_FORBIDDEN)}")
    found = sorted((s.find(seq), seq, why) for seq, why in _SEQUENCES if seq in s)
    if found:  # the first one in the text
        at, seq, why = found[0]
        return f"holds {seq!r} at character {at + 1}, which {why}"
    if s[0] in "/*" or s[-1] in "/*":
        return ("begins or ends with '/' or '*': next to the '*' or '/' of the comment it "
                "is printed in, that would open or close a C comment")
    return None


def check_text(path: str | Path, fld: str, s: str) -> str:
    """s, or ModelError naming the field if text_problem refuses it."""
    why = text_problem(s)
    if why:
        raise ModelError(path, fld, f"{shown(s)} {why}")
    return s


_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _join(fld: str, key) -> str:
    """fld.key; a key that is not a bare TOML key is quoted (escaped), so the field
    name stays one printable line whatever the file holds."""
    key = key if isinstance(key, str) and _KEY.fullmatch(key) else shown(str(key), 40)
    return f"{fld}.{key}" if fld else key


def _too_big(v: int) -> bool:
    return abs(v) > 1.7976931348623157e308


class Reader:
    """Reads the fields of one model file, failing with a ModelError."""

    def __init__(self, path: str | Path):
        self.path = str(path)
        self.warnings: list[str] = []  # "field: reason" of data kept with a warning

    def warn(self, fld: str, reason: str) -> None:
        self.warnings.append(f"{fld}: {reason}")

    def fail(self, fld: str, reason: str):
        raise ModelError(self.path, fld, reason)

    def table(self, data, fld: str, allowed: set[str], required: set[str]) -> dict:
        if not isinstance(data, dict):
            self.fail(fld, f"expected a table, got {type(data).__name__}")
        for key in sorted(data):
            if key not in allowed:
                self.fail(_join(fld, key),
                          f"unknown key (allowed: {', '.join(sorted(allowed))})")
        for key in sorted(required):
            if key not in data:
                self.fail(_join(fld, key), "missing required key")
        return data

    def _num(self, v, name: str, positive: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(name, f"expected a number, got {type(v).__name__} {shown(v)}")
        if isinstance(v, int) and _too_big(v):
            self.fail(name, f"an integer of {len(str(abs(v)))} digits is beyond any double "
                            f"(at most 1.8e308) and any physical value")
        v = float(v)
        if not math.isfinite(v):
            self.fail(name, f"must be finite, got {v}")
        if positive and v <= 0:
            self.fail(name, f"must be > 0, got {v}")
        return v

    def number(self, data: dict, key: str, fld: str, positive: bool = False,
               default: float | None = None) -> float:
        if key not in data:
            if default is not None:
                return default
            self.fail(_join(fld, key), "missing required key")
        return self._num(data[key], _join(fld, key), positive)

    def integer(self, data: dict, key: str, fld: str, minimum: int, default: int) -> int:
        v = data.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(_join(fld, key), f"expected an integer, got {type(v).__name__} "
                                       f"{shown(v)}")
        if v < minimum:
            self.fail(_join(fld, key), f"must be >= {minimum}, got {shown(v)}")
        return v

    def string(self, data: dict, key: str, fld: str, default: str | None = None,
               choices: tuple[str, ...] | None = None) -> str:
        """A string field; unless it is one of `choices`, it passes text_problem
        (every string of a model file may end up printed)."""
        if key not in data:
            if default is not None:
                return default
            self.fail(_join(fld, key), "missing required key")
        v = data[key]
        if not isinstance(v, str):
            self.fail(_join(fld, key), f"expected a string, got {type(v).__name__} "
                                       f"{shown(v)}")
        if choices is not None:
            if v not in choices:
                self.fail(_join(fld, key), f"{shown(v)} is not one of {', '.join(choices)}")
            return v
        return check_text(self.path, _join(fld, key), v)

    def vector(self, data: dict, key: str, fld: str, n: int) -> tuple[float, ...]:
        name = _join(fld, key)
        v = data.get(key)
        if not isinstance(v, list) or len(v) != n:
            self.fail(name, f"expected a list of {n} numbers, got {shown(v)}")
        return tuple(self._num(x, f"{name}[{i}]") for i, x in enumerate(v))

    def matrix(self, data: dict, key: str, fld: str, n: int) -> tuple[tuple[float, ...], ...]:
        name = _join(fld, key)
        v = data.get(key)
        if not isinstance(v, list) or len(v) != n:
            self.fail(name, f"expected {n} rows of {n} numbers, got {shown(v)}")
        rows = []
        for i, row in enumerate(v):
            if not isinstance(row, list) or len(row) != n:
                self.fail(f"{name}[{i}]", f"expected a row of {n} numbers, got {shown(row)}")
            rows.append(tuple(self._num(x, f"{name}[{i}][{j}]") for j, x in enumerate(row)))
        return tuple(rows)
