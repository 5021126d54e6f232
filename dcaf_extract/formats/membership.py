"""Which entries of a directory belong to a series: naming patterns, members, the rest.

A code names its snapshots after a pattern: GIZMO ``<SnapshotFileBase>_NNN.hdf5`` (and
``snapdir_NNN/``), FLASH ``<basenm>_hdf5_plt_cnt_NNNN``. Every entry whose name follows
the series' pattern is a *member*: if it cannot be opened, is not a snapshot of that code
or is a dangling link, the series stops with one error naming it (a snapshot is never
left out in silence). Entries that follow no pattern of the series are *ignored*, each
with the reason, and ``dcaf-extract info`` lists them.

A name's pattern is the name with every run of digits replaced by ``#``
(``snapshot_004.hdf5`` -> ``snapshot_#.hdf5``): output numbers vary, the rest does not.
"""

import os
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ..snapshot import SnapshotError

__all__ = [
    "Ignored",
    "Member",
    "Scan",
    "dangling_link",
    "group_by_pattern",
    "name_pattern",
    "problem_of",
    "raise_broken",
    "several_runs_note",
    "summarise_ignored",
]

_DIGITS = re.compile(r"\d+")


def name_pattern(name):
    """The naming pattern of a file name: every run of digits replaced by ``#``."""
    return _DIGITS.sub("#", name)


def dangling_link(path):
    """``"dangling symbolic link to TARGET"`` when ``path`` is one, else None."""
    path = Path(path)
    if path.is_symlink() and not path.exists():
        return f"dangling symbolic link to {os.readlink(path)}"
    return None


def problem_of(exc, path):
    """The problem a SnapshotError states about ``path``, without the path in front."""
    text = str(exc)
    prefix = f"{path}: "
    return text[len(prefix) :] if text.startswith(prefix) else text


@dataclass(frozen=True)
class Ignored:
    """A directory entry that is not part of the series.

    Attributes
    ----------
    path : Path
    reason : str
        Why (e.g. "not an HDF5 file", "yt index file").
    code : str or None
        The other code the entry belongs to, where recognised ("torch", "yt").
    """

    path: Path
    reason: str
    code: str | None = None


@dataclass(frozen=True)
class Member:
    """An entry named like the series' snapshots.

    Attributes
    ----------
    path : Path
    problem : str or None
        Why it cannot be read as a snapshot (None: it can).
    options : dict
        Reader options for this snapshot only (TORCH: its ``particle_file``).
    """

    path: Path
    problem: str | None = None
    options: dict = field(default_factory=dict)


@dataclass
class Scan:
    """What a format found in a directory.

    Attributes
    ----------
    code : str
    members : list of Member
        The series' snapshots, good or broken (unordered: the series orders by time).
    ignored : list of Ignored
        Entries that are not the series' snapshots.
    notes : list of str
        Things about the series a user should be told once (``dcaf-extract info``).
    """

    code: str
    members: list = field(default_factory=list)
    ignored: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    @property
    def snapshots(self):
        """The members that can be read, as paths."""
        return [m.path for m in self.members if m.problem is None]

    @property
    def broken(self):
        """The members that cannot be read."""
        return [m for m in self.members if m.problem is not None]

    def options(self):
        """Path -> the per-snapshot reader options of the readable members."""
        return {m.path: dict(m.options) for m in self.members if m.problem is None}


def group_by_pattern(candidates, code):
    """Members and ignored entries from ``(path, pattern, problem, foreign)`` candidates.

    A pattern is the series' when at least one of its entries is a good snapshot; all
    its entries are then members, good or broken. The entries of the other patterns are
    ignored, with their problem as the reason.
    """
    good = {pattern for _, pattern, problem, _ in candidates if problem is None}
    scan = Scan(code)
    for path, pattern, problem, foreign in candidates:
        if pattern in good:
            scan.members.append(Member(path, problem))
        else:
            scan.ignored.append(Ignored(path, problem or "not a snapshot", foreign))
    return scan


def several_runs_note(runs, what):
    """The note (or None) for snapshots named after more than one run: ``runs`` maps a
    naming pattern (or FLASH base name) to its paths.

    Names do not decide the series (times do), so such a directory is read as one run;
    the note says so, since two runs copied into one directory would be interleaved.
    """
    if len(runs) <= 1:
        return None
    parts = "; ".join(
        f"{len(paths)} like {sorted(paths)[0].name}"
        for _, paths in sorted(runs.items(), key=lambda kv: -len(kv[1]))
    )
    return (
        f"{what} named in {len(runs)} ways ({parts}) are read as one run, in time order; "
        "if they are two runs, give each a directory of its own"
    )


def raise_broken(scan, directory):
    """Raise one SnapshotError naming the first broken member of ``scan`` (if any)."""
    broken = scan.broken
    if not broken:
        return
    first = broken[0]
    more = f" (and {len(broken) - 1} more named like it)" if len(broken) > 1 else ""
    raise SnapshotError(
        f"{first.path}: {first.problem}{more}; it is named like the {scan.code} snapshots of "
        f"{directory}, so the series stops rather than leave it out (repair it or move it "
        "out of the directory)"
    )


def summarise_ignored(ignored, *, examples=2):
    """``[(reason, count, [example names])]``, most common reason first."""
    counts = Counter(i.reason for i in ignored)
    out = []
    for reason, n in counts.most_common():
        names = [i.path.name for i in ignored if i.reason == reason][:examples]
        out.append((reason, n, names))
    return out
