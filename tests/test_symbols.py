"""labkit.symbols: the notation, and the code names the numeric core uses without sympy."""

from labkit import _names, symbols


def test_the_cores_state_and_input_names_are_the_symbols_names_in_order():
    assert tuple(symbols.NOTATION[n][0] for n in _names.STATE_NAMES) == symbols.STATES
    assert tuple(symbols.NOTATION[n][0] for n in _names.INPUT_NAMES) == symbols.INPUTS


def test_every_state_and_input_has_a_row_in_the_notation_table():
    assert set(_names.STATE_NAMES + _names.INPUT_NAMES) <= set(symbols.NOTATION)
