"""The analysis centre at t0 against the centre of the gas there (docs/method.md section
1.2.1): a warning when the profiles, retention and birth radii would be measured about
a point far from the cloud, and the provenance record of the centre (pc, and in units
of R_pl0).
"""

import dataclasses
import warnings

import numpy as np

from dcaf_extract.analysis.center_sweep import sweep_center, sweep_half_mass_radius
from dcaf_extract.analysis.region import (
    OFFSET_WARNING_FRACTION,
    CenterOffsetWarning,
    gas_half_mass_radius,
)
from dcaf_extract.models import plummer
from dcaf_extract.pipeline.cache import load_result, save_result, snapshot_key
from dcaf_extract.pipeline.memory import chunked_gas

__all__ = []


def _center_check(series, i0, cache_dir, options, used, r_pl0, bound=None):
    """The gas centre at t0 against the centre used there; warn when they are far apart.

    With ``center="auto"`` they are the same; otherwise the t0 snapshot's gas is read
    (once: the result is cached) for its shrinking-sphere centre and, as the scale of
    the warning, the Plummer radius of its half-mass radius about that centre (R_pl0
    fitted about a wrong centre grows with the error, and a centre far outside the
    cloud would never look far). Returns a provenance record (pc) and the number of
    reads. A t0 snapshot larger than ``bound`` bytes is read in chunks
    (:mod:`dcaf_extract.pipeline.memory`).
    """
    used = np.asarray(used, dtype=float)
    nread = 0
    scale = r_pl0
    if options.center == "auto":
        gas_c = used
    else:
        ctx = {"shrink": options.center_shrink, "stop": options.center_stop_fraction}
        key = snapshot_key(series, i0, "gascenter2", ctx)
        cached = load_result(cache_dir, key)
        chunks = None if cached is not None else chunked_gas(series, i0, (), bound)
        if chunks is not None:
            nread = 1
            c = sweep_center(
                chunks,
                n=chunks.n,
                shrink=options.center_shrink,
                stop_fraction=options.center_stop_fraction,
            )
            half = sweep_half_mass_radius(chunks, c)
            cached = {"gas_center": c, "R_pl_estimate": half / plummer.HALF_MASS_OVER_SCALE}
            save_result(cache_dir, key, cached)
        if cached is None:
            reader = getattr(series, "read", None)
            snap = reader(i0, gas_fields=()) if reader is not None else series[i0]
            nread = 1
            rule = dataclasses.replace(options, center="auto").center_rule()
            c = rule(snap)
            half = gas_half_mass_radius(snap.gas.position, snap.gas.mass, c)
            cached = {"gas_center": c, "R_pl_estimate": half / plummer.HALF_MASS_OVER_SCALE}
            del snap
            save_result(cache_dir, key, cached)
        gas_c = np.asarray(cached["gas_center"], dtype=float)
        scale = float(cached["R_pl_estimate"])
    offset = float(np.linalg.norm(used - gas_c))
    if offset > OFFSET_WARNING_FRACTION * scale:
        where = ", ".join(f"{x:.4g}" for x in used)
        gas = ", ".join(f"{x:.4g}" for x in gas_c)
        warnings.warn(
            CenterOffsetWarning(
                f"{series.paths[i0]}: the analysis centre ({where} pc, center="
                f"{options.center!r}) lies {offset:.3g} pc = {offset / scale:.2g} R_pl0 (R_pl0 ~ "
                f"{scale:.3g} pc from the gas half-mass radius about its own centre) from "
                f"the centre of the gas at t0 ({gas} pc, shrinking sphere): the profiles, "
                "retention and birth radii are measured about the wrong point; use --center "
                "auto (the default: the centre found in every snapshot) or give the cloud's "
                "centre with --center X Y Z"
            ),
            stacklevel=2,
        )
    return {
        "mode": options.center if isinstance(options.center, str) else "fixed",
        "center_t0_pc": used.tolist(),
        "gas_center_t0_pc": gas_c.tolist(),
        "offset_t0_pc": offset,
        "offset_t0_over_R_pl0": offset / scale,
    }, nread
