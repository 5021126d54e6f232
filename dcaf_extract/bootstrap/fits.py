"""Batched fits of the bootstrap (docs/method.md sections 1.3-1.5, 1.7.7), pure numpy.

The point fits of :mod:`dcaf_extract.fits.gasfit` and :mod:`dcaf_extract.fits.births`, carried out
on every resample at once. They are the same estimators step for step: the same search
ranges, logarithmic grids, weights and order of the peak search, and the same minimiser
and root finder: :func:`brent_bounded_batch` is scipy's bounded Brent minimisation
(``minimize_scalar(method="bounded")``, which the point fits use) and
:func:`brentq_batch` scipy's ``brentq``, each run on all rows at once with the
arithmetic in the same order. A resample that draws the data themselves (every snapshot
once, every gas bin at its own mass, every star once) therefore gives back the point
estimates to the last bits (``tests/extract/analysis/test_bootstrap_honest.py``). A
resample that draws a snapshot or a star k times weighs it by k: the fit is the point
fit of the resampled series, in which the copies stand next to each other.

What a point fit cannot give on a resample is NaN here (the two-phase fit returns why:
no snapshot after the peak, f_cal F_ret,max >= 1; docs/method.md section 1.7.7).
Units: pc, Msun, km/s, Myr.
"""

import math

import numpy as np

from dcaf_extract.fits.gasfit import _F_FLOOR, _N_GRID, DEFAULT_RADIUS_RANGE, DEFAULT_TEXP_RANGE
from dcaf_extract.models import plummer

__all__ = [
    "brent_bounded_batch",
    "brentq_batch",
    "minimise_log_batch",
    "expanded_groups",
    "fit_onset_radius_batch",
    "fit_retention_batch",
    "fit_two_phase_batch",
    "fit_plummer_radius_weighted",
    "fit_dispersion_weighted",
]

#: scipy's constants of the bounded Brent minimisation
_SQRT_EPS = math.sqrt(2.2e-16)
_GOLDEN_MEAN = 0.5 * (3.0 - math.sqrt(5.0))
#: Search range of the dispersion exponent p = (2 - kappa_sigma) / 2 (as births.py).
_EXPONENT_RANGE = (-3.0, 3.0)
#: Numbers in a block of resampled velocities (resamples x stars x 3) at a time.
_CHUNK = 1 << 20


def brent_bounded_batch(fun, lo, hi, *, xatol=1e-5, maxiter=500):
    """Minimise P one-dimensional functions on [lo, hi] at once by scipy's bounded Brent.

    Each row takes the steps ``scipy.optimize.minimize_scalar(method="bounded")`` takes
    (golden-section and parabolic steps, tolerance sqrt(2.2e-16) |x| + xatol / 3) and
    stops where it stops, with the same arithmetic, so a row gives scipy's answer to the
    last bit.

    Parameters
    ----------
    fun : callable
        Maps (P,) trial points to (P,) values (NaN compares as scipy's NaN does).
    lo, hi : (P,) float
        The bounds of each row.
    xatol : float
        Absolute tolerance in x.
    maxiter : int
        Function evaluations at most (scipy's ``maxiter``).

    Returns
    -------
    (x, f) : (P,) arrays, each row's best point and its value.
    """
    a = np.array(lo, dtype=float)
    b = np.array(hi, dtype=float)
    with np.errstate(all="ignore"):
        fulc = a + _GOLDEN_MEAN * (b - a)
        nfc, xf = fulc.copy(), fulc.copy()
        rat = np.zeros_like(a)
        e = np.zeros_like(a)
        fx = np.array(fun(xf), dtype=float)
        ffulc, fnfc = fx.copy(), fx.copy()
        xm = 0.5 * (a + b)
        tol1 = _SQRT_EPS * np.abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        active = np.abs(xf - xm) > (tol2 - 0.5 * (b - a))
        num = 1
        while np.any(active):
            # a parabola through the three best points, where scipy would try one
            parabolic = np.abs(e) > tol1
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            p = np.where(q > 0.0, -p, p)
            q = np.abs(q)
            accept = (
                parabolic
                & (np.abs(p) < np.abs(0.5 * q * e))
                & (p > q * (a - xf))
                & (p < q * (b - xf))
            )
            rat_p = np.divide(p + 0.0, q, out=np.zeros_like(p), where=accept)
            x_p = xf + rat_p
            si = np.sign(xm - xf) + ((xm - xf) == 0)
            rat_p = np.where(((x_p - a) < tol2) | ((b - x_p) < tol2), tol1 * si, rat_p)
            # else a golden-section step into the larger part
            e_g = np.where(xf >= xm, a - xf, b - xf)
            new_e = np.where(accept, rat, e_g)
            new_rat = np.where(accept, rat_p, _GOLDEN_MEAN * e_g)
            si = np.sign(new_rat) + (new_rat == 0)
            x = xf + si * np.maximum(np.abs(new_rat), tol1)
            fu = np.asarray(fun(x), dtype=float)
            better = fu <= fx
            right = x >= xf
            new_a = np.where(better, np.where(right, xf, a), np.where(~right, x, a))
            new_b = np.where(better, np.where(right, b, xf), np.where(~right, b, x))
            c1 = ~better & ((fu <= fnfc) | (nfc == xf))
            c2 = ~better & ~c1 & ((fu <= ffulc) | (fulc == xf) | (fulc == nfc))
            new_fulc = np.where(better | c1, nfc, np.where(c2, x, fulc))
            new_ffulc = np.where(better | c1, fnfc, np.where(c2, fu, ffulc))
            new_nfc = np.where(better, xf, np.where(c1, x, nfc))
            new_fnfc = np.where(better, fx, np.where(c1, fu, fnfc))
            new_xf = np.where(better, x, xf)
            new_fx = np.where(better, fu, fx)
            a, b = np.where(active, new_a, a), np.where(active, new_b, b)
            e, rat = np.where(active, new_e, e), np.where(active, new_rat, rat)
            fulc, ffulc = np.where(active, new_fulc, fulc), np.where(active, new_ffulc, ffulc)
            nfc, fnfc = np.where(active, new_nfc, nfc), np.where(active, new_fnfc, fnfc)
            xf, fx = np.where(active, new_xf, xf), np.where(active, new_fx, fx)
            xm = 0.5 * (a + b)
            tol1 = _SQRT_EPS * np.abs(xf) + xatol / 3.0
            tol2 = 2.0 * tol1
            num += 1
            if num >= maxiter:
                break
            active &= np.abs(xf - xm) > (tol2 - 0.5 * (b - a))
    return xf, fx


def brentq_batch(fun, xa, xb, *, xtol, rtol, maxiter=100):
    """Roots of P functions bracketed by [xa, xb] at once, by scipy's ``brentq``.

    Each row takes the steps of scipy's ``brentq`` (bisection, secant and inverse
    quadratic steps, tolerance ``xtol + rtol |x|``) with the same arithmetic. A row whose
    bracket holds no sign change gives NaN (scipy raises).

    Parameters
    ----------
    fun : callable
        Maps (P,) points to (P,) values.
    xa, xb : (P,) float
        The brackets.
    xtol, rtol : float or (P,) float
    maxiter : int

    Returns
    -------
    (P,) float
    """
    xpre = np.array(xa, dtype=float)
    xcur = np.array(xb, dtype=float)
    with np.errstate(all="ignore"):
        fpre = np.array(fun(xpre), dtype=float)
        fcur = np.array(fun(xcur), dtype=float)
        out = np.where(fpre == 0, xpre, np.where(fcur == 0, xcur, np.nan))
        active = (fpre != 0) & (fcur != 0) & (np.signbit(fpre) != np.signbit(fcur))
        xblk, fblk = np.zeros_like(xpre), np.zeros_like(xpre)
        spre, scur = np.zeros_like(xpre), np.zeros_like(xpre)
        for _ in range(int(maxiter)):
            if not np.any(active):
                break
            c = (fpre != 0) & (fcur != 0) & (np.signbit(fpre) != np.signbit(fcur))
            xblk, fblk = np.where(c, xpre, xblk), np.where(c, fpre, fblk)
            spre = np.where(c, xcur - xpre, spre)
            scur = np.where(c, xcur - xpre, scur)
            swap = np.abs(fblk) < np.abs(fcur)
            xpre, xcur, xblk = (
                np.where(swap, xcur, xpre),
                np.where(swap, xblk, xcur),
                np.where(swap, xcur, xblk),
            )
            fpre, fcur, fblk = (
                np.where(swap, fcur, fpre),
                np.where(swap, fblk, fcur),
                np.where(swap, fcur, fblk),
            )
            delta = (xtol + rtol * np.abs(xcur)) / 2
            sbis = (xblk - xcur) / 2
            converged = active & ((fcur == 0) | (np.abs(sbis) < delta))
            out = np.where(converged, xcur, out)
            active &= ~converged
            if not np.any(active):
                break
            dpre = (fpre - fcur) / (xpre - xcur)
            dblk = (fblk - fcur) / (xblk - xcur)
            stry = np.where(
                xpre == xblk,
                -fcur * (xcur - xpre) / (fcur - fpre),  # interpolate
                -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre)),  # extrapolate
            )
            good = (
                (np.abs(spre) > delta)
                & (np.abs(fcur) < np.abs(fpre))
                & (2 * np.abs(stry) < np.minimum(np.abs(spre), 3 * np.abs(sbis) - delta))
            )
            new_spre = np.where(good, scur, sbis)
            new_scur = np.where(good, stry, sbis)
            spre, scur = np.where(active, new_spre, spre), np.where(active, new_scur, scur)
            step = np.where(np.abs(scur) > delta, scur, np.where(sbis > 0, delta, -delta))
            xpre = np.where(active, xcur, xpre)
            fpre = np.where(active, fcur, fpre)
            xcur = np.where(active, xcur + step, xcur)
            fcur = np.where(active, np.asarray(fun(xcur), dtype=float), fcur)
        out = np.where(active, xcur, out)
    return out


def minimise_log_batch(cost, lo, hi, *, n_grid=_N_GRID, xatol=1e-10):
    """Minimise P one-dimensional functions on [lo, hi] (> 0) at once.

    :func:`dcaf_extract.fits.gasfit._minimise_log` on every row: a logarithmic grid of
    ``n_grid`` points, then the bounded Brent minimisation in ln x between the grid
    neighbours of the best point (:func:`brent_bounded_batch`), kept where it beats that
    point. ``cost`` maps (P,) trial values to (P,) costs (NaN never the best grid point).
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    grid = np.linspace(np.log(lo), np.log(hi), n_grid, axis=1)
    values = np.stack(
        [np.asarray(cost(np.exp(grid[:, g])), dtype=float) for g in range(n_grid)], axis=1
    )
    rows = np.arange(len(lo))
    j = np.argmin(np.where(np.isnan(values), np.inf, values), axis=1)
    a = grid[rows, np.maximum(j - 1, 0)]
    b = grid[rows, np.minimum(j + 1, n_grid - 1)]
    u, fu = brent_bounded_batch(lambda x: cost(np.exp(x)), a, b, xatol=xatol)
    return np.exp(np.where(fu <= values[rows, j], u, grid[rows, j]))


def _best_scale_rows(y, h, w):
    """Row-wise :func:`dcaf_extract.fits.gasfit.best_scale`: sum(w y h) / sum(w h^2), 0 where
    the denominator is 0."""
    den = np.sum(w * h * h, axis=-1)
    num = np.sum(w * y * h, axis=-1)
    return np.divide(num, den, out=np.zeros_like(num), where=den > 0)


def fit_onset_radius_batch(radii, enclosed, *, onset_residual="absolute"):
    """R_pl0 (P,) of :func:`dcaf_extract.fits.gasfit.fit_onset_radius` for rows of ``enclosed``.

    Rows with a non-positive enclosed mass (no onset gas inside a radius) give NaN.
    """
    radii = np.asarray(radii, dtype=float)
    e = np.asarray(enclosed, dtype=float)
    ok = np.all(e > 0, axis=1)
    e = np.where(ok[:, None], e, 1.0)
    if onset_residual == "relative":
        w = 1.0 / e**2
    elif onset_residual == "absolute":
        w = np.ones_like(e)
    else:
        raise ValueError(
            f"onset_residual must be 'relative' or 'absolute', got {onset_residual!r}"
        )
    med = float(np.median(radii))
    lo = np.full(len(e), DEFAULT_RADIUS_RANGE[0] * med)
    hi = np.full(len(e), DEFAULT_RADIUS_RANGE[1] * med)

    def cost(a):
        g = plummer.enclosed_fraction(radii[None, :], a[:, None])
        amp = _best_scale_rows(e, g, w)
        return np.sum(w * (e - amp[:, None] * g) ** 2, axis=1)

    return np.where(ok, minimise_log_batch(cost, lo, hi), np.nan)


def fit_retention_batch(radii, f_ret, r_pl0, enclosed_t0, *, iterations=2):
    """(R_pl, S) of :func:`dcaf_extract.fits.gasfit.fit_retention_snapshot` (Poisson weights)
    for P rows at once.

    Parameters
    ----------
    radii : (m,) float
        Retention radii, pc.
    f_ret : (P, m) float
        Retention of each row.
    r_pl0 : (P,) float
        Onset Plummer radius of each row, pc.
    enclosed_t0 : (P, m) float
        Onset enclosed masses of each row, Msun.
    iterations : int
        Reweighting iterations.

    Returns
    -------
    (R_pl, S) : (P,) arrays (pc, dimensionless); NaN and 0 for rows with no gas in any
    shell.
    """
    radii = np.asarray(radii, dtype=float)
    f = np.asarray(f_ret, dtype=float)
    r0 = np.asarray(r_pl0, dtype=float)
    e0 = np.asarray(enclosed_t0, dtype=float)
    empty = ~np.any(f > 0, axis=1) | ~np.all(np.isfinite(f), axis=1) | ~np.isfinite(r0)
    f = np.where(empty[:, None], 0.0, f)
    r0s = np.where(np.isfinite(r0), r0, 1.0)
    g0 = plummer.enclosed_fraction(radii[None, :], r0s[:, None])

    def shape(a):  # gasfit._shape_ratio
        return plummer.enclosed_fraction(radii[None, :], a[:, None]) / g0

    def fit(w):
        def cost(a):
            h = shape(a)
            s = _best_scale_rows(f, h, w)
            return np.sum(w * (f - s[:, None] * h) ** 2, axis=1)

        a = minimise_log_batch(cost, DEFAULT_RADIUS_RANGE[0] * r0s, DEFAULT_RADIUS_RANGE[1] * r0s)
        return a, _best_scale_rows(f, shape(a), w)

    with np.errstate(divide="ignore", invalid="ignore"):
        r_pl, s = fit(np.ones_like(f))
        for _ in range(int(iterations)):
            f_model = s[:, None] * shape(r_pl)
            w = e0 / np.maximum(f_model, _F_FLOOR)
            r_pl, s = fit(w / np.max(w, axis=1, keepdims=True))
    return np.where(empty, np.nan, r_pl), np.where(empty, 0.0, s)


def _collapse_timescale(t_ge, r_peak, r_pl0):
    """Vectorised :func:`dcaf_extract.models.gasmodel.collapse_timescale` with t0 = 0 (inf at
    t_ge = t0 or without contraction; NaN if R_pl(t_ge) > R_pl0)."""
    q = 1.0 - (r_peak / r_pl0) ** 2
    q = np.where((q > -1e-12) & (q < 0), 0.0, q)
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where((q == 0) | (t_ge == 0), np.inf, (t_ge - 0.0) / q)
    return np.where(q < 0, np.nan, tau)


def _radius_at_peak(r_pl0, f_cal, f_max):
    """R_pl(t_ge) (B,) of :func:`dcaf_extract.models.gasmodel.radius_at_peak` (pc), with the
    power taken as the point fit takes it, on Python floats."""
    r_cal = plummer.lagrangian_radius(f_cal, r_pl0)
    x = np.array([float(f_cal) * float(v) for v in f_max])
    x_pow = np.array([v ** (-2.0 / 3.0) if v > 0 else np.nan for v in x.tolist()])
    with np.errstate(invalid="ignore"):
        return r_cal * np.sqrt(x_pow - 1.0)


def expanded_groups(weights):
    """The resampled lists of items (snapshots or stars) that the point fits would see.

    Parameters
    ----------
    weights : (B, n) int
        Multiplicity of each item in each resample (0 = not drawn).

    Returns
    -------
    list of (rows (G,), index (G, L)): the resamples grouped by the number L of items
    they draw (rows drawing none left out), each row's items in their order, an item
    drawn k times k times in a row.
    """
    counts = np.asarray(weights).astype(np.int64)
    total = counts.sum(axis=1)
    out = []
    for n_l in np.unique(total[total > 0]):
        rows = np.nonzero(total == n_l)[0]
        idx = np.stack([np.repeat(np.arange(counts.shape[1]), counts[b]) for b in rows])
        out.append((rows, idx))
    return out


def fit_two_phase_batch(times, weights, radii, f_ret, cal, *, r_pl0, m0, f_cal, Mdot=0.0):
    """The two-phase fit of :func:`dcaf_extract.fits.gasfit.fit_two_phase` for B resampled series.

    The peak (t_ge, F_ret,max) is the first largest calibration retention over all
    snapshots (docs/method.md section 1.7.2); t_exp minimises the mean squared
    retention residual over the snapshots a resample holds after its peak, each counted
    as often as it is drawn, in the point fit's search range (its factors of the time
    from the peak to the last such snapshot).

    Parameters
    ----------
    times : (n,) float
        Snapshot times since t0 (Myr), ascending, ``times[0] = 0`` (the onset).
    weights : (B, n) int
        Multiplicity of each snapshot in each resample (0 = not drawn).
    radii : (m,) float
        Retention radii, pc.
    f_ret : (B, n, m) float
        Retention of each resample.
    cal : (B, n) float
        Calibration retention.
    r_pl0, m0 : (B,) float
        Onset Plummer radius (pc) and mass (Msun) of each resample.
    f_cal, Mdot : float
        Calibration fraction; collapse-phase mass rate, Msun/Myr.

    Returns
    -------
    dict of (B,) arrays: ``t_ge`` (Myr), ``F_ret_max``, ``t_exp`` (Myr), ``R_pl_ge`` (pc),
    ``tau_col`` (Myr; infinite for a peak at t0), as the point fit gives them (NaN where
    it gives NaN: R_pl0 or M0 undefined; t_exp without a snapshot after the peak;
    R_pl_ge, tau_col and t_exp where f_cal F_ret,max >= 1), and the boolean reasons
    ``peak_at_t0``, ``no_snapshot_after_peak`` and ``peak_exceeds_plummer``
    (f_cal F_ret,max >= 1).
    """
    times = np.asarray(times, dtype=float)
    w = np.asarray(weights)
    f = np.asarray(f_ret, dtype=float)
    cal = np.asarray(cal, dtype=float)
    r_pl0 = np.asarray(r_pl0, dtype=float)
    m0 = np.asarray(m0, dtype=float)
    n_b = len(w)
    rows = np.arange(n_b)
    k = np.argmax(np.where(np.isfinite(cal), cal, -np.inf), axis=1)
    t_ge = times[k]
    f_max = np.where(t_ge <= 0, 1.0, np.maximum(cal[rows, k], 1.0))
    valid = np.isfinite(r_pl0) & (r_pl0 > 0) & np.isfinite(m0) & (m0 > 0)
    x = f_cal * f_max
    holds = valid & (x > 0) & (x < 1)
    after = (times[None, :] > t_ge[:, None]) & (w > 0)
    has_after = after.any(axis=1)
    fit = holds & has_after

    r0 = np.where(valid, r_pl0, 1.0)
    m0s = np.where(valid, m0, 1.0)
    r_ge = _radius_at_peak(r0, f_cal, np.where(holds, f_max, 0.5 / f_cal))
    s_ge = (m0s + Mdot * np.clip(t_ge - 0.0, 0.0, None)) / m0s  # M_pl(t > t_ge) / M0
    g0 = plummer.enclosed_fraction(radii[None, :], r0[:, None])
    last = np.max(np.where(after, times[None, :], -np.inf), axis=1)
    span = np.where(fit, last - t_ge, 1.0)
    groups = expanded_groups(np.where(after & fit[:, None], w, 0))

    def cost(t_exp):
        with np.errstate(over="ignore", invalid="ignore"):
            big_r = r_ge[:, None] * np.exp((times[None, :] - t_ge[:, None]) / t_exp[:, None])
            model = s_ge[:, None, None] * (
                plummer.enclosed_fraction(radii[None, None, :], big_r[:, :, None]) / g0[:, None, :]
            )
            sq = (model - f) ** 2
        out = np.zeros(n_b)  # a row without a fit: a constant
        for grp, idx in groups:
            vals = sq[grp[:, None], idx, :].reshape(len(grp), -1)
            out[grp] = np.sum(vals, axis=1) / vals.shape[1]
        return out

    t_exp = minimise_log_batch(cost, DEFAULT_TEXP_RANGE[0] * span, DEFAULT_TEXP_RANGE[1] * span)
    nan = np.full(n_b, np.nan)
    return {
        "t_ge": np.where(valid, t_ge, nan),
        "F_ret_max": np.where(valid, f_max, nan),
        "t_exp": np.where(fit, t_exp, nan),
        "R_pl_ge": np.where(holds, r_ge, nan),
        "tau_col": np.where(holds, _collapse_timescale(t_ge, r_ge, r0), nan),
        "peak_at_t0": valid & (t_ge <= 0),
        "no_snapshot_after_peak": holds & ~has_after,
        "peak_exceeds_plummer": valid & ~holds,
    }


def _blocks(groups):
    """(rows, index) of :func:`expanded_groups` cut into blocks of at most about
    :data:`_CHUNK` / 3 resampled stars (their velocities: 3 numbers each)."""
    for rows, idx in groups:
        step = max(1, _CHUNK // (3 * max(idx.shape[1], 1)))
        for i in range(0, len(rows), step):
            yield rows[i : i + step], idx[i : i + step]


def _plummer_radius_rows(r):
    """:func:`dcaf_extract.fits.births.fit_plummer_radius` of each row of ``r`` (G, n), n >= 2."""
    n = r.shape[1]
    r2 = r * r
    lo = np.min(r, axis=1) * 1e-3
    hi = np.max(r, axis=1) * 1e3

    def h(a):
        return 2.0 * n - 5.0 * a * a * np.sum(1.0 / (r2 + (a * a)[:, None]), axis=1)

    return brentq_batch(h, lo, hi, xtol=1e-14 * hi, rtol=1e-14)


def _dispersion_rows(r, v, scale_radius, subtract_mean):
    """:func:`dcaf_extract.fits.births.fit_dispersion_profile` (likelihood) of each row of
    ``r`` (G, n), ``v`` (G, n, 3) about ``scale_radius`` (G,): (sigma0, kappa_sigma),
    NaN for fewer than 3 stars or no velocity dispersion (every star drawn with the
    same velocity)."""
    n = r.shape[1]
    # one velocity drawn n times has no dispersion, whatever the rounding of its mean
    one = np.all(v == v[:, :1, :], axis=(1, 2)) if subtract_mean else np.zeros(len(v), bool)
    if subtract_mean:
        v = v - (v.sum(axis=1) / n)[:, None, :]  # v.mean(axis=0) of each row
    v2 = np.einsum("bij,bij->bi", v, v)
    ok = np.any(v2 > 0, axis=1) & ~one & np.isfinite(scale_radius) & (n >= 3)
    v2 = np.where(ok[:, None], v2, 1.0)
    lx = np.log(r / np.where(ok, scale_radius, 1.0)[:, None])
    sum_lx = np.sum(lx, axis=1)

    def s2_of(p):
        return np.sum(v2 * np.exp(-2.0 * p[:, None] * lx), axis=1) / (3.0 * n)

    def nll(p):  # minus log-likelihood up to a constant, s0 profiled out
        return 1.5 * n * np.log(s2_of(p)) + 3.0 * p * sum_lx

    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        p, _ = brent_bounded_batch(
            nll,
            np.full(len(r), _EXPONENT_RANGE[0]),
            np.full(len(r), _EXPONENT_RANGE[1]),
            xatol=1e-10,
        )
        sigma0 = np.sqrt(s2_of(p))
    return np.where(ok, sigma0, np.nan), np.where(ok, 2.0 - 2.0 * p, np.nan)


def fit_plummer_radius_weighted(r, weights):
    """Maximum-likelihood Plummer radii (B,) (pc) of resampled birth radii.

    :func:`dcaf_extract.fits.births.fit_plummer_radius` on each resample's list of radii
    (row b of ``weights`` (B, n): how often each star is drawn), by :func:`brentq_batch`
    with the point fit's bracket and tolerances: the root of 2 N = 5 a^2 sum 1 / (r^2 +
    a^2). NaN for fewer than 2 stars at r > 0.
    """
    r = np.asarray(r, dtype=float)
    w = np.where(r[None, :] > 0, np.asarray(weights), 0)
    out = np.full(len(w), np.nan)
    for rows, idx in _blocks(expanded_groups(w)):
        if idx.shape[1] >= 2:
            out[rows] = _plummer_radius_rows(r[idx])
    return out


def fit_dispersion_weighted(r, velocity, weights, scale_radius, *, subtract_mean=True):
    """(sigma0 (km/s), kappa_sigma) (B,) of resampled birth records.

    :func:`dcaf_extract.fits.births.fit_dispersion_profile` (``method="likelihood"``) on each
    resample's list of stars (row b of ``weights`` (B, n): how often each star is drawn),
    about its R_pl,* ``scale_radius`` (B,) (pc): the Gaussian minus log-likelihood
    1.5 N ln s2(p) + 3 p sum ln(r / R), s2(p) = sum v^2 (r / R)^(-2p) / (3 N), minimised
    over p in [-3, 3] by the point fit's bounded Brent minimisation
    (:func:`brent_bounded_batch`). NaN where the point fit has none: fewer than 3 stars
    at r > 0, or no velocity dispersion among the stars drawn (one star drawn every
    time: its mean, rounded, would leave a dispersion of 1e-16 km/s).
    """
    r = np.asarray(r, dtype=float)
    v = np.asarray(velocity, dtype=float).reshape(-1, 3)
    w = np.where(r[None, :] > 0, np.asarray(weights), 0)
    scale = np.broadcast_to(np.asarray(scale_radius, dtype=float), (len(w),))
    sigma0, kappa = np.full(len(w), np.nan), np.full(len(w), np.nan)
    for rows, idx in _blocks(expanded_groups(w)):
        sigma0[rows], kappa[rows] = _dispersion_rows(r[idx], v[idx], scale[rows], subtract_mean)
    return sigma0, kappa
