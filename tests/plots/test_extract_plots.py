"""Figures 1-3 (dcaf_extract.plots) drawn from tables the real pipeline wrote."""

import numpy as np
import pytest
from matplotlib.figure import Figure

from dcaf_extract import plots, tables
from dcaf_extract.models import plummer
from dcaf_extract.models.sampling import dispersion_profile


def _by_label(ax, label):
    lines = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(lines) == 1, f"{label!r}: {[ln.get_label() for ln in ax.get_lines()]}"
    return lines[0]


@pytest.fixture(scope="module")
def extraction(extract_data):
    paths, _series = extract_data
    return plots.load_extraction(paths["extract"], label="synthetic")


def test_load_extraction(extract_data, extraction):
    paths, _ = extract_data
    assert set(plots.EXTRACTION_PARTS) <= set(extraction)
    assert extraction["benchmark"] == tables.read_benchmark(paths["extract"])
    prof = extraction["profiles"]
    np.testing.assert_array_equal(prof[0]["percentiles"], [0, 25, 50, 75, 100])
    with pytest.raises(FileNotFoundError, match="nowhere"):
        plots.load_extraction(paths["extract"] / "nowhere")
    with pytest.raises(ValueError, match="unknown"):
        plots.load_extraction(paths["extract"], parts=["retention", "bogus"])


def test_retention_lines_carry_the_table(extraction):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    fig = plots.plot_retention({"A": extraction, "B": extraction})
    assert isinstance(fig, Figure)
    assert plt.get_fignums() == before  # no pyplot figure was made
    axes = np.array(fig.axes).reshape(2, 3)
    ret = extraction["retention"]
    fractions = np.unique(ret["f"])
    assert len(fractions) == 6
    for col, column in enumerate(("F_ret", "F_ret_fit", "F_ret_model")):
        for f in fractions:
            sel = ret["f"] == f
            order = np.argsort(ret["t"][sel])
            line = _by_label(axes[1, col], f"f = {f:g}")
            np.testing.assert_array_equal(line.get_xdata(), ret["t"][sel][order])
            np.testing.assert_array_equal(line.get_ydata(), ret[column][sel][order])
            if col:  # the measured curve repeated faintly
                faint = _by_label(axes[1, col], f"_measured f={f:g}")
                np.testing.assert_array_equal(faint.get_ydata(), ret["F_ret"][sel][order])
                assert faint.get_alpha() < 0.5
    legend = [t.get_text() for t in axes[0, 0].get_legend().get_texts()]
    assert legend == [*(f"f = {f:g}" for f in fractions), "68% interval"]  # bootstrapped
    assert "Myr" in axes[1, 0].get_xlabel() and "F_{\\rm ret}" in axes[0, 0].get_ylabel()
    assert axes[0, 2].get_title() == "A: analytic model"
    # the synthetic cloud collapses then expands: the inner shell peaks near F_ret_max
    inner = _by_label(axes[0, 0], f"f = {fractions[0]:g}").get_ydata()
    assert inner.max() > 1.5 and inner[-1] < 0.5


def test_gas_profiles(extraction):
    prof = extraction["profiles"]
    fig = plots.plot_gas_profiles(extraction, times=[0.0, 4.0])
    ax_d, ax_p = fig.axes[:2]
    assert "pc" in ax_d.get_xlabel() and "M_\\odot" in ax_d.get_ylabel()
    assert "km$^2$" in ax_p.get_ylabel()
    t = np.array([p["time"] for p in prof])
    for want in (0.0, 4.0):
        p = prof[int(np.argmin(np.abs(t - want)))]
        label = f"t = {p['time']:.3g} Myr"
        dots = _by_label(ax_d, label)
        np.testing.assert_array_equal(
            dots.get_ydata()[p["mean_density"] > 0], p["mean_density"][p["mean_density"] > 0]
        )
        dashed = _by_label(ax_d, f"_plummer t={p['time']:.3g}")
        r = dashed.get_xdata()
        np.testing.assert_allclose(dashed.get_ydata(), plummer.density(r, p["M_pl"], p["R_pl"]))
        np.testing.assert_array_equal(_by_label(ax_p, label).get_ydata(), p["potential_mean"])
        phi = _by_label(ax_p, f"_plummer t={p['time']:.3g}")
        np.testing.assert_allclose(
            phi.get_ydata(),
            plummer.potential(phi.get_xdata(), p["M_pl"], p["R_pl"]) + p["potential_offset"],
        )
        # right answer known: the synthetic gas is a Plummer sphere, so in well-sampled
        # shells the measured mean density lies on the dashed curve
        dense = p["count"] >= 50  # Poisson scatter <= 14 %
        assert dense.sum() >= 4
        model = plummer.density(dots.get_xdata()[dense], p["M_pl"], p["R_pl"])
        np.testing.assert_allclose(dots.get_ydata()[dense], model, rtol=0.35)
    # two bands (min-max, IQR) per time in each panel, and the fit's bootstrap band
    hatched = [c for c in ax_d.collections if c.get_hatch()]
    assert len(ax_d.collections) - len(hatched) == 4 and len(ax_p.collections) == 4
    assert len(hatched) == 2
    texts = [x.get_text() for x in ax_d.get_legend().get_texts()]
    assert "Plummer fit" in texts and "stars" in texts


def test_birth_profile_known_plummer(rng):
    n, a, s0, kap = 20000, 1.3, 2.0, 1.8
    pos = plummer.sample_positions(n, a, rng)
    r = np.linalg.norm(pos, axis=1)
    vel = rng.normal(size=(n, 3)) * dispersion_profile(r, s0, a, kap)[:, None]
    births = {"mass": np.full(n, 0.5)}
    births.update({k: pos[:, i] for i, k in enumerate("xyz")})
    births.update({k: vel[:, i] for i, k in enumerate(("vx", "vy", "vz"))})
    prof = plots.birth_profile(births, n_bins=10)
    assert prof["n"].sum() == n
    inner = slice(1, 8)  # the outermost bin reaches to the last star: skip it
    rho = plummer.density(prof["r"][inner], 0.5 * n, a)
    np.testing.assert_allclose(prof["density"][inner], rho, rtol=0.15)
    sig = dispersion_profile(prof["r"][inner], s0, a, kap)
    np.testing.assert_allclose(prof["sigma_1d"][inner], sig, rtol=0.08)


def test_birth_profiles_figure(extraction):
    b = extraction["benchmark"]
    fig = plots.plot_birth_profiles(extraction, n_bins=8)
    ax_n, ax_s = fig.axes
    prof = plots.birth_profile(extraction["births"], n_bins=8)
    dots = _by_label(ax_n, "synthetic")
    np.testing.assert_array_equal(dots.get_ydata(), prof["density"])
    fit = _by_label(ax_n, rf"Plummer, $R_{{\rm pl,\star}}$ = {b['R_pl_star']:.3g} pc")
    np.testing.assert_allclose(
        fit.get_ydata(), plummer.density(fit.get_xdata(), b["M_star"], b["R_pl_star"])
    )
    law = next(ln for ln in ax_s.get_lines() if ln.get_label().startswith(r"$\sigma_0$"))
    np.testing.assert_allclose(
        law.get_ydata(),
        b["sigma0"] * (law.get_xdata() / b["R_pl_star"]) ** ((2 - b["kappa_sigma"]) / 2),
    )
    assert "km s$^{-1}$" in ax_s.get_ylabel() and "pc" in ax_s.get_xlabel()
    # the records follow their own fits (the series was drawn from that model)
    ok = slice(0, 7)
    model = plummer.density(prof["r"][ok], b["M_star"], b["R_pl_star"])
    np.testing.assert_allclose(prof["density"][ok], model, rtol=0.5)


def test_bad_runs_argument(extraction):
    with pytest.raises(ValueError, match="missing \\['births'"):
        plots.plot_birth_profiles({"x": {"benchmark": extraction["benchmark"]}})
    with pytest.raises(ValueError, match="runs"):
        plots.plot_retention({})
