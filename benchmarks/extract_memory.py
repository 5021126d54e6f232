"""Peak memory of one snapshot read against the bytes of the fields read (docs/benchmarks.md).

Writes one synthetic snapshot (STARFORGE: ``write_series`` with N gas particles, float32
fields as STARFORGE writes them; TORCH: ``write_torch_snapshot`` with ~1.3x10^6 leaf
cells by default), then reads it in a fresh process per engine and reports

- ``field bytes``: the bytes, as stored in the file, of the fields the reader reads
  (STARFORGE: PartType0 Coordinates, Velocities, Masses, Density, SmoothingLength,
  Potential and the PartType5 fields; TORCH: ``dens`` and ``gpot`` of
  the leaf blocks and the particle table);
- ``output bytes``: the bytes of the arrays in the returned Snapshot (float64);
- ``peak``: peak RSS growth (``VmHWM``) of the read above the RSS after the imports
  (``unyt``, and for yt ``yt``) and one header read, and its ratio to the field bytes;
  the floor is the output itself (float64 arrays from float32 fields: ~1.5x); and its
  ratio to the output bytes, the arrays the analysis works on.

``--what`` says what is measured: ``read-all`` (every gas field the snapshot has),
``read`` (default: the fields the extraction reads, ``gas_fields_needed``: for STARFORGE
PartType0 Coordinates, Masses, Density, Potential) or ``extract`` (that read plus the
per-snapshot analysis of the gas pass, ``gas_arrays`` + ``analyse_gas_arrays``, as a
worker runs it); ``field bytes`` then count only the fields read. ``chunked:BYTES``:
the gas pass on the snapshot read in chunks that fit BYTES
(``gas_sweep.sweep_gas`` about the domain centre, with the rows ``pipeline.memory``
would choose; the "output" column is then the rows of one chunk).

A first, untimed yt read builds yt's particle index file beside the snapshot, so that
no measured read pays for it. ``--src DIR`` reads with the ``dcaf_extract`` package found
in DIR instead (e.g. an earlier commit unpacked with ``git archive REV dcaf_extract |
tar -x -C DIR``), to compare before and after in one run. Usage::

    .venv/bin/python benchmarks/extract_memory.py --n-gas 1000000 [--code torch] \
        [--engines yt h5py] [--what read-all|read|extract] [--src /tmp/before]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _status(key):
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    return 0


def _rss():
    return _status("VmRSS")


def _hwm():
    """This process image's peak RSS (VmHWM: unlike ru_maxrss, not the forking parent's)."""
    return _status("VmHWM")


#: STARFORGE gas fields on disk by the reader's names
_ON_DISK = {
    "velocity": "Velocities",
    "smoothing_length": "SmoothingLength",
    "potential": "Potential",
}


def _field_bytes(code, path, gas_fields=None):
    import h5py

    if code == "starforge":
        optional = _ON_DISK.values() if gas_fields is None else [_ON_DISK[k] for k in gas_fields]
        gas = ("Coordinates", "Masses", "Density", *optional)
        star = ("ParticleIDs", "Coordinates", "Velocities", "ProtoStellarAge")
        total = 0
        with h5py.File(path, "r") as f:
            total += sum(f["PartType0"][k].nbytes for k in gas if k in f["PartType0"])
            if "PartType5" in f:
                g = f["PartType5"]
                total += sum(g[k].nbytes for k in star if k in g)
                total += g["BH_Mass" if "BH_Mass" in g else "Masses"].nbytes
        return total
    from dcaf_extract.formats.torch import particle_file_for

    with h5py.File(path, "r") as f:
        leaves = int(np.sum(f["node type"][:] == 1))
        per_block = f["dens"].dtype.itemsize * int(np.prod(f["dens"].shape[1:]))
        total = leaves * per_block * (1 + ("gpot" in f))
    part = particle_file_for(path)
    if part is not None and part.exists():
        with h5py.File(part, "r") as g:
            total += g["tracer particles"].nbytes
    return total


def _output_bytes(snap):
    total = 0
    for data in (snap.gas, snap.stars, snap.sinks):
        if data is None:
            continue
        for v in vars(data).values():
            if isinstance(v, np.ndarray):
                total += v.nbytes
    return total


def _analysis_context():
    """Fixed radii, shells and onset of the synthetic cloud (R_pl0 1.5 pc, region 6 pc)."""
    from dcaf_extract.analysis.shells import equal_volume_edges
    from dcaf_extract.models import plummer

    radii = np.array([0.5, 0.8, 1.2, 1.9, 2.9, 4.2])
    return {
        "radii": radii,
        "r_cal": 1.9,
        "edges": equal_volume_edges(6.0, 32),
        "r_pl0": 1.5,
        "enclosed_t0": 4000.0 * plummer.enclosed_fraction(radii, 1.5),
    }


def child(code, path, engine, what):
    """Read (and analyse) once in this (fresh) process; print one JSON line."""
    if code == "starforge":
        from dcaf_extract.formats.starforge import read_snapshot, read_time_myr
    else:
        from dcaf_extract.formats.torch import read_snapshot, read_time_myr
    import unyt  # noqa: F401  (imports are not the reader's memory: units, and yt)

    kwargs = {"engine": engine}
    gas_fields = None
    if what != "read-all":
        from dcaf_extract.pipeline import analyse_gas_arrays, gas_arrays, gas_fields_needed

        gas_fields = gas_fields_needed("auto", code)
        if code == "starforge":
            kwargs["gas_fields"] = gas_fields
        context = _analysis_context()
    if engine == "yt":
        import yt  # noqa: F401
    fb = _field_bytes(code, path, gas_fields)
    read_time_myr(path)  # header only: the unit machinery's lazy imports happen here
    base = _rss()
    t = time.perf_counter()
    if what.startswith("chunked:"):  # the gas pass on chunks under the bound given
        from dcaf_extract.analysis.gas_sweep import KEPT_BYTES_PER_ELEMENT, sweep_gas
        from dcaf_extract.pipeline import memory

        if code == "starforge":
            from dcaf_extract.formats.starforge import read_gas_chunks, read_stars
        else:
            from dcaf_extract.formats.torch import read_gas_chunks, read_stars
        bound = memory.parse_memory(what.split(":", 1)[1])
        stars = read_stars(path)  # the domain centre, as --center domain takes it
        probe = read_gas_chunks(path, rows=1, gas_fields=gas_fields)
        rows = (bound - probe.n * KEPT_BYTES_PER_ELEMENT - memory.FIXED_BYTES) // (
            memory.CHUNK_BYTES_PER_ROW
        )
        if rows < memory.MIN_CHUNK_ROWS:
            raise SystemExit(f"--what {what}: the bound is too small for {probe.n} elements")
        rows = int(min(rows, probe.n, memory.MAX_CHUNK_ROWS))
        chunks = read_gas_chunks(path, rows=rows, gas_fields=gas_fields)
        spread = code == "torch"  # AMR cells: masses spread over their size
        sweep_gas(chunks, stars.center, time=stars.time, spread=spread, **context)
        n, out_bytes = probe.n, int(rows)  # the chunk's rows in place of the output
    else:
        snap = read_snapshot(path, **kwargs)
        n, out_bytes = snap.gas.n, _output_bytes(snap)
        if what == "extract":
            arrays = gas_arrays(snap, snap.center)
            del snap  # as the gas pass does: the positions are not needed past the radii
            analyse_gas_arrays(arrays, **context)
    wall = time.perf_counter() - t
    peak = _hwm()
    print(
        json.dumps(
            {
                "field_bytes": fb,
                "output_bytes": out_bytes,
                "base": base,
                "peak_growth": peak - base,
                "wall": wall,
                "n": n,
            }
        )
    )


def write_snapshot(code, directory, n_gas, cells_per_scale):
    """One synthetic snapshot with stars; its path."""
    if code == "starforge":
        from dcaf_extract.models.gasmodel import TwoPhaseGasModel
        from dcaf_extract.synthetic import StarFormation, write_series

        gas = TwoPhaseGasModel(M0=4000.0, R_pl0=1.5, t_ge=2.5, F_ret_max=2.5, t_exp=1.2, t0=0.5)
        s = write_series(
            directory,
            layout="starforge",
            gas=gas,
            stars=StarFormation(M_star=500.0),
            times_myr=np.array([0.5, 2.0]),
            seed=1,
            n_gas=n_gas,
        )
        return s.paths[-1]
    from dcaf_extract.models import plummer
    from dcaf_extract.snapshot import StarData
    from dcaf_extract.synthetic.writers.torch import write_torch_snapshot

    rng = np.random.default_rng(1)
    n = 1000
    stars = StarData(
        id=np.arange(n, dtype=np.int64),
        position=np.clip(plummer.sample_positions(n, 0.5, rng), -7.0, 7.0),
        velocity=rng.normal(0.0, 1.0, (n, 3)),
        mass=rng.uniform(0.1, 5.0, n),
        formation_time=rng.uniform(0.0, 1.0, n),
    )
    paths = write_torch_snapshot(
        directory,
        1,
        time_myr=1.0,
        gas_mass=1.0e4,
        gas_scale_radius=1.0,
        center_pc=np.zeros(3),
        box_size_pc=16.0,
        stars=stars,
        max_level=6,
        base_blocks=2,
        cells_per_scale=cells_per_scale,
    )
    return paths[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--code", choices=("starforge", "torch"), default="starforge")
    ap.add_argument("--n-gas", type=int, default=1_000_000, help="STARFORGE gas particles")
    ap.add_argument("--cells-per-scale", type=float, default=18.0, help="TORCH resolution")
    ap.add_argument("--engines", nargs="+", default=["yt", "h5py"])
    ap.add_argument(
        "--what",
        default="read",
        help="read-all, read, extract, or chunked:BYTES (the gas pass on chunks that fit "
        "BYTES, after an unmeasured whole read that gives the centre and the count)",
    )
    ap.add_argument("--src", action="append", default=[], help="other dcaf_extract trees")
    ap.add_argument(
        "--data", help="keep the snapshot in this directory (and reuse it when it is there)"
    )
    ap.add_argument(
        "--child", nargs=4, metavar=("CODE", "PATH", "ENGINE", "WHAT"), help=argparse.SUPPRESS
    )
    args = ap.parse_args()
    if args.child:
        child(args.child[0], Path(args.child[1]), args.child[2], args.child[3])
        return
    here = str(Path(__file__).resolve().parent.parent)
    with tempfile.TemporaryDirectory(prefix="dcaf-mem-") as tmp:
        run = Path(args.data) if args.data else Path(tmp) / "run"
        pattern = "*.hdf5" if args.code == "starforge" else "*_hdf5_plt_cnt_*"
        found = sorted(run.glob(pattern)) if run.is_dir() else []
        if found:
            path = found[-1]  # written by an earlier run with --data
        else:
            path = write_snapshot(args.code, run, args.n_gas, args.cells_per_scale)
        print(f"{args.code} snapshot {path}, measuring: {args.what}")
        print(
            "| tree | engine | elements | field bytes (MiB) | output (MiB) | peak growth (MiB) "
            "| peak / field bytes | peak / output | read (s) |"
        )
        print("|---|---|---|---|---|---|---|---|---|")
        if "yt" in args.engines:  # build yt's index file once, so no variant pays for it
            subprocess.run(
                [sys.executable, __file__, "--child", args.code, str(path), "yt", "read-all"],
                env=dict(os.environ, PYTHONPATH=here),
                capture_output=True,
                check=True,
                cwd=tmp,
            )
        for src in [here, *args.src]:
            env = dict(os.environ, PYTHONPATH=src)
            for engine in args.engines:
                out = subprocess.run(
                    [sys.executable, __file__, "--child", args.code, str(path), engine, args.what],
                    env=env,
                    capture_output=True,
                    text=True,
                    check=True,
                    cwd=tmp,
                )
                r = json.loads(out.stdout.strip().splitlines()[-1])
                mib = 2**20
                print(
                    f"| {'this' if src == here else src} | {engine} | {r['n']} | "
                    f"{r['field_bytes'] / mib:.1f} | {r['output_bytes'] / mib:.1f} | "
                    f"{r['peak_growth'] / mib:.1f} | {r['peak_growth'] / r['field_bytes']:.2f} | "
                    f"{r['peak_growth'] / r['output_bytes']:.2f} | "
                    f"{r['wall']:.2f} |"
                )


if __name__ == "__main__":
    main()
