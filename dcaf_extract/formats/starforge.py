"""STARFORGE / GIZMO HDF5 snapshots (h5py, or yt's gizmo frontend).

Layouts: a single file (``snapshot_NNN.hdf5``; any name works) or a multi-file
snapshot, a directory ``snapdir_NNN`` of ``snapshot_NNN.K.hdf5`` (K = 0 ..
``NumFilesPerSnapshot`` - 1). Gas is ``PartType0`` (Coordinates, Velocities, Masses,
Density, SmoothingLength, and Potential where the run wrote it; without a Masses block,
every gas particle weighs the Header's ``MassTable[0]``); stars are ``PartType5``
(ParticleIDs, Coordinates, Velocities, the gravitating mass ``Masses`` (else ``BH_Mass``,
else the Header's MassTable), the protostellar mass ``BH_Mass`` where present, and the
formation time ``ProtoStellarAge``, else ``StellarFormationTime``, a time in code units
despite its name). A GIZMO sink's ``Masses`` is its ``BH_Mass`` plus the mass in its
accretion reservoir ``BH_Mass_AlphaDisk`` (GIZMO's user guide, snapshot fields of
particle type 5): the mass that gravitates and that gas + stars conserve. A snapshot
before the first star has no ``PartType5`` group. A file with a ``Config`` group is
AREPO's or GADGET-4's, not GIZMO's.

Code units come from the Header's ``UnitLength_In_CGS``, ``UnitMass_In_CGS`` and
``UnitVelocity_In_CGS`` and are passed to yt as ``unit_base`` (yt ignores them
otherwise and reads kpc, 1e10 Msun/h, km/s); without them STARFORGE's pc, Msun, m/s are
assumed, with a :class:`UnitsFallbackWarning`. yt caches its particle index in a
``.ewah`` file: beside the snapshot when that directory is writable, else under
:func:`cache_dir` (``$DCAF_CACHE`` or ``~/.cache/dcaf``), or in ``index_dir``.

This module is the GIZMO :data:`DIALECT` of the GADGET-HDF5 layer
(:mod:`~dcaf_extract.formats.gadget`: files, Header;
:mod:`~dcaf_extract.formats.gadget_units`: the code units;
:mod:`~dcaf_extract.formats.gadget_layout`: the particle groups;
:mod:`~dcaf_extract.formats.gadget_read`: the arrays). Header sniffing, validation,
times and the stars use h5py only (cheap). The gas fields are read straight from the
files with h5py (``engine="h5py"``, the default) or through yt's gizmo frontend
(``engine="yt"``); both give the same arrays, bit for bit.
"""

from ..snapshot import SnapshotError
from . import DEFAULT_ENGINE, ENGINES, gadget, gadget_chunks, gadget_layout, gadget_read
from .gadget_read import OPTIONAL_GAS_FIELDS
from .gadget_units import CodeUnits, UnitsFallbackWarning
from .yt_support import cache_dir

__all__ = [
    "CODE",
    "DIALECT",
    "ENGINES",
    "GAS_ELEMENTS",
    "OPTIONAL_GAS_FIELDS",
    "OPTIONS",
    "STARFORGE_UNITS",
    "TIME_DATASET",
    "SnapshotError",
    "GizmoUnits",
    "UnitsFallbackWarning",
    "cache_dir",
    "find_snapshots",
    "index_filename",
    "is_snapshot",
    "load_yt",
    "read_header",
    "read_n_stars",
    "read_gas_chunks",
    "read_snapshot",
    "read_stars",
    "read_summary",
    "read_time_myr",
    "scan",
    "snapshot_files",
    "uses_index_dir",
]

CODE = "starforge"

#: The gas is SPH particles (point masses).
GAS_ELEMENTS = "particles"

#: The :meth:`~dcaf_extract.snapshot.series.SnapshotSeries.open` options this reader takes.
OPTIONS = ("engine", "gas_fields", "index_dir")

#: The header entry a snapshot's time is read from (named in errors).
TIME_DATASET = "Header/Time"

#: STARFORGE's code units (pc, Msun, m/s), as written in its Header.
STARFORGE_UNITS = {
    "UnitLength_In_CGS": 3.085678e18,
    "UnitMass_In_CGS": 1.989e33,
    "UnitVelocity_In_CGS": 100.0,
}


class GizmoUnits(CodeUnits):
    """GIZMO code units (cgs values from the Header); STARFORGE's where a Header has none."""

    CODE_NAME = "GIZMO"
    DEFAULTS = STARFORGE_UNITS
    DEFAULTS_TEXT = "STARFORGE code units (pc, Msun, m/s)"


def _foreign(f):
    """GIZMO writes no ``Config`` group; AREPO and GADGET-4 do."""
    if "Config" in f:
        return (
            "an AREPO or GADGET-4 snapshot ('Config' group), not GIZMO: read it with "
            "--code yt --field-map FIELDS.toml",
            "yt",
        )
    return None, None


#: What GIZMO's snapshots hold beyond the GADGET-HDF5 layout.
DIALECT = gadget.Dialect(
    name="GIZMO",
    code=CODE,
    units=GizmoUnits,
    star_type=5,
    # the gravitating mass (star + accretion reservoir) moves the stars and counts in the
    # SFE; BH_Mass (the star alone) is kept beside it (docs/method.md section 1.5.3)
    star_mass_fields=("Masses", "BH_Mass"),
    star_time_fields=("ProtoStellarAge", "StellarFormationTime"),
    star_protostellar_fields=("BH_Mass",),
    foreign=_foreign,
    # GIZMO before 2021 wrote no GIZMO_version: yt takes such files for Gadget
    yt_classes=("GizmoDataset", "GadgetHDF5Dataset"),
)


def scan(directory):
    """The GIZMO snapshots of ``directory`` as a :class:`~.membership.Scan`.

    Candidates are the files (HDF5 by name or content, dangling links included) and the
    directories holding ``PREFIX.K.hdf5`` files (multi-file snapshots). A naming pattern
    (:func:`~.membership.name_pattern`) with at least one good GIZMO snapshot is the
    series': all its entries are members, good or broken; every other entry is ignored
    with its reason (another code's file: with that code, for :func:`detect`).
    """
    return gadget.scan(directory, DIALECT)


def find_snapshots(directory):
    """The readable GIZMO snapshots in ``directory`` (files and snapdirs), in name order."""
    return gadget.find_snapshots(directory, DIALECT)


def is_snapshot(path):
    """True when ``path`` is a GIZMO snapshot file or snapdir (header sniff only)."""
    return gadget.is_snapshot(path, DIALECT)


def snapshot_files(path):
    """Every file of a snapshot: the file itself, or the ``NumFilesPerSnapshot`` files.

    Raises
    ------
    SnapshotError
        If the header cannot be read or a file of a multi-file snapshot is missing.
    """
    return gadget.snapshot_files(path, DIALECT)


def read_header(path):
    """The Header attributes of one GIZMO file as a dict (h5py only; cached per file).

    Raises
    ------
    SnapshotError
        If the file is empty, not HDF5, truncated, of another code, or lacks a Header.
    """
    return gadget.read_header(path, DIALECT)


def read_time_myr(path):
    """Simulation time (Myr) from the Header's ``Time`` and its code units."""
    return gadget.read_time_myr(path, DIALECT, TIME_DATASET)


def read_n_stars(path):
    """Number of stars (``PartType5``) in the snapshot, from the Header(s)."""
    return gadget.read_n_stars(path, DIALECT)


def read_summary(path):
    """Counts and total masses of a snapshot without yt (h5py, mass columns only).

    Returns
    -------
    dict
        time_myr, center_pc (domain centre, None without a BoxSize), n_gas, n_stars,
        gas_mass_msun, star_mass_msun (the stars' gravitating mass ``Masses``, else
        ``BH_Mass``, as :func:`read_snapshot` reads it).
    """
    return gadget_layout.read_summary(path, DIALECT)


def index_filename(path, *, index_dir=None):
    """Where yt's ``.ewah`` particle index of snapshot ``path`` is kept.

    Beside the snapshot's first file when ``index_dir`` is None and that directory is
    writable; else in ``index_dir`` (or :func:`cache_dir`) under a name made unique by
    a hash of the snapshot's absolute path.
    """
    from .yt_support import index_filename as place

    return place(gadget.first_file(path), index_dir=index_dir)


def uses_index_dir(engine=DEFAULT_ENGINE, **_options):
    """Whether a read with these options has yt build a particle index (``engine="yt"``)."""
    return engine == "yt"


def load_yt(path, *, index_dir=None):
    """Open a GIZMO snapshot with ``yt.load`` using the Header's code units.

    Returns
    -------
    (ds, GizmoUnits)
    """
    return gadget_read.load_yt(path, DIALECT, index_dir=index_dir)


def read_stars(path, *, center=None, engine=DEFAULT_ENGINE, **_options):
    """Read only the stars, time and centre of a snapshot (h5py: PartType5 + Header).

    The stars, time and centre are those :func:`read_snapshot` returns (both engines
    read the stars this way); the gas is empty (zero-length arrays). For the pipeline's
    stars-only pass, which would otherwise read every gas field.

    Parameters
    ----------
    path : path-like
        A snapshot file, or a multi-file snapshot directory.
    center : (3,) float, optional
        Analysis centre, pc; default the domain centre (BoxSize / 2; without a BoxSize
        the middle of the gas's extent, from the coordinates read in blocks).
    engine : {"h5py", "yt"}
        Accepted for symmetry with :func:`read_snapshot`; recorded in ``meta``.

    Raises
    ------
    SnapshotError
        As :func:`read_snapshot` for the Header and the PartType5 group.
    """
    return gadget_read.read_stars(
        path, DIALECT, center=center, engine=engine, time_dataset=TIME_DATASET
    )


def read_gas_chunks(path, *, rows, gas_fields=None, engine=DEFAULT_ENGINE, **_options):
    """The gas of a snapshot in chunks of at most ``rows`` rows, read on iteration.

    The arrays of :func:`read_snapshot` (h5py engine) a chunk at a time, for snapshots
    too large to hold whole: :class:`dcaf_extract.formats.gadget_chunks.GasChunks`.
    None for ``engine="yt"`` (yt reads a snapshot whole).
    """
    if engine != "h5py":
        return None
    return gadget_chunks.gas_chunks(path, DIALECT, gas_fields=gas_fields, rows=rows)


def read_snapshot(path, *, center=None, index_dir=None, engine=DEFAULT_ENGINE, gas_fields=None):
    """Read one STARFORGE / GIZMO snapshot into D-CAF units.

    Parameters
    ----------
    path : path-like
        A snapshot file, or a multi-file snapshot directory (``snapdir_NNN``).
    center : (3,) float, optional
        Analysis centre, pc; default the domain centre (BoxSize / 2 on each axis; without
        a BoxSize, yt's domain centre, or for h5py the middle of the gas's extent).
    index_dir : path-like, optional
        Where yt's particle index is cached (see :func:`index_filename`).
    engine : {"h5py", "yt"}
        Read the gas fields straight from the files with h5py (default: into
        preallocated float64 arrays, converted in place, at ~1x the memory of the arrays
        returned), or through yt's gizmo frontend (the same arrays in the same order,
        several times slower: yt builds its particle index and field registry per
        snapshot). The stars (PartType5) are read with h5py by both engines (a few
        thousand rows), exactly as :func:`read_stars` reads them.
    gas_fields : iterable of str, optional
        Which of :data:`OPTIONAL_GAS_FIELDS` to read (where the snapshot has them);
        default all. Position, mass and density are always read; a field not asked
        for is None in the returned gas.

    Returns
    -------
    Snapshot
        ``code="starforge"``, time in Myr; ``meta`` holds the files, the code units,
        the Header and which fields were read.

    Raises
    ------
    SnapshotError
        Naming the file and the problem: unreadable, not a GIZMO snapshot, a missing
        group or field, counts that disagree with the Header, non-finite coordinates.
    """
    return gadget_read.read_snapshot(
        path,
        DIALECT,
        center=center,
        index_dir=index_dir,
        engine=engine,
        gas_fields=gas_fields,
        time_dataset=TIME_DATASET,
    )
