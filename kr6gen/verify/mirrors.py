"""IR mirrors of the solves in templates/helpers.c.j2 (kr6_ldl3_, kr6_dls_), for
the running error bounds of the procedural kernels: the golden tolerances
(kr6gen/golden.py) and the headers' accuracy statements of the forward dynamics
and the joint velocities (kr6gen/verify/solve_bounds.py)."""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

from ..codegen.ir import Block
from ..codegen.variants import VARIANTS

if TYPE_CHECKING:
    from ..kernels import KernelSet

VARIANT_ORDER = ("f64", "f32")  # index 0, 1 of every per-variant golden array


def _var(n):
    return ("var", n)


def _const(x):
    return ("const", float(x))


def _add(a, b):
    return ("add", a, b)


def _sub(a, b):
    return ("sub", a, b)


def _mul(a, b):
    return ("mul", a, b)


def _div(a, b):
    return ("div", a, b)


def _dot(pairs):
    """a0*b0 + a1*b1 + ... left to right, as the C spells it."""
    out = _mul(*pairs[0])
    for a, b in pairs[1:]:
        out = _add(out, _mul(a, b))
    return out


# The running bounds of the two solves are carried through IR mirrors of the C
# helpers kr6_ldl3_ and kr6_dls_ (templates/helpers.c.j2). Each mirror
# temporary is named "<tag>:<C name>"; check_mirrors prints every mirrored
# statement with the variant's own printer and requires it, verbatim up to
# white space, in the generated helper: when a template changes the arithmetic
# the bound was derived for, golden_files stops instead of writing a
# tolerance that is no longer sound.


def _m(tag, cname):
    return f"{tag}:{cname}"


def ldl3_block(A: list, b: list, x: list, tag: str) -> Block:
    """kr6_ldl3_ (A packed lower triangle, row by row), operation for operation.

    A, b: input nodes; x: the names the three results are stored under."""
    v = {k: _var(_m(tag, k)) for k in ("d0", "l10", "l20", "d1", "l21", "d2", "y0", "y1", "y2",
                                        "x[2]", "x[1]")}
    temps = [
        (_m(tag, "d0"), A[0]),
        (_m(tag, "l10"), _div(A[1], v["d0"])),
        (_m(tag, "l20"), _div(A[3], v["d0"])),
        (_m(tag, "d1"), _sub(A[2], _mul(v["l10"], A[1]))),
        (_m(tag, "l21"), _div(_sub(A[4], _mul(v["l20"], A[1])), v["d1"])),
        (_m(tag, "d2"), _sub(_sub(A[5], _mul(v["l20"], A[3])),
                             _mul(_mul(v["l21"], v["l21"]), v["d1"]))),
        (_m(tag, "y0"), b[0]),
        (_m(tag, "y1"), _sub(b[1], _mul(v["l10"], v["y0"]))),
        (_m(tag, "y2"), _sub(_sub(b[2], _mul(v["l20"], v["y0"])), _mul(v["l21"], v["y1"]))),
        (_m(tag, "x[2]"), _div(v["y2"], v["d2"])),
        (_m(tag, "x[1]"), _sub(_div(v["y1"], v["d1"]), _mul(v["l21"], v["x[2]"]))),
    ]
    x0 = _sub(_sub(_div(v["y0"], v["d0"]), _mul(v["l10"], v["x[1]"])), _mul(v["l20"], v["x[2]"]))
    return Block(temps=tuple(temps),
                 outputs=((x[0], x0), (x[1], v["x[1]"]), (x[2], v["x[2]"])))


def dls_regular_block(J: list, vin: list, out: list, tag: str = "dls") -> Block:
    """kr6_dls_ on its regular path (sigma >= sigma_d): x = adj(J) v / det J."""
    pairs = [((4, 8), (5, 7)), ((2, 7), (1, 8)), ((1, 5), (2, 4)), ((5, 6), (3, 8)),
             ((0, 8), (2, 6)), ((2, 3), (0, 5)), ((3, 7), (4, 6)), ((1, 6), (0, 7)),
             ((0, 4), (1, 3))]
    temps = [(_m(tag, f"C[{i}]"), _sub(_mul(J[a], J[b]), _mul(J[c], J[d])))
             for i, ((a, b), (c, d)) in enumerate(pairs)]
    C = [_var(_m(tag, f"C[{i}]")) for i in range(9)]
    temps.append((_m(tag, "det"), _dot([(J[0], C[0]), (J[1], C[3]), (J[2], C[6])])))
    temps.append((_m(tag, "r"), _div(_const(1.0), _var(_m(tag, "det")))))
    r = _var(_m(tag, "r"))
    outs = tuple((out[i], _mul(_dot([(C[3 * i], vin[0]), (C[3 * i + 1], vin[1]),
                                     (C[3 * i + 2], vin[2])]), r)) for i in range(3))
    return Block(temps=tuple(temps), outputs=outs)


class MirrorOutOfDate(RuntimeError):
    pass


def c_function(source: str, name: str) -> str:
    """The text of `static ... name(...) { ... }` in a generated source."""
    m = re.search(r"^static [^\n]*\b" + re.escape(name) + r"\(.*?^\}$", source, re.S | re.M)
    if not m:
        raise MirrorOutOfDate(f"golden: helper {name} not found in the generated C")
    return m[0]


def _rename(n, names):
    if n[0] == "var":
        return ("var", names.get(n[1], n[1].split(":", 1)[-1]))
    if n[0] == "const":
        return n
    if n[0] == "call":
        return n[:2] + tuple(_rename(a, names) for a in n[2:])
    return (n[0],) + tuple(_rename(a, names) for a in n[1:])


def mirror_statements(b: Block, v, names: dict) -> list[str]:
    """The block's statements as the C helper spells them (white space removed)."""
    out = []
    for target, node in b.temps + b.outputs:
        lhs = names.get(target, target.split(":", 1)[-1])
        if node[0] == "var" and names.get(node[1], node[1].split(":", 1)[-1]) == lhs:
            continue  # an output that only names a temporary
        out.append("".join(f"{lhs} = {v.expr(_rename(node, names))};".split()))
    return out


def check_mirrors(ks: KernelSet, sources: dict[str, str] | None = None) -> None:
    """Raise MirrorOutOfDate unless every mirrored statement is in the helpers.

    sources: {variant name: generated .c text}; default: rendered from ks."""
    from ..codegen.render import render as render_c

    P = ks.model.prefix
    J = [_var(f"J[{i}]") for i in range(9)]
    outs = {"o0": "x[0]", "o1": "x[1]", "o2": "x[2]"}
    mirrors = {
        f"{P}_ldl3_": ldl3_block([_var(f"A[{i}]") for i in range(6)],
                                 [_var(f"b[{i}]") for i in range(3)], list(outs), "l"),
        f"{P}_dls_": dls_regular_block(J, [_var(f"v[{i}]") for i in range(3)], list(outs), "d"),
    }
    for vn in VARIANT_ORDER:
        v = VARIANTS[vn]
        src = sources[vn] if sources is not None else render_c(ks, v)[f"{P}.c"]
        for fn, blk in mirrors.items():
            text = "".join(c_function(src, fn).split())
            for stmt in mirror_statements(blk, v, outs):
                if stmt not in text:
                    raise MirrorOutOfDate(
                        f"golden: {fn} ({vn}) no longer computes `{stmt}`: its arithmetic "
                        "changed in templates/helpers.c.j2, so the running bound mirrored in "
                        "kr6gen/golden.py (ldl3_block, dls_regular_block) must follow")
