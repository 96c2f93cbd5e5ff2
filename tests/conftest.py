"""Shared fixtures and the suite's policy for system tools.

A test that needs a tool outside Python (cmake, valgrind, Chromium, clang, the ARM cross
compiler) is marked ``@pytest.mark.needs("cmake")``. Where the tool is missing it is skipped
with a reason that says how to get it; under CI (``CI=true``, as ``.ci/run`` runs) it fails
instead, so a green CI run means every such test ran.
"""

import os
import shutil
import tempfile

import numpy as np
import pytest

from flnn_sym.certify.inertia import inertia_bounds
from flnn_sym.scenario import load_scenario

TOOL_PACKAGES = {
    "gcc": "gcc",
    "make": "make",
    "cmake": "cmake",
    "valgrind": "valgrind",
    "chromium": "chromium",
    "clang": "clang",
    "arm-none-eabi-gcc": "gcc-arm-none-eabi",
    "qemu-arm": "qemu-user",
}
"""Each tool a test may need, and the Debian package that ``.ci/run`` installs it from."""


def _under_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def pytest_configure(config):
    """Give the session its own cache of inertia bounds and proofs (inherited by
    subprocesses), so the suite computes them once and never trusts a cache left by another
    checkout."""
    os.environ["FLNN_SYM_CACHE_DIR"] = tempfile.mkdtemp(prefix="flnn_sym_test_cache_")
    # a proof of ε_N that is not shipped (flnn_sym/proof/proved/) stops after this many
    # seconds per worker: still sound, only looser; the default scenario's are shipped
    os.environ.setdefault("FLNN_SYM_EPS_SECONDS", "30")


def pytest_runtest_setup(item):
    """Skip (or, under CI, fail) a test whose ``needs`` marker names a missing tool."""
    for marker in item.iter_markers(name="needs"):
        for tool in marker.args:
            if tool not in TOOL_PACKAGES:
                pytest.fail(f"needs({tool!r}): unknown tool; add it to TOOL_PACKAGES")
            if shutil.which(tool) is not None:
                continue
            how = (f"apt-get install {TOOL_PACKAGES[tool]}, or run .ci/run, which installs "
                   "every tool the suite needs")
            if _under_ci():
                pytest.fail(f"{tool} is required under CI=true and is missing ({how})",
                            pytrace=False)
            pytest.skip(f"needs {tool}, which is not installed: {how}")


SEED = 20010601
"""Seed of every random generator in the suite (reproducible failures)."""


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh generator with the fixed seed, so that each test sees the same numbers."""
    return np.random.default_rng(SEED)


@pytest.fixture(scope="session")
def paper_scenario():
    """The packaged default ``paper`` scenario, loaded once."""
    return load_scenario()


@pytest.fixture(scope="session")
def paper_bounds(paper_scenario):
    """The certified inertia bounds of the default box (about 10 s, shared by the session)."""
    return inertia_bounds(paper_scenario.uncertainty)
