"""The ambient medium about a cloud (docs/method.md section 1.9): where the gas density
about the analysis centre stops falling and lies far below the cloud's own, so that a
retention radius there measures the medium rather than the cloud. Pure numpy; radii
pc, densities Msun/pc^3.

:class:`ShellDensities` gives the median local density of the gas in any shell;
:func:`density_contrast`, :func:`in_ambient` and :func:`ambient_radius` compare them.
"""

import numpy as np

__all__ = [
    "DEFAULT_AMBIENT_CONTRAST",
    "AMBIENT_OUTER",
    "AMBIENT_DEPTH",
    "ShellDensities",
    "density_contrast",
    "in_ambient",
    "ambient_radius",
]

#: A radius R lies in the ambient medium around the cloud when the gas density falls by
#: less than this factor from R to :data:`AMBIENT_OUTER` R (docs/method.md section 1.9):
#: slower than r^-1 (1.5 for r^-1, 2.25 for r^-2, 7.6 in a Plummer sphere's outskirts)...
DEFAULT_AMBIENT_CONTRAST = 1.5
#: The outer radius of the contrast, a factor of R (1.5: inside the box for the outer
#: retention radii of a cloud that fills a third of it).
AMBIENT_OUTER = 1.5
#: ... and is below the cloud's own density (the median inside the calibration radius)
#: by at least this factor (inside a uniform cloud the density does not fall either).
AMBIENT_DEPTH = 10.0
#: Fewest gas elements in a shell for its density to be compared.
_MIN_SHELL_ELEMENTS = 10


class ShellDensities:
    """The local densities of gas elements sorted by radius, for the median density of
    any shell in O(log n) plus its size (one sort of the elements serves every shell).

    Parameters
    ----------
    r : (n,) float
        Radii of the elements, pc.
    density : (n,) float
        Their local densities, Msun/pc^3.
    presorted : bool
        ``r`` is ascending (and ``density`` in its order): no sort, no copies.
    """

    def __init__(self, r, density, *, presorted=False):
        if presorted:  # ``r`` ascending already: the arrays are taken as they are
            self.r = np.asarray(r, dtype=float)
            self.density = np.asarray(density, dtype=float)
            return
        order = np.argsort(r, kind="stable")
        self.r = np.asarray(r, dtype=float)[order]
        self.density = np.asarray(density, dtype=float)[order]

    @property
    def r_max(self):
        """The largest radius, pc."""
        return float(self.r[-1]) if len(self.r) else 0.0

    def median(self, centres, half_widths):
        """Median density of the elements with |r - centre| < half_width, per shell (NaN
        where a shell holds fewer than 10 elements)."""
        centres = np.asarray(centres, dtype=float)
        lo = np.searchsorted(self.r, centres - half_widths, side="right")
        hi = np.searchsorted(self.r, centres + half_widths, side="left")
        out = np.full(len(centres), np.nan)
        for k, (a, b) in enumerate(zip(lo, hi, strict=True)):
            if b - a >= _MIN_SHELL_ELEMENTS:
                out[k] = np.median(self.density[a:b])
        return out


def density_contrast(shells, radii, *, width=0.2, outer=AMBIENT_OUTER):
    """rho(R) / rho(outer R) for each of ``radii``: the median local density of the gas
    elements within width R / 2 of R over that of those within width outer R / 2 of
    outer R (``shells``: a :class:`ShellDensities`; NaN where either shell holds fewer
    than 10 elements). Near 1 in a medium of constant density; outer^n for
    rho ~ r^-n."""
    radii = np.asarray(radii, dtype=float)
    inner = shells.median(radii, 0.5 * width * radii)
    far = shells.median(outer * radii, 0.5 * width * outer * radii)
    return inner / far


def in_ambient(shells, radii, cloud_density, *, contrast=DEFAULT_AMBIENT_CONTRAST):
    """(m,) bool: which ``radii`` lie in the ambient medium about the cloud: the density
    there falls by less than ``contrast`` out to :data:`AMBIENT_OUTER` times the radius
    (:func:`density_contrast`) and lies :data:`AMBIENT_DEPTH` times or more below
    ``cloud_density`` (Msun/pc^3). ``shells``: a :class:`ShellDensities`."""
    radii = np.asarray(radii, dtype=float)
    c = density_contrast(shells, radii)
    level = shells.median(radii, 0.1 * radii)
    with np.errstate(invalid="ignore"):
        return (c < contrast) & (level * AMBIENT_DEPTH < cloud_density)


def ambient_radius(shells, start, cloud_density, *, contrast=DEFAULT_AMBIENT_CONTRAST, n=48):
    """The smallest radius >= ``start`` (pc) in the ambient medium (:func:`in_ambient`):
    where the cloud's own profile ends; NaN when the gas has no ambient medium."""
    r_max = shells.r_max / AMBIENT_OUTER
    if not r_max > start > 0:
        return np.nan
    grid = np.geomspace(start, r_max, n)
    hit = np.flatnonzero(in_ambient(shells, grid, cloud_density, contrast=contrast))
    return float(grid[hit[0]]) if len(hit) else np.nan
