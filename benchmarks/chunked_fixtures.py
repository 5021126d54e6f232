"""The committed real and format fixtures extracted in chunks against whole reads.

The fixtures are small (10^4 elements), below the size at which snapshots are read in
chunks (docs/method.md section 1.11), so this lets them be chunked: no fixed
allowance, chunks of at least 256 rows, and a bound of 100 bytes an element. Each
fixture is extracted with every snapshot read whole and under that bound; the tables
are compared column by column (every float column relative to its largest value).

Usage::

    .venv/bin/python benchmarks/chunked_fixtures.py gizmo_jets gizmo_nofb torch_plt \
        [SERIES_DIR ...]
"""

import argparse
import logging
import tempfile
import warnings
from pathlib import Path

import numpy as np
from astropy.table import Table

from dcaf_extract.pipeline import memory, run_extraction
from dcaf_extract.snapshot.series import SnapshotSeries

FIXTURES = Path(__file__).resolve().parent.parent / "tests" / "fixtures"
TABLES = ("benchmark", "gas_table", "retention", "births", "stars_table")


def largest_difference(a, b):
    worst, where = 0.0, "-"
    for name in TABLES:
        ta, tb = Table.read(a / f"{name}.ecsv"), Table.read(b / f"{name}.ecsv")
        for col in ta.colnames:
            x, y = np.asarray(ta[col]), np.asarray(tb[col])
            if x.dtype.kind != "f":
                assert list(x) == list(y), (name, col)
                continue
            ok = np.isfinite(x) & np.isfinite(y)
            assert np.array_equal(np.isfinite(x), np.isfinite(y)), (name, col)
            if ok.any():
                d = float(np.max(np.abs(x[ok] - y[ok])) / max(np.max(np.abs(x[ok])), 1e-300))
                if d > worst:
                    worst, where = d, f"{name}.{col}"
    return worst, where


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "fixtures", nargs="+", help="names under tests/fixtures, or series directories"
    )
    args = ap.parse_args()
    memory.FIXED_BYTES, memory.MIN_CHUNK_ROWS = 0, 256
    warnings.simplefilter("ignore")  # the fixtures' fit flags, known
    chunked = []
    logging.getLogger("dcaf_extract.pipeline.memory").addHandler(
        type("Count", (logging.Handler,), {"emit": lambda self, r: chunked.append(r)})()
    )
    logging.getLogger("dcaf_extract.pipeline.memory").setLevel(logging.INFO)
    print("| fixture | gas elements (largest snapshot) | passes read in chunks "
          "| largest difference (column) |")  # fmt: skip
    print("|---|---|---|---|")
    for name in args.fixtures:
        where = Path(name) if Path(name).is_dir() else FIXTURES / name
        series = SnapshotSeries.open(where)
        n = max(series.gas_chunks(i, rows=1).n for i in range(len(series)))
        with tempfile.TemporaryDirectory() as tmp:
            run_extraction(SnapshotSeries.open(where), Path(tmp) / "w", max_memory=None)
            chunked.clear()
            run_extraction(SnapshotSeries.open(where), Path(tmp) / "c", max_memory=100 * n)
            d, where = largest_difference(Path(tmp) / "w", Path(tmp) / "c")
        print(f"| {name} | {n} | {len(chunked)} | {d:.1e} ({where}) |")


if __name__ == "__main__":
    main()
