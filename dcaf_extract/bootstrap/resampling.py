"""Resampling schemes of the bootstrap (docs/method.md sections 1.7.1-1.7.2), pure numpy.

Per snapshot, the sufficient statistics of the gas between the radii the parameters see
(:func:`bin_statistics`: counts, mass and mass-square sums, octant masses) and the draws
of a resample's bin masses from them (:func:`resample_bins`: ``"elements"`` for
particles drawn with probability 1/N, ``"mass"`` for AMR cells drawn by mass), widened
where the gas is clumpier than its elements (:func:`overdispersion`,
:func:`widen_inside_radii`); over the series, the circular block bootstrap of the
snapshots (:func:`block_weights`); the analysis region found from the stars, redrawn
about a centre that scatters as the series' track of centres says (:func:`center_scatter`,
:func:`region_radius_draws`). Units: pc, Msun.
"""

import numpy as np

__all__ = [
    "GAS_RESAMPLING",
    "N_SECTORS",
    "OVERDISPERSION_WINDOW",
    "bin_statistics",
    "enclosed_from_bins",
    "resample_bins",
    "octant_index",
    "overdispersion",
    "widen_inside_radii",
    "default_block_length",
    "block_weights",
    "REGION_CURVE_FACTORS",
    "center_scatter",
    "region_radius_draws",
]

#: Gas resampling rules: "auto" = "mass" for AMR cells whose mass is spread over their
#: size, "elements" for point masses (SPH particles).
GAS_RESAMPLING = ("auto", "elements", "mass")

_BLOCK = 1 << 20


def bin_statistics(
    r, mass, points, *, cell_size=None, enclosed=None, sectors=None, block=_BLOCK
):  # fmt: skip
    """Per-bin sufficient statistics of one snapshot's gas between sorted radii.

    The bins are [0, e_0], (e_0, e_1], ..., (e_last, inf) with e the sorted ``points``
    (an element at radius r counts towards M(<e) when r <= e, as in
    :func:`dcaf_extract.analysis.retention.enclosed_mass`).

    Parameters
    ----------
    r, mass : (n,) float
        Element radii (pc) and masses (Msun).
    points : (k,) float
        The radii (pc) whose enclosed masses the parameters use, in any order
        (duplicates and ``inf`` allowed).
    cell_size : (n,) float or None
        AMR cell sizes: the bin masses are those of cells spread over their size
        (``enclosed``, the spread enclosed masses at ``points``, must then be given);
        counts and mass squares are by cell centre.
    enclosed : (k,) float, optional
        Spread enclosed masses at ``points`` (with ``cell_size``).
    sectors : (n,) int, optional
        The octant of each element (:func:`octant_index`): the bins' masses are also kept
        per octant (``bin_sector_mass``, (k + 1, 8), by element centre), for
        :func:`overdispersion`.

    Returns
    -------
    dict of arrays: ``bin_order`` (argsort of ``points``), ``bin_edges`` (sorted points,
    pc), ``bin_count``, ``bin_mass`` (Msun), ``bin_mass2`` (Msun^2), ``bin_mass2_r2``
    (sum of m^2 r^2, Msun^2 pc^2, for :func:`center_scatter`), each per bin (k + 1),
    ``bin_spread`` (bool: cell masses spread over their size), and with
    ``sectors`` ``bin_sector_mass`` (Msun).
    """
    r = np.asarray(r, dtype=float)
    mass = np.asarray(mass, dtype=float)
    points = np.asarray(points, dtype=float).ravel()
    order = np.argsort(points, kind="stable")
    edges = points[order]
    nb = len(edges) + 1
    count = np.zeros(nb, dtype=np.int64)
    msum = np.zeros(nb)
    m2 = np.zeros(nb)
    m2r2 = np.zeros(nb)
    sector_mass = None if sectors is None else np.zeros(nb * N_SECTORS)
    for i in range(0, len(r), block):
        m = mass[i : i + block]
        j = np.searchsorted(edges, r[i : i + block], side="left")
        count += np.bincount(j, minlength=nb)
        msum += np.bincount(j, weights=m, minlength=nb)
        m2 += np.bincount(j, weights=m * m, minlength=nb)
        m2r2 += np.bincount(j, weights=(m * r[i : i + block]) ** 2, minlength=nb)
        if sectors is not None:
            js = j * N_SECTORS + np.asarray(sectors[i : i + block], dtype=np.int64)
            sector_mass += np.bincount(js, weights=m, minlength=nb * N_SECTORS)
    spread = cell_size is not None
    if spread:
        if enclosed is None:
            raise ValueError("bin_statistics with cell_size needs the spread enclosed masses")
        cum = np.asarray(enclosed, dtype=float).ravel()[order]
        cum = np.maximum.accumulate(np.clip(cum, 0.0, None))
        msum = np.diff(np.concatenate(([0.0], cum, [max(float(mass.sum()), cum[-1])])))
    out = {
        "bin_order": order,
        "bin_edges": edges,
        "bin_count": count,
        "bin_mass": msum,
        "bin_mass2": m2,
        "bin_mass2_r2": m2r2,
        "bin_spread": np.bool_(spread),
    }
    if sector_mass is not None:
        out["bin_sector_mass"] = sector_mass.reshape(nb, N_SECTORS)
    return out


def enclosed_from_bins(bin_mass, bin_order):
    """Enclosed masses at the original ``points`` from bin masses (..., k + 1) -> (..., k).

    For the unresampled point-mass bins this is exactly
    :func:`dcaf_extract.analysis.retention.enclosed_mass` at the points.
    """
    bin_mass = np.asarray(bin_mass, dtype=float)
    cum = np.cumsum(bin_mass, axis=-1)[..., :-1]
    out = np.empty_like(cum)
    out[..., np.asarray(bin_order)] = cum
    return out


def resample_bins(stats, n_resamples, rng, *, mode="auto"):
    """Bin masses (n_resamples, k + 1) of resampled gas (:mod:`dcaf_extract.bootstrap`, item 1).

    Parameters
    ----------
    stats : dict
        From :func:`bin_statistics` (``bin_count``, ``bin_mass``, ``bin_mass2``,
        ``bin_spread``).
    n_resamples : int
    rng : numpy.random.Generator
    mode : {"auto", "elements", "mass"}
    """
    if mode not in GAS_RESAMPLING:
        raise ValueError(f"gas resampling must be one of {GAS_RESAMPLING}, got {mode!r}")
    count = np.asarray(stats["bin_count"], dtype=np.int64)
    msum = np.clip(np.asarray(stats["bin_mass"], dtype=float), 0.0, None)
    m2 = np.asarray(stats["bin_mass2"], dtype=float)
    if mode == "auto":
        mode = "mass" if bool(stats.get("bin_spread", False)) else "elements"
    nb = len(msum)
    total = float(msum.sum())
    if total <= 0:
        return np.zeros((n_resamples, nb))
    if mode == "mass":
        q = float(m2.sum())
        n_draw = max(1, round(total * total / q)) if q > 0 else 1
        k = rng.multinomial(n_draw, msum / total, size=n_resamples)
        return k * (total / n_draw)
    n = int(count.sum())
    k = rng.multinomial(n, count / n, size=n_resamples)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, msum / count, 0.0)
        var = np.where(count > 0, m2 / count - mean * mean, 0.0)
    var = np.where(var > 1e-12 * mean * mean, var, 0.0)  # one mass: rounding, not spread
    spread = np.sqrt(k * var) * rng.standard_normal((n_resamples, nb))
    return np.clip(k * mean + spread, 0.0, None)


#: the angular sectors of the bins: the eight octants about the analysis centre
N_SECTORS = 8


def octant_index(position, center, *, block=_BLOCK):
    """The octant (0..7, int8) of each position (n, 3) about ``center`` (3,), pc."""
    position = np.asarray(position, dtype=float).reshape(-1, 3)
    c = np.asarray(center, dtype=float).reshape(3)
    out = np.empty(len(position), dtype=np.int8)
    for i in range(0, len(position), block):
        x = position[i : i + block]
        out[i : i + block] = (x[:, 0] > c[0]) + 2 * (x[:, 1] > c[1]) + 4 * (x[:, 2] > c[2])
    return out


#: snapshots on either side of a snapshot whose octants measure its clumpiness
OVERDISPERSION_WINDOW = 2


def overdispersion(bins, *, window=OVERDISPERSION_WINDOW):
    """Per snapshot and radius: the factor phi >= 1 by which the gas mass inside the
    radius varies more than its elements say, (n, k) at the sorted ``bin_edges``.

    The resampling keeps the number of elements, so what it varies inside a radius r is
    the share f = M / M_tot of the gas there. In each of the eight octants about the
    centre, the gas inside r measured against that octant's share of all the gas,
    D_o = (M_o - M / 8) - f (M_tot,o - M_tot / 8), scatters for independent elements of
    an isotropic cloud with T = sum_o D_o^2 = 7/8 ((1 - f)^2 Q + f^2 Q_out) on average
    (Q, Q_out = sum m^2 of the elements inside and outside r): the same sum as the
    variance of the resampled mass inside r. Clumps (turbulent density structure) make
    the scatter larger. phi_ri = sum_j T_rj / sum_j E_rj, E the expectation above, over
    the snapshots j within ``window`` of i (one snapshot's seven degrees of freedom are
    too few; clumpiness changes as the cloud contracts and expands), radii holding at
    least 16 elements, at least 1. Because the gas outside r counts with weight f^2,
    gas that is clumpy in the core and smooth outside does not widen the masses inside
    the outer radii, which vary little once most of the gas is inside (docs/method.md
    section 1.7.1). The masses inside the radii are what the fits use; clumps that
    straddle a radius make the masses of neighbouring bins vary together, which the
    enclosed masses' own scatter includes. A cloud that is not isotropic about the
    centre (a filament, an analysis centre off the cloud's) also gives phi > 1: its
    masses inside the radii depend on how its mass is spread in angle, and the
    intervals widen. An infinite radius (all the gas) gets 1.

    Parameters
    ----------
    bins : list of dict
        :func:`bin_statistics` of each snapshot, with sectors (``bin_sector_mass``);
        without them every phi is 1.
    window : int
        Neighbouring snapshots on either side pooled into each snapshot's phi.

    Returns
    -------
    (n, k) float
    """
    n, k = len(bins), len(bins[0]["bin_edges"])
    if any("bin_sector_mass" not in b for b in bins):
        return np.ones((n, k))
    t = np.zeros((n, k))
    e = np.zeros((n, k))
    for i, b in enumerate(bins):
        sector = np.asarray(b["bin_sector_mass"], dtype=float)
        mo = np.cumsum(sector, axis=0)[:-1]  # (k, 8) inside each radius
        mo_all = sector.sum(axis=0)  # (8,) all the gas
        m, m_all = mo.sum(axis=1), float(mo_all.sum())
        q_bins = np.asarray(b["bin_mass2"], dtype=float)
        q = np.cumsum(q_bins)[:-1]
        q_out = np.clip(float(q_bins.sum()) - q, 0.0, None)
        f = m / m_all if m_all > 0 else np.zeros(k)
        dev = (mo - m[:, None] / N_SECTORS) - f[:, None] * (mo_all - m_all / N_SECTORS)
        use = (np.cumsum(np.asarray(b["bin_count"]))[:-1] >= 2 * N_SECTORS) & np.isfinite(
            np.asarray(b["bin_edges"], dtype=float)
        )
        t[i] = np.where(use, np.sum(dev * dev, axis=1), 0.0)
        e[i] = np.where(use, (N_SECTORS - 1) / N_SECTORS * ((1 - f) ** 2 * q + f**2 * q_out), 0.0)
    # sums over the window of each snapshot
    ct = np.cumsum(np.vstack([np.zeros(k), t]), axis=0)
    ce = np.cumsum(np.vstack([np.zeros(k), e]), axis=0)
    lo = np.clip(np.arange(n) - window, 0, n)
    hi = np.clip(np.arange(n) + window + 1, 0, n)
    t_w, e_w = ct[hi] - ct[lo], ce[hi] - ce[lo]
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(e_w > 0, t_w / e_w, 1.0)
    return np.maximum(phi, 1.0)


def widen_inside_radii(dev, phi):
    """Bin deviations (B, n, k + 1) whose cumulative sums, the deviations of the masses
    inside the k sorted radii, are widened by sqrt(phi) (n, k); the total's deviation
    is kept (for equal masses it is none)."""
    cum = np.cumsum(dev, axis=-1)
    inside = cum[..., :-1] * np.sqrt(phi)
    zero = np.zeros((*dev.shape[:-1], 1))
    return np.diff(np.concatenate([zero, inside, cum[..., -1:]], axis=-1), axis=-1)


def default_block_length(n):
    """Block length of the bootstrap over n snapshots: round(n^(1/3)), at least 1."""
    return max(1, round(n ** (1.0 / 3.0))) if n > 0 else 1


def block_weights(n_items, block, n_resamples, rng):
    """Multiplicities (n_resamples, n_items) of a circular block bootstrap of a sequence.

    Each resample concatenates ceil(n / block) blocks of ``block`` consecutive items
    (indices modulo n) with uniformly drawn starts, cut to n items. ``block <= 0``:
    every item once (no resampling).
    """
    if n_items <= 0:
        return np.zeros((n_resamples, 0), dtype=np.int64)
    if block <= 0:
        return np.ones((n_resamples, n_items), dtype=np.int64)
    block = min(int(block), n_items)
    n_blocks = -(-n_items // block)
    starts = rng.integers(0, n_items, size=(n_resamples, n_blocks))
    idx = (starts[:, :, None] + np.arange(block)) % n_items
    idx = idx.reshape(n_resamples, -1)[:, :n_items]
    flat = (idx + n_items * np.arange(n_resamples)[:, None]).ravel()
    return np.bincount(flat, minlength=n_resamples * n_items).reshape(n_resamples, n_items)


# --------------------------------------------------------------------- the region

#: Radii, in units of the analysis region's radius, inside which the onset snapshot's
#: analysis also counts the gas (besides the region radius itself), so that a resample
#: whose region radius differs from the data's finds its gas at t0 by interpolation:
#: 16 radii from 0.75 to 4/3 of the region radius, spaced by 3.7%.
REGION_CURVE_FACTORS = tuple(float(0.75 * (16.0 / 9.0) ** (j / 16.0)) for j in range(17) if j != 8)


def center_scatter(bins, phi):
    """Per snapshot, the scatter (pc, per axis) of the analysis centre found on its gas.

    The shrinking sphere (docs/method.md section 1.2.1) ends on the centre of mass of
    the gas inside a sphere holding about half of it. For independent elements that
    centre scatters per axis with s^2 = sum m^2 x^2 / M^2 = sum m^2 r^2 / (3 M^2) over
    the elements inside (isotropic about the centre); gas clumpier than its elements
    scatters it by phi times more in variance, phi the clumpiness of the share of the
    gas inside that radius (:func:`overdispersion`: clumps of c elements make both c
    times larger). Taken at the radius among the bins' points whose enclosed mass is
    nearest half the snapshot's gas (and holds at least 16 elements).

    Parameters
    ----------
    bins : list of dict
        :func:`bin_statistics` of each snapshot, with ``bin_mass2_r2``.
    phi : (n, k) float
        :func:`overdispersion` at the sorted points (ones: independent elements).

    Returns
    -------
    (n,) float; zeros where the statistics lack ``bin_mass2_r2``.
    """
    out = np.zeros(len(bins))
    for i, b in enumerate(bins):
        if "bin_mass2_r2" not in b:
            continue
        mass = np.asarray(b["bin_mass"], dtype=float)
        m_in = np.cumsum(mass)[:-1]
        s_in = np.cumsum(np.asarray(b["bin_mass2_r2"], dtype=float))[:-1]
        n_in = np.cumsum(np.asarray(b["bin_count"]))[:-1]
        use = np.isfinite(np.asarray(b["bin_edges"], dtype=float)) & (n_in >= 2 * N_SECTORS)
        total = float(mass.sum())
        if not use.any() or total <= 0:
            continue
        k = int(np.argmin(np.where(use, np.abs(m_in / total - 0.5), np.inf)))
        out[i] = np.sqrt(float(phi[i, k]) * s_in[k] / (3.0 * m_in[k] ** 2))
    return out


def _mass_radius_rows(d, mass, fraction):
    """Per row of distances ``d`` (R, N): the radius holding ``fraction`` of ``mass``
    (N,), as :func:`dcaf_extract.analysis.retention.lagrangian_radii` (linear in the cumulative
    mass from 0 at r = 0)."""
    order = np.argsort(d, axis=1)
    rs = np.take_along_axis(d, order, axis=1)
    cum = np.cumsum(mass[order], axis=1)
    target = fraction * cum[:, -1]
    out = np.empty(len(d))
    for k in range(len(d)):
        out[k] = np.interp(
            target[k], np.concatenate(([0.0], cum[k])), np.concatenate(([0.0], rs[k]))
        )
    return out


def region_radius_draws(positions, masses, offsets, *, fraction, chunk=32):
    """The region radius of each resample: the largest over the snapshots of the radius
    holding ``fraction`` of the stellar mass present, about a displaced centre.

    Parameters
    ----------
    positions : list of (N_i, 3) float
        Each snapshot's stars relative to its analysis centre, pc (empty: no stars).
    masses : list of (N_i,) float
        Their masses, Msun.
    offsets : (B, n, 3) float
        Each resample's displacement of each snapshot's centre, pc (zeros: the data's
        region radius, as :func:`dcaf_extract.analysis.region.region_radius` of the
        :func:`dcaf_extract.analysis.region.stellar_mass_radius` of each snapshot).
    fraction : float

    Returns
    -------
    (B,) float
        NaN where no snapshot holds stars.

    Moving the centre by delta moves every distance, hence the mass radius, by at most
    |delta|: only the snapshots that can hold a resample's largest radius are computed.
    """
    off = np.asarray(offsets, dtype=float)
    n_b, n = off.shape[:2]
    if len(positions) != n or len(masses) != n:
        raise ValueError(f"region radius draws: {len(positions)} star sets for {n} snapshots")
    base = np.full(n, np.nan)
    sets = []
    for i, (x, m) in enumerate(zip(positions, masses, strict=True)):
        x = np.asarray(x, dtype=float).reshape(-1, 3)
        m = np.asarray(m, dtype=float)
        sets.append((x, m))
        if len(m) and np.sum(m) > 0:
            base[i] = _mass_radius_rows(np.linalg.norm(x, axis=1)[None, :], m, fraction)[0]
    have = np.isfinite(base)
    out = np.full(n_b, np.nan)
    if not have.any():
        return out
    shift = np.linalg.norm(off, axis=2)  # (B, n)
    floor = np.max(np.where(have, base[None, :] - shift, -np.inf), axis=1)  # (B,)
    best = np.full(n_b, -np.inf)
    for i in np.flatnonzero(have):
        rows = np.flatnonzero(base[i] + shift[:, i] >= floor)
        if len(rows):
            x, m = sets[i]
            got = _displaced_mass_radius(x, m, off[rows, i], base[i], fraction, chunk)
            best[rows] = np.maximum(best[rows], got)
    out[:] = best
    return out


def _displaced_mass_radius(x, m, offsets, r_data, fraction, chunk):
    """The ``fraction`` mass radius of stars ``x`` (N, 3), masses ``m``, about each of
    ``offsets`` (R, 3), whose radius about the origin is ``r_data``.

    A displacement by at most D moves the radius by at most D: the stars further than
    3 D inside it are inside it about every displaced centre and count by their mass
    alone, the stars further than 3 D outside it never count, and only the others are
    sorted (all of them where the crossing would fall below the first of those).
    """
    r = np.linalg.norm(x, axis=1)
    reach = 3.0 * float(np.max(np.linalg.norm(offsets, axis=1)))
    inner = r < r_data - reach
    near = ~inner & (r <= r_data + reach)
    target = fraction * float(np.sum(m))
    m_inner = float(np.sum(m[inner]))
    xs, ms = x[near], m[near]
    out = np.empty(len(offsets))
    for start in range(0, len(offsets), chunk):
        sl = slice(start, start + chunk)
        d = np.linalg.norm(xs[None, :, :] - offsets[sl][:, None, :], axis=2)
        order = np.argsort(d, axis=1)
        rs = np.take_along_axis(d, order, axis=1)
        cum = m_inner + np.cumsum(ms[order], axis=1)
        for k in range(len(d)):
            j = int(np.searchsorted(cum[k], target, side="left"))
            if j == 0 or j >= len(cum[k]):  # the crossing is not between two near stars
                full = np.linalg.norm(x - offsets[sl][k], axis=1)[None, :]
                out[start + k] = _mass_radius_rows(full, m, fraction)[0]
            else:
                out[start + k] = np.interp(target, cum[k, j - 1 : j + 1], rs[k, j - 1 : j + 1])
    return out
