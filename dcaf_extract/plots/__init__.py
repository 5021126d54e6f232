"""Figures of the extraction (paper Figs. 1-3) from the tables ``dcaf-extract run`` writes.

Reading and drawing are separate: :func:`load_extraction` reads an output
directory into plain dicts of numpy arrays (pc, Msun, km/s, Myr since t0,
(km/s)^2); the ``plot_*`` functions draw those (or read a directory given as
a path) and return a new :class:`matplotlib.figure.Figure`. Nothing here uses
pyplot or changes matplotlib's global state, so the functions work under any
backend (Agg in tests and batch jobs) and never show a window.

Every ``plot_*`` function takes ``runs``: one extraction (a loaded dict or an
output directory) or a mapping ``label -> extraction`` for several runs (one
row per run, as the paper shows TORCH and STARFORGE).

Modules: :mod:`.load` (reading), :mod:`.style` (labels with units, palettes and
legends shared with :mod:`dcaf_sim.plots`), :mod:`.bands` (bootstrap bands), and
one module per figure:

- :mod:`.retention`, :func:`plot_retention` (Fig. 1): F_ret(t; f) measured,
  reconstructed from the per-snapshot Plummer fits, and from the analytic
  two-phase model; one colour per Lagrangian fraction f, the measured curves
  repeated faintly in the other panels.
- :mod:`.gas_profiles`, :func:`plot_gas_profiles` (Fig. 2): shell gas density
  (left) and gas potential (right) at several times: circles for the shell mean,
  light shading min-max, dark shading the interquartile range, dashed the Plummer
  fit, grey the stellar density.
- :mod:`.birth_profiles`, :func:`plot_birth_profiles` (Fig. 3): stellar density
  and sigma_1D of the birth records with the Plummer and power-law fits of the
  benchmark row.

Where the extraction was bootstrapped (``dcaf-extract run --bootstrap N``:
``bootstrap.ecsv``, ``bootstrap_gas.ecsv`` and the ``_lo``/``_hi`` columns;
docs/method.md section 1.7), each figure also shades the 68% intervals: of the
measured retention and of the reconstructed and model curves (Fig. 1), of the
Plummer fits (Figs. 2 and 3). :func:`model_band` computes such a band.

May import: ``tables``, ``models``, ``fits``.
"""

from .bands import model_band
from .birth_profiles import birth_profile, plot_birth_profiles
from .gas_profiles import plot_gas_profiles
from .load import EXTRACTION_PARTS, load_extraction, load_profiles
from .retention import plot_retention
from .style import fraction_colors, new_figure, time_colors

__all__ = [
    "EXTRACTION_PARTS",
    "load_extraction",
    "load_profiles",
    "birth_profile",
    "plot_retention",
    "plot_gas_profiles",
    "plot_birth_profiles",
    "new_figure",
    "fraction_colors",
    "time_colors",
    "model_band",
]
