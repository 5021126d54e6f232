"""Series-level fits of the extraction (docs/method.md sections 1.4-1.5): from the
per-snapshot results of :func:`dcaf_extract.pipeline.passes.run_passes`, the retention
fractions, the global mass M0, the two-phase gas model, the birth records and their
parameters, the benchmark row and (optionally) its bootstrap intervals. Times are
relative to t0 (Myr), lengths pc, masses Msun.
"""

from dataclasses import dataclass, field

import numpy as np

from dcaf_extract.analysis.sink_history import (
    CONSERVATION_TOLERANCE,
    conservation,
    find_mergers,
    mass_growth_inside,
)
from dcaf_extract.bootstrap import birth_arrays, bootstrap_series, interval_values
from dcaf_extract.fits.births import BirthCollector, birth_parameters
from dcaf_extract.fits.gasfit import (
    fit_global_mass,
    fit_two_phase,
    model_retention,
    reconstructed_retention,
)
from dcaf_extract.fits.quality import Quality

__all__ = [
    "ACCRETION_SHARE",
    "BUDGET_RESIDUAL_SHARE",
    "bootstrap_notes",
    "MASS_EXCESS_FACTOR",
    "UNRESOLVED_RADIUS_FACTOR",
    "SeriesFit",
    "fit_series",
    "gas_budget",
    "phase_diagnosis",
    "region_data",
    "snapshot_fit_flags",
]


@dataclass
class SeriesFit:
    """The series-level results (every per-snapshot array in snapshot order).

    Attributes
    ----------
    t_rel : (n,) float
        Snapshot times since t0, Myr.
    after : (n,) bool
        The snapshots at and after t0 (the ones the gas model is fitted to).
    f_ret : (n, m) float
        Retention F_ret(r_i, t) = M(<r_i, t) / M(<r_i, t0).
    cal : (n,) float
        The calibration shell's retention.
    r_pl, s : (n,) float
        Each snapshot's Plummer radius (pc) and scale S.
    m0 : float
        Global mass M0, Msun.
    two : object
        The two-phase fit (:func:`dcaf_extract.fits.gasfit.fit_two_phase`); ``model`` its model.
    f_fit, f_model : (n, m) float
        Retention reconstructed from each snapshot's fit, and from the two-phase model.
    births : object
        The birth records (:class:`dcaf_extract.fits.births.BirthCollector` records).
    benchmark : dict
        The benchmark row (with the bootstrap intervals when they were drawn).
    bins : list of dict
        Each snapshot's bin statistics, as the bootstrap resamples them.
    boot : BootstrapResult or None
    region : dict or None
        What the bootstrap redraws the region from (:func:`region_data`).
    quality : Quality
        The flags and notes of everything above (docs/method.md section 1.9).
    budget : dict
        The gas budget inside the retention and calibration radii (:func:`gas_budget`).
    fit_flags : dict
        Each snapshot's Plummer-fit residual and flag (:func:`snapshot_fit_flags`).
    """

    t_rel: np.ndarray
    after: np.ndarray
    f_ret: np.ndarray
    cal: np.ndarray
    r_pl: np.ndarray
    s: np.ndarray
    m0: float
    two: object
    f_fit: np.ndarray
    f_model: np.ndarray
    births: object
    benchmark: dict
    bins: list
    boot: object = None
    region: dict | None = None
    quality: Quality = field(default_factory=Quality)
    budget: dict = field(default_factory=dict)
    fit_flags: dict = field(default_factory=dict)

    @property
    def model(self):
        """The fitted two-phase gas model, on the clock "time since t0"."""
        return self.two.model


def fit_series(passes, options):
    """Fit the series: :class:`SeriesFit` from ``passes`` (a
    :class:`dcaf_extract.pipeline.passes.PassResults`) and ``options`` (ExtractOptions).

    What the data cannot support is NaN or flagged in ``SeriesFit.quality``
    (docs/method.md section 1.9), never an error: a series without a snapshot after its
    retention peak gets every table, with t_exp NaN.

    Raises
    ------
    ValueError
        If no snapshot holds a star (the birth phase space is undefined).
    """
    times, i0, t0 = passes.times, passes.i0, passes.t0
    n = len(times)
    radii, r_pl0, gas, stars = passes.radii, passes.r_pl0, passes.gas, passes.stars
    r_region, onset = passes.r_region, passes.onset
    after = np.arange(n) >= i0
    t_rel = times - t0
    enclosed = np.array([g["enclosed"] for g in gas])
    # M(<r_i, t) / M(<r_i, t0), both as the gas pass sums them (1 at t0 to the last bit)
    f_ret = enclosed / enclosed[i0][None, :]
    cal = np.array([float(g["enclosed_cal"]) for g in gas]) / float(gas[i0]["enclosed_cal"])
    r_pl = np.array([float(g["R_pl"]) for g in gas])
    s = np.array([float(g["S"]) for g in gas])
    usable = after & np.isfinite(r_pl)
    m0 = fit_global_mass(radii, enclosed[usable], s[usable], r_pl[usable])
    two = fit_two_phase(
        t_rel[after],
        radii,
        f_ret[after],
        cal[after],
        r_pl0=r_pl0,
        m0=m0,
        t0=0.0,
        f_cal=options.f_cal,
        Mdot=options.Mdot,
    )
    quality = two.quality
    model = two.model
    f_fit = reconstructed_retention(radii, s, r_pl, r_pl0)
    if model is None:
        f_model = np.full_like(f_ret, np.nan)
    else:
        with np.errstate(over="ignore"):
            f_model = model_retention(model, t_rel, radii)

    disappearances = find_mergers(stars)
    collector = BirthCollector(mass_from=options.birth_mass)
    for st in stars:
        collector.add(
            float(st["time"]),
            st["id"],
            st["position"],
            st["velocity"],
            st["mass"],
            st["formation_time"],
            st.get("protostellar_mass"),
        )
    rec = collector.records().with_disappearances(disappearances, times)
    if rec.n == 0:
        raise ValueError("no stars in the series: birth phase space undefined")
    gas_region_t0 = float(gas[i0]["gas_mass_region"])
    bp = birth_parameters(
        rec,
        r_pl0=r_pl0,
        m0=m0,
        gas_mass_region_t0=gas_region_t0,
        method=options.dispersion_method,
        stars_per_bin=options.stars_per_bin,
        quality=quality,
    )
    budget = gas_budget(passes, disappearances)
    # a prescribed (synthetic) series' gas does not move with its velocities: its flow
    # is not checked against its mass (docs/method.md section 1.5.3)
    prescribed = all(bool(st.get("prescribed", False)) for st in stars)
    phases = phase_diagnosis(two, budget, i0, quality, check_flow=not prescribed)
    fit_flags = snapshot_fit_flags(passes, m0 * s, r_pl, f_fit, f_ret, after, quality)
    _check_series(passes, options, rec, disappearances, budget, bp, quality)
    tp = two.parameters
    benchmark = {
        "F_ret_max": tp["F_ret_max"],
        "t_ge": tp["t_ge"],
        "t_exp": tp["t_exp"],
        "tau_col": tp["tau_col"],
        "t_ff": bp["t_ff"],
        "M_star": bp["M_star"],
        "SFE": bp["SFE"],
        "SFE_region": bp["SFE_region"],
        "R_pl0": r_pl0,
        "M0": m0,
        "R_pl_star": bp["R_pl_star"],
        "sigma0": bp["sigma0"],
        "kappa_sigma": bp["kappa_sigma"],
        "eta_r": bp["eta_r"],
        "eta_sigma": bp["eta_sigma"],
        "N_star": bp["N_star"],
        "R_pl_ge": tp["R_pl_ge"],
        "f_cal": options.f_cal,
        "t0_sim": t0,
        "region_radius": r_region,
        "M_gas_region_t0": gas_region_t0,
        "M_gas_total_t0": float(onset["total_mass"]),
        "t_exp_residual": two.t_exp_residual,
        "collapse_residual": two.collapse_residual,
        "R_pl_star_ks": bp["R_pl_star_ks"],
        "sigma_profile_rms": bp["sigma_profile_rms"],
        "N_merged": int(np.sum(np.asarray(rec.status) == "merged")),
        **phases,
    }
    bins = [{k: v for k, v in g.items() if k.startswith("bin_")} for g in gas]
    region = region_data(passes, options)
    boot = None
    if options.bootstrap:
        counted = rec.select(rec.counted)
        boot = bootstrap_series(
            times=t_rel,
            i0=i0,
            radii=radii,
            bins=bins,
            births=birth_arrays(counted),
            f_cal=options.f_cal,
            n_resamples=options.bootstrap,
            seed=options.bootstrap_seed,
            block=options.bootstrap_block,
            gas_resampling=options.gas_resampling,
            onset_residual=options.onset_residual,
            dispersion_method=options.dispersion_method,
            stars_per_bin=options.stars_per_bin,
            Mdot=options.Mdot,
            point=benchmark,
            region=region,
        )
        benchmark.update(interval_values(boot.summary()))
        for line in bootstrap_notes(boot.summary_rows(benchmark), options.bootstrap):
            quality.note("bootstrap", line)
    benchmark.update(quality.columns())
    return SeriesFit(
        t_rel=t_rel,
        after=after,
        f_ret=f_ret,
        cal=cal,
        r_pl=r_pl,
        s=s,
        m0=m0,
        two=two,
        f_fit=f_fit,
        f_model=f_model,
        births=rec,
        benchmark=benchmark,
        bins=bins,
        boot=boot,
        region=region,
        quality=quality,
        budget=budget,
        fit_flags=fit_flags,
    )


def bootstrap_notes(rows, n_resamples):
    """At most two lines on the intervals (docs/method.md section 1.7.7): the parameters
    whose resamples are biased away from the point estimate, and those with resamples
    that give no value, with how many and why; the numbers are in
    ``bootstrap_summary.ecsv``."""
    lines = []
    biased = [r["parameter"] for r in rows if r["biased"] and r["interval_method"] == "percentile"]
    if biased:
        lines.append(
            f"the 68% intervals of {', '.join(biased)} are biased away from the point "
            "estimates (the point outside its interval, or the resamples' median far from "
            "it: bias in bootstrap_summary.ecsv)"
        )
    empty = [
        f"{r['parameter']} {r['n_degenerate']} ({r['degenerate_reason']})"
        for r in rows
        if r["n_degenerate"] and np.isfinite(r["point"])
    ]
    if empty:
        lines.append(
            f"resamples of {n_resamples} without a value, left out of the intervals: "
            + ", ".join(empty)
        )
    return lines


def gas_budget(passes, disappearances):
    """The gas mass budget inside the retention radii and the calibration radius, per
    snapshot (docs/method.md section 1.2.2).

    Between consecutive snapshots the change of the gas mass inside a sphere, dM_gas, is
    split into the mass turned into stars there (dM_star: the stars' mass growth inside
    the sphere, mergers taken out: :func:`dcaf_extract.analysis.sink_history.mass_growth_inside`)
    and the net inflow through the sphere (dM_flow: the trapezoid integral of the
    measured inflow rates); dM_other = dM_gas - (dM_flow - dM_star) is what neither
    accounts for (the flow's sampling error, or mass the code creates or removes).

    Returns
    -------
    dict of (n, m + 1) arrays (columns: the m retention radii, then r_cal): ``M_gas``,
    ``M_star`` (stellar mass inside), ``dM_gas``, ``dM_star``, ``Mdot_flow`` (Msun/Myr),
    ``dM_flow``, ``dM_other`` (Msun; row 0 NaN), and (n,) ``M_gas_total``,
    ``M_star_total``, ``M_sink_total`` (the whole snapshot's gas, stars and the sinks a
    code keeps apart from its stars (TORCH), Msun).
    """
    gas, stars, times = passes.gas, passes.stars, passes.times
    radii = np.append(passes.radii, float(passes.onset["r_cal"]))
    m_gas = np.array([np.append(g["enclosed"], float(g["enclosed_cal"])) for g in gas])
    rate = np.array([np.asarray(g["inflow_rate"], dtype=float) for g in gas])
    growth = mass_growth_inside(stars, radii, disappearances)
    m_star = np.array(
        [
            [
                float(np.sum(st["mass"][np.linalg.norm(st["position"], axis=1) < big_r]))
                for big_r in radii
            ]
            for st in stars
        ]
    ).reshape(len(stars), len(radii))
    n = len(times)
    d_gas = np.full_like(m_gas, np.nan)
    d_star = np.full_like(m_gas, np.nan)
    d_flow = np.full_like(m_gas, np.nan)
    if n > 1:
        dt = np.diff(times)[:, None]
        d_gas[1:] = np.diff(m_gas, axis=0)
        d_star[1:] = growth[1:]
        d_flow[1:] = 0.5 * (rate[1:] + rate[:-1]) * dt
    return {
        "radii": radii,
        "M_gas": m_gas,
        "M_star": m_star,
        "dM_gas": d_gas,
        "dM_star": d_star,
        "Mdot_flow": rate,
        "dM_flow": d_flow,
        "dM_other": d_gas - (d_flow - d_star),
        "M_gas_total": np.array([float(g["gas_mass_total"]) for g in gas]),
        "M_star_total": np.array([float(np.sum(st["mass"])) for st in stars]),
        "M_sink_total": np.array([float(st.get("sink_mass", 0.0)) for st in stars]),
    }


#: The post-peak gas loss is read as accretion when the stars took more than this share
#: of it (docs/method.md section 1.2.2).
ACCRETION_SHARE = 0.5
#: A note says so when the measured flow and the stars leave more than this share of the
#: post-peak gas loss unexplained.
BUDGET_RESIDUAL_SHARE = 0.3


def phase_diagnosis(two, budget, i0, quality, *, check_flow=True):
    """Which phases of the two-phase model the data show, and how the gas left.

    After the retention peak, the gas lost inside the calibration radius is compared
    with the stellar mass gained there and with the net outflow through it. Where the
    stars took more than :data:`ACCRETION_SHARE` of the loss, t_exp and t_ge describe
    accretion onto the stars, not gas expulsion: flagged ``accretion`` in ``quality``.

    The stars' gain needs no velocities, and where gas + stars is conserved the rest of
    the loss is outflow; the outflow measured from the gas velocities is reported beside
    it, with what the budget leaves unexplained (``budget_residual``): a snapshot spacing
    too coarse for a flow that changes fast (jets) integrates it poorly, which a note
    says when more than :data:`BUDGET_RESIDUAL_SHARE` of the loss is unexplained
    (``check_flow``; not for a prescribed series, whose gas does not move with its
    velocities).

    Returns
    -------
    dict: ``phases`` (str: "collapse", "expulsion", "accretion" joined by "+", or
    "none"), ``accreted_share``, ``outflow_share`` and ``budget_residual`` (fractions of
    the post-peak gas loss inside r_cal that became stars, that flowed out through the
    sphere as the velocities measure it, and that neither accounts for; NaN without a
    loss).
    """
    k = i0 + two.peak_index
    n = len(budget["M_gas"])
    phases = []
    if two.parameters["t_ge"] > 0:
        phases.append("collapse")
    accreted = outflow = residual = np.nan
    if k < n - 1:
        loss = budget["M_gas"][k, -1] - budget["M_gas"][-1, -1]
        gained = float(np.sum(budget["dM_star"][k + 1 :, -1]))
        flowed = -float(np.sum(budget["dM_flow"][k + 1 :, -1]))
        if loss > 0:
            accreted, outflow = gained / loss, flowed / loss
            residual = 1.0 - accreted - outflow
            if check_flow and abs(residual) > BUDGET_RESIDUAL_SHARE:
                quality.note(
                    "budget",
                    f"inside r_cal the gas velocities' net outflow ({flowed:.4g} Msun) and the "
                    f"stars' gain ({gained:.4g} Msun) leave {residual:.0%} of the "
                    f"{loss:.4g} Msun lost after the peak unexplained: the snapshots are too "
                    "far apart for the flow through the sphere (outflow_share is uncertain; "
                    "accreted_share needs no velocities)",
                )
        if np.isfinite(accreted) and accreted > ACCRETION_SHARE:
            phases.append("accretion")
            text = (
                f"after the retention peak the stars gained {gained:.4g} Msun inside r_cal, "
                f"{accreted:.0%} of the {loss:.4g} Msun of gas lost there"
            )
            if np.isfinite(outflow):
                text += f" (net outflow {flowed:.4g} Msun)"
            text += ": the retention falls by accretion onto the stars, not by gas expulsion"
            for p in ("t_exp", "t_ge"):
                quality.mark(p, "accretion", text)
        elif loss > 0:
            phases.append("expulsion")
    return {
        "phases": "+".join(phases) if phases else "none",
        "accreted_share": accreted,
        "outflow_share": outflow,
        "budget_residual": residual,
    }


#: A per-snapshot Plummer radius beyond this many times the largest retention radius is
#: not resolved by the shells (only S R_pl^-3 is: docs/method.md section 1.3).
UNRESOLVED_RADIUS_FACTOR = 3.0
#: A per-snapshot Plummer mass has run away when its ratio to all the gas of the snapshot
#: exceeds this many times that ratio at t0 (or 1, if larger). The untruncated model may
#: hold more than a finite cloud (its tail: 1.17 times the gas of a cloud cut at 3 R_pl,
#: 1.40 times at 2 R_pl), and does so from t0 on; not half as much again later.
MASS_EXCESS_FACTOR = 1.5


def snapshot_fit_flags(passes, m_pl, r_pl, f_fit, f_ret, after, quality):
    """Each snapshot's Plummer-fit flag and residual (``gas_table.ecsv``).

    Returns
    -------
    dict of (n,) arrays: ``fit_rms`` (rms over the shells of the reconstructed minus the
    measured retention) and ``fit_flag`` ("ok"; "unconstrained" without gas in the
    shells; "unphysical" for a Plummer mass above all the gas the snapshot holds by
    :data:`MASS_EXCESS_FACTOR` times more than at t0;
    "unresolved" for a Plummer radius beyond :data:`UNRESOLVED_RADIUS_FACTOR` times the
    largest retention radius).
    """
    total = np.array([float(g["gas_mass_total"]) for g in passes.gas])
    rms = np.sqrt(np.mean((f_fit - f_ret) ** 2, axis=1))
    flag = np.full(len(r_pl), "ok", dtype="<U13")
    flag[~np.isfinite(r_pl)] = "unconstrained"
    unresolved = np.isfinite(r_pl) & (r_pl > UNRESOLVED_RADIUS_FACTOR * np.max(passes.radii))
    flag[unresolved] = "unresolved"
    i0 = passes.i0
    excess0 = max(1.0, float(m_pl[i0] / total[i0]))
    over = np.isfinite(m_pl) & (m_pl > MASS_EXCESS_FACTOR * excess0 * total)
    flag[over] = "unphysical"
    t_rel = passes.times - passes.t0
    for name, sel, text in (
        (
            "unphysical",
            over & after,
            f"M_pl above {MASS_EXCESS_FACTOR * excess0:.3g} times all the gas in the snapshot",
        ),
        ("unresolved", unresolved & after & ~over, "R_pl beyond the retention radii"),
    ):
        if np.any(sel):
            j = np.flatnonzero(sel)
            worst = (
                f" (up to {np.max(m_pl[sel] / total[sel]):.3g} times)"
                if name == "unphysical"
                else ""
            )
            quality.note(
                "gas_table",
                f"{len(j)} per-snapshot Plummer fit(s) from t = {t_rel[j[0]]:.4g} Myr have {text}"
                f"{worst}: flagged {name} in fit_flag (the gas has left the shells' reach)",
            )
    return {"fit_rms": rms, "fit_flag": flag}


def _check_series(passes, options, records, disappearances, budget, bp, quality):
    """The notes of the whole series: mass conservation, mergers, the ambient medium,
    SFE_region above 1."""
    paths = passes.paths if getattr(passes, "paths", None) is not None else None
    prescribed = all(bool(st.get("prescribed", False)) for st in passes.stars)  # synthetic
    change, failing = conservation(
        budget["M_gas_total"], budget["M_star_total"] + budget["M_sink_total"]
    )
    if len(failing) and not prescribed:
        j = failing[np.argmax(np.abs(change[failing]))]
        where = f"snapshot {j}" if paths is None else str(paths[j])
        quality.note(
            "mass",
            f"gas + stars change by {change[j]:+.2%} from the first snapshot in {where} "
            f"({len(failing)} of {len(change)} snapshots beyond {CONSERVATION_TOLERANCE:.0e}): "
            "mass leaves the domain, or the stars' mass field leaves part of the sinks' "
            "mass out",
        )
    merged = [d for d in disappearances if d.merged_into >= 0]
    lost = [d for d in disappearances if d.merged_into < 0]
    if merged:
        quality.note(
            "births",
            f"{len(merged)} star(s) merged into others (status 'merged' in births.ecsv): their "
            "mass is counted once, in the star they merged into",
        )
    if lost:
        quality.note(
            "births",
            f"{len(lost)} star(s) disappeared without a neighbour taking their mass (status "
            "'lost' in births.ecsv: they left the domain or were removed)",
        )
    if bp["SFE_region"] > 1:
        quality.mark(
            "SFE_region",
            "unphysical",
            f"{bp['SFE_region']:.3g}: more stellar mass than gas in the region at t0 (the "
            "stars formed from gas outside it, or the region is smaller than the cloud)",
        )
    onset = passes.onset
    ambient = np.asarray(onset.get("in_ambient", np.zeros(len(passes.radii), bool)), bool)
    r_amb = float(onset.get("ambient_radius", np.nan))
    for f, r in zip(np.asarray(options.fractions)[ambient], passes.radii[ambient], strict=True):
        fix = (
            f"--total-radius {r_amb:.3g} (count only the cloud's gas)"
            if np.isfinite(r_amb)
            else "--total-radius R with R the cloud's radius"
        )
        quality.note(
            "retention",
            f"the t0 radius of f = {f:g} ({r:.3g} pc) lies in the ambient medium around the "
            f"cloud (its density stops falling there): that shell measures the surrounding "
            f"gas, not the cloud; give {fix}, or leave {f:g} out of --fractions",
        )


def region_data(passes, options):
    """The ``region`` of :func:`dcaf_extract.bootstrap.bootstrap_series`: each snapshot's
    stars about its centre and the onset gas inside the region curve's radii
    (docs/method.md section 1.7.3), or None where the region is not redrawn (a region
    radius or a fixed centre given by the user: a choice, not an estimate)."""
    onset = passes.gas[passes.i0]
    if (
        options.region_radius is not None
        or not (isinstance(options.center, str) and options.center == "auto")
        or "region_curve_mass" not in onset
    ):
        return None
    return {
        "curve_radii": np.asarray(onset["region_curve_radii"], dtype=float),
        "curve_mass": np.asarray(onset["region_curve_mass"], dtype=float),
        "positions": [np.asarray(st["position"], dtype=float) for st in passes.stars],
        "mass": [np.asarray(st["mass"], dtype=float) for st in passes.stars],
        "fraction": float(options.region_fraction),
    }
