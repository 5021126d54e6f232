"""Validation of the coupled run with real ph4 integrations: (a) isolated stars, (b) stars
in a static gas, (c) instantaneous gas removal, (d) the energy budget in a changing gas.

Small N and short spans keep each case to seconds; the tolerances are stated
with each test and are loose where the small N makes the measurement noisy.
"""

import numpy as np
import pytest

from dcaf_sim import measure
from dcaf_sim.config import RunConfig
from dcaf_sim.run import run_model
from dcaf_sim.run.runfile import read_run

pytestmark = pytest.mark.amuse


def _run(tmp_path, d, name="run"):
    path = run_model(RunConfig.from_dict(d), tmp_path / f"{name}.h5")
    data = read_run(path)
    assert data.complete
    return data


def _radii(data, fractions, *, center="density"):
    out = []
    for i in range(data.n_outputs):
        s = data.snapshot(i)
        if center == "com":
            c = np.average(s["position"], axis=0, weights=s["mass"])
        else:
            c = measure.density_center(s["position"], s["mass"])
        out.append(measure.lagrangian_radii(s["position"], s["mass"], c, fractions))
    return np.array(out)


def _crossing_time(snap):
    """R_h / sigma_1D in Myr (pc / (km/s) = 0.978 Myr)."""
    c = np.average(snap["position"], axis=0, weights=snap["mass"])
    r_h = measure.half_mass_radius(snap["position"], snap["mass"], c)
    return 0.9777922216807892 * r_h / measure.sigma_1d(snap["velocity"])


def _virial(gas, n, mass, t_end, dt_output, seed):
    return {
        "gas": gas,
        "stars": {"start": "virial", "n_stars": n, "imf": "equal", "mass_total": mass},
        "run": {"t_end": t_end, "dt_output": dt_output, "seed": seed},
    }


def test_a_isolated_plummer_keeps_lagrangian_radii_and_energy(tmp_path):
    """(a) 400 stars, no gas, 10 crossing times: 25/50/75% radii within 10%, dE/E < 1e-4.

    Radii about the centre of mass, averaged over the first and the last 1.5 Myr
    (three outputs each) to damp the N = 400 sampling noise of single snapshots.
    """
    d = _virial({"law": "static", "M0": 0.0, "R_pl0": 0.5}, 400, 1000.0, 10.0, 0.5, 11)
    data = _run(tmp_path, d)
    t_cross = _crossing_time(data.snapshot(0))
    assert data.times[-1] >= 10 * t_cross
    radii = _radii(data, (0.25, 0.5, 0.75), center="com")
    ratio = radii[-3:].mean(axis=0) / radii[:3].mean(axis=0)
    assert np.all(np.abs(ratio - 1) < 0.10), ratio
    assert np.max(np.abs(data.energy["total_error"])) < 1e-4
    assert np.all(data.energy["work_background"] == 0.0)


def test_b_virial_stars_in_static_gas_keep_half_mass_radius(tmp_path):
    """(b) SFE 0.3 in a static Plummer gas of the same scale radius: R_h within 10% for 5 Myr."""
    d = _virial({"law": "static", "M0": 2333.0, "R_pl0": 0.5}, 300, 1000.0, 5.0, 0.5, 12)
    data = _run(tmp_path, d)
    assert data.times[-1] >= 5 * _crossing_time(data.snapshot(0))
    r_h = _radii(data, 0.5)
    assert np.all(np.abs(r_h / r_h[0] - 1) < 0.10), r_h / r_h[0]
    assert np.max(np.abs(data.energy["total_error"])) < 1e-4
    # the gas matters: without it these stars (virialised with it) would fly apart
    s = data.snapshot(0)
    free = measure.bound_fraction(s["position"], s["velocity"], s["mass"], softening=0.005)
    assert free.mass_fraction < 0.5


def test_c_instantaneous_removal(tmp_path):
    """(c) tau_M = 0 at t_ge = 0.5 Myr.

    SFE 0.75: R_h settles near SFE/(2 SFE - 1) = 1.5 times its start; measured
    as the mean R_h/R_h(0) over 8-16 Myr (~10 new crossing times), accepted in
    [1.3, 1.9] (N = 300: R_h oscillates by +-15% after the removal).
    SFE 0.2: bound (with the gas) before removal, and after it less than half
    the mass bound and R_h growing.
    """
    gas = {"law": "decaying", "M0": 1000.0 / 3.0, "R_pl0": 0.5, "t_ge": 0.5, "tau_M": 0.0}
    data = _run(tmp_path, _virial(gas, 300, 1000.0, 16.0, 1.0, 13), "sfe075")
    r_h = _radii(data, 0.5)
    late = r_h[data.times >= 8.0] / r_h[0]
    assert 1.3 < late.mean() < 1.9, late
    assert data.background_table["M_pl"][0] > 0 and data.background_table["M_pl"][-1] == 0

    gas = {"law": "decaying", "M0": 4000.0, "R_pl0": 0.5, "t_ge": 0.5, "tau_M": 0.0}
    data = _run(tmp_path, _virial(gas, 300, 1000.0, 4.0, 0.5, 14), "sfe020")
    bg = data.background
    fractions = []
    for i, t in enumerate(data.times):
        s = data.snapshot(i)
        phi = bg.potential(s["position"], t)
        b = measure.bound_fraction(
            s["position"], s["velocity"], s["mass"], gas_potential=phi, softening=0.005
        )
        fractions.append(b.mass_fraction)
    fractions = np.array(fractions)
    assert np.all(fractions[data.times <= 0.5] > 0.9), fractions
    assert np.all(fractions[data.times >= 1.5] < 0.5), fractions
    r_h = _radii(data, 0.5)
    assert r_h[-1] > 2.0 * r_h[0]


def test_d_energy_budget_with_time_dependent_background(tmp_path):
    """(d) gradual formation in a collapsing then expanding gas: budget closes to 1e-3.

    The error is relative to the largest |T| + |W| + |Phi_gas| so far; the work
    done by the background is large (so leaving it out would fail by far), and
    the stars enter at the Bridge boundary after their birth.
    """
    d = {
        "gas": {
            "law": "parameterized",
            "M0": 3000.0,
            "R_pl0": 1.0,
            "t_ge": 1.0,
            "t_exp": 0.5,
            "F_ret_max": 2.5,
        },
        "stars": {"start": "gradual", "n_stars": 200, "imf": "equal", "mass_total": 500.0},
        "run": {"t_end": 4.0, "dt_output": 0.25, "seed": 15},
    }
    data = _run(tmp_path, d)
    en = data.energy
    assert np.max(np.abs(en["total_error"])) < 1e-3
    scale = np.maximum.accumulate(
        np.abs(en["kinetic"]) + np.abs(en["potential_stars"]) + np.abs(en["potential_gas"])
    )
    closing = en["total"] - en["energy_added"] - en["work_background"]
    np.testing.assert_allclose(closing[1:] / scale[1:], en["total_error"][1:], rtol=1e-12)
    assert np.max(np.abs(en["work_background"])) > 0.5 * scale[-1]  # the work is no detail
    assert np.max(np.abs(en["total"] - en["energy_added"])) > 100 * 1e-3 * scale[-1]
    # the background the stars felt moved: M_pl, R_pl per output match the model
    bg = data.background
    np.testing.assert_allclose(data.background_table["R_pl"], bg.scale_radius(data.times))
    assert data.background_table["R_pl"][-1] > 10 * data.background_table["R_pl"][0]
    # stars enter at the first Bridge boundary at/after their birth, never before
    dt = dict(zip(data.steps["time_myr"], data.steps["dt_bridge"], strict=True))
    for i, t in enumerate(data.times):
        s = data.snapshot(i)
        assert np.all(s["t_birth"] <= t)
        if i:
            n_due = np.sum(data.snapshot(-1)["t_birth"] <= t - dt[data.times[i - 1]])
            assert len(s["id"]) >= n_due
    assert len(data.snapshot(-1)["id"]) == 200


def test_star_entry_and_kicks_match_a_numpy_leapfrog(tmp_path):
    """Two test stars (1e-8 Msun: no mutual force) in a static Plummer gas, the second born
    mid-interval at 0.3 Myr: the run equals a kick-drift-kick leapfrog started with a half
    kick at the first Bridge boundary after the birth (0.3125 Myr), to 1e-9 pc."""
    from amuse.units import units

    from dcaf_extract import tables
    from dcaf_sim.gas.background import StaticPlummer

    x0 = np.array([[1.0, 0.0, 0.0], [0.0, -0.5, 0.0]])
    v0 = np.array([[0.0, 1.5, 0.0], [1.0, 0.0, 0.5]])
    births = tmp_path / "births.ecsv"
    tables.write_births(
        births,
        id=[1, 2],
        t_birth=[0.0, 0.3],
        t_first=[0.0, 0.3],
        mass=[1e-8, 1e-8],
        position=x0,
        velocity=v0,
        provenance=tables.make_provenance(inputs=[], options={}),
    )
    dt = 1.0 / 64.0
    d = {
        "gas": {"law": "static", "M0": 1000.0, "R_pl0": 1.0},
        "stars": {"births": str(births), "births_phase_space": "table"},
        "run": {"t_end": 1.0, "dt_output": 0.125, "seed": 1, "dt_bridge": dt},
    }
    data = _run(tmp_path, d)
    # AMUSE's own conversion (Myr, pc, km/s) for the numpy leapfrog
    k = float(((1.0 | units.Myr) * (1.0 | units.kms)).value_in(units.parsec))
    bg = StaticPlummer(1000.0, 1.0)
    for star, t_entry in ((0, 0.0), (1, 20 * dt)):
        x, v = x0[star].copy(), v0[star].copy()
        n_steps = round((1.0 - t_entry) / dt)
        v += 0.5 * dt * k * bg.acceleration(x, 0.0)
        for i in range(n_steps):
            x += dt * k * v
            v += (1.0 if i < n_steps - 1 else 0.5) * dt * k * bg.acceleration(x, 0.0)
        final = data.snapshot(-1)
        j = int(np.flatnonzero(final["id"] == star + 1)[0])
        np.testing.assert_allclose(final["position"][j], x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(final["velocity"][j], v, rtol=0, atol=1e-9)
    # the late star is absent before its entry and carries its birth time
    assert list(data.snapshot(2)["id"]) == [1] and list(data.snapshot(3)["id"]) == [1, 2]
    np.testing.assert_array_equal(final["t_birth"], [0.0, 0.3])
