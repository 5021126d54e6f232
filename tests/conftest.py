"""Shared test fixtures: a seeded generator, and AMUSE prepared for root and quiet exit.

Tests marked ``petar`` are skipped with the install hint where amuse-petar is
missing, unless ``DCAF_REQUIRE_PETAR`` is set (CI sets it when it installed
PeTar from a wheels folder): then they fail, so that a broken PeTar install
cannot pass as a skip.
"""

import os

import numpy as np
import pytest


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


def pytest_runtest_setup(item):
    """Skip (or, with DCAF_REQUIRE_PETAR set, fail) ``petar`` tests without amuse-petar."""
    if item.get_closest_marker("petar") is None:
        return
    from dcaf_sim.integrators.petar import PETAR_INSTALL_HINT, petar_available

    if petar_available():
        return
    if os.environ.get("DCAF_REQUIRE_PETAR", "") not in ("", "0"):
        pytest.fail(
            "DCAF_REQUIRE_PETAR is set (PeTar was to be installed) but amuse.community.petar "
            "does not import",
            pytrace=False,
        )
    pytest.skip(PETAR_INSTALL_HINT)
