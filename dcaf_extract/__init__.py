"""D-CAF extraction: gas environments and stellar birth phase space from MHD snapshots.

Reads STARFORGE (GIZMO HDF5) and TORCH (FLASH HDF5 + AMUSE) outputs through
yt and turns a run's snapshot series into the parameter tables that
``dcaf_sim`` reads. Units everywhere: pc, Msun, km/s, Myr.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("dcaf")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
