"""The two-phase gas model of docs/method.md section 1.4."""

import numpy as np
import pytest

from dcaf_extract.models import plummer
from dcaf_extract.models.gasmodel import TwoPhaseGasModel


def model(**kw):
    base = dict(M0=1.0e4, R_pl0=4.0, t_ge=3.0, F_ret_max=2.5, t_exp=1.5)
    base.update(kw)
    return TwoPhaseGasModel(**base)


def test_peak_retention_at_the_calibration_shell_equals_f_ret_max():
    m = model()
    assert m.retention(m.t_ge, m.f_cal) == pytest.approx(2.5, rel=1e-12)
    assert m.retention(m.t0, [0.05, 0.5, 0.9]) == pytest.approx(np.ones(3), rel=1e-12)
    # the radius is continuous at t_ge and shrinks as sqrt(1 - t/tau_col) before it
    assert m.scale_radius(m.t_ge) == pytest.approx(m.R_pl_ge)
    assert m.scale_radius(m.t_ge + 1e-9) == pytest.approx(m.R_pl_ge, rel=1e-8)
    t = 1.2
    assert m.scale_radius(t) == pytest.approx(4.0 * np.sqrt(1 - t / m.tau_col))


def test_expansion_is_exponential_after_t_ge():
    m = model()
    ratio = m.scale_radius(m.t_ge + 3.0) / m.scale_radius(m.t_ge + 1.5)
    assert ratio == pytest.approx(np.e, rel=1e-12)
    assert m.mass(10.0) == pytest.approx(1.0e4)


def test_r_cal_is_the_onset_ten_percent_radius():
    m = model()
    assert plummer.enclosed_fraction(m.r_cal, m.R_pl0) == pytest.approx(0.1)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("M0", -1.0, "M0"),
        ("t_exp", 0.0, "t_exp"),
        ("F_ret_max", 0.5, "F_ret_max"),
        ("F_ret_max", 12.0, "f_cal"),
        ("t_ge", -1.0, "t_ge"),
    ],
)
def test_bad_parameters_are_named(field, value, message):
    with pytest.raises(ValueError, match=message):
        model(**{field: value})


def test_long_after_expulsion_the_cloud_is_gone_without_overflow():
    import warnings

    from dcaf_sim.gas.background import ParameterizedPlummer

    bg = ParameterizedPlummer.from_parameters(
        M0=20000, R_pl0=1.6, t_ge=0.5, F_ret_max=4.0, t_exp=0.05
    )
    pos = np.ones((2, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for t in (18.5, 25.0, 60.0):  # R_pl ~ 1e156 pc, 1e212 pc, inf
            np.testing.assert_allclose(bg.acceleration(pos, t), 0.0, atol=1e-300)
            np.testing.assert_allclose(bg.potential(pos, t), 0.0, atol=1e-150)
            assert np.all(np.isfinite(bg.dphi_dt(pos, t)))


def test_expulsion_at_onset_has_no_collapse_phase():
    m = model(t_ge=0.0, F_ret_max=1.0)
    assert m.tau_col == np.inf
    assert model(t_ge=0.0, F_ret_max=1.0 + 4e-16).tau_col == np.inf
    assert m.scale_radius(0.0) == pytest.approx(4.0)
    assert m.scale_radius(1.5) == pytest.approx(4.0 * np.e)
