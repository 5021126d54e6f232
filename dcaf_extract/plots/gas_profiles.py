"""Paper Fig. 2: radial gas density and potential profiles at several times.

Shell gas density (left) and gas potential (right): circles for the shell mean,
light shading min-max, dark shading the interquartile range, dashed the Plummer
fit (with its bootstrap band where there is one), grey the stellar density.
"""

import numpy as np

from dcaf_extract.models import plummer

from .bands import model_band
from .load import as_runs
from .style import BAND_ALPHA, LABELS, new_figure, positive, time_colors

__all__ = ["plot_gas_profiles"]


def _pick_snapshots(profiles, times, n_times):
    t = np.array([float(p["time"]) for p in profiles])
    if times is None:
        after = np.nonzero(t >= -1e-9)[0]
        if len(after) == 0:
            after = np.arange(len(t))
        idx = np.linspace(after[0], after[-1], min(n_times, len(after))).round().astype(int)
    else:
        idx = np.array([int(np.argmin(np.abs(t - float(x)))) for x in np.atleast_1d(times)])
    return list(dict.fromkeys(int(i) for i in idx))


def _shell_radius(p):
    r = np.asarray(p["rms_radius"], dtype=float).copy()
    edges = np.asarray(p["edges"], dtype=float)
    mid = 0.5 * (edges[1:] + edges[:-1])
    bad = ~np.isfinite(r) | (r <= 0)
    r[bad] = mid[bad]
    return r


def _band_rows(p):
    """Indices of the min, 25 %, 75 % and max rows of the percentile arrays."""
    pct = list(np.asarray(p.get("percentiles", (0.0, 25.0, 50.0, 75.0, 100.0)), dtype=float))
    try:
        return [pct.index(x) for x in (0.0, 25.0, 75.0, 100.0)]
    except ValueError:
        raise ValueError(
            f"profiles: percentiles {pct} lack one of 0, 25, 75, 100 (needed for the bands)"
        ) from None


def _plummer_band(gas, t, rr):
    """68% band of the Plummer density at radii ``rr`` of the snapshot at ``t`` over the
    resamples of ``bootstrap_gas`` (None without them or without that snapshot)."""
    if gas is None or len(gas["t"]) == 0:
        return None
    j = int(np.argmin(np.abs(gas["t"] - t)))
    if abs(gas["t"][j] - t) > 1e-6:
        return None
    m, a = gas["M_pl"][:, j], gas["R_pl"][:, j]
    return model_band(lambda b: plummer.density(rr, m[b], a[b]), range(len(m)))


def plot_gas_profiles(runs, *, times=None, n_times=4, n_curve=200):
    """Radial gas density and potential profiles at several times (paper Fig. 2).

    Parameters
    ----------
    runs : path, dict or mapping
        One extraction (needs ``profiles``) or ``{label: extraction}``: one row per run.
    times : sequence of float, optional
        Times (Myr since t0) to show; the nearest snapshots are drawn. Default:
        ``n_times`` snapshots evenly spread from t0 to the last one.
    n_times : int
        Number of snapshots when ``times`` is not given.
    n_curve : int
        Points of the dashed Plummer curves.

    Returns
    -------
    matplotlib.figure.Figure
        Per row: left, gas density (Msun pc^-3) against r (pc), log-log: circles
        the shell mean density (label ``t = 1.5 Myr``), light band min-max and
        dark band 25-75 % of the local densities, dashed the Plummer fit
        (M_pl, R_pl of that snapshot) with its 68% band over the bootstrap
        resamples (hatched; where ``bootstrap_gas`` is loaded), grey the stellar
        density. Right: the stored gas potential ((km/s)^2), shell means, the
        same bands and the Plummer potential shifted by the fitted constant.
    """
    runs = as_runs(runs, ["profiles"])
    fig, axes = new_figure(len(runs), 2, panel_size=(4.6, 3.4))
    for row, (label, run) in enumerate(runs.items()):
        profiles = run["profiles"]
        idx = _pick_snapshots(profiles, times, n_times)
        colors = time_colors(idx)
        ax_d, ax_p = axes[row]
        has_phi = False
        for color, i in zip(colors, idx, strict=True):
            p = profiles[i]
            t = float(p["time"])
            r = _shell_radius(p)
            lo, q1, q3, hi = _band_rows(p)
            dens = np.asarray(p["density_percentiles"], dtype=float)
            ax_d.fill_between(
                r, positive(dens[lo]), positive(dens[hi]), color=color, alpha=0.15, lw=0
            )
            ax_d.fill_between(
                r, positive(dens[q1]), positive(dens[q3]), color=color, alpha=0.35, lw=0
            )
            ax_d.plot(
                r, positive(p["mean_density"]), "o", color=color, ms=4, label=f"t = {t:.3g} Myr"
            )
            rr = np.geomspace(max(r.min(), 1e-3), float(np.asarray(p["edges"])[-1]), n_curve)
            m_pl, r_pl = float(p["M_pl"]), float(p["R_pl"])
            band = _plummer_band(run.get("bootstrap_gas"), t, rr)
            if band is not None:
                ax_d.fill_between(rr, *band, color=color, alpha=BAND_ALPHA, lw=0, hatch="//")
            ax_d.plot(
                rr,
                plummer.density(rr, m_pl, r_pl),
                "--",
                color=color,
                lw=1.2,
                label=f"_plummer t={t:.3g}",
            )
            if "stellar_density" in p:
                ax_d.plot(
                    r,
                    positive(p["stellar_density"]),
                    "-",
                    color="0.55",
                    lw=1.0,
                    label="_stars" if i != idx[0] else "stars",
                )
            if "potential_mean" in p:
                has_phi = True
                phi = np.asarray(p["potential_percentiles"], dtype=float)
                ax_p.fill_between(r, phi[lo], phi[hi], color=color, alpha=0.15, lw=0)
                ax_p.fill_between(r, phi[q1], phi[q3], color=color, alpha=0.35, lw=0)
                ax_p.plot(r, p["potential_mean"], "o", color=color, ms=4, label=f"t = {t:.3g} Myr")
                offset = float(p.get("potential_offset", 0.0))
                ax_p.plot(
                    rr,
                    plummer.potential(rr, m_pl, r_pl) + offset,
                    "--",
                    color=color,
                    lw=1.2,
                    label=f"_plummer t={t:.3g}",
                )
        ax_d.set_xscale("log")
        ax_d.set_yscale("log")
        ax_d.set_xlabel(LABELS["r"])
        ax_d.set_ylabel(LABELS["gas_density"])
        ax_d.plot([], [], "k--", lw=1.2, label="Plummer fit")
        ax_d.legend(fontsize="small", frameon=False, title=label or None)
        ax_p.set_xscale("log")
        ax_p.set_xlabel(LABELS["r"])
        ax_p.set_ylabel(LABELS["gas_potential"])
        if has_phi:
            ax_p.plot([], [], "k--", lw=1.2, label="Plummer fit + const.")
            ax_p.legend(fontsize="small", frameon=False)
        else:
            ax_p.text(0.5, 0.5, "no potential stored", transform=ax_p.transAxes, ha="center")
    return fig
