"""An N-body integrator D-CAF does not have (test only): AMUSE's ph4, started by a module
of its own, with ph4's accuracy parameter as a ``[run]`` key.

An integrator declares its ``[run]`` keys with their defaults (``options``; every one
its softening), the AMUSE module of its code (``interface_module``: ``dcaf-sim cite``
reads its references, and :meth:`~dcaf_sim.integrators.base.Integrator.check_available`
checks that it imports before a run writes anything) and the package it comes in
(``distribution``), and implements ``_start`` and ``parameters``.
"""

from dcaf_sim.integrators.base import Integrator, softening_option
from dcaf_sim.parameters import Parameter


class Ph4Double(Integrator):
    """ph4 with its accuracy parameter eta as the ``[run]`` key ``eta``."""

    name = "test-ph4-double"
    options = (
        softening_option(0.01),
        Parameter("eta", "", "ph4's accuracy parameter", minimum=0, strict=True, default=0.1),
    )
    interface_module = "amuse.community.ph4.interface"
    distribution = "amuse-ph4"

    def __init__(self, *, eta=0.1, **common):
        self.eta = float(eta)
        super().__init__(**common)

    def _start(self):
        from amuse.community.ph4.interface import ph4
        from amuse.units import units

        code = ph4(self.converter, channel_type=self.channel_type)
        code.parameters.epsilon_squared = (self.softening | units.parsec) ** 2
        code.parameters.timestep_parameter = self.eta
        code.parameters.force_sync = 1  # every star at the time asked for, for the Bridge
        self.code = code

    def parameters(self):
        return {
            "code": self.name,
            "converter_mass_msun": self.mass_scale,
            "converter_time_myr": 1.0,
            "softening_pc": self.softening,
            "timestep_parameter": self.eta,
            "channel_type": self.channel_type,
        }
