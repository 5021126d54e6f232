"""The models every stage shares, pure numpy: the one family of radial profiles
(``profiles``: Plummer, Hernquist; docs/method.md section 2.1.2), the Plummer sphere's
functions (``plummer``), the two-phase gas model on a profile of the family
(``gasmodel``, section 1.4), the synthetic clouds, members of the family
(``clouds``), and the IMF and birth phase-space sampling (``sampling``, section 2.2).
dcaf_sim uses them too.

May import: ``dcaf_extract.constants`` only.
"""
