"""What happens to the stars (sink particles) between snapshots, pure numpy
(docs/method.md section 1.5.3): mergers, the stellar mass that grows inside a radius,
and the mass budget of gas and stars over the series.

Sink particles of MHD codes merge: an ID disappears and a neighbour's mass jumps by
about the lost sink's mass. A record of the lost sink is then not a star of its own
(its mass lives on in the survivor), and the survivor's mass growth in that interval
is not accretion from the gas. :func:`find_mergers` tells the two apart from the star
records of consecutive snapshots; :func:`mass_growth_inside` counts the mass turned
into stars inside fixed radii with the mergers taken out.

Each snapshot's stars are a dict as :func:`dcaf_extract.analysis.per_snapshot.star_records`
returns it: ``id`` (n,), ``position`` (n, 3) pc about the snapshot's analysis centre,
``mass`` (n,) Msun. Times in Myr.
"""

from dataclasses import dataclass

import numpy as np

__all__ = [
    "MERGER_MASS_FRACTION",
    "CONSERVATION_TOLERANCE",
    "Disappearance",
    "find_mergers",
    "mass_growth_inside",
    "conservation",
]

#: A survivor's mass must grow by at least this fraction of a lost sink's mass (in the
#: interval the sink disappears) for the loss to count as a merger with it.
MERGER_MASS_FRACTION = 0.5
#: Relative change of gas + stellar mass from the first snapshot above which the
#: series is reported as not conserving mass.
CONSERVATION_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Disappearance:
    """A star present in one snapshot and missing from the next.

    Attributes
    ----------
    id : int
        The star that disappeared.
    snapshot : int
        Index of the first snapshot without it.
    merged_into : int
        ID of the star it merged with, -1 when no neighbour's mass grew enough (the star
        left the domain or was removed).
    mass : float
        Its mass in the last snapshot holding it, Msun.
    """

    id: int
    snapshot: int
    merged_into: int
    mass: float


def find_mergers(stars, *, mass_fraction=MERGER_MASS_FRACTION):
    """Every star that disappears between consecutive snapshots, and with whom it merged.

    A star missing from snapshot k merged with the star that (a) is present in both
    k - 1 and k, (b) grew by at least ``mass_fraction`` of the lost star's mass from
    k - 1 to k, and (c) was the nearest such star in k - 1. Several stars lost into one
    survivor in one interval are all assigned to it when its growth covers
    ``mass_fraction`` of their summed mass (nearest first).

    Parameters
    ----------
    stars : list of dict
        Each snapshot's star records, in time order.
    mass_fraction : float

    Returns
    -------
    list of Disappearance
    """
    out = []
    for k in range(1, len(stars)):
        prev, cur = stars[k - 1], stars[k]
        pid = np.asarray(prev["id"], dtype=np.int64)
        cid = np.asarray(cur["id"], dtype=np.int64)
        lost = np.flatnonzero(~np.isin(pid, cid))
        if not len(lost):
            continue
        # survivors: present in both, with their growth over the interval
        in_prev = {int(s): j for j, s in enumerate(pid)}
        survivors = [(int(s), in_prev[int(s)], j) for j, s in enumerate(cid) if int(s) in in_prev]
        growth = {
            sid: float(cur["mass"][jc]) - float(prev["mass"][jp]) for sid, jp, jc in survivors
        }
        budget = dict(growth)  # growth not yet given to a lost star
        ppos = np.asarray(prev["position"], dtype=float).reshape(-1, 3)
        for j in sorted(lost, key=lambda j: -float(prev["mass"][j])):
            m_lost = float(prev["mass"][j])
            best, best_d = -1, np.inf
            for sid, jp, _ in survivors:
                if budget[sid] < mass_fraction * m_lost:
                    continue
                d = float(np.linalg.norm(ppos[jp] - ppos[j]))
                if d < best_d:
                    best, best_d = sid, d
            if best >= 0:
                budget[best] -= m_lost
            out.append(Disappearance(int(pid[j]), k, best, m_lost))
    return out


def mass_growth_inside(stars, radii, disappearances=()):
    """Stellar mass gained inside each radius between consecutive snapshots, Msun.

    Row k (k >= 1) is the growth from snapshot k - 1 to k of the stars inside each radius
    at k (about snapshot k's centre): each star's mass at k minus its mass at k - 1 (0 for
    a star new at k), less the masses of the stars merged into it in that interval. A star
    that moves across a radius carries its mass with it; that is not growth. Row 0 is the
    mass of the stars inside each radius at the first snapshot.

    Parameters
    ----------
    stars : list of dict
        Each snapshot's star records, in time order.
    radii : (m,) float
        Radii about each snapshot's centre, pc.
    disappearances : iterable of Disappearance
        From :func:`find_mergers` (those with ``merged_into`` >= 0 are taken out).

    Returns
    -------
    (n, m) float
    """
    radii = np.asarray(radii, dtype=float)
    n = len(stars)
    out = np.zeros((n, len(radii)))
    merged = {}
    for d in disappearances:
        if d.merged_into >= 0:
            merged[(d.snapshot, d.merged_into)] = (
                merged.get((d.snapshot, d.merged_into), 0) + d.mass
            )
    prev_mass = {}
    for k, st in enumerate(stars):
        ids = np.asarray(st["id"], dtype=np.int64)
        mass = np.asarray(st["mass"], dtype=float)
        r = np.linalg.norm(np.asarray(st["position"], dtype=float).reshape(-1, 3), axis=1)
        before = np.array([prev_mass.get(int(s), 0.0) for s in ids]) if k else np.zeros(len(ids))
        gain = mass - before
        if k:
            gain -= np.array([merged.get((k, int(s)), 0.0) for s in ids])
        inside = r[:, None] < radii[None, :]
        out[k] = np.sum(np.where(inside, gain[:, None], 0.0), axis=0)
        prev_mass = {int(s): float(m) for s, m in zip(ids, mass, strict=True)}
    return out


def conservation(gas_mass, star_mass, *, tolerance=CONSERVATION_TOLERANCE):
    """Relative change of the total (gas + stellar) mass from the first snapshot, and the
    indices of the snapshots where it exceeds ``tolerance``.

    Parameters
    ----------
    gas_mass, star_mass : (n,) float
        All the gas and all the stars of each snapshot, Msun.

    Returns
    -------
    (change (n,) float, failing (k,) int)
    """
    total = np.asarray(gas_mass, dtype=float) + np.asarray(star_mass, dtype=float)
    change = total / total[0] - 1.0
    return change, np.flatnonzero(np.abs(change) > tolerance)
