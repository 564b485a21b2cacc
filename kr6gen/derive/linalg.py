"""Linear solves written once, as IR blocks, for any size.

The forward dynamics' D qdd = b, the joint velocities' J qd = v and the
Newton step are solved by straight-line code generated here for the model's
n, as op trees of kr6gen.codegen.ir: the C printers print them, the running
error analysis bounds them and the fixed-point lowering lowers them, so what
is counted, bounded and lowered is what is compiled.

L diag(d) L^T of a symmetric positive definite A (packed lower triangle, row
by row: A[i (i + 1) / 2 + j] = A_ij, j <= i), row by row with
w_ij = l_ij d_j:

    w_ij = A_ij - sum_{k<j} l_ik w_jk,   l_ij = w_ij / d_j      (j < i)
    d_i  = A_ii - sum_{k<i} w_ik l_ik
    y_i  = b_i - sum_{k<i} l_ik y_k,     x_i = y_i / d_i - sum_{k>i} l_ki x_k

The pivots d_i are outputs too: the caller tests them (d_i > eps A_ii) and
discards x when one fails (a float division by a non-positive pivot is then
harmless; the fixed-point lowering must prove every divisor positive).
"""

from __future__ import annotations

from ..codegen.ir import Block, Node

ZERO: Node = ("const", 0.0)


def _zero(n: Node) -> bool:
    return n[0] == "const" and n[1] == 0.0


def add(a, b):
    if _zero(a):
        return b
    if _zero(b):
        return a
    return ("add", a, b)


def sub(a, b):
    if _zero(b):
        return a
    if _zero(a):
        return ("neg", b)
    return ("sub", a, b)


def mul(a, b):
    if _zero(a) or _zero(b):
        return ZERO
    if a == ("const", 1.0):
        return b
    if b == ("const", 1.0):
        return a
    return ("mul", a, b)


def div(a, b):
    if _zero(a):
        return ZERO
    return ("div", a, b)


def var(name: str) -> Node:
    return ("var", name)


def packed(i: int, j: int) -> int:
    """Index of A_ij (j <= i) in the packed lower triangle."""
    return i * (i + 1) // 2 + j


class _Temps:
    def __init__(self, tag: str):
        self.tag, self.temps = tag, []

    def __call__(self, name: str, node: Node) -> Node:
        if node[0] in ("var", "const"):
            return node
        full = f"{self.tag}{name}"
        self.temps.append((full, node))
        return var(full)


def ldl_solve(A: list[Node], b: list[Node], x: list[str], pivots: list[str] | None,
              tag: str) -> Block:
    """x = A^-1 b by L diag(d) L^T; outputs x[i] (and pivots[i] = d_i)."""
    n = len(b)
    T = _Temps(tag)
    d, L, W = [None] * n, {}, {}
    for i in range(n):
        for j in range(i):
            w = A[packed(i, j)]
            for k in range(j):
                w = sub(w, mul(L[i, k], W[j, k]))
            W[i, j] = T(f"w{i}{j}", w)
            L[i, j] = T(f"l{i}{j}", div(W[i, j], d[j]))
        di = A[packed(i, i)]
        for k in range(i):
            di = sub(di, mul(W[i, k], L[i, k]))
        d[i] = T(f"d{i}", di)
    y = [None] * n
    for i in range(n):
        yi = b[i]
        for k in range(i):
            yi = sub(yi, mul(L[i, k], y[k]))
        y[i] = T(f"y{i}", yi)
    xs = [None] * n
    for i in reversed(range(n)):
        xi = div(y[i], d[i])
        for k in range(i + 1, n):
            xi = sub(xi, mul(L[k, i], xs[k]))
        xs[i] = T(f"x{i}", xi) if i > 0 else xi
    outs = [(x[i], xs[i]) for i in range(n)]
    if pivots:
        outs += [(pivots[i], d[i]) for i in range(n)]
    return Block(temps=tuple(T.temps), outputs=tuple(outs))


# -- damped least squares for a 3 x n position Jacobian ------------------------------
#
# The joint velocities qd = J^+ v and the Newton step solve J x = v for J 3 x n
# (row-major J[n*i + k]).  With m = min(n, 3) and G the m x m Gram matrix
# (J J^T for n >= 3, J^T J for n < 3), sigma_min(J)^2 = lambda_min(G), and for an
# m x m matrix whose adjugate's norm is the product of its m - 1 largest
# singular values, |det| / |adj|_F <= sigma_min.  So
#
#   n = 3:  sigma = |det J| / |adj J|_F              (J square: x = adj(J) v / det J)
#   else:   sigma^2 = det G / |adj G|_F              (x = J^T adj(G) v / det G, n > 3;
#                                                     x = adj(G) J^T v / det G, n < 3)
#
# are lower bounds on sigma_min(J), tight near a singularity; the regular
# solution is the minimum-norm one (n > 3) or the least-squares one (n < 3).
# Below sigma_d the damped least-squares step solves (G + lambda^2 I) y = rhs
# by L diag(d) L^T.


def _sym(A: list, i: int, j: int):
    return A[packed(max(i, j), min(i, j))]


def _dot(pairs):
    out = ZERO
    for a, b in pairs:
        out = add(out, mul(a, b))
    return out


def adjugate_sym(G: list, m: int) -> list:
    """adj(G) of a symmetric m x m matrix (m <= 3, packed lower triangle), packed."""
    if m == 1:
        return [("const", 1.0)]
    if m == 2:
        return [G[2], ("neg", G[1]) if not _zero(G[1]) else ZERO, G[0]]
    a = lambda i, j: _sym(G, i, j)  # noqa: E731
    out = []
    for i in range(3):
        for j in range(i + 1):
            r = [x for x in range(3) if x != j]
            c = [x for x in range(3) if x != i]
            minor = sub(mul(a(r[0], c[0]), a(r[1], c[1])), mul(a(r[0], c[1]), a(r[1], c[0])))
            out.append(minor if (i + j) % 2 == 0 else (("neg", minor) if not _zero(minor) else ZERO))
    return out


def det_sym(G: list, adj: list, m: int):
    """det G by the first row's cofactors (adj(G)'s first column)."""
    if m == 1:
        return G[0]
    return _dot([(_sym(G, 0, k), _sym(adj, k, 0)) for k in range(m)])


def gram(J: list, n: int) -> tuple[int, list]:
    """(m, G packed): J J^T (n >= 3) or J^T J (n < 3) of a 3 x n J (row-major)."""
    if n >= 3:
        return 3, [_dot([(J[n * i + k], J[n * j + k]) for k in range(n)])
                   for i in range(3) for j in range(i + 1)]
    return n, [_dot([(J[n * r + i], J[n * r + j]) for r in range(3)])
               for i in range(n) for j in range(i + 1)]


def dls_measure(n: int, J: list, tag: str) -> Block:
    """The regular test's quantities: n = 3: C = adj J (C[0..8]), det, adj2 = |C|_F^2;
    else G (packed, G[..]), adjugate (C[..], packed), det = det G, adj2 = |adj G|_F^2."""
    T = _Temps(tag)
    outs = []
    if n == 3:
        pairs = [((4, 8), (5, 7)), ((2, 7), (1, 8)), ((1, 5), (2, 4)), ((5, 6), (3, 8)),
                 ((0, 8), (2, 6)), ((2, 3), (0, 5)), ((3, 7), (4, 6)), ((1, 6), (0, 7)),
                 ((0, 4), (1, 3))]
        C = [sub(mul(J[a], J[b]), mul(J[c], J[d])) for (a, b), (c, d) in pairs]
        outs += [(f"C[{i}]", c) for i, c in enumerate(C)]
        Cv = [var(f"C[{i}]") for i in range(9)]
        outs.append(("det", _dot([(J[0], Cv[0]), (J[1], Cv[3]), (J[2], Cv[6])])))
        outs.append(("adj2", _dot([(c, c) for c in Cv])))
        return Block(temps=(), outputs=tuple(outs))
    m, G = gram(J, n)
    outs += [(f"G[{i}]", g) for i, g in enumerate(G)]
    Gv = [var(f"G[{i}]") for i in range(len(G))]
    adj = adjugate_sym(Gv, m)
    outs += [(f"C[{i}]", c) for i, c in enumerate(adj)]
    Cv = [var(f"C[{i}]") if not _zero(c) and c[0] != "const" else c for i, c in enumerate(adj)]
    outs.append(("det", det_sym(Gv, Cv, m)))
    # |adj G|_F^2 with the off-diagonal entries twice
    terms = []
    for i in range(m):
        for j in range(i + 1):
            c = Cv[packed(i, j)]
            terms.append(mul(c, c) if i == j else mul(("const", 2.0), mul(c, c)))
    acc = ZERO
    for t in terms:
        acc = add(acc, t)
    outs.append(("adj2", acc))
    return Block(temps=tuple(T.temps), outputs=tuple(outs))


def dls_regular(n: int, J: list, v: list, x: list, tag: str) -> Block:
    """The regular solution from dls_measure's C, det (and J): see above."""
    T = _Temps(tag)
    r = T("r", div(("const", 1.0), var("det")))
    if n == 3:
        C = [var(f"C[{i}]") for i in range(9)]
        outs = [(x[i], mul(_dot([(C[3 * i + k], v[k]) for k in range(3)]), r)) for i in range(3)]
        return Block(temps=tuple(T.temps), outputs=tuple(outs))
    m = 3 if n >= 3 else n
    C = [var(f"C[{i}]") for i in range(m * (m + 1) // 2)]
    if n > 3:
        y = [T(f"y{i}", mul(_dot([(_sym(C, i, k), v[k]) for k in range(3)]), r)) for i in range(3)]
        outs = [(x[k], _dot([(J[n * i + k], y[i]) for i in range(3)])) for k in range(n)]
    else:
        g = [T(f"g{i}", _dot([(J[n * rr + i], v[rr]) for rr in range(3)])) for i in range(n)]
        outs = [(x[i], mul(_dot([(_sym(C, i, k), g[k]) for k in range(n)]), r)) for i in range(n)]
    return Block(temps=tuple(T.temps), outputs=tuple(outs))


def dls_damped(n: int, J: list, v: list, x: list, pivots: list, tag: str) -> Block:
    """The damped step (G + lam2 I) y = rhs, x = J^T y (n >= 3) or x = y with
    rhs = J^T v (n < 3), by L diag(d) L^T; `lam2` a variable of the caller.
    Outputs x and the pivots (the caller tests them); G is recomputed for n = 3
    (the regular test has adj J instead)."""
    T = _Temps(tag)
    m, G = gram(J, n)
    lam2 = var("lam2")
    M = []
    for i in range(m):
        for j in range(i + 1):
            g = T(f"g{i}{j}", G[packed(i, j)]) if n == 3 else var(f"G[{packed(i, j)}]")
            M.append(add(g, lam2) if i == j else g)
    Mv = [T(f"m{i}", e) if e[0] not in ("var", "const") else e for i, e in enumerate(M)]
    if n >= 3:
        rhs = list(v)
    else:
        rhs = [T(f"r{i}", _dot([(J[n * rr + i], v[rr]) for rr in range(3)])) for i in range(n)]
    ys = [f"{tag}y{i}" for i in range(m)]
    ldl = ldl_solve(Mv, rhs, ys, [f"{tag}p{i}" for i in range(m)], tag + "l")
    temps = list(T.temps) + list(ldl.temps) + [(t, e) for t, e in ldl.outputs]
    yv = [var(t) for t in ys]
    if n >= 3:
        outs = [(x[k], _dot([(J[n * i + k], yv[i]) for i in range(3)])) for k in range(n)]
    else:
        outs = [(x[i], yv[i]) for i in range(n)]
    outs += [(pivots[i], var(f"{tag}p{i}")) for i in range(m)]
    outs += [(f"{pivots[0].split('[')[0]}_ref[{i}]", Mv[packed(i, i)]) for i in range(m)]
    return Block(temps=tuple(temps), outputs=tuple(outs))
