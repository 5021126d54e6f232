"""Pieces of the energy budget that need no N-body worker."""

import numpy as np
import pytest

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN
from dcaf_sim.run.steps import amuse_G, pair_potential


def test_amuse_G_is_the_codes_constant():
    # AMUSE's solar mass (1.98892e30 kg) makes its G M_sun 2.3e-4 larger than D-CAF's
    assert amuse_G() == pytest.approx(G_PC_KMS2_PER_MSUN, rel=5e-4)
    assert amuse_G() != G_PC_KMS2_PER_MSUN


@pytest.mark.parametrize("chunk", [7, 256, 10_000])
def test_entry_energy_is_the_change_of_the_total_potential(rng, chunk):
    x_old, m_old = rng.normal(size=(120, 3)), rng.uniform(0.1, 3.0, 120)
    x_new, m_new = rng.normal(size=(45, 3)), rng.uniform(0.1, 3.0, 45)
    eps2 = 0.01**2

    def w(x, m):  # brute force softened potential energy
        d = np.sqrt(np.sum((x[:, None] - x[None]) ** 2, axis=-1) + eps2)
        np.fill_diagonal(d, np.inf)
        return -0.5 * amuse_G() * np.sum(m[:, None] * m[None] / d)

    expect = w(np.vstack([x_old, x_new]), np.concatenate([m_old, m_new])) - w(x_old, m_old)
    got = pair_potential(x_new, m_new, x_old, m_old, eps2, chunk=chunk)
    assert got == pytest.approx(expect, rel=1e-12)
    assert pair_potential(x_new[:1], m_new[:1], np.empty((0, 3)), np.empty(0), eps2) == 0.0
