"""The figure of the mock observation: observed against true diagnostics through time.

Reads the table ``dcaf-sim analyze RUN.h5 --observe`` writes
(:func:`dcaf_sim.observe.run.write_observed_table`) or takes an
:class:`dcaf_sim.observe.run.ObservedRun`; returns a new
:class:`matplotlib.figure.Figure` (no pyplot, no global state).
Units: pc, km/s, Myr.
"""

from pathlib import Path

import numpy as np

from dcaf_extract.plots.style import new_figure

__all__ = ["observed_columns", "plot_observed_vs_true"]

# (panel title, y label, [(column, label, error column or None, style)])
_PANELS = (
    (
        "expansion velocity",
        "v_out (km/s)",
        [
            ("v_out_obs_kms", "observed", "v_out_obs_err_kms", "obs"),
            ("v_out_2d_true_kms", "true, projected", None, "2d"),
            ("v_R_3d_true_kms", "true 3-D v_R", None, "3d"),
        ],
    ),
    (
        "expansion gradient",
        "kappa (km/s/pc)",
        [
            ("kappa_obs_kms_pc", "observed", "kappa_obs_err_kms_pc", "obs"),
            ("kappa_2d_true_kms_pc", "true, projected", None, "2d"),
            ("kappa_3d_true_kms_pc", "true 3-D", None, "3d"),
        ],
    ),
    (
        "v_out / sigma",
        "v_out / sigma",
        [
            ("vout_over_sigma_obs", "observed", None, "obs"),
            ("vout_over_sigma_2d_true", "true, projected", None, "2d"),
            ("vR_over_sigma_3d_true", "true 3-D", None, "3d"),
        ],
    ),
    (
        "radii",
        "R (pc)",
        [
            ("R_hn_obs_pc", "half-number, observed", None, "obs"),
            ("R_hl_obs_pc", "half-light, observed", None, "obs2"),
            ("R_hn_2d_true_pc", "half-number, true projected", None, "2d"),
            ("R_h_3d_true_pc", "half-mass, true 3-D", None, "3d"),
        ],
    ),
    (
        "kinematic age",
        "R / v_out (Myr)",
        [
            ("t_kin_obs_myr", "observed", None, "obs"),
            ("t_kin_2d_true_myr", "true, projected", None, "2d"),
            ("t_kin_3d_true_myr", "true 3-D", None, "3d"),
        ],
    ),
    (
        "catalogue",
        "stars",
        [
            ("n_observed", "observed", None, "obs"),
            ("n_rv", "with a radial velocity", None, "obs2"),
            ("n_stars", "in the run", None, "2d"),
        ],
    ),
)
_STYLE = {
    "obs": dict(color="C3", marker="o", ms=3.5, lw=1.2),
    "obs2": dict(color="C1", marker="s", ms=3.0, lw=1.0),
    "2d": dict(color="C0", ls="--", lw=1.4),
    "3d": dict(color="k", ls=":", lw=1.4),
}


def observed_columns(source):
    """dict column -> numpy array from a path, an astropy Table or an ObservedRun."""
    if isinstance(source, str | Path):
        from dcaf_sim.observe.run import read_observed_table

        source = read_observed_table(source)
    if hasattr(source, "columns") and isinstance(source.columns, dict):
        return {k: np.asarray(v, float) for k, v in source.columns.items()}
    return {k: np.asarray(source[k], float) for k in source.colnames}


def plot_observed_vs_true(source):
    """Observed and true expansion diagnostics of every output against time.

    Parameters
    ----------
    source : path of the observed ECSV table, an astropy Table, or an ObservedRun

    Returns
    -------
    matplotlib.figure.Figure
        Six panels against t (Myr): v_out (observed with its standard error,
        true projected, true 3-D v_R), the gradient kappa (same), v_out/sigma,
        the radii (observed half-number and half-light, true projected
        half-number, true 3-D half-mass), the kinematic age R/v_out with the
        line t = age for reference, and the catalogue sizes.
    """
    cols = observed_columns(source)
    t = cols["time_myr"]
    fig, axes = new_figure(2, 3, panel_size=(3.6, 2.8), sharex=True)
    for ax, (title, ylabel, curves) in zip(axes.flat, _PANELS, strict=True):
        for key, label, err_key, style in curves:
            y = cols.get(key)
            if y is None or not np.isfinite(y).any():
                continue
            kw = dict(_STYLE[style])
            if err_key is not None and err_key in cols:
                ax.errorbar(t, y, yerr=cols[err_key], capsize=2, label=label, **kw)
            else:
                ax.plot(t, y, label=label, **kw)
        if title == "kinematic age":
            ax.plot(t, t, color="0.6", lw=0.8, label="t (run clock)")
        ax.set_title(title, fontsize=9)
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=6.5, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("t (Myr)")
    return fig
