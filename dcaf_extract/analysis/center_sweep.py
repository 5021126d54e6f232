"""The analysis centre (docs/method.md section 1.2.1) of a snapshot read in chunks
(section 1.11): the shrinking-sphere centre and the gas half-mass radius of
:mod:`dcaf_extract.analysis.region`, to rounding, from a re-iterable of
``(first row, GasData)`` chunks (with ``n``, the element count) instead of whole
arrays. Units: pc, Msun.
"""

import numpy as np

from dcaf_extract.analysis.region import (
    DEFAULT_SHRINK_FACTOR,
    DEFAULT_SHRINK_STOP,
    SHRINK_SAMPLE,
    TRACER_BLOCK,
    _hash_into,
    shrink_tracers,
)
from dcaf_extract.analysis.retention import lagrangian_radii, radii_about

__all__ = ["sweep_center", "sweep_half_mass_radius"]


def sweep_center(
    chunks,
    *,
    n,
    shrink=DEFAULT_SHRINK_FACTOR,
    stop_fraction=DEFAULT_SHRINK_STOP,
    sample=SHRINK_SAMPLE,
):
    """The shrinking-sphere centre (3,) pc of the gas in ``chunks`` (``n`` elements):
    :func:`dcaf_extract.analysis.region.shrinking_sphere_center`, to rounding.

    Element i is kept when its hash u_i < p_i = min(1, sample m_i / M); with M unknown
    until the end, a chunk keeps the elements below the bound of the mass seen so far
    (a larger p), and the final M thins them to the same tracers.
    """
    if not (0 < shrink < 1 and 0 < stop_fraction < 1):
        raise ValueError(
            f"shrink and stop_fraction must lie in (0, 1), got {shrink}, {stop_fraction}"
        )
    xs, ms, us = [], [], []
    seen = 0.0
    s, t = np.empty(TRACER_BLOCK), np.empty(TRACER_BLOCK)
    for _, gas in chunks:
        x = np.asarray(gas.position, dtype=float)
        m = np.asarray(gas.mass, dtype=float)
        seen += float(np.sum(m))
        if n <= sample:  # every element is a tracer
            xs.append(x)
            ms.append(m)
            continue
        if not seen > 0:
            continue
        scale = sample / seen
        for lo in range(0, len(m), TRACER_BLOCK):
            xb = x[lo : lo + TRACER_BLOCK]
            k = len(xb)
            u = _hash_into(xb, s[:k], t[:k]) * 2.0**-53
            keep = np.flatnonzero(u < np.minimum(1.0, m[lo : lo + k] * scale))
            xs.append(xb[keep])
            ms.append(m[lo + keep])
            us.append(u[keep])
        # thin what earlier chunks kept to the bound of the mass seen so far
        if len(xs) > 64:
            xs, ms, us = _thin(xs, ms, us, scale)
    if not seen > 0:
        raise ValueError("the shrinking-sphere centre needs gas with positive mass")
    x = np.concatenate(xs) if xs else np.zeros((0, 3))
    m = np.concatenate(ms) if ms else np.zeros(0)
    if n > sample:
        u = np.concatenate(us)
        p = np.minimum(1.0, m * (sample / seen))
        keep = u < p
        x, m = x[keep], m[keep] / p[keep]
    return shrink_tracers(x, m, shrink=shrink, stop_fraction=stop_fraction)


def _thin(xs, ms, us, scale):
    x, m, u = np.concatenate(xs), np.concatenate(ms), np.concatenate(us)
    keep = u < np.minimum(1.0, m * scale)
    return [x[keep]], [m[keep]], [u[keep]]


def sweep_half_mass_radius(chunks, center):
    """:func:`dcaf_extract.analysis.region.gas_half_mass_radius` (pc) of the gas in
    ``chunks`` about ``center``: each element's radius and mass kept (16 bytes)."""
    r, m = np.empty(chunks.n), np.empty(chunks.n)
    for start, gas in chunks:
        r[start : start + gas.n] = radii_about(gas.position, center)
        m[start : start + gas.n] = gas.mass
    return float(lagrangian_radii(r, m, [0.5])[0])
