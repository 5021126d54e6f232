"""Runs from what an extraction of real GIZMO output could give (docs/method.md 1.9): a
background that needs a parameter the data could not give is one error naming it and
the background that runs without it; the tabulated one runs; merged sinks are not
replayed."""

import logging
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from dcaf_extract import tables
from dcaf_extract.fits.quality import FitQualityWarning
from dcaf_extract.pipeline import run_extraction
from dcaf_extract.snapshot.series import SnapshotSeries
from dcaf_sim import cli, formation
from dcaf_sim.config import config_from_extract
from dcaf_sim.run.runfile import read_run

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures"
EARLY = ("snapshot_011.hdf5", "snapshot_013.hdf5", "snapshot_016.hdf5", "snapshot_019.hdf5")


def _extract(directory, out):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitQualityWarning)  # the tables say it all too
        run_extraction(SnapshotSeries.open(directory), out)
    return out


@pytest.fixture(scope="module")
def early(tmp_path_factory):
    """gizmo_nofb up to before its retention peak: t_exp NaN."""
    snaps = tmp_path_factory.mktemp("early_snaps")
    for name in EARLY:
        shutil.copy(FIXTURES / "gizmo_nofb" / name, snaps / name)
    return _extract(snaps, tmp_path_factory.mktemp("early"))


@pytest.fixture(scope="module")
def accreting(tmp_path_factory):
    return _extract(FIXTURES / "gizmo_nofb", tmp_path_factory.mktemp("nofb"))


@pytest.fixture(scope="module")
def jets(tmp_path_factory):
    return _extract(FIXTURES / "gizmo_jets", tmp_path_factory.mktemp("jets"))


def test_the_parameterized_gas_without_t_exp_is_one_error_naming_the_way_out(early):
    with pytest.raises(ValueError) as err:
        config_from_extract(early, gas="parameterized")
    text = str(err.value)
    assert "--gas parameterized needs t_exp" in text
    assert "no snapshot after the retention peak" in text and "--gas tabulated" in text
    assert len(text.splitlines()) == 1


def test_the_tabulated_gas_runs_without_the_two_phase_law(early, caplog):
    """Past the gas table's end the background holds its last values: there is no
    two-phase law to continue it by."""
    with caplog.at_level(logging.WARNING):
        config = config_from_extract(early, gas="tabulated", t_end=1.0)
    assert any("after = 'hold'" in r.getMessage() for r in caplog.records)
    gas = tables.read_gas_table(early)
    background = config.gas.background
    assert background.law.after == "hold"
    assert float(background.mass(5.0)) == pytest.approx(gas["M_pl"][-1], rel=1e-12)
    assert float(background.scale_radius(5.0)) == pytest.approx(gas["R_pl"][-1], rel=1e-12)


def test_a_t_exp_that_describes_accretion_is_said_when_the_run_uses_it(accreting, caplog):
    with caplog.at_level(logging.WARNING):
        config_from_extract(accreting, gas="parameterized")
    said = [r.getMessage() for r in caplog.records if "flagged accretion" in r.getMessage()]
    assert any(m.split(": ", 1)[1].startswith("t_exp is flagged accretion") for m in said)
    assert any("t_ge is flagged accretion" in m for m in said)


def test_merged_sinks_are_not_replayed_as_stars(jets):
    births = tables.read_births(jets)
    bench = tables.read_benchmark(jets)
    plan = formation.gradual_from_births(births, masses="table", phase_space="table", rng=0)
    assert len(plan.id) == bench["N_star"] < len(births["id"])
    kept = births["status"] != "merged"
    assert set(plan.id.tolist()) == set(births["id"][kept].tolist())
    assert plan.mass.sum() == pytest.approx(bench["M_star"], rel=1e-12)


def test_the_command_line_says_it_in_one_line(early, tmp_path, capsys):
    args = ["run", "--from-extract", str(early), "--gas", "parameterized"]
    assert cli.main([*args, "-o", str(tmp_path / "x.h5")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("dcaf-sim run: error: ") and "needs t_exp" in err
    assert len(err.splitlines()) == 1 and not (tmp_path / "x.h5").exists()


@pytest.mark.amuse
def test_a_tabulated_run_from_a_series_without_expulsion(early, tmp_path):
    """The recorded births of the real run, in the gas it was measured to have."""
    out = tmp_path / "run.h5"
    args = ["run", "--from-extract", str(early), "--gas", "tabulated", "-o", str(out)]
    assert cli.main([*args, "--t-end", "0.25", "--dt-output", "0.125", "--no-progress"]) == 0
    run = read_run(out)
    assert run.complete and run.config["gas"]["law"] == "tabulated"
    births = tables.read_births(early)
    born = run.snapshot(-1)
    assert len(born["id"]) == int(np.sum(births["status"] != "merged"))
