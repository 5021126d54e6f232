"""The figure registry is the one list: the demo draws what it holds, from the layout's inputs."""

import inspect

import numpy as np
import pytest

from dcaf_extract import plots as xplots
from dcaf_extract.tables import read_births
from dcaf_sim.plots import layout, plot_rh_grid, registry


def test_the_paper_figures_in_order_and_the_observed_one_outside_the_demo():
    specs = registry.layout_figures()
    assert [s.number for s in specs] == list(range(1, 11))
    assert specs[0].file == "fig01_retention.png" and specs[0].notebook == "01_retention.ipynb"
    assert specs[5].name == "rh_grid" and specs[5].function is plot_rh_grid
    observed = registry.FIGURES["observed_vs_true"]
    assert observed.number is None and observed not in specs  # its table is not in the layout
    assert layout.INPUTS["observed_table"].load is None
    assert observed.file == "observed_vs_true.png"


@pytest.mark.parametrize("name", list(registry.FIGURES))
def test_inputs_and_options_are_parameters_with_the_functions_defaults(name):
    spec = registry.FIGURES[name]
    params = inspect.signature(spec.function).parameters
    assert set(spec.inputs) <= set(params) and set(spec.inputs.values()) <= set(layout.INPUTS)
    for keyword, option in spec.options.items():
        assert params[keyword].default == option.default, keyword  # notebook draws as the demo
    required = {p for p, v in params.items() if v.default is inspect.Parameter.empty}
    assert required <= set(spec.inputs)


def _spec(**kw):
    base = dict(name="x", function=xplots.plot_retention, inputs={"runs": "extractions"})
    return registry.FigureSpec(**{**base, **kw})


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"name": "retention"}, "'retention' is registered already"),
        ({"name": "a-b"}, "letters, digits"),
        ({"number": 3}, "paper figure 3 is registered already"),
        ({"inputs": {"runs": "grids"}}, "unknown input kind 'grids'"),
        ({"inputs": {"grid": "extractions"}}, "plot_retention has no 'grid'"),
        ({"options": {"dpi": registry.Option("DPI", 1)}}, "plot_retention has no 'dpi'"),
    ],
)
def test_register_refuses_a_spec_that_cannot_be_drawn(kw, message):
    before = dict(registry.FIGURES)
    with pytest.raises(ValueError, match=message):
        registry.register(_spec(**kw))
    assert dict(registry.FIGURES) == before


def test_demo_step_draws_a_registered_figure(extract_data, throwaway_figure, tmp_path):
    paths, _ = extract_data
    data = paths["extract"].parent
    assert registry.layout_figures()[-1] is throwaway_figure  # the demo's step draws it
    written = registry.save_demo_figures(
        data, names=["test_birth_masses"], figures_dir=tmp_path, dpi=40
    )
    assert written == [tmp_path / "test_birth_masses.png"]
    assert written[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ((name, fig),) = registry.demo_figures(data, names=["test_birth_masses"])
    (line,) = fig.axes[0].get_lines()
    assert name == "test_birth_masses" and line.get_label() == layout.DEMO_LABEL
    want = np.sort(read_births(paths["extract"])["mass"])
    np.testing.assert_array_equal(line.get_ydata(), want)
    assert fig.axes[0].get_yscale() == "log"  # the function's default, as the notebook's LOG
    with pytest.raises(ValueError, match="'nothing': not registered"):
        list(registry.demo_figures(data, names=["nothing"]))


def test_each_input_is_loaded_once_for_every_figure_that_takes_it(extract_data, monkeypatch):
    paths, _ = extract_data
    calls = []
    real = xplots.load_extraction

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(xplots, "load_extraction", counting)
    names = ["retention", "gas_profiles", "birth_profiles"]
    drawn = dict(registry.demo_figures(paths["extract"].parent, names=names))
    assert list(drawn) == names and len(calls) == 1
    with pytest.raises(KeyError, match="'observed_table': not an input of the demo layout"):
        layout.LayoutInputs(paths["extract"].parent)["observed_table"]
