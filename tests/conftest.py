"""Shared fixtures: a seeded random generator, the default scenario and its inertia bounds."""

import numpy as np
import pytest

from flnn_sym.inertia import inertia_bounds
from flnn_sym.scenario import load_scenario

def pytest_configure(config):
    """Give the session its own cache of inertia bounds (inherited by subprocesses), so the
    suite computes the bounds once and never trusts a cache left by another checkout."""
    import os
    import tempfile

    os.environ["FLNN_SYM_CACHE_DIR"] = tempfile.mkdtemp(prefix="flnn_sym_test_cache_")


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
