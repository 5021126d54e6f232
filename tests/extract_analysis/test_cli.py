"""``dcaf-extract run`` user errors: one line naming the problem, exit status 1."""

from dcaf_extract.cli import main as cli_main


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
