"""Measurements of one run (RUN.h5), docs/method.md section 2.5, on :mod:`dcaf_sim.measure`.

Times are Myr on the run clock (t = 0 at t0), also given in units of t_ff.
Which output each quantity is taken at (docs/method.md section 2.5.3):

- Every output with at least :data:`MIN_STARS` stars gets the density centre,
  R_h and the Lagrangian radii (10, 50, 75 %) of all the stars present (bound
  or not), sigma_1D and n within R_h, and the 3-D and projected expansion
  diagnostics (observer on axis ``los``, default z).
- **At t_ge** and **at t_ge + 2 t_ff**: the output nearest to that time (ties:
  the earlier one); its time is reported (``t_ge_output_myr``,
  ``bound_time_myr``).
- **Before expansion**: the outputs with t <= t_ge (sigma_max, n_max).
- **The end**: t_stop = min(``t_stop`` (25 Myr, the paper's run length), the
  run's configured t_end); ``t_stop_myr`` is the output used. The dR_h/dt
  window runs from t_ge + t_exp to t_stop.
- **Local densities** (series ``n_local_median_pc3``, ``n_local_max_pc3``,
  ``Sigma_local_median_pc2``, ``Sigma_local_max_pc2``): median and maximum over
  the stars of each output of the n-th nearest neighbour density, 3-D and
  projected on the ``los`` axis (:mod:`dcaf_sim.measure.local_density`, n =
  ``local_n``, default 6), next to the global n(<R_h) of ``n_pc3``.

A measurement is never taken at another time than its own: when its time lies
past the run's last output, is undefined, or the dR_h/dt window is empty,
reversed or holds fewer than :data:`MIN_DRDT_OUTPUTS` outputs, the value is NaN
and ``values["notes"]`` says why.

Normalisations (docs/method.md sections 2.5.1, 2.5.2): sigma_* =
eta_sigma sqrt(G M_pl(0) / R_pl(0)) (1-D), n_* = 3 N_final / (8 pi R_pl(0)^3),
with the gas Plummer parameters at t0; for another gas profile R_pl(0) is its
Plummer-equivalent radius, r_h(0) / 1.30477 (docs/method.md section 2.1.2). The
stellar variant of n_* (R_pl,*) under ``*_stellar`` names. sigma_max is reported
in 1-D and 3-D; the paper's ratios use the 3-D one unless ``sigma_max_dim="1d"``.

Structure: :func:`analyze_run` builds a :class:`RunContext` (the per-output
measurements, the model's times, the background) and asks each measurement
function for its values in turn. A new measurement is one more function of
the context, added to :data:`MEASUREMENTS`, with its columns in
:data:`COLUMNS`.
"""

import json
import math
from dataclasses import dataclass, field

import numpy as np

from dcaf_sim import measure
from dcaf_sim.measure import local_density
from dcaf_sim.measure.columns import COLUMNS, END_KEYS, SERIES

__all__ = [
    "COLUMNS",
    "DEFAULT_SIGMA_MAX_DIM",
    "MEASUREMENTS",
    "MIN_DRDT_OUTPUTS",
    "MIN_STARS",
    "PAPER_T_STOP_MYR",
    "SIGMA_MAX_DIMS",
    "RunAnalysis",
    "RunContext",
    "analyze_run",
    "measure_snapshot",
]

#: Fewest stars for which an output is measured (NaN below).
MIN_STARS = 8

#: Fewest outputs in the dR_h/dt window for a fit.
MIN_DRDT_OUTPUTS = 3

#: The paper's run length, Myr: the default end of the measurements.
PAPER_T_STOP_MYR = 25.0

#: Dimensions of sigma_max the paper's ratios can use; the default first.
SIGMA_MAX_DIMS = ("3d", "1d")
DEFAULT_SIGMA_MAX_DIM = SIGMA_MAX_DIMS[0]


def measure_snapshot(position, velocity, mass, *, los=2, k=6, local_n=6):
    """The per-output measurements (dict of floats) of one set of stars.

    ``local_n``: neighbour number of the local densities (dcaf_sim.measure.local_density).
    """
    n = len(mass)
    out = {name: math.nan for name in SERIES}
    out["n_stars"] = float(n)
    out["center"] = [math.nan] * 3
    out["M_inside"] = math.nan
    if n < MIN_STARS:
        return out
    c = measure.density_center(position, mass, k=k)
    lag = measure.lagrangian_radii(position, mass, c, (0.1, 0.5, 0.75))
    r_h = float(lag[1])
    inside = measure.within(position, c, r_h)
    d = measure.expansion_diagnostics(position, velocity, mass, center=c, los=los)
    out.update(
        R_h_pc=r_h,
        R_10_pc=float(lag[0]),
        R_50_pc=r_h,
        R_75_pc=float(lag[2]),
        sigma_1d_kms=measure.sigma_1d(velocity[inside]),
        n_pc3=measure.number_density(int(inside.sum()), r_h),
        v_R_kms=d.v_R,
        sigma_vr_kms=d.sigma_vr,
        vR_over_sigma=d.vR_over_sigma,
        kappa_Rh_kms=d.kappa_Rh,
        v_R_2d_kms=d.v_R_2d,
        sigma_vr_2d_kms=d.sigma_vr_2d,
        vR_over_sigma_2d=d.vR_over_sigma_2d,
        kappa_Rh_2d_kms=d.kappa_Rh_2d,
        R_h_2d_pc=d.R_h_2d,
        sigma_los_kms=d.sigma_los,
        center=[float(x) for x in c],
        M_inside=float(mass[inside].sum()),
    )
    out.update(local_density.density_summary(position, n=local_n, los=los))
    return out


@dataclass
class RunAnalysis:
    """Scalars (``values``: the JSON keys of ``dcaf-sim analyze``) and time series.

    ``values["notes"]`` lists, one sentence each, the measurements that could not
    be taken as defined and why.
    """

    values: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict)

    def to_dict(self):
        """One flat JSON-ready dict: the scalars plus the series (lists).

        A series whose name is also a scalar (v_R_kms: the value at t_stop)
        is stored as ``<name>_series``; times_myr and R_h_pc keep their names.
        """
        out = dict(self.values)
        for k, v in self.series.items():
            key = f"{k}_series" if k in self.values else k
            out[key] = [None if not math.isfinite(x) else float(x) for x in np.asarray(v, float)]
        return out

    def to_json(self, **kwargs):
        """JSON text of :meth:`to_dict` (NaN -> null)."""
        d = {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in self.to_dict().items()
        }
        return json.dumps(d, **kwargs)


@dataclass
class RunContext:
    """What every measurement function needs: the run, its outputs measured, its model.

    Attributes
    ----------
    run : dcaf_sim.run.runfile.RunData
    times : (m,) array, Myr
    per_output : list of dict
        :func:`measure_snapshot` of each output.
    series : dict of arrays
        The per-output values by name (``times_myr``, ``R_h_pc``, ...).
    background : dcaf_sim.gas.background.PlummerBackground
    t_ge, t_ff, t_exp : float
        The model's times, Myr (NaN when the run's model lacks one).
    softening : float, pc
    t_stop : float
        Time of the end-of-run quantities, Myr.
    sigma_max_dim : {"3d", "1d"}
        Dimension of sigma_max in the paper's ratios.
    drdt_window : (t_start, t_stop) Myr or None
        The dR_h/dt window the user asked for (None: the default).
    notes : list of str
        Filled by the measurement functions (:meth:`not_measured`).
    """

    run: object
    times: np.ndarray
    per_output: list
    series: dict
    background: object
    t_ge: float
    t_ff: float
    t_exp: float
    softening: float
    t_stop: float
    sigma_max_dim: str
    drdt_window: tuple | None = None
    notes: list = field(default_factory=list)

    @property
    def t_last(self):
        """Time of the last output, Myr."""
        return float(self.times[-1])

    def param(self, key):
        """A model parameter (float; NaN if absent): run model, then the config tables."""
        return _param(self.run, key)

    def stars(self, i):
        """(position (n, 3) pc, velocity (n, 3) km/s, mass (n,) Msun) of output ``i``."""
        s = self.run.snapshot(i)
        return (
            np.asarray(s["position"], float).reshape(-1, 3),
            np.asarray(s["velocity"], float).reshape(-1, 3),
            np.asarray(s["mass"], float),
        )

    def not_measured(self, what, reason):
        """Record that ``what`` could not be taken as defined, and why."""
        self.notes.append(f"{what} not measured: {reason}")

    def output_at(self, t, what, label):
        """Index of the output nearest to ``t`` Myr (ties: the earlier), or None.

        None (with a note naming ``what`` and the time ``label``) when ``t`` is not
        finite or lies past the last output.
        """
        if not math.isfinite(t):
            self.not_measured(what, f"{label} is undefined for this run")
            return None
        if t > self.t_last + 1e-9:
            self.not_measured(
                what,
                f"{label} = {t:g} Myr lies past the run's last output at {self.t_last:g} Myr",
            )
            return None
        return int(np.argmin(np.abs(self.times - t) + 1e-12 * (self.times > t)))


def _param(run, key):
    for source in (
        run.model,
        run.config.get("model", {}),
        run.config.get("gas", {}),
        run.config.get("stars", {}),
    ):
        if key in source and source[key] is not None:
            try:
                return float(source[key])
            except (TypeError, ValueError):
                return math.nan
    return math.nan


# --- the measurements: each a function of the RunContext returning a dict of scalars ---------


def run_summary(ctx, values):
    """Model times, output count, the time of the end-of-run quantities."""
    v = {
        "t_ge": ctx.t_ge,
        "t_ff": ctx.t_ff,
        "t_exp": ctx.t_exp,
        "t_end": ctx.t_last,
        "n_outputs": len(ctx.times),
        "sigma_max_dim": ctx.sigma_max_dim,
    }
    table_end = getattr(ctx.background.law, "table_end", None)  # a tabulated law
    if table_end is not None:
        v["gas_table_end_myr"] = float(table_end)
        if table_end < ctx.t_last:
            ctx.notes.append(
                f"the gas table ends at {table_end:g} Myr; after it the background follows "
                f"{ctx.background.law.after_description}"
            )
    if ctx.t_stop < PAPER_T_STOP_MYR - 1e-9:
        ctx.notes.append(
            f"end-of-run quantities at t_stop = {ctx.t_stop:g} Myr (the run's configured end), "
            f"not at the paper's {PAPER_T_STOP_MYR:g} Myr"
        )
    return v


def at_gas_expulsion(ctx, values):
    """R_h, sigma_1D, t_cross, t_exp / t_cross and the LSF at t_ge."""
    keys = (
        "t_ge_output_myr",
        "R_h_ge_pc",
        "sigma_1d_ge_kms",
        "t_cross_ge",
        "t_exp_over_tcross",
        "M_gas_in_Rh_ge",
        "M_star_in_Rh_ge",
        "lsf",
    )
    v = dict.fromkeys(keys, math.nan)
    i = ctx.output_at(ctx.t_ge, "t_cross, t_exp/t_cross and LSF at t_ge", "t_ge")
    if i is None:
        return v
    p = ctx.per_output[i]
    t = float(ctx.times[i])
    v["t_ge_output_myr"] = t
    v["R_h_ge_pc"] = p["R_h_pc"]
    v["sigma_1d_ge_kms"] = p["sigma_1d_kms"]
    if not (p["sigma_1d_kms"] > 0 and math.isfinite(p["R_h_pc"])):
        ctx.not_measured(
            "t_cross and LSF at t_ge", f"fewer than {MIN_STARS} stars at t = {t:g} Myr"
        )
        return v
    v["t_cross_ge"] = measure.crossing_time(p["R_h_pc"], p["sigma_1d_kms"])
    v["t_exp_over_tcross"] = ctx.t_exp / v["t_cross_ge"]
    m_gas = float(ctx.background.enclosed_mass(p["R_h_pc"], t))
    v["M_gas_in_Rh_ge"] = m_gas
    v["M_star_in_Rh_ge"] = p["M_inside"]
    v["lsf"] = measure.local_stellar_fraction(p["M_inside"], m_gas)
    return v


def before_expansion(ctx, values):
    """sigma_max (1-D and 3-D) and n_max over the outputs with t <= t_ge."""
    v = {"sigma_max_1d_kms": math.nan, "sigma_max_3d_kms": math.nan, "n_max_pc3": math.nan}
    if ctx.output_at(ctx.t_ge, "sigma_max and n_max (t <= t_ge)", "t_ge") is None:
        return v
    before = ctx.times <= ctx.t_ge + 1e-9
    sig = ctx.series["sigma_1d_kms"][before]
    dens = ctx.series["n_pc3"][before]
    if not np.isfinite(sig).any():
        ctx.not_measured(
            "sigma_max and n_max", f"no output up to t_ge has {MIN_STARS} or more stars"
        )
        return v
    v["sigma_max_1d_kms"] = float(np.nanmax(sig))
    v["sigma_max_3d_kms"] = measure.sigma_3d_from_1d(v["sigma_max_1d_kms"])
    v["n_max_pc3"] = float(np.nanmax(dens))
    return v


def normalisations(ctx, values):
    """sigma_*, n_* (gas and stellar R_pl) and the ratios of the maxima to them.

    The gas R_pl at t0 is the profile's Plummer-equivalent radius (the scale radius
    itself for the Plummer sphere: docs/method.md section 2.1.2).
    """
    m0 = float(ctx.background.mass(0.0))
    r0 = float(ctx.background.scale_radius(0.0))
    r_eq = float(ctx.background.profile.plummer_equivalent_radius(r0))
    eta_sigma, eta_r = ctx.param("eta_sigma"), ctx.param("eta_r")
    # N_*,final: the stars at the last output (a run's model N_star may be its source's)
    n_final = float(ctx.series["n_stars"][-1])
    r_pl_star = ctx.param("R_pl_star")
    if not math.isfinite(r_pl_star):
        r_pl_star = eta_r * r0
    sigma_star = measure.sigma_star(eta_sigma, m0, r_eq) if m0 > 0 else math.nan
    if not math.isfinite(sigma_star):
        ctx.not_measured("sigma_*", "the run has no gas at t0 or no eta_sigma")
    v = {
        "N_final": int(n_final),
        "R_pl_star": r_pl_star,
        "sigma_star_1d_kms": sigma_star,
        "n_star_pc3": measure.n_star(n_final, r_eq),
        "n_star_stellar_pc3": measure.n_star(n_final, r_pl_star),
    }
    n_max = values["n_max_pc3"]
    v["sigma_max_over_sigma_star"] = _sigma_max(ctx, values) / sigma_star
    v["n_max_over_n_star"] = n_max / v["n_star_pc3"]
    v["n_max_over_n_star_stellar"] = n_max / v["n_star_stellar_pc3"]
    return v


def expansion_rate(ctx, values):
    """dR_h/dt over the window (default t_ge + t_exp to t_stop) and its ratio to sigma_max."""
    window = ctx.drdt_window
    if window is None:
        window = measure.default_drdt_window(ctx.t_ge, ctx.t_exp, t_stop=ctx.t_stop)
    t0, t1 = (float(x) for x in window)
    v = {"drdt_kms": math.nan, "drdt_window_myr": [t0, t1]}
    label = f"the dR_h/dt window {t0:g}-{t1:g} Myr"
    if not (math.isfinite(t0) and math.isfinite(t1)):
        ctx.not_measured("dR_h/dt", f"{label} is undefined (no t_ge or t_exp in the model)")
    elif t1 <= t0:
        ctx.not_measured("dR_h/dt", f"{label} is empty or reversed")
    elif t1 > ctx.t_last + 1e-9:
        ctx.not_measured(
            "dR_h/dt", f"{label} ends past the run's last output at {ctx.t_last:g} Myr"
        )
    else:
        slope, n_used = measure.expansion_rate(ctx.times, ctx.series["R_h_pc"], (t0, t1))
        if n_used < MIN_DRDT_OUTPUTS:
            ctx.not_measured(
                "dR_h/dt", f"{label} holds {n_used} measured outputs, fewer than "
                f"{MIN_DRDT_OUTPUTS}"
            )  # fmt: skip
        else:
            v["drdt_kms"] = slope
    v["drdt_over_sigma_max"] = v["drdt_kms"] / _sigma_max(ctx, values)
    return v


def bound_fraction(ctx, values):
    """Bound mass and number fractions at t_ge + 2 t_ff, gas potential included."""
    v = {
        "bound_fraction": math.nan,
        "bound_number_fraction": math.nan,
        "bound_converged": None,
        "bound_time_myr": math.nan,
    }
    i = ctx.output_at(ctx.t_ge + 2.0 * ctx.t_ff, "bound fraction", "t_ge + 2 t_ff")
    if i is None:
        return v
    t = float(ctx.times[i])
    v["bound_time_myr"] = t
    pos, vel, mass = ctx.stars(i)
    if len(mass) == 0:
        ctx.not_measured("bound fraction", f"no stars at t = {t:g} Myr")
        return v
    res = measure.bound_fraction(
        pos,
        vel,
        mass,
        gas_potential=lambda x: ctx.background.potential(x, t),
        softening=ctx.softening,
    )
    v["bound_fraction"] = res.mass_fraction
    v["bound_number_fraction"] = res.number_fraction
    v["bound_converged"] = bool(res.converged)
    if not res.converged:
        ctx.notes.append(
            f"the bound-set iteration at {t:g} Myr did not converge in {res.iterations} "
            "iterations: bound_fraction is its last iterate"
        )
    return v


def end_of_run(ctx, values):
    """The expansion diagnostics and R_h at t_stop."""
    v = dict.fromkeys(("t_stop_myr", *END_KEYS, "R_h_end_pc"), math.nan)
    i = ctx.output_at(ctx.t_stop, "the end-of-run diagnostics (v_R, kappa R_h, ...)", "t_stop")
    if i is None:
        return v
    p = ctx.per_output[i]
    v["t_stop_myr"] = float(ctx.times[i])
    for key in END_KEYS:
        v[key] = p[key]
    v["R_h_end_pc"] = p["R_h_pc"]
    return v


def binaries_at_end(ctx, values):
    """Bound pairs and hard binaries at t_stop (dcaf_sim.measure.binaries)."""
    from dcaf_sim.measure import binaries

    keys = ("bound_pairs", "hard_binaries", "kT_end", "hard_binary_a_min_au")
    matches = np.flatnonzero(ctx.times == values.get("t_stop_myr", math.nan))
    if not matches.size or not math.isfinite(ctx.per_output[matches[0]]["R_h_pc"]):
        return dict.fromkeys(keys, math.nan)
    i, p = int(matches[0]), ctx.per_output[int(matches[0])]
    s = ctx.run.snapshot(i)
    return binaries.cluster_binaries(
        np.asarray(s["mass"], float),
        np.asarray(s["position"], float).reshape(-1, 3),
        np.asarray(s["velocity"], float).reshape(-1, 3),
        center=p["center"],
        r_h=p["R_h_pc"],
        softening=ctx.softening,
    )


def _softening(run):
    """The softening (pc) the run's stars were integrated with.

    What the integrator reported (``integrator_parameters``), else the config's
    (files that omit it took their integrator's default:
    :func:`dcaf_sim.run.resume.upgrade_stored_config`), else 0.
    """
    from dcaf_sim.run.resume import upgrade_stored_config

    used = getattr(run, "integrator_parameters", None)
    if used is None:
        used = getattr(run, "attrs", {}).get("integrator_parameters") or {}
        used = used if isinstance(used, dict) else json.loads(used)
    if used.get("softening_pc") is not None:
        return float(used["softening_pc"])
    value = upgrade_stored_config(run.config).get("run", {}).get("softening")
    return float(value) if value is not None else 0.0


def energy(ctx, values):
    """The largest relative energy error over the run."""
    err = np.asarray(getattr(ctx.run, "energy", {}).get("total_error", []), float)
    return {"energy_error_max": float(np.nanmax(np.abs(err))) if err.size else math.nan}


#: The measurements in the order they are taken: functions ``f(ctx, values)`` of the
#: :class:`RunContext` and the values taken so far, each returning a dict of new values.
#: A new measurement is one more entry here, with its columns in :data:`COLUMNS`.
MEASUREMENTS = (
    run_summary,
    at_gas_expulsion,
    before_expansion,
    normalisations,
    expansion_rate,
    bound_fraction,
    end_of_run,
    binaries_at_end,
    energy,
)


def _sigma_max(ctx, values):
    """The sigma_max of the paper's ratios: 3-D unless ``ctx.sigma_max_dim`` says 1d."""
    return values[f"sigma_max_{ctx.sigma_max_dim}_kms"]


def analyze_run(
    run,
    *,
    drdt_window=None,
    los=2,
    k=6,
    t_stop=PAPER_T_STOP_MYR,
    sigma_max_dim=DEFAULT_SIGMA_MAX_DIM,
    local_n=6,
):
    """Measure a run (docs/method.md section 2.5); the module docstring has every definition.

    Parameters
    ----------
    run : path or dcaf_sim.run.runfile.RunData
    drdt_window : (t_start, t_stop) in Myr, optional
        dR_h/dt fit window; default (t_ge + t_exp, t_stop).
    los : int
        Observer's line-of-sight axis for the projected diagnostics.
    k : int
        Neighbour number of the density centre.
    t_stop : float
        Latest time of the end-of-run quantities, Myr (the paper's 25 Myr); a run
        configured to end earlier is measured at its configured end.
    sigma_max_dim : {"3d", "1d"}
        Dimension of sigma_max in sigma_max / sigma_* and dR_h/dt / sigma_max.
    local_n : int
        Neighbour number of the local densities (docs/method.md section 2.6).

    Returns
    -------
    RunAnalysis
    """
    if sigma_max_dim not in SIGMA_MAX_DIMS:
        raise ValueError(f"sigma_max_dim must be one of {SIGMA_MAX_DIMS}, got {sigma_max_dim!r}")
    if not (t_stop > 0 and math.isfinite(t_stop)):
        raise ValueError(f"t_stop must be a positive time in Myr, got {t_stop!r}")
    if not hasattr(run, "snapshot"):
        from dcaf_sim.run.runfile import read_run

        run = read_run(run)
    times = np.asarray(run.times, dtype=float)
    if len(times) == 0:
        raise ValueError(f"run file {getattr(run, 'path', '?')} has no outputs to analyse")
    softening = _softening(run)
    configured_end = run.config.get("run", {}).get("t_end")
    configured_end = float(configured_end) if configured_end is not None else float(times[-1])

    per = []
    for i in range(len(times)):
        s = run.snapshot(i)
        pos = np.asarray(s["position"], float).reshape(-1, 3)
        vel = np.asarray(s["velocity"], float).reshape(-1, 3)
        mass = np.asarray(s["mass"], float)
        per.append(measure_snapshot(pos, vel, mass, los=los, k=k, local_n=local_n))
    series = {"times_myr": times}
    t_ff = _param(run, "t_ff")
    if math.isfinite(t_ff):
        series["times_tff"] = times / t_ff
    for name in SERIES:
        series[name] = np.array([p[name] for p in per], dtype=float)

    background = run.background
    t_exp = _param(run, "t_exp")
    continuation = getattr(background.law, "continuation", None)  # a tabulated law's
    if not math.isfinite(t_exp) and continuation is not None:
        t_exp = float(continuation.t_exp)  # a tabulated run's fitted t_exp
    ctx = RunContext(
        run=run,
        times=times,
        per_output=per,
        series=series,
        background=background,
        t_ge=_param(run, "t_ge"),
        t_ff=t_ff,
        t_exp=t_exp,
        softening=softening,
        t_stop=min(float(t_stop), configured_end),
        sigma_max_dim=sigma_max_dim,
        drdt_window=None if drdt_window is None else tuple(drdt_window),
    )
    v = {"los_axis": int(los)}
    for take in MEASUREMENTS:
        v.update(take(ctx, v))
    v["notes"] = list(ctx.notes)
    v = {key: (float(x) if isinstance(x, np.floating) else x) for key, x in v.items()}
    return RunAnalysis(values=v, series=series)
