"""Scheduling and caching of the extraction's per-snapshot work (docs/method.md
sections 1.1-1.3).

Passes over a series (each snapshot result is cached, so a rerun or an
interrupted run resumes and gives identical tables):

1. **Region** (only when no region radius is given): the stars of every
   snapshot about its analysis centre, for the 90% stellar-mass radius. Uses
   ``series.read_stars(i)`` when the series offers a stars-only read, with the
   gas positions and masses when the centre is found on the gas
   (``center="auto"``, the default); the later passes take the centres it found.
   A series without these reads is read whole, and the few gas arrays the later
   passes need (radius, mass, density, potential, radial velocity, cell size and the
   octant: 49 bytes per element) are "spilled" into the cache, up to ``spill_limit`` bytes per
   snapshot, so that no snapshot is read twice. The spills are deleted once the
   tables are written (:func:`drop_spills`).
2. **Onset**: the t0 snapshot fixes the retention radii r_i (fractions of its
   whole gas mass, or of the gas within ``total_radius``), the calibration
   radius r_cal and R_pl0 (onset shape fit). When it has to read the snapshot,
   the same read also yields the t0 snapshot's gas-pass result.
3. **Gas**: every other snapshot, once: enclosed masses inside r_i and r_cal,
   equal-volume shell profiles of density and potential, the per-snapshot
   Plummer fit (R_pl, S), the shell means of the unit Plummer potential for the
   later comparison, and the star records. A pass that reads a snapshot finds its
   centre (docs/method.md section 1.2.1; deterministic, so every pass finds the
   same one) and passes it on with the cached results.

Passes 1 and 3 run in parallel over snapshots in worker processes (a
:class:`dcaf_extract.pipeline.workers.WorkerPool`; results do not depend on the worker count),
while this process does the serial work that does not wait for them (the onset during
pass 1, the onset snapshot's gas work during pass 3). Each pass's work on one snapshot
(its read, its cached result) is :mod:`dcaf_extract.pipeline.snapshot_tasks`, the
analysis itself :mod:`dcaf_extract.analysis.per_snapshot`; the centre used at t0 is
checked against the gas's own by :mod:`dcaf_extract.pipeline.center_check`.

Per-snapshot results are ``OUTDIR/.cache/<pass>-<key>.npz``, the key a hash of
the snapshot's files (path, size, mtime) and of every input the pass depends on.
"""

import functools
import logging
from dataclasses import dataclass

import numpy as np

from dcaf_extract.analysis.region import analysis_center, region_radius
from dcaf_extract.analysis.shells import equal_volume_edges
from dcaf_extract.bootstrap.resampling import REGION_CURVE_FACTORS
from dcaf_extract.pipeline.cache import CACHE_DIR, context_json, drop_results, snapshot_key
from dcaf_extract.pipeline.center_check import _center_check
from dcaf_extract.pipeline.snapshot_tasks import (
    _gas_task,
    _onset_pass,
    _spills,
    _stars_task,
    _unprefixed,
)
from dcaf_extract.pipeline.workers import start_pass
from dcaf_extract.snapshot import SnapshotValueError

__all__ = ["CACHE_DIR", "DEFAULT_SPILL_LIMIT", "PassResults", "drop_spills", "run_passes"]

log = logging.getLogger(__name__)

#: Default largest gas snapshot (bytes of spilled arrays) the region pass keeps on disk
#: for the gas pass, so that pass need not read the snapshot again.
DEFAULT_SPILL_LIMIT = 128 * 2**20


@dataclass
class PassResults:
    """What the passes over a series found, every per-snapshot list in snapshot order.

    Attributes
    ----------
    times : (n,) float
        Snapshot times, Myr (simulation clock), checked finite and increasing.
    i0 : int
        Index of the onset snapshot; ``t0 = times[i0]``.
    r_region : float
        Analysis region radius, pc.
    edges : (k + 1,) float
        Equal-volume shell edges, pc.
    onset : dict
        The onset (:func:`dcaf_extract.analysis.per_snapshot.onset_from_arrays`).
    radii : (m,) float
        The fixed retention radii r_i, pc (``onset["radii"]``).
    r_pl0 : float
        Onset Plummer radius, pc (``onset["R_pl0"]``).
    gas, stars : list of dict
        Each snapshot's gas analysis and star records.
    centers, domain_centers : (n, 3) float
        Each snapshot's analysis centre and domain centre, pc.
    center_info : dict
        Provenance of the centre at t0 (against the gas centre there).
    reads : int
        Snapshot reads the passes performed (0 on a fully cached rerun).
    spill_keys : list of str
        Cache keys of the region pass's spilled gas arrays.
    paths : list or None
        The snapshots' paths (for messages about one of them).
    """

    times: np.ndarray
    i0: int
    r_region: float
    edges: np.ndarray
    onset: dict
    radii: np.ndarray
    r_pl0: float
    gas: list
    stars: list
    centers: np.ndarray
    domain_centers: np.ndarray
    center_info: dict
    reads: int
    spill_keys: list
    paths: list | None = None

    @property
    def t0(self):
        """Onset time, Myr (simulation clock)."""
        return float(self.times[self.i0])


def drop_spills(cache_dir, keys):
    """Delete the region pass's spilled gas arrays (``keys``) from ``cache_dir``."""
    drop_results(cache_dir, keys)


# --------------------------------------------------------------------- series


def _series_times(series):
    return np.asarray(series.times_myr, dtype=float)


def _check_times(series, times):
    """Snapshot times finite and strictly increasing, else an error naming the file."""
    dataset = getattr(getattr(series, "module", None), "TIME_DATASET", "time")
    paths = list(series.paths)
    if len(times) != len(paths):
        raise ValueError(f"the series has {len(paths)} snapshots but {len(times)} times")
    bad = np.flatnonzero(~np.isfinite(times))
    if len(bad):
        raise SnapshotValueError(paths[bad[0]], dataset, f"time {times[bad[0]]} is not finite")
    bad = np.flatnonzero(~(np.diff(times) > 0))
    if len(bad):
        k = int(bad[0])
        what = "the same as" if times[k + 1] == times[k] else "before"
        raise SnapshotValueError(
            paths[k + 1],
            dataset,
            f"t = {times[k + 1]:.9g} Myr is {what} t = {times[k]:.9g} Myr of {paths[k]} "
            "(a series must be in time order, each time once)",
        )


def _centre_rule(rule, found, i):
    """The centre rule for snapshot ``i``: the centre the region pass found, if it ran
    (the same the rule gives: found once), else ``rule`` itself."""
    if found is None:
        return rule
    return functools.partial(analysis_center, center=tuple(float(x) for x in found[i]))


def run_passes(
    series,
    cache_dir,
    options,
    *,
    pool=None,
    progress=False,
    spill_limit=DEFAULT_SPILL_LIMIT,
    while_gas_pass=None,
    max_memory=None,
):
    """The region, onset and gas passes over ``series`` (see the module docstring).

    Parameters
    ----------
    series : SnapshotSeries-like
        As :func:`dcaf_extract.pipeline.run_extraction` takes it.
    cache_dir : path-like
        The per-snapshot cache (created when a result is saved).
    options : ExtractOptions
    pool : WorkerPool or None
        Workers for the region and gas passes (None: serial, in this process).
    progress : bool
        Progress on stderr.
    spill_limit : int
        Largest spill of one snapshot's gas arrays, bytes.
    while_gas_pass : callable, optional
        Called without arguments in this process while the workers run the gas pass.
    max_memory : int or None
        Bytes one worker may use on a snapshot: a larger one is read in chunks where its
        format can (:mod:`dcaf_extract.pipeline.memory`); None reads every snapshot whole.
        Does not change the results beyond rounding.

    Returns
    -------
    PassResults
    """
    n = len(series)
    if n == 0:
        raise ValueError("the snapshot series is empty")
    times = _series_times(series)
    _check_times(series, times)
    i0 = int(series.t0_index)
    center = options.center_context()
    center_of = options.center_rule()
    found = None  # the region pass's centres, when it ran
    reads = 0

    # pass 1: region (a full read here spills the gas arrays for pass 3)
    spill_ctx = {"center": center, "cell_mass": options.cell_mass}
    spill_keys = [snapshot_key(series, i, "spill", spill_ctx) for i in range(n)]
    star_keys = [None] * n
    star_jobs = None
    if options.region_radius is None:
        star_keys, star_jobs = _start_region_pass(
            series,
            cache_dir,
            options,
            spill_keys,
            (spill_limit, max_memory),
            pool=pool,
            progress=progress,
        )
    onset_key = snapshot_key(series, i0, "onset", _onset_context(options))
    # pass 2: onset (from the cache, the region pass's spill, or one read kept in memory
    # for pass 3), here while the workers run the region pass when that spills nothing
    onset = snap0 = None
    if star_jobs is not None and pool is not None and not _spills(series, center_of):
        onset, snap0, nread = _onset_pass(
            series, i0, cache_dir, onset_key, None, options, center_of, max_memory
        )
        reads += nread
    if star_jobs is not None:
        star_pass = star_jobs.results()
        reads += sum(r for _, r in star_pass)
        r_region = region_radius([float(res["r_region"]) for res, _ in star_pass])
        # the centres the region pass found: the later passes need not find them again
        found = [np.asarray(res["center"], dtype=float) for res, _ in star_pass]
        del star_pass
    else:
        r_region = float(options.region_radius)
    edges = equal_volume_edges(r_region, options.n_shells)
    log.info("analysis region radius %.6g pc", r_region)
    if onset is None:
        onset, snap0, nread = _onset_pass(
            series,
            i0,
            cache_dir,
            onset_key,
            spill_keys[i0],
            options,
            _centre_rule(center_of, found, i0),
            max_memory,
        )
        reads += nread

    # pass 3: gas
    context = _gas_context(onset, edges, options)
    context0 = _onset_gas_context(context, edges, options)
    keys = [
        snapshot_key(
            series, i, "gas", {"center": center, **context_json(context0 if i == i0 else context)}
        )
        for i in range(n)
    ]
    spills = [None if star_keys[i] is None else (spill_keys[i], star_keys[i]) for i in range(n)]
    # the memory bound is not an input of the results (it is not in the keys)
    context, context0 = ({**c, "max_memory": max_memory} for c in (context, context0))
    rules = [_centre_rule(center_of, found, i) for i in range(n)]
    # the onset snapshot here (from memory when it was just read) while the workers run
    # the others
    others, gas_jobs = _start_gas_pass(
        series, i0, cache_dir, keys, rules, context, spills, pool=pool, progress=progress
    )
    results = [None] * n
    results[i0], nread = _gas_task(
        series, i0, cache_dir, keys[i0], rules[i0], context0, snap0, spills[i0]
    )
    reads += nread
    del snap0
    if while_gas_pass is not None:
        while_gas_pass()
    for i, (res, nread) in zip(others, gas_jobs.results(), strict=True):
        results[i] = res
        reads += nread
    gas = [_unprefixed(res, "gas_") for res in results]
    stars = [_unprefixed(res, "star_") for res in results]
    centers = np.array([np.asarray(res["center"], dtype=float) for res in results])
    domain_centers = np.array([np.asarray(res["domain_center"], dtype=float) for res in results])

    r_pl0 = context["r_pl0"]
    center_info, nread = _center_check(
        series, i0, cache_dir, options, centers[i0], r_pl0, max_memory
    )
    reads += nread
    center_info["domain_center_t0_pc"] = domain_centers[i0].tolist()
    off = float(np.linalg.norm(centers[i0] - domain_centers[i0]))
    log.info(
        "analysis centre (%s) at t0: %s pc, %.3g pc = %.2g R_pl0 from the domain centre",
        center_info["mode"],
        ", ".join(f"{x:.4g}" for x in centers[i0]),
        off,
        off / r_pl0,
    )
    return PassResults(
        times=times,
        i0=i0,
        r_region=r_region,
        edges=edges,
        onset=onset,
        radii=context["radii"],
        r_pl0=r_pl0,
        gas=gas,
        stars=stars,
        centers=centers,
        domain_centers=domain_centers,
        center_info=center_info,
        reads=reads,
        spill_keys=spill_keys,
        paths=list(series.paths),
    )


def _start_region_pass(series, cache_dir, options, spill_keys, limits, *, pool, progress):
    """Submit the region pass; returns its cache keys and the started
    :class:`dcaf_extract.pipeline.workers.Pass`."""
    ctx = {"center": options.center_context(), "fraction": options.region_fraction}
    star_keys = [snapshot_key(series, i, "stars", ctx) for i in range(len(series))]
    center_of = options.center_rule()
    calls = [
        (
            series,
            i,
            cache_dir,
            star_keys[i],
            center_of,
            options.region_fraction,
            (spill_keys[i], options.cell_mass, limits[0], options.center == "auto", limits[1]),
        )
        for i in range(len(series))
    ]
    return star_keys, start_pass(_stars_task, calls, pool=pool, progress=progress, desc="stars")


def _onset_context(options):
    """What the onset depends on, for its cache key."""
    return {
        "center": options.center_context(),
        "total_radius": options.total_radius,
        "fractions": list(options.fractions),
        "f_cal": options.f_cal,
        "onset_residual": options.onset_residual,
        "cell_mass": options.cell_mass,
        "ambient_contrast": options.ambient_contrast,
    }


def _onset_gas_context(context, edges, options):
    """The onset snapshot's gas-task inputs: ``context``, and where the bootstrap
    redraws the region (found from the stars about centres found on the gas:
    docs/method.md section 1.7.3) the radii of the region curve about the region
    radius, inside which its gas is also counted (with or without the bootstrap, so
    that one cache serves both)."""
    auto = isinstance(options.center, str) and options.center == "auto"
    if options.region_radius is not None or not auto:
        return context
    return {**context, "region_curve": float(edges[-1]) * np.asarray(REGION_CURVE_FACTORS)}


def _gas_context(onset, edges, options):
    """The inputs of every snapshot's gas task (:func:`_gas_task`) from the onset."""
    return {
        "radii": np.asarray(onset["radii"], dtype=float),
        "r_cal": float(onset["r_cal"]),
        "edges": edges,
        "r_pl0": float(onset["R_pl0"]),
        "enclosed_t0": np.asarray(onset["enclosed0"], dtype=float),
        "total_radius": options.total_radius,
        "flow_shell_width": options.flow_shell_width,
        "cell_mass": options.cell_mass,
        "center_moves": options.center == "auto",
    }


def _start_gas_pass(series, i0, cache_dir, keys, rules, context, spills, *, pool, progress):
    """Submit the gas pass of every snapshot but the onset one (``i0``); returns their
    indices and the started :class:`dcaf_extract.pipeline.workers.Pass`."""
    others = [i for i in range(len(keys)) if i != i0]
    calls = [(series, i, cache_dir, keys[i], rules[i], context, None, spills[i]) for i in others]
    return others, start_pass(_gas_task, calls, pool=pool, progress=progress, desc="gas")
