"""The plain h5py + numpy script the extraction is measured against (docs/benchmarks.md).

:func:`plain_work` (STARFORGE) and :func:`plain_torch_work` (TORCH plot + particle
files) produce, for one snapshot, the extraction's per-snapshot outputs (enclosed masses
at the fixed radii, the equal-volume shells' sums and percentiles of density and
potential, the stars' counts and masses per shell) as the fastest straightforward
h5py + numpy we know; :func:`bare_read` and :func:`bare_torch_read` only read the
fields. ``benchmarks/extract_baseline.py`` times them against ``run_extraction``.
"""

from pathlib import Path

import h5py
import numpy as np

from dcaf_extract.analysis.region import tracers

PC_CM = 3.0856775809623245e18  # the constants unyt (hence the reader) uses
MSUN_G = 1.98841586e33
G_PC_KMS2_PER_MSUN = 4.30091e-3
Q = np.array([0.0, 0.25, 0.5, 0.75, 1.0])


def bare_read(path):
    """Read the needed fields with h5py as stored; return the arrays."""
    with h5py.File(path, "r") as f:
        g = f["PartType0"]
        out = {k: g[k][()] for k in ("Coordinates", "Masses", "Density", "Potential")}
        if "PartType5" in f:
            s = f["PartType5"]
            for k in ("ParticleIDs", "Coordinates", "Velocities", "ProtoStellarAge"):
                out["s_" + k] = s[k][()]
            out["s_mass"] = s["BH_Mass"][()] if "BH_Mass" in s else s["Masses"][()]
        out["header"] = dict(f["Header"].attrs)
    return out


def bare_torch_read(path):
    """Read the leaf blocks' dens and gpot, the bounding boxes and the particles as stored."""
    path = Path(path)
    with h5py.File(path, "r") as f:
        leaves = np.flatnonzero(f["node type"][()] == 1)
        out = {k: f[k][()][leaves] for k in ("bounding box", "dens", "gpot")}
        out["params"] = f["real runtime parameters"][()]
    with h5py.File(path.with_name(path.name.replace("plt_cnt", "part")), "r") as g:
        out["particles"] = g["tracer particles"][()]
    return out


def _plain_fit(radii, f_ret, r_pl0, enclosed_t0):
    """R_pl of F_i = S g(r_i; R) / g(r_i; R_pl0): log grids zooming in, S analytic,
    uniform weights and then twice the Poisson weights M(<r_i, t0) / F_model,i."""
    g0 = radii**3 / (radii**2 + r_pl0**2) ** 1.5
    w = np.ones_like(f_ret)
    for _ in range(3):
        lo, hi = np.log(1e-2 * r_pl0), np.log(1e2 * r_pl0)
        for _ in range(4):
            a = np.exp(np.linspace(lo, hi, 101))[:, None]
            h = radii**3 / (radii**2 + a**2) ** 1.5 / g0
            s = (h @ (w * f_ret)) / (h * h @ w)
            j = int(np.argmin((f_ret - s[:, None] * h) ** 2 @ w))
            step = (hi - lo) / 100
            lo, hi = np.log(a[j, 0]) - step, np.log(a[j, 0]) + step
        w = enclosed_t0 / np.maximum(s[j] * h[j], 1e-6)
        w /= w.max()
    return float(a[j, 0]), float(s[j])


TORCH_PC_CM = 3.085677581491367e18  # the constants of the TORCH reader (astropy's)
TORCH_MSUN_G = 1.988409870698051e33


def _shell_percentiles(values, order, start, count, unit):
    p = np.full((len(Q), len(count)), np.nan)
    for k in np.flatnonzero(count):
        block = np.take(values, order[start[k] : start[k] + count[k]])
        block.sort()
        pos = Q * (len(block) - 1)
        lo = np.floor(pos).astype(np.int64)
        hi = np.minimum(lo + 1, len(block) - 1)
        b_lo, b_hi = block[lo].astype(np.float64) * unit, block[hi].astype(np.float64) * unit
        p[:, k] = b_lo + (b_hi - b_lo) * (pos - lo)
    return p


def _reader_pc(length_cgs):
    """One code length in pc, to the last bit as the reader (unyt) converts it."""
    from unyt import unyt_quantity

    return float(unyt_quantity(length_cgs, "cm").to_value("pc"))


def _plain_center(x, m, shrink=0.7, stop=0.5, sample=20_000):
    """The shrinking-sphere gas centre of docs/method.md section 1.2.1 (``center="auto"``)
    of positions ``x`` (n, 3) and masses ``m``: element i kept as a tracer with
    probability p_i = min(1, sample m_i / M), decided by the hash of its position that
    the extraction uses, and counted m_i / p_i (the extraction's block-wise draw,
    dcaf_extract.analysis.region.tracers); spheres shrunk by ``shrink`` until the
    next would hold less than ``stop`` of the tracers' mass (the parameters of
    dcaf_extract.analysis.region)."""
    if len(m) <= sample:
        raise ValueError("the benchmark's snapshots have more elements than tracers")
    keep, w = tracers(x, m, sample)
    xs = x[keep]
    total = w.sum()
    c = (w @ xs) / total
    d = xs - c
    r = np.sqrt(np.max(np.einsum("ij,ij->i", d, d)))
    while True:
        d = xs - c
        inside = np.einsum("ij,ij->i", d, d) < (shrink * r) ** 2
        m_in = w[inside].sum()
        if m_in < stop * total or inside.sum() < 2:
            return c
        r *= shrink
        xs, w = xs[inside], w[inside]
        c = (w @ xs) / m_in


def _lookup_place(bounds, r, side="right", cells=1 << 14):
    """``searchsorted(bounds, r, side)`` by a lookup table over [0, 1.01 max bound) (r >= 0)."""
    scale = cells / (1.01 * bounds[np.isfinite(bounds)].max())
    at = np.searchsorted(bounds, np.arange(-1, cells + 3) / scale, side="right")
    table = np.where(at[: cells + 1] == at[3:], at[: cells + 1], -1)  # -1: a bound near
    table[cells] = np.isfinite(bounds).sum()
    c = r * scale
    np.clip(c, 0, cells, out=c)
    j = table[c.astype(np.intp)]
    near = np.flatnonzero((j < 0) | (r < 0))
    j[near] = np.searchsorted(bounds, r[near], side=side)
    return j


def _stellar_shells(s_pos, s_m, edges, n_shells):
    """The stars' 90% mass radius (pc) and their counts and masses per shell."""
    s_r = np.sqrt(np.einsum("ij,ij->i", s_pos, s_pos))
    by_r = np.argsort(s_r)
    cum = np.cumsum(s_m[by_r])
    k = np.searchsorted(edges, s_r, side="right") - 1
    inside = (k >= 0) & (k < n_shells)
    return {
        "r_region": np.interp(0.9 * cum[-1], cum, s_r[by_r]),
        "stellar_count": np.bincount(k[inside], minlength=n_shells),
        "stellar_mass": np.bincount(k[inside], weights=s_m[inside], minlength=n_shells),
    }


def plain_work(path, ctx, *, lookup=False):
    """One snapshot's per-snapshot outputs in plain h5py + numpy.

    The extraction's per-snapshot work, written as fast as we know how in straight numpy
    on the arrays as stored (code units; the few boundaries are converted into code
    units instead of the million values into D-CAF units): the radii in place; one
    ``searchsorted`` of every radius among the shell edges and the enclosed-mass radii
    (each radius P as the next float above it, so every boundary reads "r >= b lies
    above"); enclosed masses, shell masses, counts, rms radii, the mass-weighted mean
    potential and the mean Plummer potential per shell by ``bincount``; one stable
    (radix) argsort of the int8 interval index and a sort inside each shell for the
    percentiles (float32, as stored); the snapshot's Plummer fit on a numpy grid; the
    stars about the centre, their 90% mass radius, and their counts and masses per shell.

    ``ctx``: ``radii`` (the fixed retention radii, pc), ``r_cal``, ``edges`` (pc),
    ``r_pl0``, ``enclosed_t0``. ``lookup``: place the radii by a lookup table instead of
    ``searchsorted`` (the extraction's way, :class:`dcaf_extract.analysis.radial_bins.Locator`,
    written out here in plain numpy).
    """
    with h5py.File(path, "r") as f:
        hdr = f["Header"].attrs
        hdr_length = float(hdr["UnitLength_In_CGS"])
        lu = hdr_length / PC_CM
        mu = float(hdr["UnitMass_In_CGS"]) / MSUN_G
        vu = float(hdr["UnitVelocity_In_CGS"]) / 1e5
        box = float(hdr["BoxSize"])
        g = f["PartType0"]
        x = g["Coordinates"][()].astype(np.float64, copy=False)
        m = g["Masses"][()].astype(np.float64)
        rho = g["Density"][()]
        phi = g["Potential"][()]
        s = f["PartType5"] if "PartType5" in f else None
        if s is not None:
            s_id = s["ParticleIDs"][()]
            s_x = s["Coordinates"][()].astype(np.float64)
            s_v = s["Velocities"][()].astype(np.float64) * vu
            s_m = (s["BH_Mass"] if "BH_Mass" in s else s["Masses"])[()].astype(np.float64) * mu
    c = np.full(3, 0.5 * box)
    if ctx["center"] == "auto":  # found on the positions in pc, as the reader gives them
        c = _plain_center(x * _reader_pc(hdr_length), m) / lu
    x -= c
    x *= x
    r2 = x[:, 0] + x[:, 2]
    r2 += x[:, 1]
    del x
    r = np.sqrt(r2)
    radii, r_cal, edges = ctx["radii"], ctx["r_cal"], ctx["edges"]
    points = np.append(radii, [r_cal, edges[-1], np.inf]) / lu  # inf: all the gas
    bounds = np.unique(np.concatenate((edges / lu, np.nextafter(points, np.inf))))
    if lookup:
        j = _lookup_place(bounds, r)
    else:
        j = np.searchsorted(bounds, r, side="right")
    nb = len(bounds) + 1
    at_point = np.searchsorted(bounds, np.nextafter(points, np.inf))
    at_edge = np.searchsorted(bounds, edges / lu)
    first, last = at_edge[:-1] + 1, at_edge[-1] + 1

    def shells(per_bin):
        return np.add.reduceat(per_bin[:last], first)

    bin_m = np.bincount(j, weights=m, minlength=nb)
    enclosed = np.cumsum(bin_m)[at_point] * mu
    bin_n = np.bincount(j, minlength=nb)
    count = shells(bin_n)
    shell_m = shells(bin_m)
    vol = 4.0 / 3.0 * np.pi * np.diff(edges**3)
    out = {
        "enclosed": enclosed[:-3],
        "enclosed_cal": enclosed[-3],
        "gas_mass_region": enclosed[-2],
        "gas_mass_total": enclosed[-1],
        "count": count,
        "shell_mass": shell_m * mu,
        "mean_density": shell_m * mu / vol,
        "rms_radius": np.sqrt(shells(np.bincount(j, weights=m * r2, minlength=nb)) / shell_m) * lu,
        "potential_mean": shells(np.bincount(j, weights=m * phi, minlength=nb)) / shell_m * vu**2,
    }
    # the bootstrap's mass squares between the sorted enclosed-mass radii
    between = np.searchsorted(np.sort(at_point), np.arange(nb), side="left")
    m2 = np.bincount(j, weights=m * m, minlength=nb)
    out["bin_mass2"] = np.bincount(between, weights=m2, minlength=len(points) + 1) * mu**2
    f_ret = out["enclosed"] / ctx["enclosed_t0"]
    r_pl, _ = _plain_fit(radii, f_ret, ctx["r_pl0"], ctx["enclosed_t0"])
    u = -G_PC_KMS2_PER_MSUN / np.sqrt(r2 * lu**2 + r_pl**2)
    out["unit_potential_mean"] = shells(np.bincount(j, weights=m * u, minlength=nb)) / shell_m
    order = np.argsort(j.astype(np.int8), kind="stable")
    start = np.concatenate(([0], np.cumsum(bin_n)))[first]
    out["density_percentiles"] = _shell_percentiles(rho, order, start, count, mu / lu**3)
    out["potential_percentiles"] = _shell_percentiles(phi, order, start, count, vu**2)
    if s is not None and len(s_m):
        s_pos = (s_x - c) * lu
        out.update(_stellar_shells(s_pos, s_m, edges, len(count)))
        out["stars"] = (s_id, s_pos, s_v, s_m)
    return out


def plain_torch_work(path, ctx, *, lookup=False):
    """One FLASH plot file's per-snapshot outputs in plain h5py + numpy.

    The leaf blocks' ``dens`` and ``gpot`` as stored, the cells' radii from the blocks'
    bounding boxes by broadcasting (no position array), the masses spread over the cells
    (each cell's mass m clip((R - r) / h + 1/2, 0, 1) inside R: the cells wholly inside
    by one ``searchsorted`` of their outer edges, the few cut by R one by one) at the
    enclosed-mass radii and the shell edges, and the rest as :func:`plain_work` does it
    by the cells' centres. Stars: the particle file's rows with ``csgm == 0``.
    """
    path = Path(path)
    with h5py.File(path, "r") as f:
        leaves = np.flatnonzero(f["node type"][()] == 1)
        bbox = f["bounding box"][()][leaves]
        dens = f["dens"][()][leaves]
        gpot = f["gpot"][()][leaves]
        params = {k.decode().strip(): v for k, v in f["real runtime parameters"][()]}
    with h5py.File(path.with_name(path.name.replace("plt_cnt", "part")), "r") as g:
        names = [n.decode().strip() for n in g["particle names"][:, 0]]
        table = g["tracer particles"][()]
    c = np.array([0.5 * (params[f"{a}min"] + params[f"{a}max"]) for a in "xyz"])
    _, nz, ny, nx = dens.shape
    lo, width = bbox[:, :, 0], bbox[:, :, 1] - bbox[:, :, 0]
    cell = width / np.array([nx, ny, nz])
    m = (dens * np.prod(cell, axis=1)[:, None, None, None]).ravel() / TORCH_MSUN_G
    axes = [
        lo[:, a, None] + width[:, a, None] * ((np.arange(n) + 0.5) / n)
        for a, n in enumerate((nx, ny, nz))
    ]  # cell centres along each axis of each block, cm
    if ctx["center"] == "auto":  # the cells' positions in pc, as the reader gives them
        shape = (len(lo), nz, ny, nx)
        x = np.empty((m.size, 3))
        for a, sub in enumerate(
            (np.s_[:, None, None, :], np.s_[:, None, :, None], np.s_[:, :, None, None])
        ):
            x[:, a] = np.broadcast_to(axes[a][sub], shape).ravel()
        x /= TORCH_PC_CM
        c = _plain_center(x, m) * TORCH_PC_CM
        del x
    d2 = [(axes[a] - c[a]) ** 2 for a in range(3)]
    r2 = d2[2][:, :, None, None] + d2[1][:, None, :, None] + d2[0][:, None, None, :]
    r = np.sqrt(r2.ravel()) / TORCH_PC_CM
    h = np.repeat(cell[:, 0] / TORCH_PC_CM, nz * ny * nx)
    rho = dens.ravel()
    phi = gpot.ravel()
    radii, r_cal, edges = ctx["radii"], ctx["r_cal"], ctx["edges"]
    points = np.append(radii, [r_cal, edges[-1], np.inf])
    # spread masses at the points and the edges
    q = np.unique(np.concatenate((points, edges)))
    c_lo = r - 0.5 * h
    c_hi = c_lo + h
    if lookup:
        first_full, first_cut = _lookup_place(q, c_hi, "left"), _lookup_place(q, c_lo, "right")
    else:
        first_full = np.searchsorted(q, c_hi, side="left")
        first_cut = np.searchsorted(q, c_lo, side="right")
    at_q = np.cumsum(np.bincount(first_full, weights=m, minlength=len(q) + 1))[: len(q)]
    cut = np.flatnonzero(first_cut < first_full)  # one (cell, radius) pair per cut
    span = first_full[cut] - first_cut[cut]
    pair = np.repeat(cut, span)
    k = np.arange(len(pair)) - np.repeat(np.cumsum(span) - span, span) + first_cut[pair]
    at_q += np.bincount(k, weights=m[pair] / h[pair] * (q[k] - c_lo[pair]), minlength=len(q))
    spread_points = at_q[np.searchsorted(q, points)]
    shell_m = np.diff(at_q[np.searchsorted(q, edges)])
    # the rest by the cells' centres
    bounds = np.unique(np.concatenate((edges, np.nextafter(points, np.inf))))
    j = _lookup_place(bounds, r) if lookup else np.searchsorted(bounds, r, side="right")
    nbins = len(bounds) + 1
    at_point = np.searchsorted(bounds, np.nextafter(points, np.inf))
    at_edge = np.searchsorted(bounds, edges)
    first, last = at_edge[:-1] + 1, at_edge[-1] + 1

    def shells(per_bin):
        return np.add.reduceat(per_bin[:last], first)

    bin_n = np.bincount(j, minlength=nbins)
    bin_m = np.bincount(j, weights=m, minlength=nbins)
    count = shells(bin_n)
    point_m = shells(bin_m)
    vol = 4.0 / 3.0 * np.pi * np.diff(edges**3)
    out = {
        "enclosed": spread_points[:-3],
        "enclosed_cal": spread_points[-3],
        "gas_mass_region": spread_points[-2],
        "gas_mass_total": m.sum(),
        "count": count,
        "shell_mass": shell_m,
        "mean_density": shell_m / vol,
    }
    mr2 = shells(np.bincount(j, weights=m * r * r, minlength=nbins))
    out["rms_radius"] = np.sqrt(mr2 / point_m)
    out["potential_mean"] = shells(np.bincount(j, weights=m * phi, minlength=nbins)) / point_m
    out["potential_mean"] /= 1e10  # erg/g -> (km/s)^2
    between = np.searchsorted(np.sort(at_point), np.arange(nbins), side="left")
    m2 = np.bincount(j, weights=m * m, minlength=nbins)
    out["bin_mass2"] = np.bincount(between, weights=m2, minlength=len(points) + 1)
    f_ret = out["enclosed"] / ctx["enclosed_t0"]
    r_pl, _ = _plain_fit(radii, f_ret, ctx["r_pl0"], ctx["enclosed_t0"])
    u = -G_PC_KMS2_PER_MSUN / np.sqrt(r * r + r_pl**2)
    out["unit_potential_mean"] = shells(np.bincount(j, weights=m * u, minlength=nbins)) / point_m
    order = np.argsort(j.astype(np.int8), kind="stable")
    start = np.concatenate(([0], np.cumsum(bin_n)))[first]
    rho_unit = TORCH_PC_CM**3 / TORCH_MSUN_G
    out["density_percentiles"] = _shell_percentiles(rho, order, start, count, rho_unit)
    out["potential_percentiles"] = _shell_percentiles(phi, order, start, count, 1e-10)
    col = {n: table[:, names.index(n)] for n in ("posx", "posy", "posz", "mass", "csgm", "tag")}
    star = col["csgm"] == 0
    if star.any():
        s_pos = (np.column_stack([col[f"pos{a}"][star] for a in "xyz"]) - c) / TORCH_PC_CM
        s_m = col["mass"][star] / TORCH_MSUN_G
        out.update(_stellar_shells(s_pos, s_m, edges, len(count)))
    return out
