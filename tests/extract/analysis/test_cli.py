"""``dcaf-extract run`` user errors: one line naming the problem, exit status 1."""

import functools

from dcaf_extract.cli import main as cli_main
from dcaf_extract.pipeline import ExtractOptions, run_extraction
from dcaf_extract.snapshot.series import SnapshotSeries


def test_missing_directory(tmp_path, capsys):
    rc = cli_main(["run", str(tmp_path / "nope"), "-o", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 1
    assert err.startswith("dcaf-extract run: error:") and "nope" in err
    assert not (tmp_path / "out").exists()


def test_bad_fractions(tmp_path, capsys):
    rc = cli_main(["run", str(tmp_path), "-o", str(tmp_path / "out"), "--fractions", "0.5", "1.5"])
    err = capsys.readouterr().err
    assert rc == 1 and "fractions" in err


def test_h5py_engine_gives_the_same_tables_as_yt(tmp_path):
    """`--engine h5py` is a faster reader of the same arrays, not a different analysis."""
    from dcaf_extract.tables import read_benchmark, read_gas_table

    snaps = tmp_path / "snaps"
    args = ["synth", str(snaps), "--n-gas", "3000", "--n-snapshots", "8", "--M-star", "150"]
    assert cli_main([*args, "--seed", "4"]) == 0
    tables = {}
    for engine in ("yt", "h5py"):
        out = tmp_path / engine
        assert cli_main(["run", str(snaps), "-o", str(out), "--engine", engine, "--quiet"]) == 0
        tables[engine] = (read_benchmark(out), read_gas_table(out))
    (b_yt, g_yt), (b_h5, g_h5) = tables["yt"], tables["h5py"]
    assert b_h5.keys() == b_yt.keys()
    for key, value in b_yt.items():
        assert b_h5[key] == value or abs(b_h5[key] - value) <= 1e-9 * abs(value), key
    for key in ("t", "M_pl", "R_pl"):
        assert (
            list(g_h5[key]) == list(g_yt[key])
            or max(abs(g_h5[key] - g_yt[key]) / abs(g_yt[key])) <= 1e-9
        )


def test_extraction_reads_only_the_gas_fields_it_uses(tmp_path, monkeypatch):
    """SPH snapshots: no smoothing lengths (unused: 8 bytes a particle); the velocities
    are read for the gas flow through the retention spheres."""
    from dcaf_extract.formats import starforge
    from dcaf_extract.pipeline import gas_fields_needed

    assert gas_fields_needed("auto", "starforge") == ("potential", "velocity")
    assert gas_fields_needed("auto", "torch") == ("potential", "velocity", "smoothing_length")
    assert gas_fields_needed("spread", "starforge") == (
        "potential",
        "velocity",
        "smoothing_length",
    )
    assert gas_fields_needed("points", "torch") == ("potential", "velocity")
    snaps = tmp_path / "snaps"
    args = ["synth", str(snaps), "--n-gas", "2000", "--n-snapshots", "5", "--M-star", "100"]
    assert cli_main([*args, "--seed", "2"]) == 0
    asked = []
    real = starforge.read_snapshot

    @functools.wraps(real)  # the series passes the options the signature accepts
    def spy(path, **kw):
        asked.append(kw.get("gas_fields"))
        return real(path, **kw)

    monkeypatch.setattr(starforge, "read_snapshot", spy)
    assert cli_main(["run", str(snaps), "-o", str(tmp_path / "out"), "--quiet"]) == 0
    # the region pass: positions and masses for the centre (and the stars); the gas pass:
    # the fields the analysis uses
    assert sorted(asked) == [()] * 5 + [("potential", "velocity")] * 5
    asked.clear()
    series = SnapshotSeries.open(snaps)
    run_extraction(series, tmp_path / "spread", options=ExtractOptions(cell_mass="spread"))
    assert sorted(asked) == [()] * 5 + [("potential", "velocity", "smoothing_length")] * 5
    asked.clear()
    run_extraction(series, tmp_path / "domain", options=ExtractOptions(center="domain"))
    # a stars-only region pass, one gas read each, and the t0 snapshot's positions and
    # masses once for the check of the given centre against the gas centre
    assert sorted(asked) == [()] + [("potential", "velocity")] * 5
