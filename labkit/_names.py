"""Code names of the linear model's states and inputs, defined once (no sympy needed).

The names are those of :mod:`labkit.symbols` (``tests/test_symbols.py`` holds the two to being
the same), so that the numeric core, the checks, the plots and the widgets name a state the way
a student types it: ``x = [vyc, Ozc, dGamma, Gamma]``, ``u = [delta_f, delta_t, DeltaM]``.
"""

#: the state x of the linear model, in order
STATE_NAMES: tuple[str, ...] = ("vyc", "Ozc", "dGamma", "Gamma")
#: the input u of the linear model, in order
INPUT_NAMES: tuple[str, ...] = ("delta_f", "delta_t", "DeltaM")
