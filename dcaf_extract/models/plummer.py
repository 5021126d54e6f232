"""The Plummer sphere: density, enclosed mass, potential, sampling.

Pure ``numpy`` functions in D-CAF units (pc, Msun, km/s); ``G`` is
:data:`dcaf_extract.constants.G_PC_KMS2_PER_MSUN`. They stay finite, without
overflow, for any scale radius up to inf (an expanding cloud's R_pl grows
exponentially and passes 1e154 pc, where a Python float's square overflows).
Used by the gas fits, the synthetic writer and the N-body background alike.
"""

import numpy as np

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN

__all__ = [
    "HALF_MASS_OVER_SCALE",
    "density",
    "enclosed_fraction",
    "enclosed_mass",
    "gravity",
    "lagrangian_radius",
    "potential",
    "sample_positions",
    "velocity_dispersion_1d",
]

#: Half-mass radius of a Plummer sphere in units of its scale radius,
#: 1 / sqrt(2^(2/3) - 1) = 1.30477.
HALF_MASS_OVER_SCALE = 1.0 / np.sqrt(2.0 ** (2.0 / 3.0) - 1.0)


def density(r, mass, scale_radius):
    """Plummer density in Msun / pc^3 at radius ``r`` (pc)."""
    r = np.asarray(r, dtype=float)
    a = np.float64(scale_radius)
    with np.errstate(over="ignore"):  # a dispersed cloud (a -> inf) has density 0
        return 3.0 * mass / (4.0 * np.pi * a**3) / np.hypot(r / a, 1.0) ** 5


def enclosed_fraction(r, scale_radius):
    """g(r; a) = r^3 / (r^2 + a^2)^(3/2): the mass fraction inside ``r``."""
    r = np.asarray(r, dtype=float)
    return (r / np.hypot(r, np.asarray(scale_radius, dtype=float))) ** 3


def enclosed_mass(r, mass, scale_radius):
    """Mass in Msun inside radius ``r`` (pc)."""
    return mass * enclosed_fraction(r, scale_radius)


def potential(r, mass, scale_radius, *, G=G_PC_KMS2_PER_MSUN):
    """Potential in (km/s)^2: -G M / sqrt(r^2 + a^2)."""
    r = np.asarray(r, dtype=float)
    return -G * mass / np.hypot(r, np.asarray(scale_radius, dtype=float))


def gravity(positions, mass, scale_radius, *, G=G_PC_KMS2_PER_MSUN):
    """Acceleration in (km/s)^2 / pc at ``positions`` (..., 3) pc about the origin."""
    x = np.asarray(positions, dtype=float)
    s = np.hypot(np.linalg.norm(x, axis=-1, keepdims=True), np.float64(scale_radius))
    return -G * mass * x / s / s / s  # no overflow when the cloud has dispersed


def lagrangian_radius(fraction, scale_radius):
    """Radius (pc) enclosing mass ``fraction`` (0 < f < 1) of a Plummer sphere."""
    f = np.asarray(fraction, dtype=float)
    if np.any((f <= 0) | (f >= 1)):
        raise ValueError(f"mass fraction must lie in (0, 1), got {fraction!r}")
    return scale_radius / np.sqrt(f ** (-2.0 / 3.0) - 1.0)


def velocity_dispersion_1d(r, mass, scale_radius, *, G=G_PC_KMS2_PER_MSUN):
    """Isotropic 1-D dispersion (km/s) of a self-consistent Plummer sphere at ``r``."""
    r = np.asarray(r, dtype=float)
    return np.sqrt(G * mass / (6.0 * np.hypot(r, np.asarray(scale_radius, dtype=float))))


def sample_positions(n, scale_radius, rng, *, r_max_fraction=0.999):
    """Draw ``n`` positions (n, 3) in pc from a Plummer sphere about the origin.

    Radii come from inverting g(r) = u, with u uniform below ``r_max_fraction``
    (which trims the far tail: 0.999 keeps r < 15.4 a).
    """
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    u = rng.uniform(0.0, r_max_fraction, size=n)
    r = scale_radius / np.sqrt(u ** (-2.0 / 3.0) - 1.0)
    return r[:, None] * _isotropic_unit_vectors(n, rng)


def _isotropic_unit_vectors(n, rng):
    cos_theta = rng.uniform(-1.0, 1.0, size=n)
    phi = rng.uniform(0.0, 2.0 * np.pi, size=n)
    sin_theta = np.sqrt(1.0 - cos_theta**2)
    return np.column_stack((sin_theta * np.cos(phi), sin_theta * np.sin(phi), cos_theta))
