"""Gas backgrounds for the N-body runs: a radial profile with a time law.

A :class:`Background` (docs/method.md section 2.1) is a spherical gas profile about the origin
(:mod:`dcaf_sim.gas.profiles`; Plummer: Phi = -G M / sqrt(r^2 + a^2)) whose mass
M_pl(t) and scale radius R_pl(t) follow a time law (:mod:`dcaf_sim.gas.laws`:
static, decaying, the two-phase law of section 1.4, or a table continued past
its end, :mod:`dcaf_sim.gas.tabulated`). The law is taken for the profile: a
two-phase law's R_pl(t_ge) is the one of the background's profile (docs/method.md
section 2.1.2). Profiles and laws are named in
:data:`dcaf_sim.gas.PROFILES` and :data:`dcaf_sim.gas.LAWS`; a ``[gas]`` table
names one of each (``profile`` defaults to "plummer") with the law's keys
(:mod:`dcaf_sim.gas.schema`), and :func:`background_from_dict` builds it.

The Plummer backgrounds of the paper have short constructors:
:class:`StaticPlummer`, :class:`DecayingPlummer`, :class:`ParameterizedPlummer`,
:class:`TabulatedPlummer` (each a Background with the Plummer profile).

Units: positions pc, masses Msun, times Myr, potentials (km/s)^2,
accelerations (km/s)^2 / pc. Times are on the RUN clock: t = 0 is t0, the time
of the first star (the extraction tables already count from t0; a
:class:`~dcaf_extract.models.gasmodel.TwoPhaseGasModel` with t0 != 0 is shifted).

Energy budget: with E = T + W_stars + sum_i m_i Phi(x_i, t), the background
does work on the stars at the rate dW/dt = sum_i m_i dPhi/dt(x_i, t)
(:func:`work_rate`; the partial time derivative at fixed position,
:meth:`Background.dphi_dt`, is analytic). E(t) - W(t) is conserved. Where the
potential jumps (instantaneous removal, tau_M = 0) the rate is a delta function
and is not representable: use :meth:`Background.potential_change`
(Phi(x, t2) - Phi(x, t1) at fixed x), which is exact across a jump; the jump
times are :attr:`Background.breakpoints`.

Serialisation: ``to_dict()`` gives ``profile``, ``law`` and their keys (the
names of the run config's ``[gas]`` table); :func:`background_from_dict`
rebuilds the object (round trip exact), also from records written with the
former names (:func:`dcaf_sim.gas.schema.upgrade_gas_table`).
"""

import math

import numpy as np

from dcaf_sim.gas.laws import DecayingLaw, StaticLaw, TwoPhaseLaw, scalar_or_array
from dcaf_sim.gas.profiles import Plummer
from dcaf_sim.gas.schema import TABLE_AFTER, split_gas_table, upgrade_gas_table
from dcaf_sim.gas.tabulated import CONTINUATION_KEYS, TabulatedLaw

__all__ = [
    "Background",
    "StaticPlummer",
    "DecayingPlummer",
    "ParameterizedPlummer",
    "TabulatedPlummer",
    "TABLE_AFTER",
    "CONTINUATION_KEYS",
    "background_from_dict",
    "from_benchmark",
    "from_gas_table",
    "work_rate",
]


def _positions(pos):
    pos = np.asarray(pos, dtype=float)
    if pos.shape[-1:] != (3,):
        raise ValueError(f"positions must have shape (..., 3) in pc, got shape {pos.shape}")
    return pos


def _time(t):
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"time must be finite, got {t!r}")
    return t


class Background:
    """A radial gas profile whose mass and scale radius follow a time law.

    Parameters
    ----------
    profile : dcaf_sim.gas.profiles.RadialProfile
    law : dcaf_sim.gas.laws.TimeLaw
        Taken for this profile (:meth:`~dcaf_sim.gas.laws.TimeLaw.for_profile`): a
        two-phase law's R_pl(t_ge) is then the one of this profile.
    """

    def __init__(self, profile, law):
        self.profile = profile
        self.law = law.for_profile(profile)

    # -- the law ----------------------------------------------------------------------
    def mass(self, t):
        """Gas mass M_pl(t), Msun (vectorised over ``t``, Myr on the run clock)."""
        return self.law.mass(t)

    def scale_radius(self, t):
        """Scale radius R_pl(t), pc."""
        return self.law.scale_radius(t)

    def mass_rate(self, t):
        """dM_pl/dt, Msun/Myr (right-hand derivative at a kink)."""
        return self.law.mass_rate(t)

    def radius_rate(self, t):
        """dR_pl/dt, pc/Myr (right-hand derivative at a kink)."""
        return self.law.radius_rate(t)

    @property
    def breakpoints(self):
        """Times (Myr) where M_pl or R_pl change non-smoothly (kinks or jumps), sorted."""
        return self.law.breakpoints

    # -- the profile at time t ------------------------------------------------------
    def _state(self, t):
        t = _time(t)
        return float(self.law.mass(t)), float(self.law.scale_radius(t))

    def potential(self, pos, t):
        """Specific potential (km/s)^2 at positions ``pos`` (..., 3) pc at time ``t`` Myr."""
        pos = _positions(pos)
        m, a = self._state(t)
        return self.profile.potential(np.linalg.norm(pos, axis=-1), m, a)

    def acceleration(self, pos, t):
        """Acceleration (km/s)^2/pc, shape of ``pos`` (..., 3) pc, at time ``t`` Myr."""
        pos = _positions(pos)
        m, a = self._state(t)
        return self.profile.acceleration(pos, m, a)

    def enclosed_mass(self, r, t):
        """Gas mass (Msun) inside radius ``r`` (pc) at time ``t`` (Myr)."""
        m, a = self._state(t)
        return scalar_or_array(self.profile.enclosed_mass(r, m, a))

    def density(self, r, t):
        """Gas density (Msun/pc^3) at radius ``r`` (pc) at time ``t`` (Myr)."""
        m, a = self._state(t)
        return scalar_or_array(self.profile.density(r, m, a))

    def dphi_dt(self, pos, t):
        """Partial time derivative of the potential at fixed position, (km/s)^2/Myr.

        Analytic from the rates of the law (right-hand rates at a kink; a jump, as for
        tau_M = 0, contributes nothing here: see :meth:`potential_change`).
        """
        pos = _positions(pos)
        t = _time(t)
        m, a = self._state(t)
        m_rate, a_rate = float(self.law.mass_rate(t)), float(self.law.radius_rate(t))
        return self.profile.potential_rate(np.linalg.norm(pos, axis=-1), m, a, m_rate, a_rate)

    def potential_change(self, pos, t1, t2):
        """Phi(x, t2) - Phi(x, t1) at fixed positions, (km/s)^2; exact across jumps.

        sum_i m_i potential_change(x_i, t1, t2) is the work the background does on
        stars held at x_i between t1 and t2 (the operator-split estimate of the
        work over a step; it includes instantaneous removal).
        """
        return self.potential(pos, t2) - self.potential(pos, t1)

    def timescale(self, t):
        """Shortest of R/|dR/dt| and M/|dM/dt| at ``t`` (Myr); inf where static.

        Vectorised over ``t``. A jump (tau_M = 0 at t_ge) has no rate: look at
        :attr:`breakpoints` for it.
        """
        t = np.asarray(t, dtype=float)
        m, a = self.mass(t), self.scale_radius(t)
        m_rate, a_rate = np.abs(self.mass_rate(t)), np.abs(self.radius_rate(t))
        with np.errstate(divide="ignore", invalid="ignore"):
            tm = np.where(m_rate > 0, m / np.where(m_rate > 0, m_rate, 1.0), np.inf)
            ta = np.where(a_rate > 0, a / np.where(a_rate > 0, a_rate, 1.0), np.inf)
        return scalar_or_array(np.minimum(tm, ta))

    def dynamical_time(self, t):
        """The profile's dynamical time at ``t`` (Myr; inf without gas), vectorised."""
        t = np.asarray(t, dtype=float)
        return self.profile.dynamical_time(self.mass(t), self.scale_radius(t))

    # -- records ----------------------------------------------------------------------
    def to_dict(self):
        """``profile``, ``law`` and their keys (round trip: :func:`background_from_dict`)."""
        return {
            "profile": self.profile.name,
            **self.profile.to_dict(),
            "law": self.law.name,
            **self.law.to_dict(),
        }

    def __eq__(self, other):
        if not isinstance(other, Background):
            return NotImplemented
        return self.profile == other.profile and self.law == other.law

    def __hash__(self):
        return id(self)

    def __repr__(self):
        return f"Background({self.profile!r}, {self.law!r})"


def _with_names(make, names):
    """``make()``; its ValueError says which keyword of a short constructor was wrong."""
    try:
        return make()
    except ValueError as exc:
        raise ValueError(f"{exc} ({names})") from None


class StaticPlummer(Background):
    """A Plummer sphere of constant ``mass`` (Msun, >= 0; 0 is no gas) and
    ``scale_radius`` (pc, > 0)."""

    def __init__(self, mass, scale_radius):
        law = _with_names(
            lambda: StaticLaw(M0=mass, R_pl0=scale_radius), "mass is M0, scale_radius is R_pl0"
        )
        super().__init__(Plummer(), law)


class DecayingPlummer(Background):
    """A Plummer of fixed ``scale_radius`` (pc) whose ``mass`` (Msun) decays after t_ge
    (Myr) with e-folding time tau_M (Myr; 0: instantaneous removal)."""

    def __init__(self, mass, scale_radius, t_ge, tau_M):
        law = _with_names(
            lambda: DecayingLaw(M0=mass, R_pl0=scale_radius, t_ge=t_ge, tau_M=tau_M),
            "mass is M0, scale_radius is R_pl0",
        )
        super().__init__(Plummer(), law)


class ParameterizedPlummer(Background):
    """The two-phase law of docs/method.md section 1.4 as a Plummer background.

    Parameters
    ----------
    two_phase : dcaf_extract.models.gasmodel.TwoPhaseGasModel
        On its own clock; the run clock is shifted so that t = 0 is its t0.
    """

    def __init__(self, two_phase):
        super().__init__(Plummer(), TwoPhaseLaw.from_two_phase(two_phase))

    @classmethod
    def from_parameters(cls, **values):
        """From the section 1.4 keys (M0, R_pl0, t_ge, F_ret_max, t_exp, f_cal, Mdot),
        times in Myr since t0."""
        bg = cls.__new__(cls)
        Background.__init__(bg, Plummer(), TwoPhaseLaw(**values))
        return bg

    @classmethod
    def from_benchmark(cls, benchmark):
        """From a ``benchmark.ecsv`` row (dict); other columns are ignored."""
        bg = cls.__new__(cls)
        Background.__init__(bg, Plummer(), TwoPhaseLaw.from_benchmark(benchmark))
        return bg


class TabulatedPlummer(Background):
    """A Plummer whose M_pl(t), R_pl(t) come from a table (:mod:`dcaf_sim.gas.tabulated`).

    Parameters
    ----------
    t, M_pl, R_pl : array_like
        Times (Myr since t0, increasing), masses (Msun), scale radii (pc).
    after : {"parameterized", "hold", "error"}
    continuation : ParameterizedPlummer, TwoPhaseLaw or dict, optional
        The two-phase law continuing the table (needed with "parameterized").
    """

    def __init__(self, t, M_pl, R_pl, *, after="parameterized", continuation=None):
        law = TabulatedLaw(t, M_pl, R_pl, after=after, continuation=continuation)
        super().__init__(Plummer(), law)

    @classmethod
    def from_gas_table(cls, table, *, after="parameterized", continuation=None):
        """From ``read_gas_table`` output: dict with t (Myr since t0), M_pl, R_pl."""
        missing = [k for k in ("t", "M_pl", "R_pl") if k not in table]
        if missing:
            raise ValueError(f"gas table lacks column(s) {', '.join(missing)}")
        return cls(
            table["t"], table["M_pl"], table["R_pl"], after=after, continuation=continuation
        )


def background_from_dict(d):
    """Build a background from ``to_dict()`` output or a ``[gas]``-like dict.

    Keys: ``law`` (a :data:`dcaf_sim.gas.LAWS` name), ``profile`` (default
    "plummer") and the law's keys (:mod:`dcaf_sim.gas.schema`; e.g. static: M0
    (Msun), R_pl0 (pc); decaying: M0, R_pl0, t_ge, tau_M (Myr); parameterized: M0,
    R_pl0, t_ge, F_ret_max, t_exp, optional f_cal, Mdot (Msun/Myr); tabulated: t,
    M_pl, R_pl arrays or ``table`` (a gas_table.ecsv or its directory), optional
    ``after`` and ``continuation``). ``t_ff`` and a ``t_ge`` the law does not take
    are accepted and not used. Times in Myr since t0. Unknown or missing keys raise
    ValueError naming them.
    """
    if not isinstance(d, dict):
        raise ValueError(f"background description must be a mapping, got {type(d).__name__}")
    profile_cls, law_cls, profile_values, law_values, _ = split_gas_table(upgrade_gas_table(d))
    return Background(profile_cls(**profile_values), law_cls.from_dict(law_values))


def from_benchmark(benchmark):
    """The two-phase Plummer background of a benchmark row (dict)."""
    return ParameterizedPlummer.from_benchmark(benchmark)


def from_gas_table(table, *, after="parameterized", continuation=None):
    """The tabulated Plummer background of a gas table (dict t, M_pl, R_pl)."""
    return TabulatedPlummer.from_gas_table(table, after=after, continuation=continuation)


def work_rate(background, pos, mass, t):
    """dW/dt = sum_i m_i dPhi/dt(x_i, t): power the background puts into the stars.

    Parameters
    ----------
    background : Background
    pos : array_like, (n, 3)
        Star positions, pc.
    mass : array_like, (n,)
        Star masses, Msun.
    t : float
        Time, Myr (run clock).

    Returns
    -------
    float
        Msun (km/s)^2 / Myr. Integrate over time for the work W(t);
        E - W is conserved.
    """
    mass = np.asarray(mass, dtype=float)
    return float(np.sum(mass * background.dphi_dt(pos, t)))
