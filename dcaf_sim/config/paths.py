"""Paths stored in output files: relative to the file that stores them.

A run file (or a grid's ``grid.json``) names its inputs, the gas table, the
births table, the extraction they came from, relative to its own directory,
so that a folder moved or copied as a whole (``cp -a demo_output demo_copy``)
still finds them and resumes. Paths are written with ``/`` on every system.

A file that names other files (a run config, a grid file) names them relative
to its own directory: :func:`resolve_entries` makes such paths absolute when
the file is read, whatever the current directory.
"""

import os
from pathlib import Path, PurePosixPath

__all__ = ["relative_sources", "relative_to", "resolve", "resolve_entries"]


def relative_to(path, base_dir):
    """``path`` written relative to ``base_dir`` (POSIX separators), e.g. ``../extract/x.ecsv``.

    Both are made absolute first (against the current directory); a path on
    another drive (Windows) stays absolute.
    """
    path = Path(path).expanduser().absolute()
    base = Path(base_dir).expanduser().absolute()
    try:
        rel = os.path.relpath(path, base)
    except ValueError:  # different drives
        return path.as_posix()
    return PurePosixPath(*Path(rel).parts).as_posix()


def resolve(path, base_dir):
    """The absolute path of a stored ``path`` (relative ones against ``base_dir``)."""
    p = Path(path).expanduser()
    if not p.is_absolute():
        p = Path(base_dir) / p
    return p.resolve()


def resolve_entries(d, keys, base_dir):
    """A copy of a config dict of tables whose relative paths at ``keys`` are absolute.

    ``keys``: (table, key) pairs, e.g. ``("gas", "table")``; a relative path there
    is taken against ``base_dir`` (the directory of the file that names it).
    Absolute paths, missing entries and other values are left as they are.
    """
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in d.items()}
    for table, key in keys:
        value = out[table].get(key) if isinstance(out.get(table), dict) else None
        if isinstance(value, str) and value and not Path(value).expanduser().is_absolute():
            out[table][key] = str(resolve(value, base_dir))
    return out


def relative_sources(d, base_dir):
    """A copy of a grid description (``Grid.to_dict()``) with its file sources relative.

    The grid's ``source`` (its TOML file) and each model's ``source`` (a
    benchmark extraction) are written relative to ``base_dir`` when they name an
    existing file or directory; presets and Table 2 models are left as they are.
    The paths of existing files in its ``config`` tables (the grid file's
    ``[config]`` paths, made absolute when it was read) and each model's
    ``bootstrap`` path are written relative to ``base_dir`` too.
    """

    def fix(value):
        if isinstance(value, str) and value and Path(value).expanduser().exists():
            return relative_to(value, base_dir)
        return value

    def fix_absolute(value):
        if isinstance(value, str) and value and Path(value).is_absolute():
            return fix(value)
        return value

    out = dict(d)
    if isinstance(out.get("config"), dict):
        out["config"] = {
            table: {k: fix_absolute(v) for k, v in entries.items()}
            if isinstance(entries, dict)
            else entries
            for table, entries in out["config"].items()
        }
    if "source" in out:
        out["source"] = fix(out["source"])
    if isinstance(out.get("models"), list):
        out["models"] = [_relative_model(m, fix) for m in out["models"]]
    return out


def _relative_model(m, fix):
    if not isinstance(m, dict):
        return m
    out = dict(m)
    if "source" in out:
        out["source"] = fix(out["source"])
    if isinstance(out.get("bootstrap"), dict) and "path" in out["bootstrap"]:
        out["bootstrap"] = {**out["bootstrap"], "path": fix(out["bootstrap"]["path"])}
    return out
