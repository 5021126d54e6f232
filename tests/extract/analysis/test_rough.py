"""The rough synthetic generator: what it writes, and that the extraction finds the drifting
cloud's centre in every snapshot (``--center auto``) where the domain centre fails."""

import json
import re
import warnings

import numpy as np
import pytest

from dcaf_extract import tables
from dcaf_extract.analysis.region import CenterOffsetWarning
from dcaf_extract.cli import main as cli_main
from dcaf_extract.cli.commands.info import summarise
from dcaf_extract.fits.quality import FitQualityWarning
from dcaf_extract.models import clouds
from dcaf_extract.models.gasmodel import TwoPhaseGasModel
from dcaf_extract.pipeline import ExtractOptions, run_extraction
from dcaf_extract.snapshot.series import SnapshotSeries
from dcaf_extract.synthetic import TRUTH_FILE, StarFormation, write_series

# the series of benchmarks/extract_rough.py (docs/benchmarks.md)
T0, DT = 0.5, 0.25
GAS = TwoPhaseGasModel(M0=4000.0, R_pl0=1.5, t_ge=T0 + 2.0, F_ret_max=2.5, t_exp=1.2, t0=T0)
STARS = StarFormation(M_star=800.0, eta_r=0.5, eta_sigma=0.3, kappa_sigma=1.8)
TIMES = T0 + DT * np.arange(-1, 13)
N_GAS = 20_000


def _mass_weighted_lnf(sigma, clip_sigma):
    """Mean and standard deviation of ln F over the mass of a capped log-normal field."""
    y = np.linspace(-12.0, 12.0, 400_001)
    volume = np.exp(-0.5 * ((y + 0.5 * sigma**2) / sigma) ** 2)  # ln L, volume-weighted
    capped = np.minimum(y, clip_sigma * sigma - 0.5 * sigma**2)
    mass = np.exp(capped) * volume
    mass /= mass.sum()
    lnf = capped - np.log(np.sum(np.exp(capped) * volume) / volume.sum())
    mean = float(np.sum(mass * lnf))
    return mean, float(np.sqrt(np.sum(mass * (lnf - mean) ** 2)))


@pytest.fixture(scope="module")
def rough(tmp_path_factory):
    """One rough STARFORGE series, extracted with the default centre and the domain centre."""
    base = tmp_path_factory.mktemp("rough")
    series = write_series(
        base / "snaps",
        layout="starforge",
        gas=GAS,
        stars=STARS,
        times_myr=TIMES,
        seed=1,
        n_gas=N_GAS,
        realism="rough",
    )
    auto = run_extraction(SnapshotSeries.open(series.directory), base / "auto")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        domain = run_extraction(
            SnapshotSeries.open(series.directory),
            base / "domain",
            options=ExtractOptions(center="domain"),
        )
    return series, auto, domain, caught


def test_truth_file_names_its_clocks(rough):
    series, *_ = rough
    truth = json.loads((series.directory / TRUTH_FILE).read_text())
    assert truth["realism"] == "rough" and truth["format_version"] == 2
    assert set(truth["clocks"]) == {"simulation", "since_t0"}
    # the constructor's t_ge is on the simulation clock, the planted one since t0
    assert truth["gas_model"]["t_ge"] == pytest.approx(2.5)
    law = truth["planted"]["law"]
    assert law["t_ge"] == pytest.approx(2.0) and law["t0_sim"] == pytest.approx(T0)
    assert truth["t0_myr"] == pytest.approx(T0)
    np.testing.assert_allclose(truth["times_myr"], TIMES)
    assert law["F_ret_max"] == 2.5 and law["eta_r"] == 0.5
    assert law["R_pl_star"] == pytest.approx(0.5 * 1.5)
    np.testing.assert_allclose(truth["centers_pc"], series.centers)
    # a fifth of the stars in three subclusters; the first star (t0) in the main cloud
    member = np.array(truth["births"]["subcluster"])
    assert np.mean(member >= 0) == pytest.approx(0.2, abs=0.01)
    assert set(member[member >= 0]) == {0, 1, 2} and member[0] == -1
    assert min(truth["births"]["t_birth_myr"]) == pytest.approx(T0)


def test_cloud_is_off_centre_and_drifts(rough):
    series, *_ = rough
    box_centre = np.full(3, 0.5 * series.box_size_pc)
    params = series.params
    assert np.linalg.norm(params["offset_pc"]) == pytest.approx(1.5 * GAS.R_pl0)
    assert np.linalg.norm(params["drift_kms"]) == pytest.approx(1.0)
    np.testing.assert_allclose(series.centers[1], box_centre + params["offset_pc"])
    moved = series.centers[-1] - series.centers[1]
    travel = np.linalg.norm(params["drift_kms"]) * (TIMES[-1] - T0) / 0.9777922216807892
    assert np.linalg.norm(moved) == pytest.approx(travel, rel=1e-9)
    # the gas in every snapshot is centred on the planted centre
    s = SnapshotSeries.open(series.directory)
    for i in (0, 5, len(TIMES) - 1):
        snap = s[i]
        com = snap.gas.mass @ snap.gas.position / snap.gas.mass.sum()
        assert np.linalg.norm(com - series.centers[i]) < 0.05 * GAS.R_pl0


def test_gas_is_drawn_afresh_with_lognormal_fluctuations(rough):
    series, *_ = rough
    s = SnapshotSeries.open(series.directory)
    profile = clouds.GaussianSphere()
    a, b = s[6], s[7]
    scaled = [
        (snap.gas.position - series.centers[i]) / float(GAS.scale_radius(TIMES[i]))
        for i, snap in ((6, a), (7, b))
    ]
    # not the same particles rescaled (as the ideal writer does)
    assert np.mean(np.all(np.abs(scaled[0] - scaled[1]) < 1e-6, axis=1)) < 1e-3
    for i, snap in ((6, a), (7, b)):
        rel = snap.gas.position - series.centers[i]
        r = np.linalg.norm(rel, axis=1)
        smooth = profile.density(r, float(GAS.mass(TIMES[i])), float(GAS.scale_radius(TIMES[i])))
        lnf = np.log(snap.gas.density / smooth)
        # particles sample rho, so ln F at a particle is the mass-weighted log-normal
        # (mean +sigma^2/2), capped at 3 sigma: expected mean and spread by quadrature;
        # the trilinear field is a little smoother than its grid (rel 0.08)
        mean, spread = _mass_weighted_lnf(1.0, 3.0)
        assert np.mean(lnf) == pytest.approx(mean, abs=0.08)
        assert np.std(lnf) == pytest.approx(spread, rel=0.08)


def test_potential_includes_the_stars(rough):
    series, *_ = rough
    s = SnapshotSeries.open(series.directory)
    i = len(TIMES) - 3
    snap = s[i]
    rel = snap.gas.position - series.centers[i]
    cloud = clouds.GaussianSphere().potential(
        np.linalg.norm(rel, axis=1), float(GAS.mass(TIMES[i])), float(GAS.scale_radius(TIMES[i]))
    )
    pick = np.arange(0, snap.gas.n, 97)
    stars = clouds.point_mass_potential(
        snap.gas.position[pick], snap.stars.position, snap.stars.mass, softening=0.01
    )
    assert np.min(-stars) > 0.01 * np.min(-cloud[pick])  # the stars matter
    # float32 in the file
    np.testing.assert_allclose(snap.gas.potential[pick], cloud[pick] + stars, rtol=1e-5)


def test_stars_move_between_birth_and_first_snapshot(rough):
    series, auto, *_ = rough
    births = tables.read_births(auto.files["births"])
    found = np.array([p["center"] for p in tables.read_profiles(auto.files["profiles"])])
    truth = series.births
    order = np.argsort(truth.id)
    j = order[np.searchsorted(truth.id[order], births["id"])]
    first = np.searchsorted(TIMES - T0, births["t_first"] - 1e-9)
    # births.ecsv is about the centre found in the star's first snapshot: undo its error
    pos = np.column_stack([births["x"], births["y"], births["z"]])
    pos = pos + found[first] - series.centers[first]
    moved = np.linalg.norm(pos - truth.position[j], axis=1)
    dt = births["t_first"] - (truth.t_birth[j] - T0)
    now = dt < 1e-9  # born at a snapshot time (the first star, at t0)
    assert now.sum() >= 1 and np.all(moved[now] < 1e-6)
    late = dt > 0.05
    assert np.mean(late) > 0.5
    # the star's own velocity (in the cloud's frame) times the delay, gravity aside
    drift = np.linalg.norm(truth.velocity[j], axis=1) * dt / 0.9777922216807892
    assert np.median(moved[late] / drift[late]) == pytest.approx(1.0, abs=0.1)


def test_auto_centre_follows_the_cloud(rough):
    series, auto, *_ = rough
    prof = tables.read_profiles(auto.files["profiles"])
    found = np.array([p["center"] for p in prof])
    err = np.linalg.norm(found - series.centers, axis=1)
    # the run's warning threshold; typically half of it (docs/benchmarks.md)
    assert np.max(err) < 0.1 * GAS.R_pl0 and np.median(err) < 0.05 * GAS.R_pl0
    import h5py

    with h5py.File(auto.files["profiles"]) as f:
        assert f["snapshots/000000/center"].attrs["unit"] == "pc"
    info = tables.read_provenance(auto.files["benchmark"])["center"]
    assert info["mode"] == "auto" and info["offset_t0_pc"] == 0.0
    np.testing.assert_allclose(info["center_t0_pc"], found[1])
    np.testing.assert_allclose(info["domain_center_t0_pc"], np.full(3, 0.5 * series.box_size_pc))


def test_domain_centre_warns_and_fails(rough):
    series, auto, domain, caught = rough
    warned = [w for w in caught if issubclass(w.category, CenterOffsetWarning)]
    assert len(warned) == 1
    text = str(warned[0].message)
    assert "R_pl0 (R_pl0 ~" in text and "from the centre of the gas at t0" in text
    assert "--center auto" in text
    info = tables.read_provenance(domain.files["benchmark"])["center"]
    assert info["offset_t0_pc"] == pytest.approx(1.5 * GAS.R_pl0, rel=0.05)
    # in units of the gas's own size about its centre, not of R_pl0 fitted about the
    # domain centre (which the offset inflates)
    assert 1.0 < info["offset_t0_over_R_pl0"] < 2.5
    assert domain.benchmark["R_pl0"] > 1.3 * GAS.R_pl0
    clean = series.planted["noiseless"]
    # the domain centre gets the gas wrong (the failure the auto centre removes)
    assert abs(domain.benchmark["F_ret_max"] / clean["F_ret_max"] - 1) > 0.3
    assert abs(domain.benchmark["R_pl0"] / clean["R_pl0"] - 1) > 0.3
    assert abs(auto.benchmark["R_pl0"] / clean["R_pl0"] - 1) < 0.05


def test_info_reports_the_offset(rough, capsys):
    series, *_ = rough
    s = summarise(SnapshotSeries.open(series.directory))
    off = s["center_offset_t0"]
    assert off["offset_pc"] == pytest.approx(1.5 * GAS.R_pl0, abs=0.05 * GAS.R_pl0)
    assert cli_main(["info", str(series.directory)]) == 0
    out = capsys.readouterr().out
    assert f"{off['offset_pc']:.4g} pc from the domain centre" in out


def test_run_command_warns_in_one_line(rough, tmp_path, capsys):
    series, *_ = rough
    box_centre = [str(x) for x in np.full(3, 0.5 * series.box_size_pc)]
    rc = cli_main(
        ["run", str(series.directory), "-o", str(tmp_path), "--quiet", "--center", *box_centre]
    )
    assert rc == 0
    captured = capsys.readouterr()
    lines = [x for x in captured.err.splitlines() if "warning" in x]
    assert all(x.startswith("dcaf-extract run: warning: ") for x in lines)
    # the centre's once; the others are the fits' own notes, each on one line
    assert sum("the analysis centre" in x for x in lines) == 1
    assert all(f"{series.directory}: " in x for x in lines if "the analysis centre" not in x)
    # every time in the summary line says its clock
    summary = captured.out.splitlines()[0]
    assert f"first star t0 = {T0:.4g} Myr (simulation clock)" in summary
    assert "t_ge - t0 = " in summary


def test_synth_command_writes_a_rough_series(tmp_path, capsys):
    rc = cli_main(
        [
            "synth", str(tmp_path / "s"), "--realism", "rough", "--n-gas", "2000",
            "--n-snapshots", "5", "--M-star", "60", "--R-pl0", "1", "--M0", "1000",
            "--t0-sim", "0.4", "--t-ge", "0.6", "--t-exp", "0.5", "--profile", "uniform",
        ]
    )  # fmt: skip
    assert rc == 0
    out = capsys.readouterr().out
    assert "starforge snapshots (rough;" in out and "t0 = 0.4 Myr on the simulation clock" in out
    truth = json.loads((tmp_path / "s" / TRUTH_FILE).read_text())
    assert truth["roughness"]["profile"] == "uniform"
    assert truth["gas_model"]["t_ge"] == pytest.approx(1.0)  # simulation clock: 0.4 + 0.6
    assert truth["planted"]["law"]["t_ge_exact"] == pytest.approx(0.6)
    # the last snapshot at t_ge + 2 t_exp after t0
    assert truth["times_myr"][-1] == pytest.approx(0.4 + 0.6 + 1.0)


# ---------------------------------------------------------------- recovery
# Tolerances of docs/benchmarks.md ("Recovery on rough synthetic series"): above the
# largest error over the seeds of benchmarks/extract_rough.py; relative unless in
# ABSOLUTE (t_ge and t0_sim in Myr, kappa_sigma as a difference). Against the noiseless
# planted values (the method on the generator's exact profile and birth records).
ABSOLUTE = ("t_ge", "t0_sim", "kappa_sigma")
EXACT = {"M_star": 1e-6, "N_star": 0.0, "t0_sim": 1e-9, "t_ge": DT + 1e-9}
ROUGH = {
    "R_pl0": 0.08,
    "M0": 0.09,
    "F_ret_max": 0.21,
    "t_exp": 0.25,
    "tau_col": 0.18,
    "R_pl_ge": 0.12,
    "t_ff": 0.08,
    "SFE": 0.10,
    "SFE_region": 0.05,
    "R_pl_star": 0.06,
    "sigma0": 0.04,
    "kappa_sigma": 0.07,
    "eta_r": 0.14,
    "eta_sigma": 0.045,
    "region_radius": 0.03,
    "M_gas_region_t0": 0.05,
    "M_gas_total_t0": 0.02,
}
TOLERANCES = {
    # log-normal fluctuations (sigma_lnrho = 1), drift, subclusters, moving stars
    "rough": ROUGH,
    # the same without fluctuations: what the moving centre and the stars cost
    "smooth": {
        "R_pl0": 0.01,
        "M0": 0.015,
        "F_ret_max": 0.05,
        "t_exp": 0.05,
        "tau_col": 0.03,
        "R_pl_ge": 0.035,
        "t_ff": 0.01,
        "SFE": 0.015,
        "SFE_region": 0.02,
        "R_pl_star": 0.055,
        "sigma0": 0.04,
        "kappa_sigma": 0.06,
        "eta_r": 0.05,
        "eta_sigma": 0.04,
        "region_radius": 0.015,
        "M_gas_region_t0": 0.02,
        "M_gas_total_t0": 1e-5,
    },
    # TORCH with fluctuations, the AMR grid at half the writer's default resolution
    "torch": ROUGH,
}
CASES = {
    ("rough", 1): ("starforge", {}),
    ("rough", 2): ("starforge", {}),
    ("rough", 3): ("starforge", {}),
    ("smooth", 1): ("starforge", {"sigma_lnrho": 0.0}),
    ("smooth", 2): ("starforge", {"sigma_lnrho": 0.0}),
    ("torch", 1): ("torch", {}),
}


@pytest.fixture(scope="module")
def recovered(rough, tmp_path_factory):
    """(benchmark row, noiseless planted values) per case, each written and extracted once."""
    series, auto, *_ = rough
    out = {("rough", 1): (auto.benchmark, series.planted["noiseless"])}
    return out, tmp_path_factory.mktemp("recovery")


def _case(recovered, key):
    done, base = recovered
    if key not in done:
        layout, roughness = CASES[key]
        d = base / f"{key[0]}-{key[1]}"
        s = write_series(
            d / "snaps",
            layout=layout,
            gas=GAS,
            stars=STARS,
            times_myr=TIMES,
            seed=key[1],
            n_gas=N_GAS,
            realism="rough",
            roughness=roughness,
            torch_options={"cells_per_scale": 2.0} if layout == "torch" else None,
        )
        with warnings.catch_warnings():
            # the accuracy is the subject here; what the fits flag on rough data (per-
            # snapshot fits that run away after the expulsion) is tested on its own
            warnings.simplefilter("ignore", FitQualityWarning)
            res = run_extraction(SnapshotSeries.open(s.directory), d / "out")
        done[key] = (res.benchmark, s.planted["noiseless"])
    return done[key]


@pytest.mark.parametrize(
    "key",
    [
        pytest.param(k, marks=pytest.mark.slow) if CASES[k][0] == "torch" else k
        for k in sorted(CASES)
    ],
    ids=lambda k: f"{k[0]}-seed{k[1]}",
)
def test_parameters_recovered_within_documented_tolerances(recovered, key):
    got, clean = _case(recovered, key)
    tol = {**TOLERANCES[key[0]], **EXACT}
    bad = []
    for name, limit in tol.items():
        want = clean[name]
        err = abs(got[name] - want) if name in ABSOLUTE else abs(got[name] / want - 1.0)
        if not err <= limit:
            bad.append(f"{name}: {got[name]:.5g} against {want:.5g} (error {err:.3g} > {limit})")
    assert not bad, "; ".join(bad)


def test_one_time_origin_from_synth_to_the_summary_line(tmp_path, capsys):
    """synth's --t-ge, the truth file's planted t_ge, benchmark.ecsv and the run's summary
    line count from the same t0; only --t0-sim and t0_sim are on the simulation clock."""
    s = tmp_path / "s"
    rc = cli_main(
        [
            "synth", str(s), "--n-gas", "5000", "--n-snapshots", "10", "--M0", "2000",
            "--R-pl0", "1.5", "--M-star", "200", "--t0-sim", "0.7", "--t-ge", "1.2",
            "--t-exp", "0.6", "--no-progress",
        ]
    )  # fmt: skip
    assert rc == 0
    capsys.readouterr()
    truth = json.loads((s / TRUTH_FILE).read_text())
    law = truth["planted"]["law"]
    assert law["t_ge"] == pytest.approx(1.2) and law["t0_sim"] == pytest.approx(0.7)
    assert truth["t0_myr"] == pytest.approx(0.7)
    assert truth["gas_model"]["t_ge"] == pytest.approx(0.7 + 1.2)  # simulation clock
    assert cli_main(["run", str(s), "-o", str(tmp_path / "out"), "--quiet"]) == 0
    summary = capsys.readouterr().out.splitlines()[0]
    b = tables.read_benchmark(tmp_path / "out")
    shown = float(re.search(r"t_ge - t0 = ([0-9.eE+-]+) Myr", summary).group(1))
    assert shown == pytest.approx(b["t_ge"], rel=1e-3)
    assert "first star t0 = 0.7 Myr (simulation clock)" in summary
    assert b["t0_sim"] == pytest.approx(0.7, abs=1e-9)
    # the retention peak is a snapshot time: within one snapshot spacing of the law
    spacing = float(np.max(np.diff(truth["times_myr"])))
    assert abs(b["t_ge"] - law["t_ge"]) <= spacing + 1e-9
    assert abs(b["t_ge"] - truth["planted"]["noiseless"]["t_ge"]) <= 1e-9


def test_info_warns_of_the_offset_only_when_it_matters(rough, tmp_path, capsys):
    series, *_ = rough
    assert cli_main(["info", str(series.directory)]) == 0
    lines = capsys.readouterr().out.splitlines()
    warned = [x for x in lines if x.startswith("warning: the gas centre")]
    assert len(warned) == 1 and "--center auto" in warned[0]
    off = summarise(SnapshotSeries.open(series.directory))["center_offset_t0"]
    assert off["warn"] and off["offset_over_R_pl"] > 0.5
    # a centred Plummer cloud: the estimate is its Plummer radius, and no warning
    ideal = write_series(
        tmp_path / "ideal", layout="starforge", gas=GAS, stars=STARS, times_myr=TIMES[:4],
        seed=3, n_gas=N_GAS,
    )  # fmt: skip
    off = summarise(SnapshotSeries.open(ideal.directory))["center_offset_t0"]
    assert off["R_pl_estimate_pc"] == pytest.approx(GAS.R_pl0, rel=0.03)
    assert not off["warn"] and off["offset_over_R_pl"] < 0.02
    assert cli_main(["info", str(ideal.directory)]) == 0
    assert "warning" not in capsys.readouterr().out
