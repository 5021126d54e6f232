"""TORCH snapshots: FLASH 4 HDF5 plot/particle files or checkpoints (h5py, or yt).

A TORCH output is a FLASH plot file ``<base>_hdf5_plt_cnt_NNNN`` with its particle file
``<base>_hdf5_part_NNNN`` (or a checkpoint ``<base>_hdf5_chk_NNNN`` with the particles
inside), plus AMUSE's ``stars{NNNN}.amuse`` beside them. The FLASH files (names, times,
the pairing of plot and particle files, the leaf cells of the grid read with h5py or
yt, cgs units) are :mod:`dcaf_extract.formats.flash`; this module adds what TORCH's
runs hold.

Gas: the leaf cells of the PARAMESH grid (:func:`dcaf_extract.formats.flash_cells.read_gas`):
position = cell centre, mass = ``dens`` x cell volume, density ``dens``, potential
``gpot`` (``bgpt``, the stars' potential on the grid, is returned in
``Snapshot.meta["bgpt"]`` when asked for), smoothing length = cell edge.

Stars (:mod:`dcaf_extract.formats.torch_particles`): FLASH particles with ``csgm == 0``;
sinks (``csgm != 0``) go to ``Snapshot.sinks``. ``star_source="amuse"`` takes the stars
from ``stars{NNNN}.amuse`` instead (AMUSE store v2, read with h5py by
:mod:`dcaf_extract.formats.amuse_store`); their formation times are taken from the
particle file by tag where it has them (NaN otherwise).

Which files make a series (:func:`scan`): every plot file is a snapshot (without any,
every checkpoint). FLASH numbers its particle files on a counter of their own and writes
them only once the run holds particles, so each plot file is paired with the particle
file at its time (the same number first). A plot file without one before the run's first
particle is a snapshot without stars or sinks; without one after that it is an error
naming the plot file and the particle file expected.
"""

import logging
import re
from pathlib import Path

import h5py
import numpy as np

from ..snapshot import PRESCRIBED_ATTRIBUTE, GasData, Snapshot, SnapshotError
from . import DEFAULT_ENGINE, STAR_SOURCES, check_engine, flash, flash_cells, flash_chunks
from .flash import (
    AUTO,
    DENS_CGS_PER_MSUN_PC3,
    ERG_PER_G_PER_KMS2,
    GRID_RE,
    KMS_CMS,
    MSUN_G,
    MYR_S,
    PART_RE,
    PC_CM,
    TIME_DATASET,
    particle_file_for,
    read_time_myr,
)
from .membership import Ignored, Member, Scan, several_runs_note
from .torch_particles import PARTICLE_NAMES, amuse_file_for, particle_counts, stars_and_sinks

__all__ = [
    "AUTO",
    "scan",
    "TIME_DATASET",
    "CODE",
    "DENS_CGS_PER_MSUN_PC3",
    "GAS_ELEMENTS",
    "OPTIONS",
    "ERG_PER_G_PER_KMS2",
    "KMS_CMS",
    "MSUN_G",
    "MYR_S",
    "PARTICLE_NAMES",
    "PC_CM",
    "amuse_file_for",
    "find_snapshots",
    "is_snapshot",
    "particle_file_for",
    "read_gas_chunks",
    "read_n_stars",
    "read_snapshot",
    "read_stars",
    "read_summary",
    "read_time_myr",
    "snapshot_files",
]

log = logging.getLogger(__name__)

CODE = "torch"

#: The gas is the leaf cells of the AMR grid (volumes: masses spread over the cell size).
GAS_ELEMENTS = "cells"

#: The :meth:`~dcaf_extract.snapshot.series.SnapshotSeries.open` options this reader takes.
OPTIONS = ("engine", "star_source")


_AMUSE_RE = re.compile(r"^stars\d+\.amuse$")
_NOT_FLASH = "not a FLASH plot, particle or checkpoint file, nor a TORCH star file"


def scan(directory, *, star_source="particles"):
    """The TORCH snapshots of ``directory`` as a :class:`~.membership.Scan`.

    Members: the plot files ``*_hdf5_plt_cnt_NNNN`` (or, without any, the checkpoints
    ``*_hdf5_chk_NNNN``). Each plot file is paired with the particle file
    ``*_hdf5_part_*`` at its time (FLASH numbers particle files on a counter of their
    own, so the same number is tried first, then the time decides). A plot file without
    one holds no particles while no earlier snapshot held any (FLASH writes particle
    files only once the run has particles): the scan says so in a note. Without one
    after particles exist, the member is broken (the message names the plot file and
    the particle file expected). Unreadable particle files stop the series too;
    particle files at no plot file's time, checkpoints beside plot files and other
    files are ignored, with the reason.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise SnapshotError(f"{directory}: not a directory")
    if star_source not in STAR_SOURCES:
        raise ValueError(f"star_source must be one of {STAR_SOURCES}, got {star_source!r}")
    plots, checks, parts, ignored = [], [], [], []
    for entry in sorted(directory.iterdir()):
        m = GRID_RE.match(entry.name)
        if m:
            (plots if m["kind"] == "plt_cnt" else checks).append(entry)
        elif PART_RE.match(entry.name):
            parts.append(entry)
        elif _AMUSE_RE.match(entry.name):
            continue  # companions of the plot files (TORCH's star files)
        else:
            ignored.append(Ignored(entry, "hidden" if entry.name.startswith(".") else _NOT_FLASH))
    result = Scan(CODE, ignored=ignored)
    grid = plots or checks
    runs = {}
    for path in grid:
        runs.setdefault(GRID_RE.match(path.name)["base"], []).append(path)
    note = several_runs_note(runs, "plot files" if plots else "checkpoints")
    if note:
        result.notes.append(note)
    if plots and checks:
        result.ignored.extend(
            Ignored(p, "checkpoint (the plot files are the series)") for p in checks
        )
    times = {}
    for path in grid:
        problem, t = flash.grid_problem(path)
        if problem is not None:
            result.members.append(Member(path, problem))
        else:
            times[path] = t
    # particle files: readable ones by time, unreadable ones stop the series
    part_info = {}
    for path in parts:
        problem, t, n = flash.particle_problem(path)
        if problem is not None:
            result.members.append(Member(path, f"particle file: {problem}"))
        else:
            part_info[path] = (t, n)
    paired = {}
    if plots:
        paired = flash.pair_particle_files(plots, times, {q: t for q, (t, _) in part_info.items()})
    used = set(paired.values())
    result.ignored.extend(
        Ignored(q, f"particle file at t = {part_info[q][0]:.6g} Myr: no plot file at that time")
        for q in part_info
        if q not in used
    )
    first_particles = None
    before = []
    for path in sorted(times, key=times.get):
        options = {}
        problem = None
        if star_source == "amuse" and not amuse_file_for(path).exists():
            problem = f"AMUSE star file {amuse_file_for(path).name} is missing"
        if path in plots:
            part = paired.get(path)
            options["particle_file"] = part
            if part is None and star_source == "particles":
                if first_particles is None:
                    before.append(path)
                elif problem is None:
                    problem = (
                        f"no particle file at its time t = {times[path]:.6g} Myr (expected "
                        f"{particle_file_for(path).name}), though {first_particles.name} "
                        "already held particles: restore it, or read the stars from TORCH's "
                        "AMUSE files with --star-source amuse (star_source='amuse' in Python)"
                    )
            if part is not None and part_info[part][1] > 0 and first_particles is None:
                first_particles = path
        result.members.append(Member(path, problem, options))
    if before:
        names = before[0].name if len(before) == 1 else f"{before[0].name} .. {before[-1].name}"
        result.notes.append(
            f"{len(before)} plot file{'s' if len(before) > 1 else ''} before the first "
            f"particles ha{'ve' if len(before) > 1 else 's'} no particle file ({names}): "
            "read as holding no stars or sinks (FLASH writes particle files only once the "
            "run holds particles)"
        )
    return result


def find_snapshots(directory):
    """The readable plot files (or, without any, checkpoints) of ``directory``.

    See :func:`scan`; particle files alone are not snapshots. Sorted by name.
    """
    return sorted(scan(directory).snapshots)


def is_snapshot(path):
    """True if ``path`` is a FLASH plot file or checkpoint (name and HDF5 header)."""
    path = Path(path)
    if GRID_RE.match(path.name) is None or not path.is_file():
        return False
    try:
        with h5py.File(path, "r") as f:
            return "bounding box" in f and "real scalars" in f
    except (OSError, ValueError):
        return False


def snapshot_files(path, *, particle_file=AUTO, star_source="particles", **_options):
    """Every file of the snapshot: the plot file or checkpoint, particle and AMUSE files."""
    path = Path(path)
    files = [path]
    if GRID_RE.match(path.name) and GRID_RE.match(path.name)["kind"] == "plt_cnt":
        part = flash.find_particle_file(path) if particle_file is AUTO else particle_file
        if part is not None and Path(part).exists():
            files.append(Path(part))
    amuse = amuse_file_for(path)
    if amuse.exists():
        files.append(amuse)
    return files


def _locate(path, star_source, particle_file):
    """Check the name and find the particle file: (path, is_plot, part_path or None)."""
    path = Path(path)
    if star_source not in STAR_SOURCES:
        raise ValueError(f"star_source must be one of {STAR_SOURCES}, got {star_source!r}")
    m = GRID_RE.match(path.name)
    if m is None:
        raise SnapshotError(
            f"{path}: not a FLASH plot file or checkpoint name "
            "(*_hdf5_plt_cnt_NNNN, *_hdf5_chk_NNNN)"
        )
    if not path.exists():
        raise SnapshotError(f"{path}: file not found")
    is_plot = m["kind"] == "plt_cnt"
    if not is_plot:
        return path, False, None
    if particle_file is not AUTO:
        return path, True, None if particle_file is None else Path(particle_file)
    part_path = flash.find_particle_file(path)
    if part_path is None:
        if star_source != "amuse":
            raise SnapshotError(
                f"{path}: no particle file at its time (expected "
                f"{particle_file_for(path).name}); FLASH writes none before the run holds "
                "particles, which only the series can tell: open the directory (dcaf-extract "
                "info DIR, SnapshotSeries.open) rather than the file"
            )
        log.warning("%s: no particle file; no FLASH particles", path)
    return path, True, part_path


def read_n_stars(path, *, star_source="particles", particle_file=AUTO, **_options):
    """Number of stars of a TORCH output (particle ``csgm`` column or the AMUSE file; h5py).

    The count :func:`read_snapshot` would return with the same options.
    """
    path, is_plot, part_path = _locate(path, star_source, particle_file)
    _, chk_particles, _ = flash.check_files(path, part_path)
    return particle_counts(path, is_plot, part_path, chk_particles, star_source)[0]


def read_summary(
    path,
    *,
    star_source="particles",
    particle_file=AUTO,
    chunk_blocks=1024,
    **_options,
):
    """Counts and total masses of a TORCH output without yt (h5py; leaf blocks only).

    Gas mass = sum over the leaf blocks (``node type`` 1) of ``dens`` x cell volume,
    read ``chunk_blocks`` blocks at a time; stars and sinks from the particle columns
    ``csgm`` and ``mass`` (or the stars from ``stars{NNNN}.amuse``).

    Returns
    -------
    dict
        time_myr, center_pc (domain centre), n_gas (leaf cells), n_stars,
        gas_mass_msun, star_mass_msun, n_sinks: the keys of the STARFORGE summary, and
        the values :func:`read_snapshot` gives (masses to rounding).
    """
    path, is_plot, part_path = _locate(path, star_source, particle_file)
    _, chk_particles, _ = flash.check_files(path, part_path)
    n_gas, m_gas, lo, hi = flash_cells.leaf_gas_summary(path, chunk_blocks=chunk_blocks)
    counts = particle_counts(path, is_plot, part_path, chk_particles, star_source)
    n_stars, m_star, n_sinks = counts
    return {
        "time_myr": read_time_myr(path),
        "center_pc": (0.5 * (lo + hi)).tolist(),
        "n_gas": n_gas,
        "n_stars": n_stars,
        "gas_mass_msun": m_gas,
        "star_mass_msun": m_star,
        "n_sinks": n_sinks,
    }


def read_stars(
    path,
    *,
    center=None,
    star_source="particles",
    particle_file=AUTO,
    engine=DEFAULT_ENGINE,
    **_options,
):
    """Read only the stars, sinks, time and centre of a TORCH output (h5py, no grid data).

    Reads the particle file (or the checkpoint's particles, or ``stars{NNNN}.amuse``)
    and the plot file's scalars and runtime parameters (time, domain); the gas is empty
    (zero-length arrays). Stars, sinks, time and centre are those :func:`read_snapshot`
    returns with the same options (both engines read the particles this way).

    Parameters
    ----------
    path, center, star_source, particle_file
        As for :func:`read_snapshot`.
    engine : {"h5py", "yt"}
        Accepted for symmetry with :func:`read_snapshot`; recorded in ``meta``.

    Raises
    ------
    SnapshotError
        As :func:`read_snapshot` for the names, headers and particle files.
    """
    check_engine(engine)
    path, is_plot, part_path = _locate(path, star_source, particle_file)
    _, chk_particles, precision = flash.check_files(path, part_path)
    with flash.open_file(path) as f:
        lo, hi = flash.domain_pc(f, path)
        n_blocks = f["node type"].shape[0]
        prescribed = bool(f.attrs.get(PRESCRIBED_ATTRIBUTE, 0))
    meta = {
        "prescribed": prescribed,
        "n_blocks": n_blocks,
        "particle_file": str(part_path) if part_path is not None else None,
        "kind": "plt" if is_plot else "chk",
        "precision": precision,
        "engine": engine,
        "stars_only": True,
    }
    stars, sinks = stars_and_sinks(path, is_plot, part_path, chk_particles, star_source, meta)
    center = 0.5 * (lo + hi) if center is None else np.asarray(center, float).reshape(3)
    return Snapshot(
        path=path,
        code=CODE,
        time=read_time_myr(path),
        gas=GasData.empty(),
        stars=stars,
        center=center,
        sinks=sinks,
        meta=meta,
    )


def read_gas_chunks(
    path,
    *,
    rows,
    gas_fields=None,
    star_source="particles",
    particle_file=AUTO,
    engine=DEFAULT_ENGINE,
    **_options,
):
    """The leaf cells of a TORCH output in chunks of whole blocks, at most ``rows``
    cells (at least one block), read on iteration: the gas of :func:`read_snapshot`
    (h5py engine) a chunk at a time
    (:class:`dcaf_extract.formats.flash_chunks.GridChunks`); None for ``engine="yt"``.
    """
    check_engine(engine)
    if engine != "h5py":
        return None
    path, _, part_path = _locate(path, star_source, particle_file)
    has_gpot, _, _ = flash.check_files(path, part_path)
    return flash_chunks.grid_chunks(path, has_gpot, gas_fields=gas_fields, rows=rows)


def read_snapshot(
    path,
    *,
    center=None,
    star_source="particles",
    particle_file=AUTO,
    with_bgpt=False,
    engine=DEFAULT_ENGINE,
):
    """Read one TORCH output into D-CAF units.

    Parameters
    ----------
    path : path-like
        The plot file (``*_hdf5_plt_cnt_NNNN``) or checkpoint (``*_hdf5_chk_NNNN``).
    center : (3,) float or None
        Analysis centre, pc; None = the domain centre.
    star_source : {"particles", "amuse"}
        Stars from the FLASH particles (``csgm == 0``) or from ``stars{NNNN}.amuse``.
    particle_file : path-like, None or AUTO
        The plot file's particle file; None: the plot file has none and holds no stars
        or sinks (FLASH before the run's first particle). Default :data:`AUTO`: the
        particle file at the plot file's time (same output number first), an error if
        there is none. :class:`~dcaf_extract.snapshot.series.SnapshotSeries` passes each plot file
        the one its scan paired it with (:func:`scan`).
    with_bgpt : bool
        Also return the stellar potential on the grid, ``meta["bgpt"]`` ((km/s)^2).
    engine : {"h5py", "yt"}
        Read straight from the leaf blocks with h5py (default: faster, less memory), or
        through yt's FLASH frontend (the same cells in block order, tested against h5py).

    Returns
    -------
    Snapshot
        Gas = leaf cells; ``sinks`` = FLASH particles with ``csgm != 0``.

    Raises
    ------
    SnapshotError
        Naming the file: missing/truncated/non-HDF5 files, a missing particle or AMUSE
        file, no ``dens``, NaN particle positions, leaf cells that do not tile the domain.
    """
    check_engine(engine)
    path, is_plot, part_path = _locate(path, star_source, particle_file)
    has_gpot, chk_particles, precision = flash.check_files(path, part_path)
    gas, grid = flash_cells.read_gas(path, part_path, has_gpot, with_bgpt=with_bgpt, engine=engine)
    with flash.open_file(path) as f:
        prescribed = bool(f.attrs.get(PRESCRIBED_ATTRIBUTE, 0))
    meta = {
        "prescribed": prescribed,
        "sources": grid["sources"],
        "n_blocks": grid["n_blocks"],
        "n_leaves": grid["n_leaves"],
        "max_level": grid["max_level"],
        "particle_file": str(part_path) if part_path is not None else None,
        "kind": "plt" if is_plot else "chk",
        "precision": precision,
        "engine": engine,
    }
    stars, sinks = stars_and_sinks(path, is_plot, part_path, chk_particles, star_source, meta)
    if grid["bgpt"] is not None:
        meta["bgpt"] = grid["bgpt"]
    lo, hi = grid["lo"], grid["hi"]
    center = 0.5 * (lo + hi) if center is None else np.asarray(center, float).reshape(3)
    return Snapshot(
        path=path,
        code=CODE,
        time=read_time_myr(path),
        gas=gas,
        stars=stars,
        center=center,
        sinks=sinks,
        meta=meta,
    )
