"""Parts of each kind that are not D-CAF's, written as a user would write them (test only).

One module per part: a snapshot reader (:mod:`.npz_reader`), a gas time law
(:mod:`.time_law`), a birth model (:mod:`.birth_model`), an N-body integrator
(:mod:`.integrator`) and a figure (:mod:`.figure`). None of them is imported by the
packages; ``tests/foundation/test_extension_walks.py`` registers each under a
throw-away name and runs it end to end, as CONTRIBUTING.md ("Adding a part") says.
"""
