"""Spherical gas clouds for the synthetic writer, and log-normal density fluctuations.

Each cloud profile (a truncated Plummer, a uniform sphere, a truncated Gaussian sphere)
is a member of the profile family of :mod:`dcaf_extract.models.profiles` whose scale
radius ``a`` is *Plummer-equivalent*: the cloud has the half-mass radius of the family's
Plummer sphere of scale radius ``a`` (``PLUMMER.half_mass_radius(a)``, 1.30477 a). The
uniform sphere of that half-mass radius has radius R_cl = a / 0.6083, the convention of
docs/method.md section 2.4 that turns a uniform sphere into a Plummer; the Gaussian
sphere (density exp(-r^2 / 2 s^2), truncated at r = 4 s) has s = 0.8488 a. A cloud
whose mass M(t) and equivalent radius a(t) follow the two-phase law of section 1.4
therefore has the mass and half-mass radius of the law's Plummer sphere at every time,
and a different shape.

:class:`LogNormalField` is a seeded random field F(x) of mean 1 whose logarithm is a
Gaussian random field of standard deviation ``sigma`` smoothed on ``length`` (pc):
a cloud's density is rho(r) F(x). Units pc, Msun, (km/s)^2; G as in
:mod:`dcaf_extract.constants`.
"""

import numpy as np

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN
from dcaf_extract.models import plummer
from dcaf_extract.models.profiles import PLUMMER, RadialProfile, _fractions

__all__ = [
    "PROFILES",
    "GaussianSphere",
    "LogNormalField",
    "PlummerSphere",
    "UniformSphere",
    "cloud_profile",
    "point_mass_potential",
]

#: half-mass radius of the family's Plummer sphere of unit scale radius (1.30477): the
#: half-mass radius every cloud of Plummer-equivalent scale radius 1 has
_HALF = float(PLUMMER.half_mass_radius(1.0))


def _isotropic(n, rng):
    cos_t = rng.uniform(-1.0, 1.0, size=n)
    phi = rng.uniform(0.0, 2.0 * np.pi, size=n)
    sin_t = np.sqrt(1.0 - cos_t**2)
    return np.column_stack((sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t))


class _Profile(RadialProfile):
    """A cloud of the profile family; every method takes the Plummer-equivalent ``a`` (pc).

    Besides the family's density, enclosed fraction, potential and radii: the radius
    outside which the cloud holds no mass, the gravity and the sampling of positions.
    """

    name = ""

    def potential(self, r, mass, a, *, G=G_PC_KMS2_PER_MSUN):
        raise NotImplementedError

    def max_radius(self, a):
        """Radius (pc) outside which the cloud holds no mass."""
        raise NotImplementedError

    def _radius_of_fraction(self, u, a):
        """Radius (pc) enclosing the checked fractions ``u``: the family's inverse."""
        return a * self._unit_lagrangian_radius(u)

    def _sample_radius(self, u, a):
        """Radii (pc) of sampled fractions ``u`` (the exact inverse unless replaced)."""
        return self._radius_of_fraction(u, a)

    def lagrangian_radius(self, fraction, a):
        """Radius (pc) enclosing mass ``fraction`` (0 < f < 1)."""
        return self._radius_of_fraction(_fractions(fraction), a)

    def gravity(self, positions, mass, a, *, G=G_PC_KMS2_PER_MSUN):
        """Acceleration ((km/s)^2 / pc) at ``positions`` (..., 3) pc about the centre."""
        x = np.asarray(positions, dtype=float)
        r = np.linalg.norm(x, axis=-1, keepdims=True)
        m_in = mass * self.enclosed_fraction(r, a)
        with np.errstate(invalid="ignore", divide="ignore"):
            g = -G * m_in * x / r**3
        return np.where(r > 0, g, 0.0)

    def sample_positions(self, n, a, rng):
        """``n`` positions (n, 3) pc about the centre, drawn from the profile."""
        u = rng.uniform(0.0, 1.0, size=n)
        u = np.clip(u, 1e-12, 1.0 - 1e-12)
        return self._sample_radius(u, a)[:, None] * _isotropic(n, rng)


class PlummerSphere(_Profile):
    """The Plummer sphere truncated at the radius enclosing ``r_max_fraction`` of its mass
    and renormalised to hold all of ``mass`` inside (what
    :func:`dcaf_extract.models.plummer.sample_positions` draws from).

    Its potential and gravity are those of the untruncated sphere (the ideal writer's),
    which neglects the fraction 1 - ``r_max_fraction`` of the mass moved inside.
    """

    name = "plummer"

    def __init__(self, r_max_fraction=0.999):
        self.r_max_fraction = float(r_max_fraction)
        self.values = {"r_max_fraction": self.r_max_fraction}

    def enclosed_fraction(self, r, a):
        return np.minimum(plummer.enclosed_fraction(r, a) / self.r_max_fraction, 1.0)

    def density(self, r, mass, a):
        r = np.asarray(r, dtype=float)
        rho = plummer.density(r, mass / self.r_max_fraction, a)
        return np.where(r < self.max_radius(a), rho, 0.0)

    def potential(self, r, mass, a, *, G=G_PC_KMS2_PER_MSUN):
        return plummer.potential(r, mass, a, G=G)

    def gravity(self, positions, mass, a, *, G=G_PC_KMS2_PER_MSUN):
        return plummer.gravity(positions, mass, a, G=G)

    def max_radius(self, a):
        return float(plummer.lagrangian_radius(self.r_max_fraction, a))

    def _radius_of_fraction(self, u, a):
        u = np.asarray(u, dtype=float) * self.r_max_fraction
        return a / np.sqrt(u ** (-2.0 / 3.0) - 1.0)

    def sample_positions(self, n, a, rng):
        return plummer.sample_positions(n, a, rng, r_max_fraction=self.r_max_fraction)


class UniformSphere(_Profile):
    """A sphere of uniform density and radius R_cl = 1.6439 a: its half-mass radius
    0.5^(1/3) R_cl is that of the family's Plummer sphere of scale radius ``a``."""

    name = "uniform"
    #: R_cl / a: the Plummer half-mass radius over the uniform sphere's r_h / R_cl
    RADIUS_OVER_SCALE = _HALF / 0.5 ** (1.0 / 3.0)

    def radius(self, a):
        return self.RADIUS_OVER_SCALE * np.asarray(a, dtype=float)

    def enclosed_fraction(self, r, a):
        return np.clip(np.asarray(r, dtype=float) / self.radius(a), 0.0, 1.0) ** 3

    def density(self, r, mass, a):
        R = self.radius(a)
        r = np.asarray(r, dtype=float)
        return np.where(r < R, 3.0 * mass / (4.0 * np.pi * R**3), 0.0)

    def potential(self, r, mass, a, *, G=G_PC_KMS2_PER_MSUN):
        R = self.radius(a)
        r = np.asarray(r, dtype=float)
        inside = -G * mass * (3.0 * R**2 - r**2) / (2.0 * R**3)
        with np.errstate(divide="ignore"):
            outside = -G * mass / r
        return np.where(r < R, inside, outside)

    def max_radius(self, a):
        return self.radius(a)

    def _radius_of_fraction(self, u, a):
        return self.radius(a) * np.cbrt(np.asarray(u, dtype=float))


class GaussianSphere(_Profile):
    """Density proportional to exp(-r^2 / 2 s^2) inside r = ``truncation`` s, zero outside,
    with s chosen so that the half-mass radius is that of the family's Plummer sphere of
    scale radius ``a``.

    Its Lagrangian radius is the family's exact inverse of the enclosed fraction; positions
    are drawn by linear interpolation in a table of 8193 radii (within 1e-6 of it).
    """

    name = "gaussian"

    def __init__(self, truncation=4.0):
        from scipy.optimize import brentq

        self.truncation = float(truncation)
        self.values = {"truncation": self.truncation}
        self._norm = self._unnormalised(self.truncation)
        x_half = brentq(lambda x: self._unnormalised(x) / self._norm - 0.5, 1e-6, self.truncation)
        #: s / a: the Plummer half-mass radius over the Gaussian's r_h / s
        self.width_over_scale = _HALF / x_half
        self._x = np.linspace(0.0, self.truncation, 8193)
        self._u = self._unnormalised(self._x) / self._norm

    @staticmethod
    def _unnormalised(x):
        from scipy import special

        x = np.asarray(x, dtype=float)
        return special.erf(x / np.sqrt(2.0)) - np.sqrt(2.0 / np.pi) * x * np.exp(-0.5 * x * x)

    def width(self, a):
        return self.width_over_scale * np.asarray(a, dtype=float)

    def enclosed_fraction(self, r, a):
        x = np.clip(np.asarray(r, dtype=float) / self.width(a), 0.0, self.truncation)
        return self._unnormalised(x) / self._norm

    def _central_density(self, mass, a):
        s = self.width(a)
        return mass / (self._norm * (2.0 * np.pi) ** 1.5 * s**3)

    def density(self, r, mass, a):
        x = np.asarray(r, dtype=float) / self.width(a)
        rho0 = self._central_density(mass, a)
        return np.where(x < self.truncation, rho0 * np.exp(-0.5 * x * x), 0.0)

    def potential(self, r, mass, a, *, G=G_PC_KMS2_PER_MSUN):
        s = self.width(a)
        r = np.asarray(r, dtype=float)
        x = np.minimum(r / s, self.truncation)
        m_in = mass * self._unnormalised(x) / self._norm
        rho0 = self._central_density(mass, a)
        edge = np.exp(-0.5 * self.truncation**2)
        shell = 4.0 * np.pi * rho0 * s * s * (np.exp(-0.5 * x * x) - edge)
        with np.errstate(divide="ignore", invalid="ignore"):
            inner = np.where(r > 0, m_in / r, 0.0)
        return -G * (inner + shell)

    def max_radius(self, a):
        return self.truncation * self.width(a)

    def _sample_radius(self, u, a):
        return self.width(a) * np.interp(np.asarray(u, dtype=float), self._u, self._x)


#: Profile name -> class.
PROFILES = {"plummer": PlummerSphere, "uniform": UniformSphere, "gaussian": GaussianSphere}


def cloud_profile(name):
    """The profile object of ``name`` ("plummer", "uniform", "gaussian")."""
    try:
        return PROFILES[name]()
    except KeyError:
        known = sorted(PROFILES)
        raise ValueError(f"cloud profile must be one of {known}, got {name!r}") from None


class LogNormalField:
    """A periodic random field F(x) = L(x) / <L>, L = min(exp(sigma g - sigma^2/2), cap).

    ``g`` is a Gaussian random field of zero mean and unit variance: white noise on a
    periodic grid of ``n_cells``^3 cells of ``length / 2`` pc, smoothed with a Gaussian
    kernel of width ``length`` (its correlation function is exp(-d^2 / 4 length^2)).
    L is capped at exp(clip_sigma sigma - sigma^2/2) (for the default 3 and sigma = 1: a
    fraction 0.13% of the volume, 1.7% of the mass), so that particles can be drawn by
    rejection from the smooth
    profile; <L> is the grid mean, so F has mean 1 over the periodic box. F is
    trilinear between grid points and periodic beyond the box (32 ``length`` wide
    by default).

    Parameters
    ----------
    sigma : float
        Standard deviation of ln rho (0 gives F = 1).
    length : float
        Smoothing length, pc.
    rng : numpy.random.Generator
    n_cells : int
    clip_sigma : float
    """

    def __init__(self, sigma, length, rng, *, n_cells=64, clip_sigma=3.0):
        if sigma < 0 or not length > 0:
            raise ValueError(f"sigma must be >= 0 and length > 0, got {sigma}, {length}")
        self.sigma = float(sigma)
        self.length = float(length)
        self.cell = 0.5 * self.length
        self.n_cells = int(n_cells)
        n = self.n_cells
        white = rng.standard_normal((n, n, n))
        k = 2.0 * np.pi * np.fft.fftfreq(n, d=self.cell)
        kz = 2.0 * np.pi * np.fft.rfftfreq(n, d=self.cell)
        k2 = k[:, None, None] ** 2 + k[None, :, None] ** 2 + kz[None, None, :] ** 2
        g = np.fft.irfftn(np.fft.rfftn(white) * np.exp(-0.5 * k2 * self.length**2), s=white.shape)
        g -= g.mean()
        g /= g.std()
        cap = clip_sigma * self.sigma - 0.5 * self.sigma**2
        lnl = np.minimum(self.sigma * g - 0.5 * self.sigma**2, cap)
        field = np.exp(lnl)
        self._field = field / field.mean()
        self.max = float(self._field.max())
        self._box_means = {}

    def __call__(self, offsets):
        """F at ``offsets`` (..., 3) pc from the cloud centre (trilinear, periodic)."""
        return self._interpolate(self._field, offsets)

    def _interpolate(self, grid, offsets):
        n = self.n_cells
        u = np.asarray(offsets, dtype=float).reshape(-1, 3) / self.cell
        base = np.floor(u)
        w = u - base
        lo = base.astype(np.int64) % n
        hi = lo + 1
        hi[hi == n] = 0
        flat = grid.ravel()
        out = np.zeros(len(u))
        for ix, wx in ((lo[:, 0], 1.0 - w[:, 0]), (hi[:, 0], w[:, 0])):
            for iy, wy in ((lo[:, 1], 1.0 - w[:, 1]), (hi[:, 1], w[:, 1])):
                row = (ix * n + iy) * n
                wxy = wx * wy
                out += wxy * (1.0 - w[:, 2]) * flat.take(row + lo[:, 2])
                out += wxy * w[:, 2] * flat.take(row + hi[:, 2])
        return out.reshape(np.shape(offsets)[:-1])

    def box_mean(self, offsets, width):
        """The mean of F over cubes of edge ``width`` (pc) centred at ``offsets`` (..., 3).

        F filtered with a cube of that edge (a product of sinc functions in Fourier
        space), evaluated like F: what an AMR cell of that size holds, where point
        samples would give a cell far larger than the field's scale the noise of a
        few points. Filtered fields are cached by width.
        """
        key = round(float(width) / self.cell, 9)
        grid = self._box_means.get(key)
        if grid is None:
            n = self.n_cells
            k = np.fft.fftfreq(n, d=self.cell)
            kz = np.fft.rfftfreq(n, d=self.cell)
            w = float(width)
            h = np.sinc(k * w)[:, None, None] * np.sinc(k * w)[None, :, None]
            h = h * np.sinc(kz * w)[None, None, :]
            grid = np.fft.irfftn(np.fft.rfftn(self._field) * h, s=self._field.shape)
            self._box_means[key] = grid
        return self._interpolate(grid, offsets)


def point_mass_potential(
    points, positions, masses, *, softening, dtype=np.float64, G=G_PC_KMS2_PER_MSUN
):
    """Softened potential ((km/s)^2) of point masses at ``points`` (n, 3) pc.

    phi(x) = -G sum_j m_j / sqrt(|x - x_j|^2 + softening^2): a direct sum in blocks of
    512 points and 1024 sources, with |x - x_j|^2 from one matrix product about the
    sources' mean position. ``dtype`` float32 halves the time (relative error ~1e-6, the
    precision of a snapshot's float32 fields); sums are float64 either way.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    src = np.asarray(positions, dtype=float).reshape(-1, 3)
    m = np.asarray(masses, dtype=float)
    out = np.zeros(len(pts))
    if len(m) == 0 or len(pts) == 0:
        return out
    mid = src.mean(axis=0)
    p = (pts - mid).astype(dtype)
    p2 = np.einsum("ij,ij->i", p, p)
    eps2 = np.dtype(dtype).type(float(softening) ** 2)
    sources = []
    for lo in range(0, len(m), 1024):
        s = (src[lo : lo + 1024] - mid).astype(dtype)
        s2 = np.einsum("ij,ij->i", s, s) + eps2
        sources.append((s.T.copy(), s2, m[lo : lo + 1024].astype(dtype)))
    for lo in range(0, len(pts), 512):
        hi = min(len(pts), lo + 512)
        for st, s2, ms in sources:
            d2 = p[lo:hi] @ st
            d2 *= -2.0
            d2 += p2[lo:hi, None]
            d2 += s2[None, :]
            np.maximum(d2, eps2, out=d2)
            np.sqrt(d2, out=d2)
            np.reciprocal(d2, out=d2)
            out[lo:hi] -= d2 @ ms
    out *= G
    return out
