"""Per-snapshot gas and star work of the extraction (docs/method.md sections 1.1-1.3):
pure functions on one snapshot's arrays (pc, Msun, km/s, Myr).

- :func:`star_records`: the stars about the analysis centre and their stellar mass radius;
- :func:`gas_arrays`: the gas arrays the work needs (radii about the centre, masses,
  densities, and where present the potential and cell sizes); :func:`gas_fields_needed`
  names the optional fields a reader must read for them;
- :func:`analyse_gas_arrays`: enclosed masses at the retention and calibration radii,
  equal-volume shell profiles, the per-snapshot Plummer fit and the bin statistics the
  bootstrap resamples;
- :func:`onset_from_arrays`: the onset snapshot's retention radii, calibration radius
  and R_pl0.

Which snapshot is read when, in which process, and the cache of the results are
:mod:`dcaf_extract.snapshot_passes`.
"""

import functools

import numpy as np

from . import formats
from .bootstrap import N_SECTORS, octant_index
from .constants import G_PC_KMS2_PER_MSUN
from .gasfit import fit_onset_radius, fit_retention_snapshot
from .radial_bins import RadialBins, spread_enclosed
from .region import DEFAULT_REGION_FRACTION, stellar_mass_radius
from .retention import enclosed_mass, lagrangian_radii, radii_about
from .shells import radial_profile, shell_volumes

__all__ = [
    "analyse_gas",
    "analyse_gas_arrays",
    "cell_sizes",
    "gas_arrays",
    "gas_fields_needed",
    "onset_from_arrays",
    "star_records",
]


def star_records(snapshot, center, *, region_fraction=DEFAULT_REGION_FRACTION):
    """Star arrays of one snapshot about ``center`` and its stellar mass radius.

    Returns a dict: ``time`` (Myr, simulation clock), ``id``, ``position`` (n, 3)
    pc relative to ``center``, ``velocity``, ``mass``, ``formation_time``
    (simulation clock, NaN where unknown), ``r_region`` (the radius holding
    ``region_fraction`` of the stellar mass, NaN without stars).
    """
    s = snapshot.stars
    pos = np.asarray(s.position, dtype=float).reshape(-1, 3) - center[None, :]
    return {
        "time": np.float64(snapshot.time),
        "id": np.asarray(s.id, dtype=np.int64),
        "position": pos,
        "velocity": np.asarray(s.velocity, dtype=float).reshape(-1, 3),
        "mass": np.asarray(s.mass, dtype=float),
        "formation_time": np.asarray(s.formation_time, dtype=float),
        "r_region": np.float64(
            stellar_mass_radius(pos, s.mass, np.zeros(3), fraction=region_fraction)
        ),
    }


def cell_sizes(snapshot, mode="auto"):
    """Cell sizes (pc) to spread gas masses over, or None for point masses (``cell_mass``)."""
    h = snapshot.gas.smoothing_length
    cells = formats.snapshot_gas_elements(snapshot) == "cells"
    if mode == "points" or (mode == "auto" and not cells):
        return None
    if h is None:
        if mode == "spread":
            raise ValueError(f"{snapshot.path}: cell_mass='spread' needs cell sizes")
        return None
    return np.asarray(h, dtype=float)


def gas_fields_needed(cell_mass, code=None):
    """Optional gas fields the analysis uses: the potential, and the cell sizes when
    masses are spread over cells (``cell_mass``; "auto" spreads unless the format of
    ``code`` declares its gas particles: :func:`dcaf_extract.formats.gas_elements`)."""
    spread = cell_mass == "spread" or (
        cell_mass == "auto" and formats.gas_elements(code) != "particles"
    )
    return ("potential", "smoothing_length") if spread else ("potential",)


def gas_arrays(snapshot, center, *, cell_mass="auto"):
    """The gas arrays the per-snapshot work needs, as a dict of numpy arrays.

    Keys: ``time`` (Myr), ``r`` (pc about ``center``), ``octant`` (0..7 about ``center``:
    :func:`dcaf_extract.bootstrap.octant_index`), ``mass`` (Msun), ``density``
    (Msun/pc^3), and where present ``potential`` ((km/s)^2) and ``cell_size`` (pc, only
    when masses are spread over cells: :func:`cell_sizes`).
    """
    gas = snapshot.gas
    out = {
        "time": np.float64(snapshot.time),
        "r": radii_about(gas.position, center),
        "octant": octant_index(gas.position, center),  # for the bootstrap's clumpiness
        "mass": np.asarray(gas.mass, dtype=float),
        "density": np.asarray(gas.density, dtype=float),
    }
    if gas.potential is not None:
        out["potential"] = np.asarray(gas.potential, dtype=float)
    h = cell_sizes(snapshot, cell_mass)
    if h is not None:
        out["cell_size"] = h
    return out


def analyse_gas(snapshot, center, *, cell_mass="auto", **context):
    """Per-snapshot gas work (docs/method.md sections 1.1-1.3) on one snapshot:
    :func:`analyse_gas_arrays`."""
    return analyse_gas_arrays(gas_arrays(snapshot, center, cell_mass=cell_mass), **context)


def _bin_statistics(rbins, mass, bin_mass, spread_enclosed_at_points=None, *, octant=None):
    """:func:`dcaf_extract.bootstrap.bin_statistics` at ``rbins.points`` from the
    elements' intervals (the same sums, without another search of the elements).

    ``spread_enclosed_at_points``: the spread enclosed masses of AMR cells at the points
    (their bin masses are taken from it, as ``bin_statistics`` does with ``enclosed``).
    ``octant``: each element's octant about the centre (``bin_sector_mass``, as
    ``bin_statistics`` with ``sectors``).
    """
    points = rbins.points
    order = np.argsort(points, kind="stable")
    count = rbins.between_points(rbins.bin_count).astype(np.int64)
    msum = rbins.between_points(bin_mass)
    m2 = rbins.between_points(rbins.bin_sum(mass, mass))
    m2r2 = rbins.between_points(rbins.bin_sum(mass, mass, of_r=np.square))
    spread = spread_enclosed_at_points is not None
    if spread:
        cum = np.asarray(spread_enclosed_at_points, dtype=float)[order]
        cum = np.maximum.accumulate(np.clip(cum, 0.0, None))
        msum = np.diff(np.concatenate(([0.0], cum, [max(float(mass.sum()), cum[-1])])))
    out = {
        "bin_order": order,
        "bin_edges": points[order],
        "bin_count": count,
        "bin_mass": msum,
        "bin_mass2": m2,
        "bin_mass2_r2": m2r2,
        "bin_spread": np.bool_(spread),
    }
    if octant is not None:
        per = np.zeros(rbins.n_bins * N_SECTORS)
        for sl in rbins._blocks():
            key = rbins.index[sl].astype(np.int64) * N_SECTORS + octant[sl]
            per += np.bincount(key, weights=mass[sl], minlength=len(per))
        per = per.reshape(rbins.n_bins, N_SECTORS)
        out["bin_sector_mass"] = np.column_stack(
            [rbins.between_points(per[:, o]) for o in range(N_SECTORS)]
        )
    return out


def _unit_plummer_potential(r_pl, G, r):
    """-G / sqrt(r^2 + R_pl^2): the Plummer potential per unit mass, (km/s)^2 / Msun."""
    u = r * r
    u += r_pl * r_pl
    np.sqrt(u, out=u)
    return np.divide(-G, u, out=u)


def analyse_gas_arrays(
    arrays,
    *,
    radii,
    r_cal,
    edges,
    r_pl0=None,
    enclosed_t0=None,
    total_radius=None,
    region_curve=None,
    G=G_PC_KMS2_PER_MSUN,
):
    """Per-snapshot gas work (docs/method.md sections 1.1-1.3) on the arrays of :func:`gas_arrays`.

    Parameters
    ----------
    arrays : dict
        From :func:`gas_arrays`.
    radii : (m,) float
        Fixed retention radii, pc.
    r_cal : float
        Calibration radius, pc.
    edges : (k + 1,) float
        Equal-volume shell edges, pc.
    r_pl0 : float, optional
        Onset Plummer radius, pc: with ``enclosed_t0`` enables the per-snapshot fit.
    enclosed_t0 : (m,) float, optional
        Onset enclosed masses, Msun.
    total_radius : float, optional
        The radius inside which the cloud's whole mass is counted (pc; None = all gas).
    region_curve : (K,) float, optional
        More radii (pc) about the region radius inside which the gas is also counted
        (``region_curve_radii``, ``region_curve_mass``), for the bootstrap's redrawn
        region (the onset snapshot: :data:`dcaf_extract.bootstrap.REGION_CURVE_FACTORS`).

    Returns
    -------
    dict of numpy arrays / scalars, cacheable with ``np.savez``: enclosed masses,
    shell profiles, (R_pl, S), the shell means of the unit Plummer potential, and the
    bin statistics between r_i, r_cal, the region and the total radius that the
    bootstrap resamples (:func:`dcaf_extract.bootstrap.bin_statistics`).
    """
    r = arrays["r"]
    mass = arrays["mass"]
    h = arrays.get("cell_size")
    total = np.inf if total_radius is None else total_radius
    points = np.append(radii, [r_cal, edges[-1], total])
    # one search of every element among the edges and the points serves all the sums
    rbins = RadialBins(r, edges, points)
    bin_mass = rbins.bin_sum(mass)
    if h is None:
        enclosed = rbins.enclosed(bin_mass)
    else:  # AMR: masses spread over the cells, at the points and at the shell edges
        spread = spread_enclosed(r, mass, h, np.concatenate((points, edges)))
        enclosed = spread[: len(points)]
    bins = _bin_statistics(
        rbins, mass, bin_mass, enclosed if h is not None else None, octant=arrays.get("octant")
    )
    m = len(radii)
    out = {
        "time": np.float64(arrays["time"]),
        "enclosed": enclosed[:m],
        "enclosed_cal": np.float64(enclosed[m]),
        "gas_mass_region": np.float64(enclosed[m + 1]),
        "gas_mass_total": np.float64(mass.sum()),
        **bins,
    }
    if region_curve is not None:
        rc = np.asarray(region_curve, dtype=float)
        out["region_curve_radii"] = rc
        out["region_curve_mass"] = (
            enclosed_mass(r, mass, rc) if h is None else spread_enclosed(r, mass, h, rc)
        )
    has_pot = "potential" in arrays
    out["has_potential"] = np.bool_(has_pot)
    values = {"density": arrays["density"]}
    if has_pot:
        values["potential"] = arrays["potential"]
    r_pl = None
    functions = {}
    if r_pl0 is not None and enclosed_t0 is not None:
        f_ret = out["enclosed"] / enclosed_t0
        if np.any(f_ret > 0):
            r_pl, s = fit_retention_snapshot(radii, f_ret, r_pl0, enclosed_t0=enclosed_t0)
            out["R_pl"], out["S"] = np.float64(r_pl), np.float64(s)
            # shell means of the Plummer potential per unit mass (same elements and
            # weights), so the series step compares M0 S u + C with the measured potential
            functions["unit_potential"] = functools.partial(_unit_plummer_potential, r_pl, G)
        else:  # no gas left in any shell: no Plummer to fit
            out["R_pl"], out["S"] = np.float64(np.nan), np.float64(0.0)
            out["unit_potential_mean"] = np.full(len(edges) - 1, np.nan)
    prof = radial_profile(
        r,
        mass,
        edges,
        values,
        mean_of=("potential",) if has_pot else (),
        percentile_of=tuple(values),
        functions=functions,
        bins=rbins,
    )
    shell_mass, dens = prof.shell_mass, prof.mean_density
    if h is not None:  # AMR: the shell masses from the same spread profile
        shell_mass = np.diff(spread[len(points) :])
        dens = shell_mass / shell_volumes(edges)
    out.update(
        count=prof.count,
        shell_mass=shell_mass,
        mean_density=dens,
        density_percentiles=prof.percentiles["density"],
        rms_radius=prof.rms_radius,
    )
    if has_pot:
        out["potential_mean"] = prof.means["potential"]
        out["potential_percentiles"] = prof.percentiles["potential"]
    if r_pl is not None:
        out["unit_potential_mean"] = prof.means["unit_potential"]
    return out


def onset_from_arrays(arrays, options, path):
    """Retention radii, calibration radius and R_pl0 from the onset gas arrays."""
    r, m, h = arrays["r"], arrays["mass"], arrays.get("cell_size")
    if options.total_radius is not None:
        keep = r <= options.total_radius
        r, m = r[keep], m[keep]
        h = None if h is None else h[keep]
    if len(m) == 0:
        raise ValueError(f"{path}: no gas at the onset snapshot")
    # one sort of the elements (or of the cells' break points) for every fraction
    found = lagrangian_radii(r, m, [*options.fractions, options.f_cal], cell_size=h)
    radii, r_cal = found[:-1], float(found[-1])
    if h is None:
        bins = RadialBins(r, np.array([0.0, np.inf]), radii)
        enclosed0 = bins.enclosed(bins.bin_sum(m))
    else:
        enclosed0 = spread_enclosed(r, m, h, radii)
    r_pl0, amp = fit_onset_radius(radii, enclosed0, onset_residual=options.onset_residual)
    return {
        "radii": radii,
        "r_cal": np.float64(r_cal),
        "enclosed0": enclosed0,
        "R_pl0": np.float64(r_pl0),
        "amplitude": np.float64(amp),
        "total_mass": np.float64(m.sum()),
    }
