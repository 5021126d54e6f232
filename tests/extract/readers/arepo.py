"""A minimal AREPO HDF5 series made from a GIZMO one, for the generic (yt) reader tests.

yt's AREPO frontend claims an HDF5 file with a ``Header`` and a ``Config`` group whose
attributes include ``VORONOI`` (``ArepoHDF5Dataset._is_valid``, yt 4.4) and takes the
code units from ``Parameters`` (``UnitLength_in_cm`` ...). D-CAF has no reader of its own
for AREPO, so these files are read only through ``--code yt`` and a field map.
"""

import shutil
from pathlib import Path

import h5py
import numpy as np

#: The field map of these files (TOML, as a user would write it).
FIELD_MAP_TOML = """\
gas_mass = ["PartType0", "Masses"]
gas_position = ["PartType0", "Coordinates"]
gas_density = ["PartType0", "Density"]
gas_potential = ["PartType0", "Potential"]
potential_unit = "code_velocity**2"
star_type = "PartType4"
star_id = "ParticleIDs"
star_position = "Coordinates"
star_velocity = "Velocities"
star_mass = "Masses"
star_formation_time = "GFM_StellarFormationTime"
formation_time_unit = "code_time"
"""

_GAS = ("Coordinates", "Velocities", "Masses", "Density", "Potential", "ParticleIDs")


def write_arepo_series(src, dst):
    """AREPO ``snap_NNN.hdf5`` files holding the gas and stars of GIZMO ``src/snapshot_*``.

    Stars become PartType4 (AREPO's stars), their ``BH_Mass`` the masses, their
    ``ProtoStellarAge`` the ``GFM_StellarFormationTime`` (a time: no cosmology).
    """
    src, dst = Path(src), Path(dst)
    dst.mkdir(parents=True, exist_ok=True)
    out = []
    for path in sorted(src.glob("snapshot_*.hdf5")):
        target = dst / path.name.replace("snapshot_", "snap_")
        with h5py.File(path, "r") as f, h5py.File(target, "w") as g:
            h = f["Header"].attrs
            counts = np.array(h["NumPart_ThisFile"], dtype=np.int64)
            counts[4], counts[5] = counts[5], 0
            header = g.create_group("Header").attrs
            for key in ("Time", "BoxSize", "MassTable"):
                header[key] = h[key]
            header["NumPart_ThisFile"] = counts.astype(np.int32)
            header["NumPart_Total"] = counts.astype(np.uint32)
            header["NumPart_Total_HighWord"] = np.zeros(6, np.uint32)
            header["NumFilesPerSnapshot"] = 1
            for key, value in (("HubbleParam", 1.0), ("Omega0", 0.0), ("Redshift", 0.0)):
                header[key] = value
            params = g.create_group("Parameters").attrs
            params["UnitLength_in_cm"] = h["UnitLength_In_CGS"]
            params["UnitMass_in_g"] = h["UnitMass_In_CGS"]
            params["UnitVelocity_in_cm_per_s"] = h["UnitVelocity_In_CGS"]
            params["ComovingIntegrationOn"] = 0
            g.create_group("Config").attrs["VORONOI"] = 1
            gas = g.create_group("PartType0")
            for name in _GAS:
                gas[name] = f["PartType0"][name][...]
            if "PartType5" in f:
                s, stars = f["PartType5"], g.create_group("PartType4")
                for name in ("Coordinates", "Velocities", "ParticleIDs"):
                    stars[name] = s[name][...]
                stars["Masses"] = s["BH_Mass"][...]
                stars["GFM_StellarFormationTime"] = s["ProtoStellarAge"][...]
        out.append(target)
    return out


def sized_by_volume(src, dst):
    """A copy of the GIZMO series ``src`` whose SmoothingLength is (Masses / Density)^(1/3),
    the cell size D-CAF gives cells that have none in the file (AREPO's)."""
    shutil.copytree(src, dst)
    for path in dst.glob("snapshot_*.hdf5"):
        with h5py.File(path, "r+") as f:
            gas = f["PartType0"]
            size = np.cbrt(gas["Masses"][...].astype(float) / gas["Density"][...])
            del gas["SmoothingLength"]  # float32 in the file: rounded, it would not be the same
            gas["SmoothingLength"] = size
    return dst
