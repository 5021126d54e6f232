"""Physical constants and the unit conventions of every D-CAF table.

Lengths are pc, masses Msun, velocities km/s, times Myr, specific energies
(km/s)^2. Arrays inside the package are plain ``numpy`` arrays in these units;
conversions happen once, at the edges (readers, writers, the AMUSE boundary).
"""

__all__ = ["G_PC_KMS2_PER_MSUN", "KMS_PER_PC_PER_MYR", "MYR_PER_PC_PER_KMS"]

#: Gravitational constant in pc (km/s)^2 / Msun (SPEC units section).
G_PC_KMS2_PER_MSUN = 4.30091e-3

#: One pc / (km/s) expressed in Myr.
MYR_PER_PC_PER_KMS = 0.9777922216807892

#: One pc / Myr expressed in km/s.
KMS_PER_PC_PER_MYR = 1.0 / MYR_PER_PC_PER_KMS
