"""The analysis centre's share of a snapshot read in chunks (docs/benchmarks.md).

On one synthetic snapshot (``extract_memory.write_snapshot``: STARFORGE of N gas
particles, or a TORCH grid), CPU time of the shrinking-sphere centre swept over the
chunks (``center_sweep.sweep_center``: one read of the positions and masses, their hashes)
against the chunked gas pass about it (``gas_sweep.sweep_gas``), chunks of 2^18 rows,
the minimum of three.

Usage::

    .venv/bin/python benchmarks/chunked_center.py --n-gas 10000000 [--data DIR]
    .venv/bin/python benchmarks/chunked_center.py --code torch --cells-per-scale 18
"""

import argparse
import tempfile
import time
from pathlib import Path

from extract_memory import _analysis_context, write_snapshot

from dcaf_extract.analysis.center_sweep import sweep_center
from dcaf_extract.analysis.gas_sweep import sweep_gas


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--code", choices=("starforge", "torch"), default="starforge")
    ap.add_argument("--n-gas", type=int, default=1_000_000)
    ap.add_argument("--cells-per-scale", type=float, default=18.0)
    ap.add_argument("--data", type=Path, default=None, help="keep and reuse the snapshot here")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="dcaf-centre-") as tmp:
        run = args.data or Path(tmp) / "run"
        found = sorted(run.glob("*.hdf5")) if run.is_dir() else []
        if args.code == "starforge" and found:
            path = found[-1]
        else:
            path = write_snapshot(args.code, run, args.n_gas, args.cells_per_scale)
        if args.code == "starforge":
            from dcaf_extract.formats.starforge import read_gas_chunks, read_stars
        else:
            from dcaf_extract.formats.torch import read_gas_chunks, read_stars
        snap = read_stars(path)
        chunks = read_gas_chunks(path, rows=1 << 18, gas_fields=("potential", "velocity"))
        ctx = _analysis_context()
        spread = args.code == "torch"
        t_centre, t_gas = [], []
        for _ in range(3):
            t = time.process_time()
            c = sweep_center(chunks.select(()), n=chunks.n)
            t_centre.append(time.process_time() - t)
            t = time.process_time()
            sweep_gas(chunks, c, time=snap.time, spread=spread, **ctx)
            t_gas.append(time.process_time() - t)
        a, b = min(t_centre), min(t_gas)
        print(f"{args.code}, {chunks.n} gas elements: centre {a:.3f} s, chunked gas pass "
              f"{b:.3f} s, centre / gas pass {a / b:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
