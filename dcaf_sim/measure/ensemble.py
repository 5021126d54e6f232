"""``dcaf-sim analyze RUN1.h5 RUN2.h5 ...``: an ensemble's measurements and their two spreads.

Each run is measured as ``dcaf-sim analyze`` measures one (docs/method.md section 2.5).
The runs are grouped by the parameters they ran with: a run whose config drew its
parameters from the extraction's bootstrap (``[model] bootstrap_draw`` from a grid, or
``bootstrap_resample`` from ``[gas] parameters = "bootstrap"``; docs/method.md section
1.7) belongs to that draw; runs with the same point values form one group. Per
measurement the report gives the mean over the runs, the whole standard deviation, the
N-body scatter (pooled within the groups) and the spread the extraction's uncertainty
adds (between the groups): :func:`dcaf_sim.config.bootstrap_draws.spread_components`.
"""

import json
import math

__all__ = ["run_group", "analyze_ensemble"]


def run_group(run):
    """The group of a run (a :class:`dcaf_sim.run.runfile.RunData`): its bootstrap draw or
    resample, else one label for its point values."""
    model = run.config.get("model", {}) or {}
    for key in ("bootstrap_draw", "bootstrap_resample"):
        value = model.get(key)
        if value is not None:
            return f"{key}={int(value)}"
    gas = run.config.get("gas", {}) or {}
    return "point:" + json.dumps({k: gas.get(k) for k in sorted(gas)}, sort_keys=True)


def analyze_ensemble(paths, **options):
    """Measure every run of ``paths`` (``options`` as
    :func:`dcaf_sim.measure.analysis.analyze_run`).

    Returns a dict: ``runs`` (path, group, notes of each), ``n_groups``, ``settings``
    ({key: the value every run has, None where they differ}: what the grid summary
    reports once, not averaged, :data:`dcaf_sim.grid.tables.AGGREGATE`) and
    ``measurements`` ({key: {n, mean, std, std_nbody, std_params}}).
    """
    from dcaf_sim.config.bootstrap_draws import ensemble_spreads
    from dcaf_sim.measure.analysis import analyze_run
    from dcaf_sim.run.runfile import read_run

    if len(paths) < 2:
        raise ValueError("an ensemble needs at least two run files")
    values, groups, runs = [], [], []
    for path in paths:
        run = read_run(path)
        result = analyze_run(run, **options)
        values.append(result.values)
        groups.append(run_group(run))
        runs.append({"path": str(path), "group": groups[-1], "notes": result.values["notes"]})
    from dcaf_sim.grid.tables import AGGREGATE

    numbers = [
        k
        for k, v in values[0].items()
        if isinstance(v, int | float) and not isinstance(v, bool) and not k.startswith("_")
    ]
    # a setting or a common time (the grid summary's "same") has no mean or spread
    settings = [k for k in numbers if AGGREGATE.get(k) == "same"]
    keys = [k for k in numbers if k not in settings]
    return {
        "runs": runs,
        "n_groups": len(set(groups)),
        "settings": {k: _common_value([v.get(k) for v in values]) for k in settings},
        "measurements": ensemble_spreads(values, groups, keys),
    }


def _common_value(values):
    """The value every run has, or None (NaN) where they differ or one is not finite."""
    first = values[0]
    if not isinstance(first, int | float) or not math.isfinite(first):
        return None
    return first if all(v == first for v in values) else None
