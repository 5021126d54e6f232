"""The registries of gas profiles and time laws (the one list of each).

Adding a profile is one module with a
:class:`~dcaf_sim.gas.profiles.RadialProfile` subclass (a member of the profile
family of :mod:`dcaf_extract.models.profiles`) and one line in :data:`PROFILES`; a
time law, one :class:`~dcaf_sim.gas.laws.TimeLaw` subclass and one line in
:data:`LAWS` (docs/design.md shows both).
"""

from ..registry import Registry

__all__ = ["PROFILES", "LAWS", "DEFAULT_PROFILE"]

#: radial profiles of the gas: ``[gas] profile`` -> class
PROFILES = Registry(
    "gas profile",
    {
        "plummer": "dcaf_sim.gas.profiles:Plummer",
        "hernquist": "dcaf_sim.gas.profiles:Hernquist",
    },
)

#: time laws of the gas's mass and scale radius: ``[gas] law`` -> class
LAWS = Registry(
    "gas law",
    {
        "parameterized": "dcaf_sim.gas.laws:TwoPhaseLaw",
        "tabulated": "dcaf_sim.gas.tabulated:TabulatedLaw",
        "static": "dcaf_sim.gas.laws:StaticLaw",
        "decaying": "dcaf_sim.gas.laws:DecayingLaw",
    },
)

#: the profile of a ``[gas]`` table that names none (the paper's)
DEFAULT_PROFILE = "plummer"
