"""The models every stage shares, pure numpy: the Plummer sphere (``plummer``), the
two-phase gas model (``gasmodel``, docs/method.md section 1.4), the synthetic clouds'
profiles (``clouds``) and the IMF and birth phase-space sampling (``sampling``,
section 2.2). dcaf_sim uses them too.

May import: ``dcaf_extract.constants`` only.
"""
