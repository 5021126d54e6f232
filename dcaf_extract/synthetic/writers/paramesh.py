"""PARAMESH block octrees as FLASH 4 stores them, for the synthetic TORCH writer.

:func:`build_block_tree` refines towards the gas centre (the rule in
:mod:`dcaf_extract.synthetic.writers.torch`) and balances refinement 2:1; :func:`block_gid` and
:func:`which_child` give the neighbour and child tables FLASH writes, :func:`restrict`
a parent block from its children. Lengths in pc.
"""

from dataclasses import dataclass

import numpy as np

__all__ = ["BlockTree", "block_gid", "build_block_tree", "restrict", "which_child"]

_BOUNDARY_GID = -21  # PARAMESH: a face on the domain boundary


@dataclass(frozen=True)
class BlockTree:
    """A PARAMESH block octree in file order (depth first, parents before children).

    Attributes (one row per block, ``nblocks`` rows)
    ----------
    level : int32, refine level (1 = root)
    index : (nblocks, 3) int64, block position on its level's lattice (x, y, z)
    parent : int64, file index of the parent (-1 for roots)
    children : (nblocks, 8) int64, file indices of the children (-1 for leaves); child
        ``cx + 2 cy + 4 cz``
    node_type : int32, 1 leaf, 2 parent of leaves only, 3 parent of a parent
    lo : (nblocks, 3) float, lower block corner, pc
    size : (nblocks,) float, block edge length, pc
    """

    level: np.ndarray
    index: np.ndarray
    parent: np.ndarray
    children: np.ndarray
    node_type: np.ndarray
    lo: np.ndarray
    size: np.ndarray

    @property
    def n(self):
        return len(self.level)

    @property
    def leaves(self):
        """File indices of the leaf blocks."""
        return np.flatnonzero(self.node_type == 1)


def build_block_tree(
    *, domain_lo, box_size, base_blocks, max_level, gas_center, scale_radius, cells_per_scale, nxb
):
    """Refine a PARAMESH octree towards a Plummer sphere (pc), balanced 2:1.

    Parameters
    ----------
    domain_lo : (3,) float, pc
    box_size : float, pc (a cube)
    base_blocks : int, root blocks per axis
    max_level : int, finest refine level (1 = roots only)
    gas_center : (3,) float, pc
    scale_radius : float, pc
    cells_per_scale : float
        A block is refined while its cell size exceeds ``sqrt(r^2 + a^2) / cells_per_scale``.
    nxb : int, cells per block edge

    Returns
    -------
    BlockTree
    """
    domain_lo = np.asarray(domain_lo, float)
    gas_center = np.asarray(gas_center, float)
    root = box_size / base_blocks

    def block_lo_size(key):
        lev, i, j, k = key
        size = root / 2 ** (lev - 1)
        return domain_lo + size * np.array([i, j, k], float), size

    def wants_refinement(key):
        lo, size = block_lo_size(key)
        nearest = np.clip(gas_center, lo, lo + size)
        r = np.linalg.norm(nearest - gas_center)
        return size / nxb > np.hypot(r, scale_radius) / cells_per_scale

    # nodes: key (level, i, j, k) -> True if refined (a parent)
    nodes = {}
    for k in range(base_blocks):
        for j in range(base_blocks):
            for i in range(base_blocks):
                nodes[(1, i, j, k)] = False
    offsets = [(cx, cy, cz) for cz in (0, 1) for cy in (0, 1) for cx in (0, 1)]

    def refine(key):
        nodes[key] = True
        lev, i, j, k = key
        for cx, cy, cz in offsets:
            nodes[(lev + 1, 2 * i + cx, 2 * j + cy, 2 * k + cz)] = False

    for lev in range(1, max_level):
        for key in [key for key, ref in nodes.items() if key[0] == lev and not ref]:
            if wants_refinement(key):
                refine(key)

    # 2:1 balance: a leaf may not touch (face, edge or corner) a block refined twice more.
    neighbours = [
        (dx, dy, dz)
        for dz in (-1, 0, 1)
        for dy in (-1, 0, 1)
        for dx in (-1, 0, 1)
        if (dx, dy, dz) != (0, 0, 0)
    ]
    changed = True
    while changed:
        changed = False
        for key in [key for key, ref in nodes.items() if not ref and key[0] < max_level]:
            lev, i, j, k = key
            for dx, dy, dz in neighbours:
                nb = (lev, i + dx, j + dy, k + dz)
                if not nodes.get(nb, False):
                    continue
                kids = [
                    (lev + 1, 2 * nb[1] + cx, 2 * nb[2] + cy, 2 * nb[3] + cz)
                    for cx, cy, cz in offsets
                ]
                if any(nodes[c] for c in kids):
                    refine(key)
                    changed = True
                    break

    # depth-first file order
    order = []

    def visit(key):
        order.append(key)
        if nodes[key]:
            lev, i, j, k = key
            for cx, cy, cz in offsets:
                visit((lev + 1, 2 * i + cx, 2 * j + cy, 2 * k + cz))

    for k in range(base_blocks):
        for j in range(base_blocks):
            for i in range(base_blocks):
                visit((1, i, j, k))
    position = {key: n for n, key in enumerate(order)}
    nb = len(order)
    level = np.array([key[0] for key in order], np.int32)
    index = np.array([key[1:] for key in order], np.int64).reshape(nb, 3)
    parent = np.full(nb, -1, np.int64)
    children = np.full((nb, 8), -1, np.int64)
    node_type = np.ones(nb, np.int32)
    for n, key in enumerate(order):
        if nodes[key]:
            lev, i, j, k = key
            kids = [
                position[(lev + 1, 2 * i + cx, 2 * j + cy, 2 * k + cz)] for cx, cy, cz in offsets
            ]
            children[n] = kids
            parent[kids] = n
            node_type[n] = 3 if any(nodes[order[c]] for c in kids) else 2
    size = root / 2.0 ** (level - 1)
    lo = domain_lo + size[:, None] * index
    return BlockTree(level, index, parent, children, node_type, lo, size)


def block_gid(tree, base_blocks):
    """PARAMESH ``gid``: 6 face neighbours (-x, +x, -y, +y, -z, +z), parent, 8 children.

    1-based block numbers; -1 where there is none (a coarser neighbour, a root's parent,
    a leaf's children), ``-21`` for a face on the domain boundary.
    """
    lookup = {
        (int(lv), *map(int, ix)): n
        for n, (lv, ix) in enumerate(zip(tree.level, tree.index, strict=True))
    }
    gid = np.full((tree.n, 15), -1, np.int32)
    faces = [(-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1)]
    for n in range(tree.n):
        lev = int(tree.level[n])
        extent = base_blocks * 2 ** (lev - 1)
        for f, d in enumerate(faces):
            nb = tree.index[n] + d
            if np.any(nb < 0) or np.any(nb >= extent):
                gid[n, f] = _BOUNDARY_GID
            else:
                m = lookup.get((lev, *map(int, nb)))
                gid[n, f] = -1 if m is None else m + 1
    gid[:, 6] = np.where(tree.parent >= 0, tree.parent + 1, -1)
    gid[:, 7:] = np.where(tree.children >= 0, tree.children + 1, -1)
    return gid


def which_child(tree):
    which = np.full(tree.n, -1, np.int32)
    for n in np.flatnonzero(tree.node_type != 1):
        which[tree.children[n]] = np.arange(1, 9, dtype=np.int32)
    return which


def restrict(child_data, nxb):
    """Parent block from its 8 children (PARAMESH restriction: 2x2x2 volume averages)."""
    h = nxb // 2
    out = np.empty((nxb, nxb, nxb))
    for c, data in enumerate(child_data):
        cx, cy, cz = c & 1, (c >> 1) & 1, (c >> 2) & 1
        coarse = data.reshape(h, 2, h, 2, h, 2).mean(axis=(1, 3, 5))
        out[cz * h : (cz + 1) * h, cy * h : (cy + 1) * h, cx * h : (cx + 1) * h] = coarse
    return out
