"""Enclosed masses, Lagrangian radii and retention curves (docs/method.md section 1.2), pure numpy.

At the onset t0 the gas Lagrangian radii r_i enclose fractions f_i of the
cloud's whole gas mass; they are then kept fixed, and the retention is
F_ret(f_i, t) = M_gas(< r_i, t) / M_gas(< r_i, t0).
Units: radii pc, masses Msun.
"""

import numpy as np

__all__ = [
    "DEFAULT_FRACTIONS",
    "radii_about",
    "cell_cumulative",
    "enclosed_mass",
    "lagrangian_radii",
    "retention",
]

#: Gas mass fractions of the retention shells (docs/method.md section 1.2).
DEFAULT_FRACTIONS = (0.05, 0.1, 0.25, 0.5, 0.75, 0.9)


def radii_about(position, center, *, block=1 << 14):
    """Distances (pc) of ``position`` (n, 3) from ``center`` (3,).

    Computed ``block`` rows at a time (the temporaries stay in the processor's cache):
    the only full-size array made is the result.
    """
    position = np.asarray(position, dtype=float).reshape(-1, 3)
    c = np.asarray(center, dtype=float).reshape(1, 3)
    out = np.empty(len(position))
    for i in range(0, len(position), block):
        d = position[i : i + block] - c
        d *= d
        o = out[i : i + block]
        np.add(d[:, 0], d[:, 2], out=o)  # the order of np.einsum("ij,ij->i") here
        o += d[:, 1]
    return np.sqrt(out, out=out)


def cell_cumulative(r, mass, cell_size):
    """Exact cumulative mass profile of cells whose mass is spread radially over their size.

    Each cell (centre radius r_j, edge h_j) contributes m_j clip((R - r_j) / h_j + 1/2, 0, 1)
    to M(<R): a cut through a cube face-on to the radial direction. For AMR grids whose
    cells are not small against the radii of interest this is far better than counting
    cells by their centre. The profile is piecewise linear with breaks at r_j -+ h_j / 2;
    it is built exactly from the 2n sorted break points (O(n log n)).

    Returns
    -------
    (R, M) : break radii (pc, ascending) and M(<R) there (Msun), for ``np.interp``.
    """
    r = np.asarray(r, dtype=float)
    m = np.asarray(mass, dtype=float)
    h = np.asarray(cell_size, dtype=float)
    if np.any(h <= 0):
        raise ValueError("cell sizes must be positive")
    lo = r - 0.5 * h
    slope = m / h
    x = np.concatenate((lo, lo + h))
    ds = np.concatenate((slope, -slope))
    order = np.argsort(x)
    x = x[order]
    cum_slope = np.cumsum(ds[order])
    m_at = np.concatenate(([0.0], np.cumsum(cum_slope[:-1] * np.diff(x))))
    return x, m_at


def enclosed_mass(r, mass, radii, *, cell_size=None, block=1 << 20):
    """Mass (Msun) of the elements with radius <= each of ``radii``.

    Point masses: each element's place among the sorted ``radii`` (``searchsorted``,
    ``block`` elements at a time), the masses summed per place (``np.bincount``) and
    accumulated: O(n log m) for m radii, no sort of the elements and no full-size
    temporary.

    Parameters
    ----------
    r : (n,) float
        Element radii, pc.
    mass : (n,) float
        Element masses, Msun.
    radii : float or array
        Radii (pc) to evaluate at.
    cell_size : (n,) float or None
        AMR cell edge lengths (pc): spread each cell's mass over its size
        (:func:`cell_cumulative`); None = point masses (SPH particles).
    """
    if cell_size is not None:
        x, m_at = cell_cumulative(r, mass, cell_size)
        return np.interp(np.asarray(radii, dtype=float), x, m_at, left=0.0)
    r = np.asarray(r, dtype=float)
    mass = np.asarray(mass, dtype=float)
    radii = np.asarray(radii, dtype=float)
    flat = radii.ravel()
    by_radius = np.argsort(flat, kind="stable")
    sorted_radii = flat[by_radius]
    # j = how many radii lie below r: the element counts towards radii j, j + 1, ...
    per_bin = np.zeros(len(flat) + 1)
    for i in range(0, len(r), block):
        j = np.searchsorted(sorted_radii, r[i : i + block], side="left")
        per_bin += np.bincount(j, weights=mass[i : i + block], minlength=len(flat) + 1)
    out = np.empty(len(flat))
    out[by_radius] = np.cumsum(per_bin)[: len(flat)]
    return out.reshape(radii.shape)[()]  # a scalar for a scalar radius


def lagrangian_radii(r, mass, fractions, *, total_mass=None, cell_size=None, presorted=False):
    """Radii (pc) enclosing ``fractions`` of ``total_mass`` (default: the sum of ``mass``).

    The cumulative mass profile over the sorted radii is interpolated linearly,
    so the result is exact to within one element's mass. With ``cell_size``
    (AMR cells) the exact inverse of the :func:`cell_cumulative` profile.
    ``presorted``: ``r`` is already ascending (point masses; no sort, no copies).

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
    if cell_size is not None and len(r):
        x, m_at = cell_cumulative(r, mass, cell_size)
        total = m_at[-1] if total_mass is None else float(total_mass)
        if total <= 0 or np.any(f * total > m_at[-1] * (1 + 1e-12)):
            raise ValueError(f"fractions {fractions!r} of total mass {total} exceed the mass")
        # first break point where M reaches the target, then linear inside the segment
        return np.interp(f * total, m_at, x)
    if presorted:
        rs, cum = r, np.cumsum(mass)
    else:
        order = np.argsort(r)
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
