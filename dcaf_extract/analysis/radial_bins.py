"""Every radius a snapshot's gas statistics need, searched once per element (pure numpy).

The per-snapshot gas work (docs/method.md sections 1.1-1.3) asks of the same elements
for the mass enclosed by a few fixed radii P (an element counts when r <= P) and for
sums and order statistics inside equal-volume shells (edges[k] <= r < edges[k+1]). All
of them are sums over the intervals between one sorted set of boundaries: the shell
edges and, for each P, the next float above P (r <= P exactly when r < nextafter(P)), so
that every boundary b reads "r >= b lies above". :class:`RadialBins` places each element
among those boundaries once (``np.searchsorted``, block by block, kept in the smallest
integer type), and every enclosed mass, shell mass, count, weighted mean and the
shells' element order then come from that one index (``np.bincount`` per interval,
summed into points and shells; one stable radix argsort for the percentiles).

Masses of AMR cells spread over their size (:func:`spread_enclosed`) are the same sums
taken at the boundaries without sorting the cells' break points.

Units: radii pc, masses Msun; sums in the units of their factors.
"""

import numpy as np

__all__ = ["Locator", "RadialBins", "linear_percentiles", "spread_enclosed"]

#: Elements per block: the per-block temporaries (an intp index, a product of factors)
#: stay in the processor's cache and bound the memory beyond the index itself.
_BLOCK = 1 << 15


class Locator:
    """``np.searchsorted(bounds, x, side)`` for many x among a few sorted bounds.

    A lookup table over [0, 1.01 max(finite bounds)) in ``cells`` equal cells holds, for
    every cell with no bound in it or in its two neighbours, the number of bounds below
    it; an element's cell (``x * scale``, truncated) then gives its place with one
    multiplication and one table look-up. The neighbours cover the rounding of
    ``x * scale``; elements of the few cells near a bound or below 0 are placed by
    ``np.searchsorted`` itself, and so is every element of an array holding NaN or
    infinity. Exactly ``np.searchsorted``'s answer, several times faster for millions of
    elements.
    """

    def __init__(self, bounds, *, cells=1 << 14):
        self.bounds = np.asarray(bounds, dtype=float)
        finite = self.bounds[np.isfinite(self.bounds)]
        self.table = None
        if len(finite) == 0 or not finite.max() > 0 or np.any(np.diff(self.bounds) < 0):
            return
        self.cells = int(cells)
        self.scale = self.cells / (1.01 * float(finite.max()))
        # at[c] = #(bounds <= (c - 1) / scale), c = 0 .. cells + 3
        at = np.searchsorted(self.bounds, np.arange(-1, self.cells + 3) / self.scale, "right")
        clear = at[: self.cells + 1] == at[3 : self.cells + 4]
        # entry 0: below -1 / scale (searched); entry c + 1: cell c; the last: beyond
        # 1.01 max(finite bounds), above every finite bound
        table = np.concatenate(([-1], np.where(clear, at[: self.cells + 1], -1)))
        table[-1] = len(finite)
        self.table = table.astype(_index_dtype(len(self.bounds) + 1))

    def __call__(self, x, side="right"):
        """Places of ``x`` (1-D float) among the bounds, as ``np.searchsorted`` (intp)."""
        x = np.asarray(x, dtype=float)
        if self.table is None or len(x) == 0 or not (x.min() > -np.inf and x.max() < np.inf):
            return np.searchsorted(self.bounds, x, side=side)
        c = x * self.scale
        np.clip(c, -1.0, self.cells, out=c)
        c += 1.0
        j = np.take(self.table, c.astype(np.intp)).astype(np.intp)
        near = np.flatnonzero(j < 0)
        if len(near):
            j[near] = np.searchsorted(self.bounds, x[near], side=side)
        return j


def _index_dtype(n_bins):
    for dtype in (np.int8, np.int16, np.int32):
        if n_bins <= np.iinfo(dtype).max:
            return dtype
    return np.intp


class RadialBins:
    """Each element's interval among the shell edges and the enclosed-mass radii.

    Parameters
    ----------
    r : (n,) float
        Element radii, pc (finite).
    edges : (m + 1,) float
        Ascending shell edges, pc: shell k holds edges[k] <= r < edges[k + 1].
    points : (p,) float, optional
        Radii (pc, any order, duplicates and inf allowed) whose enclosed sums
        (r <= point) are wanted.
    block : int
        Elements per block of the blockwise passes.

    Attributes
    ----------
    index : (n,) small int
        Each element's interval: ``searchsorted(boundaries, r, side="right")``.
    bin_count : (n_bins,) int64
        Elements per interval.
    """

    def __init__(self, r, edges, points=(), *, block=_BLOCK):
        self.r = np.asarray(r, dtype=float)
        self.edges = np.asarray(edges, dtype=float)
        self.points = np.asarray(points, dtype=float).ravel()
        if self.edges.ndim != 1 or len(self.edges) < 2 or np.any(np.diff(self.edges) <= 0):
            raise ValueError(f"shell edges must be >= 2 ascending radii, got {self.edges!r}")
        self.block = int(block)
        above = np.nextafter(self.points, np.inf)
        bounds = np.unique(np.concatenate((self.edges, above)))
        self.boundaries = bounds
        self.n_bins = len(bounds) + 1
        # interval j holds boundaries[j - 1] <= r < boundaries[j]
        self._point_at = np.searchsorted(bounds, above)  # r <= P: intervals 0 .. point_at
        edge_at = np.searchsorted(bounds, self.edges)
        # shell k is intervals edge_at[k] + 1 .. edge_at[k + 1] (never empty: the edges ascend)
        self._shell_starts = (edge_at[:-1] + 1, edge_at[-1] + 1)
        self.index = np.empty(len(self.r), dtype=_index_dtype(self.n_bins))
        count = np.zeros(self.n_bins, dtype=np.int64)
        place = Locator(bounds)
        # the interval beyond every finite boundary; blocks wholly in it (the far gas of a
        # large box, AMR cells in block order) are summed without a bincount, whose
        # additions into one bin wait on each other
        self._far = int(np.isfinite(bounds).sum())
        self._far_blocks = set()
        for b, sl in enumerate(self._blocks()):
            j = place(self.r[sl], side="right")
            self.index[sl] = j
            if len(j) and j.min() == self._far:
                self._far_blocks.add(b)
                count[self._far] += len(j)
            else:
                count += np.bincount(j, minlength=self.n_bins)
        self.bin_count = count
        self._order = None

    @property
    def n_shells(self):
        return len(self.edges) - 1

    def _blocks(self):
        n = len(self.r)
        return (slice(i, min(i + self.block, n)) for i in range(0, n, self.block))

    def bin_sum(self, *factors, of_r=None):
        """Per-interval sums (n_bins,) of the elementwise product of ``factors``.

        ``factors`` are (n,) arrays; ``of_r``, a function of a block of radii, is
        multiplied in block by block (e.g. a model potential), so no full-size
        temporary is made.
        """
        if not factors and of_r is None:
            return self.bin_count.astype(np.float64)
        factors = [np.asarray(f, dtype=float) for f in factors]
        out = np.zeros(self.n_bins)
        for b, sl in enumerate(self._blocks()):
            if factors:
                w = factors[0][sl]
                for f in factors[1:]:
                    w = w * f[sl]
                if of_r is not None:
                    w = w * of_r(self.r[sl])
            else:
                w = of_r(self.r[sl])
            if b in self._far_blocks:
                out[self._far] += np.sum(w)
            else:
                out += np.bincount(self.index[sl], weights=w, minlength=self.n_bins)
        return out

    def shells(self, per_bin):
        """Per-interval values (n_bins,) summed into the shells (m,)."""
        starts, last = self._shell_starts
        return np.add.reduceat(np.asarray(per_bin)[:last], starts)

    def enclosed(self, per_bin):
        """Per-interval values (n_bins,) summed over r <= each of ``points`` (p,)."""
        return np.cumsum(np.asarray(per_bin, dtype=float))[self._point_at]

    def between_points(self, per_bin):
        """Per-interval values summed between the sorted points: (-inf, P_0], (P_0, P_1],
        ..., (P_last, inf), P sorted ascending (p + 1,)."""
        at = np.sort(self._point_at)
        label = np.searchsorted(at, np.arange(self.n_bins), side="left")
        return np.bincount(label, weights=np.asarray(per_bin, dtype=float), minlength=len(at) + 1)

    @property
    def shell_count(self):
        """Elements per shell (m,) int64."""
        return self.shells(self.bin_count)

    def shell_order(self):
        """Indices of the elements inside the shells, shell by shell (one stable
        radix argsort of the small-integer index; cached) and the shells' bounds in it."""
        if self._order is None:
            lo, hi = self._shell_starts[0][0], self._shell_starts[1]
            order = np.argsort(self.index, kind="stable")
            start = np.concatenate(([0], np.cumsum(self.bin_count)))
            first, last = int(start[lo]), int(start[hi])
            bounds = first + np.concatenate(([0], np.cumsum(self.shell_count)))
            self._order = (order[first:last], bounds - first)
        return self._order

    def shell_percentiles(self, values, percentiles):
        """Percentiles (in %) of ``values`` (n,) over the elements of each shell,
        numpy's default linear interpolation; NaN where a shell is empty.

        Returns (len(percentiles), m) float.
        """
        values = np.asarray(values)
        q = np.asarray(percentiles, dtype=float) / 100.0
        order, bounds = self.shell_order()
        out = np.full((len(q), self.n_shells), np.nan)
        for k in range(self.n_shells):
            lo, hi = bounds[k], bounds[k + 1]
            if hi == lo:
                continue
            block = np.take(values, order[lo:hi]).astype(float, copy=False)
            out[:, k] = linear_percentiles(block, q)
        return out


def linear_percentiles(block, q):
    """numpy's default (linear) percentiles of ``block`` (non-empty, float) at the
    fractions ``q`` (0..1); ``block`` is sorted in place."""
    block.sort()
    pos = q * (len(block) - 1)
    below = np.floor(pos).astype(np.int64)
    above = np.minimum(below + 1, len(block) - 1)
    return block[below] + (block[above] - block[below]) * (pos - below)


def spread_enclosed(r, mass, cell_size, radii):
    """Mass (Msun) inside each of ``radii`` of cells spread radially over their size.

    Each cell (centre radius r_j, edge h_j) gives m_j clip((R - r_j) / h_j + 1/2, 0, 1)
    to M(<R), the profile of :func:`dcaf_extract.analysis.retention.cell_cumulative`, here summed
    straight at the wanted radii: the cells wholly below R by one search of their outer
    edges, and the few cells that R cuts one by one. O(n) in the cells, no sort of them.

    Parameters
    ----------
    r, mass, cell_size : (n,) float
        Cell centre radii (pc), masses (Msun) and edge lengths (pc, > 0).
    radii : (p,) float
        Radii, pc (any order).
    """
    r = np.asarray(r, dtype=float)
    mass = np.asarray(mass, dtype=float)
    h = np.asarray(cell_size, dtype=float)
    radii = np.asarray(radii, dtype=float)
    flat = radii.ravel()
    q = np.unique(flat)
    place = Locator(q)
    n_finite = int(np.isfinite(q).sum())
    n = len(r)
    full = np.zeros(len(q) + 1)
    cut = np.zeros(len(q))  # the cut cells' parts inside each radius
    for i in range(0, n, _BLOCK):
        sl = slice(i, min(i + _BLOCK, n))
        hb, mb = h[sl], mass[sl]
        if np.any(hb <= 0):
            raise ValueError("cell sizes must be positive")
        lo = r[sl] - 0.5 * hb
        # the cell lies wholly inside R = q[j] for j >= #(q < hi), and R cuts it for
        # #(q <= lo) <= j < #(q < hi)
        first_cut = place(lo, side="right")
        if first_cut.min() == n_finite:  # every cell beyond every finite radius
            full[n_finite] += np.sum(mb)
            continue
        first_full = place(lo + hb, side="left")
        full += np.bincount(first_full, weights=mb, minlength=len(q) + 1)
        c = np.flatnonzero(first_cut < first_full)
        if len(c):  # one (cell, radius) pair for every radius that cuts a cell of the block
            a, b = first_cut[c], first_full[c]
            span = b - a
            cell = np.repeat(np.arange(len(c)), span)
            j = np.arange(len(cell)) - np.repeat(np.cumsum(span) - span, span) + a[cell]
            w = (mb[c] / hb[c])[cell] * (q[j] - lo[c][cell])
            cut += np.bincount(j, weights=w, minlength=len(q))
    out_q = np.cumsum(full)[: len(q)] + cut
    return out_q[np.searchsorted(q, flat)].reshape(radii.shape)[()]
