"""Sampling of stellar birth properties (docs/method.md section 2.2), pure numpy.

Shared by the synthetic-snapshot writer and by ``dcaf_sim``'s star-formation
schedulers, so that a grid model written as snapshots and extracted again
gives back its own parameters. Every function takes a
``numpy.random.Generator``; one seed fixes a realization.
"""

import numpy as np

from dcaf_extract.models import plummer

__all__ = [
    "KROUPA_BREAKS_MSUN",
    "KROUPA_SLOPES",
    "dispersion_profile",
    "sample_birth_times_uniform",
    "sample_birth_velocities",
    "sample_kroupa_masses",
    "sample_masses_to_total",
]

#: Kroupa (2002) mass breaks in Msun for the 0.08-150 Msun range of the paper.
KROUPA_BREAKS_MSUN = (0.08, 0.5, 150.0)
#: Power-law slopes dN/dm ~ m^-alpha between the breaks.
KROUPA_SLOPES = (1.3, 2.3)


def sample_kroupa_masses(n, rng, *, breaks=KROUPA_BREAKS_MSUN, slopes=KROUPA_SLOPES):
    """Draw ``n`` stellar masses (Msun) from a broken power-law IMF.

    Parameters
    ----------
    n : int
        Number of stars.
    rng : numpy.random.Generator
    breaks : sequence of float
        Segment boundaries in Msun, increasing (len(slopes) + 1 values).
    slopes : sequence of float
        alpha of dN/dm ~ m^-alpha per segment; continuity at the breaks.
    """
    breaks = np.asarray(breaks, dtype=float)
    slopes = np.asarray(slopes, dtype=float)
    if len(breaks) != len(slopes) + 1 or np.any(np.diff(breaks) <= 0) or breaks[0] <= 0:
        raise ValueError("IMF breaks must be positive, increasing, len(slopes) + 1 values")
    # continuity coefficients c_k with dN/dm = c_k m^-alpha_k
    coeff = np.ones(len(slopes))
    for k in range(1, len(slopes)):
        coeff[k] = coeff[k - 1] * breaks[k] ** (slopes[k] - slopes[k - 1])
    weights = np.array(
        [
            _powerlaw_integral(c, a, lo, hi)
            for c, a, lo, hi in zip(coeff, slopes, breaks[:-1], breaks[1:], strict=True)
        ]
    )
    segment = rng.choice(len(slopes), size=n, p=weights / weights.sum())
    u = rng.uniform(size=n)
    masses = np.empty(n)
    for k, alpha in enumerate(slopes):
        sel = segment == k
        masses[sel] = _inverse_powerlaw(u[sel], alpha, breaks[k], breaks[k + 1])
    return masses


def sample_masses_to_total(total_mass, rng, **imf):
    """Draw IMF masses (Msun) until their sum first reaches ``total_mass``.

    The stars are drawn in batches and the list is cut at the first star that
    brings the running sum to ``total_mass`` or above, so the realised total
    exceeds the target by less than one stellar mass.
    """
    if not np.isfinite(total_mass) or total_mass <= 0:
        raise ValueError(f"total stellar mass must be positive, got {total_mass!r}")
    batches = []
    running = 0.0
    while running < total_mass:
        batch = sample_kroupa_masses(max(64, int(total_mass / 0.3)), rng, **imf)
        batches.append(batch)
        running += batch.sum()
    masses = np.concatenate(batches)
    n = int(np.searchsorted(np.cumsum(masses), total_mass) + 1)
    return masses[:n]


def dispersion_profile(r, sigma0, scale_radius, kappa_sigma):
    """sigma_1D(r) = sigma0 (r / R_pl,*)^((2 - kappa_sigma) / 2), in km/s.

    ``kappa_sigma`` is the velocity-profile exponent of docs/method.md section 1.5 (not the
    expansion gradient kappa of docs/method.md section 2.5).
    """
    r = np.asarray(r, dtype=float)
    return sigma0 * (r / scale_radius) ** ((2.0 - kappa_sigma) / 2.0)


def sample_birth_velocities(positions, sigma0, scale_radius, kappa_sigma, rng):
    """Isotropic Gaussian velocities (n, 3) km/s with the power-law dispersion at each radius."""
    positions = np.asarray(positions, dtype=float)
    r = np.linalg.norm(positions, axis=-1)
    sigma = dispersion_profile(r, sigma0, scale_radius, kappa_sigma)
    return rng.normal(size=positions.shape) * sigma[:, None]


def sample_birth_times_uniform(n, t_start, t_end, rng):
    """Sorted birth times (Myr), uniform between ``t_start`` and ``t_end`` (constant rate)."""
    if t_end < t_start:
        raise ValueError(f"t_end ({t_end}) must not precede t_start ({t_start})")
    return np.sort(rng.uniform(t_start, t_end, size=n))


def _powerlaw_integral(c, alpha, lo, hi):
    if np.isclose(alpha, 1.0):
        return c * np.log(hi / lo)
    p = 1.0 - alpha
    return c * (hi**p - lo**p) / p


def _inverse_powerlaw(u, alpha, lo, hi):
    if np.isclose(alpha, 1.0):
        return lo * (hi / lo) ** u
    p = 1.0 - alpha
    return (lo**p + u * (hi**p - lo**p)) ** (1.0 / p)


# re-exported for the schedulers: birth positions are a Plummer sphere
sample_birth_positions = plummer.sample_positions
__all__ += ["sample_birth_positions"]
