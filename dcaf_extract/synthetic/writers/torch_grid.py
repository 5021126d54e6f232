"""The grid variables of a synthetic TORCH snapshot: cell-averaged gas density, the gas
potential and the stars' potential (``dens``, ``gpot``, ``bgpt``), block by block.

Blocks are evaluated one at a time (depth first, each parent restricted from its
children once they are done) and written in runs, so memory stays bounded. Units pc,
Msun, km/s inside; cgs in the file.
"""

import numpy as np

from dcaf_extract.formats.flash import DENS_CGS_PER_MSUN_PC3, ERG_PER_G_PER_KMS2
from dcaf_extract.models import plummer
from dcaf_extract.models.clouds import point_mass_potential
from dcaf_extract.synthetic.writers.paramesh import restrict

__all__ = ["PlummerField", "leaf_fields", "write_variables"]


class PlummerField:
    """The analytic Plummer gas of the default writer (positions relative to its centre)."""

    def __init__(self, mass, scale_radius):
        self.mass, self.a = float(mass), float(scale_radius)

    def density(self, rel):
        r = np.linalg.norm(rel, axis=-1)
        return plummer.density(r, self.mass, self.a)

    def potential(self, rel):
        return plummer.potential(np.linalg.norm(rel, axis=-1), self.mass, self.a)

    def gravity(self, rel):
        return plummer.gravity(rel, self.mass, self.a)


def leaf_fields(lo, size, nxb, subsample, gas_center, field, src_pos, src_mass, eps, dtype):
    """Cell-averaged density (Msun/pc^3), gas and stellar potential ((km/s)^2), (z, y, x)."""
    dx = size / nxb
    edges = (np.arange(nxb) + 0.5) * dx
    # cell centres relative to the gas centre, axis order (z, y, x) as FLASH stores them
    zc, yc, xc = np.meshgrid(
        lo[2] + edges - gas_center[2],
        lo[1] + edges - gas_center[1],
        lo[0] + edges - gas_center[0],
        indexing="ij",
    )
    centres = np.stack([xc, yc, zc], axis=-1)
    off = ((np.arange(subsample) + 0.5) / subsample - 0.5) * dx
    shifts = np.stack(np.meshgrid(off, off, off, indexing="ij"), axis=-1).reshape(-1, 1, 1, 1, 3)
    points = centres[None] + shifts  # every sub-sample of every cell, one call
    if hasattr(field, "cell_density"):  # a field that knows its cell averages
        dens = field.cell_density(points, centres, dx)
    else:
        dens = field.density(points.reshape(-1, 3)).reshape(-1, nxb, nxb, nxb).mean(axis=0)
    gpot = field.potential(centres).reshape(dens.shape)
    bgpt = np.zeros_like(gpot)
    if src_mass is not None and len(src_mass):
        cells = (centres + gas_center).reshape(-1, 3)
        bgpt = point_mass_potential(cells, src_pos, src_mass, softening=eps, dtype=dtype)
        bgpt = bgpt.reshape(gpot.shape)
    return dens, gpot, bgpt


#: Blocks the writer holds before writing them (in contiguous runs): h5py's cost per
#: write call, not the bytes, dominated writing a block at a time.
_WRITE_BUFFER_BLOCKS = 512


def write_variables(f, tree, *, nxb, dtype, subsample, gas_center, field, src, eps):
    shape = (tree.n, nxb, nxb, nxb)
    names = ("dens", "gpot", "bgpt")
    dsets = {name: f.create_dataset(name, shape=shape, dtype=dtype) for name in names}
    scale = {"dens": DENS_CGS_PER_MSUN_PC3, "gpot": ERG_PER_G_PER_KMS2, "bgpt": ERG_PER_G_PER_KMS2}
    src_pos, src_mass = src
    pending = {}  # block index -> its three arrays in file units

    def flush():
        order = sorted(pending)
        runs = np.split(order, np.flatnonzero(np.diff(order) != 1) + 1)
        for run in runs:
            a, b = int(run[0]), int(run[-1]) + 1
            for v, name in enumerate(names):
                dsets[name][a:b] = np.stack([pending[n][v] for n in range(a, b)])
        pending.clear()

    def block(n):
        """Compute (and queue) block n; return its float64 data in D-CAF units."""
        if tree.node_type[n] == 1:
            data = leaf_fields(
                tree.lo[n], tree.size[n], nxb, subsample, gas_center, field, src_pos, src_mass,
                eps, dtype,
            )  # fmt: skip
        else:
            kids = [block(c) for c in tree.children[n]]
            data = tuple(restrict([k[v] for k in kids], nxb) for v in range(3))
        pending[n] = []
        for name, values in zip(names, data, strict=True):
            cgs = (values * scale[name]).astype(dtype)
            pending[n].append(cgs)
            lo, hi = extrema[name]
            extrema[name] = (min(lo, float(cgs.min())), max(hi, float(cgs.max())))
        if len(pending) >= _WRITE_BUFFER_BLOCKS:
            flush()
        return data

    extrema = {name: (np.inf, -np.inf) for name in dsets}
    for n in np.flatnonzero(tree.parent < 0):
        block(n)
    if pending:
        flush()
    for name, (lo, hi) in extrema.items():  # FLASH stores each variable's range
        dsets[name].attrs["minimum"] = np.float64(lo)
        dsets[name].attrs["maximum"] = np.float64(hi)
