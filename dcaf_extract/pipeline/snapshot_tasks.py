"""The work of each pass of the extraction on one snapshot, cached (docs/method.md
sections 1.1-1.3; the passes themselves are :mod:`dcaf_extract.pipeline.passes`).

- the region pass's task: one snapshot's stars about its analysis centre (positions pc,
  velocities km/s, masses Msun), read without the gas where the series can; a whole
  read also spills the gas arrays the gas pass needs into the cache;
- the onset: the t0 snapshot's retention radii, calibration radius and R_pl0 (pc), from
  the cache, the region pass's spill or one read;
- the gas pass's task: one snapshot's gas analysis and star records, from the cache, the
  spill, or a read.

Each task finds the snapshot's centre when it reads it and saves its result under the
key the pass gives it (:mod:`dcaf_extract.pipeline.cache`); the region and gas tasks
run in the worker processes.
"""

import numpy as np

from dcaf_extract import formats
from dcaf_extract.analysis.center_sweep import sweep_center
from dcaf_extract.analysis.gas_sweep import sweep_gas, sweep_onset
from dcaf_extract.analysis.per_snapshot import (
    analyse_gas_arrays,
    gas_arrays,
    gas_fields_needed,
    onset_from_arrays,
    star_records,
)
from dcaf_extract.pipeline.cache import load_result, save_result
from dcaf_extract.pipeline.memory import chunked_gas
from dcaf_extract.snapshot.validation import check_snapshot, dataset_names, naming

__all__ = []


#: Bytes per spilled gas element (r, mass, density, potential, radial velocity, cell size;
#: float64; octant).
_SPILL_BYTES_PER_ELEMENT = 49


def _prefixed(d, prefix):
    return {f"{prefix}{k}": v for k, v in d.items()}


def _unprefixed(d, prefix):
    return {k[len(prefix) :]: v for k, v in d.items() if k.startswith(prefix)}


def _read_gas(series, i, cell_mass):
    """Snapshot ``i`` with the gas fields the analysis needs (all where the series
    cannot be told: a plain ``series[i]``)."""
    reader = getattr(series, "read", None)
    if reader is None:
        return series[i]
    return reader(i, gas_fields=gas_fields_needed(cell_mass, getattr(series, "code", None)))


def _spread(series, cell_mass):
    """Whether gas masses are spread over cells (``per_snapshot.cell_sizes``) for a
    series read in chunks (decided by its format's gas elements)."""
    cells = formats.gas_elements(getattr(series, "code", None)) == "cells"
    return cell_mass == "spread" or (cell_mass == "auto" and cells)


def _chunk_center(chunks, stars_snapshot, rule):
    """The centre rule ``rule`` (``analysis_center`` with its keywords) on a snapshot
    read in chunks: the shrinking sphere swept over the chunks for "auto", else the
    rule on the stars-only read (the domain centre or a point)."""
    kw = rule.keywords
    if isinstance(kw.get("center"), str) and kw["center"] == "auto":
        shrink = {k: kw[k] for k in ("shrink", "stop_fraction") if k in kw}
        try:
            return sweep_center(chunks, n=chunks.n, **shrink)
        except ValueError as err:
            raise ValueError(f"{chunks.path}: {err}") from None
    return rule(stars_snapshot)


def _read_stars(series, i, center, cell_mass):
    """Snapshot ``i`` for the region pass, and whether all the gas the gas pass needs
    was read (then it is spilled): the stars only where the series offers that read;
    where the centre is found on the gas, the stars and the gas the centre needs
    (positions and masses; the gas pass reads the snapshot again, with the fields the
    analysis needs, instead of this pass spilling every gas array to the cache)."""
    stars_only = getattr(series, "read_stars", None)
    reader = getattr(series, "read", None)
    if stars_only is not None and center.keywords["center"] != "auto":
        return stars_only(i), False
    if stars_only is not None and reader is not None:
        return reader(i, gas_fields=()), False
    return _read_gas(series, i, cell_mass), True


#: the snapshot arrays the per-snapshot analysis uses (named in its errors)
_STAR_DATASETS = ("stars.position", "stars.mass")
_GAS_DATASETS = ("gas.position", "gas.mass", "gas.density")


def _stars_task(series, i, cache_dir, key, center, region_fraction, spill):
    """Region pass: the stars of snapshot i; a full read also spills the gas arrays."""
    cached = load_result(cache_dir, key)
    if cached is not None:
        return cached, 0
    spill_key, cell_mass, limit, center_moves, bound = spill
    auto = center.keywords["center"] == "auto"
    chunks = chunked_gas(series, i, (), bound) if auto else None
    if chunks is not None:
        snap = series.read_stars(i)
        check_snapshot(snap)
        with naming(series.paths[i], dataset_names(snap, _GAS_DATASETS)):
            c = _chunk_center(chunks, snap, center)
        with naming(series.paths[i], dataset_names(snap, _STAR_DATASETS)):
            res = star_records(snap, c, region_fraction=region_fraction)
        res["center"] = c
        res["domain_center"] = np.asarray(snap.center, dtype=float)
        save_result(cache_dir, key, res)
        return res, 1
    snap, full = _read_stars(series, i, center, cell_mass)
    check_snapshot(snap)
    gas_datasets = dataset_names(snap, _GAS_DATASETS)
    with naming(series.paths[i], gas_datasets):
        c = center(snap)
    with naming(series.paths[i], dataset_names(snap, _STAR_DATASETS)):
        res = star_records(snap, c, region_fraction=region_fraction)
    res["center"] = c
    res["domain_center"] = np.asarray(snap.center, dtype=float)
    if full and spill_key is not None and snap.gas.n * _SPILL_BYTES_PER_ELEMENT <= limit:
        arrays = gas_arrays(snap, c, cell_mass=cell_mass, center_moves=center_moves)
        arrays["datasets"] = np.str_(gas_datasets)  # for the gas pass's messages
        save_result(cache_dir, spill_key, arrays)
    save_result(cache_dir, key, res)
    return res, 1


def _gas_task(series, i, cache_dir, key, center, context, snapshot=None, spill=None):
    """Gas pass: from the cache, else from the region pass's spill, else by reading."""
    cached = load_result(cache_dir, key)
    if cached is not None:
        return cached, 0
    arrays = stars = None
    nread = 0
    if snapshot is None and spill is not None:
        spill_key, star_key = spill
        arrays = load_result(cache_dir, spill_key)
        stars = None if arrays is None else load_result(cache_dir, star_key)
    datasets = "gas"
    if arrays is not None and "datasets" in arrays:
        datasets = str(arrays.pop("datasets"))
    ctx = {k: v for k, v in context.items() if k not in _NOT_ANALYSIS}
    chunks = None
    if snapshot is None and (arrays is None or stars is None):
        fields = gas_fields_needed(context["cell_mass"], getattr(series, "code", None))
        chunks = chunked_gas(series, i, fields, context.get("max_memory"))
    if chunks is not None:
        snap = series.read_stars(i)
        check_snapshot(snap)
        with naming(series.paths[i], dataset_names(snap, _GAS_DATASETS)):
            c = _chunk_center(chunks, snap, center)
            res = sweep_gas(
                chunks,
                c,
                time=snap.time,
                spread=_spread(series, context["cell_mass"]),
                center_moves=context["center_moves"],
                **ctx,
            )
            res = _prefixed(res, "gas_")
            stars = star_records(snap, c)
        stars["center"] = c
        stars["domain_center"] = np.asarray(snap.center, dtype=float)
        return _save_gas(cache_dir, key, res, stars), 1
    if arrays is None or stars is None:
        snap = snapshot
        if snap is None:
            snap, nread = _read_gas(series, i, context["cell_mass"]), 1
        check_snapshot(snap)
        datasets = dataset_names(snap, _GAS_DATASETS)
        with naming(series.paths[i], datasets):
            c = center(snap)
            arrays = gas_arrays(
                snap, c, cell_mass=context["cell_mass"], center_moves=context["center_moves"]
            )
            stars = star_records(snap, c)
        stars["center"] = c
        stars["domain_center"] = np.asarray(snap.center, dtype=float)
        # the positions (24 bytes an element) are not needed past the radii
        del snap, snapshot
    with naming(series.paths[i], datasets):
        res = _prefixed(analyse_gas_arrays(arrays, **ctx), "gas_")
    return _save_gas(cache_dir, key, res, stars), nread


#: gas-task context entries that are not inputs of the analysis itself
_NOT_ANALYSIS = ("cell_mass", "center_moves", "max_memory")


def _save_gas(cache_dir, key, res, stars):
    """The gas task's result: the gas analysis ``res`` and the star records, cached."""
    own = ("center", "domain_center", "r_region")
    res.update(_prefixed({k: v for k, v in stars.items() if k not in own}, "star_"))
    res["center"] = np.asarray(stars["center"], dtype=float)
    res["domain_center"] = np.asarray(stars["domain_center"], dtype=float)
    save_result(cache_dir, key, res)
    return res


def _spills(series, center_of):
    """Whether the region pass reads whole snapshots (and spills their gas arrays), as
    :func:`_read_stars` does: where the series has no stars-only read, or the centre is
    found on the gas and the series cannot read the gas without its optional fields."""
    if getattr(series, "read_stars", None) is None:
        return True
    return center_of.keywords["center"] == "auto" and getattr(series, "read", None) is None


def _onset_pass(series, i0, cache_dir, key, spill_key, options, center_of, bound=None):
    """The onset (cached, from the spilled gas arrays, or by reading snapshot i0, in
    chunks where it is larger than ``bound`` bytes).

    Returns (onset, the snapshot if it was read (for its gas task), reads).
    """
    onset = load_result(cache_dir, key)
    if onset is not None:
        return onset, None, 0
    snap0 = None
    arrays0 = None if spill_key is None else load_result(cache_dir, spill_key)
    chunks = None
    if arrays0 is None:
        fields = gas_fields_needed(options.cell_mass, getattr(series, "code", None))
        chunks = chunked_gas(series, i0, fields, bound, onset=True)
    if chunks is not None:
        stars0 = series.read_stars(i0)
        check_snapshot(stars0)
        with naming(series.paths[i0], "gas (onset snapshot)"):
            c = _chunk_center(chunks, stars0, center_of)
            onset = sweep_onset(
                chunks, c, options, series.paths[i0], spread=_spread(series, options.cell_mass)
            )
        save_result(cache_dir, key, onset)
        return onset, None, 1
    if arrays0 is None:
        snap0 = _read_gas(series, i0, options.cell_mass)
        arrays0 = gas_arrays(
            snap0,
            center_of(snap0),
            cell_mass=options.cell_mass,
            center_moves=options.center == "auto",
        )
    with naming(series.paths[i0], "gas (onset snapshot)"):
        onset = onset_from_arrays(arrays0, options, series.paths[i0])
    save_result(cache_dir, key, onset)
    return onset, snap0, int(snap0 is not None)
