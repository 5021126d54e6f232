"""Reading a GADGET-family HDF5 snapshot into a :class:`~dcaf_extract.snapshot.Snapshot`.

The particle groups are checked first (:mod:`dcaf_extract.formats.gadget_layout`, h5py
metadata); then the stars (``PartType<star_type>``) are read with h5py by both engines, and the gas
(``PartType0``: Coordinates, Masses, Density, and Velocities, SmoothingLength, Potential
where asked for and present) either straight from the files into preallocated float64
arrays (``engine="h5py"``) or through yt's frontend for the code (``engine="yt"``, with
the Header's units as ``unit_base``): the same arrays, bit for bit. Every array is
checked (:mod:`dcaf_extract.snapshot.validation`) against the file and dataset it came from.
"""

import logging
from pathlib import Path

import numpy as np

from dcaf_extract.snapshot.validation import check_gas, check_stars, sources_by_rows

from ..snapshot import (
    PRESCRIBED_ATTRIBUTE,
    GasData,
    Snapshot,
    SnapshotError,
    SnapshotValueError,
    StarData,
)
from . import DEFAULT_ENGINE, check_engine
from .gadget import (
    GAS_TYPE,
    box_size_pc,
    first_file,
    open_file,
    read_header,
    read_time_myr,
    snapshot_files,
    units_and_header,
)
from .gadget_layout import validate_layout
from .yt_support import index_filename, quiet_yt, to_inplace

__all__ = [
    "OPTIONAL_GAS_FIELDS",
    "check_gas_fields",
    "gas_field_columns",
    "load_yt",
    "read_columns",
    "read_snapshot",
    "read_stars",
]

log = logging.getLogger(__name__)

#: Gas fields :func:`read_snapshot` reads only when asked (``gas_fields``) and present.
OPTIONAL_GAS_FIELDS = ("velocity", "smoothing_length", "potential")
_GAS_GROUP = f"PartType{GAS_TYPE}"


def check_gas_fields(gas_fields):
    """The optional gas fields to read: all of them for None, else the names given."""
    if gas_fields is None:
        return set(OPTIONAL_GAS_FIELDS)
    if isinstance(gas_fields, str):
        gas_fields = (gas_fields,)
    wanted = set(gas_fields)
    unknown = sorted(wanted - set(OPTIONAL_GAS_FIELDS))
    if unknown:
        raise ValueError(
            f"gas_fields: unknown field(s) {', '.join(unknown)}; choose from "
            f"{', '.join(OPTIONAL_GAS_FIELDS)} (position, mass and density are always read)"
        )
    return wanted


def read_columns(files, group, columns):
    """Fields of every file, each read straight into one preallocated array.

    ``columns`` maps a key to ``(name, dtype, scale)``. HDF5 converts the stored type
    (float32 in most snapshots) into ``dtype`` while it reads, through its small
    conversion buffer; the code unit ``scale`` (or None) is applied in place. Each file
    is opened twice (sizes, then data), whatever the number of fields. Peak memory is
    the output arrays themselves.
    """
    shapes = {key: [] for key in columns}
    for f_path in files:
        with open_file(f_path) as f:
            g = f[group] if group in f else None
            for key, (name, _, _) in columns.items():
                shapes[key].append(g[name].shape if g is not None and name in g else None)
    out = {}
    for key, (_, dtype, _) in columns.items():
        tail = next((sh[1:] for sh in shapes[key] if sh is not None), ())
        n = sum(sh[0] for sh in shapes[key] if sh is not None)
        out[key] = np.empty((n, *tail), dtype=dtype)
    offsets = dict.fromkeys(columns, 0)
    for i, f_path in enumerate(files):
        if all(shapes[key][i] is None or shapes[key][i][0] == 0 for key in columns):
            continue
        with open_file(f_path) as f:
            for key, (name, _, _) in columns.items():
                sh = shapes[key][i]
                if sh is None or sh[0] == 0:
                    continue
                start = offsets[key]
                f[group][name].read_direct(out[key], dest_sel=np.s_[start : start + sh[0]])
                offsets[key] = start + sh[0]
    for key, (_, _, scale) in columns.items():
        if scale is not None:
            out[key] *= scale
    return out


def gas_field_columns(layout, units, wanted):
    """The gas fields to read: D-CAF name -> (dataset, code unit in D-CAF units, unit)."""
    lu, vu = units.length_pc, units.velocity_kms
    fields = {
        "position": ("Coordinates", lu, "pc"),
        "mass": ("Masses", units.mass_msun, "Msun"),
        "density": ("Density", units.density_msun_pc3, "Msun/pc**3"),
    }
    if "velocity" in wanted:
        fields["velocity"] = ("Velocities", vu, "km/s")
    if "smoothing_length" in wanted and layout.has_smoothing_length:
        fields["smoothing_length"] = ("SmoothingLength", lu, "pc")
    if "potential" in wanted and layout.has_potential:
        fields["potential"] = ("Potential", vu**2, "km**2/s**2")
    return fields


def _star_data(path, files, layout, units, dialect):
    """The stars of every file, D-CAF units (h5py; the same for both engines).

    Checked by :func:`dcaf_extract.snapshot.validation.check_stars` against the files' datasets.
    """
    if not layout.n_stars:
        return StarData.empty()
    lu, mu, vu, tu = units.length_pc, units.mass_msun, units.velocity_kms, units.time_myr
    t_field = layout.star_time_field
    m_field = layout.star_mass_field
    f64 = np.float64
    columns = {
        "id": ("ParticleIDs", np.int64, None),
        "position": ("Coordinates", f64, lu),
        "velocity": ("Velocities", f64, vu),
    }
    if m_field != "MassTable":
        columns["mass"] = (m_field, f64, mu)
    if t_field:
        columns["formation_time"] = (t_field, f64, tu)
    if layout.star_protostellar_field:
        columns["protostellar_mass"] = (layout.star_protostellar_field, f64, mu)
    if layout.star_has_potential:  # GIZMO's OUTPUT_POTENTIAL: zero at infinity
        columns["potential"] = ("Potential", f64, vu**2)
    group = dialect.star_group
    arrays = read_columns(files, group, columns)
    if m_field == "MassTable":
        arrays["mass"] = np.full(layout.n_stars, layout.star_mass_table * mu)
    if not t_field:
        arrays["formation_time"] = np.full(len(arrays["id"]), np.nan)
    counts = layout.star_counts
    sources = {
        key: sources_by_rows(files, f"{group}/{name}", counts)
        for key, (name, _, _) in columns.items()
    }
    if m_field == "MassTable":
        sources["mass"] = sources_by_rows(files, f"Header/MassTable[{dialect.star_type}]", counts)
    check_stars(arrays, path=path, sources=sources)
    return StarData(**arrays)


def _source_names(layout, fields, dialect):
    """``meta["sources"]``: D-CAF array -> the dataset it was read from (for messages)."""
    names = {f"gas.{key}": f"{_GAS_GROUP}/{name}" for key, (name, _, _) in fields.items()}
    if layout.gas_mass_table is not None:
        names["gas.mass"] = f"Header/MassTable[{GAS_TYPE}]"
    group, m_field = dialect.star_group, layout.star_mass_field
    names.update(
        {
            "stars.id": f"{group}/ParticleIDs",
            "stars.position": f"{group}/Coordinates",
            "stars.velocity": f"{group}/Velocities",
            "stars.mass": f"Header/MassTable[{dialect.star_type}]"
            if m_field == "MassTable"
            else f"{group}/{m_field}",
        }
    )
    if layout.star_time_field:
        names["stars.formation_time"] = f"{group}/{layout.star_time_field}"
    if layout.star_protostellar_field:
        names["stars.protostellar_mass"] = f"{group}/{layout.star_protostellar_field}"
    return names


def _gas_extent_center(files, length_pc, *, block=1 << 20):
    """The middle of the gas's extent (pc), from the coordinates read in blocks.

    Bit for bit the middle of the converted positions' extent (rounding is monotone, so
    the extremes of ``x * length_pc`` are those of ``x`` times ``length_pc``).
    """
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for f_path in files:
        with open_file(f_path) as f:
            if _GAS_GROUP not in f:
                continue
            d = f[_GAS_GROUP]["Coordinates"]
            for i in range(0, d.shape[0], block):
                x = d[i : i + block]
                lo = np.minimum(lo, x.min(axis=0))
                hi = np.maximum(hi, x.max(axis=0))
    return 0.5 * (lo.astype(np.float64) * length_pc + hi.astype(np.float64) * length_pc)


def _default_center(files, header, units, gas_position=None):
    """BoxSize / 2 on each axis, or (no BoxSize) the middle of the gas's extent, pc."""
    box = box_size_pc(header, units)
    if box > 0:
        return np.full(3, 0.5 * box)
    if gas_position is not None:
        return 0.5 * (gas_position.min(axis=0) + gas_position.max(axis=0))
    return _gas_extent_center(files, units.length_pc)


def _meta(files, units, engine, header, layout, box):
    header = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in header.items()}
    return {
        "files": [str(p) for p in files],
        "units": units.to_dict(),
        "engine": engine,
        "box_size_pc": box,
        "star_mass_field": layout.star_mass_field,
        "star_time_field": layout.star_time_field,
        "star_protostellar_field": layout.star_protostellar_field,
        "prescribed": bool(header.get(PRESCRIBED_ATTRIBUTE, 0)),
        "header": header,
    }


def read_stars(path, dialect, *, center=None, engine=DEFAULT_ENGINE, time_dataset="Header/Time"):
    """Only the stars, time and centre of a snapshot (h5py: the star group + Header).

    The same stars, time and centre as :func:`read_snapshot`; the gas is empty.
    """
    check_engine(engine)
    path = Path(path)
    files = snapshot_files(path, dialect)
    layout = validate_layout(files, dialect)
    header = read_header(files[0], dialect)
    units = dialect.units.from_header(header, path=files[0])
    stars = _star_data(path, files, layout, units, dialect)
    if center is None:
        center = _default_center(files, header, units)
    meta = _meta(files, units, engine, header, layout, box_size_pc(header, units))
    meta["stars_only"] = True
    meta["sources"] = {
        k: v for k, v in _source_names(layout, {}, dialect).items() if k.startswith("stars.")
    }
    meta["checked"] = True
    return Snapshot(
        path=path,
        code=dialect.code,
        time=read_time_myr(path, dialect, time_dataset),
        gas=GasData.empty(),
        stars=stars,
        center=np.asarray(center, dtype=float).reshape(3),
        meta=meta,
    )


def read_snapshot(
    path,
    dialect,
    *,
    center=None,
    index_dir=None,
    engine=DEFAULT_ENGINE,
    gas_fields=None,
    time_dataset="Header/Time",
):
    """Read one snapshot of ``dialect`` into D-CAF units (see the module docstring).

    ``center`` defaults to BoxSize / 2 on each axis; without a BoxSize, yt's domain
    centre (``engine="yt"``) or the middle of the gas's extent (h5py). ``gas_fields``
    names the :data:`OPTIONAL_GAS_FIELDS` to read (default all); ``index_dir`` is where
    yt keeps its particle index.

    Raises
    ------
    SnapshotError
        Naming the file and the problem: unreadable, another code's file, a missing
        group or field, counts that disagree with the Header, non-finite values.
    """
    check_engine(engine)
    wanted = check_gas_fields(gas_fields)
    path = Path(path)
    files = snapshot_files(path, dialect)
    layout = validate_layout(files, dialect)
    time_myr = read_time_myr(path, dialect, time_dataset)
    header = read_header(files[0], dialect)
    units = dialect.units.from_header(header, path=files[0])
    mu = units.mass_msun
    # (field, code unit, D-CAF unit)
    fields = gas_field_columns(layout, units, wanted)
    yt_center = None
    if engine == "yt":
        ds, _ = load_yt(path, dialect, index_dir=index_dir)
        raw = _read_fields_yt(
            ds, [(_GAS_GROUP, name) for name, _, _ in fields.values()], path, files, dialect
        )
        gas_arrays = {}
        for key, (name, code_unit, target) in fields.items():
            gas_arrays[key] = to_inplace(raw.pop((_GAS_GROUP, name)), code_unit, target)
        yt_center = 0.5 * (ds.domain_left_edge + ds.domain_right_edge).to_value("pc")
        del raw, ds
    else:
        gas_arrays = read_columns(
            files,
            _GAS_GROUP,
            {
                key: (name, np.float64, code_unit)
                for key, (name, code_unit, _) in fields.items()
                if not (key == "mass" and layout.gas_mass_table is not None)
            },
        )
        if layout.gas_mass_table is not None:
            gas_arrays["mass"] = np.full(layout.n_gas, layout.gas_mass_table * mu)
    if len(gas_arrays["mass"]) != layout.n_gas:
        _diagnose(files, dialect)
    counts = layout.gas_counts
    sources = {
        key: sources_by_rows(files, f"{_GAS_GROUP}/{name}", counts)
        for key, (name, _, _) in fields.items()
    }
    if layout.gas_mass_table is not None:
        sources["mass"] = sources_by_rows(files, f"Header/MassTable[{GAS_TYPE}]", counts)
    check_gas(gas_arrays, path=path, sources=sources)
    gas = GasData(**gas_arrays)
    del gas_arrays
    stars = _star_data(path, files, layout, units, dialect)
    if gas.n != layout.n_gas or stars.n != layout.n_stars:
        _diagnose(files, dialect)
        raise SnapshotError(
            f"{path}: read {gas.n} gas and {stars.n} star particles, the Header says "
            f"{layout.n_gas} and {layout.n_stars} (particles outside BoxSize?)"
        )
    box = box_size_pc(header, units)
    if center is None:
        if box <= 0 and yt_center is not None:
            center = yt_center
        else:
            center = _default_center(files, header, units, gas_position=gas.position)
    return Snapshot(
        path=path,
        code=dialect.code,
        time=time_myr,
        gas=gas,
        stars=stars,
        center=np.asarray(center, dtype=float).reshape(3),
        meta={
            **_meta(files, units, engine, header, layout, box),
            "gas_fields": list(fields),
            "sources": _source_names(layout, fields, dialect),
            "checked": True,
        },
    )


def load_yt(path, dialect, *, index_dir=None):
    """Open a snapshot with ``yt.load`` using the Header's code units.

    Returns
    -------
    (ds, units)

    Raises
    ------
    SnapshotError
        If yt cannot load it, or loads it as a class not in ``dialect.yt_classes``.
    """
    import yt

    units, _, first = units_and_header(path, dialect)
    target = first if Path(path).is_file() else Path(path)
    with quiet_yt():
        try:
            ds = yt.load(
                str(target),
                unit_base=units.unit_base,
                index_filename=str(index_filename(first_file(path), index_dir=index_dir)),
            )
        except Exception as exc:  # yt raises many types; the user gets one line
            raise SnapshotError(
                f"{path}: yt cannot load it ({type(exc).__name__}: {exc})"
            ) from exc
    kind = type(ds).__name__
    if kind not in dialect.yt_classes:
        raise SnapshotError(f"{path}: yt loaded it as {kind}, not as a {dialect.name} snapshot")
    if kind != dialect.yt_classes[0]:
        # e.g. GIZMO files before 2021 (no GIZMO_version): yt takes them for Gadget, whose
        # reader handles the same on-disk fields and our unit_base identically
        log.info("%s: yt reads it as %s", path, kind)
    return ds, units


def _read_fields_yt(ds, fields, path, files, dialect):
    """All ``fields`` in one pass of yt's IO over the files (yt arrays, with units)."""
    with quiet_yt():
        try:
            ad = ds.all_data()
            ad.get_data(fields)
            out = {fld: ad[fld] for fld in fields}
            ad.field_data.clear()  # the caller owns (and converts in place) the only copies
            return out
        except Exception as exc:
            _diagnose(files, dialect)
            raise SnapshotError(
                f"{path}: yt failed reading the particle fields ({type(exc).__name__}: {exc})"
            ) from exc


def _check_finite(path, name, arr, start=0):
    bad = ~np.isfinite(arr)
    if bad.any():
        rows = np.unique(np.nonzero(bad)[0])
        raise SnapshotValueError(
            path,
            name,
            f"{len(rows)} {'entry is' if len(rows) == 1 else 'entries are'} NaN or infinite "
            f"(first at row {start + rows[0]})",
        )


def _diagnose(files, dialect, block=1 << 20):
    """After yt failed or dropped particles: name the file and field at fault (h5py)."""
    for path in files:
        with open_file(path) as f:
            box = float(np.ravel(f["Header"].attrs.get("BoxSize", 0.0))[0])
            for group in (_GAS_GROUP, dialect.star_group):
                if group not in f or "Coordinates" not in f[group]:
                    continue
                dset = f[group]["Coordinates"]
                for start in range(0, dset.shape[0], block):
                    x = dset[start : start + block]
                    _check_finite(path, f"{group}/Coordinates", x, start)
                    if box > 0 and (x.min() < 0 or x.max() > box):
                        raise SnapshotError(
                            f"{path}: {group}/Coordinates outside the box [0, BoxSize = {box}]"
                        )
