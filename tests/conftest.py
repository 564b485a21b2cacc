"""Shared fixtures: the built-in model, its kernels, and the compiled C of
generated/ (each variant built once per session through cffi)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from kr6gen.codegen.variants import VARIANTS
from kr6gen.model import load_model
from kr6gen.verify.build import build
from kr6gen.verify.check import CKernels

REPO = Path(__file__).resolve().parents[1]
GENERATED = REPO / "generated"
IN_CI = os.environ.get("CI", "").lower() == "true"


def need_tool(name: str, package: str):
    """Skip when a tool is missing, naming its Debian package; in CI, fail."""
    if shutil.which(name) is None:
        msg = f"{name} not found (Debian package {package})"
        if IN_CI:
            pytest.fail(msg + ": CI must install it")
        pytest.skip(msg)


def pytest_collection_modifyitems(config, items):
    """Under `pytest -n N --dist loadgroup` (the README's command), each test file is
    one group, so that its module-scoped fixtures (generations, builds) run once, in
    one worker; tests/test_arms.py is one group per arm (each arm's tests share only
    that arm's generation), which spreads its thirteen arms over the workers."""
    for item in items:
        group = item.path.name
        if group == "test_arms.py" and hasattr(item, "callspec"):
            group = f"arm-{item.callspec.params['name']}"
        item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture(scope="session")
def model():
    return load_model()


@pytest.fixture(scope="session")
def generation(model):
    """(KernelSet, {relative path: text}) of the built-in model: one generation per
    test session, shared by every test and every in-process `kr6gen generate`,
    `generate --check` and `check` (kr6gen.generate.fresh_files)."""
    from kr6gen.generate import fresh_files

    return fresh_files(model)


@pytest.fixture(scope="session")
def ks(generation):
    return generation[0]


def generation_of(path) -> tuple:
    """(model, KernelSet, files) of another model file, once per session."""
    from kr6gen.generate import fresh_files

    m = load_model(path)
    ks, files = fresh_files(m)
    return m, ks, files


@pytest.fixture(scope="session")
def geo(ks):
    return ks.geometry


@pytest.fixture(scope="session")
def compiled():
    """{variant name: (lib, ffi)} of generated/, built once."""
    out = {}
    for name, v in VARIANTS.items():
        out[name] = build(GENERATED / name, prefix="kr6", std=v.std)
    return out


@pytest.fixture(scope="session")
def c64(compiled):
    lib, ffi = compiled["f64"]
    return CKernels(lib, ffi, VARIANTS["f64"], "kr6")


@pytest.fixture(scope="session")
def c32(compiled):
    lib, ffi = compiled["f32"]
    return CKernels(lib, ffi, VARIANTS["f32"], "kr6")


# -- the fixed-point variant, built once for tests/test_fixed*.py ---------------


@pytest.fixture(scope="session")
def fs(ks):
    from kr6gen.fixedpoint import build_fixed

    return build_fixed(ks)


@pytest.fixture(scope="session")
def src(ks, tmp_path_factory):
    """A fresh generation of the fixed-point variant (never generated/ itself)."""
    from kr6gen.fixedpoint import fixed_files

    d = tmp_path_factory.mktemp("kr6x-src")
    for rel, text in fixed_files(ks).items():
        (d / Path(rel).name).write_text(text)
    return d


@pytest.fixture(scope="session")
def flib(src, fs):
    from kr6gen.fixedpoint.verify import FixedLib

    lib, ffi = build(src, prefix="kr6", std="c99")
    return FixedLib(lib, ffi, fs)


@pytest.fixture(scope="session")
def f64lib(ks, tmp_path_factory):
    """A fresh f64 build of the same kernels, the fixed tests' double reference."""
    from kr6gen.codegen.render import render

    d = tmp_path_factory.mktemp("kr6-f64")
    for name, text in render(ks, VARIANTS["f64"]).items():
        (d / name).write_text(text)
    return build(d, prefix="kr6", std="c89")
