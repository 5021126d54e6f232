"""What the series shows beyond its fits (docs/method.md sections 1.2.2, 1.5.3, 1.9): the
gas budget of the retention spheres and the phases it tells apart, each snapshot's
Plummer-fit flag, the mass budget and mergers of the series, the ambient medium, and
the bootstrap's notes. Each adds flags and notes to a
:class:`dcaf_extract.fits.quality.Quality`. Times in Myr, masses Msun, lengths pc.
"""

import numpy as np

from dcaf_extract.analysis.sink_history import (
    CONSERVATION_TOLERANCE,
    conservation,
    mass_growth_inside,
)

__all__ = [
    "ACCRETION_SHARE",
    "BUDGET_RESIDUAL_SHARE",
    "MASS_EXCESS_FACTOR",
    "UNRESOLVED_RADIUS_FACTOR",
    "bootstrap_notes",
    "check_series",
    "gas_budget",
    "phase_diagnosis",
    "snapshot_fit_flags",
]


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


def check_series(passes, options, records, disappearances, budget, bp, quality):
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
