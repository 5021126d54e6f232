"""PeTar (AMUSE package ``amuse-petar``) behind :class:`Integrator`; optional.

PeTar cannot be built without internet (its build downloads the PeTar, SDAR
and FDPS sources), so it is an optional extra, imported lazily: without it
:class:`PetarIntegrator` raises :class:`PetarMissingError` with the install
hint ``pip install 'dcaf[petar]'`` (or ``pip install amuse-petar``) on a
machine with internet.

Stars arrive one at a time, and PeTar's automatic radii degenerate with one
particle (FACTS.md), so ``r_bin``, ``r_out`` and ``dt_soft`` are set
explicitly: defaults r_out = 0.01 pc, r_bin = 0.001 pc (regularised binaries
inside r_bin), dt_soft = the tree step in Myr, a power of two dividing the
Bridge step (:func:`dcaf_sim.timesteps.nbody_step`); epsilon_squared =
softening**2 (default 0: PeTar is collisional). With no particles PeTar's
evolve_model does not advance its time: the runner starts the code only when
the first stars enter (:mod:`dcaf_sim.run`).
"""

from .base import Integrator

__all__ = ["PetarIntegrator", "PetarMissingError", "PETAR_INSTALL_HINT", "petar_available"]

PETAR_INSTALL_HINT = (
    "PeTar is not installed: on a machine with internet run "
    "`pip install 'dcaf[petar]'` (or `pip install amuse-petar`); its build downloads "
    'the PeTar, SDAR and FDPS sources. Or use integrator = "ph4".'
)


class PetarMissingError(ImportError, ValueError):
    """amuse-petar is not importable (a ValueError too: the CLI reports it in one line)."""


def petar_available():
    """True when ``amuse.community.petar`` imports."""
    try:
        _import_petar()
    except PetarMissingError:
        return False
    return True


def _import_petar():
    try:
        from amuse.community.petar.interface import petar
    except ImportError as exc:
        raise PetarMissingError(PETAR_INSTALL_HINT) from exc
    return petar


class PetarIntegrator(Integrator):
    """PeTar through AMUSE.

    Parameters
    ----------
    mass_scale, softening, time_origin, channel_type
        See :class:`~dcaf_sim.integrators.base.Integrator`.
    r_bin : float
        Inner radius of the changeover (regularised binaries inside), pc.
    r_out : float
        Outer changeover radius, pc (> r_bin).
    dt_soft : float
        Tree (soft-force) step, Myr: a power of two dividing the Bridge step.
    theta : float, optional
        Tree opening angle (PeTar's default if None).
    """

    name = "petar"

    def __init__(
        self,
        *,
        mass_scale,
        softening=0.0,
        time_origin=0.0,
        channel_type=None,
        r_bin=0.001,
        r_out=0.01,
        dt_soft=1.0 / 1024.0,
        theta=None,
    ):
        if not 0 < r_bin < r_out:
            raise ValueError(f"PeTar needs 0 < r_bin < r_out (pc), got {r_bin!r}, {r_out!r}")
        if not dt_soft > 0:
            raise ValueError(f"PeTar dt_soft must be positive (Myr), got {dt_soft!r}")
        self.r_bin, self.r_out, self.dt_soft, self.theta = (
            float(r_bin),
            float(r_out),
            float(dt_soft),
            theta,
        )
        _import_petar()
        super().__init__(
            mass_scale=mass_scale,
            softening=softening,
            time_origin=time_origin,
            channel_type=channel_type,
        )

    def _start(self):
        from amuse.units import units

        petar = _import_petar()
        code = petar(self.converter, channel_type=self.channel_type)
        try:
            code.parameters.r_bin = self.r_bin | units.parsec
            code.parameters.r_out = self.r_out | units.parsec
            code.parameters.dt_soft = self.dt_soft | units.Myr
            code.parameters.epsilon_squared = (self.softening | units.parsec) ** 2
            if self.theta is not None:
                code.parameters.theta = float(self.theta)
        except BaseException:
            code.stop()
            raise
        self.code = code

    def parameters(self):
        """Converter units, changeover radii, tree step (JSON-able)."""
        return {
            "code": "petar",
            "converter_mass_msun": self.mass_scale,
            "converter_time_myr": 1.0,
            "softening_pc": self.softening,
            "r_bin_pc": self.r_bin,
            "r_out_pc": self.r_out,
            "dt_soft_myr": self.dt_soft,
            "theta": self.theta,
            "channel_type": self.channel_type,
        }
