"""The registries: gas profiles and laws, integrators, grid presets; one schema of keys.

A throw-away profile (the Hernquist sphere of docs/design.md, registered as
"test-hernquist", a name no real profile takes) is one class (three closed forms) and
one registry line; the registry, the config, the background and the star formation
take it with no other edit. A throw-away integrator (ph4 with its accuracy parameter as
an option and a softening of its own) and that profile go through the command line,
the config and a run with no other edit either; a throw-away integrator that AMUSE does
not have reaches the command line's choices, the config and a run's set-up (its
schedule checks), which start no AMUSE worker. The AREPO format of docs/design.md does
the same for the extraction (tests/extract/readers/test_registry.py). Parts registered
here have throw-away names, so that adding a real part of the same kind breaks nothing.
"""

import json
import re
from typing import ClassVar

import numpy as np
import pytest

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN as G
from dcaf_extract.models import plummer
from dcaf_sim import formation
from dcaf_sim.cli import main as cli_main
from dcaf_sim.config import RunConfig
from dcaf_sim.gas import LAWS, PROFILES
from dcaf_sim.gas.background import Background, StaticPlummer, background_from_dict
from dcaf_sim.gas.laws import StaticLaw, TwoPhaseLaw
from dcaf_sim.gas.profiles import Plummer, RadialProfile
from dcaf_sim.gas.schema import GAS_PARAMETERS, upgrade_gas_table
from dcaf_sim.grid import preset
from dcaf_sim.grid.presets import PRESETS
from dcaf_sim.integrators import INTEGRATORS
from dcaf_sim.integrators.base import Integrator, Segment, softening_option
from dcaf_sim.integrators.petar import PetarIntegrator
from dcaf_sim.integrators.ph4 import Ph4Integrator
from dcaf_sim.parameters import Parameter
from dcaf_sim.run.model import _Run
from dcaf_sim.run.runfile import read_run


class Hernquist(RadialProfile):
    """rho = M a / (2 pi r (r + a)^3) (Hernquist 1990), under a throw-away name."""

    name = "test-hernquist"

    def density(self, r, mass, radius):
        r = np.asarray(r, dtype=float)
        return mass * radius / (2.0 * np.pi * r * (r + radius) ** 3)

    def enclosed_mass(self, r, mass, radius):
        r = np.asarray(r, dtype=float)
        return mass * r**2 / (r + radius) ** 2

    def potential(self, r, mass, radius):
        return -G * mass / (np.asarray(r, dtype=float) + radius)


@pytest.fixture
def hernquist():
    with PROFILES.registered(Hernquist.name, Hernquist):
        yield Hernquist


def _config(gas, stars=None):
    return {
        "gas": gas,
        "stars": stars or {"start": "gradual", "n_stars": 20, "imf": "equal"},
        "run": {"t_end": 1.0, "seed": 3},
    }


def test_a_registered_profile_is_a_background_and_a_config(hernquist, rng):
    d = {"law": "static", "profile": "test-hernquist", "M0": 800.0, "R_pl0": 0.5, "t_ge": 1.0}
    cfg = RunConfig.from_dict(_config(d))
    bg = cfg.gas.background
    assert isinstance(bg.profile, Hernquist) and cfg.gas.profile == "test-hernquist"
    pos = rng.normal(size=(30, 3))
    r = np.linalg.norm(pos, axis=1)
    np.testing.assert_allclose(bg.potential(pos, 0.3), -G * 800.0 / (r + 0.5), rtol=1e-14)
    # the general acceleration, -G M(<r) x / r^3, is minus the gradient of the potential
    h = 1e-6
    grad = np.stack(
        [
            (bg.potential(pos + h * e, 0.3) - bg.potential(pos - h * e, 0.3)) / (2 * h)
            for e in np.eye(3)
        ],
        axis=1,
    )
    np.testing.assert_allclose(bg.acceleration(pos, 0.3), -grad, rtol=1e-6, atol=1e-9)
    # the run file's record rebuilds it while the profile is registered
    again = background_from_dict(json.loads(json.dumps(bg.to_dict())))
    assert again == bg and again.to_dict()["profile"] == "test-hernquist"
    assert RunConfig.from_dict(cfg.to_dict()) == cfg


def test_the_general_potential_rate_of_a_new_profile(hernquist, rng):
    """dPhi/dt of a homologous profile from its potential and enclosed mass alone."""
    law = TwoPhaseLaw(M0=900.0, R_pl0=0.8, t_ge=1.0, F_ret_max=2.0, t_exp=0.5, Mdot=50.0)
    bg = Background(Hernquist(), law)
    pos = rng.normal(size=(12, 3))
    for t in (0.4, 1.7):  # the collapse (mass and radius change) and the expansion
        step = 1e-6
        numeric = (bg.potential(pos, t + step) - bg.potential(pos, t - step)) / (2 * step)
        np.testing.assert_allclose(bg.dphi_dt(pos, t), numeric, rtol=1e-6, atol=1e-9)


def test_general_forms_agree_with_plummer_closed_forms(rng):
    """The general methods of RadialProfile, applied to a Plummer, give its closed forms."""
    p = Plummer()
    r = np.geomspace(0.01, 20.0, 40)
    general = RadialProfile.potential_rate(p, r, 500.0, 0.7, -30.0, 0.2)
    np.testing.assert_allclose(general, p.potential_rate(r, 500.0, 0.7, -30.0, 0.2), rtol=1e-12)
    pos = rng.normal(size=(25, 3))
    np.testing.assert_allclose(
        RadialProfile.acceleration(p, pos, 500.0, 0.7), p.acceleration(pos, 500.0, 0.7),
        rtol=1e-12,
    )  # fmt: skip
    sigma = RadialProfile.jeans_dispersion(p, r, 500.0, 0.7)
    np.testing.assert_allclose(sigma, plummer.velocity_dispersion_1d(r, 500.0, 0.7), rtol=2e-3)
    radii = np.linalg.norm(RadialProfile.sample_positions(p, 20000, 0.7, rng), axis=1)
    half = 0.7 * plummer.HALF_MASS_OVER_SCALE
    assert np.median(radii) == pytest.approx(half, rel=0.03)


def test_virial_start_in_a_new_profile_is_in_equilibrium(hernquist, rng):
    """formation.virial draws from the profile it is given (isotropic Jeans velocities)."""
    bg = Background(Hernquist(), StaticLaw(M0=2000.0, R_pl0=0.5))
    r = np.linalg.norm(bg.profile.sample_positions(20000, 0.5, rng), axis=1)
    assert np.median(r) == pytest.approx(0.5 * (1 + np.sqrt(2)), rel=0.03)  # Hernquist r_h
    plan = formation.virial(
        n_stars=3000, imf="equal", mass_total=1000.0, gas_mass=2000.0,
        gas_scale_radius=0.5, rng=12, profile=bg.profile,
    )  # fmt: skip
    pos = bg.profile.sample_positions(500, 0.5, rng)
    vel = bg.profile.equilibrium_velocities(pos, 3000.0, 0.5, rng)
    v_esc = np.sqrt(-2.0 * bg.profile.potential(np.linalg.norm(pos, axis=1), 3000.0, 0.5))
    assert np.all(np.linalg.norm(vel, axis=1) < v_esc)  # none starts unbound
    q = formation.virial_ratio(plan.mass, plan.position, plan.velocity, bg, 0.0)
    assert q == pytest.approx(0.5, abs=0.03)


def test_every_law_takes_exactly_its_keys():
    """The config, the background and the laws read one list of keys per law."""
    for name in LAWS:
        law = LAWS[name]
        assert all(p.name in GAS_PARAMETERS for p in law.parameters), name
        with pytest.raises(ValueError, match=r"\[gas\] unknown key\(s\) nonsense"):
            RunConfig.from_dict(_config({"law": name, "nonsense": 1.0}))
        for p in law.parameters:
            if p.required:
                with pytest.raises(ValueError, match=rf"\[gas\] needs {p.name}"):
                    RunConfig.from_dict(_config({"law": name}))
                break


def test_former_names_are_read():
    """[gas] model and after = "model" (the former names) give the same config."""
    gas = {"M0": 300.0, "R_pl0": 1.0, "t_ge": 1.0, "t_exp": 0.5, "F_ret_max": 2.0}
    old = RunConfig.from_dict(_config({"model": "parameterized", **gas}))
    new = RunConfig.from_dict(_config({"law": "parameterized", **gas}))
    assert old == new and new.to_dict()["gas"]["law"] == "parameterized"
    record = {"model": "tabulated", "t": [0.0, 1.0], "M_pl": [1.0, 1.0], "R_pl": [1.0, 2.0]}
    upgraded = upgrade_gas_table({**record, "after": "model", "continuation": gas})
    assert upgraded["law"] == "tabulated" and upgraded["after"] == "parameterized"
    bg = background_from_dict({**record, "after": "model", "continuation": gas})
    assert bg.law.after == "parameterized" and bg.scale_radius(1.0) == 2.0
    with pytest.raises(ValueError, match=r"law must be one of .* former name of law"):
        RunConfig.from_dict(_config({"model": "plummer", **gas}))


def test_short_constructors_name_their_own_keywords():
    with pytest.raises(ValueError, match=r"M0 must be >= 0 .*mass is M0"):
        StaticPlummer(-1.0, 1.0)
    assert StaticPlummer(0.0, 1.0).potential(np.zeros(3), 0.0) == 0.0


class Ph4Eta(Ph4Integrator):
    """ph4 with its accuracy parameter as a [run] key, and a softening of its own."""

    name = "test-ph4-eta"
    options = (
        softening_option(0.01),
        Parameter("timestep_parameter", "", "ph4's eta", minimum=0, strict=True, default=0.14),
    )


@pytest.mark.amuse
def test_a_new_integrator_and_profile_need_no_other_edit(tmp_path, hernquist, capsys):
    (tmp_path / "run.toml").write_text(
        '[gas]\nlaw = "static"\nprofile = "test-hernquist"\nM0 = 200.0\nR_pl0 = 0.5\n'
        't_ge = 0.125\n[stars]\nn_stars = 8\nimf = "equal"\nmass_total = 4.0\n'
        "[run]\nt_end = 0.25\ndt_output = 0.125\nseed = 1\ntimestep_parameter = 0.05\n"
    )
    out = tmp_path / "RUN.h5"
    args = ["run", str(tmp_path / "run.toml"), "-o", str(out), "--no-progress"]
    with INTEGRATORS.registered(Ph4Eta.name, Ph4Eta):
        # its keys are its own: ph4 refuses them, by name
        assert cli_main([*args, "--integrator", "ph4"]) == 1
        err = capsys.readouterr().err
        assert "timestep_parameter is an option of integrator 'test-ph4-eta'" in err
        assert cli_main([*args, "--integrator", Ph4Eta.name]) == 0
    run = read_run(out)
    assert run.complete and run.attrs["integrator"] == Ph4Eta.name
    assert run.integrator_parameters["timestep_parameter"] == 0.05
    assert run.integrator_parameters["softening_pc"] == 0.01  # its default, not ph4's
    assert run.config["run"]["softening"] == 0.01
    record = json.loads(run.attrs["background"])
    assert record["profile"] == "test-hernquist" and record["law"] == "static"
    assert len(run.snapshot(run.n_outputs - 1)["id"]) == 8


class Leapfrog(Integrator):
    """A throw-away integrator: its own keys and softening, never started here."""

    name = "test-leapfrog-double"
    options = (
        softening_option(0.02),
        Parameter("order", "", "order of the scheme", minimum=2, default=2),
    )
    interface_module = "amuse.community.test_leapfrog_double.interface"
    distribution = "amuse-test-leapfrog-double"
    schedules: ClassVar[list] = []  # what check_schedule was given

    @classmethod
    def check_available(cls):
        """Taken as installed: the set-up is the subject here (no worker is started)."""

    @classmethod
    def check_schedule(cls, values, dt_bridge):
        cls.schedules.append((dict(values), np.array(dt_bridge)))

    def _start(self):  # pragma: no cover (a run's set-up starts no worker)
        raise AssertionError("not started")

    def parameters(self):  # pragma: no cover
        return {"code": self.name}


def test_a_new_integrator_and_profile_reach_the_run_without_amuse(tmp_path, hernquist, capsys):
    """The command line, the config and a run's set-up take a registered integrator
    and profile, with their own defaults, and no AMUSE worker is started."""
    gas = {"law": "static", "profile": "test-hernquist", "M0": 200.0, "R_pl0": 0.5, "t_ge": 0.125}
    d = {**_config(gas), "run": {"t_end": 0.5, "seed": 2, "integrator": Leapfrog.name}}
    with pytest.raises(ValueError, match="integrator must be one of ") as refused:
        RunConfig.from_dict(d)
    assert str(refused.value).endswith(f"got {Leapfrog.name!r}")  # the offending value
    assert all(repr(name) in str(refused.value) for name in ("ph4", "petar"))  # the choices
    with INTEGRATORS.registered(Leapfrog.name, Leapfrog):
        with pytest.raises(SystemExit) as stop:
            cli_main(["run", "--help"])
        assert stop.value.code == 0
        choices = re.search(r"--integrator \{([^}]*)\}", capsys.readouterr().out).group(1)
        assert {"ph4", "petar", Leapfrog.name} <= set(choices.split(","))
        cfg = RunConfig.from_dict(d)
        assert cfg.run.options == {"softening": 0.02, "order": 2}  # its defaults, not ph4's
        with pytest.raises(ValueError, match=r"\[run\] r_bin is an option of integrator 'petar'"):
            RunConfig.from_dict({**d, "run": {**d["run"], "r_bin": 0.01}})
        run = _Run(cfg, tmp_path / "RUN.h5", progress=False, stop_after_outputs=None)
        header = run.header()
    assert run.eps == 0.02 and header["integrator"] == Leapfrog.name
    assert header["config"]["run"]["order"] == 2
    assert header["background"]["profile"] == "test-hernquist"
    options, schedule = Leapfrog.schedules[-1]  # the run checked its steps with it
    assert options == {"softening": 0.02, "order": 2}
    np.testing.assert_array_equal(schedule, run.schedule.dt_bridge)
    assert not (tmp_path / "RUN.h5").exists()  # a set-up writes nothing


def test_every_integrator_declares_its_softening():
    """No integrator falls back on another's default (or on 0) for its softening."""
    for name in INTEGRATORS:
        cls = INTEGRATORS[name]
        soft = {p.name: p for p in cls.options}.get("softening")
        assert soft is not None and soft.default is not None, name
        assert cls.interface_module and cls.distribution, name
    assert {p.name: p.default for p in Ph4Integrator.options}["softening"] == 0.005
    assert {p.name: p.default for p in PetarIntegrator.options}["softening"] == 0.0
    gas = {"law": "static", "M0": 1.0, "R_pl0": 1.0, "t_ge": 1.0}
    d = {**_config(gas), "run": {"t_end": 1.0, "seed": 1, "integrator": "petar"}}
    cfg = RunConfig.from_dict(d)
    assert cfg.run.softening_pc == 0.0
    assert set(cfg.run.options) == {"softening", "r_bin", "r_out", "dt_soft"}
    d["run"].update(r_bin=0.02, r_out=0.01)
    with pytest.raises(ValueError, match=r"\[run\] r_bin \(0.02 pc\) must be smaller"):
        RunConfig.from_dict(d)


def test_petar_derives_its_radii_per_segment_from_the_segments_stars(rng):
    """PeTar's worker options: its authors' rule on the stars given, the config's values kept."""
    from dcaf_sim.integrators.petar_parameters import petar_parameters

    m = np.full(64, 0.5)
    x, v = rng.normal(scale=0.3, size=(64, 3)), rng.normal(size=(64, 3))
    auto = {"r_bin": "auto", "r_out": "auto", "dt_soft": "auto"}
    opts, record = PetarIntegrator.worker_options(auto, Segment(m, x, v, dt_max=2.0**-6))
    ref = petar_parameters(m, x, v, dt_max=2.0**-6)
    assert opts == ref.integrator_options() and record["n_stars"] == 64
    fixed, _ = PetarIntegrator.worker_options(
        {**auto, "r_out": 0.05, "r_bin": 0.001}, Segment(m, x, v, dt_max=2.0**-6)
    )
    assert (fixed["r_out"], fixed["r_bin"]) == (0.05, 0.001)
    lone, record = PetarIntegrator.worker_options(auto, Segment(m[:1], x[:1], v[:1], 2.0**-5))
    assert lone["dt_soft"] == 2.0**-5 and record["n_stars"] == 1
    with pytest.raises(ValueError, match="exceeds the smallest Bridge step"):
        PetarIntegrator.check_schedule({**auto, "dt_soft": 2.0**-4}, np.array([2.0**-5]))


def test_grid_presets_are_a_registry():
    spec = {**PRESETS["paper-demo"], "name": "test-tiny", "realizations": 1}
    with PRESETS.registered("test-tiny", spec):
        assert preset("test-tiny").n_realizations == len(preset("paper-demo").models)
        with pytest.raises(SystemExit):  # the command line offers it, and only the known
            cli_main(["grid", "--preset", "nope", "--dry-run"])
        assert cli_main(["grid", "--preset", "test-tiny", "--dry-run", "--json"]) == 0
    with pytest.raises(ValueError, match="grid preset must be one of"):
        preset("test-tiny")
