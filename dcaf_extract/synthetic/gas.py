"""The gas of an ideal synthetic series: a Plummer sphere, static or evolving homologously.

:class:`PlummerGasSource` gives ``n_gas`` particles sampled once from a unit Plummer
sphere and rescaled homologously by R_pl(t) / R_pl0, each of mass M_pl(t) / n_gas, with
the analytic Plummer density and potential at the particle and the homologous velocity
field ``v = (dlnR_pl/dt) x``. Gas is generated in seeded blocks, so memory stays bounded
for 10^7 particles and every snapshot holds the same particles. Units pc, Msun, km/s,
Myr on the simulation clock.
"""

from dataclasses import asdict, dataclass

import numpy as np

from dcaf_extract.constants import KMS_PER_PC_PER_MYR
from dcaf_extract.models import plummer
from dcaf_extract.models.gasmodel import TwoPhaseGasModel
from dcaf_extract.snapshot import GasData

__all__ = ["PlummerGasSource", "StaticPlummerGas", "benchmark_gas"]


@dataclass(frozen=True)
class StaticPlummerGas:
    """A Plummer gas sphere that does not evolve (``mass`` and ``scale_radius`` constant).

    Attributes
    ----------
    M0 : float
        Plummer mass, Msun.
    R_pl0 : float
        Scale radius, pc.
    t0 : float
        Onset of star formation, Myr.
    t_ge : float
        End of star formation, Myr (default t0 + 1).
    """

    M0: float
    R_pl0: float
    t0: float = 0.0
    t_ge: float | None = None

    def __post_init__(self):
        if not (self.M0 > 0 and self.R_pl0 > 0):
            raise ValueError(f"M0 and R_pl0 must be positive, got {self.M0}, {self.R_pl0}")
        if self.t_ge is None:
            object.__setattr__(self, "t_ge", self.t0 + 1.0)

    def mass(self, t):
        """M_pl(t) = M0, Msun."""
        return np.full(np.shape(t), float(self.M0))

    def scale_radius(self, t):
        """R_pl(t) = R_pl0, pc."""
        return np.full(np.shape(t), float(self.R_pl0))

    def to_dict(self):
        """The defining parameters."""
        return asdict(self)


class PlummerGasSource:
    """Gas particles of a homologously evolving Plummer sphere, generated in seeded blocks.

    Particle ``i`` has unit-Plummer position ``u_i`` (drawn from sampling block
    ``i // SAMPLE_BLOCK``'s own seed, so the particles do not depend on how they are
    written); at time t its position is ``center + R_pl(t) u_i``, its mass
    M_pl(t) / n, its density and potential the analytic Plummer values, and its velocity
    ``(dlnR_pl/dt) R_pl(t) u_i``.

    Parameters
    ----------
    gas : TwoPhaseGasModel or StaticPlummerGas
    n : int
        Number of particles.
    seed : int or numpy.random.SeedSequence
    center : (3,) float, pc
    """

    #: particles per seeded sampling block
    SAMPLE_BLOCK = 1 << 16

    def __init__(self, gas, n, seed, *, center=(0.0, 0.0, 0.0)):
        if n < 1:
            raise ValueError(f"n_gas must be >= 1, got {n}")
        self.gas = gas
        self.n = int(n)
        self.center = np.asarray(center, dtype=float)
        self._seed = (
            seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        )
        self._r_unit_max = float(plummer.lagrangian_radius(0.999, 1.0))

    def unit_positions(self, start, stop):
        """Unit-Plummer positions of particles [start, stop)."""
        out = []
        size = self.SAMPLE_BLOCK
        for b in range(start // size, (stop - 1) // size + 1):
            lo = b * size
            hi = min(self.n, lo + size)
            seq = np.random.SeedSequence(self._seed.entropy, spawn_key=(*self._seed.spawn_key, b))
            rng = np.random.default_rng(seq)
            u = plummer.sample_positions(hi - lo, 1.0, rng)
            out.append(u[max(start, lo) - lo : min(stop, hi) - lo])
        return out[0] if len(out) == 1 else np.concatenate(out)

    def max_radius(self, t):
        """Largest particle radius at time t, pc (the sampling cut-off)."""
        return self._r_unit_max * float(self.gas.scale_radius(t))

    def expansion_rate(self, t, *, dt=1e-6):
        """dlnR_pl/dt at t, 1/Myr (centred difference)."""
        r = self.gas.scale_radius
        lo, hi = float(r(t - dt)), float(r(t + dt))
        return (np.log(hi) - np.log(lo)) / (2 * dt)

    def at(self, t):
        """The block source ``(start, stop) -> GasData`` for time t (Myr)."""
        m_pl = float(self.gas.mass(t))
        r_pl = float(self.gas.scale_radius(t))
        h = self.expansion_rate(t) * r_pl * KMS_PER_PC_PER_MYR  # km/s per unit of u
        m = m_pl / self.n

        def block(start, stop):
            u = self.unit_positions(start, stop)
            x = u * r_pl
            r = np.sqrt(np.einsum("ij,ij->i", x, x))
            x += self.center
            return GasData(
                position=x,
                mass=np.full(len(u), m),
                density=plummer.density(r, m_pl, r_pl),
                potential=plummer.potential(r, m_pl, r_pl),
                velocity=u * h,
            )

        return block


def benchmark_gas(**overrides):
    """A benchmark-like TwoPhaseGasModel, with keyword overrides.

    M0 = 1.4e4 Msun, R_pl0 = 5 pc, F_ret_max = 2.2, t_exp = 2 Myr, and on the simulation
    clock t0 = 1 Myr, t_ge = 5 Myr (gas expulsion 4 Myr after the first star); the
    defaults of ``dcaf-extract synth``.
    """
    params = {"M0": 1.4e4, "R_pl0": 5.0, "t_ge": 5.0, "F_ret_max": 2.2, "t_exp": 2.0, "t0": 1.0}
    params.update(overrides)
    return TwoPhaseGasModel(**params)
