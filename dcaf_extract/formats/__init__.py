"""Snapshot formats: one module per simulation code, and detection of which one a run uses.

Each format module (``starforge``, ``torch``, ``generic``) provides

- ``CODE``: the code name stored in :attr:`dcaf_extract.snapshot.Snapshot.code`;
- ``find_snapshots(directory) -> list[Path]``: the snapshots of this format in a directory
  (a file, or a multi-file snapshot directory, or a plot file with its particle file);
- ``is_snapshot(path) -> bool``: a cheap header sniff;
- ``read_time_myr(path) -> float``: the simulation time (Myr) from the header only;
- ``read_snapshot(path, *, center=None, **options) -> Snapshot``;
- ``snapshot_files(path) -> list[Path]`` (optional): every file that makes up the snapshot.

Format modules are imported lazily, so a format whose module is missing (or whose
dependencies are) is simply not offered for detection.
"""

import importlib
import logging
from pathlib import Path

from ..snapshot import SnapshotError

__all__ = ["DETECTABLE", "FORMAT_MODULES", "available_formats", "detect", "get_format"]

log = logging.getLogger(__name__)

#: code name -> module under dcaf_extract.formats
FORMAT_MODULES = {"starforge": "starforge", "torch": "torch", "yt": "generic"}

#: codes that :func:`detect` looks for (generic yt datasets need an explicit field map)
DETECTABLE = ("starforge", "torch")


def get_format(code):
    """The format module for ``code`` ("starforge", "torch" or "yt").

    Raises
    ------
    ValueError
        If ``code`` is unknown or its module is not available.
    """
    if code not in FORMAT_MODULES:
        raise ValueError(f"unknown snapshot code {code!r}; choose one of {sorted(FORMAT_MODULES)}")
    name = f"{__name__}.{FORMAT_MODULES[code]}"
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name == name:
            raise ValueError(f"snapshot format {code!r} is not available in this version") from exc
        raise


def available_formats(codes=DETECTABLE):
    """The importable format modules among ``codes``, as a dict code -> module."""
    found = {}
    for code in codes:
        try:
            found[code] = get_format(code)
        except ValueError:
            log.debug("snapshot format %s not available", code)
    return found


def detect(directory, *, codes=DETECTABLE):
    """Find which code wrote the snapshots in ``directory``.

    Parameters
    ----------
    directory : path-like
        A directory holding the snapshots of one run.
    codes : sequence of str
        The formats to look for.

    Returns
    -------
    (code, module, paths)
        The code name, its format module and the snapshots it found.

    Raises
    ------
    SnapshotError
        If the directory does not exist, holds no snapshot of any known format, or
        holds snapshots of more than one code (the message names files of each).
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise SnapshotError(f"{directory}: not a directory")
    hits = {}
    for code, module in available_formats(codes).items():
        paths = module.find_snapshots(directory)
        if paths:
            hits[code] = (module, paths)
    if not hits:
        raise SnapshotError(
            f"{directory}: no snapshots found (looked for {', '.join(codes)} outputs; "
            "for other yt datasets pass code='yt' with a field map)"
        )
    if len(hits) > 1:
        parts = "; ".join(
            f"{code}: {', '.join(p.name for p in paths[:3])}" + (" ..." if len(paths) > 3 else "")
            for code, (_, paths) in hits.items()
        )
        raise SnapshotError(f"{directory}: snapshots of more than one code mixed ({parts})")
    ((code, (module, paths)),) = hits.items()
    return code, module, paths
