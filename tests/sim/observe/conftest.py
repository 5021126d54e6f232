"""One SSE grid per test session (the stellar-evolution worker starts once)."""

import pytest


@pytest.fixture(scope="session")
def sse_grid():
    """The default stellar grid to 10 Myr (SSE, solar metallicity), made once."""
    from dcaf_sim.observe.stellar_evolution import stellar_grid

    return stellar_grid(10.0)
