"""Plummer fits of the gas evolution, pure numpy.

docs/method.md sections 1.3 and 1.4 (the paper's Appendices A and B).

Three steps, each a plain function of arrays:

1. :func:`fit_onset_radius`: R_pl0 from the *shape* of the onset enclosed-mass
   profile M(<r_i, t0) = A g(r_i; R_pl0). For a trial R the best amplitude A is
   analytic; the residual is the plain M_i - A g_i (``onset_residual="absolute"``;
   "relative" divides by M_i so every shell counts alike). On Plummer samples of
   4e4 and 1e5 particles with the default shells the absolute residual gives
   half the scatter of the relative one in R_pl0 (0.5% against 0.9% rms at 4e4),
   because the inner shells' masses are the noisiest in relative terms. A is only
   a by-product: the mass scale is M0 of step 3.
2. :func:`fit_retention_snapshot`: at each snapshot, F_model,i = S h_i(R) with
   h_i = g(r_i; R) / g(r_i; R_pl0). For a trial R the best S is the linear
   least-squares value sum(w F h) / sum(w h^2); a bounded 1-D minimisation in
   ln R (a coarse grid, then ``scipy.optimize.minimize_scalar(method="bounded")``
   around the best grid point) gives R_pl(t). At t0, F = 1 so R = R_pl0, S = 1.
   Weights: inverse Poisson variances by default (``weighting="poisson"``).
   Limitation (inherent in the method): once the gas has expanded so far that
   every r_i << R_pl, g(r_i; R) ~ (r_i / R)^3 and only S R^-3 is constrained;
   R_pl and S then scatter together (beyond R_pl ~ 3 R_pl0, typically 3% and up
   to 10% with 5e4 particles), while the retention they reconstruct stays accurate.
3. :func:`fit_global_mass`: M0 by linear least squares of M0 S(t) g(r_i; R_pl(t))
   against the measured enclosed masses, all shells and snapshots together.

:func:`fit_two_phase` then fits the analytic two-phase model of docs/method.md section 1.4
(:class:`dcaf_extract.models.gasmodel.TwoPhaseGasModel`): R_pl0 and M0 from the steps
above, t_ge and F_ret,max from the peak of the measured retention at the
calibration shell f_cal, R_pl(t_ge) and tau_col from those (inside the model),
and t_exp by a bounded scalar minimisation of the post-peak retention residual
over all shells. Units: pc, Msun, Myr.

The fits measure Plummer parameters: steps 1-3 and the model :func:`fit_two_phase`
returns are those of the Plummer sphere (:mod:`dcaf_extract.models.plummer`), whatever
profile a run later gives the gas. :func:`model_retention` evaluates any model on its
own profile (docs/method.md section 2.1.2).
"""

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from dcaf_extract.fits.quality import Quality
from dcaf_extract.models import plummer
from dcaf_extract.models.gasmodel import DEFAULT_F_CAL, TwoPhaseGasModel

__all__ = [
    "DEFAULT_ONSET_RESIDUAL",
    "DEFAULT_RADIUS_RANGE",
    "DEFAULT_TEXP_RANGE",
    "DEFAULT_WEIGHTING",
    "fit_onset_radius",
    "best_scale",
    "fit_retention_snapshot",
    "fit_retention_series",
    "fit_global_mass",
    "reconstructed_retention",
    "model_retention",
    "TwoPhaseFit",
    "fit_two_phase",
]

#: Residual of the onset shape fit: "absolute" (M_i - A g_i) or "relative".
DEFAULT_ONSET_RESIDUAL = "absolute"
#: Weighting of the per-snapshot retention fit: "poisson" or "uniform".
DEFAULT_WEIGHTING = "poisson"
#: Floor on the model retention in the Poisson weights (keeps them finite).
_F_FLOOR = 1e-6
#: Search range of the per-snapshot Plummer radius, as factors (low, high) of R_pl0.
DEFAULT_RADIUS_RANGE = (1e-2, 1e2)
#: Search range of t_exp, as factors (low, high) of the post-peak time span.
DEFAULT_TEXP_RANGE = (1e-3, 1e3)
#: Points of the coarse logarithmic grid scanned before each bounded refinement.
_N_GRID = 61


def _minimise_log(fun, lo, hi, *, n_grid=_N_GRID, xatol=1e-10, grid_fun=None):
    """Minimise ``fun(x)`` for x in [lo, hi] (> 0): log grid scan, then bounded Brent.

    ``grid_fun(x_array)``, if given, is ``fun`` evaluated on the whole grid at once
    (the same values, without a Python call per grid point).
    """
    grid = np.linspace(np.log(lo), np.log(hi), n_grid)
    if grid_fun is None:
        values = np.array([fun(np.exp(u)) for u in grid])
    else:
        values = np.asarray(grid_fun(np.exp(grid)), dtype=float)
    j = int(np.nanargmin(values))
    a, b = grid[max(j - 1, 0)], grid[min(j + 1, n_grid - 1)]
    res = minimize_scalar(
        lambda u: fun(np.exp(u)), bounds=(a, b), method="bounded", options={"xatol": xatol}
    )
    u = res.x if res.fun <= values[j] else grid[j]
    return float(np.exp(u))


def best_scale(y, h, weights=None):
    """The S minimising sum w (y - S h)^2: sum(w y h) / sum(w h^2)."""
    y = np.asarray(y, dtype=float)
    h = np.asarray(h, dtype=float)
    w = np.ones_like(y) if weights is None else np.asarray(weights, dtype=float)
    den = np.sum(w * h * h)
    return float(np.sum(w * y * h) / den) if den > 0 else 0.0


def fit_onset_radius(
    radii, enclosed, *, onset_residual=DEFAULT_ONSET_RESIDUAL, radius_bounds=None
):
    """R_pl0 (pc) and amplitude A (Msun) from the shape of M(<r_i, t0) = A g(r_i; R_pl0).

    Parameters
    ----------
    radii : (m,) float
        The fixed shell radii r_i, pc (m >= 2).
    enclosed : (m,) float
        Measured gas mass inside each r_i at t0, Msun.
    onset_residual : {"relative", "absolute"}
        Residual M_i - A g_i (default) or (M_i - A g_i) / M_i.
    radius_bounds : (float, float) or None
        Search range in pc; default (1e-2, 1e2) times the median of ``radii``.

    Returns
    -------
    (R_pl0, A)
    """
    radii = np.asarray(radii, dtype=float)
    enclosed = np.asarray(enclosed, dtype=float)
    if len(radii) < 2:
        raise ValueError("the onset Plummer fit needs at least two shells (fractions)")
    if np.any(enclosed <= 0):
        raise ValueError("the onset Plummer fit needs positive enclosed masses in every shell")
    if onset_residual == "relative":
        w = 1.0 / enclosed**2
    elif onset_residual == "absolute":
        w = np.ones_like(enclosed)
    else:
        raise ValueError(
            f"onset_residual must be 'relative' or 'absolute', got {onset_residual!r}"
        )
    if radius_bounds is None:
        med = float(np.median(radii))
        radius_bounds = (DEFAULT_RADIUS_RANGE[0] * med, DEFAULT_RADIUS_RANGE[1] * med)

    def cost(a):
        g = plummer.enclosed_fraction(radii, a)
        amp = best_scale(enclosed, g, w)
        return float(np.sum(w * (enclosed - amp * g) ** 2))

    r_pl0 = _minimise_log(cost, *radius_bounds)
    amp = best_scale(enclosed, plummer.enclosed_fraction(radii, r_pl0), w)
    return r_pl0, amp


def _shape_ratio(radii, r_pl, r_pl0):
    return plummer.enclosed_fraction(radii, r_pl) / plummer.enclosed_fraction(radii, r_pl0)


def fit_retention_snapshot(
    radii,
    f_ret,
    r_pl0,
    *,
    weighting=DEFAULT_WEIGHTING,
    enclosed_t0=None,
    weights=None,
    radius_range=DEFAULT_RADIUS_RANGE,
    iterations=2,
):
    """Plummer radius R_pl (pc) and mass factor S = M_pl / M0 of one snapshot.

    Minimises sum_i w_i (F_i - S g(r_i; R) / g(r_i; R_pl0))^2 over S (analytic)
    and R (bounded, ``radius_range`` times R_pl0).

    Parameters
    ----------
    radii : (m,) float
        Fixed shell radii r_i, pc.
    f_ret : (m,) float
        Measured retention F_ret(f_i, t).
    r_pl0 : float
        Onset Plummer radius, pc.
    weighting : {"poisson", "uniform"}
        "poisson" (default): w_i = M(<r_i, t0) / F_model,i, the inverse Poisson
        variance of F_i for elements of equal mass, with F_model from the
        previous iteration (a uniform fit first, then ``iterations`` reweighted
        fits; model-based weights avoid the bias of weighting by the data).
        It halves the scatter of R_pl during the collapse on sampled Plummer
        clouds. "uniform": the paper's plain least squares (or ``weights``).
    enclosed_t0 : (m,) float
        Onset enclosed masses M(<r_i, t0), Msun; needed for "poisson".
    weights : (m,) float or None
        Explicit weights for "uniform".
    radius_range : (float, float)
        Factors of R_pl0 bounding the search.
    iterations : int
        Reweighting iterations for "poisson".

    Returns
    -------
    (R_pl, S)
    """
    radii = np.asarray(radii, dtype=float)
    f_ret = np.asarray(f_ret, dtype=float)
    if np.all(f_ret <= 0):
        raise ValueError("no gas left inside any retention shell: the Plummer fit is undefined")
    if weighting not in ("poisson", "uniform"):
        raise ValueError(f"weighting must be 'poisson' or 'uniform', got {weighting!r}")
    if weighting == "poisson" and enclosed_t0 is None:
        raise ValueError("weighting='poisson' needs enclosed_t0 (the onset enclosed masses)")

    def fit(w):
        def cost(a):
            h = _shape_ratio(radii, a, r_pl0)
            s = best_scale(f_ret, h, w)
            return float(np.sum((1.0 if w is None else w) * (f_ret - s * h) ** 2))

        def grid_cost(a):  # cost() of every trial radius at once: rows of (n_grid, m)
            h = _shape_ratio(radii[None, :], a[:, None], r_pl0)
            ww = np.ones_like(f_ret) if w is None else np.asarray(w, dtype=float)
            den = np.sum(ww * h * h, axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                s = np.where(den > 0, np.sum(ww * f_ret * h, axis=1) / den, 0.0)
            return np.sum((1.0 if w is None else w) * (f_ret - s[:, None] * h) ** 2, axis=1)

        a = _minimise_log(
            cost, radius_range[0] * r_pl0, radius_range[1] * r_pl0, grid_fun=grid_cost
        )
        return a, best_scale(f_ret, _shape_ratio(radii, a, r_pl0), w)

    r_pl, s = fit(weights if weighting == "uniform" else None)
    if weighting == "poisson":
        m0 = np.asarray(enclosed_t0, dtype=float)
        for _ in range(int(iterations)):
            f_model = s * _shape_ratio(radii, r_pl, r_pl0)
            w = m0 / np.maximum(f_model, _F_FLOOR)
            r_pl, s = fit(w / np.max(w))
    return r_pl, s


def fit_retention_series(radii, f_ret, r_pl0, **options):
    """:func:`fit_retention_snapshot` over a (n_t, m) retention array; returns (R_pl, S) arrays."""
    f_ret = np.atleast_2d(np.asarray(f_ret, dtype=float))
    out = np.array([fit_retention_snapshot(radii, row, r_pl0, **options) for row in f_ret])
    return out[:, 0], out[:, 1]


def fit_global_mass(radii, enclosed, scale, r_pl, *, weights=None):
    """M0 (Msun): least squares of M0 S(t) g(r_i; R_pl(t)) against ``enclosed`` (n_t, m)."""
    radii = np.asarray(radii, dtype=float)
    enclosed = np.atleast_2d(np.asarray(enclosed, dtype=float))
    g = plummer.enclosed_fraction(radii[None, :], np.asarray(r_pl, dtype=float)[:, None])
    h = np.asarray(scale, dtype=float)[:, None] * g
    return best_scale(enclosed.ravel(), h.ravel(), None if weights is None else np.ravel(weights))


def reconstructed_retention(radii, scale, r_pl, r_pl0):
    """F_ret reconstructed from the per-snapshot fits, (n_t, m): S g(r_i; R_pl) / g(r_i; R_pl0)."""
    radii = np.asarray(radii, dtype=float)
    r_pl = np.asarray(r_pl, dtype=float)
    return np.asarray(scale, dtype=float)[:, None] * _shape_ratio(
        radii[None, :], r_pl[:, None], r_pl0
    )


def model_retention(model, t, radii):
    """Retention of a :class:`TwoPhaseGasModel` inside fixed radii (n_t, m).

    M_pl(t)/M0 g(r_i; R_pl(t)) / g(r_i; R_pl0) with g the enclosed fraction of the
    model's profile (``model.profile``), evaluated at the measured radii (for an exact
    cloud of that profile this equals ``model.retention(t, f_i)``).
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    radii = np.asarray(radii, dtype=float)
    s = np.asarray(model.mass(t)) / model.M0
    g = model.profile.enclosed_fraction
    r_t = np.asarray(model.scale_radius(t))[:, None]
    return s[:, None] * (g(radii[None, :], r_t) / g(radii[None, :], model.R_pl0))


@dataclass(frozen=True)
class TwoPhaseFit:
    """Result of :func:`fit_two_phase`.

    Attributes
    ----------
    model : TwoPhaseGasModel or None
        The fitted model (its t0 is the ``t0`` given to the fit); its ``t_exp`` is
        infinite where no snapshot follows the peak (the model then holds R_pl(t_ge)
        after t_ge). None where no Plummer sphere of mass M0 holds f_cal F_ret,max
        inside r_cal (R_pl(t_ge) undefined).
    peak_index : int
        Index of the snapshot at the retention peak (t_ge).
    t_exp_residual : float
        Root-mean-square post-peak retention residual at the best t_exp (NaN without a
        post-peak snapshot).
    collapse_residual : float
        Root-mean-square retention residual of the model up to t_ge (all shells; NaN
        without a model).
    parameters : dict
        F_ret_max, t_ge, t_exp, tau_col, R_pl_ge as the benchmark reports them: NaN
        where the data cannot give them.
    quality : Quality
        The flags and notes of those parameters (:mod:`dcaf_extract.fits.quality`).
    """

    model: TwoPhaseGasModel | None
    peak_index: int
    t_exp_residual: float
    collapse_residual: float = np.nan
    parameters: dict = field(default_factory=dict)
    quality: Quality = field(default_factory=Quality)


def _rms(resid):
    resid = np.asarray(resid, dtype=float)
    return float(np.sqrt(np.mean(resid**2))) if resid.size else np.nan


def fit_two_phase(
    times,
    radii,
    f_ret,
    calibration_retention,
    *,
    r_pl0,
    m0,
    t0=0.0,
    f_cal=DEFAULT_F_CAL,
    Mdot=0.0,
    t_exp_range=DEFAULT_TEXP_RANGE,
):
    """Fit the two-phase gas model of docs/method.md section 1.4.

    What the data cannot give is NaN and flagged, never an error (docs/method.md
    section 1.9): without a snapshot after the retention peak t_exp is NaN and t_ge,
    F_ret,max are lower limits; a peak at t0 is an upper limit on t_ge; where
    f_cal F_ret,max >= 1 no Plummer sphere of mass M0 fits the peak and R_pl(t_ge),
    tau_col and t_exp are NaN; a t_exp shorter than the snapshot spacing after the
    peak is flagged ``unresolved``, one at the end of the search range ``bound``.

    Parameters
    ----------
    times : (n_t,) float
        Snapshot times, Myr, ascending, all >= ``t0``.
    radii : (m,) float
        Fixed retention radii r_i, pc.
    f_ret : (n_t, m) float
        Measured retention in those shells.
    calibration_retention : (n_t,) float
        Measured retention at the calibration shell (the t0 radius of f_cal).
    r_pl0, m0 : float
        Onset Plummer radius (pc) and mass (Msun) from the onset and global fits.
    t0 : float
        Onset time on the clock of ``times``, Myr.
    f_cal : float
        Calibration shell fraction (default 0.1).
    Mdot : float
        Collapse-phase gas mass rate, Msun/Myr (default 0).
    t_exp_range : (float, float)
        Search range of t_exp as factors of the post-peak time span.

    Returns
    -------
    TwoPhaseFit

    Raises
    ------
    ValueError
        If the arrays do not have one row per snapshot or a time precedes ``t0``
        (a caller's error, not the data's).
    """
    times = np.asarray(times, dtype=float)
    f_ret = np.atleast_2d(np.asarray(f_ret, dtype=float))
    cal = np.asarray(calibration_retention, dtype=float)
    if len(times) != len(cal) or len(times) != len(f_ret):
        raise ValueError("times, f_ret and calibration_retention must have one row per snapshot")
    if np.any(times < t0 - 1e-12):
        raise ValueError("fit_two_phase takes snapshots at or after t0 only")
    quality = Quality()
    i_peak = int(np.nanargmax(np.where(np.isfinite(cal), cal, -np.inf)))
    t_ge = float(times[i_peak])
    # at t0 the retention is 1 by definition: a peak there means no contraction phase
    f_ret_max = 1.0 if t_ge <= t0 else float(max(cal[i_peak], 1.0))
    after = times > t_ge
    params = {"F_ret_max": f_ret_max, "t_ge": t_ge, "t_exp": np.nan}
    if t_ge <= t0 and np.any(after):
        quality.mark(
            "t_ge",
            "bound",
            "the calibration retention is highest at t0 (the first snapshot with a star): "
            "no collapse phase is seen, and the peak may have come before t0",
        )
    if not np.any(after):
        where = "at the last snapshot" if len(times) > 1 else "at the only snapshot"
        quality.mark(
            "t_exp",
            "unconstrained",
            f"no snapshot after the retention peak (t = {t_ge - t0:.4g} Myr since t0, {where}): "
            "gas expulsion is not seen",
        )
        if len(times) > 1:
            for p in ("t_ge", "F_ret_max"):
                quality.mark(
                    p,
                    "bound",
                    "the calibration retention is still highest at the last snapshot: a "
                    "lower limit (the peak comes later)",
                )
    if not 0.0 < f_cal * f_ret_max < 1.0:
        quality.mark(
            "R_pl_ge",
            "unphysical",
            f"F_ret_max = {f_ret_max:.4g} at f_cal = {f_cal:g}: more gas inside r_cal than a "
            f"Plummer sphere of mass M0 = {m0:.4g} Msun can hold there (f_cal F_ret_max >= 1); "
            "R_pl(t_ge), tau_col and t_exp are not fitted",
        )
        for p in ("tau_col", "t_exp"):
            quality.mark(p, "unconstrained", "needs R_pl(t_ge), which the peak does not give")
        params.update(tau_col=np.nan, R_pl_ge=np.nan)
        return TwoPhaseFit(
            model=None,
            peak_index=i_peak,
            t_exp_residual=np.nan,
            parameters=params,
            quality=quality,
        )

    def make(t_exp):
        return TwoPhaseGasModel(
            M0=m0,
            R_pl0=r_pl0,
            t_ge=t_ge,
            F_ret_max=f_ret_max,
            t_exp=t_exp,
            t0=t0,
            f_cal=f_cal,
            Mdot=Mdot,
        )

    def cost(t_exp):
        with np.errstate(over="ignore"):  # tiny trial t_exp: R_pl -> inf, g -> 0 is right
            resid = model_retention(make(t_exp), times[after], radii) - f_ret[after]
        return float(np.mean(resid**2))

    t_exp_residual = np.nan
    if np.any(after):
        span = float(times[after][-1] - t_ge)
        lo, hi = t_exp_range[0] * span, t_exp_range[1] * span
        t_exp = _minimise_log(cost, lo, hi)
        t_exp_residual = np.sqrt(cost(t_exp))
        params["t_exp"] = t_exp
        spacing = float(np.median(np.diff(times[i_peak:])))
        if t_exp >= hi * (1 - 1e-6):
            quality.mark(
                "t_exp",
                "bound",
                f"at the upper end of its search range ({hi:.4g} Myr): the retention hardly "
                "falls after the peak, t_exp is longer than the series can measure",
            )
        elif t_exp < spacing:
            quality.mark(
                "t_exp",
                "unresolved",
                f"t_exp = {t_exp:.3g} Myr is shorter than the snapshot spacing after the peak "
                f"({spacing:.3g} Myr): the expulsion is faster than the series resolves "
                "(an upper limit)",
            )
        model = make(t_exp)
    else:
        model = make(np.inf)
    up_to = ~after
    collapse = _rms(model_retention(model, times[up_to], radii) - f_ret[up_to])
    params.update(tau_col=model.tau_col, R_pl_ge=model.R_pl_ge)
    return TwoPhaseFit(
        model=model,
        peak_index=i_peak,
        t_exp_residual=float(t_exp_residual),
        collapse_residual=collapse,
        parameters=params,
        quality=quality,
    )
