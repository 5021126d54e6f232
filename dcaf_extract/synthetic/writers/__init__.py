"""Writers of synthetic snapshots in each code's real on-disk layout.

``starforge``: GIZMO HDF5 (single and multi-file); ``torch``: FLASH plot/particle files.
Used by :mod:`dcaf_extract.synthetic`; each writes atomically (temporary file, then
``os.replace``).
"""

__all__ = []
