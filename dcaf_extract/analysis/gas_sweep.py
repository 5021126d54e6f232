"""The per-snapshot gas work on a snapshot read in bounded chunks (docs/method.md
section 1.11): the results of :func:`dcaf_extract.analysis.per_snapshot.gas_arrays`
with :func:`~dcaf_extract.analysis.per_snapshot.analyse_gas_arrays`, of
:func:`~dcaf_extract.analysis.per_snapshot.onset_from_arrays` and of the
shrinking-sphere centre, to rounding, from chunks of the gas rather than its whole
arrays.

``chunks`` is any re-iterable of ``(first row, GasData)`` (for example
:class:`dcaf_extract.formats.gadget_chunks.GasChunks`); every sweep reads it again.

- the centre on the chunks: :mod:`dcaf_extract.analysis.center_sweep`;
- :func:`sweep_gas`: two sweeps. The first sums everything that is a sum over elements
  (enclosed and shell masses, the bootstrap's bin statistics, shell means, the flow
  through the retention spheres split as sum m (x.v)/r minus V . sum m x / r so that
  the spheres' velocity V may come later, a histogram of the radii) and keeps the
  shell index, density and potential of the elements inside the shells (16 bytes an
  element) for the percentiles; the second, once the per-snapshot Plummer radius is
  fitted, adds the shell means of the unit Plummer potential and finds the median
  radius (for V) among the elements of the one histogram bin that holds it.
- :func:`sweep_onset`: one sweep keeping each element's radius, mass and density (and
  cell size), then the whole-array onset.

Memory: the chunks' arrays and their temporaries, plus the kept columns above;
nothing else grows with the snapshot. Units: pc, Msun, km/s, (km/s)^2, Myr.
"""

import functools

import numpy as np

from dcaf_extract.analysis.per_snapshot import (
    DEFAULT_FLOW_SHELL_WIDTH,
    _unit_plummer_potential,
    inflow_from_sums,
    inflow_shell_edges,
    onset_from_arrays,
)
from dcaf_extract.analysis.radial_bins import (
    Locator,
    RadialBins,
    linear_percentiles,
    spread_enclosed,
)
from dcaf_extract.analysis.retention import radii_about
from dcaf_extract.analysis.shells import PERCENTILES, shell_volumes
from dcaf_extract.bootstrap.resampling import N_SECTORS, octant_index
from dcaf_extract.constants import G_PC_KMS2_PER_MSUN
from dcaf_extract.fits.gasfit import fit_retention_snapshot

__all__ = [
    "KEPT_BYTES_PER_ELEMENT",
    "ONSET_BYTES_PER_ELEMENT",
    "sweep_gas",
    "sweep_onset",
]

#: Bytes :func:`sweep_gas` keeps per element inside the shells for the shells'
#: percentiles: their density and potential in float64, by shell, 16 bytes, and what
#: the allocator and the last step add (measured 18-20 at 10^7-5x10^7 particles:
#: docs/benchmarks.md).
KEPT_BYTES_PER_ELEMENT = 20
#: Bytes per element :func:`sweep_onset` keeps and sorts: radius, mass and density
#: (24), the sort's index and one array's sorted copy (16), and the onset's cumulative
#: mass (docs/benchmarks.md).
ONSET_BYTES_PER_ELEMENT = 48

#: The radius histogram that finds the median radius: r's float64 bits shifted right
#: by this many (1 + 11 exponent + 6 mantissa bits: 2^18 bins 1.6% wide).
_KEY_SHIFT = np.uint64(46)
_N_KEYS = 1 << 18


def _cells(gas, spread):
    """The cells' sizes (pc) when masses are spread, as ``per_snapshot.cell_sizes``."""
    if not spread:
        return None
    if gas.smoothing_length is not None:
        return np.asarray(gas.smoothing_length, dtype=float)
    return np.cbrt(np.asarray(gas.mass, dtype=float) / np.asarray(gas.density, dtype=float))


class _Sums:
    """Per-interval sums of one snapshot's elements over the boundaries of
    :class:`RadialBins` (edges and points), accumulated chunk by chunk."""

    def __init__(self, edges, points, flow_radii, width, region_curve, spread):
        self.edges, self.points = edges, points
        self.layout = RadialBins(np.zeros(0), edges, points)  # the boundaries, no elements
        nb = self.layout.n_bins
        z = functools.partial(np.zeros, nb)
        self.count = np.zeros(nb, dtype=np.int64)
        self.m, self.m2, self.m2r2, self.mr2, self.mpot = z(), z(), z(), z(), z()
        self.sector = np.zeros(nb * N_SECTORS)
        self.total = 0.0
        self.spread = spread
        self.spread_at = np.concatenate((points, edges))
        self.spread_sum = np.zeros(len(self.spread_at)) if spread else None
        self.region_curve = region_curve
        self.curve = None if region_curve is None else np.zeros(len(region_curve))
        # the flow through the retention spheres: sum m (x.v)/r and sum m x/r between the
        # shells' edges (inflow_from_sums); the spheres' velocity is taken off at the end
        self.flow_radii, self.width = flow_radii, width
        self.flow_edges = inflow_shell_edges(flow_radii, width)
        self.flow_locate = Locator(self.flow_edges)
        self.flow_a = np.zeros(len(self.flow_edges) + 1)
        self.flow_b = np.zeros((len(self.flow_edges) + 1, 3))
        self.has_velocity = None
        # the histogram of radii, for the median radius
        self.key_count = np.zeros(_N_KEYS, dtype=np.int64)
        self.has_potential = None
        # kept for the percentiles: the density and potential of the elements in each
        # shell, chunk by chunk (one shell's are joined at a time at the end)
        self.n_shells = len(edges) - 1
        self.kept_density = [[] for _ in range(self.n_shells)]
        self.kept_potential = [[] for _ in range(self.n_shells)]
        lo, last = self.layout._shell_starts
        shell_of = np.full(nb, -1, dtype=np.int16)
        bounds = np.append(lo, last)
        for k in range(len(edges) - 1):
            shell_of[bounds[k] : bounds[k + 1]] = k
        self.shell_of = shell_of

    def add(self, gas, center, center_moves):
        r = radii_about(gas.position, center)
        m = np.asarray(gas.mass, dtype=float)
        bins = RadialBins(r, self.edges, self.points)
        self.count += bins.bin_count
        self.m += bins.bin_sum(m)
        self.m2 += bins.bin_sum(m, m)
        self.m2r2 += bins.bin_sum(m, m, of_r=np.square)
        self.mr2 += bins.bin_sum(m, r, r)
        self.total += float(np.sum(m))
        octant = octant_index(gas.position, center)
        for sl in bins._blocks():
            key = bins.index[sl].astype(np.int64) * N_SECTORS + octant[sl]
            self.sector += np.bincount(key, weights=m[sl], minlength=len(self.sector))
        pot = gas.potential
        self.has_potential = pot is not None if self.has_potential is None else self.has_potential
        if pot is not None:
            self.mpot += bins.bin_sum(m, pot)
        h = _cells(gas, self.spread)
        if h is not None:
            self.spread_sum += spread_enclosed(r, m, h, self.spread_at)
        if self.curve is not None:
            if h is None:
                curve_bins = RadialBins(r, np.array([0.0, np.inf]), self.region_curve)
                self.curve += curve_bins.enclosed(curve_bins.bin_sum(m))
            else:
                self.curve += spread_enclosed(r, m, h, self.region_curve)
        shell = self.shell_of[bins.index]
        inside = np.flatnonzero(shell >= 0)
        order = inside[np.argsort(shell[inside], kind="stable")]
        bounds = np.cumsum(np.bincount(shell[inside], minlength=self.n_shells))[:-1]
        for keep, values in ((self.kept_density, gas.density), (self.kept_potential, pot)):
            if values is not None:
                by_shell = np.split(np.asarray(values, dtype=float)[order], bounds)
                for k, part in enumerate(by_shell):
                    keep[k].append(part)
        v = gas.velocity
        self.has_velocity = v is not None if self.has_velocity is None else self.has_velocity
        if v is not None and len(m):
            v = np.asarray(v, dtype=float)
            x = np.asarray(gas.position, dtype=float) - np.asarray(center, dtype=float)
            inv = np.divide(1.0, r, out=np.zeros_like(r), where=r > 0)
            w = m * inv
            j = self.flow_locate(r, side="right")
            n_flow = len(self.flow_a)
            self.flow_a += np.bincount(
                j, weights=w * np.einsum("ij,ij->i", x, v), minlength=n_flow
            )
            for a in range(3):
                self.flow_b[:, a] += np.bincount(j, weights=w * x[:, a], minlength=n_flow)
            if center_moves:
                key = (r.view(np.uint64) >> _KEY_SHIFT).astype(np.intp)
                self.key_count += np.bincount(key, minlength=_N_KEYS)


def _again(chunks, fields):
    """``chunks`` for a later sweep: only ``fields`` (besides position, mass, density)
    and not checked again, where the chunks can say so."""
    if hasattr(chunks, "select"):
        chunks = chunks.select(fields)
    if hasattr(chunks, "unchecked"):
        chunks = chunks.unchecked()
    return chunks


def _median_bins(key_count):
    """The histogram bins holding the median radius's one or two middle elements
    (numpy's median: the mean of the two middle ones for an even count), as
    (first bin, last bin, rank of the first middle element below the first bin)."""
    n = int(key_count.sum())
    lo_rank, hi_rank = (n - 1) // 2, n // 2
    cum = np.cumsum(key_count)
    b_lo = int(np.searchsorted(cum, lo_rank, side="right"))
    b_hi = int(np.searchsorted(cum, hi_rank, side="right"))
    below = int(cum[b_lo - 1]) if b_lo else 0
    return b_lo, b_hi, lo_rank - below, hi_rank - below


def _second_sweep(chunks, center, sums, r_pl, G, *, velocity):
    """The second sweep: the sum of m v (Msun km/s) over the elements nearer than the
    median radius and their mass (``velocity``), and the shell sums of m times the unit
    Plummer potential of radius ``r_pl`` (None: not wanted).

    The median is the element (or the mean of the two) of the ranks numpy's median
    takes; the elements of the histogram bins holding those ranks are gathered, the
    ones of the bins below summed as they come.
    """
    edges = sums.edges
    n_shells = len(edges) - 1
    place = Locator(edges)
    unit = np.zeros(n_shells + 2)
    below_m, below_mv = 0.0, np.zeros(3)
    rs, ms, vs = [], [], []
    if velocity:
        b_lo, b_hi, k_lo, k_hi = _median_bins(sums.key_count)
    for _, gas in chunks:
        r = radii_about(gas.position, center)
        m = np.asarray(gas.mass, dtype=float)
        if r_pl is not None:
            k = place(r, side="right")
            unit += np.bincount(
                k, weights=m * _unit_plummer_potential(r_pl, G, r), minlength=len(unit)
            )
        if velocity:
            v = np.asarray(gas.velocity, dtype=float)
            key = (r.view(np.uint64) >> _KEY_SHIFT).astype(np.intp)
            w = np.where(key < b_lo, m, 0.0)
            below_m += float(w.sum())
            below_mv += w @ v
            pick = np.flatnonzero((key >= b_lo) & (key <= b_hi))
            rs.append(r[pick])
            ms.append(m[pick])
            vs.append(v[pick])
    sphere = None
    if velocity:
        r, m, v = np.concatenate(rs), np.concatenate(ms), np.concatenate(vs)
        rsorted = np.sort(r)
        if k_lo == k_hi:
            median = rsorted[k_lo]
        else:  # np.median of an even count: the mean of the two middle elements
            median = np.mean(rsorted[[k_lo, k_hi]])
        w = np.where(r <= median, m, 0.0)
        sphere = (below_mv + w @ v) / (below_m + float(w.sum()))
    return sphere, unit[1 : n_shells + 1]


def _percentiles(kept, percentiles=PERCENTILES):
    """Per-shell percentiles (%) of the values kept shell by shell, as
    :meth:`dcaf_extract.analysis.radial_bins.RadialBins.shell_percentiles`; each shell's
    chunks are joined, sorted and let go in turn (``kept`` is emptied)."""
    q = np.asarray(percentiles, dtype=float) / 100.0
    out = np.full((len(q), len(kept)), np.nan)
    for k in range(len(kept)):
        parts, kept[k] = kept[k], []
        block = np.concatenate(parts) if parts else np.zeros(0)
        del parts
        if len(block):
            out[:, k] = linear_percentiles(block, q)
    return out


def sweep_gas(
    chunks,
    center,
    *,
    time,
    radii,
    r_cal,
    edges,
    spread=False,
    center_moves=True,
    r_pl0=None,
    enclosed_t0=None,
    total_radius=None,
    region_curve=None,
    flow_shell_width=DEFAULT_FLOW_SHELL_WIDTH,
    G=G_PC_KMS2_PER_MSUN,
):
    """The per-snapshot gas work on the gas in ``chunks`` (two sweeps).

    The dict of :func:`dcaf_extract.analysis.per_snapshot.analyse_gas_arrays` applied to
    :func:`~dcaf_extract.analysis.per_snapshot.gas_arrays` of the whole snapshot, to
    rounding; the parameters are theirs (``time``: the snapshot's, Myr; ``spread``:
    masses spread over cells, as ``cell_sizes`` decides).
    """
    radii = np.asarray(radii, dtype=float)
    edges = np.asarray(edges, dtype=float)
    total = np.inf if total_radius is None else total_radius
    points = np.append(radii, [r_cal, edges[-1], total])
    m = len(radii)
    sums = _Sums(edges, points, points[: m + 1], flow_shell_width, region_curve, spread)
    for _, gas in chunks:
        sums.add(gas, center, center_moves)
    lay = sums.layout
    if spread:
        enclosed = sums.spread_sum[: len(points)]
    else:
        enclosed = lay.enclosed(sums.m)
    out = {
        "time": np.float64(time),
        "enclosed": enclosed[:m],
        "enclosed_cal": np.float64(enclosed[m]),
        "gas_mass_region": np.float64(enclosed[m + 1]),
        "gas_mass_total": np.float64(sums.total),
        **_bin_statistics(sums, enclosed if spread else None),
    }
    # the fit, then the second sweep: the unit Plummer potential and the median radius
    r_pl = None
    if r_pl0 is not None and enclosed_t0 is not None:
        f_ret = out["enclosed"] / enclosed_t0
        if np.any(f_ret > 0):
            r_pl, s = fit_retention_snapshot(radii, f_ret, r_pl0, enclosed_t0=enclosed_t0)
            out["R_pl"], out["S"] = np.float64(r_pl), np.float64(s)
        else:
            out["R_pl"], out["S"] = np.float64(np.nan), np.float64(0.0)
            out["unit_potential_mean"] = np.full(len(edges) - 1, np.nan)
    velocity = np.zeros(3)
    unit_sums = None
    want_velocity = bool(sums.has_velocity and center_moves and sums.key_count.sum())
    if want_velocity or r_pl is not None:
        again = _again(chunks, ("velocity",) if want_velocity else ())
        sphere, unit_sums = _second_sweep(again, center, sums, r_pl, G, velocity=want_velocity)
        if want_velocity:
            velocity = sphere
    if sums.has_velocity:
        between = sums.flow_a - sums.flow_b @ velocity
        out["inflow_rate"] = inflow_from_sums(
            between, sums.flow_edges, points[: m + 1], flow_shell_width
        )
    else:
        out["inflow_rate"] = np.full(m + 1, np.nan)
    if region_curve is not None:
        out["region_curve_radii"] = np.asarray(region_curve, dtype=float)
        out["region_curve_mass"] = sums.curve
    out["has_potential"] = np.bool_(bool(sums.has_potential))
    point_shell_mass = shell_mass = lay.shells(sums.m)
    count = lay.shells(sums.count)
    nonempty = count > 0

    def shell_mean_of(per_shell):
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(nonempty, per_shell / point_shell_mass, np.nan)

    def shell_mean(per_bin):
        return shell_mean_of(lay.shells(per_bin))

    mid = np.cbrt(0.5 * (edges[:-1] ** 3 + edges[1:] ** 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.where(
            nonempty & (shell_mass > 0), np.sqrt(lay.shells(sums.mr2) / shell_mass), mid
        )
    dens_pct = _percentiles(sums.kept_density)
    dens = shell_mass / shell_volumes(edges)
    if spread:
        shell_mass = np.diff(sums.spread_sum[len(points) :])
        dens = shell_mass / shell_volumes(edges)
    out.update(
        count=count,
        shell_mass=shell_mass,
        mean_density=dens,
        density_percentiles=dens_pct,
        rms_radius=rms,
    )
    if sums.has_potential:
        out["potential_mean"] = shell_mean(sums.mpot)
        out["potential_percentiles"] = _percentiles(sums.kept_potential)
    if r_pl is not None:
        out["unit_potential_mean"] = shell_mean_of(unit_sums)
    return out


def _bin_statistics(sums, spread_enclosed_at_points):
    """``per_snapshot._bin_statistics`` from the summed intervals."""
    lay = sums.layout
    points = lay.points
    order = np.argsort(points, kind="stable")
    msum = lay.between_points(sums.m)
    if spread_enclosed_at_points is not None:
        cum = np.asarray(spread_enclosed_at_points, dtype=float)[order]
        cum = np.maximum.accumulate(np.clip(cum, 0.0, None))
        msum = np.diff(np.concatenate(([0.0], cum, [max(float(sums.total), cum[-1])])))
    per = sums.sector.reshape(lay.n_bins, N_SECTORS)
    return {
        "bin_order": order,
        "bin_edges": points[order],
        "bin_count": lay.between_points(sums.count).astype(np.int64),
        "bin_mass": msum,
        "bin_mass2": lay.between_points(sums.m2),
        "bin_mass2_r2": lay.between_points(sums.m2r2),
        "bin_spread": np.bool_(spread_enclosed_at_points is not None),
        "bin_sector_mass": np.column_stack(
            [lay.between_points(per[:, o]) for o in range(N_SECTORS)]
        ),
    }


def sweep_onset(chunks, center, options, path, *, spread=False):
    """The onset of :func:`dcaf_extract.analysis.per_snapshot.onset_from_arrays` from
    the gas in ``chunks``: one sweep keeping each element's radius, mass, density and
    (``spread``) cell size, sorted by radius (the onset's order statistics need them)."""
    n = chunks.n
    keys = ("r", "mass", "density", *(("cell_size",) if spread else ()))
    arrays = {k: np.empty(n) for k in keys}  # filled in place: no joined copies
    filled = 0
    for start, gas in chunks:
        sl = slice(start, start + gas.n)
        arrays["r"][sl] = radii_about(gas.position, center)
        arrays["mass"][sl] = gas.mass
        arrays["density"][sl] = gas.density
        if spread:
            arrays["cell_size"][sl] = _cells(gas, spread)
        filled += gas.n
    if filled != n:
        raise ValueError(f"{path}: read {filled} gas elements in chunks, expected {n}")
    # one sort by radius, each array put in that order in turn (one temporary at a time)
    order = np.argsort(arrays["r"], kind="stable")
    for k in keys:
        arrays[k] = arrays[k][order]
    del order
    return onset_from_arrays(arrays, options, path, presorted=True)
