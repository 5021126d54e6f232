"""The gas of a GADGET-family HDF5 snapshot in bounded chunks of rows (h5py).

A snapshot too large to hold whole (10^7-10^8 particles) is analysed chunk by chunk
(:mod:`dcaf_extract.analysis.gas_sweep`): :func:`gas_chunks` returns a
:class:`GasChunks`, which reads the gas fields again on every iteration, at most
``rows`` rows of one file at a time, each chunk converted and checked exactly as
:func:`dcaf_extract.formats.gadget_read.read_snapshot` converts and checks the whole
arrays (the same float64 values bit for bit: HDF5 converts the stored type while it
reads, then the code unit is applied in place). Units as there: pc, Msun, km/s.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from dcaf_extract.snapshot.validation import Source, check_gas

from ..snapshot import GasData, SnapshotError
from .gadget import GAS_TYPE, open_file, read_header, snapshot_files
from .gadget_layout import validate_layout
from .gadget_read import check_gas_fields, gas_field_columns

__all__ = ["GasChunks", "gas_chunks"]

_GAS_GROUP = f"PartType{GAS_TYPE}"


@dataclass(frozen=True)
class GasChunks:
    """The gas of one snapshot as chunks of at most ``rows`` rows, read on iteration.

    Iterating yields ``(start, GasData)``: the chunk's first row in the whole gas (file
    by file, as :func:`dcaf_extract.formats.gadget_read.read_snapshot` concatenates
    them) and its arrays. Iterate as often as needed: each iteration reads the files
    again.

    Attributes
    ----------
    path : Path
        The snapshot.
    n : int
        Gas elements in all.
    rows : int
        Largest chunk.
    fields : tuple of str
        The gas arrays each chunk holds (``position``, ``mass``, ``density`` and the
        optional fields asked for and present).
    """

    path: object
    n: int
    rows: int
    fields: tuple
    _files: tuple
    _counts: tuple
    _columns: dict
    _mass_table: float | None
    check: bool = True

    def __iter__(self):
        start = 0
        for f_path, count in zip(self._files, self._counts, strict=True):
            if count:
                yield from self._file_chunks(f_path, count, start)
            start += count

    def select(self, fields):
        """The same chunks with only ``fields`` (position, mass and density always)."""
        keep = {k: v for k, v in self._columns.items() if k in fields or k in _ALWAYS}
        return GasChunks(
            self.path,
            self.n,
            self.rows,
            tuple(k for k in self.fields if k in keep),
            self._files,
            self._counts,
            keep,
            self._mass_table,
            self.check,
        )

    def unchecked(self):
        """The same chunks read without checking their values again (for a later sweep
        over chunks an earlier one checked)."""
        return dataclasses.replace(self, check=False)

    def _file_chunks(self, f_path, count, start):
        with open_file(f_path) as f:
            group = f[_GAS_GROUP]
            for key, (name, _, _) in self._columns.items():
                if key == "mass" and self._mass_table is not None:
                    continue
                if name not in group or group[name].shape[0] != count:
                    have = group[name].shape if name in group else "no such dataset"
                    raise SnapshotError(
                        f"{f_path}: {_GAS_GROUP}/{name}: {have}, expected {count} rows "
                        "(the Header's NumPart_ThisFile)"
                    )
            for a in range(0, count, self.rows):
                b = min(count, a + self.rows)
                arrays, sources = {}, {}
                for key, (name, unit, _) in self._columns.items():
                    if key == "mass" and self._mass_table is not None:
                        arrays[key] = np.full(b - a, self._mass_table)
                        sources[key] = [Source(f_path, f"Header/MassTable[{GAS_TYPE}]", -a)]
                        continue
                    d = group[name]
                    out = np.empty((b - a, *d.shape[1:]), dtype=np.float64)
                    d.read_direct(out, source_sel=np.s_[a:b])
                    out *= unit
                    arrays[key] = out
                    # row j of the chunk is row a + j of the dataset
                    sources[key] = [Source(f_path, f"{_GAS_GROUP}/{name}", -a)]
                if self.check:
                    check_gas(arrays, path=self.path, sources=sources)
                yield start + a, GasData(**arrays)


_ALWAYS = ("position", "mass", "density")


def gas_chunks(path, dialect, *, gas_fields=None, rows=1 << 22):
    """The gas of one snapshot as a :class:`GasChunks` of at most ``rows`` rows.

    Parameters
    ----------
    path : path-like
        A snapshot file or multi-file snapshot directory.
    dialect : GadgetDialect
        The code's dialect (:mod:`dcaf_extract.formats.gadget`).
    gas_fields : iterable of str, optional
        The optional gas fields (default all present).
    rows : int
        Largest chunk, rows (> 0).

    Raises
    ------
    SnapshotError
        As :func:`dcaf_extract.formats.gadget_read.read_snapshot` for the header and
        layout; on iteration for a dataset of the wrong length or a bad value.
    """
    if int(rows) != rows or rows < 1:
        raise ValueError(f"rows must be a positive integer, got {rows!r}")
    wanted = check_gas_fields(gas_fields)
    files = snapshot_files(path, dialect)
    layout = validate_layout(files, dialect)
    units = dialect.units.from_header(read_header(files[0], dialect), path=files[0])
    columns = {
        key: (name, unit, target)
        for key, (name, unit, target) in gas_field_columns(layout, units, wanted).items()
    }
    table = None
    if layout.gas_mass_table is not None:
        table = float(layout.gas_mass_table * units.mass_msun)
    return GasChunks(
        path,
        int(layout.n_gas),
        int(rows),
        tuple(columns),
        tuple(files),
        tuple(int(c) for c in layout.gas_counts),
        columns,
        table,
    )
