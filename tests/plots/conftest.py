"""Small inputs for the figure tests, made by the real pipeline at tiny scale.

``extract_data`` (no AMUSE): a synthetic STARFORGE series (10 snapshots, 3000 gas
particles, ~500 stars) and its ``dcaf-extract`` tables. ``demo_data`` (AMUSE/ph4):
on top of that, a tabulated and a parameterised benchmark run (40 stars, 11 Myr: past
their bound fraction's t_ge + 2 t_ff = 10.6 Myr) and a 12-run grid (40 stars each, to
2 Myr, the t_ff = 1 Myr models to 3 Myr, their t_ge + 2 t_ff) run in-process and tabulated with the
engine's own writer, all laid out as :data:`dcaf_sim.plots.DEMO_LAYOUT` says the
demo writes them (the notebooks' quick mode reads that layout).
"""

import warnings

import matplotlib
import pytest

from dcaf_extract.fits.quality import FitQualityWarning

matplotlib.use("Agg")

SNAPSHOTS = 10
N_GAS = 3000
M_STAR_SERIES = 300.0  # Msun of stars in the synthetic series (~500 Kroupa stars)
N_RUN = 40  # stars per N-body run

GRID = {
    "name": "plots-test",
    "realizations": 1,
    "seed": 0,
    "defaults": {
        "M_star": 20.0,
        "t_ge_over_tff": 1.0,
        "eta_sigma": 0.3,
        "eta_r": 0.5,
        "kappa_sigma": 1.8,
        "t_end": 2.0,
    },
    "product": {
        "SFE": [0.15, 0.5],
        "F_ret_max": [1.5, 4.0],
        "t_exp_over_tff": [0.1, 1.0],
        "t_ff": [0.5],
    },
    "models": [
        {
            "SFE": 0.15,
            "F_ret_max": 1.5,
            "t_exp_over_tff": 0.1,
            "t_ff": 1.0,
            "realizations": 2,
            "t_end": 3.0,
        },
        {
            "SFE": 0.5,
            "F_ret_max": 4.0,
            "t_exp_over_tff": 1.0,
            "t_ff": 1.0,
            "realizations": 2,
            "t_end": 3.0,
        },
    ],
    "config": {"stars": {"n_stars": N_RUN, "imf": "equal"}},
}


@pytest.fixture(scope="session")
def extract_data(tmp_path_factory):
    """(paths, synthetic series) with ``snapshots`` and ``extract`` written."""
    from dcaf_extract import synthetic
    from dcaf_extract.pipeline import ExtractOptions, run_extraction
    from dcaf_extract.snapshot.series import SnapshotSeries
    from dcaf_sim.plots import demo_paths

    data = tmp_path_factory.mktemp("demo_output")
    paths = demo_paths(data)
    gas = synthetic.benchmark_gas()
    times = synthetic.default_times(gas, SNAPSHOTS, t_end=gas.t_ge + 3 * gas.t_exp)
    series = synthetic.write_series(
        paths["snapshots"],
        layout="starforge",
        gas=gas,
        stars={"M_star": M_STAR_SERIES},
        times_myr=times,
        seed=3,
        n_gas=N_GAS,
    )
    # bootstrapped as `dcaf-extract run` does by default (fewer resamples), so that the
    # figures draw their 68% intervals
    options = ExtractOptions(bootstrap=40)
    with warnings.catch_warnings():  # the figures are the subject, not the fits' notes
        warnings.simplefilter("ignore", FitQualityWarning)
        run_extraction(SnapshotSeries.open(paths["snapshots"]), paths["extract"], options=options)
    return paths, series


@pytest.fixture(scope="session")
def demo_data(extract_data):
    """``paths`` of :data:`DEMO_LAYOUT`, everything written (needs the ph4 worker)."""
    from dcaf_sim.config import RunConfig, config_from_extract
    from dcaf_sim.grid import engine, grid_from_dict
    from dcaf_sim.run import run_model

    paths, _series = extract_data
    for gas, path in paths["benchmark_runs"].items():
        cfg = config_from_extract(
            paths["extract"], gas=gas, seed=1, t_end=11.0, births=False
        ).to_dict()
        cfg["stars"].update(n_stars=N_RUN, imf="equal", mass_total=N_RUN * 0.5)
        path.parent.mkdir(parents=True, exist_ok=True)
        run_model(RunConfig.from_dict(cfg), path)
    grid = grid_from_dict(GRID)
    tasks = grid.tasks()
    report = engine.GridReport(n_tasks=len(tasks))
    out = paths["grid"]
    for t in tasks:
        p = out / t.output
        p.parent.mkdir(parents=True, exist_ok=True)
        run_model(RunConfig.from_dict(t.config), p)
        report.results[t.key] = engine.analyze_cached(p)
    engine.write_tables(grid, tasks, report, out)
    return paths


THROWAWAY_MODULE = '''"""A figure that is not D-CAF's, registered by the tests."""

import numpy as np

from dcaf_extract.plots import new_figure
from dcaf_extract.plots.load import as_runs


def plot_birth_masses(runs, *, log=True):
    """The birth masses of each extraction in ascending order (Msun)."""
    runs = as_runs(runs, ["births"])
    fig, axes = new_figure(1, 1)
    for label, run in runs.items():
        mass = np.sort(np.asarray(run["births"]["mass"], dtype=float))
        axes[0, 0].plot(np.arange(1, mass.size + 1), mass, label=label)
    if log:
        axes[0, 0].set_yscale("log")
    return fig
'''


@pytest.fixture
def throwaway_figure(tmp_path_factory, monkeypatch):
    """A new figure module (importable here and by notebook kernels), registered for the
    test and removed after it."""
    import importlib
    import os
    import sys

    from dcaf_sim.plots import registry

    where = tmp_path_factory.mktemp("throwaway")
    (where / "throwaway_figures.py").write_text(THROWAWAY_MODULE)
    monkeypatch.syspath_prepend(str(where))
    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join([str(where), os.environ.get("PYTHONPATH", "")])
    )
    module = importlib.import_module("throwaway_figures")
    spec = registry.register(
        registry.FigureSpec(
            name="test_birth_masses",
            function=module.plot_birth_masses,
            inputs={"runs": "extractions"},
            options={"log": registry.Option("LOG", True, "log mass axis")},
            title="Birth masses",
            caption="The stars' masses at birth, sorted.",
        )
    )
    yield spec
    registry.unregister(spec.name)
    sys.modules.pop("throwaway_figures", None)
