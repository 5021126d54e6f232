"""The extraction tables: ECSV and HDF5 writers and readers, with provenance.

docs/method.md section 1.6.

Files written by ``dcaf-extract run`` (all in one output directory):

``benchmark.ecsv``
    One row: F_ret_max, t_ge, t_exp, tau_col, t_ff, M_star, SFE, R_pl0, M0,
    R_pl_star, sigma0, kappa_sigma, eta_r, eta_sigma, N_star, and a few more
    (see :data:`BENCHMARK_UNITS`). Times in Myr since t0.
``gas_table.ecsv``
    t (Myr since t0), M_pl (Msun), R_pl (pc), S, one row per snapshot at or after t0.
``retention.ecsv``
    One row per snapshot and shell: t, f, r, F_ret (measured), F_ret_fit (from
    the per-snapshot Plummer fits), F_ret_model (the fitted two-phase model).
``births.ecsv``
    id, t_birth (Myr since t0), t_first, mass, x, y, z (pc about the analysis
    centre), vx, vy, vz (km/s).
``profiles.h5``
    ``/snapshots/NNNNNN`` groups of per-shell profiles (:func:`write_profiles`).

Every ECSV carries units in its header and ``meta["provenance"]``; the HDF5
file carries the same provenance as a JSON string attribute. Each file is
written to a temporary file in the same directory and renamed into place.
"""

import json
from pathlib import Path

import numpy as np

from dcaf_extract.tables import schema
from dcaf_extract.tables.atomic_write import atomic_file

__all__ = [
    "BENCHMARK_FILE",
    "BOOTSTRAP_FILE",
    "BOOTSTRAP_GAS_FILE",
    "BOOTSTRAP_SUMMARY_FILE",
    "GAS_TABLE_FILE",
    "RETENTION_FILE",
    "BIRTHS_FILE",
    "PROFILES_FILE",
    "BENCHMARK_UNITS",
    "GAS_TABLE_UNITS",
    "RETENTION_UNITS",
    "BIRTHS_UNITS",
    "make_provenance",
    "write_benchmark",
    "write_gas_table",
    "write_retention",
    "write_births",
    "write_profiles",
    "read_benchmark",
    "read_quality",
    "read_gas_table",
    "read_retention",
    "read_births",
    "read_profiles",
    "read_provenance",
    "write_bootstrap",
    "write_bootstrap_gas",
    "read_bootstrap",
    "read_bootstrap_gas",
    "write_bootstrap_summary",
    "read_bootstrap_summary",
    "table_digest",
]

BENCHMARK_FILE = "benchmark.ecsv"
BOOTSTRAP_FILE = "bootstrap.ecsv"
BOOTSTRAP_GAS_FILE = "bootstrap_gas.ecsv"
BOOTSTRAP_SUMMARY_FILE = "bootstrap_summary.ecsv"
GAS_TABLE_FILE = "gas_table.ecsv"
RETENTION_FILE = "retention.ecsv"
BIRTHS_FILE = "births.ecsv"
PROFILES_FILE = "profiles.h5"

#: column -> unit ("" = dimensionless) of each table, from :mod:`dcaf_extract.tables.schema`
#: (which also holds each column's description). The first fifteen benchmark
#: columns are the contract with dcaf_sim; the rest are context.
BENCHMARK_UNITS = {c.name: c.unit for c in schema.BENCHMARK.values()}
_BENCHMARK_REQUIRED = tuple(list(BENCHMARK_UNITS)[:15])
GAS_TABLE_UNITS = {c.name: c.unit for c in schema.GAS_TABLE.values()}
RETENTION_UNITS = {c.name: c.unit for c in schema.RETENTION.values()}
BIRTHS_UNITS = {c.name: c.unit for c in schema.BIRTHS.values()}


def _plain(value):
    """Turn numpy scalars/arrays and paths into YAML/JSON-friendly Python values."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def make_provenance(*, inputs, options, extra=None):
    """The provenance record stored in every output file.

    Parameters
    ----------
    inputs : list of dict
        ``series.file_info()``: path, size (bytes), mtime (s since the epoch) per file.
    options : dict
        Every option that affects the results.
    extra : dict, optional
        Anything else worth recording (code, directory, t0...).
    """
    from dcaf_extract import __version__

    rec = {
        "software": "dcaf_extract",
        "version": __version__,
        "inputs": _plain(list(inputs)),
        "options": _plain(dict(options)),
    }
    if extra:
        rec.update(_plain(dict(extra)))
    return rec


def _write_table(path, columns, columns_schema, provenance, *, description=None):
    """Write an ECSV table whose columns carry the units and descriptions of the schema."""
    from astropy.table import Table

    table = Table()
    for name, values in columns.items():
        table[name] = np.asarray(values)
    schema.annotate(table, columns_schema)
    table.meta["provenance"] = provenance
    if description:
        table.meta["description"] = description
    path = Path(path)
    with atomic_file(path) as tmp:
        # AMUSE's import sets numpy's legacy="1.13" printing, under which astropy
        # writes floats with 12 significant digits: write full precision always.
        with np.printoptions(legacy=False):
            table.write(tmp, format="ascii.ecsv", overwrite=True)
    return path


def write_benchmark(path, values, *, provenance):
    """Write ``benchmark.ecsv`` (one row) from a dict with at least the 15 contract keys."""
    missing = [k for k in _BENCHMARK_REQUIRED if k not in values]
    if missing:
        raise ValueError(f"{path}: benchmark values missing {missing}")
    cols = {k: [values[k]] for k in BENCHMARK_UNITS if k in values}
    cols["N_star"] = [int(values["N_star"])]
    return _write_table(
        path,
        cols,
        schema.BENCHMARK,
        provenance,
        description="D-CAF benchmark parameters (times since t0)",
    )


def write_gas_table(path, *, t, M_pl, R_pl, S, provenance, intervals=None, extra=None):
    """Write ``gas_table.ecsv``: t (Myr since t0), M_pl (Msun), R_pl (pc), S.

    ``intervals``: optional dict of the bootstrap columns M_pl_lo, M_pl_hi, R_pl_lo,
    R_pl_hi (docs/method.md section 1.7). ``extra``: optional dict of the other columns
    of :data:`dcaf_extract.tables.schema.GAS_TABLE` (the fits' flags, the mass budget).
    """
    cols = {"t": t, "M_pl": M_pl, "R_pl": R_pl, "S": S, **(extra or {}), **(intervals or {})}
    return _write_table(
        path,
        cols,
        schema.GAS_TABLE,
        provenance,
        description="per-snapshot Plummer fit of the gas (docs/method.md section 1.3)",
    )


def write_retention(
    path, *, t, f, r, F_ret, F_ret_fit, F_ret_model, provenance, intervals=None, budget=None
):  # fmt: skip
    """Write ``retention.ecsv``: one row per snapshot and shell (flattened arrays).

    ``intervals``: optional dict of the bootstrap columns F_ret_lo, F_ret_hi. ``budget``:
    optional dict of the gas-budget columns (M_gas, M_star, dM_gas, dM_star, Mdot_flow,
    dM_flow, dM_other; docs/method.md section 1.2.2).
    """
    cols = {
        "t": t,
        "f": f,
        "r": r,
        "F_ret": F_ret,
        "F_ret_fit": F_ret_fit,
        "F_ret_model": F_ret_model,
        **(budget or {}),
        **(intervals or {}),
    }
    return _write_table(
        path,
        cols,
        schema.RETENTION,
        provenance,
        description="gas retention inside the fixed t0 Lagrangian radii",
    )


def write_births(
    path,
    *,
    id,
    t_birth,
    t_first,
    mass,
    position,
    velocity,
    provenance,
    mass_protostellar=None,
    status=None,
    merged_into=None,
    t_gone=None,
):
    """Write ``births.ecsv`` (positions about the analysis centre).

    ``mass_protostellar`` (NaN where unknown), ``status`` ("present", "merged", "lost"),
    ``merged_into`` (-1: not merged) and ``t_gone`` (Myr since t0, NaN: present) default
    to those of stars that all stay present.
    """
    position = np.asarray(position, dtype=float).reshape(-1, 3)
    velocity = np.asarray(velocity, dtype=float).reshape(-1, 3)
    n = len(position)
    cols = {
        "id": np.asarray(id, dtype=np.int64),
        "t_birth": t_birth,
        "t_first": t_first,
        "mass": mass,
        "mass_protostellar": np.full(n, np.nan)
        if mass_protostellar is None
        else mass_protostellar,
        "x": position[:, 0],
        "y": position[:, 1],
        "z": position[:, 2],
        "vx": velocity[:, 0],
        "vy": velocity[:, 1],
        "vz": velocity[:, 2],
        "status": np.full(n, "present") if status is None else np.asarray(status, dtype=str),
        "merged_into": np.full(n, -1, np.int64) if merged_into is None else merged_into,
        "t_gone": np.full(n, np.nan) if t_gone is None else t_gone,
    }
    return _write_table(
        path,
        cols,
        schema.BIRTHS,
        provenance,
        description="stellar birth records (first appearance)",
    )


#: Units of the profiles.h5 datasets (:data:`dcaf_extract.tables.schema.PROFILE_DATASETS`).
PROFILE_UNITS = {c.name: c.unit for c in schema.PROFILE_DATASETS.values()}
#: Units of the scalar attributes of each profiles.h5 snapshot group.
PROFILE_ATTRIBUTE_UNITS = {
    c.name: c.unit for c in schema.PROFILE_ATTRIBUTES.values() if c.unit is not None
}


def write_profiles(path, snapshots, *, percentiles, provenance):
    """Write ``profiles.h5``.

    Parameters
    ----------
    path : path-like
    snapshots : list of dict
        Per snapshot: scalar attributes (``time`` Myr since t0, ``time_sim``,
        ``M_pl``, ``R_pl``, ``potential_offset``, ``potential_rms``, ``path``) and
        arrays named as in :data:`PROFILE_UNITS`.
    percentiles : sequence of float
        The percentiles (in %) along axis 0 of the ``*_percentiles`` datasets.
    provenance : dict
    """
    import h5py

    path = Path(path)
    with atomic_file(path) as tmp:
        with h5py.File(tmp, "w") as h5:
            h5.attrs["format"] = "dcaf-profiles"
            h5.attrs["format_version"] = 1
            h5.attrs["provenance"] = json.dumps(provenance)
            h5.attrs["percentiles"] = np.asarray(percentiles, dtype=float)
            h5.attrs["units"] = json.dumps({**PROFILE_UNITS, **PROFILE_ATTRIBUTE_UNITS})
            h5.attrs["description"] = (
                "D-CAF gas and stellar shell profiles, one group per snapshot under "
                "/snapshots; each dataset has attributes unit and description, each group "
                "an attribute units (JSON) naming the units of its scalar attributes"
            )
            grp = h5.create_group("snapshots")
            for i, snap in enumerate(snapshots):
                g = grp.create_group(f"{i:06d}")
                attr_units = {}
                for key, value in snap.items():
                    if isinstance(value, np.ndarray):
                        ds = g.create_dataset(key, data=value)
                        col = schema.PROFILE_DATASETS.get(key)
                        if col is not None:
                            ds.attrs["unit"] = col.unit
                            ds.attrs["description"] = col.description
                    else:
                        g.attrs[key] = _plain(value)
                        if PROFILE_ATTRIBUTE_UNITS.get(key) is not None:
                            attr_units[key] = PROFILE_ATTRIBUTE_UNITS[key]
                g.attrs["units"] = json.dumps(attr_units)
    return path


def write_bootstrap(path, draws, *, provenance):
    """Write ``bootstrap.ecsv``: one row per resample, one column per parameter of
    :data:`dcaf_extract.tables.schema.INTERVAL_PARAMETERS` (units as in benchmark.ecsv)."""
    n = len(next(iter(draws.values())))
    cols = {"resample": np.arange(n), **{k: draws[k] for k in schema.INTERVAL_PARAMETERS}}
    return _write_table(
        path,
        cols,
        schema.BOOTSTRAP,
        provenance,
        description="D-CAF benchmark parameters of each bootstrap resample (times since t0)",
    )


def write_bootstrap_gas(path, *, t, M_pl, R_pl, S, provenance):
    """Write ``bootstrap_gas.ecsv``: the per-snapshot Plummer fits of each resample.

    ``t`` (n,) Myr since t0; ``M_pl``, ``R_pl``, ``S`` (n_resamples, n). One row per
    resample and snapshot, resample-major.
    """
    M_pl = np.asarray(M_pl, dtype=float)
    n_b, n = M_pl.shape
    cols = {
        "resample": np.repeat(np.arange(n_b), n),
        "t": np.tile(np.asarray(t, dtype=float), n_b),
        "M_pl": M_pl.ravel(),
        "R_pl": np.asarray(R_pl, dtype=float).ravel(),
        "S": np.asarray(S, dtype=float).ravel(),
    }
    return _write_table(
        path,
        cols,
        schema.BOOTSTRAP_GAS,
        provenance,
        description="per-snapshot Plummer fit of the gas in each bootstrap resample",
    )


#: bootstrap_summary.ecsv columns of whole numbers
_SUMMARY_INTS = ("biased", "n_finite", "n_degenerate")


def write_bootstrap_summary(path, rows, *, provenance):
    """Write ``bootstrap_summary.ecsv``: one row per parameter of
    :data:`dcaf_extract.tables.schema.INTERVAL_PARAMETERS`, how its resamples stand about its
    point estimate (``rows``: :meth:`dcaf_extract.bootstrap.BootstrapResult.summary_rows`;
    docs/method.md section 1.7.7). The values of a row are in its ``unit``."""
    cols = {}
    for name, col in schema.BOOTSTRAP_SUMMARY.items():
        values = [row[name] for row in rows]
        if col.unit is None:
            cols[name] = np.array([str(v) for v in values], dtype=str)
        elif name in _SUMMARY_INTS:
            cols[name] = np.array([int(v) for v in values], dtype=np.int64)
        else:
            cols[name] = np.array(values, dtype=float)
    return _write_table(
        path,
        cols,
        schema.BOOTSTRAP_SUMMARY,
        provenance,
        description="D-CAF bootstrap intervals of the benchmark parameters: bias and "
        "degenerate resamples",
    )


def read_bootstrap_summary(path):
    """Read ``bootstrap_summary.ecsv`` -> dict of (n_parameters,) arrays: str for the text
    columns, int64 for ``biased``, ``n_finite``, ``n_degenerate``, float for the others."""
    _, table = _read_table(path, BOOTSTRAP_SUMMARY_FILE, tuple(schema.BOOTSTRAP_SUMMARY))
    out = {}
    for name in table.colnames:
        if name in _SUMMARY_INTS:
            out[name] = np.asarray(table[name], dtype=np.int64)
        elif table[name].dtype.kind in "USO":  # ECSV reads an empty string as masked
            col = table[name]
            out[name] = np.asarray(col.filled("") if hasattr(col, "filled") else col, dtype=str)
        else:
            out[name] = np.asarray(table[name], dtype=float)
    return out


def read_bootstrap(path):
    """Read ``bootstrap.ecsv`` -> dict of arrays (``resample`` and one per parameter)."""
    _, table = _read_table(path, BOOTSTRAP_FILE, ("resample",))
    return {name: np.asarray(table[name], dtype=float) for name in table.colnames}


def read_bootstrap_gas(path):
    """Read ``bootstrap_gas.ecsv`` -> dict: ``t`` (n,), ``M_pl``, ``R_pl``, ``S`` (B, n)."""
    path, table = _read_table(path, BOOTSTRAP_GAS_FILE, tuple(schema.BOOTSTRAP_GAS))
    res = np.asarray(table["resample"], dtype=np.int64)
    n_b = int(res.max()) + 1 if len(res) else 0
    n = len(res) // max(n_b, 1)
    if n_b * n != len(res) or np.any(res != np.repeat(np.arange(n_b), n)):
        raise ValueError(f"{path}: rows are not resample-major with one row per snapshot")
    out = {"t": np.asarray(table["t"], dtype=float)[:n]}
    for name in ("M_pl", "R_pl", "S"):
        out[name] = np.asarray(table[name], dtype=float).reshape(n_b, n)
    return out


def _resolve(path, default_name):
    path = Path(path)
    if path.is_dir():
        path = path / default_name
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such table")
    return path


def _read_table(path, default_name, required):
    from astropy.table import Table

    path = _resolve(path, default_name)
    try:
        table = Table.read(path, format="ascii.ecsv")
    except Exception as exc:  # astropy raises several types for a malformed file
        raise ValueError(f"{path}: not a readable ECSV table ({exc})") from exc
    for name in required:
        if name not in table.colnames:
            raise ValueError(f"{path}: missing column {name!r}")
    return path, table


def _is_text(column):
    return column.dtype.kind in "USO"


def read_benchmark(path):
    """Read ``benchmark.ecsv`` (the file or its directory) -> dict of plain floats.

    The numeric columns only (NaN where the data could not give a value); the flags and
    notes are :func:`read_quality`'s. Raises ValueError naming the file and the missing
    column.
    """
    path, table = _read_table(path, BENCHMARK_FILE, _BENCHMARK_REQUIRED)
    if len(table) != 1:
        raise ValueError(f"{path}: expected one row, found {len(table)}")
    return {name: float(table[name][0]) for name in table.colnames if not _is_text(table[name])}


def read_quality(path):
    """What ``benchmark.ecsv`` says the data support (docs/method.md section 1.9).

    Returns
    -------
    dict
        ``flags``: parameter -> flag (every ``<name>_flag`` column; "ok" for a table
        written without them), ``notes``: list of str, ``phases``: str or None.
    """
    from dcaf_extract.fits.quality import FLAGGED_PARAMETERS, flag_column

    path, table = _read_table(path, BENCHMARK_FILE, _BENCHMARK_REQUIRED)
    row = table[0]
    flags = {
        p: str(row[flag_column(p)]) if flag_column(p) in table.colnames else "ok"
        for p in FLAGGED_PARAMETERS
    }
    notes = str(row["notes"]) if "notes" in table.colnames else ""
    return {
        "flags": flags,
        "notes": [s.strip() for s in notes.split(" | ") if s.strip()],
        "phases": str(row["phases"]) if "phases" in table.colnames else None,
    }


def _columns(table, *, ints=()):
    """Each column of ``table`` as an array: float, int64 for ``ints``, str for text."""
    out = {}
    for name in table.colnames:
        col = table[name]
        if _is_text(col):
            out[name] = np.asarray(col, dtype=str)
        elif name in ints:
            out[name] = np.asarray(col, dtype=np.int64)
        else:
            out[name] = np.asarray(col, dtype=float)
    return out


def read_gas_table(path):
    """Read ``gas_table.ecsv`` -> dict: ``t`` (Myr since t0), ``M_pl`` (Msun), ``R_pl`` (pc),
    and the other columns (``fit_flag`` as str)."""
    _, table = _read_table(path, GAS_TABLE_FILE, ("t", "M_pl", "R_pl"))
    return _columns(table)


def read_retention(path):
    """Read ``retention.ecsv`` -> dict of arrays (one entry per snapshot and shell)."""
    required = ("t", "f", "r", "F_ret", "F_ret_fit", "F_ret_model")  # bands are optional
    _, table = _read_table(path, RETENTION_FILE, required)
    return {name: np.asarray(table[name], dtype=float) for name in table.colnames}


def read_births(path):
    """Read ``births.ecsv`` -> dict of arrays: id (int64), t_birth, mass, x, y, z, vx, vy,
    vz, and where the table has them mass_protostellar, status (str), merged_into
    (int64), t_gone. Every record is returned, the merged ones too (``status``)."""
    required = ("id", "t_birth", "mass", "x", "y", "z", "vx", "vy", "vz")
    _, table = _read_table(path, BIRTHS_FILE, required)
    return _columns(table, ints=("id", "merged_into"))


def read_profiles(path):
    """Read ``profiles.h5`` -> list of per-snapshot dicts (arrays and scalar attributes)."""
    import h5py

    path = _resolve(path, PROFILES_FILE)
    with h5py.File(path, "r") as h5:
        if h5.attrs.get("format") != "dcaf-profiles":
            raise ValueError(f"{path}: not a D-CAF profiles file")
        out = []
        for name in sorted(h5["snapshots"]):
            g = h5["snapshots"][name]
            d = {k: g[k][()] for k in g}
            d.update({k: g.attrs[k] for k in g.attrs if k != "units"})
            out.append(d)
    return out


def table_digest(path):
    """SHA-256 (hex) of an ECSV table's data: column names, units and values.

    The table's meta (provenance: paths, dates, versions) is left out, so a table
    rewritten with the same data, or copied elsewhere, keeps its digest.
    """
    import hashlib

    from astropy.table import Table

    try:
        table = Table.read(Path(path), format="ascii.ecsv")
    except Exception as exc:  # astropy raises several types for a malformed file
        raise ValueError(f"{path}: not a readable ECSV table ({exc})") from exc
    h = hashlib.sha256()
    for name in table.colnames:
        col = table[name]
        h.update(f"{name}|{col.unit}|{col.dtype.str}|{col.shape}".encode())
        h.update(np.ascontiguousarray(col).tobytes())
    return h.hexdigest()


def read_provenance(path):
    """The provenance dict of any output file (ECSV meta or the HDF5 attribute)."""
    path = Path(path)
    if path.suffix == ".h5":
        import h5py

        with h5py.File(path, "r") as h5:
            return json.loads(h5.attrs["provenance"])
    from astropy.table import Table

    return dict(Table.read(path, format="ascii.ecsv").meta["provenance"])
