"""``--code yt`` in a fresh process: yt's frontends are found before sniffing, FLASH's
particle files are not taken for snapshots, and AREPO (a code D-CAF has no reader for)
and FLASH read generically give the parameters the native readers give. AREPO's gas is
Voronoi cells without a size in the file: the generic reader sizes them from their
volumes, and the native reader given the same sizes gives the same parameters."""

import json
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest

from dcaf_extract.fits.quality import FitQualityWarning
from dcaf_extract.formats import generic
from dcaf_extract.pipeline import ExtractOptions, run_extraction
from dcaf_extract.snapshot import SnapshotError
from dcaf_extract.snapshot.series import SnapshotSeries

from .arepo import FIELD_MAP_TOML, sized_by_volume, write_arepo_series

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures"

#: TORCH through yt's FLASH frontend: stars are the particles with csgm == 0
FLASH_FIELD_MAP_TOML = """\
gas_potential = ["flash", "gpot"]
gas_smoothing_length = ["index", "dx"]
star_type = "io"
star_id = "particle_tag"
star_position = ["particle_posx", "particle_posy", "particle_posz"]
star_velocity = ["particle_velx", "particle_vely", "particle_velz"]
star_mass = "particle_mass"
star_formation_time = "particle_creation_time"
formation_time_unit = "code_time"
star_where = ["particle_csgm", "==", 0]
"""

#: benchmark parameters compared (all but the provenance-like ones)
PARAMETERS = ("F_ret_max", "t_ge", "t_exp", "R_pl0", "M0", "R_pl_star", "sigma0",
              "kappa_sigma", "eta_r", "eta_sigma", "N_star", "M_star", "t0_sim")  # fmt: skip

SCRIPT = """\
import json, sys
assert "yt" not in sys.modules  # a fresh process: no frontend imported yet
from dcaf_extract.cli import main
from dcaf_extract.formats import generic
from dcaf_extract.tables import read_benchmark

arepo, flash, out = sys.argv[1:4]
result = {}
assert main(["run", arepo, "--code", "yt", "--field-map", out + "/arepo.toml",
             "--index-dir", out + "/index", "-o", out + "/arepo-extract", "--no-progress"]) == 0
from yt.utilities.object_registries import output_type_registry
result["registered"] = len(output_type_registry)
scan = generic.scan(flash)
result["members"] = sorted(p.name for p in scan.snapshots)
result["ignored"] = {i.path.name: i.reason for i in scan.ignored}
assert main(["run", flash, "--code", "yt", "--field-map", out + "/flash.toml",
             "-o", out + "/flash-extract", "--no-progress"]) == 0
for name in ("arepo", "flash"):
    result[name] = {k: float(v) for k, v in read_benchmark(out + f"/{name}-extract").items()
                    if isinstance(v, (int, float))}
print(json.dumps(result))
"""


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    """One fresh interpreter runs both generic extractions (imports paid once)."""
    out = tmp_path_factory.mktemp("generic-fresh")
    write_arepo_series(FIXTURES / "starforge_single", out / "arepo")
    (out / "arepo.toml").write_text(FIELD_MAP_TOML)
    (out / "flash.toml").write_text(FLASH_FIELD_MAP_TOML)
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(out / "arepo"), str(FIXTURES / "torch_plt"), str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return {**json.loads(proc.stdout.strip().splitlines()[-1]), "stderr": proc.stderr}


def _native(directory, tmp_path, *, options=None):
    with warnings.catch_warnings():  # what the fits flag is not the subject here
        warnings.simplefilter("ignore", FitQualityWarning)
        res = run_extraction(
            SnapshotSeries.open(directory), tmp_path / directory.name, options=options
        )
    return res.benchmark


def _compare(got, want, rtol):
    for key in PARAMETERS:
        assert got[key] == pytest.approx(float(want[key]), rel=rtol, abs=1e-12), key


def test_arepo_read_through_yt_in_a_fresh_process(fresh, tmp_path):
    """The AREPO frontend is not registered by `import yt`; the scan imports it. Its cells
    are spread over their volumes' size, as the native reader spreads the same sizes."""
    assert fresh["registered"] > 50
    assert "field map gives no gas_smoothing_length" in fresh["stderr"]
    sized = sized_by_volume(FIXTURES / "starforge_single", tmp_path / "sized")
    want = _native(sized, tmp_path, options=ExtractOptions(cell_mass="spread"))
    _compare(fresh["arepo"], want, 1e-9)
    points = _native(FIXTURES / "starforge_single", tmp_path)  # as point masses: not the same
    assert abs(fresh["arepo"]["F_ret_max"] / float(points["F_ret_max"]) - 1) > 1e-3


def test_flash_read_through_yt_like_the_torch_reader(fresh, tmp_path):
    assert fresh["members"] == [f"torch_hdf5_plt_cnt_{k:04d}" for k in range(5)]
    for k in (2, 3, 4):
        assert fresh["ignored"][f"torch_hdf5_part_{k:04d}"] == (
            "particle file of the FLASHDataset outputs"
        )
    # yt's Msun and FLASH's cgs differ from astropy's IAU values by ~3e-6
    _compare(fresh["flash"], _native(FIXTURES / "torch_plt", tmp_path), 1e-5)


def test_multi_file_pieces_are_not_snapshots(tmp_path):
    d = tmp_path / "top"
    d.mkdir()
    for f in sorted((FIXTURES / "starforge_multi" / "snapdir_002").iterdir()):
        shutil.copy(f, d / f.name)
    scan = generic.scan(d)
    assert scan.snapshots == [d / "snapshot_002.0.hdf5"]
    reasons = {i.path.name: i.reason for i in scan.ignored}
    assert reasons["snapshot_002.1.hdf5"] == "sidecar of snapshot_002.0.hdf5"


def test_a_member_yt_cannot_read_and_two_codes(tmp_path):
    d = tmp_path / "arepo"
    write_arepo_series(FIXTURES / "starforge_single", d)
    (d / "snap_003.hdf5").write_bytes(b"")
    with pytest.raises(SnapshotError, match=r"snap_003\.hdf5: empty file .*named like the yt"):
        SnapshotSeries.open(d, code="yt")
    (d / "snap_003.hdf5").unlink()
    shutil.copy(FIXTURES / "torch_plt" / "torch_hdf5_plt_cnt_0002", d)
    with pytest.raises(
        SnapshotError,
        match=r"datasets of more than one code in one directory \(arepo \(ArepoHDF5Dataset\): "
        r"snap_000\.hdf5; flash \(FLASHDataset\): torch_hdf5_plt_cnt_0002\)",
    ):
        SnapshotSeries.open(d, code="yt")


def test_star_where_selects_stars_from_sinks():
    fm = generic.FieldMap.from_dict(
        {"star_type": "io", "star_where": ["particle_csgm", "==", 0]}, source="t"
    )
    assert fm.star_where == ("particle_csgm", "==", 0)
    with pytest.raises(ValueError, match="star_where must be"):
        generic.FieldMap(star_where=("particle_csgm", "~", 0))
    path = FIXTURES / "torch_plt" / "torch_hdf5_plt_cnt_0003"
    import tomllib

    snap = generic.read_snapshot(
        path, field_map=generic.FieldMap.from_dict(tomllib.loads(FLASH_FIELD_MAP_TOML))
    )
    with h5py.File(FIXTURES / "torch_plt" / "torch_hdf5_part_0003", "r") as f:
        names = [n[0].decode().strip() for n in f["particle names"][:]]
        table = f["tracer particles"][...]
    stars = table[table[:, names.index("csgm")] == 0]
    np.testing.assert_array_equal(
        np.sort(snap.stars.id), np.sort(stars[:, names.index("tag")].astype(np.int64))
    )
    assert snap.meta["amr"] and snap.meta["yt_class"] == "FLASHDataset"
