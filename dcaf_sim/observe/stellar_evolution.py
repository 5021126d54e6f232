"""Stellar luminosity, temperature and radius at a given age, through AMUSE's SSE.

The only module of the mock observation that talks to AMUSE (imported lazily,
inside :func:`evolve_grid`). SSE (Hurley, Pols & Tout 2000) evolves a grid of
initial masses once, sampled at a grid of ages; stars are then interpolated
on that grid (:meth:`StellarGrid.properties`), so analysing a hundred outputs
of a run costs one worker start, not a hundred. :func:`stellar_grid` keeps the
grids already made in this process (keyed by mass grid, age grid and
metallicity).

Conventions (docs/method.md section 2.6):

- Interpolation is linear in age and in log(initial mass), of log L, log Teff,
  log R and the current mass, over the grid nodes of the same kind (star or
  remnant) as the nearest node; the nearest node decides the stellar type.
- Remnants (SSE stellar types 10-15: white dwarfs, neutron stars, black holes,
  massless remnants) are dark to the observer.
- SSE has no pre-main sequence: a star starts on the zero-age main sequence.
  Below ~1 Msun young stars are brighter than that (a 0.1 Msun star at 1-3 Myr
  by a factor of order 10), so the mock catalogue misses faint low-mass stars
  that a real survey would see.
- SSE's formulae are fitted for 0.1-100 Msun; the default grid (0.08-150 Msun,
  the IMF's range) extrapolates a little at both ends.

Units: masses Msun, ages Myr, luminosity Lsun, temperature K, radius Rsun.
"""

import functools
import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "DEFAULT_METALLICITY",
    "DEFAULT_MASS_RANGE",
    "DEFAULT_N_MASSES",
    "DEFAULT_AGE_STEP",
    "AGE_GRID_BLOCK",
    "REMNANT_TYPES",
    "StellarGrid",
    "StellarProperties",
    "evolve_grid",
    "stellar_grid",
    "default_masses",
    "default_ages",
]

#: SSE metallicity Z (solar, as SSE defines it).
DEFAULT_METALLICITY = 0.02
#: Initial-mass range of the default grid, Msun (the Kroupa IMF range of docs/method.md 2.2).
DEFAULT_MASS_RANGE = (0.08, 150.0)
#: Number of log-spaced initial masses in the default grid.
DEFAULT_N_MASSES = 300
#: Spacing of the default age grid, Myr.
DEFAULT_AGE_STEP = 0.1
#: The default age grid extends to the next multiple of this many Myr above the
#: oldest star, so runs of similar length share one grid.
AGE_GRID_BLOCK = 5.0
#: SSE stellar types that are remnants (10-12 white dwarfs, 13 neutron star,
#: 14 black hole, 15 massless remnant).
REMNANT_TYPES = (10, 11, 12, 13, 14, 15)


@dataclass(frozen=True)
class StellarProperties:
    """Per-star result of :meth:`StellarGrid.properties` (arrays of one shape).

    Attributes
    ----------
    luminosity : Lsun; temperature : K; radius : Rsun; mass : Msun (current)
        NaN for remnants and for stars outside the grid.
    stellar_type : int (SSE's), -1 outside the grid
    dark : bool
        Remnant or outside the grid: no light.
    """

    luminosity: np.ndarray
    temperature: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    stellar_type: np.ndarray
    dark: np.ndarray


@dataclass(frozen=True)
class StellarGrid:
    """SSE models of ``masses`` (initial, Msun) sampled at ``ages`` (Myr).

    Arrays ``luminosity``, ``temperature``, ``radius``, ``mass`` and
    ``stellar_type`` have shape (len(ages), len(masses)).
    """

    masses: np.ndarray
    ages: np.ndarray
    luminosity: np.ndarray
    temperature: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    stellar_type: np.ndarray
    metallicity: float
    code: str = "SSE"

    def properties(self, initial_mass, age):
        """Luminosity, temperature, radius, current mass and type of stars.

        Parameters
        ----------
        initial_mass : array, Msun
        age : array (or scalar), Myr; clipped below at 0. Must not exceed the grid.

        Returns
        -------
        StellarProperties
        """
        m = np.asarray(initial_mass, dtype=float)
        a = np.broadcast_to(np.asarray(age, dtype=float), m.shape)
        if np.any(~np.isfinite(a)):
            raise ValueError("stellar ages must be finite")
        a = np.maximum(a, 0.0)
        if a.size and a.max() > self.ages[-1] * (1 + 1e-12):
            raise ValueError(
                f"age {a.max():g} Myr is beyond the stellar grid (to {self.ages[-1]:g} Myr)"
            )
        log_m = np.log10(self.masses)
        lo, hi = self.masses[0] * (1 - 1e-9), self.masses[-1] * (1 + 1e-9)
        inside = np.isfinite(m) & (m >= lo) & (m <= hi)
        x = np.log10(np.clip(np.where(inside, m, self.masses[0]), *self.masses[[0, -1]]))
        im = np.clip(np.searchsorted(log_m, x) - 1, 0, len(log_m) - 2)
        fm = (x - log_m[im]) / (log_m[im + 1] - log_m[im])
        ia = np.clip(np.searchsorted(self.ages, a) - 1, 0, len(self.ages) - 2)
        fa = (a - self.ages[ia]) / (self.ages[ia + 1] - self.ages[ia])
        corners = [
            (ia, im, (1 - fa) * (1 - fm)),
            (ia + 1, im, fa * (1 - fm)),
            (ia, im + 1, (1 - fa) * fm),
            (ia + 1, im + 1, fa * fm),
        ]
        weights = np.stack([w for _, _, w in corners])
        nearest = np.argmax(weights, axis=0)
        types = np.stack([self.stellar_type[i, j] for i, j, _ in corners])
        remnant_corner = np.isin(types, REMNANT_TYPES)
        stellar_type = np.take_along_axis(types, nearest[None], axis=0)[0]
        dark = np.isin(stellar_type, REMNANT_TYPES) | ~inside
        same = remnant_corner == np.take_along_axis(remnant_corner, nearest[None], axis=0)
        w = np.where(same, weights, 0.0)
        w = w / np.maximum(w.sum(axis=0), 1e-300)

        def interp(table, log=True):
            vals = np.stack([table[i, j] for i, j, _ in corners])
            if log:
                with np.errstate(divide="ignore", invalid="ignore"):
                    vals = np.log10(vals)
                vals = np.where(w > 0, vals, 0.0)
                out = 10.0 ** (w * vals).sum(axis=0)
            else:
                out = (w * vals).sum(axis=0)
            return np.where(dark, np.nan, out)

        return StellarProperties(
            luminosity=interp(self.luminosity),
            temperature=interp(self.temperature),
            radius=interp(self.radius),
            mass=interp(self.mass, log=False),
            stellar_type=np.where(inside, stellar_type, -1).astype(int),
            dark=dark,
        )


def default_masses(mass_range=DEFAULT_MASS_RANGE, n=DEFAULT_N_MASSES):
    """The default initial-mass grid: ``n`` log-spaced masses over ``mass_range`` (Msun)."""
    return np.geomspace(float(mass_range[0]), float(mass_range[1]), int(n))


def default_ages(max_age, *, step=DEFAULT_AGE_STEP, block=AGE_GRID_BLOCK):
    """The default age grid (Myr): 0 to ``max_age`` rounded up to a multiple of ``block``."""
    if not math.isfinite(max_age) or max_age < 0:
        raise ValueError(f"max_age must be finite and >= 0, got {max_age!r}")
    top = max(block, block * math.ceil(max_age / block - 1e-12))
    n = round(top / step)
    return np.linspace(0.0, n * step, n + 1)


def evolve_grid(masses, ages, *, metallicity=DEFAULT_METALLICITY):
    """Evolve ``masses`` (initial, Msun) with SSE and sample them at ``ages`` (Myr, increasing).

    Starts one SSE worker (AMUSE's channel from :mod:`dcaf_sim.amuse_env`) and
    stops it before returning.

    Returns
    -------
    StellarGrid
    """
    masses = np.asarray(masses, dtype=float)
    ages = np.asarray(ages, dtype=float)
    if masses.ndim != 1 or len(masses) < 2 or np.any(np.diff(masses) <= 0) or masses[0] <= 0:
        raise ValueError("masses must be a 1-D increasing array of at least 2 positive values")
    if ages.ndim != 1 or len(ages) < 2 or np.any(np.diff(ages) <= 0) or ages[0] < 0:
        raise ValueError("ages must be a 1-D increasing array of at least 2 values >= 0")
    if not 0.0 < metallicity < 0.1:
        raise ValueError(f"metallicity must be in (0, 0.1), got {metallicity!r}")
    from dcaf_sim.amuse_env import configure_amuse_environment, worker_channel

    configure_amuse_environment()
    try:
        from amuse.community.sse.interface import SSE
        from amuse.datamodel import Particles
        from amuse.units import units
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError(
            "the mock observation needs AMUSE's SSE: pip install amuse-sse "
            "(it compiles Fortran: install gfortran first)"
        ) from exc

    shape = (len(ages), len(masses))
    table = {k: np.empty(shape) for k in ("luminosity", "temperature", "radius", "mass")}
    stellar_type = np.empty(shape, dtype=int)
    code = SSE(channel_type=worker_channel())
    try:
        code.parameters.metallicity = metallicity
        stars = Particles(len(masses))
        stars.mass = masses | units.MSun
        code.particles.add_particles(stars)
        for i, age in enumerate(ages):
            if age > 0:
                code.evolve_model(age | units.Myr)
            p = code.particles
            table["luminosity"][i] = p.luminosity.value_in(units.LSun)
            table["temperature"][i] = p.temperature.value_in(units.K)
            table["radius"][i] = p.radius.value_in(units.RSun)
            table["mass"][i] = p.mass.value_in(units.MSun)
            stellar_type[i] = p.stellar_type.value_in(units.stellar_type)
    finally:
        code.stop()
    return StellarGrid(
        masses=masses,
        ages=ages,
        stellar_type=stellar_type,
        metallicity=float(metallicity),
        **table,
    )


@functools.lru_cache(maxsize=8)
def _cached_grid(masses, ages, metallicity):
    return evolve_grid(np.array(masses), np.array(ages), metallicity=metallicity)


def stellar_grid(max_age, *, metallicity=DEFAULT_METALLICITY, masses=None, age_step=None):
    """A :class:`StellarGrid` covering ages 0..``max_age`` (Myr), made once per process.

    The default grids (:func:`default_masses`, :func:`default_ages`) round the
    age range up to a multiple of :data:`AGE_GRID_BLOCK`, so every output of a
    run, and runs of similar length, share one SSE evolution.
    """
    masses = default_masses() if masses is None else np.asarray(masses, dtype=float)
    ages = default_ages(max_age, step=age_step or DEFAULT_AGE_STEP)
    return _cached_grid(tuple(masses.tolist()), tuple(ages.tolist()), float(metallicity))


stellar_grid.cache_info = _cached_grid.cache_info
stellar_grid.cache_clear = _cached_grid.cache_clear
