"""Every figure notebook executes in quick mode on the fixture's demo-layout outputs."""

import importlib.util
from pathlib import Path

import nbformat
import pytest

from dcaf_sim.plots.registry import layout_figures

NOTEBOOK_DIR = Path(__file__).resolve().parents[2] / "notebooks"


def _generator():
    spec = importlib.util.spec_from_file_location(
        "make_notebooks", NOTEBOOK_DIR / "make_notebooks.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


GEN = _generator()
SPECS = {s.notebook: s for s in layout_figures()}
EXTRACT_ONLY = {"01_retention.ipynb", "02_gas_profiles.ipynb", "03_birth_profiles.ipynb"}


def test_committed_notebooks_match_the_generator():
    files = sorted(p.name for p in NOTEBOOK_DIR.glob("*.ipynb"))
    assert files == sorted(SPECS) and len(files) == 10
    readme = (NOTEBOOK_DIR / "README.md").read_text()
    assert all(f"| `{name}` |" in readme for name in files)  # the table lists each one
    for name, spec in SPECS.items():
        committed = nbformat.read(NOTEBOOK_DIR / name, as_version=4)
        nbformat.validate(committed)
        assert [c.source for c in committed.cells] == [c.source for c in GEN.build(spec).cells]
        params = committed.cells[1]
        assert "parameters" in params.metadata["tags"]
        assert 'DATA = Path(os.environ.get("DCAF_DATA", "../demo_output"))' in params.source
        assert 'MODE = os.environ.get("DCAF_MODE", "quick")' in params.source
        assert not any(c.get("outputs") for c in committed.cells if c.cell_type == "code")


def _execute(name, data, monkeypatch, *, mode="quick", directory=NOTEBOOK_DIR, png=None):
    from nbclient import NotebookClient

    monkeypatch.setenv("DCAF_DATA", str(data))
    monkeypatch.setenv("DCAF_MODE", mode)
    monkeypatch.delenv("DCAF_FIGURES", raising=False)
    nb = nbformat.read(directory / name, as_version=4)
    NotebookClient(
        nb,
        timeout=300,
        kernel_name="python3",
        resources={"metadata": {"path": str(directory)}},
    ).execute()
    png = data / "figures" / (png or SPECS[name].file)
    assert png.is_file(), f"{name} did not write {png}"
    head = png.read_bytes()[:8]
    assert head == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert any(
        o.get("output_type") == "display_data" and "image/png" in o["data"] for o in outputs
    )
    assert any(f"wrote {png}" in o.get("text", "") for o in outputs)


@pytest.mark.parametrize("name", sorted(EXTRACT_ONLY))
def test_extract_notebook_quick(name, extract_data, monkeypatch):
    paths, _ = extract_data
    _execute(name, paths["extract"].parent, monkeypatch)


@pytest.mark.amuse
@pytest.mark.parametrize("name", sorted(set(SPECS) - EXTRACT_ONLY))
def test_sim_notebook_quick(name, demo_data, monkeypatch):
    _execute(name, demo_data["grid"].parent, monkeypatch)


def test_a_registered_figure_gets_a_notebook_that_draws_it(
    extract_data, throwaway_figure, tmp_path, monkeypatch
):
    """Registering a figure is all it takes: the generator writes its notebook (from the
    registry's inputs, options and text) and the notebook draws it in quick mode."""
    written = {p.name: p for p in GEN.write(tmp_path)}
    assert sorted(written) == sorted([*SPECS, "test_birth_masses.ipynb"])
    nb = nbformat.read(written["test_birth_masses.ipynb"], as_version=4)
    assert nb.cells[0].source.startswith("# Birth masses\n\nThe stars' masses at birth, sorted.")
    assert "LOG = True  # log mass axis" in nb.cells[1].source
    assert "from throwaway_figures import plot_birth_masses" in nb.cells[3].source
    assert "plot_birth_masses(runs=extractions, log=LOG)" in nb.cells[3].source
    paths, _ = extract_data
    _execute(
        "test_birth_masses.ipynb",
        paths["extract"].parent,
        monkeypatch,
        directory=tmp_path,
        png=throwaway_figure.file,
    )


FULL_VARIABLES = ("DCAF_EXTRACT_TORCH", "DCAF_EXTRACT_STARFORGE", "DCAF_GRID",
                  "DCAF_BENCH_STARFORGE", "DCAF_BENCH_TORCH")  # fmt: skip


def test_extract_notebook_full_mode_with_one_code(extract_data, tmp_path, monkeypatch):
    """Full mode with a STARFORGE extraction only (no TORCH run): the TORCH row is left out."""
    paths, _ = extract_data
    for var in FULL_VARIABLES:
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("DCAF_EXTRACT_STARFORGE", str(paths["extract"]))
    _execute("01_retention.ipynb", tmp_path, monkeypatch, mode="full")


@pytest.mark.amuse
def test_sim_notebook_full_mode_with_one_benchmark(demo_data, tmp_path, monkeypatch):
    for var in FULL_VARIABLES:
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("DCAF_GRID", str(demo_data["grid"]))
    monkeypatch.setenv("DCAF_BENCH_STARFORGE", str(demo_data["benchmark_runs"]["tabulated"]))
    _execute("10_bound_fraction.ipynb", tmp_path, monkeypatch, mode="full")
