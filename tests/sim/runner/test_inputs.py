"""What a run records about its inputs: their digests and the model it ran."""

import pytest

from dcaf_extract import tables
from dcaf_sim.config import config_from_extract
from dcaf_sim.run.model import _Run
from dcaf_sim.run.resume import check_resumable, input_digests, input_files


def test_a_tabulated_runs_benchmark_is_one_of_its_inputs(tmp_path, extract_dir):
    """The benchmark.ecsv whose two-phase law continues the table is digested like it."""
    cfg = config_from_extract(tmp_path, gas="tabulated", t_end=1.0)
    files = input_files(cfg)
    assert files["[gas] table"].endswith("gas_table.ecsv")
    assert files["[gas] continuation"].endswith("benchmark.ecsv")
    stored = cfg.to_dict(relative_to=tmp_path)
    digests = input_digests(cfg)
    check_resumable(tmp_path / "RUN.h5", stored, digests, cfg)  # unchanged: resumable
    prov = tables.make_provenance(inputs=[], options={})
    tables.write_benchmark(
        tmp_path / "benchmark.ecsv", {**extract_dir, "t_exp": 0.9}, provenance=prov
    )
    again = config_from_extract(tmp_path, gas="tabulated", t_end=1.0)
    assert again.to_dict(relative_to=tmp_path) == stored  # the config alone cannot tell
    with pytest.raises(ValueError, match=r"\[gas\] continuation \(\"benchmark.ecsv\"\): its data"):
        check_resumable(tmp_path / "RUN.h5", stored, digests, again)
    # held past its table, the benchmark is not an input
    held = cfg.to_dict()
    held["gas"]["after"] = "hold"
    cfg_held = type(cfg).from_dict(held)
    assert "[gas] continuation" not in input_files(cfg_held)


def test_from_extract_model_keeps_the_runs_own_star_count(tmp_path, extract_dir):
    """The extraction's N_star (its simulation's stars) does not replace the run's count."""
    cfg = config_from_extract(tmp_path, births=False, t_end=1.0, seed=4)
    assert "N_star" not in cfg.model and cfg.stars.mass_total == extract_dir["M_star"]
    run = _Run(cfg, tmp_path / "RUN.h5", progress=False, stop_after_outputs=None)
    attrs = run.model_attrs()  # what the run file records as its model
    assert attrs["N_star"] == len(run.plan) != extract_dir["N_star"]
    assert attrs["M_star"] == pytest.approx(run.plan.total_mass, rel=1e-12)


def test_the_background_is_built_once_from_benchmark_to_run(tmp_path, extract_dir, monkeypatch):
    """config_from_extract validates the two-phase law once; the run uses that background."""
    from dcaf_sim.gas import background as background_module
    from dcaf_sim.gas.laws import TwoPhaseLaw

    built = []
    original = TwoPhaseLaw.__init__

    def counting(self, **values):
        built.append(values)
        original(self, **values)

    monkeypatch.setattr(TwoPhaseLaw, "__init__", counting)
    cfg = config_from_extract(tmp_path, gas="parameterized", t_end=1.0)
    run = _Run(cfg, tmp_path / "RUN.h5", progress=False, stop_after_outputs=None)
    assert len(built) == 1 and built[0]["t_exp"] == extract_dir["t_exp"]
    assert run.background is cfg.gas.background
    assert isinstance(run.background, background_module.Background)
