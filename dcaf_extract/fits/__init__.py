"""The fits of the series, pure numpy (docs/method.md sections 1.3-1.5, 1.9): the gas
Plummer fits and the two-phase model (``gasfit``), the birth phase space (``births``),
and what the data support of each number (``quality``).

May import: ``models``, ``constants``.
"""
