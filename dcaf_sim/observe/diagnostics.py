"""What an observer measures from a mock catalogue, and the same definitions on the truth.

Pure numpy; no AMUSE, no I/O (docs/method.md section 2.6).
:func:`observed_diagnostics` uses only the catalogue
(:class:`dcaf_sim.observe.mock_observation.MockCatalogue`): the distance from the
error-weighted mean parallax; positions on the tangent plane at the stars' mean
direction, about their projected (number-weighted, Casertano & Hut) density
centre; proper motions turned into tangential velocities at that distance, minus
the projection of the cluster's mean space velocity at each star's position (the
perspective correction); the outward velocity v_out of each star; then v_out
(mean), its error-deconvolved dispersion, the expansion gradient (least-squares
slope of v_out against projected radius R, with its standard error), the
projected half-number and half-light radii, and the kinematic ages R_hn / v_out
and 1 / slope. :func:`projected_truth` applies the same definitions to the true
positions and velocities projected along a run axis, and
:func:`true_diagnostics` gives the 3-D values (:mod:`dcaf_sim.measure`).

Units: pc, km/s, Myr, Msun.
"""

import math

import numpy as np

from dcaf_extract.constants import MYR_PER_PC_PER_KMS
from dcaf_sim import measure
from dcaf_sim.observe.sky_frame import KMS_PER_MASYR_KPC, check_stars, sky_axes, sky_basis

__all__ = ["DIAGNOSTIC_COLUMNS", "observed_diagnostics", "projected_truth", "true_diagnostics"]


#: Columns of the per-output diagnostics: name -> (unit, description). ``_obs``:
#: measured from the mock catalogue; ``_2d_true``: the same definitions on the
#: true projected positions and velocities of all stars; ``_3d_true``: 3-D truth.
DIAGNOSTIC_COLUMNS = {
    "n_observed": ("", "stars in the mock catalogue"),
    "n_rv": ("", "catalogue stars with a radial velocity"),
    "distance_obs_pc": ("pc", "distance from the error-weighted mean parallax"),
    "v_out_obs_kms": ("km / s", "mean outward proper-motion velocity on the sky, observed"),
    "v_out_obs_err_kms": ("km / s", "standard error of v_out_obs_kms"),
    "sigma_out_obs_kms": (
        "km / s",
        "dispersion of the outward velocity, measurement errors subtracted in quadrature",
    ),
    "vout_over_sigma_obs": ("", "v_out_obs_kms / sigma_out_obs_kms"),
    "kappa_obs_kms_pc": (
        "km / (s pc)",
        "expansion gradient: least-squares slope of outward velocity against projected radius",
    ),
    "kappa_obs_err_kms_pc": ("km / (s pc)", "standard error of kappa_obs_kms_pc"),
    "kappa_Rh_obs_kms": ("km / s", "kappa_obs_kms_pc times R_hn_obs_pc"),
    "R_hn_obs_pc": ("pc", "projected half-number radius of the catalogue stars"),
    "R_hl_obs_pc": ("pc", "projected half-light (G-band flux) radius of the catalogue stars"),
    "t_kin_obs_myr": ("Myr", "kinematic age R_hn_obs_pc / v_out_obs_kms"),
    "t_kin_gradient_obs_myr": ("Myr", "expansion age 1 / kappa_obs_kms_pc"),
    "sigma_los_obs_kms": (
        "km / s",
        "radial-velocity dispersion, measurement errors subtracted in quadrature",
    ),
    "v_out_2d_true_kms": ("km / s", "mean outward velocity on the sky, true, all stars"),
    "sigma_out_2d_true_kms": ("km / s", "dispersion of that outward velocity, true"),
    "vout_over_sigma_2d_true": ("", "v_out_2d_true_kms / sigma_out_2d_true_kms"),
    "kappa_2d_true_kms_pc": ("km / (s pc)", "slope of outward velocity against R, true"),
    "kappa_Rh_2d_true_kms": ("km / s", "kappa_2d_true_kms_pc times R_hn_2d_true_pc"),
    "R_hn_2d_true_pc": ("pc", "projected half-number radius, all stars"),
    "R_hl_2d_true_pc": ("pc", "projected half-light radius, all luminous stars"),
    "R_h_2d_true_pc": ("pc", "projected half-mass radius, all stars"),
    "t_kin_2d_true_myr": ("Myr", "R_hn_2d_true_pc / v_out_2d_true_kms"),
    "sigma_los_2d_true_kms": ("km / s", "line-of-sight velocity dispersion, true"),
    "v_R_3d_true_kms": ("km / s", "mean of v . r_hat in 3-D (docs/method.md 2.5)"),
    "sigma_vr_3d_true_kms": ("km / s", "dispersion of v . r_hat in 3-D"),
    "vR_over_sigma_3d_true": ("", "v_R_3d_true_kms / sigma_vr_3d_true_kms"),
    "kappa_3d_true_kms_pc": ("km / (s pc)", "slope of v_r against r in 3-D"),
    "kappa_Rh_3d_true_kms": ("km / s", "kappa_3d_true_kms_pc times R_h_3d_true_pc"),
    "R_h_3d_true_pc": ("pc", "3-D half-mass radius about the density centre"),
    "t_kin_3d_true_myr": ("Myr", "R_h_3d_true_pc / v_R_3d_true_kms"),
}


def _ols(x, y):
    """Least-squares slope of y(x) and its standard error; NaN with fewer than 3 points.

    The standard error is the heteroscedasticity-consistent "HC3" one
    (MacKinnon & White 1985): the scatter about the line differs from star to
    star (measurement errors grow with G) and the few stars far out have a
    large leverage, both of which the textbook formula ignores (it
    underestimated the scatter of the slope over realizations by ~12%, HC3 by
    ~5%).
    """
    n = len(x)
    if n < 3 or np.ptp(x) == 0:
        return math.nan, math.nan
    xm = x - x.mean()
    sxx = float((xm**2).sum())
    slope = float((xm * (y - y.mean())).sum() / sxx)
    resid = y - y.mean() - slope * xm
    leverage = 1.0 / n + xm**2 / sxx
    se = math.sqrt(float((xm**2 * resid**2 / (1.0 - leverage) ** 2).sum()) / sxx**2)
    return slope, se


def _half_radius(radius, weights):
    flat = np.zeros((len(radius), 3))
    flat[:, 0] = radius
    return measure.half_mass_radius(flat, weights, np.zeros(3))


def _radial_diagnostics(xy, v_xy, *, light=None, mass=None, v_err=None):
    """Observer-convention radial statistics of sky positions xy (pc) and velocities (km/s)."""
    out = {}
    n = len(xy)
    if n < 8:
        return None
    ones = np.ones(n)
    c = measure.density_center(np.column_stack([xy, np.zeros(n)]), ones)[:2]
    d = xy - c
    big_r = np.linalg.norm(d, axis=1)
    ok = big_r > 0
    v_out = np.einsum("ij,ij->i", v_xy[ok], d[ok]) / big_r[ok]
    r_ok = big_r[ok]
    var_err = 0.0
    if v_err is not None:
        e = v_err[ok]
        var_err = float(np.mean(np.einsum("ij,ij->i", e**2, (d[ok] / r_ok[:, None]) ** 2)))
    out["v_out"] = float(v_out.mean())
    out["v_out_err"] = float(v_out.std(ddof=1) / math.sqrt(len(v_out)))
    out["sigma_out"] = float(math.sqrt(max(v_out.var(ddof=1) - var_err, 0.0)))
    out["kappa"], out["kappa_err"] = _ols(r_ok, v_out)
    out["R_hn"] = _half_radius(big_r, ones)
    out["R_hl"] = _half_radius(big_r, light) if light is not None else math.nan
    out["R_h"] = _half_radius(big_r, mass) if mass is not None else math.nan
    return out


def _finish(prefix, suffix, stats, sigma_los):
    """Name the statistics of :func:`_radial_diagnostics` by their column names."""
    nan = math.nan
    s = stats or {}
    v_out, sig, kappa, r_hn = (s.get(k, nan) for k in ("v_out", "sigma_out", "kappa", "R_hn"))
    out = {
        f"v_out{prefix}_kms": v_out,
        f"sigma_out{prefix}_kms": sig,
        f"vout_over_sigma{prefix}": v_out / sig if sig > 0 else nan,
        f"kappa{prefix}_kms_pc": kappa,
        f"kappa_Rh{prefix}_kms": kappa * r_hn,
        f"R_hn{prefix}_pc": r_hn,
        f"R_hl{prefix}_pc": s.get("R_hl", nan),
        f"t_kin{prefix}_myr": r_hn / v_out * MYR_PER_PC_PER_KMS if v_out > 0 else nan,
        f"sigma_los{prefix}_kms": sigma_los,
    }
    if suffix == "obs":
        out["v_out_obs_err_kms"] = s.get("v_out_err", nan)
        out["kappa_obs_err_kms_pc"] = s.get("kappa_err", nan)
        out["t_kin_gradient_obs_myr"] = MYR_PER_PC_PER_KMS / kappa if kappa > 0 else nan
    else:
        out["R_h_2d_true_pc"] = s.get("R_h", nan)
    return out


def observed_diagnostics(catalogue):
    """The expansion diagnostics an observer measures from a :class:`MockCatalogue`.

    Returns
    -------
    dict
        The ``_obs`` keys of :data:`DIAGNOSTIC_COLUMNS` plus n_observed, n_rv,
        distance_obs_pc (NaN when fewer than 8 stars were observed).
    """
    cat = catalogue
    out = {"n_observed": float(len(cat)), "n_rv": float(cat.has_rv.sum())}
    if len(cat) < 8:
        out["distance_obs_pc"] = math.nan
        out.update(_finish("_obs", "obs", None, math.nan))
        return out
    # distance: error-weighted mean parallax
    e = cat.parallax_error_mas
    w = 1.0 / e**2 if np.all(e > 0) else np.ones(len(cat))
    distance = 1000.0 / float(np.sum(w * cat.parallax_mas) / w.sum())
    out["distance_obs_pc"] = distance
    # tangent plane at the mean direction
    unit, east, north = sky_basis(cat.ra_deg, cat.dec_deg)
    mean_dir = unit.mean(axis=0)
    mean_dir /= np.linalg.norm(mean_dir)
    ra_m = math.degrees(math.atan2(mean_dir[1], mean_dir[0]))
    dec_m = math.degrees(math.asin(mean_dir[2]))
    r_m, e_m, n_m = sky_basis(ra_m, dec_m)
    cosd = unit @ r_m
    xy = distance * np.column_stack([unit @ e_m / cosd, unit @ n_m / cosd])
    # tangential velocities, minus the perspective projection of the mean space motion
    k_d = KMS_PER_MASYR_KPC * distance / 1000.0
    v_tan = k_d * (cat.pmra_masyr[:, None] * east + cat.pmdec_masyr[:, None] * north)
    rv = cat.radial_velocity_kms[cat.has_rv]
    bulk = v_tan.mean(axis=0) + (float(rv.mean()) if len(rv) else 0.0) * r_m
    v_res = v_tan - (bulk - (unit @ bulk)[:, None] * unit)
    v_xy = np.column_stack([v_res @ e_m, v_res @ n_m])
    v_err = k_d * np.column_stack([cat.pmra_error_masyr, cat.pmdec_error_masyr])
    light = 10.0 ** (-0.4 * cat.g_mag)
    stats = _radial_diagnostics(xy, v_xy, light=light, v_err=v_err)
    if len(rv) >= 3:
        var_err = float(np.mean(cat.radial_velocity_error_kms[cat.has_rv] ** 2))
        sigma_los = math.sqrt(max(float(rv.var(ddof=1)) - var_err, 0.0))
    else:
        sigma_los = math.nan
    out.update(_finish("_obs", "obs", stats, sigma_los))
    return out


def projected_truth(position, velocity, *, los=2, light=None, mass=None):
    """The observer's definitions applied to the true projected phase space of all stars.

    Positions are projected along ``los`` (sky axes as in :class:`ObservationSetup`),
    velocities taken relative to their mean; ``light`` (flux, any unit) gives
    the half-light radius over the luminous stars, ``mass`` the half-mass radius.

    Returns
    -------
    dict
        The ``_2d_true`` keys of :data:`DIAGNOSTIC_COLUMNS`.
    """
    position, velocity, _ = check_stars(position, velocity, np.zeros(len(position)))
    ea, na = sky_axes(los)
    xy = position[:, [ea, na]]
    v = velocity - velocity.mean(axis=0) if len(velocity) else velocity
    stats = _radial_diagnostics(xy, v[:, [ea, na]], mass=mass)
    if stats is not None and light is not None:
        light = np.asarray(light, dtype=float)
        lit = np.isfinite(light) & (light > 0)
        if lit.sum() >= 1:
            # about the same centre: recompute radii of the luminous stars
            c = measure.density_center(np.column_stack([xy, np.zeros(len(xy))]), np.ones(len(xy)))
            big_r = np.linalg.norm(xy[lit] - c[:2], axis=1)
            stats["R_hl"] = _half_radius(big_r, light[lit])
    sigma_los = float(v[:, los].std(ddof=1)) if len(v) > 2 else math.nan
    return _finish("_2d_true", "true", stats, sigma_los)


def true_diagnostics(position, velocity, mass):
    """3-D truth (:func:`dcaf_sim.measure.expansion_diagnostics`) under this module's names."""
    nan = math.nan
    keys = (
        "v_R_3d_true_kms",
        "sigma_vr_3d_true_kms",
        "vR_over_sigma_3d_true",
        "kappa_3d_true_kms_pc",
        "kappa_Rh_3d_true_kms",
        "R_h_3d_true_pc",
        "t_kin_3d_true_myr",
    )
    if len(mass) < 8:
        return dict.fromkeys(keys, nan)
    d = measure.expansion_diagnostics(position, velocity, mass)
    return dict(
        zip(
            keys,
            (
                d.v_R,
                d.sigma_vr,
                d.vR_over_sigma,
                d.kappa,
                d.kappa_Rh,
                d.R_h,
                d.R_h / d.v_R * MYR_PER_PC_PER_KMS if d.v_R > 0 else nan,
            ),
            strict=True,
        )
    )
