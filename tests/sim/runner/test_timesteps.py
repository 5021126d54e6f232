"""The Bridge step rule: powers of two, from the background's timescales, bounded."""

import math

import numpy as np
import pytest

from dcaf_sim import timesteps as ts
from dcaf_sim.gas.background import DecayingPlummer, ParameterizedPlummer, StaticPlummer


def test_power_of_two_helpers():
    assert ts.is_power_of_two(1.0) and ts.is_power_of_two(2.0**-12) and ts.is_power_of_two(64)
    assert not ts.is_power_of_two(0.1) and not ts.is_power_of_two(0) and not ts.is_power_of_two(-2)
    assert not ts.is_power_of_two("x") and not ts.is_power_of_two(math.inf)
    assert ts.floor_power_of_two(0.1) == 0.0625
    assert ts.floor_power_of_two(0.125) == 0.125
    assert ts.floor_power_of_two(3.9) == 2.0
    with pytest.raises(ValueError, match="dt_min must be a power of two"):
        ts.check_power_of_two("dt_min", 0.3)


def test_dynamical_time_value():
    # sqrt(a^3 / (G M)) for 1000 Msun in 1 pc: G = 4.30091e-3 pc (km/s)^2/Msun
    G = 4.30091e-3 / 0.9777922216807892**2
    assert ts.dynamical_time(1000.0, 1.0) == pytest.approx(1.0 / math.sqrt(G * 1000.0), rel=1e-12)
    assert ts.dynamical_time(0.0, 1.0) == math.inf


def test_static_background_step_is_eta_tdyn():
    bg = StaticPlummer(1000.0, 1.0)
    t_dyn = ts.dynamical_time(1000.0, 1.0)  # 0.48 Myr
    for eta in (0.1, 0.05, 0.3):
        dt = ts.bridge_step(bg, 0.0, 1.0, eta=eta, dt_max=1.0)
        assert dt == ts.floor_power_of_two(eta * t_dyn)
        assert dt <= eta * t_dyn < 2 * dt
    # halving eta halves the step exactly (the convergence test relies on it)
    assert ts.bridge_step(bg, 0, 1, eta=0.05, dt_max=1.0) == 0.5 * ts.bridge_step(
        bg, 0, 1, eta=0.1, dt_max=1.0
    )


def test_bounds_and_gas_free():
    bg = StaticPlummer(1000.0, 1.0)
    assert ts.bridge_step(bg, 0, 1, eta=0.1, dt_max=2.0**-8) == 2.0**-8
    assert ts.bridge_step(bg, 0, 1, eta=1e-6, dt_min=2.0**-10, dt_max=1.0) == 2.0**-10
    assert ts.bridge_step(StaticPlummer(0.0, 1.0), 0, 1, dt_max=0.25) == 0.25
    # instantaneous removal: after t_ge there is no gas, the step relaxes to dt_max
    bg = DecayingPlummer(1000.0, 1.0, 1.0, 0.0)
    before = ts.bridge_step(bg, 0.5, 1.0, dt_max=0.5)
    assert before == ts.floor_power_of_two(0.1 * ts.dynamical_time(1000.0, 1.0))
    assert ts.bridge_step(bg, 1.5, 2.0, dt_max=0.5) == 0.5
    with pytest.raises(ValueError, match="eta must be positive"):
        ts.bridge_step(bg, 0, 1, eta=0.0, dt_max=1.0)


def _expanding(t_exp):
    return ParameterizedPlummer.from_parameters(
        M0=1000.0, R_pl0=1.0, t_ge=0.5, F_ret_max=1.5, t_exp=t_exp
    )


def test_changing_background_uses_geometric_mean():
    # right after t_ge R/|dR/dt| = t_exp; with t_exp << t_dyn the sqrt(t_dyn t_exp) term rules
    bg = _expanding(0.01)
    t_dyn = ts.dynamical_time(1000.0, bg.scale_radius(0.5))
    assert bg.timescale(0.5) == pytest.approx(0.01, rel=1e-12)
    expect = ts.floor_power_of_two(0.1 * math.sqrt(t_dyn * 0.01))
    assert ts.bridge_step(bg, 0.5, 0.5 + 1e-9, dt_max=1.0, n_samples=2) == expect
    # and the rule gets finer as the timescale shrinks
    dts = [ts.bridge_step(_expanding(te), 0.5, 0.501, dt_max=1.0) for te in (1, 0.1, 0.01, 1e-3)]
    assert np.all(np.diff(dts) <= 0) and dts[-1] < dts[0]


def test_stars_crossing_time_limits_the_step_while_there_is_gas():
    # two stars at +-1 pc with +-1 km/s along z: R_h = 1 pc, sigma_1D = 1/sqrt(3) km/s
    m = np.array([1.0, 1.0])
    x = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    v = np.array([[0, 0, 1.0], [0, 0, -1.0]])
    t_cross = ts.crossing_time(m, x, v)
    assert t_cross == pytest.approx(0.9777922216807892 * math.sqrt(3.0), rel=1e-12)
    assert ts.crossing_time(m[:1], x[:1], v[:1]) == math.inf
    gas = StaticPlummer(1.0, 100.0)  # negligible, slow gas: t_dyn ~ 1.5e4 Myr
    assert ts.bridge_step(gas, 0, 1, dt_max=1.0, t_cross=0.5) == ts.floor_power_of_two(0.05)
    assert ts.bridge_step(StaticPlummer(0.0, 1.0), 0, 1, dt_max=1.0, t_cross=0.5) == 1.0


def test_dispersed_gas_gives_dt_max_without_warnings():
    # t_exp = 0.05 Myr: by 20 Myr R_pl ~ e^390 pc, R^3 overflows; the step is just dt_max
    bg = ParameterizedPlummer.from_parameters(
        M0=1000.0, R_pl0=1.0, t_ge=0.5, F_ret_max=1.5, t_exp=0.05
    )
    assert ts.dynamical_time(1000.0, 1e200) == math.inf
    assert ts.bridge_step(bg, 10.0, 10.25, dt_max=0.25) == 0.25
