"""The analysis region of docs/method.md section 1: a sphere about the analysis centre.

Default radius: the largest, over the whole series, of the radius holding
``DEFAULT_REGION_FRACTION`` (90%) of the stellar mass present in a snapshot,
about the centre of that snapshot. The centre (docs/method.md section 1.2.1) is, by
default (``"auto"``), found in every snapshot by a shrinking sphere on the gas
(:func:`shrinking_sphere_center`); ``"domain"`` takes ``snapshot.center`` (the domain
centre unless the user gave one when opening the series), and three numbers a fixed
point. Units pc, Msun.
"""

import numpy as np

from dcaf_extract.analysis.retention import lagrangian_radii, radii_about
from dcaf_extract.models import plummer

__all__ = [
    "CENTER_MODES",
    "DEFAULT_CENTER",
    "DEFAULT_REGION_FRACTION",
    "DEFAULT_SHRINK_FACTOR",
    "DEFAULT_SHRINK_STOP",
    "OFFSET_WARNING_FRACTION",
    "CenterOffsetWarning",
    "analysis_center",
    "center_offset",
    "center_offset_text",
    "check_center",
    "gas_half_mass_radius",
    "shrinking_sphere_center",
    "shrink_tracers",
    "stellar_mass_radius",
    "region_radius",
    "tracers",
]

#: Stellar mass fraction the region must hold at all times (docs/method.md section 1).
DEFAULT_REGION_FRACTION = 0.9
#: The ways of choosing the analysis centre other than a fixed point.
CENTER_MODES = ("auto", "domain")
#: Default analysis centre: found in every snapshot (docs/method.md section 1.2.1).
DEFAULT_CENTER = "auto"
#: Shrinking sphere: each step keeps this fraction of the previous radius.
DEFAULT_SHRINK_FACTOR = 0.7
#: Shrinking sphere: stop before the sphere holds less than this fraction of the gas mass
#: (the centre of the cloud's inner half, not of its densest clump: docs/benchmarks.md).
DEFAULT_SHRINK_STOP = 0.5
#: Above this many elements the shrinking sphere works on about this many, each
#: element kept with a probability proportional to its mass: the 10 000 it ends with
#: fix the centre to 1% of the last radius, well below the clumps' effect
#: (docs/benchmarks.md).
SHRINK_SAMPLE = 20_000
#: Elements hashed at a time when drawing the tracers: a block's temporaries stay in
#: the CPU's cache, 2.3x faster than whole 10^6-element arrays (docs/benchmarks.md).
TRACER_BLOCK = 1 << 15
#: ``dcaf-extract run`` warns when its centre is further than this many R_pl0 from the
#: gas centre at t0, and ``dcaf-extract info`` when the domain centre is.
OFFSET_WARNING_FRACTION = 0.1


class CenterOffsetWarning(UserWarning):
    """The analysis centre is far from the centre of the gas (results may be wrong)."""


def check_center(center):
    """``center`` as given to the extraction: "auto", "domain" or a (3,) float array (pc).

    None means "domain" (the centre the snapshot reports).
    """
    if center is None:
        return "domain"
    if isinstance(center, str):
        if center not in CENTER_MODES:
            raise ValueError(
                f"center must be 'auto', 'domain' or three numbers in pc, got {center!r}"
            )
        return center
    c = np.asarray(center, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"the analysis centre must be three finite numbers (pc), got {center!r}")
    return c


#: the constants of :func:`position_hash`
_HASH_WEIGHTS = (np.float64(0.7548776662466927), np.float64(0.5698402909980532))
_HASH_MULTIPLIERS = (np.uint64(0x9E3779B97F4A7C15), np.uint64(0xBF58476D1CE4E5B9))


def _hash_into(x, s, t):
    """:func:`position_hash` of the (k, 3) positions ``x`` (float64) in place: ``s`` and
    ``t`` are (k,) float64 work arrays; returns ``s`` viewed as the (k,) uint64 53-bit
    hashes (the hash in [0, 1) is that times 2^-53)."""
    a, b = _HASH_WEIGHTS
    np.multiply(x[:, 0], a, out=s)
    np.multiply(x[:, 1], b, out=t)
    s += t
    s += x[:, 2]
    # one float64 per element from its three coordinates (IEEE arithmetic, the same bits
    # on every machine), then a multiply-xorshift-multiply mix of those bits
    h = s.view(np.uint64)
    h *= _HASH_MULTIPLIERS[0]
    u = t.view(np.uint64)
    np.right_shift(h, np.uint64(32), out=u)
    h ^= u
    h *= _HASH_MULTIPLIERS[1]
    h >>= np.uint64(11)
    return h


def position_hash(position):
    """A number in [0, 1) per element, a deterministic hash of its position's bits.

    Independent of the order of the elements (and of the process): a stand-in for a
    seeded uniform draw that a reordered copy of the same gas draws alike.

    Parameters
    ----------
    position : (n, 3) float
    """
    x = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    s, t = np.empty(len(x)), np.empty(len(x))
    return _hash_into(x, s, t) * 2.0**-53


def tracers(position, mass, sample):
    """About ``sample`` tracers of the gas: element i kept with probability
    p_i = min(1, sample m_i / M), decided by :func:`position_hash`, weighted m_i / p_i.

    The hashes are made a block at a time in two preallocated work arrays (one pass of
    a few in-place operations over the positions, in the CPU's cache); where every
    element has the same mass (SPH particles) p is one number.

    Parameters
    ----------
    position : (n, 3) float, pc
    mass : (n,) float, Msun
    sample : int

    Returns
    -------
    index : (k,) int
        The kept elements, in increasing order.
    weight : (k,) float
        Their weights m_i / p_i, Msun.
    """
    x = np.asarray(position, dtype=float).reshape(-1, 3)
    m = np.asarray(mass, dtype=float)
    scale = float(sample) / float(np.sum(m))
    equal = len(m) > 0 and float(m.min()) == float(m.max())
    s, t = np.empty(min(TRACER_BLOCK, len(m))), np.empty(min(TRACER_BLOCK, len(m)))
    index, weight = [], []
    for lo in range(0, len(m), TRACER_BLOCK):
        xb = x[lo : lo + TRACER_BLOCK]
        k = len(xb)
        u = _hash_into(xb, s[:k], t[:k]) * 2.0**-53
        if equal:  # one probability for all: no per-element array
            p = min(1.0, float(m[0]) * scale)
            keep = np.flatnonzero(u < p)
            weight.append(np.full(len(keep), float(m[0]) / p))
        else:
            p = np.minimum(1.0, m[lo : lo + k] * scale)
            keep = np.flatnonzero(u < p)
            weight.append(m[lo + keep] / p[keep])
        index.append(keep + lo)
    if not index:
        return np.zeros(0, dtype=np.intp), np.zeros(0)
    return np.concatenate(index), np.concatenate(weight)


def shrinking_sphere_center(
    position,
    mass,
    *,
    shrink=DEFAULT_SHRINK_FACTOR,
    stop_fraction=DEFAULT_SHRINK_STOP,
    sample=SHRINK_SAMPLE,
):
    """Centre (3,) pc of the gas by a shrinking sphere (Power et al. 2003).

    Start from the centre of mass of all elements and the sphere about it that holds
    them all; repeatedly shrink the radius by ``shrink`` and move the centre to the
    centre of mass of the elements inside, until the next sphere would hold less than
    ``stop_fraction`` of the gas mass. Above ``sample`` elements the steps use about
    that many tracers: element i is kept with probability p_i = min(1, sample m_i / M)
    and counts m_i / p_i (Horvitz-Thompson), so AMR cells of very different masses
    become near equal-mass tracers of the gas (drawn uniformly and weighted by mass, a
    few heavy cells make the centre wander by 0.3 R_pl0; an even stride through a
    grid's cells would pick the same cell of every block). Whether an element is kept
    is decided by a hash of its own position (:func:`position_hash`), not by its
    place in the arrays: the same gas gives the same centre in any order, from any
    reader, every time. Stopping at half the mass (not at a few
    elements, as for a halo's density peak) keeps the centre on the cloud rather than on
    its densest clump, and a uniform ambient medium inside the sphere does not move it.

    Parameters
    ----------
    position : (n, 3) float, pc
    mass : (n,) float, Msun
    shrink : float in (0, 1)
    stop_fraction : float in (0, 1)
    sample : int
    """
    x = np.asarray(position, dtype=float).reshape(-1, 3)
    m = np.asarray(mass, dtype=float)
    if len(m) == 0 or not np.sum(m) > 0:
        raise ValueError("the shrinking-sphere centre needs gas with positive mass")
    if not (0 < shrink < 1 and 0 < stop_fraction < 1):
        raise ValueError(
            f"shrink and stop_fraction must lie in (0, 1), got {shrink}, {stop_fraction}"
        )
    if len(m) > sample:
        keep, ms = tracers(x, m, sample)
        xs = x[keep]
    else:
        xs, ms = x, m
    return shrink_tracers(xs, ms, shrink=shrink, stop_fraction=stop_fraction)


def shrink_tracers(xs, ms, *, shrink=DEFAULT_SHRINK_FACTOR, stop_fraction=DEFAULT_SHRINK_STOP):
    """The shrinking sphere of :func:`shrinking_sphere_center` on given tracers: positions
    ``xs`` (k, 3) pc and weights ``ms`` (k,) Msun; returns the centre (3,) pc."""
    xs = np.asarray(xs, dtype=float).reshape(-1, 3)
    ms = np.asarray(ms, dtype=float)
    total = float(ms.sum())
    c = (ms @ xs) / total
    r = float(np.sqrt(np.max(np.einsum("ij,ij->i", xs - c, xs - c))))
    while True:
        d = xs - c
        inside = np.einsum("ij,ij->i", d, d) < (shrink * r) ** 2
        m_in = float(ms[inside].sum())
        if m_in < stop_fraction * total or inside.sum() < 2:
            break
        r *= shrink
        xs, ms = xs[inside], ms[inside]
        c = (ms @ xs) / m_in
    return c


def analysis_center(snapshot, center=None, **shrink):
    """The centre (3,) pc of one snapshot.

    ``center`` "auto": the shrinking-sphere centre of its gas (``shrink`` options of
    :func:`shrinking_sphere_center`); "domain" or None: ``snapshot.center``; three
    numbers: that point.
    """
    spec = check_center(center)
    if isinstance(spec, str) and spec == "auto":
        try:
            return shrinking_sphere_center(snapshot.gas.position, snapshot.gas.mass, **shrink)
        except ValueError as err:
            raise ValueError(f"{snapshot.path}: {err}") from None
    c = np.asarray(snapshot.center if isinstance(spec, str) else spec, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"{snapshot.path}: the domain centre is not three finite numbers: {c}")
    return c


def center_offset(snapshot, **shrink):
    """Where the gas of ``snapshot`` is centred, against its domain centre.

    Returns
    -------
    dict
        ``domain_center_pc``, ``gas_center_pc`` (shrinking sphere), ``offset_pc`` (their
        distance), ``gas_half_mass_radius_pc`` (about the gas centre), ``R_pl_estimate_pc``
        (the Plummer radius of that half-mass radius: an estimate of the R_pl0 that
        ``dcaf-extract run`` fits, without the fit), ``offset_over_R_pl`` and ``warn``
        (the offset exceeds ``OFFSET_WARNING_FRACTION`` of that estimate).
    """
    gas_c = analysis_center(snapshot, "auto", **shrink)
    dom = np.asarray(snapshot.center, dtype=float)
    half = gas_half_mass_radius(snapshot.gas.position, snapshot.gas.mass, gas_c)
    offset = float(np.linalg.norm(gas_c - dom))
    r_pl = half / plummer.HALF_MASS_OVER_SCALE
    return {
        "domain_center_pc": dom.tolist(),
        "gas_center_pc": gas_c.tolist(),
        "offset_pc": offset,
        "gas_half_mass_radius_pc": half,
        "R_pl_estimate_pc": r_pl,
        "offset_over_R_pl": offset / r_pl,
        "warn": bool(offset > OFFSET_WARNING_FRACTION * r_pl),
    }


def gas_half_mass_radius(position, mass, center):
    """Radius (pc) about ``center`` (3,) pc holding half the gas mass."""
    r = radii_about(position, center)
    return float(lagrangian_radii(r, np.asarray(mass, dtype=float), [0.5])[0])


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


def center_offset_text(offset):
    """The lines for ``dcaf-extract info`` from :func:`center_offset` (None: no stars):
    the gas centre and its offset, and a warning line when :func:`center_offset` warns."""
    if offset is None:
        return "gas centre at t0: - (no snapshot holds a star)"
    c = ", ".join(f"{x:.6g}" for x in offset["gas_center_pc"])
    d, r_pl = offset["offset_pc"], offset["R_pl_estimate_pc"]
    text = (
        f"gas centre at t0 (shrinking sphere): {c} pc, {d:.4g} pc from the domain centre "
        f"({d / r_pl:.2g} R_pl0, with R_pl0 ~ {r_pl:.4g} pc from the gas half-mass radius)"
    )
    if offset["warn"]:
        text += (
            f"\nwarning: the gas centre lies more than {OFFSET_WARNING_FRACTION:g} R_pl0 from "
            "the domain centre: measured about the domain centre (--center domain) the "
            "profiles, retention and birth radii would be wrong; `dcaf-extract run` finds "
            "the centre in every snapshot by default (--center auto)"
        )
    return text
