"""A figure D-CAF does not have (test only): the gas mass of each extraction's gas table.

A figure is a function of its inputs (here ``runs``, the input kind "extractions" of
:data:`dcaf_sim.plots.layout.INPUTS`) that draws on the shared style
(:func:`dcaf_extract.plots.new_figure` imports matplotlib when called) and returns the
Figure.
"""

import numpy as np

from dcaf_extract.plots import new_figure
from dcaf_extract.plots.load import as_runs


def plot_gas_mass(runs, *, log=False):
    """M_pl(t) of each extraction's gas table (Msun against Myr since t0)."""
    runs = as_runs(runs, ["gas_table"])
    fig, axes = new_figure(1, 1)
    ax = axes[0, 0]
    for label, run in runs.items():
        table = run["gas_table"]
        ax.plot(np.asarray(table["t"]), np.asarray(table["M_pl"]), label=label)
    ax.set_xlabel("t - t0 [Myr]")
    ax.set_ylabel("M_pl [Msun]")
    if log:
        ax.set_yscale("log")
    return fig
