"""Typed reads of model-file fields; every failure names file, field and reason."""

from __future__ import annotations

import math
from pathlib import Path


class ModelError(ValueError):
    """A model file is not valid: the message names file, field and reason."""

    def __init__(self, path: str | Path, fld: str, reason: str):
        self.path, self.field, self.reason = str(path), fld, reason
        super().__init__(f"{path}: {fld}: {reason}")


def _join(fld: str, key: str) -> str:
    return f"{fld}.{key}" if fld else key


class Reader:
    """Reads the fields of one model file, failing with a ModelError."""

    def __init__(self, path: str | Path):
        self.path = str(path)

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
            self.fail(name, f"expected a number, got {type(v).__name__} {v!r}")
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
            self.fail(_join(fld, key), f"expected an integer, got {type(v).__name__} {v!r}")
        if v < minimum:
            self.fail(_join(fld, key), f"must be >= {minimum}, got {v}")
        return v

    def string(self, data: dict, key: str, fld: str, default: str | None = None,
               choices: tuple[str, ...] | None = None) -> str:
        if key not in data:
            if default is not None:
                return default
            self.fail(_join(fld, key), "missing required key")
        v = data[key]
        if not isinstance(v, str):
            self.fail(_join(fld, key), f"expected a string, got {type(v).__name__} {v!r}")
        if choices is not None and v not in choices:
            self.fail(_join(fld, key), f"{v!r} is not one of {', '.join(choices)}")
        return v

    def vector(self, data: dict, key: str, fld: str, n: int) -> tuple[float, ...]:
        name = _join(fld, key)
        v = data.get(key)
        if not isinstance(v, list) or len(v) != n:
            self.fail(name, f"expected a list of {n} numbers, got {v!r}")
        return tuple(self._num(x, f"{name}[{i}]") for i, x in enumerate(v))

    def matrix(self, data: dict, key: str, fld: str, n: int) -> tuple[tuple[float, ...], ...]:
        name = _join(fld, key)
        v = data.get(key)
        if not isinstance(v, list) or len(v) != n:
            self.fail(name, f"expected {n} rows of {n} numbers, got {v!r}")
        rows = []
        for i, row in enumerate(v):
            if not isinstance(row, list) or len(row) != n:
                self.fail(f"{name}[{i}]", f"expected a row of {n} numbers, got {row!r}")
            rows.append(tuple(self._num(x, f"{name}[{i}][{j}]") for j, x in enumerate(row)))
        return tuple(rows)
