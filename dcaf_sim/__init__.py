"""D-CAF simulation: N-body runs of clusters forming in an evolving gas background.

Stars form gradually inside a time-dependent Plummer background coupled by
AMUSE's Bridge to a collisional N-body code (ph4 by default, PeTar where
installed). AMUSE is imported only by the modules that talk to it.
"""

from dcaf_extract import __version__

__all__ = ["__version__"]
