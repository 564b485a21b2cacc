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


# the test files whose tests run on the arms of tests/arms.py: a test's arm is its
# `name` parameter, or its @pytest.mark.arm("...")
ARM_FILES = ("test_arms.py", "test_golden_arms.py", "test_pose_newton.py")


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "arm(name): the test runs on that arm of tests/arms.py (its xdist group "
                   "is the arm's, and the arm is let go after the group's last test)")
    # xdist's loadgroup hands out the groups in the order of the collection
    # (pytest_collection_modifyitems puts the longest first), not by their number of
    # tests: a long group handed out last (an arm's derivation) keeps one worker busy
    # while the other idles
    if getattr(config.option, "loadscopereorder", None):
        config.option.loadscopereorder = False


def arm_of(item) -> str | None:
    """The arm of tests/arms.py a test runs on, or None."""
    mark = item.get_closest_marker("arm")
    if mark is not None:
        return mark.args[0]
    if item.path.name in ARM_FILES and hasattr(item, "callspec"):
        return item.callspec.params.get("name")
    return None


def group_of(item) -> str:
    """A test's xdist group: its arm's (every test of tests/test_arms.py and
    tests/test_golden_arms.py on one arm shares that arm's one generation), else its
    file's (its module-scoped fixtures, generations and builds, run once, in one
    worker)."""
    a = arm_of(item)
    return f"arm-{a}" if a is not None else item.path.name


# the groups' durations in seconds (the sum of their tests' --durations, one run of
# the README's command on the 2-core machine, shared with other work; a group not
# listed counts 1 s per test).  Only their order matters: the longest groups are
# handed out first, so that the last ones handed out are short and both workers
# finish together (longest processing time first).  A group's first need of the
# KR 6's generation (conftest's `generation`) adds about 20 s to it.
GROUP_SECONDS = {
    "test_c_tests.py": 185, "test_edge_models.py": 171, "test_report.py": 117,
    "test_bench.py": 109, "test_static_analysis.py": 105, "arm-ur5": 91, "arm-random6": 88,
    "test_dynamics_rnea.py": 87, "arm-random4": 81, "arm-random7": 77,
    "test_fixed_models.py": 77, "arm-scara": 72, "arm-panda": 72, "test_c_tests_fixed.py": 68,
    "test_fixed.py": 50, "test_cli.py": 51, "arm-planar2": 45, "arm-kr6_offset": 33,
    "test_derive.py": 29, "test_install.py": 28, "test_rnea_reference.py": 27,
    "test_determinism.py": 26, "test_identify_estimate.py": 25, "arm-random5": 25,
    "test_golden_arms.py": 23, "test_build.py": 17, "test_damping.py": 16,
    "test_fixed_procedural.py": 12, "arm-kr6": 12, "test_fixed_newton.py": 11,
    "test_kinematics.py": 11, "test_imports.py": 10,
    # the six-axis KR 6's generation and c_tests, the runtime-payload SCARA's, the
    # identification page (estimates of single runs)
    "test_six_axis.py": 110, "test_payload.py": 90, "test_identify_page.py": 15,
    "test_identify_kernel.py": 10,
}


@pytest.hookimpl(trylast=True)  # after pytest's own ordering by fixture parameters
def pytest_collection_modifyitems(config, items):
    """Under `pytest -n N --dist loadgroup` (the README's command), each test runs in
    its group (group_of), which spreads the thirteen arms over the workers.  The
    items are ordered group by group, the longest groups first (GROUP_SECONDS; the
    order within a group kept), so that an arm's tests run one after another and
    it can be let go after the last of them (pytest_runtest_teardown), also without
    xdist, and so that xdist hands out the long groups first."""
    groups: dict[str, list] = {}
    for item in items:
        group = group_of(item)
        item.add_marker(pytest.mark.xdist_group(group))
        groups.setdefault(group, []).append(item)
    order = sorted(groups, key=lambda g: -GROUP_SECONDS.get(g, len(groups[g])))
    items[:] = [item for group in order for item in groups[group]]


# arm -> the number of the session's tests on it that have not yet run
_ARM_TESTS: dict[str, int] = {}


def pytest_collection_finish(session):
    _ARM_TESTS.clear()
    for item in session.items:
        a = arm_of(item)
        if a is not None:
            _ARM_TESTS[a] = _ARM_TESTS.get(a, 0) + 1


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item, nextitem):
    """After the session's last test on an arm, let the arm go (tests/arms.py
    release): a worker then holds one arm's derivation at a time, not every arm it
    ran.  Under xdist each worker collects every test but runs whole groups, so the
    count reaches 0 in the worker that ran the arm's group."""
    a = arm_of(item)
    if a is None or a not in _ARM_TESTS:
        return
    _ARM_TESTS[a] -= 1
    if _ARM_TESTS[a] == 0:
        from arms import release

        release(a)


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
