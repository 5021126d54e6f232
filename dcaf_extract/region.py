"""The analysis region of SPEC 1: a fixed sphere about the analysis centre.

Default radius: the largest, over the whole series, of the radius holding
``DEFAULT_REGION_FRACTION`` (90%) of the stellar mass present in a snapshot,
about the centre. The centre is ``snapshot.center`` (the domain centre unless
the user gave one when opening the series). Units pc, Msun.
"""

import numpy as np

from .retention import lagrangian_radii, radii_about

__all__ = [
    "DEFAULT_REGION_FRACTION",
    "analysis_center",
    "stellar_mass_radius",
    "region_radius",
]

#: Stellar mass fraction the region must hold at all times (SPEC 1).
DEFAULT_REGION_FRACTION = 0.9


def analysis_center(snapshot, center=None):
    """The centre (3,) pc: ``center`` if given, else ``snapshot.center``."""
    c = snapshot.center if center is None else center
    c = np.asarray(c, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"the analysis centre must be three finite numbers (pc), got {center!r}")
    return c


def stellar_mass_radius(position, mass, center, *, fraction=DEFAULT_REGION_FRACTION):
    """Radius (pc) about ``center`` holding ``fraction`` of the stars' mass; NaN without stars."""
    mass = np.asarray(mass, dtype=float)
    if len(mass) == 0 or np.sum(mass) <= 0:
        return np.nan
    r = radii_about(position, center)
    return float(lagrangian_radii(r, mass, [fraction])[0])


def region_radius(mass_radii):
    """The region radius (pc): the largest finite per-snapshot stellar mass radius.

    Raises
    ------
    ValueError
        If no snapshot holds stars.
    """
    m = np.asarray(mass_radii, dtype=float)
    m = m[np.isfinite(m)]
    if len(m) == 0 or np.max(m) <= 0:
        raise ValueError(
            "cannot set the analysis region: no snapshot holds stars (give --region-radius)"
        )
    return float(np.max(m))
