"""Shared test fixtures: a seeded generator, and AMUSE prepared for root and quiet exit."""

import numpy as np
import pytest

import dcaf_sim.amuse_env  # noqa: F401  (sets OpenMPI's root variables before any worker)


@pytest.fixture
def rng():
    """A seeded numpy Generator; tests that need several draw from this one."""
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session", autouse=True)
def _quiet_amuse_citations():
    """AMUSE prints citations at interpreter exit; keep pytest's output readable."""
    yield
    try:
        from dcaf_sim.amuse_env import silence_citation_banner

        silence_citation_banner()
    except ImportError:
        pass
