"""The per-snapshot analysis, pure numpy (docs/method.md sections 1.1-1.2, 1.5.3): the
analysis centre and region (``region``), radial bins (``radial_bins``), equal-volume
shells (``shells``), retention (``retention``), one snapshot's gas and star work
(``per_snapshot``; ``gas_sweep`` and ``center_sweep`` on a snapshot read in chunks),
the ambient medium about the cloud (``ambient``) and the stars between snapshots
(``sink_history``).

May import: ``models``, ``fits``, ``bootstrap.resampling``, ``formats`` (what a format
declares), ``constants``.
"""
