"""What a process computes from a kernel set lives as long as the kernel set.

The header's error bounds (kr6gen.codegen.render) and the fixed-point set
(kr6gen.fixedpoint.build_fixed) are computed once per kernel set and kept in its
memo: a kernel set nobody holds any more is freed with them.  (Module-level caches
keyed by id() held every kernel set a process derived: a test session's workers
reached 13 and 9 GB.)
"""

from __future__ import annotations

import gc
import weakref
from pathlib import Path

from kr6gen.codegen.render import block_bounds
from kr6gen.codegen.variants import VARIANTS
from kr6gen.derive.serial import serial_from_model
from kr6gen.fixedpoint import build_fixed
from kr6gen.kernels import Derivation, KernelSet, kinematics_kernels
from kr6gen.model import load_model
from kr6gen.symbolic.chain import Chain

DATA = Path(__file__).resolve().parent / "data"


def test_a_kernel_sets_bounds_and_fixed_set_go_with_it():
    m = load_model(DATA / "planar2.toml")
    d = Derivation(m, serial_from_model(m), Chain(m))
    # the planar arm's forward kinematics and Jacobians (no dynamics: cheap)
    ks = KernelSet(m, d.lag, None, None, kinematics_kernels(m, d, None), [])
    fs = build_fixed(ks)
    assert build_fixed(ks) is fs  # once per kernel set
    k = next(k for k in ks.kernels if k.block is not None)
    b = block_bounds(k, ks, VARIANTS["f64"])
    assert block_bounds(k, ks, VARIANTS["f64"]) is b
    # a copy with other kernels computes its own (the memo is not copied)
    import dataclasses

    other = dataclasses.replace(ks, kernels=list(ks.kernels))
    assert not other.memo and build_fixed(other) is not fs
    refs = [weakref.ref(x) for x in (ks, fs, other)]
    del ks, fs, other, k, b
    gc.collect()
    assert [r() for r in refs] == [None, None, None]
