"""Benchmark models whose parameters come from the extraction's bootstrap (docs/method.md
section 1.7), and the two spreads of an ensemble of them.

**Run configs.** A ``[gas]`` table may draw the parameters of one bootstrap resample
instead of giving them::

    [gas]
    law = "parameterized"
    parameters = "bootstrap"      # "point" (default): the values as given
    bootstrap = "extract/"        # bootstrap.ecsv of `dcaf-extract run`, or its directory
    resample = 17                 # optional: the resample (row); default drawn from the seed

:func:`resolve_config` turns such a config into a plain one before it is validated: the
resample's M0, R_pl0, t_ge, t_exp, F_ret_max (and t_ff) fill the ``[gas]`` keys the config
does not give, its eta_r, eta_sigma, kappa_sigma the ``[stars]`` keys (gradual formation), and
``[model]`` records ``bootstrap_resample``, ``bootstrap_file`` (a path: a run file stores it
relative to itself) and the values run (the
drawn parameters, and the resample's t_ff, SFE, tau_col, sigma0 and R_pl_star), which is
what ``dcaf-sim analyze`` reads. Without ``resample`` the row is drawn from the
``[run]`` seed among the rows whose fits are all defined (:func:`seed_resample`), so one
seed still fixes the realization exactly. Only the parameterized law draws (a
tabulated background is the table of the data, not of a resample).

**Grids.** A ``[[benchmarks]]`` entry with ``parameters = "bootstrap"`` and ``draws = K``
runs its realizations over K resamples (:func:`grid_resamples`), realization i on draw
i mod K, so that each draw is run with realizations / K N-body seeds.

**Two spreads.** :func:`spread_components` splits the scatter of a measurement over such
an ensemble into the N-body part (the pooled standard deviation among the realizations of
one draw) and the parameter part (the standard deviation of the draw means, less what
the N-body scatter contributes to them): the one-way random-effects decomposition.
"""

import hashlib
import math
from pathlib import Path

import numpy as np

from dcaf_sim.gas.laws import TwoPhaseLaw

__all__ = [
    "GAS_KEYS",
    "STAR_KEYS",
    "MODEL_KEYS",
    "PARAMETER_CHOICES",
    "read_draws",
    "usable_rows",
    "seed_resample",
    "grid_resamples",
    "resolve_config",
    "spread_components",
    "ensemble_spreads",
]

#: [gas] keys a resample gives: the required keys of the parameterized (two-phase) law
GAS_KEYS = tuple(p.name for p in TwoPhaseLaw.parameters if p.required)
#: [stars] keys a resample gives (gradual formation)
STAR_KEYS = ("eta_r", "eta_sigma", "kappa_sigma")
#: resample values recorded in [model]
MODEL_KEYS = ("t_ff", "SFE", "tau_col", "sigma0", "R_pl_star")
#: values of [gas] parameters
PARAMETER_CHOICES = ("point", "bootstrap")
#: mixed into the seed that picks a resample, so that it is not the N-body seed's stream
_TAG = 0xB0075


def read_draws(path):
    """The resamples of a ``bootstrap.ecsv`` (the file or its directory): dict of arrays."""
    from dcaf_extract.tables import BOOTSTRAP_FILE, read_bootstrap

    path = Path(path)
    if path.is_dir():
        path = path / BOOTSTRAP_FILE
    if not path.is_file():
        raise ValueError(
            f"{path}: no bootstrap table (run dcaf-extract run with --bootstrap N, N > 0)"
        )
    draws = read_bootstrap(path)
    missing = [k for k in (*GAS_KEYS, *STAR_KEYS) if k not in draws]
    if missing:
        raise ValueError(f"{path}: bootstrap table without column(s) {', '.join(missing)}")
    return draws


def usable_rows(draws, f_cal=0.1):
    """Indices of the resamples whose gas and star parameters make a valid model."""
    ok = np.ones(len(draws["resample"]), dtype=bool)
    for k in (*GAS_KEYS, *STAR_KEYS):
        ok &= np.isfinite(draws[k])
    for k in ("M0", "R_pl0", "t_exp", "eta_r"):
        ok &= draws[k] > 0
    ok &= (draws["t_ge"] >= 0) & (draws["F_ret_max"] >= 1) & (f_cal * draws["F_ret_max"] < 1)
    return np.flatnonzero(ok)


def seed_resample(seed, rows):
    """The resample (one of ``rows``) a run of ``seed`` draws when none is given."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _TAG]))
    return int(rows[rng.integers(len(rows))])


def grid_resamples(path, n_draws, *, entropy, f_cal=0.1):
    """``n_draws`` distinct usable resamples of a bootstrap table for a grid model.

    ``entropy``: a string naming the model (its parameters), hashed into the choice, so
    that it does not depend on the order of the grid's models.
    """
    draws = read_draws(path)
    rows = usable_rows(draws, f_cal)
    if n_draws > len(rows):
        raise ValueError(
            f"{path}: {n_draws} draws asked for, but only {len(rows)} resamples are usable"
        )
    digest = hashlib.sha256(str(entropy).encode()).digest()
    words = [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4)]
    rng = np.random.default_rng(np.random.SeedSequence([*words, _TAG]))
    return [int(j) for j in rng.choice(rows, size=n_draws, replace=False)]


def resolve_config(d, *, base_dir, where="config"):
    """A run-config dict with ``[gas] parameters = "bootstrap"`` made plain (module
    docstring); any other dict is returned unchanged. Errors name the key."""
    gas = d.get("gas") if isinstance(d, dict) else None
    if not isinstance(gas, dict) or "parameters" not in gas:
        if isinstance(gas, dict):
            for key in ("bootstrap", "resample"):
                if key in gas:
                    raise ValueError(f'{where}: [gas] {key} needs parameters = "bootstrap"')
        return d
    choice = gas["parameters"]
    if choice not in PARAMETER_CHOICES:
        raise ValueError(
            f"{where}: [gas] parameters must be one of {', '.join(map(repr, PARAMETER_CHOICES))}"
            f", got {choice!r}"
        )
    gas = dict(gas)
    del gas["parameters"]
    if choice == "point":
        for key in ("bootstrap", "resample"):
            if key in gas:
                raise ValueError(f'{where}: [gas] {key} needs parameters = "bootstrap"')
        return {**d, "gas": gas}
    if gas.get("law") != "parameterized":
        raise ValueError(
            f'{where}: [gas] parameters = "bootstrap" draws the two-phase law\'s parameters: '
            f'it needs law = "parameterized", got {gas.get("law")!r}'
        )
    source = gas.pop("bootstrap", None)
    if not isinstance(source, str) or not source:
        raise ValueError(
            f'{where}: [gas] parameters = "bootstrap" needs bootstrap = "<bootstrap.ecsv or '
            'its directory>"'
        )
    path = Path(source).expanduser()
    if not path.is_absolute():
        path = Path(base_dir) / path
    try:
        draws = read_draws(path)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{where}: [gas] bootstrap: {exc}") from None
    f_cal = gas.get("f_cal", 0.1)
    rows = usable_rows(draws, f_cal if isinstance(f_cal, int | float) else 0.1)
    if len(rows) == 0:
        raise ValueError(f"{where}: [gas] bootstrap {path}: no resample makes a valid model")
    resample = gas.pop("resample", None)
    if resample is None:
        seed = d.get("run", {}).get("seed") if isinstance(d.get("run"), dict) else None
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(
                f'{where}: [gas] parameters = "bootstrap" without resample draws it from '
                f"[run] seed, which must be an integer >= 0 (got {seed!r})"
            )
        resample = seed_resample(seed, rows)
    elif isinstance(resample, bool) or not isinstance(resample, int):
        raise ValueError(f"{where}: [gas] resample must be an integer, got {resample!r}")
    elif resample not in set(rows.tolist()):
        n = len(draws["resample"])
        raise ValueError(
            f"{where}: [gas] resample {resample} is not a usable row of {path} "
            f"({len(rows)} of its {n} resamples are)"
        )
    row = int(np.flatnonzero(draws["resample"] == resample)[0])
    for key in GAS_KEYS:
        gas.setdefault(key, float(draws[key][row]))
    if "t_ff" in draws and math.isfinite(float(draws["t_ff"][row])):
        gas.setdefault("t_ff", float(draws["t_ff"][row]))  # the model's clock for its times
    out = {**d, "gas": gas}
    stars = dict(d.get("stars", {})) if isinstance(d.get("stars"), dict) else d.get("stars")
    if isinstance(stars, dict) and stars.get("start", "gradual") == "gradual":
        for key in STAR_KEYS:
            stars.setdefault(key, float(draws[key][row]))
        out["stars"] = stars
    model = dict(d.get("model", {})) if isinstance(d.get("model"), dict) else d.get("model")
    if isinstance(model, dict):  # the model description is that of the values run
        model["bootstrap_resample"] = int(resample)
        model["bootstrap_file"] = str(path.resolve())  # a path key: the run file stores it
        # relative to itself (dcaf_sim.config.PATH_KEYS), so a moved folder still resumes
        for key in MODEL_KEYS:
            if key in draws and math.isfinite(float(draws[key][row])):
                model[key] = float(draws[key][row])
        for key in (*GAS_KEYS, "t_ff"):
            if key in gas and (key in model or key in GAS_KEYS):
                model[key] = gas[key]
        if isinstance(stars, dict):
            model.update({k: stars[k] for k in STAR_KEYS if k in stars})
        if "M_cl" in model:
            model["M_cl"] = gas["M0"]  # M_cl = M_star / SFE = M0 (docs/method.md 1.5.1)
        out["model"] = model
    return out


def spread_components(values, groups):
    """(total, N-body, parameter) standard deviations of ``values`` grouped by ``groups``.

    ``groups``: the draw of each value (realizations with the same parameters). N-body:
    the pooled within-draw standard deviation s_W (needs a draw with two values).
    Parameters: sqrt(max(0, s_B^2 - s_W^2 / n_h)), s_B the standard deviation of the
    draw means and n_h the harmonic mean of the draws' sizes (needs two draws). NaN where
    undefined. Non-finite values are left out.
    """
    v = np.asarray(values, dtype=float)
    g = np.asarray(groups)
    keep = np.isfinite(v)
    v, g = v[keep], g[keep]
    total = float(v.std(ddof=1)) if len(v) > 1 else math.nan
    labels = list(dict.fromkeys(g.tolist()))
    parts = [v[g == lab] for lab in labels]
    df_w = sum(len(p) - 1 for p in parts)
    ss_w = sum(float(np.sum((p - p.mean()) ** 2)) for p in parts if len(p))
    s_w2 = ss_w / df_w if df_w > 0 else math.nan
    means = np.array([p.mean() for p in parts if len(p)])
    if len(means) > 1 and math.isfinite(s_w2):
        n_h = len(parts) / sum(1.0 / len(p) for p in parts)
        params = math.sqrt(max(0.0, float(means.var(ddof=1)) - s_w2 / n_h))
    else:
        params = math.nan
    return total, math.sqrt(s_w2) if math.isfinite(s_w2) else math.nan, params


def _number(v):
    if v is None or isinstance(v, bool) or not isinstance(v, int | float):
        return math.nan
    return float(v)


def ensemble_spreads(measurements, draws, keys=None):
    """Per measurement: n, mean and the three spreads of :func:`spread_components`.

    ``measurements``: list of dicts (one per realization, e.g. ``analyze_run(...).values``);
    ``draws``: the draw (or resample) of each. Returns ``{key: {"n", "mean", "std",
    "std_nbody", "std_params"}}`` for the numeric keys (``keys`` limits them).
    """
    if keys is None:
        keys = [
            k
            for k, v in measurements[0].items()
            if isinstance(v, int | float) and not isinstance(v, bool)
        ]
    out = {}
    for k in keys:
        vals = np.array([_number(m.get(k)) for m in measurements])
        total, nbody, params = spread_components(vals, draws)
        fin = vals[np.isfinite(vals)]
        out[k] = {
            "n": len(fin),
            "mean": float(fin.mean()) if len(fin) else math.nan,
            "std": total,
            "std_nbody": nbody,
            "std_params": params,
        }
    return out


# -- the grid's tables ------------------------------------------------------------------

#: grid_results.ecsv columns of a grid with bootstrap models
RESULTS_COLUMNS = {
    "bootstrap_draw": ("", "draw of a bootstrap benchmark's realization (NaN: point values)"),
    "bootstrap_resample": ("", "row of bootstrap.ecsv the realization's parameters come from"),
}
#: grid_summary.ecsv column of a grid with bootstrap models
SUMMARY_COLUMNS = {"n_draws": ("", "parameter draws among the complete realizations")}
#: per averaged measurement: suffix -> what it is
SPREAD_SUFFIXES = {
    "_std_nbody": "N-body scatter (pooled standard deviation within a parameter draw) of",
    "_std_params": "spread from the extraction's uncertainty (between parameter draws) of",
}


def realization_draw(config):
    """(draw, resample) of a realization's run-config dict; NaN for point values."""
    draw = config.get("model", {}).get("bootstrap_draw", math.nan)
    resample = config.get("gas", {}).get("resample", math.nan)
    return float(draw), float(resample)


def summary_spreads(values, draws):
    """The two spread columns of one measurement over one model's complete realizations.

    ``draws`` NaN (a model with point values): every realization has the same parameters,
    so the N-body scatter is the whole standard deviation and the parameter spread 0.
    """
    d = np.asarray(draws, dtype=float)
    if len(d) == 0 or np.all(np.isnan(d)):
        v = np.asarray(values, dtype=float)
        v = v[np.isfinite(v)]
        std = float(v.std(ddof=1)) if len(v) > 1 else math.nan
        return {"_std_nbody": std, "_std_params": 0.0 if len(v) > 1 else math.nan}
    _, nbody, params = spread_components(values, d)
    return {"_std_nbody": nbody, "_std_params": params}
