"""The project's own promises: the README's commands, the CLIs' --help/--version, quiet exit."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

import dcaf_extract

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def readme_command(label):
    """The command in the README's fenced block right after the ``<!-- label -->`` marker."""
    text = (ROOT / "README.md").read_text()
    match = re.search(rf"<!-- {label} -->\s*```(?:bash|sh)?\n(.+?)\n```", text, re.S)
    assert match, f"README.md has no <!-- {label} --> command block"
    return match.group(1).strip()


def test_ci_runs_the_readme_test_command_verbatim():
    command = readme_command("test-command")
    ci_lines = [
        line.strip()
        for line in (ROOT / ".ci" / "run").read_text().splitlines()
        if line.strip() and not line.lstrip().startswith("#")
    ]
    assert command in ci_lines


def test_readme_demo_command_uses_the_setup_step():
    assert readme_command("demo-command").startswith("bash scripts/setup.sh && ")


@pytest.mark.parametrize("tool", ["dcaf-extract", "dcaf-sim"])
def test_cli_version_and_help(tool):
    out = subprocess.run([BIN / tool, "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"{tool} {dcaf_extract.__version__}"
    out = subprocess.run([BIN / tool, "--help"], capture_output=True, text=True, check=True)
    assert "usage:" in out.stdout and "COMMAND" in out.stdout


def test_license_is_the_bsd_3_clause_pyproject_declares():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("BSD 3-Clause License")
    assert "Neither the name of the copyright holder" in text
    assert 'license = "BSD-3-Clause"' in (ROOT / "pyproject.toml").read_text()


def _readme_paper():
    text = (ROOT / "README.md").read_text()
    match = re.search(r"<!-- dcaf-paper -->\s*> (.+)", text)
    assert match, "README.md has no <!-- dcaf-paper --> reference"
    return match.group(1).strip()


@pytest.mark.amuse
def test_cite_prints_references_once_and_exit_is_quiet():
    from dcaf_sim.cli.commands.cite import DCAF_PAPER

    out = subprocess.run([BIN / "dcaf-sim", "cite"], capture_output=True, text=True, check=True)
    assert DCAF_PAPER == _readme_paper()
    assert DCAF_PAPER.startswith("Farias, J. P., & Sills, A., Dynamical Cluster Assembly")
    assert out.stdout.count(DCAF_PAPER) == 1
    assert "AMUSE-ph4" in out.stdout
    # AMUSE's own exit banner would repeat the list: it must not
    assert out.stdout.count("DOI:10.5281/zenodo.1435860") == 1
    assert "Please cite any relevant articles" not in out.stdout


@pytest.mark.amuse
def test_amuse_worker_starts_as_root_without_user_settings(tmp_path):
    """A fresh interpreter without OMPI_* variables starts ph4 and exits quietly."""
    script = (
        "from dcaf_sim import amuse_env\n"
        "from amuse.community.ph4 import Ph4\n"
        "code = Ph4(channel_type=amuse_env.worker_channel())\n"
        "print('started', code.get_name_of_current_state())\n"
        "code.stop()\n"
        "amuse_env.silence_citation_banner()\n"
    )
    env = {k: v for k, v in __import__("os").environ.items() if not k.startswith("OMPI_")}
    out = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("started")
    assert "cite" not in out.stdout


def test_ruff_lint_and_format_are_clean():
    """CONTRIBUTING promises a clean `ruff check` and `ruff format --check`; CI keeps it."""
    ruff = BIN / "ruff"
    if not ruff.exists():
        pytest.skip("ruff is not installed in this environment (dev group)")
    for args in (["check", "."], ["format", "--check", "."]):
        out = subprocess.run([ruff, *args], cwd=ROOT, capture_output=True, text=True)
        assert out.returncode == 0, out.stdout + out.stderr


#: Citations of the method, facts and style documents the repository does not hold
#: (its own statement of the method is docs/method.md). Spelled in pieces so that this
#: file does not match itself.
_NAMES = ("".join(("SP", "EC")), "".join(("FA", "CTS")), "".join(("STY", "LE")) + r"\.md")
OUTSIDE_DOCUMENTS = re.compile(r"\b(?:" + "|".join(_NAMES) + r")\b")


def test_no_tracked_text_cites_documents_outside_the_repository():
    """Every tracked text file cites docs/method.md sections, never the outside documents."""
    try:
        listed = subprocess.run(
            ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the tracked files are unknown")
    hits = []
    for name in filter(None, listed.decode().split("\0")):
        try:
            data = (ROOT / name).read_bytes()
        except OSError:  # listed but absent (e.g. a sparse checkout)
            continue
        if b"\0" in data:
            continue  # binary
        text = data.decode("utf-8", errors="replace")
        for number, line in enumerate(text.splitlines(), 1):
            if OUTSIDE_DOCUMENTS.search(line):
                hits.append(f"{name}:{number}: {line.strip()[:100]}")
    assert not hits, "cite docs/method.md instead:\n" + "\n".join(hits)
