"""The interpreter: CasADi Functions of the same expressions, and AD checks.

A CasADi Function evaluated in CasADi's virtual machine is the reference that
the compiled C is held against.  It is built from the IR's op trees of the
un-CSE'd expressions, so it evaluates the same mathematics through an
independent path (no CSE, no C compiler, no printer).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..codegen.ir import Block, Node

_CALLS = {"sin": ca.sin, "cos": ca.cos, "sqrt": ca.sqrt, "atan2": ca.atan2, "acos": ca.acos,
          "sign": ca.sign}


def node_to_casadi(n: Node, env: dict):
    kind = n[0]
    if kind == "var":
        return env[n[1]]
    if kind == "const":
        return ca.SX(n[1])
    if kind == "neg":
        return -node_to_casadi(n[1], env)
    if kind == "call":
        return _CALLS[n[1]](*[node_to_casadi(a, env) for a in n[2:]])
    a, b = node_to_casadi(n[1], env), node_to_casadi(n[2], env)
    return {"add": a + b, "sub": a - b, "mul": a * b, "div": a / b}[kind]


def block_function(name: str, b: Block, arrays: dict[str, int], out_name: str,
                   out_size: int) -> ca.Function:
    """A CasADi Function of the block: inputs are the named arrays, one output."""
    syms = {a: ca.SX.sym(a, size) for a, size in arrays.items()}
    env = {}
    for a, size in arrays.items():
        for i in range(size):
            env[f"{a}[{i}]"] = syms[a][i]
    for t, n in b.temps:
        env[t] = node_to_casadi(n, env)
    out = [None] * out_size
    for target, n in b.outputs:
        arr, idx = target[:-1].split("[")
        assert arr == out_name
        out[int(idx)] = node_to_casadi(n, env)
    return ca.Function(name, [syms[a] for a in arrays], [ca.vertcat(*out)],
                       list(arrays), [out_name])


def call(f: ca.Function, *args) -> np.ndarray:
    """Evaluate a Function on a batch: args are (N, size) arrays; returns (N, out)."""
    fm = f.map(args[0].shape[0])
    res = fm(*[np.asarray(a, float).T for a in args])
    return np.array(res).T.reshape(args[0].shape[0], -1)
