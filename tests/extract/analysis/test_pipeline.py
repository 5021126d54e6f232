"""The series-level extraction on an in-memory-format series with known parameters."""

import numpy as np
import pytest
from astropy.table import Table

from dcaf_extract import tables
from dcaf_extract.models.gasmodel import TwoPhaseGasModel
from dcaf_extract.pipeline import run_extraction

from .memseries import NpzSeries, write_npz_series

T0, DT = 0.5, 0.2
TRUE = TwoPhaseGasModel(M0=4000.0, R_pl0=1.5, t_ge=T0 + 2.0, F_ret_max=2.5, t_exp=1.2, t0=T0)
TIMES = T0 + DT * np.arange(-1, 24)  # t_ge is a snapshot time; 25 snapshots
STARS = {"eta_r": 0.5, "eta_sigma": 0.3, "kappa_sigma": 1.8, "m_star": 1000.0}


@pytest.fixture(scope="module")
def npz_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("npz")
    truth = write_npz_series(d, TRUE, TIMES, n_gas=50_000, n_stars=2500, seed=7, **STARS)
    return d, truth


@pytest.fixture(scope="module")
def extracted(npz_dir, tmp_path_factory):
    series = NpzSeries(npz_dir[0])
    out = tmp_path_factory.mktemp("out")
    res = run_extraction(series, out)
    return series, out, res


def test_accuracy(extracted):
    _series, out, res = extracted
    b = res.benchmark
    t_rel = TIMES[1:] - T0
    np.testing.assert_allclose(res.gas_table["t"], t_rel, atol=1e-12)
    truth = TRUE.scale_radius(TIMES[1:])
    ok = truth < 3 * TRUE.R_pl0  # see gasfit: beyond, R_pl and S are degenerate
    assert ok.sum() >= 18
    np.testing.assert_allclose(res.gas_table["R_pl"][ok], truth[ok], rtol=0.02)
    assert b["R_pl0"] == pytest.approx(TRUE.R_pl0, rel=0.02)
    assert b["M0"] == pytest.approx(TRUE.M0, rel=0.02)
    assert b["F_ret_max"] == pytest.approx(TRUE.F_ret_max, rel=0.03)
    assert abs(b["t_ge"] - (TRUE.t_ge - T0)) <= DT
    assert b["t_exp"] == pytest.approx(TRUE.t_exp, rel=0.10)
    assert b["tau_col"] == pytest.approx(TRUE.tau_col, rel=0.10)
    assert b["eta_r"] == pytest.approx(STARS["eta_r"], rel=0.05)
    assert b["eta_sigma"] == pytest.approx(STARS["eta_sigma"], rel=0.05)
    assert b["kappa_sigma"] == pytest.approx(STARS["kappa_sigma"], abs=0.15)
    assert b["M_star"] == pytest.approx(STARS["m_star"], rel=1e-12)
    assert b["N_star"] == 2500
    assert b["t0_sim"] == T0
    # each snapshot read once: the region pass spills the gas arrays for the gas pass
    assert res.reads == len(TIMES)
    assert not list((out / ".cache").glob("spill-*"))  # spills removed after the tables


def test_tables_round_trip(extracted):
    _series, out, res = extracted
    b = tables.read_benchmark(out)
    for k in ("F_ret_max", "t_ge", "M0", "eta_r", "N_star"):
        assert b[k] == pytest.approx(res.benchmark[k], rel=1e-15)
    g = tables.read_gas_table(out / "gas_table.ecsv")
    np.testing.assert_array_equal(g["R_pl"], res.gas_table["R_pl"])
    births = tables.read_births(out)
    assert births["id"].dtype == np.int64 and len(births["id"]) == 2500
    assert np.sum(births["mass"]) == pytest.approx(1000.0, rel=1e-12)
    ret = tables.read_retention(out)
    assert len(ret["t"]) == len(TIMES) * 6
    prov = tables.read_provenance(out / "benchmark.ecsv")
    assert prov["options"]["n_shells"] == 20
    assert len(prov["inputs"]) == len(TIMES) and prov["inputs"][0]["size"] > 0
    assert tables.read_provenance(out / "profiles.h5")["version"] == prov["version"]
    profiles = tables.read_profiles(out)
    assert len(profiles) == len(TIMES)
    p0 = profiles[1]  # t0
    # the stored potential is the analytic one shifted by -1.5 (km/s)^2
    assert p0["potential_offset"] == pytest.approx(-1.5, abs=0.02 * abs(p0["potential_mean"][0]))
    dense = p0["count"] >= 1000  # Poisson noise <= 3%
    assert dense.sum() >= 3
    np.testing.assert_allclose(p0["mean_density"][dense], p0["plummer_density"][dense], rtol=0.1)
    assert np.all(p0["density_percentiles"][0] <= p0["density_percentiles"][-1])


def test_resume_gives_identical_tables(extracted, npz_dir, tmp_path):
    _series, out, res = extracted
    names = ("benchmark.ecsv", "gas_table.ecsv", "births.ecsv", "retention.ecsv")
    before = {name: (out / name).read_bytes() for name in names}
    again = run_extraction(NpzSeries(npz_dir[0]), out)
    assert again.reads == 0  # everything from the cache
    for name in names:
        assert (out / name).read_bytes() == before[name]
    assert again.benchmark.keys() == res.benchmark.keys()
    for key, value in res.benchmark.items():  # NaN where the data give no number
        assert again.benchmark[key] == value or (
            value != value and again.benchmark[key] != again.benchmark[key]
        ), key
    # an interrupted run: half the cache is gone; the rerun recomputes it and agrees
    cached = sorted((out / ".cache").glob("gas-*.npz"))
    for p in cached[::2]:
        p.unlink()
    third = run_extraction(NpzSeries(npz_dir[0]), out)
    assert third.reads == len(cached[::2])
    for name in names:
        assert (out / name).read_bytes() == before[name]


def test_parallel_equals_serial(extracted, npz_dir, tmp_path):
    import cloudpickle

    from . import memseries

    # worker processes cannot import this test package: ship the test series class by value
    cloudpickle.register_pickle_by_value(memseries)
    _series, out, res = extracted
    par = run_extraction(NpzSeries(npz_dir[0]), tmp_path / "par", workers=2)
    # Same numbers to rounding: numpy's SIMD sums depend on the alignment of the
    # buffers, which differs between processes, so the last bits may not agree.
    assert par.benchmark.keys() == res.benchmark.keys()
    for key, value in res.benchmark.items():
        if isinstance(value, float):
            np.testing.assert_allclose(par.benchmark[key], value, rtol=1e-9, err_msg=key)
        else:
            assert par.benchmark[key] == value, key
    for name in ("benchmark.ecsv", "gas_table.ecsv", "births.ecsv", "retention.ecsv"):
        want = Table.read(out / name, format="ascii.ecsv")
        got = Table.read(tmp_path / "par" / name, format="ascii.ecsv")
        assert got.colnames == want.colnames, name
        assert len(got) == len(want), name
        for col in want.colnames:
            if want[col].dtype.kind == "f":
                np.testing.assert_allclose(
                    np.asarray(got[col]),
                    np.asarray(want[col]),
                    rtol=1e-9,
                    atol=1e-12,
                    equal_nan=True,
                    err_msg=f"{name}:{col}",
                )
            else:
                assert list(got[col]) == list(want[col]), f"{name}:{col}"


def test_no_partial_output_on_error(npz_dir, tmp_path, monkeypatch):
    """A table that cannot be written (here the births) leaves none of the others."""
    from dcaf_extract import tables

    def broken(path, **_):
        raise OSError(f"{path}: no space left on device")

    monkeypatch.setattr(tables, "write_births", broken)
    with pytest.raises(OSError, match="no space left"):
        run_extraction(NpzSeries(npz_dir[0]), tmp_path / "bad")
    leftovers = [p.name for p in (tmp_path / "bad").iterdir() if p.name != ".cache"]
    assert leftovers == []


def test_a_series_that_ends_at_its_peak_gets_every_table(npz_dir, tmp_path):
    """t0 at the last snapshot: no snapshot after the retention peak. Every table is
    written; t_exp is NaN with its reason in the table and a warning."""
    from dcaf_extract.fits.quality import FitQualityWarning
    from dcaf_extract.tables import read_benchmark, read_quality

    series = NpzSeries(npz_dir[0])
    series.t0_index = len(series) - 1
    with pytest.warns(FitQualityWarning, match="t_exp: no snapshot after the retention peak"):
        res = run_extraction(series, tmp_path / "end")
    names = {"benchmark.ecsv", "gas_table.ecsv", "retention.ecsv", "births.ecsv", "profiles.h5"}
    assert names <= {p.name for p in (tmp_path / "end").iterdir()}
    bench = read_benchmark(tmp_path / "end")
    assert np.isnan(bench["t_exp"]) and np.isfinite(bench["R_pl0"]) and bench["M0"] > 0
    q = read_quality(tmp_path / "end")
    assert q["flags"]["t_exp"] == "unconstrained"
    assert any("no snapshot after the retention peak" in n for n in q["notes"])
    assert res.benchmark["t_exp_flag"] == "unconstrained"


def test_missing_column_named(tmp_path):
    (tmp_path / "gas_table.ecsv").write_text(
        "# %ECSV 1.0\n# ---\n# datatype:\n# - {name: t, datatype: float64}\nt\n1.0\n"
    )
    with pytest.raises(ValueError, match=r"gas_table.ecsv: missing column 'M_pl'"):
        tables.read_gas_table(tmp_path)


def test_progress_bar_on_stderr(extracted, npz_dir, capsys):
    _series, out, _res = extracted
    run_extraction(NpzSeries(npz_dir[0]), out, progress=True)
    err = capsys.readouterr().err
    assert "stars:" in err and f"/{len(TIMES)} " in err  # region pass over all
    assert f"/{len(TIMES) - 1} " in err and "gas:" in err
    run_extraction(NpzSeries(npz_dir[0]), out, progress=False)
    assert capsys.readouterr().err == ""


class _InterruptedSeries(NpzSeries):
    """Raises KeyboardInterrupt at the ``stop_at``-th read (a user's Ctrl-C mid-run)."""

    def __init__(self, directory, stop_at):
        super().__init__(directory)
        self.stop_at = stop_at

    def __getitem__(self, i):
        if self.reads + 1 >= self.stop_at:
            raise KeyboardInterrupt
        return super().__getitem__(i)


def test_interrupted_run_resumes_to_identical_tables(extracted, npz_dir, tmp_path):
    _series, out, _res = extracted
    target = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        run_extraction(_InterruptedSeries(npz_dir[0], stop_at=10), target)
    assert [p.name for p in target.iterdir()] == [".cache"]  # no tables, no temp dirs
    assert len(list((target / ".cache").glob("stars-*"))) == 9
    resumed = NpzSeries(npz_dir[0])
    res = run_extraction(resumed, target)
    assert res.reads == len(TIMES) - 9  # only the snapshots not finished before
    for name in ("benchmark.ecsv", "gas_table.ecsv", "births.ecsv", "retention.ecsv"):
        assert (target / name).read_bytes() == (out / name).read_bytes()


def test_a_rerun_removes_what_a_killed_run_left_while_writing_its_tables(npz_dir, tmp_path):
    """A run killed (SIGKILL) while writing its tables leaves its hidden scratch folder;
    the next run into the same directory removes it, and leaves one of a running process
    or of another host alone."""
    import os
    import socket
    import subprocess

    out = tmp_path / "out"
    out.mkdir()
    host = socket.gethostname()
    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = out / f".tables.{host}-{dead.pid}.0a1b2c3d.tmp"
    alive = out / f".tables.{host}-{os.getpid()}.0a1b2c3e.tmp"
    elsewhere = out / ".tables.another-node-12345.0a1b2c3f.tmp"
    for d in (stale, alive, elsewhere):
        d.mkdir()
        (d / "benchmark.ecsv").write_text("partial")
    run_extraction(NpzSeries(npz_dir[0]), out)
    # the stale one is gone, and the run's own scratch folder too once its tables are in
    assert set(out.glob(".tables.*.tmp")) == {alive, elsewhere}
