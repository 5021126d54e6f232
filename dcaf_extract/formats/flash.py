"""FLASH 4 HDF5 outputs: plot files, checkpoints and particle files (h5py, or yt).

FLASH writes a plot file ``<base>_hdf5_plt_cnt_NNNN`` (the grid variables) and, once the
run holds particles, a particle file ``<base>_hdf5_part_NNNN``, numbered on a counter of
its own: a plot file's particle file is the one at its time (:func:`pair_particle_files`,
:func:`find_particle_file`; the same number first). A checkpoint ``<base>_hdf5_chk_NNNN``
holds both. A particle file without particles may lack ``tracer particles`` and
``particle names`` (FLASH then writes ``localnp`` only). FLASH is cgs; the conversions
here use astropy's constants (IAU nominal Msun, pc, Julian Myr).

Gas: the leaf cells of the PARAMESH grid, read by :mod:`dcaf_extract.formats.flash_cells`.
The TORCH reader (:mod:`dcaf_extract.formats.torch`) is built on these two modules.
"""

import glob
import logging
import re
from pathlib import Path

import h5py
import numpy as np

from ..snapshot import SnapshotError, SnapshotValueError
from .membership import dangling_link, problem_of

__all__ = [
    "AUTO",
    "DENS_CGS_PER_MSUN_PC3",
    "ERG_PER_G_PER_KMS2",
    "GRID_RE",
    "KMS_CMS",
    "MSUN_G",
    "MYR_S",
    "PART_RE",
    "PC_CM",
    "TIME_DATASET",
    "check_files",
    "domain_pc",
    "find_particle_file",
    "grid_problem",
    "n_particles",
    "open_file",
    "pair_particle_files",
    "particle_file_for",
    "particle_problem",
    "read_particle_columns",
    "read_time_myr",
    "same_time",
    "scalar",
]

log = logging.getLogger(__name__)

#: The header entry a snapshot's time is read from (named in errors).
TIME_DATASET = "real scalars: time"

#: Solar mass in g (IAU 2015 nominal, astropy.constants.M_sun).
MSUN_G = 1.988409870698051e33
#: Parsec in cm (astropy.units.pc).
PC_CM = 3.085677581491367e18
#: Megayear in s (Julian year, astropy.units.Myr).
MYR_S = 3.15576e13
#: km/s in cm/s.
KMS_CMS = 1.0e5
#: (km/s)^2 in erg/g.
ERG_PER_G_PER_KMS2 = KMS_CMS**2
#: Msun/pc^3 in g/cm^3.
DENS_CGS_PER_MSUN_PC3 = MSUN_G / PC_CM**3


#: A plot file or checkpoint name (base name, kind, output number).
GRID_RE = re.compile(r"^(?P<base>.+)_hdf5_(?P<kind>plt_cnt|chk)_(?P<num>\d+)$")
#: A particle file name (base name, output number).
PART_RE = re.compile(r"^(?P<base>.+)_hdf5_part_(?P<num>\d+)$")
_REQUIRED_GRID = ("bounding box", "refine level", "node type", "gid", "unknown names")
_REQUIRED_PARTICLES = ("particle names", "tracer particles", "localnp")


class _Auto:
    def __repr__(self):
        return "AUTO"

    def __reduce__(self):
        return "AUTO"


#: ``particle_file=AUTO``: find the particle file of a plot file by its name and time.
AUTO = _Auto()


def particle_file_for(path):
    """The particle file that belongs with a plot file (None for checkpoints)."""
    path = Path(path)
    m = GRID_RE.match(path.name)
    if m is None or m["kind"] != "plt_cnt":
        return None
    return path.with_name(f"{m['base']}_hdf5_part_{m['num']}")


def grid_problem(path):
    """(problem or None, time in Myr or None) of a plot file or checkpoint (h5py)."""
    dangling = dangling_link(path)
    if dangling:
        return dangling, None
    if not path.is_file():
        return "not a regular file", None
    try:
        with open_file(path) as f:
            missing = [n for n in ("bounding box", "real scalars") if n not in f]
            if missing:
                return f"HDF5 file without FLASH's {' and '.join(map(repr, missing))}", None
        return None, read_time_myr(path)
    except SnapshotError as exc:
        return problem_of(exc, path), None


def particle_problem(path):
    """(problem or None, time in Myr, number of particles) of a FLASH particle file."""
    dangling = dangling_link(path)
    if dangling:
        return dangling, None, 0
    try:
        with open_file(path) as g:
            missing = [n for n in ("localnp", "real scalars") if n not in g]
            if "bounding box" in g:
                return "a FLASH grid file named like a particle file", None, 0
            if missing:
                return f"FLASH particle file lacks {', '.join(map(repr, missing))}", None, 0
            n = n_particles(g)
        return None, read_time_myr(path), n
    except SnapshotError as exc:
        return problem_of(exc, path), None, 0


def same_time(a, b):
    return a is not None and b is not None and np.isclose(a, b, rtol=1e-12, atol=0.0)


def open_file(path):
    path = Path(path)
    if not path.exists():
        raise SnapshotError(f"{path}: file not found")
    try:
        return h5py.File(path, "r")
    except (OSError, ValueError) as exc:
        raise SnapshotError(
            f"{path}: not a readable HDF5 file (empty, truncated or not HDF5: {exc})"
        ) from exc


def _dataset(f, name, path):
    """``f[name]``; a SnapshotError naming it when it is a dangling soft or external link."""
    try:
        return f[name]
    except (KeyError, OSError) as exc:
        raise SnapshotError(
            f"{path}: '{name}' cannot be opened (a dangling soft or external link?): {exc}"
        ) from None


def _check_links(f, names, path):
    """Every one of ``names`` that the file has can be opened."""
    for name in names:
        if name in f:
            _dataset(f, name, path)


def scalar(f, table, name, path):
    if table not in f:
        raise SnapshotError(f"{path}: no '{table}' dataset (not a FLASH file)")
    dset = _dataset(f, table, path)
    fields = dset.dtype.names or ()
    if "name" not in fields or "value" not in fields or dset.ndim != 1:
        raise SnapshotValueError(
            path,
            table,
            f"{dset.dtype} of shape {dset.shape}, not FLASH's table of (name, value) records",
        )
    data = dset[:]
    for row in data:
        if row["name"].decode("ascii", "ignore").strip() == name:
            return row["value"]
    raise SnapshotError(f"{path}: '{table}' has no entry {name!r}")


def read_time_myr(path):
    """Simulation time (Myr) from the ``real scalars`` entry ``time`` (s)."""
    with open_file(path) as f:
        t = float(scalar(f, "real scalars", "time", path)) / MYR_S
    if not np.isfinite(t):
        raise SnapshotValueError(path, TIME_DATASET, f"{t} is not finite")
    return t


def find_particle_file(path):
    """The particle file of a plot file, by name and time (None if there is none).

    The file of the same number when it is at the plot file's time; else any particle
    file of the same run at that time (FLASH's particle file counter can run behind the
    plot file counter: it counts only the files written).

    Raises
    ------
    SnapshotError
        If the particle file of the same number is at another time and no other is at
        the plot file's time.
    """
    path = Path(path)
    guess = particle_file_for(path)
    if guess is None:
        return None
    t_plot = read_time_myr(path)
    t_guess = None
    if guess.exists():
        t_guess = read_time_myr(guess)
        if same_time(t_guess, t_plot):
            return guess
    base = GRID_RE.match(path.name)["base"]
    for other in sorted(path.parent.glob(f"{glob.escape(base)}_hdf5_part_*")):
        if other != guess and PART_RE.match(other.name) and other.is_file():
            try:
                if same_time(read_time_myr(other), t_plot):
                    return other
            except SnapshotError:
                continue
    if t_guess is not None:
        raise SnapshotError(
            f"{guess}: time {t_guess} Myr differs from the plot file's {t_plot} Myr, and no "
            f"other particle file is at {path.name}'s time"
        )
    return None


def check_files(path, part_path):
    """h5py checks before yt sees the files, so errors name the file and the problem."""
    with open_file(path) as f:
        missing = [name for name in _REQUIRED_GRID if name not in f]
        if missing:
            raise SnapshotError(f"{path}: FLASH file lacks {', '.join(repr(m) for m in missing)}")
        _check_links(f, (*_REQUIRED_GRID, "dens", "gpot", *_REQUIRED_PARTICLES), path)
        ndim = _dimensionality(f)
        if ndim is not None and ndim != 3:
            raise SnapshotError(
                f"{path}: a {ndim}-D FLASH run ('integer scalars' dimensionality = {ndim}); "
                "D-CAF reads 3-D runs only"
            )
        names = [n.decode("ascii", "ignore").strip() for n in f["unknown names"][:].ravel()]
        for var in ("dens",):
            if var not in names or var not in f:
                raise SnapshotError(f"{path}: FLASH file has no {var!r} variable")
        nblocks = f["refine level"].shape[0]
        dshape = f["dens"].shape
        if len(dshape) != 4 or dshape[0] != nblocks:
            raise SnapshotValueError(
                path, "dens", f"shape {dshape}, expected ({nblocks}, nzb, nyb, nxb)"
            )
        for name, want in (("node type", (nblocks,)), ("bounding box", (nblocks, 3, 2))):
            if f[name].shape != want:
                raise SnapshotValueError(
                    path, name, f"shape {f[name].shape}, expected {want} (one per block)"
                )
        for name in ("dens", "bounding box"):
            if f[name].dtype.kind != "f":
                raise SnapshotValueError(path, name, f"dtype {f[name].dtype} is not floating")
        has_gpot = "gpot" in names and "gpot" in f
        if has_gpot and (f["gpot"].shape != dshape or f["gpot"].dtype.kind != "f"):
            raise SnapshotValueError(
                path,
                "gpot",
                f"{f['gpot'].dtype} of shape {f['gpot'].shape}, expected floats of shape "
                f"{dshape} like 'dens'",
            )
        precision = str(f["dens"].dtype)
        m = GRID_RE.match(Path(path).name)
        if m is not None and m["kind"] == "chk":
            _check_particles_present(f, path)
        chk_particles = "localnp" in f and n_particles(f) > 0
        if chk_particles:
            _check_particle_table(f, path)
    if part_path is not None:
        with open_file(part_path) as g:
            if "bounding box" in g:
                raise SnapshotError(f"{part_path}: is a FLASH grid file, not a particle file")
            _check_links(g, _REQUIRED_PARTICLES, part_path)
            _check_particles_present(g, part_path)
            # a file without particles may have neither (FLASH writes only localnp then)
            required = _REQUIRED_PARTICLES if n_particles(g) else ("localnp",)
            missing = [name for name in required if name not in g]
            if missing:
                raise SnapshotError(
                    f"{part_path}: FLASH particle file lacks {', '.join(map(repr, missing))}"
                )
            if g["localnp"].shape[0] != nblocks:
                raise SnapshotError(
                    f"{part_path}: localnp has {g['localnp'].shape[0]} blocks, "
                    f"the plot file {path.name} has {nblocks}"
                )
            if n_particles(g):
                _check_particle_table(g, part_path)
            t_part = float(scalar(g, "real scalars", "time", part_path))
        t_plot = read_time_myr(path) * MYR_S
        if not np.isclose(t_part, t_plot, rtol=1e-12, atol=0.0):
            raise SnapshotError(
                f"{part_path}: time {t_part / MYR_S} Myr differs from the plot file's "
                f"{t_plot / MYR_S} Myr"
            )
    return has_gpot, chk_particles, precision


def _dimensionality(f):
    """The run's dimensionality from ``integer scalars`` (None where FLASH did not say)."""
    if "integer scalars" not in f:
        return None
    for row in f["integer scalars"][:]:
        if row["name"].decode("ascii", "ignore").strip() == "dimensionality":
            return int(row["value"])
    return None


def _check_particles_present(g, path):
    """``particle names`` and ``tracer particles`` come together, and are there when
    ``localnp`` counts particles (else the particles would be read as none)."""
    has_names, has_table = "particle names" in g, "tracer particles" in g
    counted = int(np.sum(g["localnp"][()], dtype=np.int64)) if "localnp" in g else 0
    if has_names != has_table or (counted > 0 and not has_table):
        present = "'particle names'" if has_names else "no 'particle names'"
        raise SnapshotError(
            f"{path}: {present} but {'a' if has_table else 'no'} 'tracer particles' table"
            + (f", while localnp counts {counted} particles" if counted else "")
            + ": a damaged particle file"
        )


def _check_particle_table(g, path):
    """``tracer particles`` has one column per ``particle names`` entry (h5py metadata)."""
    shape, n_names = g["tracer particles"].shape, g["particle names"].shape[0]
    if len(shape) != 2 or shape[1] != n_names:
        raise SnapshotValueError(
            path,
            "tracer particles",
            f"shape {shape}, expected (n, {n_names}): one column per 'particle names' entry",
        )


def n_particles(g):
    """Rows of ``tracer particles`` in an open FLASH file (0 without the dataset)."""
    if "tracer particles" not in g or "particle names" not in g:
        return 0
    return int(g["tracer particles"].shape[0])


def read_particle_columns(src, columns, *, optional=(), what="a TORCH file"):
    """Particle ``columns`` (and those of ``optional`` present) of a FLASH file, cgs float64.

    Returns None when the file holds no particles.

    Raises
    ------
    SnapshotError
        If a column of ``columns`` is not among the file's ``particle names``.
    """
    with open_file(src) as g:
        if n_particles(g) == 0:
            return None
        pnames = particle_names(g)
        table = g["tracer particles"][:]
    missing = [n for n in columns if n not in pnames]
    if missing:
        raise SnapshotError(f"{src}: particles lack {', '.join(missing)} (not {what}?)")
    wanted = [*columns, *(n for n in optional if n in pnames)]
    return {n: table[:, pnames.index(n)].astype(np.float64) for n in wanted}


def particle_names(g):
    """The ``particle names`` of an open FLASH file (the columns of ``tracer particles``)."""
    # FLASH writes (n, 1) strings; a writer of (n,) strings means the same
    return [n.decode("ascii", "ignore").strip() for n in g["particle names"][:].ravel()]


def pair_particle_files(plots, times, particles):
    """Each plot file's particle file: the one at its time, the same number first.

    Parameters
    ----------
    plots : list of Path
    times : dict
        Plot file -> its time (Myr); plot files missing here are not paired.
    particles : dict
        Readable particle file -> its time (Myr).

    Returns
    -------
    dict
        Plot file -> particle file, for the plot files that have one.
    """
    paired = {}
    by_time = sorted(particles, key=particles.get)
    for path in plots:
        if path not in times:
            continue
        guess = particle_file_for(path)
        if guess in particles and same_time(particles[guess], times[path]):
            paired[path] = guess
            continue
        match = [
            q
            for q in by_time
            if same_time(particles[q], times[path])
            and PART_RE.match(q.name)["base"] == GRID_RE.match(path.name)["base"]
        ]
        if match:
            paired[path] = match[0]
    return paired


def domain_pc(f, path):
    """Domain edges (pc) from the runtime parameters xmin .. zmax (cm)."""
    lo_cm = np.array([float(scalar(f, "real runtime parameters", f"{a}min", path)) for a in "xyz"])
    hi_cm = np.array([float(scalar(f, "real runtime parameters", f"{a}max", path)) for a in "xyz"])
    return lo_cm / PC_CM, hi_cm / PC_CM
