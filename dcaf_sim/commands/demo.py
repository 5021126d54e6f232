"""``dcaf-sim demo``: the main job on built-in synthetic data, end to end.

Until the whole pipeline is wired in (issue 7), the demo runs the smallest
real piece of it: a virialised Plummer cluster integrated by ph4 through
AMUSE, reporting its energy error and half-mass radius.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["add_parser", "main"]


def add_parser(subparsers, name, help_text):
    """Register the subcommand."""
    p = subparsers.add_parser(name, help=help_text, description=help_text)
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        default=Path("demo_output"),
        help="output folder (default: ./demo_output)",
    )
    p.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    p.set_defaults(handler=main)
    return p


def main(args):
    """Run the demo and print what it wrote."""
    from amuse.community.ph4 import Ph4
    from amuse.ic.plummer import new_plummer_model
    from amuse.units import nbody_system, units

    from ..amuse_env import silence_citation_banner, worker_channel

    n, mass_msun, r_vir_pc, t_end_myr = 200, 200.0, 1.0, 2.0
    converter = nbody_system.nbody_to_si(mass_msun | units.MSun, r_vir_pc | units.parsec)
    stars = new_plummer_model(n, convert_nbody=converter, random=np.random.default_rng(args.seed))
    start = time.perf_counter()
    code = Ph4(converter, channel_type=worker_channel())
    try:
        code.particles.add_particles(stars)
        e0 = (code.kinetic_energy + code.potential_energy).value_in(units.J)
        code.evolve_model(t_end_myr | units.Myr)
        e1 = (code.kinetic_energy + code.potential_energy).value_in(units.J)
        pos = code.particles.position.value_in(units.parsec)
    finally:
        code.stop()
        silence_citation_banner()
    r = np.sort(np.linalg.norm(pos - pos.mean(axis=0), axis=1))
    result = {
        "n_stars": n,
        "t_end_myr": t_end_myr,
        "relative_energy_error": abs((e1 - e0) / e0),
        "half_mass_radius_pc": float(r[n // 2]),
        "expected_half_mass_radius_pc": 0.769 * r_vir_pc,  # 1.305 a, a = 3 pi / 16 r_vir
        "wall_seconds": round(time.perf_counter() - start, 2),
    }
    args.output.mkdir(parents=True, exist_ok=True)
    out = args.output / "smoke.json"
    out.write_text(json.dumps(result, indent=2) + "\n")
    sys.stdout.write(json.dumps(result, indent=2) + f"\nwrote {out}\n")
    return 0
