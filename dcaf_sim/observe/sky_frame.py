"""The observer's frame: sky directions, the run axes on the sky, proper motions in km/s.

Pure numpy. Directions are ICRS Cartesian unit vectors; angles in deg; a run
seen along axis ``los`` has axes ``(los + 1) % 3`` and ``(los + 2) % 3`` to the
east and the north (a right-handed frame, docs/method.md section 2.6).
"""

import numpy as np

__all__ = ["KMS_PER_MASYR_KPC", "sky_basis", "sky_axes", "check_stars"]

#: 1 au/yr in km/s: v_t [km/s] = KMS_PER_MASYR_KPC * mu [mas/yr] * d [kpc].
KMS_PER_MASYR_KPC = 4.740470463533348


def sky_basis(ra_deg, dec_deg):
    """Unit vectors (radial, east, north) of a direction, in ICRS Cartesian."""
    a, d = np.radians(ra_deg), np.radians(dec_deg)
    radial = np.stack([np.cos(d) * np.cos(a), np.cos(d) * np.sin(a), np.sin(d)], axis=-1)
    east = np.stack([-np.sin(a), np.cos(a), np.zeros_like(a)], axis=-1)
    north = np.stack([-np.sin(d) * np.cos(a), -np.sin(d) * np.sin(a), np.cos(d)], axis=-1)
    return radial, east, north


def sky_axes(los):
    """The run axes (east, north) on the sky of an observer along run axis ``los``."""
    return (los + 1) % 3, (los + 2) % 3


def check_stars(position, velocity, g_abs):
    """Positions (n, 3) pc, velocities (n, 3) km/s and absolute G (n,) as float arrays.

    ValueError naming the array whose shape is wrong, or non-finite phase space.
    """
    position = np.asarray(position, dtype=float)
    velocity = np.asarray(velocity, dtype=float)
    if position.ndim != 2 or position.shape[1] != 3:
        raise ValueError(f"position must have shape (n, 3), got {position.shape}")
    if velocity.shape != position.shape:
        raise ValueError(f"velocity must have shape {position.shape}, got {velocity.shape}")
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(velocity))):
        raise ValueError("positions and velocities must be finite")
    g_abs = np.asarray(g_abs, dtype=float)
    if g_abs.shape != (len(position),):
        raise ValueError(f"g_abs must have shape ({len(position)},), got {g_abs.shape}")
    return position, velocity, g_abs
