"""The shells' percentiles by a sort against a linear selection (docs/benchmarks.md).

The per-shell percentiles (min, quartiles, median, max; numpy's linear interpolation)
need only the order statistics at a few ranks. A sort finds them in O(n log n); a
``np.partition`` at those ranks in O(n). This times both on log-normal values (the
spread of gas densities in a shell) of 10^5-10^7 elements, CPU time, the minimum of
five, and checks they give the same values to the bit.

Usage::

    .venv/bin/python benchmarks/percentile_select.py [--n 100000 1000000 10000000]
"""

import argparse
import time

import numpy as np

Q = np.array([0.0, 25.0, 50.0, 75.0, 100.0]) / 100.0


def _at_ranks(block):
    pos = Q * (len(block) - 1)
    below = np.floor(pos).astype(np.int64)
    above = np.minimum(below + 1, len(block) - 1)
    return pos, below, above


def by_sort(values):
    block = np.sort(values)
    pos, below, above = _at_ranks(block)
    return block[below] + (block[above] - block[below]) * (pos - below)


def by_partition(values):
    pos, below, above = _at_ranks(values)
    block = np.partition(values, np.unique(np.concatenate((below, above))))
    return block[below] + (block[above] - block[below]) * (pos - below)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10**5, 10**6, 10**7])
    args = ap.parse_args()
    rng = np.random.default_rng(1)
    print("| elements | sort, ms | partition at the ranks, ms | partition / sort | same values |")
    print("|---|---|---|---|---|")
    for n in args.n:
        x = rng.lognormal(0.0, 2.0, n)
        t_sort, t_part = [], []
        for _ in range(5):
            t = time.process_time()
            a = by_sort(x)
            t_sort.append(time.process_time() - t)
            t = time.process_time()
            b = by_partition(x)
            t_part.append(time.process_time() - t)
        same = bool(np.array_equal(a, b))
        ratio = min(t_part) / min(t_sort)
        print(
            f"| {n} | {1e3 * min(t_sort):.1f} | {1e3 * min(t_part):.1f} | {ratio:.2f} | {same} |"
        )


if __name__ == "__main__":
    main()
