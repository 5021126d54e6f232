"""Each walk of CONTRIBUTING.md ("Adding a part") holds: a part of each kind, written as
one module outside the packages (tests/foundation/plugins/) and registered with its one
registry line under a throw-away name, works end to end with no other edit.

- a reader: ``dcaf-extract info`` and ``run`` read its files, and give what the native
  reader gives for the same snapshots;
- a figure: the figure registry draws it from an extraction;
- a time law and a birth model: a config naming them is valid, round-trips, and its
  background and BirthPlan are what the two modules say; a run's set-up takes them;
- an integrator: a tiny run (8 stars, 0.125 Myr) through ``dcaf-sim run`` with the law
  and the birth model above.

(The gas profile's walk is tests/core/test_profiles_contract.py.)
"""

import json
from pathlib import Path

import numpy as np
import pytest

from dcaf_extract import cli as extract_cli
from dcaf_extract import formats
from dcaf_extract.formats import Format, starforge
from dcaf_extract.snapshot.series import SnapshotSeries
from dcaf_extract.tables import read_benchmark, read_gas_table
from dcaf_sim import formation
from dcaf_sim.cli import main as sim_cli
from dcaf_sim.config import RunConfig
from dcaf_sim.gas import LAWS
from dcaf_sim.integrators import INTEGRATORS
from dcaf_sim.plots import registry
from dcaf_sim.run.model import _Run
from dcaf_sim.run.plan import make_birth_plan, make_schedule
from dcaf_sim.run.runfile import read_run

from .plugins import birth_model, figure, integrator, npz_reader, time_law

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
#: benchmark parameters compared (all but the provenance-like ones)
PARAMETERS = ("F_ret_max", "t_ge", "t_exp", "R_pl0", "M0", "R_pl_star", "sigma0",
              "kappa_sigma", "eta_r", "eta_sigma", "N_star", "M_star", "t0_sim")  # fmt: skip


# -- a reader ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def npz_format():
    """The reader's registry line, for the module's tests."""
    fmt = formats.register(
        Format(npz_reader.CODE, npz_reader.__name__, "NPZ", "NumPy .npz snapshots (test only)")
    )
    yield fmt
    formats.unregister(fmt.code)


@pytest.fixture(scope="module")
def npz_series(tmp_path_factory):
    """The committed STARFORGE series written in the reader's format."""
    native = SnapshotSeries.open(FIXTURES / "starforge_single")
    out = tmp_path_factory.mktemp("walks") / "npz"
    npz_reader.write_series([starforge.read_snapshot(p) for p in native.paths], out)
    return out


@pytest.fixture(scope="module")
def extractions(npz_format, npz_series, tmp_path_factory):
    """``dcaf-extract run`` on the reader's series (laid out as the demo's extract/) and
    on the native series."""
    out = tmp_path_factory.mktemp("walk-extract")
    for directory, target in ((npz_series, out / "npz" / "extract"),
                              (FIXTURES / "starforge_single", out / "native")):  # fmt: skip
        assert extract_cli.main(["run", str(directory), "-o", str(target), "--no-progress"]) == 0
    return {"npz": out / "npz" / "extract", "native": out / "native"}


def _info(capsys, *args):
    assert extract_cli.main(["info", *map(str, args), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_a_reader_is_one_module_and_one_registry_line(npz_format, npz_series, capsys):
    got = _info(capsys, npz_series, "--code", npz_reader.CODE)
    want = _info(capsys, FIXTURES / "starforge_single")
    assert got["code"] == npz_reader.CODE and got["n_snapshots"] == want["n_snapshots"] == 5
    assert got["format"]["module"] == npz_reader.__name__
    assert got["format"]["gas_elements"] == "particles"
    for key in ("times_myr", "gas_mass_msun", "star_mass_msun", "n_gas", "n_stars"):
        np.testing.assert_allclose(got[key], want[key], rtol=1e-12, err_msg=key)
    assert _info(capsys, npz_series)["code"] == npz_reader.CODE  # detection finds it too
    with pytest.raises(SystemExit):  # and --code offers it
        extract_cli.main(["info", str(npz_series), "--code", "test-npz-typo"])
    assert repr(npz_reader.CODE) in capsys.readouterr().err


def test_the_reader_extracts_what_the_native_reader_does(extractions):
    got, want = read_benchmark(extractions["npz"]), read_benchmark(extractions["native"])
    for key in PARAMETERS:
        assert float(got[key]) == pytest.approx(float(want[key]), rel=1e-12), key


# -- a figure ---------------------------------------------------------------------------


def test_a_figure_is_one_function_and_one_registration(extractions, tmp_path):
    spec = registry.register(
        registry.FigureSpec(
            name="test_gas_mass",
            function=figure.plot_gas_mass,
            inputs={"runs": "extractions"},
            options={"log": registry.Option("LOG", False, "log mass axis")},
            title="Gas mass",
            caption="The gas mass of the extraction's gas table.",
        )
    )
    try:
        assert spec in registry.layout_figures()  # the demo and the notebooks take it
        data = extractions["npz"].parent
        written = registry.save_demo_figures(
            data, names=[spec.name], figures_dir=tmp_path, dpi=40, original=False
        )
        assert written == [tmp_path / "test_gas_mass.png"]
        assert written[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        ((name, fig),) = registry.demo_figures(data, names=[spec.name], original=False)
        assert name == spec.name
        (line,) = fig.axes[0].get_lines()
        table = read_gas_table(extractions["npz"])
        np.testing.assert_array_equal(line.get_ydata(), table["M_pl"])
    finally:
        registry.unregister(spec.name)
    assert spec.name not in registry.FIGURES


# -- a time law and a birth model -------------------------------------------------------


@pytest.fixture
def law_and_start():
    """The two registry lines."""
    with LAWS.registered(time_law.LinearLoss.name, time_law.LinearLoss):
        with formation.BIRTH_MODELS.registered(birth_model.Burst.name, birth_model.Burst):
            yield


def _config(**run):
    return {
        "gas": {"law": "test-linear-loss", "M0": 200.0, "R_pl0": 0.5, "t_ge": 0.0625,
                "tau_M": 0.5},
        "stars": {"start": "test-burst", "n_stars": 8, "imf": "equal", "mass_total": 4.0,
                  "t_burst": 0.03125},
        "run": {"t_end": 0.125, "dt_output": 0.0625, "seed": 11, **run},
    }  # fmt: skip


def test_a_time_law_and_a_birth_model_are_a_config(law_and_start, tmp_path):
    cfg = RunConfig.from_dict(_config())
    assert (cfg.gas.law, cfg.stars.start) == ("test-linear-loss", "test-burst")
    assert cfg.stars.options == {"t_burst": 0.03125} and cfg.stars.t_burst == 0.03125
    again = cfg.to_dict()
    assert again["stars"]["t_burst"] == 0.03125 and "eta_r" not in again["stars"]
    assert RunConfig.from_dict(again) == cfg  # a run file's config reads back
    # the background is the law's: M0 to t_ge, then linearly to 0 over tau_M
    bg = cfg.gas.background
    t = np.array([0.0, 0.0625, 0.1875, 0.5625, 1.0])
    np.testing.assert_allclose(bg.mass(t), [200.0, 200.0, 150.0, 0.0, 0.0], rtol=1e-14)
    np.testing.assert_allclose(bg.scale_radius(t), 0.5)
    assert bg.law.mass_rate(0.1) == pytest.approx(-400.0)
    # the BirthPlan is the model's, drawn from the run's seed
    plan = make_birth_plan(cfg, bg)
    assert len(plan) == 8 and plan.total_mass == pytest.approx(4.0)
    np.testing.assert_array_equal(plan.t_birth, 0.03125)
    again = make_birth_plan(cfg, bg)
    np.testing.assert_array_equal(again.position, plan.position)  # one seed, one realization
    assert np.all(make_schedule(cfg, bg, plan).entry == 0.03125)  # on a Bridge boundary
    # its keys are its own: another start's key is refused for it, its own for the others
    bad = _config()
    bad["stars"]["eta_r"] = 0.4
    with pytest.raises(ValueError, match=r"\[stars\] eta_r is only used with start = 'gradual'"):
        RunConfig.from_dict(bad)
    bad = _config()
    bad["stars"]["start"] = "virial"
    with pytest.raises(ValueError, match=r"\[stars\] unknown key\(s\) t_burst"):
        RunConfig.from_dict(bad)
    bad = _config()
    bad["stars"]["t_burst"] = -1.0
    with pytest.raises(ValueError, match=r"\[stars\] t_burst must be >= 0 \(Myr\)"):
        RunConfig.from_dict(bad)
    # a run's set-up takes them (no worker is started, nothing is written)
    header = _Run(cfg, tmp_path / "RUN.h5", progress=False, stop_after_outputs=None).header()
    assert header["background"]["law"] == "test-linear-loss"
    assert header["config"]["stars"]["start"] == "test-burst"
    assert not (tmp_path / "RUN.h5").exists()


def test_the_registries_forget_them_afterwards():
    assert "test-linear-loss" not in LAWS and "test-burst" not in formation.BIRTH_MODELS
    with pytest.raises(ValueError, match=r"\[stars\] start must be one of .*got 'test-burst'"):
        RunConfig.from_dict({**_config(), "gas": {"law": "static", "M0": 1.0, "R_pl0": 1.0}})


# -- an integrator ----------------------------------------------------------------------


@pytest.mark.amuse
def test_an_integrator_is_one_module_and_runs(law_and_start, tmp_path, capsys):
    cls = integrator.Ph4Double
    config = _config(eta=0.05)
    path = tmp_path / "run.toml"
    path.write_text(_toml(config))
    out = tmp_path / "RUN.h5"
    with INTEGRATORS.registered(cls.name, cls):
        args = ["run", str(path), "-o", str(out), "--no-progress"]
        assert sim_cli([*args, "--integrator", "ph4"]) == 1  # its key is its own
        assert f"eta is an option of integrator {cls.name!r}" in capsys.readouterr().err
        assert sim_cli([*args, "--integrator", cls.name]) == 0
    run = read_run(out)
    assert run.complete and run.attrs["integrator"] == cls.name
    assert run.integrator_parameters["timestep_parameter"] == 0.05
    assert run.integrator_parameters["softening_pc"] == 0.01  # its default
    assert json.loads(run.attrs["background"])["law"] == "test-linear-loss"
    assert len(run.snapshot(0)["id"]) == 0 and len(run.snapshot(run.n_outputs - 1)["id"]) == 8


def _toml(d):
    """A config dict of numbers and strings as TOML."""
    lines = []
    for table, values in d.items():
        lines.append(f"[{table}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in values.items()]
    return "\n".join(lines) + "\n"
