"""Time writing and reading one large synthetic TORCH snapshot (not collected by pytest).

Usage::

    .venv/bin/python tests/extract/torch/bench_torch_io.py OUTDIR [--cells-per-scale 18]
        [--max-level 6] [--stars 1000] [--engine yt|h5py|both]

Defaults give 1.27e6 leaf cells (2824 blocks of 8^3) for a 1e4 Msun, a = 1 pc Plummer
sphere in a 16 pc box. Prints one line per step with the wall time; run it under
``/usr/bin/time -v`` for the peak memory.
"""

import argparse
import time

import numpy as np

from dcaf_extract.formats.torch import read_snapshot
from dcaf_extract.models import plummer
from dcaf_extract.snapshot import StarData
from dcaf_extract.synthetic.writers.torch import write_torch_snapshot


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("outdir")
    p.add_argument("--cells-per-scale", type=float, default=18.0)
    p.add_argument("--max-level", type=int, default=6)
    p.add_argument("--stars", type=int, default=1000)
    p.add_argument("--engine", choices=("yt", "h5py", "both", "none"), default="both")
    args = p.parse_args()
    rng = np.random.default_rng(1)
    n = args.stars
    stars = StarData(
        id=np.arange(n, dtype=np.int64),
        position=np.clip(plummer.sample_positions(n, 0.5, rng), -7.0, 7.0),
        velocity=rng.normal(0.0, 1.0, (n, 3)),
        mass=rng.uniform(0.1, 5.0, n),
        formation_time=rng.uniform(0.0, 1.0, n),
    )
    t = time.perf_counter()
    paths = write_torch_snapshot(
        args.outdir,
        1,
        time_myr=1.0,
        gas_mass=1.0e4,
        gas_scale_radius=1.0,
        center_pc=np.zeros(3),
        box_size_pc=16.0,
        stars=stars,
        max_level=args.max_level,
        base_blocks=2,
        cells_per_scale=args.cells_per_scale,
    )
    print(f"write: {time.perf_counter() - t:.2f} s -> {paths[0]}")
    engines = {"both": ("yt", "h5py"), "none": ()}.get(args.engine, (args.engine,))
    for engine in engines:
        t = time.perf_counter()
        snap = read_snapshot(paths[0], engine=engine)
        print(
            f"read ({engine}): {time.perf_counter() - t:.2f} s, {snap.gas.n} leaf cells, "
            f"{snap.meta['n_blocks']} blocks, {snap.stars.n} stars, "
            f"M_gas = {snap.gas.mass.sum():.3f} Msun"
        )


if __name__ == "__main__":
    main()
