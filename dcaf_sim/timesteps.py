"""The Bridge timestep rule (docs/method.md section 2.3.4), pure numpy.

Both the Bridge step and the N-body step are exact powers of two in Myr, and
the Bridge step is an integer multiple of the N-body step. With the 1-Myr
converter of :mod:`dcaf_sim.integrators` every such step is exact in the
code's internal units too, so block timesteps stay commensurate with the
current time after every kick (docs/method.md section 2.3). ph4 chooses its
own block steps (powers of two in its units, i.e. in Myr) and ends every
evolve synchronised; PeTar's fixed tree step ``dt_soft`` is a power of two no
longer than the smallest Bridge step of a run segment
(:mod:`dcaf_sim.integrators.petar_parameters`).

The rule ("auto")
-----------------
For each output interval [t_a, t_b] the Bridge step is chosen from the
background and from the planned stars (both known before the run, so a
restart chooses the same steps):

    t_dyn(t)   = sqrt(R_pl^3 / (G M_pl))        (1 / the orbital frequency in
                                                 the Plummer core; inf without gas;
                                                 another profile may give its own)
    t_scale(t) = background.timescale(t)        (shortest of R/|dR/dt|, M/|dM/dt|)
    t_cross    = R_h / sigma_1D of the stars of the BirthPlan (all of them, at
                 their birth positions and velocities; counts while M_pl > 0)
    dt         = 2^floor(log2(eta * min(t_dyn, sqrt(t_dyn * t_scale), t_cross)))

minimised over ``n_samples`` times in [t_a, t_b] (and just after each
breakpoint of the background inside it), then clipped to [dt_min, dt_max].
Reasoning: the leading errors of a kick-drift-kick splitting in a potential
with orbital frequency omega = 1/t_dyn that changes on a timescale tau are of
relative size (omega dt)^2 and omega dt^2 / tau; both stay below eta^2 with
this dt. The stars' mutual forces are inside the N-body code, but the
splitting error also contains the commutator of the gas kick with the stars'
own motion, of relative size (dt / t_cross)^2: so the step resolves the
stars' crossing time as long as there is gas. Without gas (M_pl = 0) dt
reaches dt_max.

Defaults: eta = 0.1 (:data:`DEFAULT_ETA`), dt_min = 2^-12 Myr, dt_max = the
output cadence. For the grid's t_ff = 1 Myr models this gives 1/64 Myr at the
peak of the collapse (the fixed step of the "One grid realization" table of
docs/benchmarks.md, at 2.4x the CPU of the rule there). The
convergence test in ``tests/sim/runner/test_timesteps_convergence.py`` is the
proof that halving the step changes R_h(t) less than the
realization-to-realization scatter.
"""

import math

import numpy as np

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN, MYR_PER_PC_PER_KMS

__all__ = [
    "crossing_time",
    "DEFAULT_ETA",
    "DEFAULT_DT_MIN",
    "G_PC3_PER_MSUN_MYR2",
    "is_power_of_two",
    "floor_power_of_two",
    "check_power_of_two",
    "dynamical_time",
    "bridge_step",
]

#: accuracy parameter of the rule
DEFAULT_ETA = 0.1
#: smallest Bridge step the rule returns, Myr
DEFAULT_DT_MIN = 2.0**-12
#: G in pc^3 / (Msun Myr^2)
G_PC3_PER_MSUN_MYR2 = G_PC_KMS2_PER_MSUN / MYR_PER_PC_PER_KMS**2


def is_power_of_two(x):
    """True when ``x`` (a float, Myr) is exactly 2^k for an integer k."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        return False
    return math.isfinite(x) and x > 0 and math.frexp(x)[0] == 0.5


def floor_power_of_two(x):
    """The largest 2^k <= x (x > 0, finite)."""
    x = float(x)
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"floor_power_of_two needs a positive finite number, got {x!r}")
    _mantissa, exponent = math.frexp(x)  # x = m 2^e, 0.5 <= m < 1
    return math.ldexp(1.0, exponent - 1)


def check_power_of_two(name, x):
    """Return ``float(x)`` or raise ValueError naming ``name`` if it is not 2^k."""
    if not is_power_of_two(x):
        raise ValueError(f"{name} must be a power of two in Myr (e.g. 1/64 = 0.015625), got {x!r}")
    return float(x)


def dynamical_time(mass, scale_radius):
    """sqrt(a^3 / (G M)) in Myr for a Plummer of ``mass`` Msun and ``scale_radius`` pc.

    Vectorised; inf where the mass is 0 (or the radius so large that R^3 overflows).
    """
    m = np.asarray(mass, dtype=float)
    a = np.asarray(scale_radius, dtype=float)
    with np.errstate(divide="ignore", over="ignore"):  # dispersed gas: R^3 may overflow to inf
        out = np.sqrt(a**3 / (G_PC3_PER_MSUN_MYR2 * m))
    return out[()] if out.ndim == 0 else out


def bridge_step(
    background,
    t_start,
    t_stop,
    *,
    eta=DEFAULT_ETA,
    dt_min=DEFAULT_DT_MIN,
    dt_max,
    t_cross=math.inf,
    n_samples=17,
):
    """The Bridge step (Myr, a power of two) for the interval [t_start, t_stop].

    Parameters
    ----------
    background : dcaf_sim.gas.background.Background
        Needs mass(t), scale_radius(t), timescale(t) (vectorised) and
        optionally ``breakpoints`` and ``dynamical_time(t)`` (its profile's; else
        the Plummer form :func:`dynamical_time`).
    t_start, t_stop : float
        The interval, Myr on the run clock.
    eta : float
        Accuracy parameter (> 0).
    dt_min, dt_max : float
        Bounds, powers of two in Myr, dt_min <= dt_max.
    t_cross : float
        Crossing time of the stars, Myr (inf: not constrained); it applies at
        the sampled times where the gas mass is positive.
    n_samples : int
        Number of equally spaced times sampled in the interval.

    Returns
    -------
    float
        2^floor(log2(eta min(t_dyn, sqrt(t_dyn t_scale), t_cross))) clipped to
        [dt_min, dt_max] (module docstring).
    """
    if not eta > 0:
        raise ValueError(f"eta must be positive, got {eta!r}")
    dt_min = check_power_of_two("dt_min", dt_min)
    dt_max = check_power_of_two("dt_max", dt_max)
    if dt_min > dt_max:
        raise ValueError(f"dt_min ({dt_min}) must not exceed dt_max ({dt_max})")
    times = list(np.linspace(float(t_start), float(t_stop), max(int(n_samples), 2)))
    for b in getattr(background, "breakpoints", ()):
        if t_start <= b < t_stop:
            times.append(float(np.nextafter(b, np.inf)))
    times = np.asarray(times)
    mass = np.asarray(background.mass(times), dtype=float)
    if hasattr(background, "dynamical_time"):  # the gas profile's own
        t_dyn = np.asarray(background.dynamical_time(times), dtype=float)
    else:
        t_dyn = np.asarray(dynamical_time(mass, background.scale_radius(times)))
    t_scale = np.asarray(background.timescale(times), dtype=float)
    with np.errstate(invalid="ignore"):
        mixed = np.sqrt(t_dyn * t_scale)
    mixed = np.where(np.isnan(mixed), np.inf, mixed)  # 0 * inf: no gas, no constraint
    stars = np.where(mass > 0, float(t_cross), np.inf)
    limit = float(np.min(np.minimum(np.minimum(t_dyn, mixed), stars)))
    if not math.isfinite(limit):
        return dt_max
    if limit <= 0:
        return dt_min
    return min(max(floor_power_of_two(eta * limit), dt_min), dt_max)


def crossing_time(mass, position, velocity):
    """R_h / sigma_1D (Myr) of stars about their centre of mass; inf for < 2 stars.

    Parameters
    ----------
    mass : (n,) Msun; position : (n, 3) pc; velocity : (n, 3) km/s
    """
    m = np.asarray(mass, dtype=float)
    if m.size < 2:
        return math.inf
    x = np.asarray(position, dtype=float)
    v = np.asarray(velocity, dtype=float)
    r = np.linalg.norm(x - np.average(x, axis=0, weights=m), axis=1)
    order = np.argsort(r)
    cum = np.cumsum(m[order]) / m.sum()
    r_h = float(np.interp(0.5, cum, r[order]))
    dv = v - np.average(v, axis=0, weights=m)
    sigma = math.sqrt(float(np.average(np.sum(dv * dv, axis=1), weights=m)) / 3.0)
    if sigma == 0.0 or r_h == 0.0:
        return math.inf
    return MYR_PER_PC_PER_KMS * r_h / sigma
