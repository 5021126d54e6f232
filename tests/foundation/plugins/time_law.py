"""A gas time law D-CAF does not have (test only): after t_ge the mass falls linearly to
zero over tau_M, at a fixed scale radius.

M(t) = M0 for t <= t_ge, M0 (1 - (t - t_ge) / tau_M) until t_ge + tau_M, then 0;
R(t) = R_pl0. Its keys are of the one gas schema (:data:`dcaf_sim.gas.schema.GAS_PARAMETERS`).
"""

import numpy as np

from dcaf_sim.gas.laws import TimeLaw, scalar_or_array
from dcaf_sim.gas.schema import check_values, gas_parameter


class LinearLoss(TimeLaw):
    """M0 (Msun) until t_ge (Myr), then linearly to 0 over tau_M (Myr, > 0); R_pl0 (pc)."""

    name = "test-linear-loss"
    parameters = (
        gas_parameter("M0", required=True),
        gas_parameter("R_pl0", required=True),
        gas_parameter("t_ge", required=True),
        gas_parameter("tau_M", required=True, strict=True),
    )

    def __init__(self, *, M0, R_pl0, t_ge, tau_M):
        v = check_values(self.parameters, {"M0": M0, "R_pl0": R_pl0, "t_ge": t_ge, "tau_M": tau_M})
        self.M0, self.R_pl0, self._t_ge, self.tau_M = v["M0"], v["R_pl0"], v["t_ge"], v["tau_M"]

    @property
    def t_ge(self):
        return self._t_ge

    def mass(self, t):
        left = 1.0 - (np.asarray(t, dtype=float) - self.t_ge) / self.tau_M
        return scalar_or_array(self.M0 * np.clip(left, 0.0, 1.0))

    def scale_radius(self, t):
        return scalar_or_array(np.full_like(np.asarray(t, dtype=float), self.R_pl0))

    def mass_rate(self, t):
        """Right-hand derivative: -M0 / tau_M from t_ge (included) to t_ge + tau_M."""
        t = np.asarray(t, dtype=float)
        losing = (t >= self.t_ge) & (t < self.t_ge + self.tau_M)
        return scalar_or_array(np.where(losing, -self.M0 / self.tau_M, 0.0))

    def radius_rate(self, t):
        return scalar_or_array(np.zeros_like(np.asarray(t, dtype=float)))

    @property
    def breakpoints(self):
        return (self.t_ge, self.t_ge + self.tau_M)

    def to_dict(self):
        return {"M0": self.M0, "R_pl0": self.R_pl0, "t_ge": self.t_ge, "tau_M": self.tau_M}
