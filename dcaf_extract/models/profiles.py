"""Spherical density profiles of mass M and scale radius a: the one family every model uses.

A :class:`RadialProfile` is a homologous family of spherical profiles about the
origin, fixed by a total mass M (Msun) and a scale radius a (pc):
rho(r; M, a) = M / a^3 f(r / a), so that the enclosed fraction g(r; a) = M(<r) / M
depends on r / a only. A member declares

- :meth:`~RadialProfile.density` rho(r; M, a), Msun / pc^3;
- :meth:`~RadialProfile.enclosed_fraction` g(r; a) or
  :meth:`~RadialProfile.enclosed_mass` M g(r; a), Msun (each has the other as its
  general form: a member defines one);
- :meth:`~RadialProfile.potential` Phi(r; M, a), (km/s)^2, zero at infinity;

and has general forms, which a closed form may replace, of

- :meth:`~RadialProfile.lagrangian_radius`, the radius enclosing a mass fraction f
  (the inverse of g, by bisection in ln r to double precision);
- :meth:`~RadialProfile.half_mass_radius` r_h(a), and its inverse
  :meth:`~RadialProfile.radius_for_half_mass`;
- :meth:`~RadialProfile.scale_radius_enclosing`, the scale radius at which the
  profile holds the fraction f inside a given radius (g(r; a) = f solved for a:
  a = r / L(f; 1), L the Lagrangian radius of unit scale);
- :meth:`~RadialProfile.plummer_equivalent_radius`, the scale radius of the Plummer
  sphere with the same half-mass radius, r_h(a) / 1.30477 (the radius the paper's
  Plummer-specific normalisations take for another profile: docs/method.md
  section 2.1.2).

:class:`Plummer` (closed forms: the functions of :mod:`dcaf_extract.models.plummer`)
and :class:`Hernquist` (Hernquist 1990) are members. The two-phase gas model
(:mod:`dcaf_extract.models.gasmodel`), the N-body backgrounds
(:mod:`dcaf_sim.gas.profiles`, which add the dynamics to these classes), the grid's
Table 2 models and the synthetic clouds (:mod:`dcaf_extract.models.clouds`) all go
through this family. Pure numpy; every function is vectorised over ``r``. Units:
r pc, M Msun, potentials (km/s)^2; G is :data:`dcaf_extract.constants.G_PC_KMS2_PER_MSUN`.
"""

import numpy as np

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN
from dcaf_extract.models import plummer

__all__ = [
    "FAMILY",
    "G",
    "Hernquist",
    "PLUMMER",
    "Plummer",
    "RadialProfile",
    "profile_named",
]

G = G_PC_KMS2_PER_MSUN

#: ln r / a range the numerical Lagrangian radius searches (r / a from 1e-300 to 1e300)
_LN_X_LIMIT = 690.0
#: bisection steps after the bracket: 2^-64 of its width, below double precision
_BISECTIONS = 64


def _fractions(fraction):
    """``fraction`` as a float array, checked to lie in (0, 1)."""
    f = np.asarray(fraction, dtype=float)
    if np.any(~((f > 0) & (f < 1))):
        raise ValueError(f"mass fraction must lie in (0, 1), got {fraction!r}")
    return f


class RadialProfile:
    """A homologous spherical profile of mass M (Msun) and scale radius a (pc).

    The module docstring lists what a member declares and what has a general form.

    Parameters
    ----------
    **values
        Shape parameters; a member without any (as here) refuses them.
    """

    #: name of the profile (``[gas] profile`` in dcaf_sim)
    name = ""

    def __init__(self, **values):
        if values:
            raise ValueError(
                f"profile {self.name!r} takes no shape parameters, got {sorted(values)}"
            )
        self.values = {}

    # -- declared by a member -------------------------------------------------------------
    def density(self, r, mass, radius):
        """Density (Msun / pc^3) at radius ``r`` (pc) of the profile of ``mass`` and ``radius``."""
        raise NotImplementedError

    def enclosed_fraction(self, r, radius):
        """g(r; a): the fraction of the mass inside radius ``r`` (pc), for scale ``radius``."""
        if type(self).enclosed_mass is RadialProfile.enclosed_mass:
            raise NotImplementedError(
                f"{type(self).__name__} defines no enclosed fraction or mass"
            )
        return self.enclosed_mass(r, 1.0, radius)

    def enclosed_mass(self, r, mass, radius):
        """Mass (Msun) inside radius ``r`` (pc): M g(r; a)."""
        if type(self).enclosed_fraction is RadialProfile.enclosed_fraction:
            raise NotImplementedError(
                f"{type(self).__name__} defines no enclosed fraction or mass"
            )
        return mass * np.asarray(self.enclosed_fraction(r, radius), dtype=float)

    def potential(self, r, mass, radius):
        """Specific potential ((km/s)^2) at radius ``r`` (pc), zero at infinity."""
        raise NotImplementedError

    # -- general forms ----------------------------------------------------------------------
    def lagrangian_radius(self, fraction, radius):
        """Radius (pc) enclosing mass ``fraction`` (0 < f < 1) for scale ``radius`` (pc).

        The inverse of :meth:`enclosed_fraction`; in general by bisection in ln(r / a).

        Raises
        ------
        ValueError
            If a fraction is not in (0, 1).
        """
        return radius * self._unit_lagrangian_radius(_fractions(fraction))

    def half_mass_radius(self, radius):
        """Half-mass radius (pc) for scale ``radius`` (pc)."""
        return self.lagrangian_radius(0.5, radius)

    def radius_for_half_mass(self, half_mass_radius):
        """The scale radius (pc) whose half-mass radius is ``half_mass_radius`` (pc)."""
        return np.asarray(half_mass_radius, dtype=float) / self.half_mass_radius(1.0)

    def scale_radius_enclosing(self, fraction, r):
        """The scale radius a (pc) at which the fraction ``fraction`` lies inside ``r`` (pc).

        g(r; a) = f solved for a: a = r / L(f; 1), L the Lagrangian radius of unit scale
        (the profile is homologous).

        Raises
        ------
        ValueError
            If a fraction is not in (0, 1): no scale radius puts it inside ``r``.
        """
        return np.asarray(r, dtype=float) / self._unit_lagrangian_radius(_fractions(fraction))

    def plummer_equivalent_radius(self, radius):
        """Scale radius (pc) of the Plummer sphere with this profile's half-mass radius."""
        return np.asarray(self.half_mass_radius(radius), dtype=float) / (
            plummer.HALF_MASS_OVER_SCALE
        )

    def _unit_lagrangian_radius(self, f):
        """x with g(x; 1) = f, for checked fractions ``f``: bisection in ln x, vectorised."""
        f = np.asarray(f, dtype=float)
        flat = f.ravel()
        lo = np.full(flat.shape, -1.0)
        hi = np.full(flat.shape, 1.0)

        def g(ln_x, where):
            return np.asarray(self.enclosed_fraction(np.exp(ln_x[where]), 1.0), dtype=float)

        for ln_x, below, step in ((lo, True, -4.0), (hi, False, 4.0)):
            # move each end out until it brackets f: g(e^lo) < f <= g(e^hi)
            todo = np.ones(flat.shape, dtype=bool)
            while np.any(todo):
                value = g(ln_x, todo)
                wrong = (value >= flat[todo]) if below else (value < flat[todo])
                idx = np.flatnonzero(todo)
                todo[idx[~wrong]] = False
                ln_x[idx[wrong]] += step
                if np.any(np.abs(ln_x[todo]) > _LN_X_LIMIT):
                    raise ValueError(
                        f"{type(self).__name__}: no radius within 1e+-300 scale radii encloses "
                        f"the mass fraction(s) {flat[todo & (np.abs(ln_x) > _LN_X_LIMIT)]}"
                    )
        every = np.ones(flat.shape, dtype=bool)
        for _ in range(_BISECTIONS):
            mid = 0.5 * (lo + hi)
            inside = g(mid, every) >= flat
            hi = np.where(inside, mid, hi)
            lo = np.where(inside, lo, mid)
        return np.exp(0.5 * (lo + hi)).reshape(f.shape)

    # -- records ----------------------------------------------------------------------------
    def to_dict(self):
        """Its shape parameters (none for most profiles)."""
        return dict(self.values)

    def __eq__(self, other):
        if not isinstance(other, RadialProfile):
            return NotImplemented
        return self.name == other.name and self.to_dict() == other.to_dict()

    def __hash__(self):
        return hash((self.name, tuple(sorted(self.to_dict().items()))))

    def __repr__(self):
        params = ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items())
        return f"{type(self).__name__}({params})"


class Plummer(RadialProfile):
    """The Plummer sphere, rho = 3 M / (4 pi a^3) (1 + r^2/a^2)^(-5/2) (closed forms).

    g(r; a) = r^3 / (r^2 + a^2)^(3/2), Phi = -G M / sqrt(r^2 + a^2),
    r_h = a / sqrt(2^(2/3) - 1) = 1.30477 a: the functions of
    :mod:`dcaf_extract.models.plummer`, finite for any scale radius up to inf.
    """

    name = "plummer"

    def density(self, r, mass, radius):
        return plummer.density(r, mass, radius)

    def enclosed_fraction(self, r, radius):
        return plummer.enclosed_fraction(r, radius)

    def enclosed_mass(self, r, mass, radius):
        return plummer.enclosed_mass(r, mass, radius)

    def potential(self, r, mass, radius):
        return plummer.potential(r, mass, radius, G=G)

    def lagrangian_radius(self, fraction, radius):
        """a / sqrt(f^(-2/3) - 1), pc."""
        return plummer.lagrangian_radius(fraction, radius)

    def half_mass_radius(self, radius):
        """1.30477 a, pc."""
        return plummer.HALF_MASS_OVER_SCALE * np.asarray(radius, dtype=float)

    def scale_radius_enclosing(self, fraction, r):
        """r sqrt(f^(-2/3) - 1), pc (paper eq. 9 with f = f_cal F_ret,max)."""
        _fractions(fraction)
        # a float stays one: f^(-2/3) by the same power function as plummer's other forms
        f = fraction if isinstance(fraction, float) else np.asarray(fraction, dtype=float)
        return (r if isinstance(r, float) else np.asarray(r, dtype=float)) * np.sqrt(
            f ** (-2.0 / 3.0) - 1.0
        )

    def plummer_equivalent_radius(self, radius):
        """The scale radius itself, pc."""
        return np.asarray(radius, dtype=float)


class Hernquist(RadialProfile):
    """The Hernquist (1990) sphere, rho = M a / (2 pi r (r + a)^3) (closed forms).

    M(<r) = M r^2 / (r + a)^2, Phi = -G M / (r + a), r_h = (1 + sqrt 2) a; the
    Lagrangian radius of f is a sqrt(f) / (1 - sqrt(f)). Finite, without overflow,
    for any scale radius up to inf (the density is infinite at r = 0, the cusp).
    """

    name = "hernquist"

    def density(self, r, mass, radius):
        r = np.asarray(r, dtype=float)
        a = np.asarray(radius, dtype=float)
        s = r + a
        with np.errstate(divide="ignore", invalid="ignore"):  # r = 0: the cusp
            # M a / (2 pi r s^3) in an order that neither overflows nor gives inf / inf
            rho = mass / (2.0 * np.pi * r * s) / s / (1.0 + r / a)
        return np.where(np.isinf(s), 0.0, rho)  # dispersed (a = inf) or at infinity

    def enclosed_fraction(self, r, radius):
        r = np.asarray(r, dtype=float)
        return (r / (r + np.asarray(radius, dtype=float))) ** 2

    def potential(self, r, mass, radius):
        return -G * mass / (np.asarray(r, dtype=float) + np.asarray(radius, dtype=float))

    def lagrangian_radius(self, fraction, radius):
        """a sqrt(f) / (1 - sqrt(f)), pc."""
        s = np.sqrt(_fractions(fraction))
        return radius * s / (1.0 - s)

    def half_mass_radius(self, radius):
        """(1 + sqrt 2) a, pc."""
        return (1.0 + np.sqrt(2.0)) * np.asarray(radius, dtype=float)

    def scale_radius_enclosing(self, fraction, r):
        """r (1 - sqrt(f)) / sqrt(f), pc."""
        s = np.sqrt(_fractions(fraction))
        return np.asarray(r, dtype=float) * (1.0 - s) / s


#: the built-in profile of the two-phase model and of a record that names none
PLUMMER = Plummer()

#: the family's built-in members: name -> class
FAMILY = {"plummer": Plummer, "hernquist": Hernquist}


def profile_named(name):
    """The built-in profile object of ``name`` (:data:`FAMILY`), or ``name`` if a profile.

    Raises
    ------
    ValueError
        If ``name`` is neither a profile nor the name of a built-in one.
    """
    if isinstance(name, RadialProfile):
        return name
    try:
        return FAMILY[name]()
    except (KeyError, TypeError):
        raise ValueError(
            f"profile must be a RadialProfile or one of {sorted(FAMILY)}, got {name!r}"
        ) from None
