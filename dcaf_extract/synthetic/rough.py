"""The rough synthetic series: what a real STARFORGE or TORCH run does that the ideal one does not.

:func:`dcaf_extract.synthetic.write_series` with ``realism="rough"`` builds its series
from a :class:`Roughness` (defaults in brackets):

- **cloud**: a Gaussian (or uniform) sphere, not a Plummer one ["gaussian"]. Its mass
  and half-mass radius follow the two-phase law given as ``gas`` (the law's M_pl(t),
  and the half-mass radius 1.305 R_pl(t) of its Plummer sphere: :mod:`dcaf_extract.models.clouds`);
- **density fluctuations**: rho(x) = rho_cloud(r) F(x), F log-normal with
  sigma(ln rho) = ``sigma_lnrho`` [1.0] and smoothing length ``fluctuation_length``
  [0.05 of the half-mass radius at t0], drawn afresh for every snapshot (new gas
  particles, a new field: no sampling noise frozen in time);
- **centre**: off the box centre by ``offset`` [1.5 R_pl0, a seeded direction] at t0
  and drifting at ``drift_kms`` [1 km/s, a seeded direction]; gas and stars move with it;
- **potential**: the cloud's own plus the stars' (STARFORGE ``Potential``); TORCH keeps
  the gas self-gravity in ``gpot`` and writes the stars' and sinks' softened potential
  in ``bgpt``, as TORCH does. The fluctuations' own potential is left out;
- **stars**: born as in docs/method.md section 2.2 (``stars``), except that a fraction
  ``subcluster_fraction`` [0.2] of them is born in ``n_subclusters`` [3] compact
  subclusters (Plummer spheres of ``subcluster_radius`` [0.15] R_pl,* and 1-D dispersion
  ``subcluster_dispersion`` [0.2] sigma0 about centres at 0.5-1.5 R_pl,* from the cloud
  centre, each moving at a bulk velocity of 1-D dispersion sigma0 and forming its stars
  within ``subcluster_duration`` [0.25] of the star-formation span). Every star moves
  from its birth on, in the gravity of the evolving cloud (leapfrog, step
  ``orbit_step_myr``), so the first snapshot holding it sees it displaced and
  accelerated.

What "planted" means for this series is in :mod:`dcaf_extract.synthetic.planted`. Units pc, Msun,
km/s, Myr (simulation clock).
"""

import itertools
from dataclasses import asdict, dataclass

import numpy as np

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN, KMS_PER_PC_PER_MYR
from dcaf_extract.models import clouds, plummer
from dcaf_extract.snapshot import GasData, StarData

__all__ = [
    "Roughness",
    "RoughGasSource",
    "CloudField",
    "as_vector",
    "assign_subclusters",
    "cloud_centres",
    "gravity_of_cloud",
    "integrate_stars",
    "star_data",
    "stellar_mass_radius_exact",
]

_TIME_TOL_MYR = 1e-9


@dataclass(frozen=True)
class Roughness:
    """Parameters of a rough synthetic series (see the module docstring).

    Attributes
    ----------
    profile : {"uniform", "gaussian", "plummer"}
    sigma_lnrho : float
        Standard deviation of ln rho of the fluctuations (0: none).
    fluctuation_length : float or None
        Smoothing length of the fluctuations, pc; None = 0.05 of the half-mass radius
        at t0.
    offset : float or (3,) float or None
        Cloud centre minus box centre at t0, pc: a distance (seeded direction) or a
        vector; None = 1.5 R_pl0.
    drift_kms : float or (3,) float
        Velocity of the cloud centre, km/s: a speed (seeded direction) or a vector.
    subcluster_fraction : float
        Fraction of the stars (by number) born in subclusters.
    n_subclusters : int
    subcluster_radius : float
        Plummer radius of a subcluster, in units of R_pl,*.
    subcluster_dispersion : float
        1-D velocity dispersion inside a subcluster, in units of sigma0.
    subcluster_duration : float
        Span of a subcluster's births, as a fraction of the star-formation span.
    orbit_step_myr : float
        Leapfrog step of the stars' orbits, Myr.
    softening_pc : float
        Softening of the stars' and sinks' potential, pc.
    field_cells : int
        Grid cells per edge of each fluctuation field (periodic, cells of half the
        smoothing length).
    density_floor : float
        TORCH: density outside the cloud, as a fraction of the cloud's mean density
        (a FLASH grid has no empty cells).
    stellar_potential : bool
        TORCH: write the stars' and sinks' potential in ``bgpt`` (a direct sum, leaf
        cells times particles: the slow part of writing a large grid; the extraction
        reads ``gpot`` only).
    """

    profile: str = "gaussian"
    sigma_lnrho: float = 1.0
    fluctuation_length: float | None = None
    offset: object = None
    drift_kms: object = 1.0
    subcluster_fraction: float = 0.2
    n_subclusters: int = 3
    subcluster_radius: float = 0.15
    subcluster_dispersion: float = 0.2
    subcluster_duration: float = 0.25
    orbit_step_myr: float = 0.01
    softening_pc: float = 0.01
    field_cells: int = 64
    density_floor: float = 1e-6
    stellar_potential: bool = True

    def __post_init__(self):
        clouds.cloud_profile(self.profile)  # validates the name
        if self.sigma_lnrho < 0:
            raise ValueError(f"sigma_lnrho must be >= 0, got {self.sigma_lnrho!r}")
        if self.fluctuation_length is not None and not self.fluctuation_length > 0:
            raise ValueError(f"fluctuation_length must be > 0 pc, got {self.fluctuation_length}")
        if not 0 <= self.subcluster_fraction < 1:
            raise ValueError(
                f"subcluster_fraction must lie in [0, 1), got {self.subcluster_fraction!r}"
            )
        if self.n_subclusters < 1:
            raise ValueError(f"n_subclusters must be >= 1, got {self.n_subclusters!r}")
        for name in ("subcluster_radius", "orbit_step_myr", "softening_pc", "density_floor"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if not 0 < self.subcluster_duration <= 1:
            raise ValueError(
                f"subcluster_duration must lie in (0, 1], got {self.subcluster_duration!r}"
            )

    def to_dict(self):
        """JSON-ready parameters."""
        d = asdict(self)
        for k in ("offset", "drift_kms"):
            if d[k] is not None and np.ndim(d[k]):
                d[k] = [float(x) for x in d[k]]
        return d


def as_vector(value, rng, name):
    """A (3,) vector: ``value`` itself, or a seeded random direction times ``value``."""
    if np.ndim(value) == 0:
        u = rng.normal(size=3)
        return float(value) * u / np.linalg.norm(u)
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a number or three finite numbers, got {value!r}")
    return v


def cloud_centres(origin, offset, drift_kms, t0, times):
    """Cloud centre (n, 3) pc at ``times`` (Myr): origin + offset + drift (t - t0)."""
    t = np.asarray(times, dtype=float)
    return (
        np.asarray(origin, dtype=float)
        + np.asarray(offset, dtype=float)
        + np.asarray(drift_kms, dtype=float) * ((t - t0) / KMS_PER_PC_PER_MYR)[:, None]
    )


def assign_subclusters(births, roughness, rng, *, t_start, t_end):
    """Move a fraction of the stars of ``births`` into subclusters.

    Returns ``(t_birth, position, velocity, member)`` for all stars (position relative
    to the cloud centre at birth, pc; velocity in the cloud's frame, km/s; ``member`` the
    subcluster index or -1), in the order of ``births``. The first star (born at t0)
    stays in the main population.
    """
    n = births.n
    t_birth = births.t_birth.copy()
    pos = births.position.copy()
    vel = births.velocity.copy()
    member = np.full(n, -1, dtype=np.int64)
    k = roughness.n_subclusters
    n_sub = round(roughness.subcluster_fraction * n)
    if n_sub == 0 or n < 2:
        return t_birth, pos, vel, member
    r_star, sigma0 = float(births.R_pl_star), float(births.sigma0)
    chosen = 1 + rng.choice(n - 1, size=min(n_sub, n - 1), replace=False)
    member[chosen] = rng.integers(0, k, size=len(chosen))
    span = max(t_end - t_start, 0.0)
    width = roughness.subcluster_duration * span
    for j in range(k):
        sel = np.flatnonzero(member == j)
        if len(sel) == 0:
            continue
        u = rng.normal(size=3)
        centre = rng.uniform(0.5, 1.5) * r_star * u / np.linalg.norm(u)
        bulk = rng.normal(size=3) * sigma0
        start = t_start + rng.uniform(0.0, span - width) if span > width else t_start
        tb = start + rng.uniform(0.0, width, size=len(sel))
        # the subcluster's centre moves at its bulk velocity from the start of its births
        where = centre + bulk * ((tb - start) / KMS_PER_PC_PER_MYR)[:, None]
        pos[sel] = where + plummer.sample_positions(
            len(sel), roughness.subcluster_radius * r_star, rng
        )
        vel[sel] = bulk + rng.normal(size=(len(sel), 3)) * roughness.subcluster_dispersion * sigma0
        t_birth[sel] = tb
    return t_birth, pos, vel, member


def integrate_stars(t_birth, position, velocity, times, gravity, *, step):
    """Positions and velocities of stars at ``times`` (Myr), each from its birth on.

    Kick-drift-kick leapfrog on a grid of step ``step`` (Myr) that includes every
    snapshot time. A star born inside a step starts at the end of that step, moved
    ballistically from its birth (a part of one step). Before its birth a star's row is
    NaN.

    Parameters
    ----------
    t_birth : (n,) float, Myr
    position, velocity : (n, 3) float
        Absolute birth positions (pc) and velocities (km/s).
    times : (m,) float
        Output times, Myr, ascending.
    gravity : callable(t, positions (k, 3)) -> (k, 3) acceleration, (km/s)^2 / pc
    step : float, Myr

    Returns
    -------
    (positions (m, n, 3), velocities (m, n, 3))
    """
    times = np.asarray(times, dtype=float)
    t_birth = np.asarray(t_birth, dtype=float)
    n, m = len(t_birth), len(times)
    out_x = np.full((m, n, 3), np.nan)
    out_v = np.full((m, n, 3), np.nan)
    if n == 0:
        return out_x, out_v
    start = min(float(t_birth.min()), float(times[0]))
    grid = np.arange(start, float(times[-1]), step)
    grid = np.unique(np.concatenate([grid, times, [start]]))
    x = np.asarray(position, dtype=float).copy()
    v = np.asarray(velocity, dtype=float).copy()
    conv = 1.0 / KMS_PER_PC_PER_MYR  # pc per (km/s Myr)
    active = t_birth <= grid[0] + _TIME_TOL_MYR
    out = {float(t): j for j, t in enumerate(times)}

    def record(t):
        j = out.get(float(t))
        if j is not None:
            out_x[j, active] = x[active]
            out_v[j, active] = v[active]

    record(grid[0])
    for ta, tb in itertools.pairwise(grid):
        h = tb - ta
        if np.any(active):
            xa, va = x[active], v[active]
            va = va + 0.5 * h * conv * gravity(ta, xa)
            xa = xa + h * conv * va
            va = va + 0.5 * h * conv * gravity(tb, xa)
            x[active], v[active] = xa, va
        born = ~active & (t_birth <= tb + _TIME_TOL_MYR)
        if np.any(born):
            dt = (tb - t_birth[born])[:, None]
            x[born] = x[born] + dt * conv * v[born]
            active |= born
        record(tb)
    return out_x, out_v


class CloudField:
    """The rough cloud's gas at one time, about its centre (relative positions, pc).

    ``density`` is the profile's density times the fluctuation field (with a floor
    outside the cloud), ``potential`` and ``gravity`` the smooth cloud's. Used by the
    TORCH writer (``gas_field``) and by :class:`RoughGasSource`.
    """

    def __init__(self, profile, mass, scale_radius, field=None, *, floor=0.0):
        self.profile = profile
        self.mass = float(mass)
        self.scale_radius = float(scale_radius)
        self.field = field
        self.floor = float(floor)

    def smooth_density(self, rel):
        r = np.linalg.norm(np.asarray(rel, dtype=float).reshape(-1, 3), axis=1)
        return self.profile.density(r, self.mass, self.scale_radius)

    def density(self, rel):
        rel = np.asarray(rel, dtype=float).reshape(-1, 3)
        rho = self.smooth_density(rel)
        if self.field is not None:
            rho = rho * self.field(rel)
        return np.maximum(rho, self.floor)

    def cell_density(self, points, centres, size):
        """Mean density (Msun/pc^3) of AMR cells of edge ``size`` (pc): the smooth
        profile averaged over the sub-sample ``points`` (k, ..., 3) of each cell, times
        the fluctuation field averaged over the cell (:meth:`LogNormalField.box_mean`)
        at the cell ``centres`` (..., 3); positions relative to the cloud centre."""
        pts = np.asarray(points, dtype=float)
        smooth = self.smooth_density(pts.reshape(-1, 3)).reshape(pts.shape[:-1]).mean(axis=0)
        if self.field is not None:
            box = self.field.box_mean(np.asarray(centres).reshape(-1, 3), size)
            smooth = smooth * box.reshape(smooth.shape)
        return np.maximum(smooth, self.floor)

    def potential(self, rel):
        r = np.linalg.norm(np.asarray(rel, dtype=float).reshape(-1, 3), axis=1)
        return self.profile.potential(r, self.mass, self.scale_radius)

    def gravity(self, rel):
        return self.profile.gravity(
            np.asarray(rel, dtype=float).reshape(-1, 3), self.mass, self.scale_radius
        )


class RoughGasSource:
    """STARFORGE gas of a rough series: fresh particles and a fresh field per snapshot.

    Snapshot ``i``'s particles are drawn by rejection from the smooth profile
    (acceptance F(x) / max F), in blocks of ``SAMPLE_BLOCK`` each with its own seed, so
    they do not depend on how they are written. Each has mass M(t) / n, the density
    rho_cloud(r) F(x), the potential of the smooth cloud plus the stars present, and
    the velocity of the drifting, homologously contracting or expanding cloud.

    Parameters
    ----------
    gas : TwoPhaseGasModel or StaticPlummerGas
        The law: M(t) and the Plummer-equivalent radius a(t).
    profile : clouds profile
    roughness : Roughness
    n : int
    seed : numpy.random.SeedSequence
    times : (m,) float, Myr
    centres : (m, 3) float, pc
    drift_kms : (3,) float
    length : float
        Fluctuation smoothing length, pc.
    stars : callable(i) -> StarData
        The stars present in snapshot i (absolute positions), for the potential.
    """

    SAMPLE_BLOCK = 1 << 16

    def __init__(
        self, gas, profile, roughness, n, seed, *, times, centres, drift_kms, length, stars
    ):
        if n < 1:
            raise ValueError(f"n_gas must be >= 1, got {n}")
        self.gas = gas
        self.profile = profile
        self.roughness = roughness
        self.n = int(n)
        self._seed = seed
        self.times = np.asarray(times, dtype=float)
        self.centres = np.asarray(centres, dtype=float)
        self.drift = np.asarray(drift_kms, dtype=float)
        self.length = float(length)
        self.stars = stars

    def _rng(self, *key):
        seq = np.random.SeedSequence(self._seed.entropy, spawn_key=(*self._seed.spawn_key, *key))
        return np.random.default_rng(seq)

    def field(self, i):
        """The fluctuation field of snapshot ``i`` (None when sigma_lnrho = 0)."""
        if self.roughness.sigma_lnrho == 0:
            return None
        return clouds.LogNormalField(
            self.roughness.sigma_lnrho,
            self.length,
            self._rng(i, 0),
            n_cells=self.roughness.field_cells,
        )

    def cloud(self, i):
        t = float(self.times[i])
        return CloudField(
            self.profile, float(self.gas.mass(t)), float(self.gas.scale_radius(t)), self.field(i)
        )

    def max_radius(self, i):
        return self.profile.max_radius(float(self.gas.scale_radius(float(self.times[i]))))

    def _expansion_rate(self, t, dt=1e-6):
        r = self.gas.scale_radius
        return (np.log(float(r(t + dt))) - np.log(float(r(t - dt)))) / (2 * dt)

    def _sample(self, cloud, size, rng):
        a = cloud.scale_radius
        if cloud.field is None:
            return self.profile.sample_positions(size, a, rng)
        got, have = [], 0
        fmax = cloud.field.max
        while have < size:
            want = int(1.2 * (size - have) * fmax) + 16
            cand = self.profile.sample_positions(want, a, rng)
            keep = rng.uniform(0.0, fmax, size=want) < cloud.field(cand)
            got.append(cand[keep])
            have += int(keep.sum())
        return np.concatenate(got)[:size]

    def at(self, i):
        """The block source ``(start, stop) -> GasData`` of snapshot ``i``."""
        t = float(self.times[i])
        cloud = self.cloud(i)
        centre = self.centres[i]
        hubble = self._expansion_rate(t) * KMS_PER_PC_PER_MYR  # km/s per pc
        m = cloud.mass / self.n
        stars = self.stars(i)
        size = self.SAMPLE_BLOCK

        def block(start, stop):
            parts = []
            for b in range(start // size, (stop - 1) // size + 1):
                lo, hi = b * size, min(self.n, (b + 1) * size)
                rel = self._sample(cloud, hi - lo, self._rng(i, 1 + b))
                parts.append(rel[max(start, lo) - lo : min(stop, hi) - lo])
            rel = parts[0] if len(parts) == 1 else np.concatenate(parts)
            pos = rel + centre
            phi = cloud.potential(rel) + clouds.point_mass_potential(
                pos,
                stars.position,
                stars.mass,
                softening=self.roughness.softening_pc,
                dtype=np.float32,  # the snapshot stores it in single precision
            )
            rho = cloud.smooth_density(rel)
            if cloud.field is not None:
                rho = rho * cloud.field(rel)
            return GasData(
                position=pos,
                mass=np.full(len(rel), m),
                density=rho,
                potential=phi,
                velocity=self.drift + hubble * rel,
            )

        return block


def star_data(ids, mass, t_birth, tracks_x, tracks_v, i):
    """The StarData of snapshot ``i`` from integrated tracks (stars born by then)."""
    present = np.isfinite(tracks_x[i, :, 0])
    return StarData(
        id=ids[present],
        position=tracks_x[i, present].copy(),
        velocity=tracks_v[i, present].copy(),
        mass=mass[present].copy(),
        formation_time=t_birth[present].copy(),
    )


def stellar_mass_radius_exact(tracks_x, mass, centres, fraction):
    """Largest radius over the snapshots holding ``fraction`` of the stellar mass present
    about the true centre (pc; NaN without stars)."""
    from dcaf_extract.analysis.region import stellar_mass_radius

    out = []
    for i in range(tracks_x.shape[0]):
        present = np.isfinite(tracks_x[i, :, 0])
        out.append(
            stellar_mass_radius(tracks_x[i, present], mass[present], centres[i], fraction=fraction)
        )
    out = np.asarray(out, dtype=float)
    return float(np.nanmax(out)) if np.any(np.isfinite(out)) else np.nan


def gravity_of_cloud(gas, profile, centres_at, G=G_PC_KMS2_PER_MSUN):
    """``gravity(t, positions)`` of the smooth cloud (law M(t), a(t)) at its centre."""

    def gravity(t, x):
        return profile.gravity(
            x - centres_at(t), float(gas.mass(t)), float(gas.scale_radius(t)), G=G
        )

    return gravity
