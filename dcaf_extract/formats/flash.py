"""FLASH 4 HDF5 outputs: plot files, checkpoints and particle files (h5py, or yt).

FLASH writes a plot file ``<base>_hdf5_plt_cnt_NNNN`` (the grid variables) and, once the
run holds particles, a particle file ``<base>_hdf5_part_NNNN``, numbered on a counter of
its own: a plot file's particle file is the one at its time (:func:`pair_particle_files`,
:func:`find_particle_file`; the same number first). A checkpoint ``<base>_hdf5_chk_NNNN``
holds both. A particle file without particles may lack ``tracer particles`` and
``particle names`` (FLASH then writes ``localnp`` only). FLASH is cgs; the conversions
here use astropy's constants (IAU nominal Msun, pc, Julian Myr).

Gas (:func:`read_gas`): the leaf cells of the PARAMESH grid. yt's FLASH frontend masks
every cell covered by a finer block (parent blocks hold restricted copies of their
children), so each volume is counted once, and the cell volumes are checked to add up
to the domain volume. Position = cell centre, mass = ``dens`` x cell volume, density
``dens``, potential ``gpot`` (the gas self-gravity potential; ``bgpt``, the stars'
potential on the grid, on request), smoothing length = cell edge. ``engine="h5py"``
reads the leaf blocks (``node type`` 1) straight from the file, faster and with less
memory; ``engine="yt"`` reads them through yt's FLASH frontend (the tests check the two
against each other). The TORCH reader (:mod:`dcaf_extract.formats.torch`) is built on
this module.
"""

import glob
import logging
import re
from pathlib import Path

import h5py
import numpy as np

from dcaf_extract.snapshot.validation import Source, check_gas

from ..snapshot import GasData, SnapshotError, SnapshotValueError
from .membership import dangling_link, problem_of
from .yt_support import quiet_yt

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
    "leaf_gas_summary",
    "n_particles",
    "open_file",
    "pair_particle_files",
    "particle_file_for",
    "particle_problem",
    "read_cells_h5py",
    "read_cells_yt",
    "read_gas",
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


_GRID_SOURCE_NAMES = {
    "gas.position": "bounding box",
    "gas.smoothing_length": "bounding box",
    "gas.density": "dens",
    "gas.mass": "dens",
    "gas.potential": "gpot",
    "gas.velocity": "velx, vely, velz",
}
#: The gas velocity variables (cm/s), read where a file holds all three (checkpoints
#: always do; plot files when the run lists them among its plot variables).
VELOCITY_VARIABLES = ("velx", "vely", "velz")
#: cm/s per km/s.
_CMS_PER_KMS = 1e5


def has_velocities(f):
    """Whether an open FLASH file holds the three gas velocity variables, shaped like
    ``dens``."""
    names = [n.decode("ascii", "ignore").strip() for n in f["unknown names"][:].ravel()]
    return all(
        v in names and v in f and f[v].shape == f["dens"].shape and f[v].dtype.kind == "f"
        for v in VELOCITY_VARIABLES
    )


def block_locator(path, ncell):
    """``where(row)`` for a leaf-cell row: the FLASH block (row of the 4-D datasets) it is in.

    Rows are leaf cells in block order, ``ncell`` per block (both engines); the block
    numbers are looked up in ``node type`` only when a message needs one.
    """

    def where(row):
        try:
            with h5py.File(path, "r") as f:
                leaves = np.flatnonzero(f["node type"][:] == 1)
            return f"block {int(leaves[row // ncell])} (leaf cell {row})"
        except (OSError, IndexError, KeyError):
            return f"leaf cell {row}"

    return where


def read_cells_yt(path, part_path, has_gpot, with_bgpt):
    """Leaf cells through yt's FLASH frontend (cgs arrays, converted in place; domain pc)."""
    from yt.frontends.flash.api import FLASHDataset

    def cgs(ad, field, unit):
        # yt's own buffer converted in place to ``unit`` (the factor ``to_value`` uses;
        # 1 for FLASH's cgs code units), then dropped from yt's cache: no copy is kept
        arr = ad[field]
        data = arr.ndview if arr.dtype == np.float64 else arr.ndview.astype(np.float64)
        if not arr.units.is_dimensionless:
            from unyt import Unit

            factor, _ = arr.units.get_conversion_factor(
                Unit(unit, registry=arr.units.registry), data.dtype
            )
            if factor != 1.0:
                data *= factor
        ad.field_data.pop(field, None)
        return data

    try:
        with quiet_yt():
            kwargs = {"particle_filename": str(part_path)} if part_path is not None else {}
            ds = FLASHDataset(str(path), **kwargs)
            try:
                ad = ds.all_data()
                first = cgs(ad, ("index", "x"), "cm")
                x = np.empty((len(first), 3))
                x[:, 0] = first
                del first
                for k, a in ((1, "y"), (2, "z")):
                    x[:, k] = cgs(ad, ("index", a), "cm")
                x /= PC_CM
                dx = cgs(ad, ("index", "dx"), "cm")
                dx /= PC_CM
                out = {
                    "x": x,
                    "dx": dx,
                    "vol": cgs(ad, ("index", "cell_volume"), "cm**3"),
                    "dens": cgs(ad, ("flash", "dens"), "g/cm**3"),
                    "gpot": None,
                    "bgpt": None,
                }
                if has_gpot:
                    gpot = cgs(ad, ("flash", "gpot"), "cm**2/s**2")
                    gpot /= ERG_PER_G_PER_KMS2
                    out["gpot"] = gpot
                out["vel"] = None
                if all(("flash", v) in ds.field_list for v in VELOCITY_VARIABLES):
                    vel = np.empty((len(dx), 3))
                    for k, v in enumerate(VELOCITY_VARIABLES):
                        vel[:, k] = cgs(ad, ("flash", v), "cm/s")
                    vel /= _CMS_PER_KMS
                    out["vel"] = vel
                if with_bgpt and ("flash", "bgpt") in ds.field_list:
                    # erg/g in the file; yt does not know the field, so it has no units
                    out["bgpt"] = np.asarray(ad["flash", "bgpt"].d) / ERG_PER_G_PER_KMS2
                ad.field_data.clear()
                out["lo"] = ds.domain_left_edge.to_value("cm") / PC_CM
                out["hi"] = ds.domain_right_edge.to_value("cm") / PC_CM
                out["n_blocks"] = int(ds.index.num_grids)
                out["n_leaves"] = int(sum(not g.Children for g in ds.index.grids))
                out["max_level"] = int(ds.index.max_level) + 1
            finally:
                if ds._particle_handle is not ds._handle:
                    ds._particle_handle.close()
                ds.close()
    except SnapshotError:
        raise
    except (OSError, KeyError, ValueError, RuntimeError, IndexError) as exc:
        raise SnapshotError(
            f"{path}: yt could not read this FLASH file ({type(exc).__name__}: {exc})"
        ) from exc
    return out


def domain_pc(f, path):
    """Domain edges (pc) from the runtime parameters xmin .. zmax (cm)."""
    lo_cm = np.array([float(scalar(f, "real runtime parameters", f"{a}min", path)) for a in "xyz"])
    hi_cm = np.array([float(scalar(f, "real runtime parameters", f"{a}max", path)) for a in "xyz"])
    return lo_cm / PC_CM, hi_cm / PC_CM


def read_cells_h5py(path, part_path, has_gpot, with_bgpt, *, chunk_blocks=256):
    """Leaf cells straight from the HDF5 datasets, chunk by chunk, into preallocated arrays.

    Each output array is allocated once at its final size (float64, n_leaf_cells rows) and
    filled chunk by chunk; units are converted in place. Peak memory is the outputs plus
    one chunk of ``chunk_blocks`` blocks.
    """
    with open_file(path) as f:
        node = f["node type"][:]
        leaves = np.flatnonzero(node == 1)
        bbox = f["bounding box"][:]  # (nblocks, 3, 2), cm
        nz, ny, nx = f["dens"].shape[1:]
        ncell = nx * ny * nz
        names = ["dens"] + (["gpot"] if has_gpot else [])
        if with_bgpt and "bgpt" in f:
            names.append("bgpt")
        if has_velocities(f):
            names.extend(VELOCITY_VARIABLES)
        n = len(leaves) * ncell
        cat = {name: np.empty(n) for name in [*names, "dx", "vol"]}
        cat["x"] = np.empty((n, 3))
        ii = (np.arange(nx) + 0.5) / nx
        jj = (np.arange(ny) + 0.5) / ny
        kk = (np.arange(nz) + 0.5) / nz
        for start in range(0, len(leaves), chunk_blocks):
            idx = leaves[start : start + chunk_blocks]
            rows = slice(start * ncell, (start + len(idx)) * ncell)
            lo, width = bbox[idx, :, 0], bbox[idx, :, 1] - bbox[idx, :, 0]
            for name in names:
                # one contiguous slab per chunk (parents in between are few), then select
                slab = f[name][idx[0] : idx[-1] + 1]
                cat[name][rows] = slab[idx - idx[0]].ravel()
            shape = (len(idx), nz, ny, nx)
            xs = lo[:, 0, None, None, None] + width[:, 0, None, None, None] * ii
            ys = lo[:, 1, None, None, None] + width[:, 1, None, None, None] * jj[:, None]
            zs = lo[:, 2, None, None, None] + width[:, 2, None, None, None] * kk[:, None, None]
            for k, a in enumerate((xs, ys, zs)):
                cat["x"][rows, k] = np.broadcast_to(a, shape).ravel()
            cell = width / np.array([nx, ny, nz])
            cat["dx"][rows] = np.repeat(cell[:, 0], ncell)
            cat["vol"][rows] = np.repeat(cell.prod(axis=1), ncell)
        cat["x"] /= PC_CM
        cat["dx"] /= PC_CM
        for name in ("gpot", "bgpt"):
            if name in cat:
                cat[name] /= ERG_PER_G_PER_KMS2
        vel = None
        if "velx" in cat:
            vel = np.column_stack([cat.pop(v) for v in VELOCITY_VARIABLES])
            vel /= _CMS_PER_KMS
        lo_pc, hi_pc = domain_pc(f, path)
        levels = f["refine level"][:]
    return {
        "x": cat["x"],
        "dx": cat["dx"],
        "vol": cat["vol"],
        "dens": cat["dens"],
        "gpot": cat.get("gpot"),
        "bgpt": cat.get("bgpt"),
        "vel": vel,
        "lo": lo_pc,
        "hi": hi_pc,
        "n_blocks": len(node),
        "n_leaves": len(leaves),
        "max_level": int(levels.max()) if len(levels) else 0,
    }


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


def leaf_gas_summary(path, *, chunk_blocks=1024):
    """(leaf cells, gas mass in Msun, domain lo, domain hi in pc) of a grid file (h5py).

    Gas mass = sum over the leaf blocks (``node type`` 1) of ``dens`` x cell volume, read
    ``chunk_blocks`` blocks at a time: what :func:`read_gas` gives, to rounding.
    """
    with open_file(path) as f:
        leaves = np.flatnonzero(f["node type"][:] == 1)
        bbox = f["bounding box"][:]
        nz, ny, nx = f["dens"].shape[1:]
        dens = f["dens"]
        m_gas = 0.0
        for start in range(0, len(leaves), chunk_blocks):
            idx = leaves[start : start + chunk_blocks]
            slab = dens[idx[0] : idx[-1] + 1][idx - idx[0]]
            block_mass = slab.reshape(len(idx), -1).sum(axis=1, dtype=np.float64)
            cell_vol = np.prod(bbox[idx, :, 1] - bbox[idx, :, 0], axis=1) / (nx * ny * nz)
            m_gas += float(np.dot(block_mass, cell_vol))
        lo, hi = domain_pc(f, path)
    return int(len(leaves) * nx * ny * nz), m_gas / MSUN_G, lo, hi


def read_gas(path, part_path, has_gpot, *, with_bgpt=False, engine="h5py"):
    """The leaf cells of a plot file or checkpoint as checked gas, D-CAF units.

    ``has_gpot`` is :func:`check_files`'s answer; ``engine`` "h5py" reads the leaf
    blocks straight from the file, "yt" through yt's FLASH frontend (``part_path``, the
    plot file's particle file, is given to yt with it).

    Returns
    -------
    (GasData, dict)
        The gas; and ``lo``, ``hi`` (domain edges, pc), ``bgpt`` (the stars' potential
        on the grid, (km/s)^2, or None), ``n_blocks``, ``n_leaves``, ``max_level`` and
        ``sources`` (gas array -> the dataset it is made of).

    Raises
    ------
    SnapshotValueError
        Naming the block of a bad value, or when the leaf cells do not tile the domain.
    """
    read = read_cells_yt if engine == "yt" else read_cells_h5py
    grid = read(path, part_path, has_gpot, with_bgpt)
    domain_lo, domain_hi = grid["lo"], grid["hi"]
    x, dx, vol_cm3, dens_cgs = grid.pop("x"), grid.pop("dx"), grid.pop("vol"), grid.pop("dens")
    gpot = grid.pop("gpot")
    vel = grid.pop("vel", None)
    ncell = len(dens_cgs) // max(grid["n_leaves"], 1)
    where = block_locator(path, ncell)
    grid_sources = {
        "position": Source(path, "bounding box", where=where),
        "smoothing_length": Source(path, "bounding box", where=where),
        "density": Source(path, "dens", where=where),
        "mass": Source(path, "dens", where=where),
        "potential": Source(path, "gpot", where=where),
        "velocity": Source(path, "velx, vely, velz", where=where),
    }
    # cell sizes and densities first (the masses are made of them)
    check_gas(
        {
            "position": x,
            "mass": dens_cgs,
            "density": dens_cgs,
            "smoothing_length": dx,
            "potential": gpot,
            "velocity": vel,
        },
        path=path,
        sources=grid_sources,
    )
    total = vol_cm3.sum()
    domain = np.prod((domain_hi - domain_lo) * PC_CM)
    if not np.isclose(total, domain, rtol=1e-9):
        raise SnapshotValueError(
            path,
            "bounding box",
            f"leaf cells cover {total / domain:.6g} of the domain (a broken block tree)",
        )
    # in place: mass = dens * vol / Msun (in the cell-volume buffer), density in Msun/pc^3
    mass = vol_cm3
    mass *= dens_cgs
    mass /= MSUN_G
    density = dens_cgs
    density /= DENS_CGS_PER_MSUN_PC3
    gas = GasData(
        position=x,
        mass=mass,
        density=density,
        potential=gpot,
        velocity=vel,
        smoothing_length=dx,
    )
    grid["sources"] = dict(_GRID_SOURCE_NAMES)
    return gas, grid
