"""A snapshot format D-CAF does not have (test only): one NumPy ``.npz`` file per snapshot.

``snap_NNN.npz`` holds ``time_myr`` (Myr, the simulation clock), ``center_pc``, the
gas (``gas_position`` pc, ``gas_mass`` Msun, ``gas_density`` Msun/pc^3,
``gas_potential`` (km/s)^2, ``gas_velocity`` km/s) and the stars (``star_id``,
``star_position``, ``star_velocity``, ``star_mass``, ``star_formation_time``, and
where the code keeps it ``star_protostellar_mass``). :func:`write_series` writes such
a series from the snapshots of any format D-CAF reads.

A reader outside the GADGET and FLASH families writes the functions of a format
itself: ``CODE``, ``GAS_ELEMENTS``, ``OPTIONS``, ``find_snapshots`` (or ``scan``),
``is_snapshot``, ``read_time_myr`` and ``read_snapshot``
(:mod:`dcaf_extract.formats`); the package checks the values it returns.
"""

import zipfile
from pathlib import Path

import numpy as np

from dcaf_extract.snapshot import GasData, Snapshot, SnapshotError, StarData

CODE = "test-npz"
GAS_ELEMENTS = "particles"
OPTIONS = ()

_GAS = ("position", "mass", "density", "potential", "velocity")
_STARS = ("id", "position", "velocity", "mass", "formation_time")


def _open(path):
    try:
        return np.load(path)
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise SnapshotError(f"{path}: not a readable .npz file ({exc})") from None


def is_snapshot(path):
    """A ``.npz`` file with a ``time_myr`` entry."""
    path = Path(path)
    if path.suffix != ".npz" or not path.is_file():
        return False
    try:
        with _open(path) as f:
            return "time_myr" in f.files
    except SnapshotError:
        return False


def find_snapshots(directory):
    """The snapshots of ``directory``: its ``snap_*.npz`` files."""
    return sorted(p for p in Path(directory).glob("snap_*.npz") if is_snapshot(p))


def read_time_myr(path):
    with _open(path) as f:
        return float(f["time_myr"])


def read_snapshot(path, *, center=None):
    with _open(path) as f:
        gas = GasData(**{k: f[f"gas_{k}"] for k in _GAS})
        own = f["star_protostellar_mass"] if "star_protostellar_mass" in f.files else None
        stars = StarData(**{k: f[f"star_{k}"] for k in _STARS}, protostellar_mass=own)
        return Snapshot(
            path=Path(path),
            code=CODE,
            time=float(f["time_myr"]),
            gas=gas,
            stars=stars,
            center=np.asarray(f["center_pc"] if center is None else center, dtype=float),
            meta={"prescribed": bool(f["prescribed"])},
        )


def write_series(snapshots, directory):
    """Write each :class:`~dcaf_extract.snapshot.Snapshot` of ``snapshots`` as
    ``directory/snap_NNN.npz``; returns the paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for k, snap in enumerate(snapshots):
        arrays = {f"gas_{name}": getattr(snap.gas, name) for name in _GAS}
        arrays |= {f"star_{name}": getattr(snap.stars, name) for name in _STARS}
        if snap.stars.protostellar_mass is not None:
            arrays["star_protostellar_mass"] = snap.stars.protostellar_mass
        path = directory / f"snap_{k:03d}.npz"
        np.savez(
            path,
            time_myr=snap.time,
            center_pc=snap.center,
            prescribed=bool(snap.meta.get("prescribed", False)),
            **arrays,
        )
        out.append(path)
    return out
