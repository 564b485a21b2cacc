"""What generated/ holds when the benchmark runs: variants and their prototypes.

The harness times whatever is in generated/ (the lead keeps changing it), so
it reads the kernels' C signatures from each variant's header rather than
from kr6gen.kernels.  kr6gen.kernels is used for op counts only.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

REAL_TYPES = {"double", "float"}
FIXED_TYPES = {"int32_t"}


@dataclass(frozen=True)
class CArg:
    name: str
    ctype: str  # "double", "float", "int", ...
    const: bool
    size: int | None  # array length; None for a scalar by value
    pointer: bool = False  # "int *iterations": a scalar output
    frac: int | None = None  # fixed point: fraction bits of the Q format (value = n 2^-frac)

    @property
    def out(self) -> bool:
        return (self.size is not None or self.pointer) and not self.const

    @property
    def n_values(self) -> int:
        return self.size if self.size is not None else 1


@dataclass(frozen=True)
class Proto:
    ret: str  # "void" or "int"
    name: str  # kernel name without prefix, e.g. "inverse_dynamics"
    cname: str  # C name, e.g. "kr6_inverse_dynamics"
    args: tuple[CArg, ...]

    @property
    def inputs(self) -> list[CArg]:
        return [a for a in self.args if not a.out]

    @property
    def outputs(self) -> list[CArg]:
        return [a for a in self.args if a.out]

    def signature(self, cname: str | None = None, ctype: str | None = None) -> str:
        """The C prototype (without ';'), optionally renamed and retyped."""
        parts = []
        for a in self.args:
            t = ctype if (ctype and a.ctype in REAL_TYPES) else a.ctype
            s = ("const " if a.const else "") + t + " " + ("*" if a.pointer else "") + a.name
            if a.size is not None:
                s += f"[{a.size}]"
            parts.append(s)
        return f"{self.ret} {cname or self.cname}({', '.join(parts)})"


@dataclass(frozen=True)
class Variant:
    name: str  # "f64", "f32", "fixed", ...
    dir: Path
    header: Path
    source: Path
    std: str  # "c89" or "c99"
    protos: tuple[Proto, ...]
    sha256: str  # of header + source
    real: str | None  # the variant's number type (double, float, int32_t); None if unknown
    prefix: str = ""  # C prefix of its symbols, e.g. "kr6" or "kr6x"

    @property
    def fixed(self) -> bool:
        return self.real in FIXED_TYPES

    def proto(self, kernel: str) -> Proto | None:
        for p in self.protos:
            if p.name == kernel:
                return p
        return None


_PROTO = re.compile(r"^(void|int)\s+(\w+)\(([^;]*)\);$", re.M)
_ARG = re.compile(r"^(const\s+)?([A-Za-z_]\w*)\s*(\*)?\s*(\w+)\s*(?:\[(\d+)\])?$")
_DOC_ARG = re.compile(r"^ \*\s+(in|out)\s+(\w+)(?:\[\d+\])?:")
_Q = re.compile(r"\bQ(\d+)\.(\d+)\b")


def _q_formats(header: str, cname: str) -> dict[str, int]:
    """Fraction bits of each argument from the function's doc comment (fixed point:
    "in  q[3]: ... / Q2.29 (int32 = value * 2^29)")."""
    start = header.find(f"/* {cname}:")
    if start < 0:
        return {}
    block = header[start:header.find("*/", start)].splitlines()
    out, cur = {}, None
    for line in block:
        m = _DOC_ARG.match(line)
        if m:
            cur = m.group(2)
            q = _Q.search(line)
            if q:
                out[cur] = int(q.group(2))
            continue
        q = _Q.search(line)
        if cur and cur not in out and q:
            out[cur] = int(q.group(2))
        if line.strip().startswith("* returns") or "error bounds" in line:
            cur = None
    return out


def parse_protos(header: str, prefix: str) -> tuple[str, tuple[Proto, ...]]:
    """(the symbols' prefix, prototypes): functions named <prefix><letters>_<name>."""
    out = []
    found = prefix
    for ret, cname, argtext in _PROTO.findall(header):
        m = re.match(rf"^({re.escape(prefix)}[a-z0-9]*)_(\w+)$", cname)
        if not m:
            continue
        found = m.group(1)
        qf = _q_formats(header, cname)
        args = []
        ok = True
        for a in [x.strip() for x in argtext.split(",")] if argtext.strip() != "void" else []:
            mm = _ARG.match(" ".join(a.split()))
            if not mm:
                ok = False
                break
            const, t, star, nm, size = mm.groups()
            args.append(CArg(nm, t, bool(const), int(size) if size else None, bool(star),
                             qf.get(nm) if t in FIXED_TYPES else None))
        if ok:
            out.append(Proto(ret, m.group(2), cname, tuple(args)))
    return found, tuple(out)


def find_variants(generated: Path, prefix: str) -> list[Variant]:
    out = []
    if not generated.is_dir():
        return out
    for d in sorted(p for p in generated.iterdir() if p.is_dir()):
        h, c = d / f"{prefix}.h", d / f"{prefix}.c"
        if not (h.is_file() and c.is_file()):
            continue
        htext = h.read_text(encoding="utf-8")
        std = "c89" if re.search(r"\bC89\b", htext[:2000]) else "c99"
        sym_prefix, protos = parse_protos(htext, prefix)
        types = {a.ctype for p in protos for a in p.args} - {"int"}
        real = types.pop() if len(types) == 1 and types <= REAL_TYPES | FIXED_TYPES else None
        if real in FIXED_TYPES and any(a.ctype == real and a.frac is None
                                       for p in protos for a in p.args if a.size):
            real = None  # fixed point without a readable Q format for every array
        digest = hashlib.sha256(h.read_bytes() + c.read_bytes()).hexdigest()
        out.append(Variant(d.name, d, h, c, std, protos, digest, real, sym_prefix))
    # f64 first (the reference), then the others by name
    out.sort(key=lambda v: (v.name != "f64", v.name))
    return out


def header_costs(header: str, prefix: str) -> dict[str, str]:
    """The 'cost:' line the header states for each function."""
    out = {}
    cur = None
    for line in header.splitlines():
        m = re.match(rf"^/\* {re.escape(prefix)}[a-z0-9]*_(\w+):", line)
        if m:
            cur = m.group(1)
        m = re.match(r"^ \*\s+cost: (.*)$", line)
        if m and cur:
            out[cur] = m.group(1).strip()
    return out
