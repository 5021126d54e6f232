"""Bound pairs and hard binaries (dcaf_sim.measure.binaries) on stars whose pairs are known."""

import math

import numpy as np
import pytest

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN as G
from dcaf_sim.measure.binaries import AU_PER_PC, bound_pairs, cluster_binaries, thermal_energy


def _rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def _kepler_pair(m1, m2, a, e, true_anomaly, rng):
    """Relative orbit (a pc, e) at a true anomaly, randomly oriented, about the pair's centre."""
    mt, p = m1 + m2, a * (1 - e**2)
    r = p / (1 + e * math.cos(true_anomaly))
    dx = r * np.array([math.cos(true_anomaly), math.sin(true_anomaly), 0.0])
    dv = math.sqrt(G * mt / p) * np.array([-math.sin(true_anomaly), e + math.cos(true_anomaly), 0])
    rot = _rotation(rng)
    dx, dv = rot @ dx, rot @ dv
    return (np.array([m2 / mt * dx, -m1 / mt * dx]), np.array([m2 / mt * dv, -m1 / mt * dv]))


@pytest.fixture
def stars_with_known_pairs(rng):
    """Field stars, five binaries, a hierarchical triple and a hyperbolic flyby."""
    n_field = 300
    m = list(rng.uniform(0.2, 2.0, n_field))
    x = list(rng.uniform(-10, 10, size=(n_field, 3)))
    v = list(rng.normal(scale=2.0, size=(n_field, 3)))
    binaries = [  # (m1, m2, a pc, e)
        (1.0, 0.5, 1e-4, 0.0),
        (2.0, 2.0, 2e-5, 0.9),
        (0.3, 0.2, 3e-3, 0.5),
        (5.0, 1.0, 5e-4, 0.3),
        (0.8, 0.8, 1e-3, 0.7),
    ]
    truth = []
    for k, (m1, m2, a, e) in enumerate(binaries):
        dx, dv = _kepler_pair(m1, m2, a, e, rng.uniform(0, 2 * math.pi), rng)
        centre = np.array([30.0 + 5 * k, 0.0, 0.0])
        bulk = rng.normal(scale=2.0, size=3)
        truth.append((len(m), len(m) + 1, a, e))
        m += [m1, m2]
        x += list(centre + dx)
        v += list(bulk + dv)
    # triple: an inner pair (a = 5e-5 pc) and a third star bound to it at 0.01 pc
    dx, dv = _kepler_pair(1.0, 1.0, 5e-5, 0.2, 1.0, rng)
    inner = len(m)
    truth.append((inner, inner + 1, 5e-5, 0.2))
    centre = np.array([0.0, 40.0, 0.0])
    m += [1.0, 1.0, 0.5]
    x += [centre + dx[0], centre + dx[1], centre + np.array([0.01, 0.0, 0.0])]
    v_out = 0.5 * math.sqrt(G * 2.5 / 0.01)  # bound: below the escape speed sqrt(2) v_circ
    v += [dv[0], dv[1], np.array([0.0, v_out, 0.0])]
    # flyby: 1e-4 pc apart at five times their escape speed
    v_esc = math.sqrt(2 * G * 2.0 / 1e-4)
    m += [1.0, 1.0]
    x += [np.array([0.0, -40.0, 0.0]), np.array([1e-4, -40.0, 0.0])]
    v += [np.zeros(3), np.array([0.0, 5 * v_esc, 0.0])]
    return np.array(m), np.array(x), np.array(v), truth


def test_bound_pairs_are_the_constructed_ones(stars_with_known_pairs):
    m, x, v, truth = stars_with_known_pairs
    found = bound_pairs(m, x, v)
    got = {tuple(p) for p in found.pairs}
    assert got == {(i, j) for i, j, _, _ in truth}  # no field pair, no flyby, triple once
    by_pair = {tuple(p): (a, e) for p, a, e in zip(found.pairs, found.semi_major_axis,
                                                    found.eccentricity, strict=True)}  # fmt: skip
    for i, j, a, e in truth:
        assert by_pair[(i, j)][0] == pytest.approx(a, rel=1e-8)
        assert by_pair[(i, j)][1] == pytest.approx(e, abs=1e-7)
    assert np.all(np.diff(found.energy) >= 0)  # most bound first
    assert found.n_hard == 0 and math.isnan(found.kT)  # no kT given: nothing is hard


def test_hard_means_binding_energy_above_kT(stars_with_known_pairs):
    m, x, v, truth = stars_with_known_pairs
    kT = thermal_energy(m[:300], v[:300])
    assert kT == pytest.approx(np.mean(m[:300]) * 4.0, rel=0.15)  # <m v^2> / 3, sigma 2 km/s
    found = bound_pairs(m, x, v, kT=kT)
    binding = {tuple(p): -e for p, e in zip(found.pairs, found.energy, strict=True)}
    expect = {(i, j) for i, j, a, _ in truth if G * m[i] * m[j] / (2 * a) > kT}
    assert {tuple(p) for p in found.pairs[found.hard]} == expect
    assert 0 < len(expect) < len(truth)  # the set spans hard and soft pairs
    for pair in expect:
        assert binding[pair] > kT
    # a 1e-3 pc softening (ph4's potential) unbinds the pairs much tighter than it, whose
    # orbital speeds it no longer balances, and keeps the one wider than it (a = 3e-3 pc)
    softened = {tuple(p) for p in bound_pairs(m, x, v, softening=1e-3).pairs}
    assert softened == {(i, j) for i, j, a, _ in truth if a > 1e-3}


def test_cluster_binaries_summary(stars_with_known_pairs):
    m, x, v, truth = stars_with_known_pairs
    out = cluster_binaries(m, x, v, center=np.zeros(3), r_h=10.0)
    kT = thermal_energy(*(a[np.linalg.norm(x, axis=1) <= 10.0] for a in (m, v)))
    assert out["kT_end"] == pytest.approx(kT, rel=1e-12)
    assert out["bound_pairs"] == len(truth)
    hard = [a for i, j, a, _ in truth if G * m[i] * m[j] / (2 * a) > kT]
    assert out["hard_binaries"] == len(hard)
    assert out["hard_binary_a_min_au"] == pytest.approx(min(hard) * AU_PER_PC, rel=1e-8)
    none = cluster_binaries(m[:1], x[:1], v[:1], center=np.zeros(3), r_h=1.0)
    assert none["bound_pairs"] == 0 and math.isnan(none["hard_binary_a_min_au"])
