"""Gaia G and G_RVS magnitudes of stars from luminosity and temperature (pure numpy).

Method and sources: docs/method.md section 2.6. In short:

- **Bolometric correction** ``BC_G(Teff)`` of Andrae et al. (2018, A&A 616, A8;
  the Gaia DR2 FLAME relation), a quartic in ``Teff - 5772 K`` fitted to MARCS
  spectra, valid 3300-8000 K. Hotter stars: the V-band correction of Flower
  (1996) as corrected by Torres (2010, AJ 140, 1158, Table 1), shifted by a
  constant so that the two join at 8000 K (the shift, -0.005 mag, carries the
  G - V colour of an 8000 K star to hotter ones).
  Cooler than 3300 K: the value at 3300 K (the published fit is not
  extrapolated; such stars come out too bright by up to ~1 mag).
- **Absolute G**: ``M_G = M_bol,sun - 2.5 log10(L/Lsun) - BC_G`` with the IAU
  2015 B2 nominal ``M_bol,sun = 4.74`` (the zero point of Andrae et al.).
- **G - G_RVS** (for the radial-velocity uncertainties only): through the
  dwarf colours V - I_c of Pickles (1998) at the temperatures of their spectral
  types (Pecaut & Mamajek 2013), the Gaia DR3 relations G - G_RP(V - I_c)
  (Gaia DR3 documentation, section 5.5.1) and G_RVS - G_RP(G - G_RP)
  (Sartoretti et al. 2023, A&A 674, A6) as pygaia implements them;
  interpolated in log Teff; NaN where those relations do not apply
  (hotter than 15 700 K, cooler than 2850 K).

Units: luminosity Lsun, temperature K, radius Rsun, mass Msun, magnitudes mag.
"""

import numpy as np

__all__ = [
    "M_BOL_SUN",
    "T_EFF_SUN",
    "BC_G_TEFF_RANGE",
    "bolometric_correction_g",
    "absolute_g",
    "g_minus_grvs",
    "surface_gravity",
]

#: Nominal absolute bolometric magnitude of the Sun (IAU 2015 Resolution B2), mag.
M_BOL_SUN = 4.74
#: Nominal solar effective temperature (IAU 2015 Resolution B3), K.
T_EFF_SUN = 5772.0
#: Temperature range (K) of the Andrae et al. (2018) fit of BC_G.
BC_G_TEFF_RANGE = (3300.0, 8000.0)

# Andrae et al. (2018) BC_G = sum_i a_i (Teff - 5772 K)^i
_ANDRAE_WARM = (6.000e-02, 6.731e-05, -6.647e-08, 2.859e-11, -7.197e-15)  # 4000-8000 K
_ANDRAE_COOL = (1.749e00, 1.977e-03, 3.737e-07, -8.966e-11, -4.183e-14)  # 3300-4000 K
# Torres (2010) Table 1: BC_V = sum_i c_i (log10 Teff)^i, the log Teff > 3.90 branch
_TORRES_HOT = (
    -0.118115450538963e06,
    0.137145973583929e06,
    -0.636233812100225e05,
    0.147412923562646e05,
    -0.170587278406872e04,
    0.788731721804990e02,
)

# Pickles (1998) V - I_c of dwarfs (as tabulated in pygaia.photometry.utils) at the
# effective temperatures of the same spectral types in Pecaut & Mamajek (2013).
_DWARF_TEFF_VMINIC = (
    (2850.0, 3.69),  # M6V
    (3560.0, 2.02),  # M2V
    (3850.0, 1.71),  # M0V
    (4600.0, 1.23),  # K4V
    (5280.0, 0.87),  # K0V
    (5660.0, 0.74),  # G5V
    (5770.0, 0.72),  # G2V
    (5920.0, 0.67),  # G0V
    (7220.0, 0.38),  # F0V
    (8180.0, 0.16),  # A5V
    (9700.0, 0.01),  # A0V
    (15700.0, -0.08),  # B5V
    (26000.0, -0.24),  # B1V
)


def _poly(coefficients, x):
    return sum(c * x**i for i, c in enumerate(coefficients))


def _andrae(teff):
    d = teff - T_EFF_SUN
    return np.where(teff >= 4000.0, _poly(_ANDRAE_WARM, d), _poly(_ANDRAE_COOL, d))


def _torres_hot(teff):
    return _poly(_TORRES_HOT, np.log10(teff))


_HOT_SHIFT = float(_andrae(np.array(BC_G_TEFF_RANGE[1])) - _torres_hot(BC_G_TEFF_RANGE[1]))


def bolometric_correction_g(teff):
    """BC_G (mag) at effective temperature ``teff`` (K); NaN where teff is not finite and > 0.

    Andrae et al. (2018) within 3300-8000 K, Torres (2010) BC_V joined
    continuously above, the 3300 K value below (module docstring).
    """
    teff = np.asarray(teff, dtype=float)
    ok = np.isfinite(teff) & (teff > 0)
    t = np.where(ok, teff, T_EFF_SUN)
    lo, hi = BC_G_TEFF_RANGE
    bc = np.where(
        t > hi,
        _torres_hot(np.maximum(t, hi)) + _HOT_SHIFT,
        _andrae(np.clip(t, lo, hi)),
    )
    return np.where(ok, bc, np.nan)


def absolute_g(luminosity, teff):
    """Absolute Gaia G magnitude from luminosity (Lsun) and effective temperature (K).

    NaN for non-positive or non-finite luminosity (remnants, stars not yet there).
    """
    luminosity = np.asarray(luminosity, dtype=float)
    ok = np.isfinite(luminosity) & (luminosity > 0)
    m_bol = M_BOL_SUN - 2.5 * np.log10(np.where(ok, luminosity, 1.0))
    return np.where(ok, m_bol - bolometric_correction_g(teff), np.nan)


def _g_minus_grvs_nodes():
    from pygaia.photometry.transformations import gbrminv_from_vminic, grvs_from_gmingrp

    teff = np.array([t for t, _ in _DWARF_TEFF_VMINIC])
    vminic = np.array([c for _, c in _DWARF_TEFF_VMINIC])
    g_minus_v, _, grp_minus_v, _ = gbrminv_from_vminic(vminic)
    g_minus_grp = g_minus_v - grp_minus_v
    grvs_minus_grp = grvs_from_gmingrp(g_minus_grp)  # pygaia returns G_RVS - G_RP
    return np.log10(teff), g_minus_grp - grvs_minus_grp


def g_minus_grvs(teff):
    """G - G_RVS (mag) of a dwarf of effective temperature ``teff`` (K); NaN outside the nodes."""
    log_t, colour = _g_minus_grvs_nodes()
    ok = np.isfinite(colour)
    log_t, colour = log_t[ok], colour[ok]
    teff = np.asarray(teff, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        x = np.log10(teff)
    out = np.interp(x, log_t, colour, left=np.nan, right=np.nan)
    return np.where(np.isfinite(x), out, np.nan)


def surface_gravity(mass, radius):
    """log10 of the surface gravity in cgs (cm s^-2) from mass (Msun) and radius (Rsun)."""
    mass = np.asarray(mass, dtype=float)
    radius = np.asarray(radius, dtype=float)
    ok = (mass > 0) & (radius > 0)
    # log10(G Msun / Rsun^2) in cgs with the IAU 2015 nominal GM_sun and R_sun
    log_g_sun = np.log10(1.3271244e26 / 6.957e10**2)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = log_g_sun + np.log10(mass) - 2.0 * np.log10(radius)
    return np.where(ok, g, np.nan)
