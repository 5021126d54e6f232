"""A minimal snapshot series for the pipeline tests, independent of the format readers.

Snapshots are ``.npz`` files (one per time) holding a homologously rescaled
Plummer gas and stars born at a constant rate with the phase space of docs/method.md section 2.2;
:class:`NpzSeries` offers the ``SnapshotSeries`` interface the pipeline uses.
"""

from pathlib import Path

import numpy as np

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN, MYR_PER_PC_PER_KMS
from dcaf_extract.models import plummer, sampling
from dcaf_extract.snapshot import GasData, Snapshot, StarData

CENTER = np.array([10.0, 10.0, 10.0])


def write_npz_series(
    directory, gas, times, *, n_gas, n_stars, eta_r, eta_sigma, kappa_sigma, m_star, seed
):
    """Write snapshots at ``times`` (Myr, simulation clock; gas.t0 must be one of them)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    unit = plummer.sample_positions(n_gas, 1.0, rng)
    r_star = eta_r * gas.R_pl0
    sigma0 = eta_sigma * np.sqrt(G_PC_KMS2_PER_MSUN * gas.M0 / gas.R_pl0)
    pos_b = sampling.sample_birth_positions(n_stars, r_star, rng)
    vel_b = sampling.sample_birth_velocities(pos_b, sigma0, r_star, kappa_sigma, rng)
    t_b = np.sort(rng.uniform(gas.t0, gas.t_ge, n_stars))
    t_b[0] = gas.t0
    mass_b = np.full(n_stars, m_star / n_stars)
    first = np.searchsorted(times, t_b - 1e-12)  # first snapshot at or after birth
    for k, t in enumerate(times):
        a = float(gas.scale_radius(t))
        x = unit * a
        r = np.linalg.norm(x, axis=1)
        mpl = float(gas.mass(t))
        born = first <= k
        dt = (t - times[first[born]]) / MYR_PER_PC_PER_KMS  # Myr -> pc/(km/s)
        np.savez(
            directory / f"snap_{k:03d}.npz",
            time=t,
            gas_pos=x + CENTER,
            gas_mass=np.full(n_gas, mpl / n_gas),
            gas_dens=plummer.density(r, mpl, a),
            gas_pot=plummer.potential(r, mpl, a) - 1.5,
            star_id=np.nonzero(born)[0].astype(np.int64) + 1000,
            star_pos=pos_b[born] + vel_b[born] * dt[:, None] + CENTER,
            star_vel=vel_b[born],
            star_mass=mass_b[born],
            star_ft=t_b[born],
        )
    return {
        "t_birth": t_b,
        "mass": mass_b,
        "position": pos_b,
        "velocity": vel_b,
        "R_pl_star": r_star,
        "sigma0": sigma0,
    }


class NpzSeries:
    """The parts of ``SnapshotSeries`` the pipeline uses, over :func:`write_npz_series` files."""

    code = "npz"

    def __init__(self, directory):
        self.paths = sorted(Path(directory).glob("snap_*.npz"))
        self.times_myr = np.array([float(np.load(p)["time"]) for p in self.paths])
        n_star = [len(np.load(p)["star_id"]) for p in self.paths]
        self.t0_index = int(np.nonzero(np.array(n_star) > 0)[0][0])
        self.t0_myr = float(self.times_myr[self.t0_index])
        self.reads = 0

    def __len__(self):
        return len(self.paths)

    def __getitem__(self, i):
        self.reads += 1
        z = np.load(self.paths[i])
        gas = GasData(
            position=z["gas_pos"],
            mass=z["gas_mass"],
            density=z["gas_dens"],
            potential=z["gas_pot"],
        )
        stars = StarData(
            id=z["star_id"],
            position=z["star_pos"],
            velocity=z["star_vel"],
            mass=z["star_mass"],
            formation_time=z["star_ft"],
        )
        return Snapshot(
            path=self.paths[i],
            code=self.code,
            time=float(z["time"]),
            gas=gas,
            stars=stars,
            center=CENTER.copy(),
            meta={"prescribed": True},  # a planted model: gas + stars is not conserved
        )

    def file_info(self):
        return [
            {"path": p, "size": p.stat().st_size, "mtime": p.stat().st_mtime} for p in self.paths
        ]
