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
  and R_pl0, and where they lie against the ambient medium
  (:mod:`dcaf_extract.analysis.ambient`, its names re-exported here).

Which snapshot is read when, in which process, and the cache of the results are
:mod:`dcaf_extract.pipeline.passes`.
"""

import functools
import logging

import numpy as np

from dcaf_extract import formats
from dcaf_extract.analysis.ambient import (  # noqa: F401 (re-exported)
    AMBIENT_DEPTH,
    AMBIENT_OUTER,
    DEFAULT_AMBIENT_CONTRAST,
    ShellDensities,
    ambient_radius,
    density_contrast,
    in_ambient,
)
from dcaf_extract.analysis.radial_bins import RadialBins, spread_enclosed
from dcaf_extract.analysis.region import DEFAULT_REGION_FRACTION, stellar_mass_radius
from dcaf_extract.analysis.retention import enclosed_mass, lagrangian_radii, radii_about
from dcaf_extract.analysis.shells import radial_profile, shell_volumes
from dcaf_extract.bootstrap.resampling import N_SECTORS, octant_index
from dcaf_extract.constants import G_PC_KMS2_PER_MSUN, MYR_PER_PC_PER_KMS
from dcaf_extract.fits.gasfit import fit_onset_radius, fit_retention_snapshot

log = logging.getLogger(__name__)

__all__ = [
    "analyse_gas",
    "analyse_gas_arrays",
    "cell_sizes",
    "gas_arrays",
    "gas_fields_needed",
    "onset_from_arrays",
    "star_records",
    "sphere_velocity",
    "ShellDensities",
    "density_contrast",
    "in_ambient",
    "ambient_radius",
    "DEFAULT_AMBIENT_CONTRAST",
    "inflow_rates",
    "inflow_from_sums",
    "inflow_shell_edges",
    "DEFAULT_FLOW_SHELL_WIDTH",
]


def star_records(snapshot, center, *, region_fraction=DEFAULT_REGION_FRACTION):
    """Star arrays of one snapshot about ``center`` and its stellar mass radius.

    Returns a dict: ``time`` (Myr, simulation clock), ``id``, ``position`` (n, 3)
    pc relative to ``center``, ``velocity``, ``mass`` (the gravitating mass),
    ``protostellar_mass`` (NaN where the format keeps none apart), ``potential`` (the
    code's, (km/s)^2; NaN where it wrote none), ``formation_time``
    (simulation clock, NaN where unknown), ``r_region`` (the radius holding
    ``region_fraction`` of the stellar mass, NaN without stars).
    """
    s = snapshot.stars
    pos = np.asarray(s.position, dtype=float).reshape(-1, 3) - center[None, :]
    own = s.protostellar_mass
    return {
        "time": np.float64(snapshot.time),
        "id": np.asarray(s.id, dtype=np.int64),
        "position": pos,
        "velocity": np.asarray(s.velocity, dtype=float).reshape(-1, 3),
        "mass": np.asarray(s.mass, dtype=float),
        "protostellar_mass": np.full(s.n, np.nan) if own is None else np.asarray(own, float),
        # the potential the code wrote at the stars (NaN where it wrote none)
        "potential": (
            np.full(s.n, np.nan) if s.potential is None else np.asarray(s.potential, float)
        ),
        # the mass budget of the series counts the sinks of codes that keep them apart
        # (TORCH), and skips what a synthetic writer prescribes (docs/method.md 1.5.3)
        "sink_mass": np.float64(0.0 if snapshot.sinks is None else np.sum(snapshot.sinks.mass)),
        "prescribed": np.bool_(
            isinstance(snapshot.meta, dict) and snapshot.meta.get("prescribed", False)
        ),
        "formation_time": np.asarray(s.formation_time, dtype=float),
        "r_region": np.float64(
            stellar_mass_radius(pos, s.mass, np.zeros(3), fraction=region_fraction)
        ),
    }


def cell_sizes(snapshot, mode="auto"):
    """Cell sizes (pc) to spread gas masses over, or None for point masses (``cell_mass``).

    Cells without a size in the file (a moving-mesh code's Voronoi cells: AREPO writes
    none) get the edge of the cube of their volume, (mass / density)^(1/3), and a log
    line says so once per process.
    """
    h = snapshot.gas.smoothing_length
    cells = formats.snapshot_gas_elements(snapshot) == "cells"
    if mode == "points" or (mode == "auto" and not cells):
        return None
    if h is None:
        gas = snapshot.gas
        if not _SIZED_BY_VOLUME:
            log.warning(
                "%s: the gas cells have no size in the file: each is spread over the cube of "
                'its volume, (mass / density)^(1/3) (docs/design.md, "Adding a reader")',
                snapshot.path,
            )
            _SIZED_BY_VOLUME.append(str(snapshot.path))
        return np.cbrt(np.asarray(gas.mass, dtype=float) / np.asarray(gas.density, dtype=float))
    return np.asarray(h, dtype=float)


#: the first snapshot whose cells were sized by their volume (the log line is said once)
_SIZED_BY_VOLUME = []


def gas_fields_needed(cell_mass, code=None):
    """Optional gas fields the analysis uses: the potential, the velocities (the gas
    flow through the retention spheres, docs/method.md section 1.2.2), and the cell
    sizes when masses are spread over cells (``cell_mass``; "auto" spreads unless the
    format of ``code`` declares its gas particles:
    :func:`dcaf_extract.formats.gas_elements`)."""
    spread = cell_mass == "spread" or (
        cell_mass == "auto" and formats.gas_elements(code) != "particles"
    )
    return ("potential", "velocity", "smoothing_length") if spread else ("potential", "velocity")


def sphere_velocity(r, mass, velocity):
    """The velocity (km/s) the retention spheres move with when the centre is found in
    every snapshot: the mass-weighted mean velocity of the gas elements nearer the
    centre than the median element (the cloud's bulk, which the centre follows)."""
    w = np.where(r <= np.median(r), mass, 0.0)
    return (w @ velocity) / w.sum()


def gas_arrays(snapshot, center, *, cell_mass="auto", center_moves=True):
    """The gas arrays the per-snapshot work needs, as a dict of numpy arrays.

    Keys: ``time`` (Myr), ``r`` (pc about ``center``), ``octant`` (0..7 about ``center``:
    :func:`dcaf_extract.bootstrap.octant_index`), ``mass`` (Msun), ``density``
    (Msun/pc^3), and where present ``potential`` ((km/s)^2), ``radial_velocity`` (km/s,
    outward, relative to the spheres about ``center``: :func:`sphere_velocity` where the
    centre moves with the cloud, ``center_moves``, else the simulation frame) and
    ``cell_size`` (pc, only when masses are spread over cells: :func:`cell_sizes`).
    """
    gas = snapshot.gas
    r = radii_about(gas.position, center)
    out = {
        "time": np.float64(snapshot.time),
        "r": r,
        "octant": octant_index(gas.position, center),  # for the bootstrap's clumpiness
        "mass": np.asarray(gas.mass, dtype=float),
        "density": np.asarray(gas.density, dtype=float),
    }
    if gas.potential is not None:
        out["potential"] = np.asarray(gas.potential, dtype=float)
    if gas.velocity is not None and gas.n:
        v = np.asarray(gas.velocity, dtype=float)
        if center_moves:
            v = v - sphere_velocity(r, out["mass"], v)[None, :]
        x = np.asarray(gas.position, dtype=float) - np.asarray(center, dtype=float)[None, :]
        vr = np.einsum("ij,ij->i", x, v)
        out["radial_velocity"] = np.divide(vr, r, out=np.zeros_like(vr), where=r > 0)
    h = cell_sizes(snapshot, cell_mass)
    if h is not None:
        out["cell_size"] = h
    return out


#: Full width of the shell about each retention radius in which the gas flow through
#: the sphere is measured, as a fraction of the radius (docs/method.md section 1.2.2).
DEFAULT_FLOW_SHELL_WIDTH = 0.2


def inflow_rates(r, mass, radial_velocity, radii, *, width=DEFAULT_FLOW_SHELL_WIDTH):
    """Net gas inflow through spheres of ``radii`` (Msun/Myr; positive inward).

    The flux of mass through a sphere of radius R is the surface integral of rho v_r,
    measured as sum(m_j v_r,j) / (width R) over the elements within width R / 2 of R
    (a shell average of the flux density; exact for a steady flow through the shell).
    """
    radii = np.asarray(radii, dtype=float)
    edges = inflow_shell_edges(radii, width)
    # one search of every element among the shells' edges; the shells may overlap, so
    # each shell's sum is a difference of the cumulative sums between the edges
    between = np.bincount(
        np.searchsorted(edges, r, side="right"),
        weights=mass * radial_velocity,
        minlength=len(edges) + 1,
    )
    return inflow_from_sums(between, edges, radii, width)


def inflow_shell_edges(radii, width=DEFAULT_FLOW_SHELL_WIDTH):
    """The sorted edges (pc) of the shells of :func:`inflow_rates` about ``radii``."""
    radii = np.asarray(radii, dtype=float)
    return np.unique(np.concatenate((radii * (1.0 - 0.5 * width), radii * (1.0 + 0.5 * width))))


def inflow_from_sums(between, edges, radii, width=DEFAULT_FLOW_SHELL_WIDTH):
    """:func:`inflow_rates` (Msun/Myr, positive inward) from ``between``, the sums of
    m v_r (Msun km/s) between the :func:`inflow_shell_edges` (``searchsorted(edges, r,
    "right")`` places an element)."""
    radii = np.asarray(radii, dtype=float)
    lo, hi = radii * (1.0 - 0.5 * width), radii * (1.0 + 0.5 * width)
    cum = np.concatenate(([0.0], np.cumsum(between)))
    i_lo = np.searchsorted(edges, lo, side="right")
    i_hi = np.searchsorted(edges, hi, side="left")
    flux = cum[i_hi + 1] - cum[i_lo]  # sum of m v_r over lo < r < hi
    return -flux / (width * radii) / MYR_PER_PC_PER_KMS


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
    flow_shell_width=DEFAULT_FLOW_SHELL_WIDTH,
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
    flow_shell_width : float
        Width of the shells of :func:`inflow_rates`, a fraction of each radius.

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
    # net inflow through the retention spheres and the calibration sphere (NaN without
    # gas velocities): the flow term of the gas budget (docs/method.md section 1.2.2)
    if "radial_velocity" in arrays:
        out["inflow_rate"] = inflow_rates(
            r, mass, arrays["radial_velocity"], points[: m + 1], width=flow_shell_width
        )
    else:
        out["inflow_rate"] = np.full(m + 1, np.nan)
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


def onset_from_arrays(arrays, options, path, *, presorted=False):
    """Retention radii, calibration radius and R_pl0 from the onset gas arrays, and
    where the retention radii lie against the ambient medium (``density_contrast`` at
    each radius, ``ambient_radius``: :func:`density_contrast`, :func:`ambient_radius`).
    ``presorted``: the arrays are in ascending order of radius (no sort, no copies)."""
    r, m, h = arrays["r"], arrays["mass"], arrays.get("cell_size")
    r_all, density_all = r, arrays["density"]
    if options.total_radius is not None:
        keep = r <= options.total_radius
        r, m = r[keep], m[keep]
        h = None if h is None else h[keep]
    if len(m) == 0:
        raise ValueError(f"{path}: no gas at the onset snapshot")
    # one sort of the elements (or of the cells' break points) for every fraction
    found = lagrangian_radii(
        r, m, [*options.fractions, options.f_cal], cell_size=h, presorted=presorted and h is None
    )
    radii, r_cal = found[:-1], float(found[-1])
    if h is None:
        bins = RadialBins(r, np.array([0.0, np.inf]), radii)
        enclosed0 = bins.enclosed(bins.bin_sum(m))
    else:
        enclosed0 = spread_enclosed(r, m, h, radii)
    r_pl0, amp = fit_onset_radius(radii, enclosed0, onset_residual=options.onset_residual)
    shells = ShellDensities(r_all, density_all, presorted=presorted)
    inside = np.searchsorted(shells.r, r_cal, side="right")
    cloud = float(np.median(shells.density[:inside])) if inside else np.nan
    ambient = in_ambient(shells, radii, cloud, contrast=options.ambient_contrast)
    return {
        "radii": radii,
        "r_cal": np.float64(r_cal),
        "enclosed0": enclosed0,
        "R_pl0": np.float64(r_pl0),
        "amplitude": np.float64(amp),
        "total_mass": np.float64(m.sum()),
        "in_ambient": ambient,
        "ambient_radius": np.float64(
            ambient_radius(shells, float(r_cal), cloud, contrast=options.ambient_contrast)
        ),
    }
