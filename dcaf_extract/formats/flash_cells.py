"""The gas of a FLASH 4 plot file or checkpoint: its PARAMESH leaf cells (h5py, or yt).

Parent blocks (``node type`` 2 or 3) hold restricted copies of their children's data,
so only the leaf blocks (``node type`` 1) count, and their cell volumes must add up to
the domain's. Position = cell centre, mass = ``dens`` x cell volume, density ``dens``,
potential ``gpot`` (``bgpt``, the stars' potential on the grid, on request), velocity
``velx``, ``vely``, ``velz`` where the file holds them, smoothing length = cell edge.
``engine="h5py"`` reads the leaf blocks straight from the file; ``engine="yt"`` through
yt's FLASH frontend (the tests check the two against each other). The files, their
checks and the particles are :mod:`dcaf_extract.formats.flash`'s.
"""

import h5py
import numpy as np

from dcaf_extract.snapshot.validation import Source, check_gas

from ..snapshot import GasData, SnapshotError, SnapshotValueError
from .flash import (
    DENS_CGS_PER_MSUN_PC3,
    ERG_PER_G_PER_KMS2,
    KMS_CMS,
    MSUN_G,
    PC_CM,
    domain_pc,
    open_file,
)
from .yt_support import quiet_yt

__all__ = [
    "VELOCITY_VARIABLES",
    "block_locator",
    "cell_sources",
    "has_velocities",
    "leaf_gas_summary",
    "read_cells_h5py",
    "read_cells_yt",
    "read_gas",
]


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
                    vel /= KMS_CMS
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
            vel /= KMS_CMS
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


def cell_sources(path, where):
    """Gas array -> the :class:`Source` of the leaf cells' rows (``where(row)`` names a
    row's block), for the messages of ``check_gas``."""
    return {
        "position": Source(path, "bounding box", where=where),
        "smoothing_length": Source(path, "bounding box", where=where),
        "density": Source(path, "dens", where=where),
        "mass": Source(path, "dens", where=where),
        "potential": Source(path, "gpot", where=where),
        "velocity": Source(path, "velx, vely, velz", where=where),
    }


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
    grid_sources = cell_sources(path, block_locator(path, ncell))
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
