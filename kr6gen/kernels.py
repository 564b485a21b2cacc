"""The list of kernels: their C signatures, documentation and symbolic content.

A kernel is either
* an expression kernel: outputs are SymPy expressions of the inputs, emitted
  as one CSE'd straight-line block; or
* a procedural kernel: a template with control flow (branches, loops,
  statuses) around CSE'd blocks, e.g. the IK and the 3x3 solves.

Everything here is variant-independent; kr6gen.codegen.render prints it.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field
from functools import cached_property
from fractions import Fraction

import sympy as sp

from .codegen.ir import Block, OpCount, build_block
from .codegen.variants import VARIANTS, position_resolution
from .derive import recursive as rec
from .derive.binder import Binder
from .derive.drive import drive_terms
from .derive.serial import Serial, serial_from_model
from .derive.regroup import grouped
from .model import Model
from .symbolic import kinematics as kin
from .symbolic.chain import Chain
from .symbolic.ik import ChainShapeError, IKGeometry, match_chain
from .verify import damping

# Fu's Lagrange-Euler expansion is a candidate derivation up to this many joints,
# and while D's expansion has at most LAGRANGE_TERMS terms: its terms grow
# exponentially with n (measured on a chain of alternating axes: D, c and H take
# 1.2 s at n = 3, 6.5 s at 4, 39 s at 5) and with every fixed angle that is not a
# quarter turn, where the recursive derivations (kr6gen.derive.recursive) grow
# linearly.  D's terms: the KR 6 24, a KR 6 with a wrist pitch 75 (its inverse
# dynamics 206 operations expanded against 272 recursive), a SCARA 19, a
# 4-joint chain with fixed angles of 1.67 and 2.39 rad 1031 (its CSE takes
# minutes and loses to the recursive form).
LAGRANGE_MAX = 4
LAGRANGE_TERMS = 200


@dataclass(frozen=True)
class Spec:
    """What an expression kernel computes, as derived: outputs (target, SymPy
    expression) in the names of `names`, the trig prologue, and the named
    intermediates (symbol, expression) the outputs read (the recursive
    derivations' Binder definitions; none for the expanded forms).  The
    references (golden vectors, the interpreter of kr6gen check) evaluate it."""

    outs: tuple
    names: dict
    prologue: tuple
    defs: tuple = ()

    def __iter__(self):  # (outs, names, prologue), as the expanded forms read it
        return iter((self.outs, self.names, self.prologue))

    def block(self, cse: bool = False) -> Block:
        """The spec as a block: un-CSE'd by default (the interpreter's, the op count
        before CSE), its named intermediates as temporaries."""
        return build_block(list(self.outs), self.names, prologue=list(self.prologue),
                           cse=cse, defs=list(self.defs))


@dataclass(frozen=True)
class Arg:
    name: str
    size: int  # number of scalars; 1 with pointer=False is a scalar by value
    doc: str
    out: bool = False
    ctype: str = "real"  # "real" or "int"
    pointer: bool = True
    unit: str = ""  # of the values, for the accuracy statements


@dataclass
class Kernel:
    name: str  # without prefix
    group: str  # "kinematics", "ik", "dynamics"
    brief: str
    doc: list[str]
    args: list[Arg]
    returns_status: bool = False
    statuses: list[str] = field(default_factory=list)
    # expression kernel: the block of outputs
    block: Block | None = None
    # procedural kernel: template name, blocks and constants
    template: str | None = None
    blocks: dict[str, Block] = field(default_factory=dict)
    consts: dict[str, float] = field(default_factory=dict)
    # header macros: name -> (value of the variant, is_integer, doc), e.g. defaults
    defines: dict[str, tuple] = field(default_factory=dict)
    # for verification: what the block was built from, (outputs, names, prologue)
    spec: tuple | None = None
    # the block with one sin and cos per joint, when `block` uses an angle sum
    # instead (see angle_sum_block); the fixed-point variant lowers this one
    block_per_joint: Block | None = None
    # the same for a procedural kernel's blocks (joint_velocity's Jacobian)
    blocks_per_joint: dict[str, Block] = field(default_factory=dict)
    # a procedural kernel whose template reads constants that depend on the variant
    # beyond literals of `consts` (tables, texts): (variant, prefix) -> the entries of
    # its template context k it sets (e.g. "c", "blocks")
    context_of: object = None
    # (variant) -> its accuracy statement for the header, where it is not a block's
    accuracy_of: object = None
    # why the fixed-point variant leaves it out, where it does by design
    fixed_reason: str | None = None

    @property
    def ops(self) -> OpCount:
        total = OpCount()
        for b in ([self.block] if self.block else []) + list(self.blocks.values()):
            total = total + b.ops
        return total


def trig_prologue(ch):
    """s_j = sin(q_j), c_j = cos(q_j) of every revolute joint: each computed once,
    in joint order.  `ch`: a Chain or a Serial (the same symbols)."""
    pro = []
    for j in ch.revolute_joints:
        pro.append((str(ch.s[j]), sp.sin(ch.q[j])))
        pro.append((str(ch.c[j]), sp.cos(ch.q[j])))
    return pro


def array_names(syms, cname: str) -> dict:
    return {s: f"{cname}[{i}]" for i, s in enumerate(syms)}


def base_names(ch, qname: str = "q") -> dict:
    names = array_names(ch.q, qname)
    for j in ch.revolute_joints:
        names[ch.s[j]] = str(ch.s[j])
        names[ch.c[j]] = str(ch.c[j])
    return names


# time of a lone sin (or cos) against a sin and cos of one angle, both by the
# inline table (kr6gen.codegen.trig; they share its lookup and polynomials): the
# bench's floors, 6.2 ns for sin(q2) + cos(q2 + q3) against 8.5 ns for the two pairs
# of q2 and q2 + q3, 2.4 ns of loop overhead in both (x86-64, -O2; 0.75 with the
# 1/16 rad table, 0.72 with libm).
LONE_TRIG_COST = 0.62


def trig_cost(b: Block) -> float:
    """sin and cos calls of a block's prologue, in sincos pairs."""
    by_arg: dict = {}
    for _, node in b.temps:
        if node[0] == "call" and node[1] in ("sin", "cos"):
            by_arg.setdefault(node[2], set()).add(node[1])
    return sum(1.0 if len(f) == 2 else LONE_TRIG_COST for f in by_arg.values())


def _circle_reduce(e: sp.Expr, a: sp.Symbol, b: sp.Symbol) -> sp.Expr:
    """e with every a^2 replaced by 1 - b^2 (exact when a, b are sin and cos of
    one angle): a^d b^m -> a^(d mod 2) b^m (1 - b^2)^(d div 2)."""
    keep, reduced = [], []
    for t in sp.Add.make_args(sp.expand(e)):
        d = int(t.as_powers_dict().get(a, 0))
        if d < 2:
            keep.append(t)
        else:  # term by term, without building a Poly: the slow part of the search
            reduced.append(sp.expand(t / a ** d * a ** (d % 2) * (1 - b ** 2) ** (d // 2)))
    return sp.Add(*keep, *reduced)


def angle_sum_block(ch: Chain, outs, names, plain: Block, defs=()):
    """The block rewritten with the angle sum of two consecutive joints, if that
    needs fewer sin/cos evaluations, or as many and fewer operations; else None.

    With s_jk = sin(q_j + q_k), c_jk = cos(q_j + q_k) (k = j + 1), s_k = s_jk c_j - c_jk s_j
    and c_k = c_jk c_j + s_jk s_j exactly; after reduction modulo s^2 + c^2 = 1 an
    output may need fewer of the four: gravity's c_i(q) of the KR 6 needs only
    s_2 and c_23, one sin and one cos instead of two sincos pairs.  With the
    four, the arm's plane geometry often reads shorter in q_2 and q_2 + q_3:
    the KR 6's Jacobian 35 -> 21 operations, FK 30 -> 22, D 41 -> 33, H 45 -> 37
    (the dynamics written in D and its derivatives go further, see
    LagrangeForm.in_angle_sum). Cost: the rewriting and reduction, about 0.7 s
    of the derivation. `defs` (named intermediates, see build_block) are
    rewritten alike."""
    best, best_cost = None, trig_cost(plain)
    nd = len(defs)
    outs = list(defs) + list(outs)
    used = set().union(*(sp.sympify(e).free_symbols for _, e in outs))
    for j in range(ch.model.n - 1):
        k = j + 1
        if not (ch.revolute(j) and ch.revolute(k)):
            continue  # an angle sum of two rotations only
        sj, cj, sk, ck = ch.s[j], ch.c[j], ch.s[k], ch.c[k]
        if not ({sk, ck} & used and {sj, cj} & used):
            continue  # it would only add the sin and cos of a joint the block does not read
        tag = f"{j + 1}{k + 1}"
        S, C = sp.Symbol(f"s{tag}", real=True), sp.Symbol(f"c{tag}", real=True)
        sub = {sk: S * cj - C * sj, ck: C * cj + S * sj}
        expanded = [(t, sp.expand(sp.sympify(e).xreplace(sub))) for t, e in outs]
        # of the four reductions modulo s^2 + c^2 = 1, CSE only the shortest
        # (SymPy's operation count before CSE; CSE is the expensive step)
        cands = []
        for first in itertools.product(((sj, cj), (cj, sj)), ((S, C), (C, S))):
            new = []
            for t, e in expanded:
                for a, b in first:
                    if e.has(a):
                        e = _circle_reduce(e, a, b)
                new.append((t, e))
            cands.append((sum(sp.count_ops(e) for _, e in new), len(cands), new))
        for _, _, new in sorted(cands, key=lambda c: c[:2])[:1]:
            nm = dict(names)
            nm[S], nm[C] = str(S), str(C)
            angle = ch.q[j] + ch.q[k]
            pro = trig_prologue(ch) + [(str(S), sp.sin(angle)), (str(C), sp.cos(angle))]
            b = build_block(new[nd:], nm, prologue=pro, defs=new[:nd])
            cost = trig_cost(b)
            ref = best if best is not None else plain
            if cost < best_cost - 1e-9 or (abs(cost - best_cost) < 1e-9
                                             and b.ops.total < ref.ops.total):
                best, best_cost = b, cost
    return best


def _cached(built, B, target: str):
    """The block built for Binder B (outputs o[i]) with its outputs named target[i].
    built holds (B, block) under id(B), so B lives as long as its entry and no
    other Binder can come to have its id."""
    entry = built.get(id(B)) if built else None
    if entry is None or entry[0] is not B:
        return None
    return _retarget(entry[1], lambda t: f"{target}[{t[2:-1]}]")


def best_block(ch: Chain, outs, names, candidates, blocks=(), spec_sums: bool = True,
               recursive=None, recursive_block=None) -> dict:
    """Keyword arguments of Kernel for an expression kernel whose outputs `outs`
    (the spec: what the kernel computes, as derived) may also be written other
    ways: `candidates` is a list of (outputs, defs), each the same functions in
    named intermediates (build_block's defs).  Every form is tried with one
    sin and cos per joint and with angle sums (angle_sum_block); the block is
    the one with the fewest sin/cos evaluations, then the fewest operations.
    block_per_joint (what the fixed-point variant lowers: its Q2.29 angles
    cannot hold an angle sum) is the per-joint form with the fewest
    operations, set when it is not the block.  `blocks` are further
    candidates, already built.
    `candidates` may be (outputs, defs, False): tried with one sin and cos per
    joint only (LagrangeForm.in_angle_sum builds its angle-sum forms itself);
    spec_sums=False does the same for the spec's own form, when the
    candidates already cover its angle sums (the dynamics: the search on the
    expanded h, tau costs seconds and loses to LagrangeForm.in_angle_sum).
    `recursive`: (outputs, defs) of the recursive derivation
    (kr6gen.derive.recursive), one sin and cos per joint, a candidate for both
    the block and block_per_joint."""
    pro = trig_prologue(ch)
    plain = build_block(outs, names, prologue=pro)
    best, key = plain, (trig_cost(plain), plain.ops.total)
    tries, per_joint = [], plain
    for c_outs, c_defs, *summed in [(outs, (), spec_sums)] + list(candidates):
        pj = plain if not c_defs else build_block(c_outs, names, prologue=pro, defs=c_defs)
        tries.append(pj)
        if pj.ops.total < per_joint.ops.total:
            per_joint = pj
        if not summed or summed[0]:
            tries.append(angle_sum_block(ch, c_outs, names, pj, c_defs))
    if recursive is not None:
        rb = recursive_block if recursive_block is not None else \
            build_block(recursive[0], names, prologue=pro, defs=recursive[1])
        tries.append(rb)
        if rb.ops.total < per_joint.ops.total:
            per_joint = rb
    for b in tries + list(blocks):
        if b is None:
            continue
        kb = (trig_cost(b), b.ops.total)
        if kb[0] < key[0] - 1e-9 or (abs(kb[0] - key[0]) < 1e-9 and kb[1] < key[1]):
            best, key = b, kb
    kw = {"block": best, "spec": Spec(tuple(outs), names, tuple(pro))}
    if best is not per_joint:
        kw["block_per_joint"] = per_joint
    return kw


def expr_spec(ch: Chain, target: str, exprs, qname="q", extra_names=None) -> dict:
    """Keyword arguments of Kernel for an expression kernel writing target[i] = exprs[i]."""
    names = base_names(ch, qname)
    names.update(extra_names or {})
    outs = [(f"{target}[{i}]", e) for i, e in enumerate(exprs)]
    return best_block(ch, outs, names, [])


@dataclass
class LagrangeForm:
    """The dynamics in named intermediates: D_ik (i <= k) and its derivatives
    dD_ik/dq_j, the symbols the Christoffel form of h reads.

    D_ik   entries of D(q) that are not constant (constants stay inline)
    dD     (i, k, j) -> d D_ik / d q_j as a symbol, or 0
    h_i = sum_{k,m} G_ikm qd_k qd_m,  G_ikm = (dD_ik/dq_m + dD_im/dq_k - dD_km/dq_i) / 2,
    the Christoffel symbols of the first kind: Fu's h_ikm (eq. 18) are these,
    both being symmetric in (k, m) with the same quadratic form in qd (the
    Lagrange equations), which tests/test_dynamics.py checks exactly.  Written
    so, h shares the derivatives of D (d D_11 / d q_2 appears in h_1 and in h_2)
    instead of expanding every h_ikm separately."""
    D: sp.Matrix
    dD: dict
    D_defs: list
    dD_defs: list
    # in_angle_sum: the prologue entries of s_jk, c_jk, and the rewriting of
    # other expressions of the kernel (gravity, potential) into that basis
    prologue: list = field(default_factory=list)
    sub: dict = field(default_factory=dict)
    first: tuple = ()

    def rewrite(self, e: sp.Expr) -> sp.Expr:
        """An expression in one sin and cos per joint, in this form's angles."""
        if not self.sub:
            return e
        e = sp.expand(sp.sympify(e).xreplace(self.sub))
        for a, b in self.first:
            if e.has(a):
                e = _circle_reduce(e, a, b)
        return sp.expand(e)

    @classmethod
    def of(cls, ch: Chain, D: sp.Matrix) -> "LagrangeForm":
        n = ch.model.n
        Dn, dD, D_defs, dD_defs = sp.zeros(n, n), {}, [], []
        for i in range(n):
            for k in range(i, n):
                e = D[i, k]
                if e.free_symbols:
                    sym = sp.Symbol(f"D{i + 1}{k + 1}", real=True)
                    D_defs.append((sym, e))
                    Dn[i, k] = Dn[k, i] = sym
                else:
                    Dn[i, k] = Dn[k, i] = e
                for j in range(n):
                    d = ch.pythagoras(ch.d(e, j + 1)) if e.free_symbols else sp.Integer(0)
                    if d.free_symbols:
                        sym = sp.Symbol(f"dD{i + 1}{k + 1}_q{j + 1}", real=True)
                        dD_defs.append((sym, d))
                        d = sym
                    dD[(i, k, j)] = dD[(k, i, j)] = d
        return cls(Dn, dD, D_defs, dD_defs)

    @classmethod
    def in_angle_sum(cls, ch: Chain, D: sp.Matrix, j: int):
        """The same in the angles a_j = q_j and a_jk = q_j + q_k (k = j + 1, see
        angle_sum_block): D_ik rewritten in s_j, c_j, s_jk, c_jk and reduced
        modulo s^2 + c^2 = 1 (of the four reductions the shortest), and its
        partial derivatives in those angles, d/dq_k = d/da_jk and
        d/dq_j = d/da_j + d/da_jk: the term d/da_j (named dD.._a<j>) is often
        much shorter than d/dq_j (the KR 6's d D_11 / d a_2 is 4 terms, d D_11 / d q_2
        is 9).  None unless D depends on both q_j and q_k."""
        n, k = ch.model.n, j + 1
        if not (ch.revolute(j) and ch.revolute(k)):
            return None  # an angle sum of two rotations only
        sj, cj, sk, ck = ch.s[j], ch.c[j], ch.s[k], ch.c[k]
        if not (any(e.has(sk) or e.has(ck) for e in D) and any(e.has(sj) or e.has(cj) for e in D)):
            return None  # it would only add the sin and cos of a joint D does not read
        tag = f"{j + 1}{k + 1}"
        S, C = sp.Symbol(f"s{tag}", real=True), sp.Symbol(f"c{tag}", real=True)
        sub = {sk: S * cj - C * sj, ck: C * cj + S * sj}
        upper = [(i, m) for i in range(n) for m in range(i, n)]
        new = {im: sp.expand(D[im].xreplace(sub)) for im in upper}

        def reduce(e, first):
            for a, b in first:
                if e.has(a):
                    e = _circle_reduce(e, a, b)
            return sp.expand(e)

        firsts = list(itertools.product(((sj, cj), (cj, sj)), ((S, C), (C, S))))
        first = min(firsts, key=lambda f: (sum(sp.count_ops(reduce(e, f)) for e in new.values()),
                                           firsts.index(f)))
        # basis angles: every joint but k by its own s, c; a_jk by S, C
        basis = {i: (ch.s[i], ch.c[i]) for i in range(n) if i != k}
        basis["jk"] = (S, C)

        def partial(e, x):
            s_, c_ = basis[x]
            return reduce(sp.diff(e, s_) * c_ - sp.diff(e, c_) * s_, first)

        Dn, dD, D_defs, dD_defs = sp.zeros(n, n), {}, [], []
        for i, m in upper:
            e = reduce(new[(i, m)], first)
            if not e.free_symbols:
                Dn[i, m] = Dn[m, i] = e
                for x in range(n):
                    dD[(i, m, x)] = dD[(m, i, x)] = sp.Integer(0)
                continue
            sym = sp.Symbol(f"D{i + 1}{m + 1}", real=True)
            D_defs.append((sym, e))
            Dn[i, m] = Dn[m, i] = sym
            parts = {x: partial(e, x) for x in basis}

            def atom(label, d):
                if not d.free_symbols:
                    return d
                ps = sp.Symbol(f"dD{i + 1}{m + 1}_{label}", real=True)
                dD_defs.append((ps, d))
                return ps

            for x in basis:
                if x not in (j, "jk"):
                    dD[(i, m, x)] = dD[(m, i, x)] = atom(f"q{x + 1}", parts[x])
            dk = atom(f"q{k + 1}", parts["jk"])
            if reduce(parts[j] + parts["jk"], first) == 0:  # D_im depends on q_k alone
                dj = sp.Integer(0)
            elif parts["jk"] == 0:
                dj = atom(f"q{j + 1}", parts[j])
            else:  # d/dq_j, read by several h_i: a named sum
                dj = atom(f"q{j + 1}", atom(f"a{j + 1}", parts[j]) + dk)
            dD[(i, m, k)] = dD[(m, i, k)] = dk
            dD[(i, m, j)] = dD[(m, i, j)] = dj
        angle = ch.q[j] + ch.q[k]
        return cls(Dn, dD, D_defs, dD_defs,
                   prologue=[(str(S), sp.sin(angle)), (str(C), sp.cos(angle))],
                   sub=sub, first=first)

    @staticmethod
    def doc_lines(blocks) -> list[str]:
        """What a kernel's header says when the C of its blocks reads these
        intermediates (D11, ..., dD11_q2, dD11_a2, ...); [] if it does not."""
        names = {name for b in blocks if b for name, _ in b.temps}
        entries = any(re.fullmatch(r"D\d\d", n) for n in names)
        derivatives = any(re.fullmatch(r"dD\d\d_[aq]\d+", n) for n in names)
        if not (entries or derivatives):
            return []
        held = sorted({m.group(1) for n in names
                       for m in [re.fullmatch(r"dD\d\d_a(\d+)", n)] if m})
        lines = ["Computed with named intermediates (indices 1-based, as in the paper):"]
        if entries:
            lines.append("  D11, D12, ...: the entries D_ik of D(q);")
        if derivatives:
            lines.append("  dD11_q2, ...: d D_ik / d q_j;")
        for j in held:  # LagrangeForm.in_angle_sum
            k = int(j) + 1
            lines.append(f"  dD11_a{j}, ...: d D_ik / d q{j} with q{j} + q{k} held fixed "
                         f"(dDik_q{j} = dDik_a{j} + dDik_q{k});")
        if derivatives:
            lines += ["  eq. 18's h_ikm = (dD_ik/dq_m + dD_im/dq_k - dD_km/dq_i) / 2, the Christoffel",
                      "  symbols of D (h_i = sum_km h_ikm qd_k qd_m)."]
        else:
            lines[-1] = lines[-1][:-1] + "."
        return lines

    def h(self, qd) -> list[sp.Expr]:
        """h_i, each velocity product once: qd_k^2 (G_ikk) and qd_k qd_m, k < m (2 G_ikm)."""
        n, d = len(qd), self.dD
        out = []
        for i in range(n):
            e = sp.Integer(0)
            for k in range(n):
                e += (d[(i, k, k)] - sp.Rational(1, 2) * d[(k, k, i)]) * qd[k] ** 2
                for m in range(k + 1, n):
                    e += (d[(i, k, m)] + d[(i, m, k)] - d[(k, m, i)]) * qd[k] * qd[m]
            out.append(e)
        return out


def q_arg(model: Model) -> Arg:
    n = model.n
    kinds = {j.kind for j in model.joints}
    unit = "rad" if kinds == {"revolute"} else ("m" if kinds == {"prismatic"} else "rad or m")
    return Arg("q", n, f"joint positions q1..q{n} [{unit}]" if n > 1 else f"joint position q1 [{unit}]")


@dataclass
class Derivation:
    """The derivations a model's kernels are chosen from: the recursive ones for
    every chain (kr6gen.derive), Fu's Lagrange-Euler expansion (Chain and
    Dynamics, the paper's formulation) up to LAGRANGE_MAX joints.  Each kernel
    takes whichever form has the fewest sin/cos evaluations, then operations
    (best_block); the spec (what the references evaluate) is the expanded
    form where there is one, else the recursive form with its intermediates."""

    model: Model
    ser: Serial
    lag: Chain | None

    @classmethod
    def of(cls, model: Model) -> "Derivation":
        d = cls(model, serial_from_model(model),
                Chain(model) if model.n <= LAGRANGE_MAX else None)
        if d.lag is not None:
            terms = sum(len(sp.Add.make_args(e)) for e in d.dynamics.D)
            if terms > LAGRANGE_TERMS:
                d = cls(model, d.ser, None)
        return d

    @property
    def syms(self):
        return self.lag if self.lag is not None else self.ser

    @cached_property
    def dynamics(self):
        """Fu's Lagrange-Euler terms (kr6gen.symbolic.dynamics), where there is a Chain."""
        from .symbolic.dynamics import Dynamics

        return Dynamics(self.lag) if self.lag is not None else None

    def names(self, qname: str = "q", **arrays) -> dict:
        names = base_names(self.syms, qname)
        for cname, syms in arrays.items():
            names.update(array_names(syms, cname))
        return names

    def kernel_kw(self, target: str, lag_exprs, rec_make, names=None, candidates=(),
                  blocks=(), spec_sums: bool = True, built=None) -> dict:
        """Kernel keyword arguments for outputs target[i]: the expanded expressions
        lag_exprs (None: no expanded form), the recursive form rec_make() ->
        (expressions, Binder).  built: {id(Binder): its block, outputs o[i]}, the
        recursive forms' blocks already built (dynamics_kernels' choice between the
        chain's own and its grouped bodies), reused rather than built again."""
        names = names or self.names()
        rexprs, B = rec_make()
        routs = [(f"{target}[{i}]", e) for i, e in enumerate(rexprs)]
        rb = _cached(built, B, target)
        if self.lag is not None and lag_exprs is not None:
            outs = [(f"{target}[{i}]", e) for i, e in enumerate(lag_exprs)]
            return best_block(self.lag, outs, names, list(candidates), blocks,
                              spec_sums=spec_sums, recursive=(routs, B.defs),
                              recursive_block=rb)
        pro = trig_prologue(self.syms)
        return {"block": rb if rb is not None else
                build_block(routs, names, prologue=pro, defs=B.defs),
                "spec": Spec(tuple(routs), names, tuple(pro), tuple(B.defs))}

    # -- the recursive forms ---------------------------------------------------
    def rec_pose(self):
        B = Binder()
        fr = rec.frames(self.ser, B)
        R, p = rec.end_pose(self.ser, B, fr)
        return [R[i, j] if j < 3 else p[i] for i in range(3) for j in range(4)], B

    def rec_frame_pose(self, frame):
        """A named frame's pose ([[frames]]): the frame right after its joint's factor
        (the base frame for "base") times the frame's constant factors, exactly."""
        from .derive.serial import constant_factor

        B = Binder()
        fr = rec.frames(self.ser, B)
        R, p = fr[frame.joint] if frame.joint >= 0 else (sp.eye(3), [sp.Integer(0)] * 3)
        E = sp.eye(4)
        for f in frame.factors:
            E = E * constant_factor(f)
        Rf = R * E[:3, :3]
        pf = [p[i] + sum((R[i, k] * E[k, 3] for k in range(3)), sp.Integer(0)) for i in range(3)]
        return [Rf[i, j] if j < 3 else pf[i] for i in range(3) for j in range(4)], B

    def rec_position(self):
        B = Binder()
        fr = rec.frames(self.ser, B)
        return rec.end_pose(self.ser, B, fr)[1], B

    def rec_jacobians(self):
        B = Binder()
        fr = rec.frames(self.ser, B)
        pe = B.vec(rec.end_pose(self.ser, B, fr)[1], "pe")
        Jv, Jw = rec.jacobian(self.ser, B, fr, pe)
        return Jv, Jw, B

    def rec_position_jacobian(self):
        Jv, _, B = self.rec_jacobians()
        n = self.ser.n
        return [Jv[k][i] for i in range(3) for k in range(n)], B

    def rec_geometric_jacobian(self):
        Jv, Jw, B = self.rec_jacobians()
        n = self.ser.n
        return [Jv[k][i] for i in range(3) for k in range(n)] + \
               [Jw[k][i] for i in range(3) for k in range(n)], B


def jacobian_spec(d: Derivation) -> dict:
    """The Jacobian kernel's block; kr6_joint_velocity calls that kernel, and its
    analyses (bounds, fixed point, golden vectors) read this same block."""
    n = d.model.n
    lag = None
    if d.lag is not None:
        J = kin.jacobian(d.lag)
        lag = [J[i, j] for i in range(3) for j in range(n)]
    return d.kernel_kw("J", lag, d.rec_position_jacobian)


def kinematics_kernels(model: Model, d: Derivation, geo) -> list[Kernel]:
    n = model.n
    lag_T = lag_p = None
    if d.lag is not None:
        T = kin.fk_pose(d.lag)
        lag_T = [T[i, j] for i in range(3) for j in range(4)]
        lag_p = list(kin.fk_position(d.lag))
    jdoc = [f"J[{n}*i + k] = d p_i / d q_k, 3x{n} row-major [m/rad; m/m for a prismatic joint]."]
    if geo is not None:
        jdoc.append("det J = -L3 L4 r sin t2: singular when stretched or folded and on the "
                    "base axis.")
    return [
        Kernel("fk_pose", "kinematics", "forward kinematics: pose of the end frame",
               [f"T = 0A_{n}, the end frame in the base frame (after the chain's last factor).",
                "Only the top 3 rows are written: T[0..11] = [R | p] row-major;",
                "the last row of a homogeneous matrix is always [0 0 0 1]."],
               [q_arg(model), Arg("T", 12, "[R | p], 3x4 row-major (R unitless, p in m)", out=True,
                                  unit="(1 for R, m for p)")],
               **d.kernel_kw("T", lag_T, d.rec_pose)),
        Kernel("fk_position", "kinematics", "forward kinematics: end-frame position",
               ["p = position of the end frame's origin in the base frame [m]."],
               [q_arg(model), Arg("p", 3, "x, y, z in the base frame [m]", out=True, unit="m")],
               **d.kernel_kw("p", lag_p, d.rec_position)),
        Kernel("jacobian", "kinematics", "position Jacobian dp/dq",
               jdoc,
               [q_arg(model), Arg("J", 3 * n, f"3x{n} row-major [m/rad]", out=True,
                                  unit="m/rad")],
               **jacobian_spec(d)),
        Kernel("geometric_jacobian", "kinematics", "geometric Jacobian [v; w] = J qd",
               [f"J[{n}*i + k], 6x{n} row-major: rows 0-2 the end frame origin's linear velocity",
                "dp/dq, rows 3-5 the end frame's angular velocity w = J_w qd, both in the base",
                "frame (column k: z_k x (p - p_k) over z_k for a revolute joint, z_k over 0 for",
                "a prismatic one, z_k its axis, p_k its frame's origin) [m/rad, 1]."],
               [q_arg(model), Arg("J", 6 * n, f"6x{n} row-major (rows 0-2 [m/rad], 3-5 [1])",
                                  out=True, unit="(m/rad for rows 0-2, 1 for rows 3-5)")],
               **d.kernel_kw("J", None, d.rec_geometric_jacobian)),
    ] + [
        Kernel(f"fk_{f.name}", "kinematics", f"forward kinematics: pose of the frame {f.name}",
               [f"T = the named frame {f.name} in the base frame: "
                + ("the base frame" if f.joint < 0 else f"the frame right after q{f.joint + 1}'s factor")
                + (" times " + " ".join(g.text for g in f.factors) if f.factors else "")
                + " (the model file's [[frames]]).",
                "Only the top 3 rows are written: T[0..11] = [R | p] row-major."],
               [q_arg(model), Arg("T", 12, "[R | p], 3x4 row-major (R unitless, p in m)", out=True,
                                  unit="(1 for R, m for p)")],
               **d.kernel_kw("T", None, lambda f=f: d.rec_frame_pose(f)))
        for f in model.frames
    ]


# Status codes shared by every kernel that can fail (documented in the header).
STATUS = [
    ("OK", 0, "success"),
    ("BOUNDARY", 1, "flag: IK target on the reach boundary (stretched or folded arm); cos t2 clamped"),
    ("BASE_AXIS", 2, "flag: IK target on the base axis (x = y = 0); q1 kept from q_prev"),
    ("LIMITS", 4, "flag: the solution lies outside the model's joint limits"),
    ("DAMPED", 8, "flag: J near singular; damped least-squares solution returned"),
    ("WRIST_SINGULAR", 32, "flag: wrist axes 4 and 6 aligned (sin t5 within the orientation "
                           "resolution of 0); t4, t6 split nearest q_prev"),
    ("E_UNREACHABLE", -1, "error: target out of reach; outputs set to q_prev"),
    ("E_SHOULDER_AXIS", -2, "error: target on the A2 axis (X = Z = 0); outputs set to q_prev"),
    ("E_NOT_CONVERGED", -3, "error: Newton iteration did not reach the tolerance; best iterate returned"),
    ("E_NOT_PD", -4, "error: mass matrix not positive definite; outputs set to 0"),
    ("E_INPUT", -5, "error: non-finite or invalid input; outputs: see the function"),
    ("E_RANGE", -6, "error: a result overflowed (inputs far outside any physical range); outputs set to 0"),
]


def ik_kernels(model: Model, ch: Chain, geo: IKGeometry) -> list[Kernel]:
    lim = [(j.lower, j.upper) for j in model.joints]
    consts = {
        "L1": geo.L1, "L2": geo.L2, "L3": geo.L3, "L4": geo.L4,
        "SUMSQ": geo.L3**2 + geo.L4**2, "INV2L3L4": 1.0 / (2 * geo.L3 * geo.L4),
        "ALPHA": geo.alpha, "BETA": geo.beta, "PI": math.pi,
        "REACH_BAND": (geo.L3 + geo.L4) / (geo.L3 * geo.L4),  # d cos t2 / d R at full reach
        # 1 - |cos t2| from the nearer rim (templates/ik.c.j2): (L3 + L4)^2, (L3 - L4)^2 and
        # L3 - L4, each the exact value of the doubles L3, L4 rounded once
        "RS2": float((Fraction(geo.L3) + Fraction(geo.L4)) ** 2),
        "RF2": float((Fraction(geo.L3) - Fraction(geo.L4)) ** 2),
        "D34": float(Fraction(geo.L3) - Fraction(geo.L4)),
    }
    for i, (lo, hi) in enumerate(lim):
        consts[f"LO{i}"], consts[f"HI{i}"] = lo, hi
        consts[f"MID{i}"] = 0.5 * (lo + hi)
    st = ["OK", "BOUNDARY", "BASE_AXIS", "LIMITS", "E_UNREACHABLE", "E_SHOULDER_AXIS",
          "E_INPUT"]  # no E_RANGE: every output is an angle
    closed = Kernel(
        "ik", "ik", "closed-form inverse kinematics (eqs. 3-6 corrected, law-of-cosines form)",
        ["Joint angles q (eq. 2) that put the wrist centre at p.",
         "branch: bit 0 = 1 elbow down (t2 > 0), 0 elbow up (t2 < 0, KUKA's working posture);",
         "        bit 1 = 1 over the shoulder (t0 = atan2(y, x) + pi).",
         "Angles are wrapped into the joint limits where possible: q1 to the representative",
         "nearest q_prev[0] (clamped into its limits). q_prev also gives q1 on the base axis",
         "(clamped into its limits) and the outputs on error: q = q_prev, or 0 when q_prev",
         "is not finite. branch outside 0..3 or a non-finite p: E_INPUT.",
         "Reach: r = |(X, Z)|, the target's distance from the A2 axis in the arm plane, lies",
         f"in the annulus |L3 - L4| <= r <= L3 + L4. Within {model.prefix.upper()}_IK_POSITION_RESOLUTION of",
         "either rim (the stretched or the folded arm) the target is on the boundary:",
         "BOUNDARY, cos t2 clamped to +-1 (the nearest such arm when it lies outside);",
         "farther outside, E_UNREACHABLE (that edge is exact up to the rounding of r^2,",
         "a few units in the last place of the arm's size). On the base axis (x, y within",
         "the resolution of 0) q1 is q_prev's: BASE_AXIS. 1 - |cos t2| is computed from",
         "the nearer rim, so t2 keeps its precision where the arm is nearly stretched or",
         "folded.",
         "Returns 0, a sum of flags (>0), or an error (<0); never writes NaN or Inf."],
        [Arg("p", 3, "target wrist-centre position in the base frame [m]"),
         Arg("q_prev", 3, "previous joint angles [rad] (continuity and fallback)"),
         Arg("branch", 1, "0..3, see above", ctype="int", pointer=False),
         Arg("q", 3, "joint angles [rad]", out=True)],
        returns_status=True, statuses=st, template="ik.c.j2", consts=consts,
        defines={"IK_POSITION_RESOLUTION": (
            lambda v: position_resolution(v, geo), False,
            "position resolution [m] of kr6_ik: its boundary band at both rims, its base "
            "and shoulder axis tests")})

    return [closed]


def arm_size(model: Model) -> float:
    """The sum of |d| over the chain's translations, named (L1, ...) or literal, and
    of each prismatic joint's largest |q|: no point the arm reaches lies farther
    from the base frame's origin."""
    return sum(abs(f.value) for f in model.chain if f.joint is None and f.kind[0] == "T") + \
        sum(max(abs(j.lower), abs(j.upper)) for j in model.joints if not j.revolute)


def newton_tol(model: Model, v) -> float:
    """The recommended tol [m] of ik_newton in variant v: the model file's, at least
    the variant's position resolution and the rounding floor of the residual the
    kernel computes, 4 units in the last place of the largest |p| (at most
    arm_size): below that floor the iteration may never see |f| <= tol (a large
    arm in float32)."""
    size = arm_size(model)
    ulp = 2.0 * v.u * 2.0 ** math.floor(math.log2(size)) if size > 0 else 0.0
    return max(model.newton.tolerance, v.pos_res, 4.0 * ulp)


def newton_kernels(model: Model, d: Derivation) -> list[Kernel]:
    # Newton: p(q) every iteration, J(q) only when a step follows; the sines and
    # cosines live in arrays sn[], cs[] that the template keeps up to date.
    n = model.n
    sy = d.syms
    names = array_names(sy.q, "x")
    names.update({sy.s[j]: f"sn[{j}]" for j in sy.revolute_joints})
    names.update({sy.c[j]: f"cs[{j}]" for j in sy.revolute_joints})

    def fewest(target, lag_exprs, rec_make):
        rexprs, B = rec_make()
        cands = [build_block([(f"{target}[{i}]", e) for i, e in enumerate(rexprs)], names,
                             defs=B.defs)]
        if lag_exprs is not None:
            cands.insert(0, build_block([(f"{target}[{i}]", e) for i, e in enumerate(lag_exprs)],
                                        names))
        return min(cands, key=lambda b: b.ops.total)  # the first of equals: the expanded

    lag_p = lag_J = None
    if d.lag is not None:
        lag_p = list(kin.fk_position(d.lag))
        J = kin.jacobian(d.lag)
        lag_J = [J[i, k] for i in range(3) for k in range(n)]
    pblock = fewest("pk", lag_p, d.rec_position)
    jblock = fewest("Jk", lag_J, d.rec_position_jacobian)
    ns = model.newton
    nconsts = {"MAX_STEP": ns.max_step, "SIGMA_D": ns.sigma_damping,
               "LAMBDA_MAX": ns.lambda_max, "INV_F_DAMP2": 1.0 / ns.damping_residual**2}
    if not all(j.revolute for j in model.joints):
        nconsts.update({"INV_MAX_STEP": 1.0 / ns.max_step, "INV_MAX_STEP_M": 1.0 / ns.max_step_m})
    for i, j in enumerate(model.joints):
        nconsts[f"LO{i}"], nconsts[f"HI{i}"] = j.lower, j.upper
    newton = Kernel(
        "ik_newton", "ik", "Newton inverse kinematics (eq. 7), damped near singularities",
        ["Iterates q <- q - J^-1 f, f = p(q) - target (eq. 7), from q_init.",
         f"Near singular J ({damping.text('f64', n)} < sigma_d, a lower bound on sigma_min)",
         "the step is damped least squares, dq = -J^T (J J^T + lambda^2 I)^-1 f, with",
         "lambda^2 = w lambda_max^2 (1 - (sigma/sigma_d)^2), w = min(1, (|f| / f_damp)^2)",
         "(the damping fades with the residual); each joint's step is capped.",
         "Stops when |f| <= tol [m]; after max_iter iterations returns the best iterate.",
         "f is computed in this variant's arithmetic, with the fk_position kernel's rounding: on",
         "success |FK_exact(q) - target| <= tol + the 2-norm of that kernel's accuracy bound.",
         "After a step of at most 1/16 rad, sin and cos of q are rotated by the exact",
         "step (Taylor polynomials, truncation < 4e-17) instead of being computed again.",
         "The iteration is unconstrained. A solution with an angle outside its joint limits",
         "has its angles moved by 2 pi towards the limits (into them where a representative",
         "lies there; else to the one nearest them) and the residual tested there, iterating",
         "on if needed; should that not converge within max_iter, the solution found first",
         "stands. An angle left outside its limits sets the LIMITS flag (status > 0, still",
         "success).",
         "*iterations = number of steps taken; iterations may be NULL (the count is then",
         "not written). E_INPUT (q = q_init, or 0 when q_init is not finite; *iterations = 0)",
         "for a non-finite target or tol, tol < 0 or max_iter < 0."],
        [Arg("target", 3, "target end-frame position [m]"),
         Arg("q_init", n, "initial joint positions [rad or m]"),
         Arg("tol", 1, "stopping rule: |p(q) - target| <= tol [m]", pointer=False),
         Arg("max_iter", 1, "iteration cap", ctype="int", pointer=False),
         Arg("q", n, "joint positions [rad or m]", out=True),
         Arg("iterations", 1, "steps taken", out=True, ctype="int")],
        returns_status=True, statuses=["OK", "LIMITS", "E_NOT_CONVERGED", "E_INPUT"],
        template="ik_newton.c.j2", blocks={"p": pblock, "J": jblock},
        consts=nconsts,
        defines={"IK_NEWTON_TOL": (lambda v: newton_tol(model, v), False,
                                   "recommended tol [m]: the model's, at least the variant's "
                                   "position resolution and its residual's rounding floor"),
                 "IK_NEWTON_MAX_ITER": (lambda v: ns.max_iterations, True,
                                        "recommended max_iter (model file)")})
    return [newton]


def dynamics_kernels(model: Model, d: Derivation) -> list[Kernel]:
    n = model.n
    ser = d.ser
    qd, qdd = ser.qd, ser.qdd
    tau = sp.symbols(f"tau1:{n + 1}", real=True)
    extra = {**array_names(qd, "qd"), **array_names(qdd, "qdd"), **array_names(tau, "tau")}
    names = {**base_names(d.syms), **extra}
    packed = [(i, k) for i in range(n) for k in range(i + 1)]  # lower triangle, row by row
    QA = q_arg(model)
    QD = Arg("qd", n, "joint velocities [rad/s or m/s]")
    QDD = Arg("qdd", n, "joint accelerations [rad/s^2 or m/s^2]")
    effort = "torques [N m; N for a prismatic joint]"

    def outs(target, exprs):
        return [(f"{target}[{i}]", e) for i, e in enumerate(exprs)]

    # the drive trains (kr6gen.derive.drive): rotor inertia on D's diagonal,
    # friction at the joint
    drive = drive_terms(model, qd)
    Ia, fr = drive.rotor, drive.friction
    has_rotor, has_friction = drive.has_rotor, drive.has_friction
    rotor_K = drive.kinetic(qd)

    # -- the recursive forms -------------------------------------------------------
    # D, H, h, tau and the forward dynamics' terms are the same functions of the
    # chain's own bodies and of its grouped ones (kr6gen.derive.regroup: fewer
    # non-zero parameters); each kernel is derived from whichever gives fewer
    # operations after CSE (the Panda's inverse dynamics: 793 -> 663)
    gser = grouped(ser)
    pro = trig_prologue(d.syms)

    built: dict = {}  # id(Binder) -> (Binder, its block, outputs o[i]), for kernel_kw

    def fewest(make):
        def r():
            best = None
            for s in (ser, gser):
                e, B = make(s)
                blk = build_block(outs("o", e), names, prologue=pro, defs=B.defs)
                if best is None or blk.ops.total < best[0]:
                    best = (blk.ops.total, e, B, blk)
            built[id(best[2])] = (best[2], best[3])
            return best[1], best[2]
        return r

    @fewest
    def r_D(s):
        B = Binder()
        return drive.mass_matrix(rec.crba(s, B)), B

    def r_H(s=gser):
        # the grouped bodies only: the Christoffel symbols' block costs most to build
        # (the Panda's 12 s), and it is the grouped one that has fewer operations
        # wherever both were measured (the Panda's 1424 against 1451)
        B = Binder()
        D = rec.crba(s, B)
        flat = [D[i, k] for i in range(n) for k in range(n)]
        dD = [rec.derivative_defs(s, B, flat, m, f"d{m + 1}_") for m in range(n)]
        return [(dD[m][i * n + k] + dD[k][i * n + m] - dD[i][k * n + m]) / 2
                for i in range(n) for k in range(n) for m in range(n)], B

    @fewest
    def r_h(s):
        B = Binder()
        return rec.rnea(s, B, qdd=False, gravity=False), B

    def r_c():
        # composite first moments (kr6gen.derive.gravity): Newton-Euler's c(q) in
        # fewer operations (the UR5's 123 -> 34 after CSE)
        from .derive.gravity import gravity as composite_gravity

        B = Binder()
        return composite_gravity(ser, B), B

    @fewest
    def r_tau(s):
        B = Binder()
        return drive.torques(rec.rnea(s, B), qdd), B

    @fewest
    def r_fd(s):
        B = Binder()
        D = rec.crba(s, B)
        bias = rec.rnea(s, B, qdd=False)
        return [drive.mass_entry(D, i, k) for i, k in packed] + \
            [tau[i] - bias[i] - fr[i] for i in range(n)], B

    def r_E():
        B = Binder()
        K, P = rec.energies(ser, B, rec.frames(ser, B))
        return [K + rotor_K, P], B

    if d.lag is not None:
        ch = d.lag
        dyn = d.dynamics
        D, H, c = dyn.D + sp.diag(*Ia), dyn.H, dyn.c
        h = dyn.h(qd)
        tau_expr = D * sp.Matrix(qdd) + h + c + sp.Matrix(fr)
        K = sp.Rational(1, 2) * (sp.Matrix(qd).T * D * sp.Matrix(qd))[0, 0]
        # the same terms in named intermediates D_ik, dD_ik/dq_j (LagrangeForm): with one
        # sin and cos per joint (angle_sum_block tries its angle sums), and written
        # in each angle sum of two joints (as blocks of their own)
        forms = [LagrangeForm.of(ch, D)]
        forms += [f for f in (LagrangeForm.in_angle_sum(ch, D, j) for j in range(n - 1)) if f]

        def hc_of(f):
            return [hi + f.rewrite(ci) for hi, ci in zip(f.h(qd), c)]

        def tau_of(f):
            return [sum((f.D[i, k] * qdd[k] for k in range(n)), hc) + fr[i]
                    for i, hc in enumerate(hc_of(f))]

        def forms_of(make):
            """best_block's candidates and blocks: make(form) -> (outputs, defs)."""
            cands, blocks = [], []
            for f in forms:
                o, df = make(f)
                if f.prologue:
                    nm = {**names, **{sp.Symbol(t, real=True): t for t, _ in f.prologue}}
                    blocks.append(build_block(o, nm, prologue=trig_prologue(ch) + f.prologue,
                                              defs=df))
                else:  # its angle sums are the in_angle_sum forms
                    cands.append((o, df, len(forms) == 1))
            return cands, blocks

        def kw(target, exprs, make, r_make):
            rexprs, B = r_make()
            rb = _cached(built, B, target)
            if make is None:
                return best_block(ch, outs(target, exprs), names, [],
                                  recursive=(outs(target, rexprs), B.defs), recursive_block=rb)

            def made(f):
                o, df = make(f)
                return outs(target, o), df

            cands, blocks = forms_of(made)
            return best_block(ch, outs(target, exprs), names, cands, blocks,
                              spec_sums=len(forms) == 1, recursive=(outs(target, rexprs), B.defs),
                              recursive_block=rb)

        b = sp.Matrix(tau) - h - c - sp.Matrix(fr)
        fd_lag = [D[i, k] for i, k in packed] + [b[i] for i in range(n)]

        def fd_of(f):
            return ([f.D[i, k] for i, k in packed]
                    + [tau[i] - hc - fr[i] for i, hc in enumerate(hc_of(f))],
                    f.D_defs + f.dD_defs)

        def H_of(f):
            return ([sp.Rational(1, 2) * (f.dD[(i, k, m)] + f.dD[(i, m, k)] - f.dD[(k, m, i)])
                     for i in range(n) for k in range(n) for m in range(n)], f.dD_defs)

        def K_of(f):
            K_f = sp.Rational(1, 2) * sum(f.D[i, k] * qd[i] * qd[k]
                                          for i in range(n) for k in range(n))
            return [K_f, f.rewrite(dyn.potential)], f.D_defs

        kws = {
            "D": kw("D", [D[i, k] for i in range(n) for k in range(n)], None, r_D),
            "H": kw("H", [H[i][k, m] for i in range(n) for k in range(n) for m in range(n)],
                    H_of, r_H),
            "h": kw("h", list(h), lambda f: (f.h(qd), f.dD_defs), r_h),
            "c": kw("c", list(c), None, r_c),
            "tau": kw("tau", list(tau_expr), lambda f: (tau_of(f), f.D_defs + f.dD_defs), r_tau),
            "fd": kw("fd", fd_lag, fd_of, r_fd),
            "E": kw("E", [K, dyn.potential], K_of, r_E),
        }
    else:
        kws = {key: d.kernel_kw(key, None, fn, names=names, built=built) for key, fn in
               (("D", r_D), ("H", r_H), ("h", r_h), ("c", r_c), ("tau", r_tau), ("fd", r_fd),
                ("E", r_E))}
    # the forward dynamics' block writes A (D's lower triangle) and b = tau - h - c
    fdk = kws["fd"]
    nA = len(packed)

    def retarget(t):
        i = int(t[3:-1])
        return f"A[{i}]" if i < nA else f"b[{i - nA}]"

    fdk = {k: (_retarget(v, retarget) if k in ("block", "block_per_joint") else v)
           for k, v in fdk.items()}
    fdk["spec"] = _retarget_spec(fdk["spec"], retarget)
    jspec = jacobian_spec(d)
    jv = jspec["block"]
    ns = model.newton
    geo_text = " (eq. 17)" if d.lag is not None else ""
    return [
        Kernel("mass_matrix", "dynamics", f"inertia matrix D(q){geo_text}",
               ["The joint-space inertia matrix: symmetric positive definite.",
                f"D[{n}*i + k], {n}x{n} row-major [kg m^2; kg m and kg for prismatic joints]."]
               + (["With the drives' rotor inertia seen at the joint (G^2 I_m, the model's",
                   "[joints.drive]) on its diagonal."] if has_rotor else []),
               [QA, Arg("D", n * n, f"{n}x{n} row-major [kg m^2]", out=True, unit="kg m^2")],
               **kws["D"]),
        Kernel("coriolis_matrices", "dynamics", "Coriolis and centrifugal matrices H_i(q)",
               ["h_ikm = (dD_ik/dq_m + dD_im/dq_k - dD_km/dq_i) / 2, the Christoffel symbols of D",
                f"(Fu's eq. 18); H[{n * n}*i + {n}*k + m] = h_ikm. Each H_i is symmetric;",
                "h_i = qd^T H_i qd [kg m^2]."],
               [QA, Arg("H", n ** 3, f"H_1..H_{n}, each {n}x{n} row-major [kg m^2]", out=True,
                        unit="kg m^2")],
               **kws["H"]),
        Kernel("coriolis", "dynamics", "Coriolis and centrifugal torques h(q, qd)",
               ["h_i = qd^T H_i qd [N m]."],
               [QA, QD, Arg("h", n, effort, out=True, unit="N m")],
               **kws["h"]),
        Kernel("gravity", "dynamics", "gravity torques c(q)",
               ["c = dP/dq, P the potential energy in the model file's gravity [N m]."],
               [QA, Arg("c", n, effort, out=True, unit="N m")],
               **kws["c"]),
        Kernel("inverse_dynamics", "dynamics", "inverse dynamics tau = D qdd + h + c",
               ["Joint torques (forces) that produce qdd at (q, qd) [N m]."]
               + (["D includes the drives' rotor inertia; tau the drives' friction",
                   "tau_f = viscous qd + coulomb sign(qd) + friction_offset per joint (the",
                   "model's [joints.drive]; sign(0) = 0, the exact sign)."] if has_friction
                  else ["D includes the drives' rotor inertia (the model's [joints.drive])."]
                  if has_rotor else []),
               [QA, QD, QDD, Arg("tau", n, effort, out=True, unit="N m")],
               **kws["tau"]),
        Kernel("forward_dynamics", "dynamics", "forward dynamics qdd = D^-1 (tau - h - c)",
               [f"L diag(d) L^T solve of D qdd = tau - h - c{' - tau_f' if has_friction else ''} "
                f"({n}x{n}, unrolled)."]
               + (["tau_f: the drives' friction at qd, as in inverse_dynamics (sign(0) = 0)."]
                  if has_friction else [])
               + ["Errors (qdd = 0): E_NOT_PD if D is not positive definite to working",
                "precision, E_INPUT for non-finite inputs, E_RANGE if D, b or qdd overflowed",
                "(finite inputs far outside any physical range)."],
               [QA, QD, Arg("tau", n, "joint torques [N m; N]"),
                Arg("qdd", n, "joint accelerations [rad/s^2 or m/s^2]", out=True,
                    unit="rad/s^2")],
               returns_status=True, statuses=["OK", "E_NOT_PD", "E_INPUT", "E_RANGE"],
               template="forward_dynamics.c.j2", blocks={"db": fdk["block"], "ldl": ldl_block(n)},
               blocks_per_joint={"db": fdk["block_per_joint"]} if "block_per_joint" in fdk
               else {}, spec=fdk["spec"]),
        Kernel("joint_velocity", "dynamics",
               "joint velocities qd = J^-1 v (the paper's Fig. 14)" if n == 3 else
               f"joint velocities qd = J^+ v ({'minimum norm' if n > 3 else 'least squares'})",
               ["Joint velocities that move the end frame's origin at v (J from the jacobian "
                "kernel).",
                f"Where the lower bound {damping.text('f64', n)} of sigma_min(J) falls below",
                "%g m/rad, the damped least-squares solution (damping up to lambda_max =" % ns.sigma_damping,
                "%g m/rad) is returned with the DAMPED flag: bounded, but not exact." % ns.lambda_max,
                "Errors (qd = 0): E_INPUT for non-finite inputs, E_RANGE if J or qd overflowed",
                "(finite inputs far outside any physical range)."],
               [QA, Arg("v", 3, "end-frame velocity in the base frame [m/s]"),
                Arg("qd", n, "joint velocities [rad/s or m/s]", out=True)],
               returns_status=True, statuses=["OK", "DAMPED", "E_INPUT", "E_RANGE"],
               template="joint_velocity.c.j2", blocks={"jac": jv},
               blocks_per_joint={"jac": jspec["block_per_joint"]}
               if "block_per_joint" in jspec else {},
               consts={"SIGMA_D": ns.sigma_damping, "LAMBDA_MAX": ns.lambda_max}),
        Kernel("energy", "dynamics", "kinetic and potential energy",
               ["E[0] = K = 1/2 qd^T D qd, E[1] = P = -sum_j m_j g.c_j (c_j body j's centre of "
                "mass) [J]."] + (["K includes the rotors' (D's rotor inertia)."] if has_rotor
                                 else []),
               [QA, QD, Arg("E", 2, "kinetic, potential energy [J]", out=True, unit="J")],
               **kws["E"]),
    ]


def regressor_kernels(model: Model, d: Derivation) -> list[Kernel]:
    """The base regressor Y_b(q, qd, qdd) ([dynamics] regressor = true): tau = Y_b beta
    for the base parameters beta = M pi of the standard parameters pi (ten per
    link, then four per joint's drive train; kr6gen.identify.regressor and .base:
    the numeric QR's choice of columns, verified exactly).  The Coulomb columns
    are sign(qd_j), computed in the kernel (an IR call)."""
    try:
        from .identify.base import base_parameters
        from .identify.regressor import regressor
    except ImportError as e:  # scipy: the identify extra
        raise RuntimeError(f"[dynamics] regressor = true needs kr6gen's identify extra "
                           f"(pip install 'kr6gen[identify]'): {e}") from None
    from .identify import kernel as regressor_kernel

    n = model.n
    ser = serial_from_model(model)
    bp = base_parameters(regressor(ser, drive=True))
    # the kernel: the same columns in the link-wrench form, printed body by body
    block, outs, defs, names, pro = regressor_kernel.base_regressor_block(
        regressor_kernel.regressor(ser, drive=True), bp.base, "Yb")
    r = bp.r
    doc = [f"tau = Y_b beta, Y_b[{r}*i + k] ({n}x{r} row-major) the regressor of the base",
           "parameter beta_k, a combination of the standard parameters (ten per link in its",
           "joint frame: m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz about the",
           "frame's origin, I_xy = -integral x y dm; then per joint its drive: I_a the rotor",
           "inertia at the joint, F_v, F_c, F_o) that the torques determine",
           "(kr6gen identify estimates them; docs/IDENTIFICATION.md). beta_k [unit]:"]
    doc += [f"  beta_{k}: {nm} [{u}]" for k, (nm, u) in enumerate(bp.table())]
    return [Kernel(
        "base_regressor", "dynamics", "base regressor Y_b(q, qd, qdd), tau = Y_b beta", doc,
        [q_arg(model), Arg("qd", n, "joint velocities [rad/s or m/s]"),
         Arg("qdd", n, "joint accelerations [rad/s^2 or m/s^2]"),
         Arg("Yb", n * r, f"{n}x{r} row-major (the unit of tau over beta_k's)", out=True,
             unit="N m / beta")],
        block=block, spec=Spec(tuple(outs), names, tuple(pro), tuple(defs)))]


def ldl_block(n: int) -> Block:
    """The forward dynamics' D qdd = b solve (kr6gen.derive.linalg.ldl_solve): reads
    A (D's packed lower triangle) and b, writes qdd and the pivots piv."""
    from .derive import linalg

    return linalg.ldl_solve([linalg.var(f"A[{r}]") for r in range(n * (n + 1) // 2)],
                            [linalg.var(f"b[{i}]") for i in range(n)],
                            [f"qdd[{i}]" for i in range(n)], [f"piv[{i}]" for i in range(n)],
                            "ld_")


def dls_blocks(n: int) -> dict:
    """The blocks of the damped least-squares helper dls_ (templates/helpers.c.j2)
    for a 3 x n position Jacobian J (kr6gen.derive.linalg): the regular test's
    quantities, the regular solution, |J|_F^2, the damped solve."""
    from .derive import linalg

    J = [linalg.var(f"J[{i}]") for i in range(3 * n)]
    v = [linalg.var(f"v[{i}]") for i in range(3)]
    x = [f"x[{i}]" for i in range(n)]
    m = min(n, 3)
    frob = linalg.ZERO
    for e in J:
        frob = linalg.add(frob, linalg.mul(e, e))
    return {"n": n, "m": m, "nc": 9 if n == 3 else m * (m + 1) // 2,
            "ng": 0 if n == 3 else m * (m + 1) // 2,
            "measure": linalg.dls_measure(n, J, "dm_"),
            "regular": linalg.dls_regular(n, J, v, x, "dr_"),
            "frob": Block(temps=(), outputs=(("frob", frob),)),
            "damped": linalg.dls_damped(n, J, v, x, [f"piv[{i}]" for i in range(m)], "dd_")}


def dls_regular_block(n: int, out: list[str]) -> Block:
    """dls_'s regular path as one block (its measure, then the solution), the
    results written to `out`: what the bounds and golden tolerances of the
    joint velocities evaluate, operation for operation."""
    d = dls_blocks(n)
    rename = {f"x[{i}]": t for i, t in enumerate(out)}
    return Block(temps=tuple(d["measure"].temps) + tuple(d["measure"].outputs)
                 + tuple(d["regular"].temps),
                 outputs=tuple((rename[t], e) for t, e in d["regular"].outputs))


def _retarget(b: Block | None, fn) -> Block | None:
    """The block with its output targets renamed by fn (the forward dynamics'
    fd[i] -> A[r], b[i])."""
    if b is None:
        return None
    return Block(temps=b.temps, outputs=tuple((fn(t), n) for t, n in b.outputs),
                 inputs=b.inputs)


def _retarget_spec(sp_: Spec, fn) -> Spec:
    return Spec(tuple((fn(t), e) for t, e in sp_.outs), sp_.names, sp_.prologue, sp_.defs)


@dataclass
class KernelSet:
    model: Model
    chain: Chain | None  # Fu's chain (LAGRANGE_MAX joints at most), else None
    dynamics: object
    geometry: IKGeometry | None
    kernels: list[Kernel]
    notes: list[str]
    serial: Serial | None = None
    # each matched closed-form IK's geometry, by its kernel (IK_SOLVERS): "ik" the 3R
    # shape's IKGeometry, "ik_pose_all" kr6gen.ik.opw's Detection
    solved: dict = field(default_factory=dict)
    # what is computed from these kernels (their error bounds, the fixed-point set of
    # kr6gen.fixedpoint.build_fixed), kept with them so that it lives exactly as long
    # as they do: a module-level cache would hold every kernel set a process derived
    # (a test session's thirteen arms).  Not copied by dataclasses.replace.
    memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)
