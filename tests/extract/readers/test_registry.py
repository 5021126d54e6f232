"""The format registry is the one list of readers: a format registered from outside the
package (docs/design.md's AREPO reader, on the GADGET-HDF5 layer) is offered by
``--code``, found by detection, summarised by ``info`` and extracted by ``run``, with no
other edit; what a format declares (its gas elements, its options) is what the
extraction and the command line read. The reader is registered under a throw-away code
(:data:`CODE`), so that a real AREPO reader, once added, takes "arepo" without a clash."""

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from astropy.table import Table

from dcaf_extract import cli, formats
from dcaf_extract.formats import Format
from dcaf_extract.pipeline import gas_fields_needed
from dcaf_extract.snapshot import SnapshotError
from dcaf_extract.snapshot.series import SnapshotSeries
from dcaf_extract.tables import read_benchmark

from .arepo import sized_by_volume, write_arepo_series

ROOT = Path(__file__).resolve().parents[3]
FIXTURES = ROOT / "tests" / "fixtures"
#: the code the design's AREPO reader is registered as here, and its module's name
CODE = "test-arepo"
MODULE = "test_arepo_reader"
#: benchmark parameters compared (all but the provenance-like ones)
PARAMETERS = ("F_ret_max", "t_ge", "t_exp", "R_pl0", "M0", "R_pl_star", "sigma0",
              "kappa_sigma", "eta_r", "eta_sigma", "N_star", "M_star", "t0_sim")  # fmt: skip


def _design_example():
    """The AREPO reader module shown in docs/design.md, "Adding a reader", with the
    throw-away :data:`CODE`."""
    text = (ROOT / "docs" / "design.md").read_text()
    section = text.split("## Adding a reader", 1)[1]
    module = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert 'CODE = "arepo"' in module
    return module.replace('CODE = "arepo"', f"CODE = {CODE!r}")


@pytest.fixture
def arepo_format(tmp_path, monkeypatch):
    """docs/design.md's AREPO module, importable as :data:`MODULE`, registered as :data:`CODE`."""
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    (plugins / f"{MODULE}.py").write_text(_design_example())
    monkeypatch.syspath_prepend(str(plugins))
    fmt = formats.register(Format(CODE, MODULE, "AREPO", "AREPO HDF5 snapshots"))
    yield fmt
    formats.unregister(CODE)
    sys.modules.pop(MODULE, None)


@pytest.fixture(scope="module")
def arepo_dir(tmp_path_factory):
    """The committed STARFORGE series in AREPO's layout (stars in PartType4, units in
    Parameters, a Config group)."""
    out = tmp_path_factory.mktemp("registry") / "arepo"
    write_arepo_series(FIXTURES / "starforge_single", out)
    return out


def _info(*args, capsys):
    assert cli.main(["info", *map(str, args), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_info_and_detection_take_a_registered_format(arepo_format, arepo_dir, capsys):
    assert CODE in formats.codes() and formats.detectable()[-1] == CODE
    got = _info(arepo_dir, "--code", CODE, capsys=capsys)
    want = _info(FIXTURES / "starforge_single", capsys=capsys)
    assert got["code"] == CODE and got["n_snapshots"] == want["n_snapshots"] == 5
    assert got["format"] == {
        "code": CODE,
        "title": "AREPO",
        "summary": "AREPO HDF5 snapshots",
        "module": MODULE,
        "gas_elements": "cells",
    }
    for key in ("times_myr", "gas_mass_msun", "star_mass_msun"):
        np.testing.assert_allclose(got[key], want[key], rtol=1e-12, err_msg=key)
    assert got["n_gas"] == want["n_gas"] and got["n_stars"] == want["n_stars"]
    assert got["t0_index"] == want["t0_index"] == 1
    # detection: GIZMO's reader calls these files another code's, AREPO's takes them
    assert _info(arepo_dir, capsys=capsys)["code"] == CODE
    series = SnapshotSeries.open(FIXTURES / "starforge_single")
    assert series.code == "starforge"  # and AREPO's reader leaves GIZMO's files alone


def test_run_extracts_a_registered_format_like_the_native_reader(arepo_format, arepo_dir,
                                                                   tmp_path):  # fmt: skip
    """The AREPO files hold no cell sizes: each cell is spread over the cube of its volume,
    as the native reader spreads the same sizes (docs/design.md, "Adding a reader")."""
    from dcaf_extract.pipeline import ExtractOptions, run_extraction

    argv = ["run", str(arepo_dir), "--code", CODE, "-o", str(tmp_path / "arepo")]
    assert cli.main([*argv, "--no-progress"]) == 0
    sized = sized_by_volume(FIXTURES / "starforge_single", tmp_path / "sized")
    spread = ExtractOptions(cell_mass="spread")
    run_extraction(SnapshotSeries.open(sized), tmp_path / "starforge", options=spread)
    out = {name: read_benchmark(tmp_path / name) for name in ("arepo", "starforge")}
    for key in PARAMETERS:
        assert float(out["arepo"][key]) == pytest.approx(float(out["starforge"][key]), rel=1e-9)
    provenance = Table.read(tmp_path / "arepo" / "benchmark.ecsv").meta["provenance"]
    assert provenance["code"] == CODE and provenance["format"]["module"] == MODULE
    # a stars-only read and the full read of the new format give the same stars
    series = SnapshotSeries.open(arepo_dir, code=CODE)
    full, stars = series[3], series.read_stars(3)
    np.testing.assert_array_equal(stars.stars.id, full.stars.id)
    np.testing.assert_array_equal(stars.stars.mass, full.stars.mass)
    assert full.meta["sources"]["stars.formation_time"] == "PartType4/GFM_StellarFormationTime"


def test_code_choices_and_option_checks_come_from_the_registry(arepo_format, arepo_dir, capsys):
    with pytest.raises(SystemExit):
        cli.main(["info", str(arepo_dir), "--code", "gadget"])
    err = capsys.readouterr().err
    assert "invalid choice: 'gadget' (choose from " in err  # the offending value
    assert all(repr(code) in err for code in ("starforge", "torch", "yt", CODE))  # the choices
    # the format takes no star_source: refused, naming the format that does
    assert cli.main(["info", str(arepo_dir), "--code", CODE, "--star-source", "amuse"]) == 1
    err = capsys.readouterr().err
    assert "--star-source amuse: only used with TORCH snapshots" in err
    assert cli.main(["info", str(arepo_dir), "--code", CODE, "--field-map", "f.toml"]) == 1
    err = capsys.readouterr().err
    assert "--field-map: only used with --code yt (" in err
    assert all(title in err for title in ("STARFORGE", "TORCH", "AREPO"))  # they need none
    # its declared gas elements decide which gas fields the extraction asks for
    assert gas_fields_needed("auto", CODE) == ("potential", "velocity", "smoothing_length")


def test_registry_refuses_what_would_be_ambiguous(arepo_format, monkeypatch):
    with pytest.raises(ValueError, match=f"'{CODE}' is registered already"):
        formats.register(Format(CODE, MODULE, "AREPO"))
    formats.register(Format("test-arepo-2", MODULE, "AREPO"))
    try:
        with pytest.raises(ValueError, match=f"{MODULE} says CODE = '{CODE}'"):
            formats.get_format("test-arepo-2")
    finally:
        formats.unregister("test-arepo-2")
    with pytest.raises(ValueError, match="unknown snapshot code 'gadget'; choose one of"):
        formats.get_format("gadget")
    monkeypatch.setattr(sys.modules[MODULE], "GAS_ELEMENTS", "voxels")
    with pytest.raises(ValueError, match="GAS_ELEMENTS = 'voxels'"):
        formats.get_format(CODE)


def test_gas_elements_are_what_the_formats_declare():
    assert formats.gas_elements("starforge") == "particles"
    assert formats.gas_elements("torch") == "cells"
    assert formats.gas_elements("yt") is None  # each dataset says
    assert formats.gas_elements("npz") is None  # not a registered format
    assert gas_fields_needed("auto", "starforge") == ("potential", "velocity")
    assert gas_fields_needed("auto", "torch") == ("potential", "velocity", "smoothing_length")


def test_detection_still_names_two_codes_in_one_directory(arepo_format, arepo_dir, tmp_path):
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    for name in ("snap_000.hdf5", "snap_001.hdf5"):
        (mixed / name).write_bytes((arepo_dir / name).read_bytes())
    (mixed / "snapshot_001.hdf5").write_bytes(
        (FIXTURES / "starforge_single" / "snapshot_001.hdf5").read_bytes()
    )
    with pytest.raises(SnapshotError, match=r"more than one code.*starforge: snapshot_001"):
        SnapshotSeries.open(mixed)
