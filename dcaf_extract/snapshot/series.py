"""The snapshots of one run, in time order, read lazily.

:meth:`SnapshotSeries.open` finds the snapshots in a directory (through the format
modules of :mod:`dcaf_extract.formats`: every entry named like the series' snapshots is
one, and one that cannot be read stops the series, see
:mod:`dcaf_extract.formats.membership`), reads each one's simulation time from its
header, orders them by it (not by name; by name where times are equal), and finds t0,
the first snapshot holding a star. ``series[i]`` reads snapshot i only when asked;
iteration holds one snapshot in memory at a time.

Two snapshots closer in time than :data:`DUPLICATE_FRACTION` of the series' cadence are
read and compared (docs/method.md section 1.8): the later one is left out when both hold
the same state (:func:`state_difference`), with a note and an entry in
``series.dropped``; otherwise the series stops with one error naming both. The
comparison is :mod:`dcaf_extract.snapshot.duplicates` (its names are re-exported here).
"""

import dataclasses
import logging
from pathlib import Path

import numpy as np

from dcaf_extract import formats
from dcaf_extract.formats import DEFAULT_ENGINE, STAR_SOURCES, check_engine
from dcaf_extract.formats.membership import raise_broken
from dcaf_extract.snapshot import GasData, SnapshotError
from dcaf_extract.snapshot.duplicates import (  # noqa: F401 (re-exported)
    DUPLICATE_FRACTION,
    POSITION_QUANTILES,
    SAME_STATE_RTOL,
    SAME_TIME_TOL,
    _near_duplicates,
    cadence_myr,
    state_difference,
)

__all__ = ["SnapshotSeries", "STAR_SOURCES"]

log = logging.getLogger(__name__)

_call = formats.call_with_options


def _other_code(directory, code):
    """``"; it holds starforge snapshots (...)"`` when another detectable format finds
    snapshots in ``directory`` (for the error of a ``code`` that found none), else ""."""
    others = [c for c in formats.detectable() if c != code]
    try:
        found, _, scan = formats.detect(directory, codes=others)
    except (SnapshotError, ValueError):
        return ""
    return (
        f"; it holds {found} snapshots ({scan.members[0].path.name}, ...): give --code {found} "
        "or leave --code out (code=None in Python) to detect the format"
    )


class SnapshotSeries:
    """A time-ordered series of snapshots of one run.

    Build with :meth:`open`. Attributes: ``code``, ``paths`` (time order), ``times_myr``,
    ``directory``, ``center``; ``t0_index`` / ``t0_myr`` (computed on first use);
    ``notes``, ``ignored`` and ``dropped`` (the near-duplicates left out).
    """

    def __init__(self, directory, code, module, paths, times_myr, *, center=None, options=None):
        self.directory = Path(directory)
        self.code = code
        self.module = module
        self.paths = list(paths)
        self.times_myr = np.asarray(times_myr, dtype=float)
        self.center = None if center is None else np.asarray(center, dtype=float).reshape(3)
        self.options = dict(options or {})
        #: path -> reader options of that snapshot alone (TORCH: its particle file)
        self.member_options = {}
        #: directory entries that are not snapshots of the series (membership.Ignored)
        self.ignored = []
        #: what a user should be told once about the series (e.g. plot files before the
        #: first particles without particle files)
        self.notes = []
        #: snapshots left out as near-duplicates: ``{"path", "duplicate_of", "dt_myr"}``
        self.dropped = []
        self._n_stars = [None] * len(self.paths)
        self._t0_index = None

    def options_for(self, i):
        """The reader options of snapshot ``i``: the series' and its own."""
        return {**self.options, **self.member_options.get(self.paths[i], {})}

    @classmethod
    def open(
        cls,
        directory,
        *,
        code=None,
        center=None,
        field_map=None,
        star_source="particles",
        index_dir=None,
        engine=DEFAULT_ENGINE,
        gas_fields=None,
    ):
        """Find, check and order the snapshots in ``directory``.

        Parameters
        ----------
        directory : path-like
        code : str or None
            A code of the format registry (:func:`dcaf_extract.formats.codes`: "starforge",
            "torch", "yt", ...); None detects the formats that can be
            (:func:`dcaf_extract.formats.detectable`); generic yt datasets need ``code="yt"``.
        center : (3,) float, optional
            Analysis centre, pc, for every snapshot; default each snapshot's domain centre.
        field_map : dcaf_extract.formats.generic.FieldMap, optional
            Field mapping for ``code="yt"``.
        star_source : {"particles", "amuse"}
            TORCH: stars from the FLASH particle file or from the ``stars*.amuse`` files.
        index_dir : path-like, optional
            Where yt caches particle indices (default beside the snapshot if writable).
        engine : {"h5py", "yt"}
            How STARFORGE and TORCH fields are read: straight from the HDF5 files
            (default) or through yt's frontends (the same arrays, several times slower).
            Generic datasets (``code="yt"``) are always read by yt.
        gas_fields : iterable of str, optional
            STARFORGE: which optional gas fields to read (see
            :data:`dcaf_extract.formats.starforge.OPTIONAL_GAS_FIELDS`); default all.

        Snapshots closer in time than :data:`DUPLICATE_FRACTION` of the cadence
        (:func:`cadence_myr`), or at equal times, are read and compared: the later one (in
        name order at equal times) is left out when both hold the same state
        (:func:`state_difference`), with a line in ``notes`` and an entry in ``dropped``.
        No other snapshot is read here (only headers).

        Raises
        ------
        SnapshotError
            No snapshots, mixed codes, unreadable files, or two snapshots that close in
            time holding different states (the message names both files).
        """
        directory = Path(directory)
        if star_source not in STAR_SOURCES:
            raise ValueError(f"star_source must be one of {STAR_SOURCES}, got {star_source!r}")
        if not directory.is_dir():
            if directory.exists():
                raise SnapshotError(
                    f"{directory}: not a directory; give the directory of the series (a "
                    f"snapshot alone is not a series): {directory.parent}"
                )
            raise SnapshotError(f"{directory}: not a directory (it does not exist)")
        check_engine(engine)
        options = {"index_dir": index_dir, "star_source": star_source, "engine": engine}
        if gas_fields is not None:
            options["gas_fields"] = tuple(gas_fields)
        if field_map is not None:
            options["field_map"] = field_map
        if code is None:
            code, module, found = formats.detect(directory, **options)
        else:
            module = formats.get_format(code)
            found = formats.scan(module, directory, **options)
        raise_broken(found, directory)
        paths = found.snapshots
        if not paths:
            raise SnapshotError(
                f"{directory}: no {code} snapshots found{_other_code(directory, code)}"
            )
        member_options = found.options()
        times = np.array(
            [_call(module.read_time_myr, p, **options, **member_options[p]) for p in paths],
            dtype=float,
        )
        order = sorted(range(len(paths)), key=lambda k: (times[k], str(paths[k])))
        paths = [paths[i] for i in order]
        times = times[order]
        keep, dropped, dropped_notes = _near_duplicates(
            module,
            paths,
            times,
            center=center,
            options=options,
            member_options=member_options,
            time_dataset=getattr(module, "TIME_DATASET", "time"),
        )
        for note in dropped_notes:
            log.debug("%s: %s", directory, note)
        paths = [paths[i] for i in keep]
        times = times[keep]
        log.debug(
            "%s: %d %s snapshots, t = %.4g .. %.4g Myr; %d entries ignored",
            directory,
            len(paths),
            code,
            times[0],
            times[-1],
            len(found.ignored),
        )
        for note in found.notes:
            log.debug("%s: %s", directory, note)
        series = cls(directory, code, module, paths, times, center=center, options=options)
        series.member_options = {p: member_options[p] for p in paths}
        series.ignored = list(found.ignored)
        series.notes = [*found.notes, *dropped_notes]
        series.dropped = dropped
        return series

    def __len__(self):
        return len(self.paths)

    def __getitem__(self, i):
        """Read snapshot ``i`` (time order) from disk."""
        if isinstance(i, slice):
            raise TypeError(
                "SnapshotSeries indices are integers (snapshots are read one at a time)"
            )
        return self.read(i)

    def read(self, i, *, gas_fields=None):
        """Read snapshot ``i`` (time order); ``gas_fields`` overrides the series' choice.

        ``gas_fields`` (STARFORGE; other formats read what they have) names the optional
        gas fields to read, see :data:`dcaf_extract.formats.starforge.OPTIONAL_GAS_FIELDS`.
        """
        n = len(self.paths)
        if not -n <= i < n:
            raise IndexError(f"snapshot index {i} out of range for {n} snapshots")
        i %= n
        options = self.options_for(i)
        if gas_fields is not None:
            options["gas_fields"] = tuple(gas_fields)
        snap = _call(self.module.read_snapshot, self.paths[i], center=self.center, **options)
        self._n_stars[i] = snap.stars.n
        return snap

    def gas_chunks(self, i, *, rows, gas_fields=None):
        """The gas of snapshot ``i`` in chunks of at most ``rows`` rows, or None.

        Uses the format's ``read_gas_chunks(path, *, rows, gas_fields, **options)``
        (STARFORGE and TORCH with the h5py engine); None where the format reads a snapshot whole.
        Iterating the result yields ``(first row, GasData)`` and reads the files again.
        """
        n = len(self.paths)
        if not -n <= i < n:
            raise IndexError(f"snapshot index {i} out of range for {n} snapshots")
        reader = getattr(self.module, "read_gas_chunks", None)
        if reader is None:
            return None
        options = self.options_for(i % n)
        if gas_fields is not None:
            options["gas_fields"] = tuple(gas_fields)
        return _call(reader, self.paths[i % n], rows=rows, **options)

    def read_stars(self, i):
        """Read only the stars, time and centre of snapshot ``i`` (the gas is left empty).

        Uses the format's ``read_stars(path, *, center=None, **options)`` (header and star
        records only; the same stars, time and centre as ``series[i]``); a format without
        one reads the whole snapshot and drops the gas.

        Returns
        -------
        Snapshot
            ``gas`` has zero elements; ``stars``, ``time``, ``center`` as ``series[i]``.
        """
        n = len(self.paths)
        if not -n <= i < n:
            raise IndexError(f"snapshot index {i} out of range for {n} snapshots")
        i %= n
        reader = getattr(self.module, "read_stars", None)
        if reader is None:
            snap = self[i]
            snap = dataclasses.replace(snap, gas=GasData.empty())
        else:
            snap = _call(reader, self.paths[i], center=self.center, **self.options_for(i))
        self._n_stars[i] = snap.stars.n
        return snap

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]

    def n_stars(self, i):
        """Number of stars in snapshot ``i`` (from the header where the format allows)."""
        if self._n_stars[i] is None:
            counter = getattr(self.module, "read_n_stars", None)
            if counter is not None:
                self._n_stars[i] = int(_call(counter, self.paths[i], **self.options_for(i)))
            else:
                self._n_stars[i] = self[i].stars.n
        return self._n_stars[i]

    @property
    def t0_index(self):
        """Index of the first snapshot holding at least one star.

        Raises
        ------
        SnapshotError
            If no snapshot holds a star.
        """
        if self._t0_index is None:
            for i in range(len(self)):
                if self.n_stars(i) > 0:
                    self._t0_index = i
                    break
            else:
                raise SnapshotError(
                    f"{self.directory}: none of the {len(self)} snapshots holds a star, so t0 "
                    "(the first snapshot with a star) is undefined"
                )
        return self._t0_index

    @property
    def t0_myr(self):
        """Simulation time of the t0 snapshot, Myr."""
        return float(self.times_myr[self.t0_index])

    def files(self, i):
        """Every file of snapshot ``i``."""
        path = self.paths[i]
        lister = getattr(self.module, "snapshot_files", None)
        if lister is not None:
            return [Path(p) for p in _call(lister, path, **self.options_for(i))]
        if path.is_dir():
            return sorted(p for p in path.rglob("*") if p.is_file())
        return [path]

    def file_info(self):
        """Provenance: ``[{"path", "size", "mtime"}]`` for every file of every snapshot."""
        info = []
        for i in range(len(self)):
            for p in self.files(i):
                st = p.stat()
                info.append({"path": str(p.resolve()), "size": st.st_size, "mtime": st.st_mtime})
        return info

    def __repr__(self):
        return (
            f"SnapshotSeries({str(self.directory)!r}, code={self.code!r}, n={len(self)}, "
            f"t={self.times_myr[0]:.4g}..{self.times_myr[-1]:.4g} Myr)"
        )
