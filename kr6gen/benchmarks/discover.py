"""What a generated folder holds when the benchmark runs: variants and their kernels.

The harness times whatever is in the folder (generated/, or a generation of
another arm), so it takes the kernels' C signatures from the folder's
manifest.json (kr6gen.manifest), which generation writes beside the sources:
per variant its files, symbol prefix, C type and standard, and per kernel its
symbol, return type and arguments (direction, shape, C type; fixed point:
fraction bits).  The C text is never read back.  kr6gen.kernels is used for
op counts and baseline expressions only.

A variant whose files are not the ones the manifest describes (their sha256
differs: edited by hand, or a half-finished copy) is refused with the reason:
its manifest would describe other functions than those compiled.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

REAL_TYPES = {"double", "float"}
FIXED_TYPES = {"int32_t"}


@dataclass(frozen=True)
class CArg:
    name: str
    ctype: str  # "double", "float", "int32_t", "int"
    const: bool
    size: int | None  # array length; None for a scalar by value
    pointer: bool = False  # a scalar output written through a pointer ("int *iterations")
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
    sincos: str | None = None  # fixed point: its sincos helper (the trig floor)
    angle_frac: int | None = None  # fixed point: fraction bits of sincos's angle

    @property
    def fixed(self) -> bool:
        return self.real in FIXED_TYPES

    def proto(self, kernel: str) -> Proto | None:
        for p in self.protos:
            if p.name == kernel:
                return p
        return None


class ManifestError(ValueError):
    """A generated folder whose manifest the harness cannot use (the reason)."""


def _arg(a: dict, variant: str, kernel: str) -> CArg:
    t = str(a.get("type", ""))
    shape = a.get("shape")
    if t.endswith("*"):  # the fixed variant spells an int output "int *"
        t = t[:-1].strip()
    if t not in REAL_TYPES | FIXED_TYPES | {"int"} or not isinstance(shape, list) \
            or len(shape) > 1 or a.get("direction") not in ("in", "out"):
        raise ManifestError(f"{variant}/{kernel}: argument {a.get('name')}: type {t!r}, shape "
                            f"{shape!r}, direction {a.get('direction')!r} not understood")
    out = a["direction"] == "out"
    size = int(shape[0]) if shape else None
    if size is None and out:
        raise ManifestError(f"{variant}/{kernel}: output {a.get('name')} without a shape")
    frac = a.get("frac") if t in FIXED_TYPES else None
    if t in FIXED_TYPES and not isinstance(frac, int):
        raise ManifestError(f"{variant}/{kernel}: {a.get('name')}: int32_t without fraction "
                            f"bits")
    if out and t == "int" and size == 1:
        # an int output of one element is a scalar written through a pointer
        # ("int *iterations"), as the C prototype has it
        return CArg(str(a["name"]), t, False, None, True, None)
    return CArg(str(a["name"]), t, not out and size is not None, size, False, frac)


def variant_from_manifest(folder: Path, name: str, doc: dict) -> Variant:
    """One variant of a manifest (ManifestError with the reason if unusable)."""
    files = [folder / f for f in doc.get("files", [])]
    h = next((f for f in files if f.suffix == ".h"), None)
    c = next((f for f in files if f.suffix == ".c"), None)
    if h is None or c is None or not (h.is_file() and c.is_file()):
        raise ManifestError(f"{name}: the files {doc.get('files')} are not all there")
    ctype = doc.get("type")
    prefix = str(doc.get("prefix", "")).rstrip("_")
    protos = []
    for k in doc.get("kernels", []):
        ret = "int" if str(k.get("returns", "")).startswith("int") else "void"
        args = tuple(_arg(a, name, k["name"]) for a in k.get("args", []))
        protos.append(Proto(ret, str(k["name"]), str(k["symbol"]), args))
    sincos = doc.get("sincos") or {}
    digest = hashlib.sha256(h.read_bytes() + c.read_bytes()).hexdigest()
    return Variant(name, h.parent, h, c, str(doc.get("std", "c99")), tuple(protos), digest,
                   ctype if ctype in REAL_TYPES | FIXED_TYPES else None, prefix,
                   sincos.get("symbol"), sincos.get("angle_frac"))


def _files_match(folder: Path, doc: dict, rels: list[str]) -> str | None:
    """None if every file is the one the manifest lists (sha256), else the first not."""
    listed = doc.get("files", {})
    for rel in rels:
        want = (listed.get(rel) or {}).get("sha256")
        got = hashlib.sha256((folder / rel).read_bytes()).hexdigest() \
            if (folder / rel).is_file() else None
        if want is None or got != want:
            return rel
    return None


def find_variants(generated: Path, prefix: str | None = None,
                  notes: list[str] | None = None) -> list[Variant]:
    """The variants of a generated folder, from its manifest.json; f64 first.
    A variant the manifest does not describe faithfully is left out with a note;
    no manifest (an older kr6gen's output, a hand-made folder): none."""
    from ..manifest import read

    notes = notes if notes is not None else []
    doc = read(generated)
    if doc is None:
        notes.append(f"{generated}: no manifest.json written by kr6gen: nothing to time "
                     f"(the harness reads the kernels' signatures from it, never the C)")
        return []
    if prefix is not None and doc.get("model", {}).get("prefix") != prefix:
        notes.append(f"{generated}: its manifest is of the model prefix "
                     f"{doc.get('model', {}).get('prefix')!r}, not {prefix!r}")
        return []
    out = []
    for name, vd in sorted(doc.get("variants", {}).items()):
        try:
            bad = _files_match(generated, doc, list(vd.get("files", [])))
            if bad:
                raise ManifestError(f"{name}: {bad} is not the file the manifest describes "
                                    f"(sha256 differs): its kernels may have other signatures")
            out.append(variant_from_manifest(generated, name, vd))
        except (ManifestError, KeyError, TypeError, ValueError, OSError) as e:
            notes.append(f"variant {name}: not timed: {e}")
    out.sort(key=lambda v: (v.name != "f64", v.name))
    return out


def manifest_model(generated: Path) -> dict | None:
    """The manifest's model entry (name, file, digest, prefix, numbers), or None."""
    from ..manifest import read

    doc = read(generated)
    return None if doc is None else doc.get("model")
