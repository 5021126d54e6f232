"""Equal-volume radial shells and their statistics (docs/method.md section 1.1), pure numpy.

Shell edges satisfy r_k^3 linear in k from 0 to the region radius, so every
shell has the same volume. Per shell this module computes the mean density
(shell mass / shell volume) and the distribution (min, 25th, 50th, 75th
percentile, max) of a per-element quantity such as the local gas density or
the stored gravitational potential; and it fits the one additive constant by
which a measured potential may differ from a model.

Units: radii pc, masses Msun, densities Msun / pc^3, potentials (km/s)^2.
"""

from dataclasses import dataclass

import numpy as np

__all__ = [
    "DEFAULT_N_SHELLS",
    "PERCENTILES",
    "ShellStatistics",
    "equal_volume_edges",
    "shell_volumes",
    "shell_index",
    "shell_mass_density",
    "shell_statistics",
    "shell_rms_radius",
    "potential_offset",
    "RadialProfile",
    "radial_profile",
]

#: Default number of equal-volume shells inside the analysis region.
DEFAULT_N_SHELLS = 20

#: Percentiles (in %) reported per shell: min, quartiles, median, max.
PERCENTILES = (0.0, 25.0, 50.0, 75.0, 100.0)


def equal_volume_edges(r_max, n_shells=DEFAULT_N_SHELLS):
    """Shell edges r_k = r_max (k / n)^(1/3), k = 0..n (pc), so all shells have equal volume.

    Parameters
    ----------
    r_max : float
        Outer radius (pc), > 0.
    n_shells : int
        Number of shells, >= 1.

    Returns
    -------
    (n_shells + 1,) float array, pc, starting at 0 and ending at ``r_max``.
    """
    if not np.isfinite(r_max) or r_max <= 0:
        raise ValueError(f"shell outer radius r_max must be positive and finite, got {r_max!r}")
    if int(n_shells) != n_shells or n_shells < 1:
        raise ValueError(f"n_shells must be a positive integer, got {n_shells!r}")
    k = np.arange(int(n_shells) + 1, dtype=float)
    edges = r_max * np.cbrt(k / n_shells)
    edges[-1] = r_max
    return edges


def shell_volumes(edges):
    """Volumes (pc^3) of the shells between consecutive ``edges``."""
    edges = np.asarray(edges, dtype=float)
    return 4.0 / 3.0 * np.pi * np.diff(edges**3)


def shell_index(r, edges):
    """Shell of each radius: k with edges[k] <= r < edges[k+1]; -1 outside [0, edges[-1])."""
    r = np.asarray(r, dtype=float)
    k = np.searchsorted(edges, r, side="right") - 1
    n = len(edges) - 1
    k[(k >= n) | (r < edges[0])] = -1
    return k


def shell_mass_density(r, mass, edges):
    """Mean density per shell (Msun / pc^3): the mass inside the shell over its volume.

    Parameters
    ----------
    r : (n,) float
        Radii of the elements about the centre, pc.
    mass : (n,) float
        Element masses, Msun.
    edges : (m + 1,) float
        Shell edges, pc.

    Returns
    -------
    density : (m,) float, Msun / pc^3
    shell_mass : (m,) float, Msun
    """
    k = shell_index(r, edges)
    inside = k >= 0
    n = len(edges) - 1
    # float even without elements (numpy's bincount of nothing is int64, weights or not)
    shell_mass = np.bincount(
        k[inside], weights=np.asarray(mass, float)[inside], minlength=n
    ).astype(np.float64, copy=False)
    return shell_mass / shell_volumes(edges), shell_mass


def shell_rms_radius(r, mass, edges):
    """Mass-weighted root-mean-square radius per shell (pc); the shell midpoint if empty.

    A model potential phi(r^2) averaged over a shell equals phi at this radius to
    second order in the spread of r^2 inside the shell.
    """
    r = np.asarray(r, dtype=float)
    mass = np.asarray(mass, dtype=float)
    k = shell_index(r, edges)
    inside = k >= 0
    n = len(edges) - 1
    m = np.bincount(k[inside], weights=mass[inside], minlength=n)
    mr2 = np.bincount(k[inside], weights=(mass * r * r)[inside], minlength=n)
    mid = np.cbrt(0.5 * (edges[:-1] ** 3 + edges[1:] ** 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt(mr2 / m)
    return np.where(m > 0, rms, mid)


@dataclass(frozen=True)
class ShellStatistics:
    """Distribution of a per-element quantity in each shell.

    Attributes
    ----------
    count : (m,) int
        Elements per shell.
    mean : (m,) float
        Weighted mean per shell (weights given to :func:`shell_statistics`); NaN if empty.
    percentiles : (len(PERCENTILES), m) float
        Min, 25th, 50th, 75th percentile and max per shell (unweighted, over
        elements, linear interpolation); NaN where a shell is empty.
    """

    count: np.ndarray
    mean: np.ndarray
    percentiles: np.ndarray


def shell_statistics(r, values, edges, *, weights=None, percentiles=PERCENTILES):
    """Per-shell count, weighted mean and percentiles of ``values``.

    One sort of all elements by (shell, value); the percentiles are then read
    off the sorted array with numpy's default linear interpolation, without a
    Python loop over shells.

    Parameters
    ----------
    r : (n,) float
        Radii, pc.
    values : (n,) float
        The quantity (e.g. local density Msun/pc^3, potential (km/s)^2).
    edges : (m + 1,) float
        Shell edges, pc.
    weights : (n,) float or None
        Weights of the mean (e.g. element masses); None = unweighted.
    percentiles : sequence of float
        Percentiles in % (default min, quartiles, median, max).
    """
    r = np.asarray(r, dtype=float)
    values = np.asarray(values, dtype=float)
    n_shells = len(edges) - 1
    k = shell_index(r, edges)
    inside = k >= 0
    k_in = k[inside]
    v_in = values[inside]
    w_in = np.ones_like(v_in) if weights is None else np.asarray(weights, float)[inside]
    count = np.bincount(k_in, minlength=n_shells)
    wsum = np.bincount(k_in, weights=w_in, minlength=n_shells)
    wv = np.bincount(k_in, weights=w_in * v_in, minlength=n_shells)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(wsum > 0, wv / wsum, np.nan)
    order = np.lexsort((v_in, k_in))
    v_sorted = v_in[order]
    start = np.concatenate(([0], np.cumsum(count)[:-1]))
    q = np.asarray(percentiles, dtype=float)[:, None] / 100.0
    pos = start[None, :] + q * np.maximum(count - 1, 0)[None, :]
    lo = np.floor(pos).astype(np.int64)
    hi = np.minimum(lo + 1, start + np.maximum(count - 1, 0))
    if len(v_sorted):
        lo_c = np.clip(lo, 0, len(v_sorted) - 1)
        hi_c = np.clip(hi, 0, len(v_sorted) - 1)
        pct = v_sorted[lo_c] + (v_sorted[hi_c] - v_sorted[lo_c]) * (pos - lo)
    else:
        pct = np.zeros(pos.shape)
    pct = np.where(count[None, :] > 0, pct, np.nan)
    return ShellStatistics(count=count, mean=mean, percentiles=pct)


def potential_offset(measured, model, *, weights=None):
    """The additive constant C minimising sum w (measured - (model + C))^2.

    Returns ``(C, rms)`` with rms the weighted root-mean-square residual after
    the shift, in the units of the inputs ((km/s)^2). Non-finite entries
    (empty shells) are ignored.
    """
    measured = np.asarray(measured, dtype=float)
    model = np.asarray(model, dtype=float)
    w = np.ones_like(measured) if weights is None else np.asarray(weights, dtype=float)
    ok = np.isfinite(measured) & np.isfinite(model) & (w > 0)
    if not np.any(ok):
        return np.nan, np.nan
    d = measured[ok] - model[ok]
    c = float(np.sum(w[ok] * d) / np.sum(w[ok]))
    rms = float(np.sqrt(np.sum(w[ok] * (d - c) ** 2) / np.sum(w[ok])))
    return c, rms


@dataclass(frozen=True)
class RadialProfile:
    """Everything :func:`radial_profile` measures in each shell.

    Attributes
    ----------
    count : (m,) int
    shell_mass : (m,) float, Msun
    mean_density : (m,) float, Msun / pc^3 (shell mass / shell volume)
    rms_radius : (m,) float, pc (mass weighted; the shell midpoint when empty)
    means : dict of name -> (m,) float
        Mass-weighted shell means of each quantity (NaN where empty).
    percentiles : dict of name -> (len(PERCENTILES), m) float
        Element percentiles of each quantity given with ``percentile=True``.
    """

    count: np.ndarray
    shell_mass: np.ndarray
    mean_density: np.ndarray
    rms_radius: np.ndarray
    means: dict
    percentiles: dict


def radial_profile(
    r,
    mass,
    edges,
    values=None,
    *,
    mean_of=None,
    percentile_of=None,
    percentiles=PERCENTILES,
    functions=None,
    bins=None,
):
    """All shell statistics of one snapshot from one search of the radii.

    The elements' shells come from a :class:`dcaf_extract.analysis.radial_bins.RadialBins` (pass
    ``bins`` to reuse one that also serves enclosed masses); masses, mass-weighted means
    and rms radii are per-shell sums (``np.bincount`` block by block, no full-size
    temporary); the percentiles of a quantity need one stable radix argsort of the
    small-integer shell index (shared by all quantities) and a sort inside each shell.
    Same results as :func:`shell_mass_density`, :func:`shell_statistics` (with mass
    weights) and :func:`shell_rms_radius` (the percentiles exactly, the sums to
    rounding), at a fraction of the cost and memory for 10^6 elements.

    Parameters
    ----------
    r, mass : (n,) float
        Radii (pc) and masses (Msun).
    edges : (m + 1,) float
        Shell edges, pc.
    values : dict of name -> (n,) float, optional
        Per-element quantities.
    mean_of : iterable of str, optional
        Names in ``values`` whose mass-weighted shell means are wanted (default: all).
    percentile_of : iterable of str, optional
        Names in ``values`` whose per-shell percentiles are wanted (default: all).
    percentiles : sequence of float
        Percentiles in %.
    functions : dict of name -> callable, optional
        Quantities given as functions of radius (``f(r_block) -> array``), evaluated
        block by block: their mass-weighted shell means go into ``means`` without a
        full-size array (e.g. a model potential).
    bins : RadialBins, optional
        The elements' places among ``edges`` (built from ``r`` if not given).
    """
    from dcaf_extract.analysis.radial_bins import RadialBins

    values = values or {}
    mass = np.asarray(mass, dtype=float)
    edges = np.asarray(edges, dtype=float)
    if bins is None:
        bins = RadialBins(r, edges)
    elif not np.array_equal(bins.edges, edges):
        raise ValueError("radial_profile: bins were built for other shell edges")
    r = bins.r
    count = bins.shell_count
    nonempty = count > 0
    shell_mass = bins.shells(bins.bin_sum(mass))

    def shell_mean(*factors, of_r=None):
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(
                nonempty, bins.shells(bins.bin_sum(mass, *factors, of_r=of_r)) / shell_mass, np.nan
            )

    mid = np.cbrt(0.5 * (edges[:-1] ** 3 + edges[1:] ** 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.where(
            nonempty & (shell_mass > 0),
            np.sqrt(bins.shells(bins.bin_sum(mass, r, r)) / shell_mass),
            mid,
        )
    means = {name: shell_mean(values[name]) for name in (values if mean_of is None else mean_of)}
    pct = {
        name: bins.shell_percentiles(values[name], percentiles)
        for name in (values if percentile_of is None else percentile_of)
    }
    for name, fn in (functions or {}).items():
        means[name] = shell_mean(of_r=fn)
    return RadialProfile(
        count=count,
        shell_mass=shell_mass,
        mean_density=shell_mass / shell_volumes(edges),
        rms_radius=rms,
        means=means,
        percentiles=pct,
    )
