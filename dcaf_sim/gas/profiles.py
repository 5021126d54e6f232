"""Radial profiles of the gas: density, enclosed mass, potential, acceleration (pure numpy).

A :class:`RadialProfile` is a member of the one profile family of
:mod:`dcaf_extract.models.profiles` (a homologous spherical profile about the origin,
fixed by a total mass M (Msun) and a scale radius a (pc): rho(r; M, a) =
M / a^3 f(r / a)) with the dynamics an N-body background needs. A time law
(:mod:`dcaf_sim.gas.laws`) gives M(t) and a(t);
:class:`dcaf_sim.gas.background.Background` combines the two.

A subclass defines :meth:`~RadialProfile.density`,
:meth:`~RadialProfile.enclosed_mass` (or the enclosed fraction) and
:meth:`~RadialProfile.potential`; the family gives the Lagrangian and half-mass
radii and the scale radius that holds a fraction inside a radius (what the two-phase
law and the grid's Table 2 models ask of it: docs/method.md section 2.1.2), and
everything else here has a general form it may replace by a closed one:

- acceleration -G M(<r) x / r^3;
- the potential's rate of change at fixed position, for any homologous family
  (Phi = G M / a u(r / a)): dPhi/dt = dM/dt Phi(r; 1, a)
  - (da/dt / a) (Phi(r; M, a) + G M(<r) / r);
- the dynamical time sqrt(a^3 / (G M)) (:func:`dcaf_sim.timesteps.dynamical_time`),
  from which the Bridge step rule starts;
- positions drawn by inverting the enclosed-mass fraction, and isotropic
  velocities in equilibrium in the profile's own potential (Maxwellian with the
  isotropic Jeans dispersion sigma^2(r) = 1/rho int_r^inf rho G M(<r') / r'^2 dr',
  cut at the escape speed and widened to keep the mean v^2 = 3 sigma^2), for stars
  started in virial equilibrium (:func:`dcaf_sim.formation.virial`).

:class:`Plummer` (docs/method.md section 1.4) has closed forms for all of them;
:class:`Hernquist` (Hernquist 1990) for its density, mass, potential and radii (the
family's), the general forms for the rest. Each is the family's class of the same
name with these dynamics. Units: r pc, M Msun, potentials (km/s)^2, accelerations
(km/s)^2 / pc, times Myr.
"""

import math

import numpy as np

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN
from dcaf_extract.models import plummer
from dcaf_extract.models import profiles as family
from dcaf_sim.timesteps import dynamical_time

from .schema import check_values

__all__ = ["RadialProfile", "Plummer", "Hernquist", "G"]

G = G_PC_KMS2_PER_MSUN

#: fraction of the mass inside which positions are drawn (trims the far tail)
R_MAX_FRACTION = 0.999


class RadialProfile(family.RadialProfile):
    """A spherical gas profile of mass M and scale radius a (module docstring).

    Parameters
    ----------
    **values
        Its shape parameters, if it has any (:attr:`parameters`, checked by
        :func:`dcaf_sim.gas.schema.check_values`).
    """

    #: ``[gas] profile`` name
    name = ""
    #: shape parameters besides M and a (:class:`dcaf_sim.gas.schema.Parameter`)
    parameters = ()

    def __init__(self, **values):
        self.values = check_values(self.parameters, values)

    # -- general forms --------------------------------------------------------------
    def acceleration(self, pos, mass, radius):
        """Acceleration ((km/s)^2/pc) at positions ``pos`` (..., 3) pc: -G M(<r) x / r^3."""
        pos = np.asarray(pos, dtype=float)
        r = np.linalg.norm(pos, axis=-1)
        m_in = np.asarray(self.enclosed_mass(r, mass, radius), dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            factor = np.where(r > 0, -G * m_in / np.where(r > 0, r, 1.0) ** 3, 0.0)
        return factor[..., None] * pos

    def potential_rate(self, r, mass, radius, mass_rate, radius_rate):
        """dPhi/dt ((km/s)^2/Myr) at fixed radius ``r`` for rates dM/dt, da/dt.

        The homologous form of the module docstring; zero for a profile dispersed to
        infinity.
        """
        r = np.asarray(r, dtype=float)
        if not math.isfinite(radius):
            return np.zeros(r.shape)
        phi = np.asarray(self.potential(r, mass, radius), dtype=float)
        out = mass_rate * np.asarray(self.potential(r, 1.0, radius), dtype=float)
        if radius_rate != 0.0:
            m_in = np.asarray(self.enclosed_mass(r, mass, radius), dtype=float)
            with np.errstate(divide="ignore", invalid="ignore"):
                pull = np.where(r > 0, G * m_in / np.where(r > 0, r, 1.0), 0.0)
            out = out - (radius_rate / radius) * (phi + pull)
        return out

    def dynamical_time(self, mass, radius):
        """sqrt(a^3 / (G M)), Myr (vectorised; inf without gas)."""
        return dynamical_time(mass, radius)

    def sample_positions(self, n, radius, rng):
        """``n`` positions (n, 3) pc tracing the profile, by inverting M(<r) / M."""
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        u = rng.uniform(0.0, R_MAX_FRACTION, size=n)
        x = np.geomspace(1e-6, 1e6, 4097)
        frac = np.asarray(self.enclosed_mass(x, 1.0, 1.0), dtype=float)
        r = radius * np.exp(np.interp(u, frac, np.log(x)))
        return r[:, None] * _isotropic_unit_vectors(n, rng)

    def equilibrium_velocities(self, pos, mass, radius, rng):
        """Isotropic velocities (n, 3) km/s in equilibrium in this profile of ``mass``.

        At each radius a Maxwellian truncated at the escape speed whose mean v^2 is
        3 sigma^2, sigma the isotropic Jeans dispersion (module docstring): no star
        starts unbound, and the kinetic energy is the one the Jeans equation asks
        for, so the virial ratio is 1/2.
        """
        pos = np.asarray(pos, dtype=float)
        r = np.linalg.norm(pos, axis=-1)
        sigma = self.jeans_dispersion(r, mass, radius)
        v_esc = np.sqrt(-2.0 * np.asarray(self.potential(r, mass, radius), dtype=float))
        width = _truncated_width(sigma, v_esc)
        vel = rng.normal(size=(r.size, 3)) * width[:, None]
        for _ in range(1000):
            fast = np.linalg.norm(vel, axis=1) >= v_esc
            if not np.any(fast):
                break
            vel[fast] = rng.normal(size=(int(fast.sum()), 3)) * width[fast, None]
        return vel

    def jeans_dispersion(self, r, mass, radius):
        """1-D isotropic velocity dispersion (km/s) at radius ``r`` (pc), by quadrature."""
        x = np.geomspace(1e-6, 1e6, 8193) * radius
        rho = np.asarray(self.density(x, mass, radius), dtype=float)
        g = G * np.asarray(self.enclosed_mass(x, mass, radius), dtype=float) / x**2
        integrand = rho * g * x  # d r = r d ln r
        lnx = np.log(x)
        tail = np.concatenate(
            [np.cumsum((0.5 * (integrand[1:] + integrand[:-1]) * np.diff(lnx))[::-1])[::-1], [0]]
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            s2 = np.where(rho > 0, tail / rho, 0.0)
        r = np.clip(np.asarray(r, dtype=float), x[0], x[-1])
        return np.sqrt(np.clip(np.interp(np.log(r), lnx, s2), 0.0, None))


def _truncated_width(sigma, v_esc, *, iterations=50):
    """Width s of a 3-D Maxwellian cut at v_esc whose mean v^2 is 3 sigma^2.

    With k = v_esc / s: <v^2> / s^2 = 3 - k^3 exp(-k^2/2) / I(k), I(k) = int_0^k x^2
    exp(-x^2/2) dx = sqrt(pi/2) erf(k/sqrt(2)) - k exp(-k^2/2); s is found by fixed
    point (it needs 3 sigma^2 < 3/5 v_esc^2, the most a cut Maxwellian holds; where
    it is not, the widest width tried is kept).
    """
    from scipy.special import erf

    sigma = np.asarray(sigma, dtype=float)
    v_esc = np.asarray(v_esc, dtype=float)
    width = sigma.copy()
    ok = (sigma > 0) & np.isfinite(v_esc) & (v_esc > 0)
    for _ in range(iterations):
        k = np.where(ok, v_esc / np.where(width > 0, width, 1.0), np.inf)
        with np.errstate(over="ignore", invalid="ignore", under="ignore"):
            e = np.exp(-0.5 * k**2)
            integral = np.sqrt(np.pi / 2.0) * erf(k / np.sqrt(2.0)) - k * e
            moment = np.where(np.isfinite(k), 3.0 - k**3 * e / integral, 3.0)
        moment = np.clip(moment, 1e-3, 3.0)
        width = np.where(ok, np.minimum(sigma * np.sqrt(3.0 / moment), 10.0 * v_esc), sigma)
    return width


def _isotropic_unit_vectors(n, rng):
    cos_theta = rng.uniform(-1.0, 1.0, size=n)
    phi = rng.uniform(0.0, 2.0 * np.pi, size=n)
    sin_theta = np.sqrt(1.0 - cos_theta**2)
    return np.column_stack((sin_theta * np.cos(phi), sin_theta * np.sin(phi), cos_theta))


class Plummer(RadialProfile, family.Plummer):
    """The Plummer sphere, rho = 3 M / (4 pi a^3) (1 + r^2/a^2)^(-5/2) (closed forms).

    Density, mass, potential and radii are :class:`dcaf_extract.models.profiles.Plummer`'s.
    """

    name = "plummer"

    def acceleration(self, pos, mass, radius):
        return plummer.gravity(pos, mass, radius, G=G)

    def potential_rate(self, r, mass, radius, mass_rate, radius_rate):
        """With s^2 = r^2 + a^2: -G dM/dt / s + G M a da/dt / s^3."""
        r = np.asarray(r, dtype=float)
        if not math.isfinite(radius):  # dispersed to infinity: no potential left to change
            return np.zeros(r.shape)
        s = np.hypot(r, radius)  # no overflow for a huge radius
        return -G * mass_rate / s + G * mass * (radius / s) * (radius_rate / s) / s

    def sample_positions(self, n, radius, rng):
        return plummer.sample_positions(n, radius, rng, r_max_fraction=R_MAX_FRACTION)

    def equilibrium_velocities(self, pos, mass, radius, rng):
        """From the Plummer distribution function f ~ (-E)^(7/2) (exact)."""
        pos = np.asarray(pos, dtype=float)
        s = np.sqrt(np.sum(pos * pos, axis=1) + radius * radius)
        v_esc = np.sqrt(2.0 * G * mass / s)
        speed = v_esc * _plummer_speed_fractions(pos.shape[0], rng)
        return speed[:, None] * _isotropic_unit_vectors(pos.shape[0], rng)


def _plummer_speed_fractions(n, rng):
    """q = v / v_esc from g(q) = q^2 (1 - q^2)^(7/2) by rejection (max g < 0.1)."""
    out = np.empty(n)
    filled = 0
    while filled < n:
        k = max(2 * (n - filled), 16)
        q = rng.uniform(0.0, 1.0, size=k)
        y = rng.uniform(0.0, 0.1, size=k)
        accepted = q[y < q**2 * (1.0 - q**2) ** 3.5]
        take = min(accepted.size, n - filled)
        out[filled : filled + take] = accepted[:take]
        filled += take
    return out


class Hernquist(RadialProfile, family.Hernquist):
    """The Hernquist (1990) sphere, rho = M a / (2 pi r (r + a)^3).

    Density, mass, potential and radii are
    :class:`dcaf_extract.models.profiles.Hernquist`'s; the acceleration
    -G M x / (r (r + a)^2) and the rest are the general forms.
    """

    name = "hernquist"
