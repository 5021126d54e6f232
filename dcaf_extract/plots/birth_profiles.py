"""Paper Fig. 3: stellar density and 1-D velocity dispersion at birth, with their fits.

:func:`birth_profile` bins the birth records; :func:`plot_birth_profiles` draws
them with the Plummer and power-law fits of the benchmark row (and their
bootstrap bands where there are some).
"""

import numpy as np

from dcaf_extract.models import plummer

from .bands import model_band, table_rows
from .load import as_runs
from .style import BAND_ALPHA, LABELS, new_figure, positive, time_colors

__all__ = ["birth_profile", "plot_birth_profiles"]


def birth_profile(births, *, n_bins=10, min_per_bin=5):
    """Binned radial profiles of the birth records (about the analysis centre).

    Bins hold equal numbers of stars (at least ``min_per_bin``).

    Returns
    -------
    dict
        ``r`` (pc, mass-weighted rms radius of each bin), ``edges`` (pc),
        ``density`` (Msun pc^-3: bin mass / bin volume), ``n`` (stars per
        bin), ``sigma_1d`` (km/s: sqrt of the mean of the three component
        variances), ``sigma_err`` (km/s, sigma / sqrt(6 n)).
    """
    pos = np.column_stack([np.asarray(births[k], dtype=float) for k in ("x", "y", "z")])
    vel = np.column_stack([np.asarray(births[k], dtype=float) for k in ("vx", "vy", "vz")])
    mass = np.asarray(births["mass"], dtype=float)
    r = np.linalg.norm(pos, axis=1)
    n_bins = max(1, min(int(n_bins), len(r) // max(int(min_per_bin), 1)))
    if n_bins < 1 or len(r) < 2:
        raise ValueError(f"births: {len(r)} records are too few for a profile")
    edges = np.quantile(r, np.linspace(0.0, 1.0, n_bins + 1))
    edges[0] = 0.0
    which = np.clip(np.searchsorted(edges, r, side="right") - 1, 0, n_bins - 1)
    out = {k: np.full(n_bins, np.nan) for k in ("r", "density", "n", "sigma_1d", "sigma_err")}
    out["edges"] = edges
    vol = 4.0 / 3.0 * np.pi * np.diff(edges**3)
    for k in range(n_bins):
        sel = which == k
        n = int(sel.sum())
        out["n"][k] = n
        if n == 0:
            continue
        out["r"][k] = np.sqrt(np.average(r[sel] ** 2, weights=mass[sel]))
        out["density"][k] = mass[sel].sum() / vol[k]
        if n > 1:
            s = float(np.sqrt(np.mean(np.var(vel[sel], axis=0, ddof=1))))
            out["sigma_1d"][k] = s
            out["sigma_err"][k] = s / np.sqrt(6.0 * n)
    return out


def plot_birth_profiles(runs, *, n_bins=10, n_curve=200, markers="osD^v"):
    """Stellar density and 1-D velocity dispersion at birth, with their fits (paper Fig. 3).

    Parameters
    ----------
    runs : path, dict or mapping
        One extraction (needs ``births`` and ``benchmark``) or ``{label: extraction}``.
    n_bins : int
        Equal-number radial bins of the birth records.
    n_curve : int
        Points of the fitted curves.

    Returns
    -------
    matplotlib.figure.Figure
        Top: stellar density at birth (Msun pc^-3) against r (pc), symbols the
        binned records (label ``<run>``), solid line the Plummer fit
        (M_star, R_pl_star of benchmark.ecsv). Bottom: sigma_1D (km/s) with
        error bars and the power law sigma0 (r / R_pl_star)^((2 - kappa_sigma)/2).
        Shaded (where ``bootstrap`` is loaded): the 68% band of each fit over the
        bootstrap resamples.
    """
    runs = as_runs(runs, ["births", "benchmark"])
    fig, axes = new_figure(2, 1, panel_size=(4.6, 3.0), sharex=True)
    ax_n, ax_s = axes[:, 0]
    colors = time_colors(list(runs), cmap="tab10") if len(runs) > 1 else ["C0"]
    for k, (label, run) in enumerate(runs.items()):
        color = colors[k]
        marker = markers[k % len(markers)]
        b = run["benchmark"]
        prof = birth_profile(run["births"], n_bins=n_bins)
        name = label or "birth records"
        ax_n.plot(
            prof["r"], positive(prof["density"]), marker, color=color, ms=5, ls="none", label=name
        )
        ax_s.errorbar(
            prof["r"],
            prof["sigma_1d"],
            yerr=prof["sigma_err"],
            fmt=marker,
            color=color,
            ms=5,
            label=name,
        )
        e = prof["edges"]
        rr = np.geomspace(max(np.nanmin(prof["r"]) * 0.5, 1e-4), e[-1], n_curve)
        a = float(b["R_pl_star"])
        boot = run.get("bootstrap")
        if boot is not None:
            rows = table_rows(boot)
            m_star = float(b["M_star"])
            band = model_band(
                lambda x, rr=rr, m=m_star: plummer.density(rr, m, x["R_pl_star"]), rows
            )
            if band is not None:
                ax_n.fill_between(rr, *band, color=color, alpha=BAND_ALPHA, lw=0)
            band = model_band(
                lambda x, rr=rr: (
                    x["sigma0"] * (rr / x["R_pl_star"]) ** ((2.0 - x["kappa_sigma"]) / 2.0)
                ),
                rows,
            )
            if band is not None:
                ax_s.fill_between(
                    rr, *band, color=color, alpha=BAND_ALPHA, lw=0, label="68% interval"
                )
        ax_n.plot(
            rr,
            plummer.density(rr, float(b["M_star"]), a),
            "-",
            color=color,
            lw=1.4,
            label=rf"Plummer, $R_{{\rm pl,\star}}$ = {a:.3g} pc",
        )
        s0, kap = float(b["sigma0"]), float(b["kappa_sigma"])
        ax_s.plot(
            rr,
            s0 * (rr / a) ** ((2.0 - kap) / 2.0),
            "-",
            color=color,
            lw=1.4,
            label=rf"$\sigma_0$ = {s0:.3g} km/s, $\kappa_\sigma$ = {kap:.3g}",
        )
    ax_n.set_xscale("log")
    ax_n.set_yscale("log")
    ax_n.set_ylabel(LABELS["birth_density"])
    ax_n.legend(fontsize="small", frameon=False)
    ax_s.set_yscale("log")
    ax_s.set_xlabel(LABELS["r"])
    ax_s.set_ylabel(LABELS["sigma_1d"])
    ax_s.legend(fontsize="small", frameon=False)
    return fig
