"""The 68% bootstrap intervals in Figs. 1-4 (docs/method.md section 1.7)."""

import numpy as np
import pytest

from dcaf_extract import plots
from dcaf_extract.models import plummer


@pytest.fixture(scope="module")
def extraction(extract_data):
    paths, _series = extract_data
    return plots.load_extraction(paths["extract"], label="synthetic")


def _band(ax, label):
    found = [c for c in ax.collections if c.get_label() == label]
    assert len(found) == 1, f"{label!r}: {[c.get_label() for c in ax.collections]}"
    return found[0].get_paths()[0].vertices


def test_model_band_is_the_percentiles_of_the_curves():
    x = np.linspace(0, 1, 5)
    rows = [{"a": a} for a in np.linspace(1.0, 2.0, 101)]
    lo, hi = plots.model_band(lambda r: r["a"] * x, rows)
    np.testing.assert_allclose(lo, 1.16 * x, rtol=1e-12)
    np.testing.assert_allclose(hi, 1.84 * x, rtol=1e-12)

    def picky(row):
        if row["a"] > 1.5:
            raise ValueError("no model for this resample")
        return row["a"] * x

    lo, hi = plots.model_band(picky, rows)  # the undefined resamples are left out
    np.testing.assert_allclose(hi, (1.0 + 0.84 * 0.5) * x, rtol=1e-12)
    assert plots.model_band(picky, [{"a": 3.0}]) is None


def test_retention_bands(extraction):
    fig = plots.plot_retention(extraction)
    axes = np.array(fig.axes).reshape(1, 3)
    ret = extraction["retention"]
    f = 0.1
    sel = ret["f"] == f
    # measured: the table's F_ret_lo .. F_ret_hi
    v = _band(axes[0, 0], f"_68% f={f:g}")
    assert v[:, 1].min() == pytest.approx(np.min(ret["F_ret_lo"][sel]), rel=1e-12)
    assert v[:, 1].max() == pytest.approx(np.max(ret["F_ret_hi"][sel]), rel=1e-12)
    # the model's band: from each resample's two-phase model, around the fitted curve
    v = _band(axes[0, 2], f"_68% f={f:g}")
    peak = np.max(ret["F_ret_model"][sel])
    assert v[:, 1].min() < peak < v[:, 1].max()
    b = extraction["benchmark"]
    assert v[:, 1].max() == pytest.approx(b["F_ret_max_hi"] * 1.0, rel=0.15)
    _band(axes[0, 1], f"_68% f={f:g}")  # and the per-snapshot fits'


def test_gas_profile_and_birth_bands(extraction):
    fig = plots.plot_gas_profiles(extraction, times=[0.0])
    ax_d = fig.axes[0]
    hatched = [c for c in ax_d.collections if c.get_hatch() == "//"]
    assert len(hatched) == 1
    p = extraction["profiles"][int(np.argmin([abs(q["time"]) for q in extraction["profiles"]]))]
    gas = extraction["bootstrap_gas"]
    # at the largest radius drawn the band brackets the snapshot's own Plummer fit
    v = hatched[0].get_paths()[0].vertices
    r_out = v[:, 0].max()
    at = v[np.isclose(v[:, 0], r_out), 1]
    own = plummer.density(r_out, float(p["M_pl"]), float(p["R_pl"]))
    assert at.min() <= own * (1 + 1e-9) and own <= at.max() * (1 + 1e-9)
    assert gas["R_pl"].shape[0] == 40

    fig = plots.plot_birth_profiles(extraction)
    ax_n, ax_s = fig.axes[:2]
    assert len(ax_n.collections) >= 1
    labels = [c.get_label() for c in ax_s.collections]
    assert "68% interval" in labels


def test_parameter_space_error_bars(extraction):
    from dcaf_sim.plots import benchmark_point, plot_parameter_space

    b = extraction["benchmark"]
    point = benchmark_point(b)
    assert point["t_exp_over_tff_hi"] == pytest.approx(b["t_exp_hi"] / b["t_ff"])
    grid = {"t_ff": np.array([1.0, 3.0]), "F_ret_max": np.array([1.5, 2.5]),
            "SFE": np.array([0.1, 0.3]), "t_exp": np.array([0.5, 1.5])}  # fmt: skip
    fig = plot_parameter_space(grid, benchmarks={"synthetic": b})
    ax = fig.axes[0]  # F_ret_max against t_ff
    bars = [c for c in ax.containers if c.get_label() == "_68% interval"]
    assert len(bars) == 1, [c.get_label() for c in ax.containers]
    segments = np.concatenate([seg for lc in bars[0].lines[2] for seg in lc.get_segments()])
    ys = segments[:, 1]
    assert ys.min() == pytest.approx(b["F_ret_max_lo"]) and ys.max() == pytest.approx(
        b["F_ret_max_hi"]
    )
    xs = segments[:, 0]
    assert xs.min() == pytest.approx(b["t_ff_lo"]) and xs.max() == pytest.approx(b["t_ff_hi"])
