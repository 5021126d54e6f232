"""The end of every Bridge drift in a run: the background's work, and the stars that enter.

:class:`StepHook` is a Bridge system without particles that the run adds after
the N-body code and the background (:mod:`dcaf_sim.run`): AMUSE calls its
``evolve_model`` once both have reached the end of a step. It books the work the
changing background did on the stars over the step (the trapezoid of the
potential change at their positions at both ends) and adds the stars whose entry
time is the end of the step. :func:`pair_potential` is the energy they bring in
with respect to the stars present. AMUSE's units only (lazily imported).
"""

import numpy as np

__all__ = ["StepHook", "amuse_G", "pair_potential"]


def amuse_G():
    """G in pc (km/s)^2 / Msun with AMUSE's constants (what the N-body code uses).

    It differs from :data:`dcaf_extract.constants.G_PC_KMS2_PER_MSUN` by 2.5e-4
    (AMUSE's solar mass is 1.98892e30 kg); the stars' mutual energy must use the
    code's value, the gas (a numpy background) uses D-CAF's, each consistent with
    its own forces.
    """
    global _AMUSE_G
    if _AMUSE_G is None:
        from amuse.units import constants, units

        _AMUSE_G = float(
            (constants.G * (1.0 | units.MSun) / (1.0 | units.parsec)).value_in(units.kms**2)
        )
    return _AMUSE_G


_AMUSE_G = None


def pair_potential(x_new, m_new, x_old, m_old, eps2, *, chunk=256):
    """sum_i m_i phi_old(x_i) + mutual energy of the new stars (softened), Msun (km/s)^2.

    Direct sums in chunks of ``chunk`` new stars (memory O(chunk * n)).
    """
    G = amuse_G()
    e_old = e_new = 0.0
    n_new = x_new.shape[0]
    for lo in range(0, n_new, chunk):
        xi, mi = x_new[lo : lo + chunk], m_new[lo : lo + chunk]
        if x_old.shape[0]:
            d2 = np.sum((xi[:, None, :] - x_old[None, :, :]) ** 2, axis=-1)
            e_old -= float(np.sum(mi[:, None] * m_old[None, :] / np.sqrt(d2 + eps2)))
        if n_new > 1:
            d2 = np.sum((xi[:, None, :] - x_new[None, :, :]) ** 2, axis=-1) + eps2
            d2[np.arange(mi.size), lo + np.arange(mi.size)] = np.inf  # no self-energy
            e_new -= 0.5 * float(np.sum(mi[:, None] * m_new[None, :] / np.sqrt(d2)))
    return G * (e_old + e_new)


class StepHook:
    """A Bridge system without particles, called at the end of every drift.

    Books the background's work over the step (trapezoid of the potential
    change at the positions at both ends) and adds the stars whose entry time
    is the end of the step.
    """

    def __init__(self, run, t_start):
        from amuse.units import units

        self.run = run
        self._myr = units.Myr
        self.t_prev = float(t_start)
        self.model_time = self.t_prev | units.Myr
        self.x_prev = run.integrator.get_positions()
        self.dt = None

    def evolve_model(self, tend, timestep=None):
        """Called by Bridge after the N-body code and the background reached ``tend``."""
        run = self.run
        t = float(tend.value_in(self._myr))
        x_now = run.integrator.get_positions()
        n = x_now.shape[0]
        m = run.plan.mass[:n]
        bg = run.background
        if n:
            dphi = bg.potential_change(self.x_prev, self.t_prev, t) + bg.potential_change(
                x_now, self.t_prev, t
            )
            run.state.work += 0.5 * float(np.sum(m * dphi))
        x_next = x_now
        new = run.entering(t)
        if new.stop > new.start:
            x_next = np.concatenate([x_now, run.add_stars(new, t, x_now, kick_dt=self.dt)])
        self.x_prev = x_next
        self.t_prev = t
        self.model_time = tend
        run.time_reached = t
