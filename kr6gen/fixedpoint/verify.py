"""Checking the fixed-point variant: call it through cffi, evaluate an mpmath reference.

The reference of a kernel output is the exact real value of the kernel's
Block (the same op trees and double constants the bound is about) at the
exactly represented inputs int * 2^-f, evaluated in mpmath at 40 digits
(relative error ~1e-38, negligible against every bound here).
"""

from __future__ import annotations

import math

import mpmath
import numpy as np

from ..codegen.ir import Block, Node
from ..kernels import Kernel, KernelSet
from ..verify import cases
from .expr import FxArg, FxKernel
from .render import FixedSet


def to_int(x: np.ndarray, f: int) -> np.ndarray:
    return np.round(np.asarray(x, float) * 2.0 ** f).astype(np.int64)


def mp_eval(b: Block, env: dict[str, mpmath.mpf]) -> dict[str, mpmath.mpf]:
    env = dict(env)
    fns = {"sin": mpmath.sin, "cos": mpmath.cos, "sqrt": mpmath.sqrt, "atan2": mpmath.atan2}

    def ev(n: Node):
        k = n[0]
        if k == "var":
            return env[n[1]]
        if k == "const":
            return mpmath.mpf(n[1])
        if k == "neg":
            return -ev(n[1])
        if k == "call":
            return fns[n[1]](*[ev(a) for a in n[2:]])
        a, b_ = ev(n[1]), ev(n[2])
        if k == "add":
            return a + b_
        if k == "sub":
            return a - b_
        if k == "mul":
            return a * b_
        return a / b_

    for name, n in b.temps:
        env[name] = ev(n)
    return {t: ev(n) for t, n in b.outputs}


class FixedLib:
    def __init__(self, lib, ffi, fs: FixedSet):
        self.lib, self.ffi, self.fs = lib, ffi, fs
        self.by_name = {k.name: k for k in fs.kernels}

    def call_expr(self, name: str, inputs: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """inputs: int arrays (N, size) per input arg; returns (outputs int (N, m), status)."""
        fk = self.by_name[name]
        out = next(a for a in fk.args if a.out)
        fn = getattr(self.lib, self.fs.prefix + name)
        n = inputs[0].shape[0]
        res = np.empty((n, out.size), np.int64)
        st = np.empty(n, np.int64)
        buf = self.ffi.new(f"int32_t[{out.size}]")
        for i in range(n):
            args = [self.ffi.new(f"int32_t[{a.shape[1]}]", [int(x) for x in a[i]])
                    for a in inputs]
            st[i] = fn(*args, buf)
            res[i] = list(buf)
        return res, st

    def sincos(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self.ffi.new("int32_t *")
        c = self.ffi.new("int32_t *")
        fn = getattr(self.lib, self.fs.sincos.name)
        out_s, out_c = np.empty(len(a), np.int64), np.empty(len(a), np.int64)
        for i, x in enumerate(a):
            fn(int(x), s, c)
            out_s[i], out_c[i] = s[0], c[0]
        return out_s, out_c


def in_args(fk: FxKernel) -> list[FxArg]:
    return [a for a in fk.args if not a.out]


def domain_points(ks: KernelSet, fk: FxKernel, n: int, seed: int = 20080630,
                  corners: int = 64) -> list[np.ndarray]:
    """Integer inputs: n random in the domain, the domain's corners (a fixed-seed
    subset of at most `corners` when there are more), and the singular
    configurations with random velocities."""
    m = ks.model
    rng = np.random.default_rng(seed)
    args = in_args(fk)
    sing = cases.singular_configs(m, ks.geometry)
    cols = []
    for a in args:
        lo, hi = np.array(a.lo_int), np.array(a.hi_int)
        r = rng.integers(lo, hi + 1, size=(n, a.size))
        cols.append(r)
    # corners of the whole box
    dims = sum(a.size for a in args)
    total = 2 ** dims
    picks = np.arange(total) if total <= corners else rng.choice(total, corners, replace=False)
    bits = ((picks[:, None] >> np.arange(dims)) & 1).astype(bool)
    off = 0
    for j, a in enumerate(args):
        lo, hi = np.array(a.lo_int), np.array(a.hi_int)
        c = np.where(bits[:, off:off + a.size], hi, lo)
        off += a.size
        cols[j] = np.vstack([cols[j], c])
    # singular configurations
    for j, a in enumerate(args):
        if a.name == "q":
            s = np.clip(to_int(sing, a.f), a.lo_int, a.hi_int)
        else:
            lo, hi = np.array(a.lo_int), np.array(a.hi_int)
            s = rng.integers(lo, hi + 1, size=(len(sing), a.size))
        cols[j] = np.vstack([cols[j], s])
    return cols


def measure(k: Kernel, fk: FxKernel, lib: FixedLib, inputs: list[np.ndarray]):
    """(max error per output, status array): |C * 2^-f - exact| in mpmath."""
    mpmath.mp.dps = 40
    got, st = lib.call_expr(k.name, inputs)
    args = in_args(fk)
    out = next(a for a in fk.args if a.out)
    targets = [t for t, _ in k.block.outputs]
    err = np.zeros(out.size)
    for i in range(got.shape[0]):
        env = {}
        for a, col in zip(args, inputs):
            for j in range(a.size):
                env[f"{a.name}[{j}]"] = mpmath.ldexp(int(col[i, j]), -a.f)
        vals = mp_eval(k.block, env)
        for j, t in enumerate(targets):
            e = float(abs(mpmath.ldexp(int(got[i, j]), -out.f) - vals[t]))
            if e > err[j]:
                err[j] = e
    return err, st, got
