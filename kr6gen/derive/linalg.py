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
