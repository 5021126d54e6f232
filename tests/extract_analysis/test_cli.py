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
