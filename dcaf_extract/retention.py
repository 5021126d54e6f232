"""Enclosed masses, Lagrangian radii and retention curves (SPEC 1.2), pure numpy.

At the onset t0 the gas Lagrangian radii r_i enclose fractions f_i of the
cloud's whole gas mass; they are then kept fixed, and the retention is
F_ret(f_i, t) = M_gas(< r_i, t) / M_gas(< r_i, t0).
Units: radii pc, masses Msun.
"""

import numpy as np

__all__ = [
    "DEFAULT_FRACTIONS",
    "radii_about",
    "enclosed_mass",
    "lagrangian_radii",
    "retention",
]

#: Gas mass fractions of the retention shells (SPEC 1.2).
DEFAULT_FRACTIONS = (0.05, 0.1, 0.25, 0.5, 0.75, 0.9)


def radii_about(position, center):
    """Distances (pc) of ``position`` (n, 3) from ``center`` (3,)."""
    d = np.asarray(position, dtype=float) - np.asarray(center, dtype=float)[None, :]
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def enclosed_mass(r, mass, radii):
    """Mass (Msun) of the elements with radius <= each of ``radii``.

    One sort, one cumulative sum, one ``searchsorted``: O(n log n) for any
    number of radii.

    Parameters
    ----------
    r : (n,) float
        Element radii, pc.
    mass : (n,) float
        Element masses, Msun.
    radii : float or array
        Radii (pc) to evaluate at.
    """
    r = np.asarray(r, dtype=float)
    order = np.argsort(r, kind="stable")
    cum = np.concatenate(([0.0], np.cumsum(np.asarray(mass, dtype=float)[order])))
    idx = np.searchsorted(r[order], np.asarray(radii, dtype=float), side="right")
    return cum[idx]


def lagrangian_radii(r, mass, fractions, *, total_mass=None):
    """Radii (pc) enclosing ``fractions`` of ``total_mass`` (default: the sum of ``mass``).

    The cumulative mass profile over the sorted radii is interpolated linearly,
    so the result is exact to within one element's mass.

    Raises
    ------
    ValueError
        If a fraction is outside (0, 1] or there is no mass.
    """
    f = np.asarray(fractions, dtype=float)
    if np.any((f <= 0) | (f > 1)):
        raise ValueError(f"Lagrangian mass fractions must lie in (0, 1], got {fractions!r}")
    r = np.asarray(r, dtype=float)
    mass = np.asarray(mass, dtype=float)
    order = np.argsort(r, kind="stable")
    rs = r[order]
    cum = np.cumsum(mass[order])
    total = cum[-1] if total_mass is None else float(total_mass)
    if len(rs) == 0 or total <= 0:
        raise ValueError("no mass to compute Lagrangian radii from")
    target = f * total
    if np.any(target > cum[-1] * (1 + 1e-12)):
        raise ValueError(
            f"fractions {fractions!r} of total mass {total} exceed the mass present {cum[-1]}"
        )
    # step from 0 at r=0 through each element
    return np.interp(target, np.concatenate(([0.0], cum)), np.concatenate(([0.0], rs)))


def retention(enclosed_t, enclosed_t0):
    """F_ret = M(<r_i, t) / M(<r_i, t0), elementwise (broadcasts over a leading time axis)."""
    enclosed_t = np.asarray(enclosed_t, dtype=float)
    enclosed_t0 = np.asarray(enclosed_t0, dtype=float)
    if np.any(enclosed_t0 <= 0):
        raise ValueError("retention needs a positive onset enclosed mass in every shell")
    return enclosed_t / enclosed_t0
