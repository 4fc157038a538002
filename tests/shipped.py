"""The check that a shipped coefficient table is not stale."""

import numpy as np

CONTACT_TO_FAR = 2.0 + np.geomspace(1e-7, 200.0, 400)
"""Centre distances (units a) from a gap of 1e-7 a, below every table's closed-form tail, to 202 a."""


def assert_table_current(table_file, fresh: dict, evaluate, s=CONTACT_TO_FAR) -> None:
    """The table in ``table_file`` has ``fresh``'s keys, integer entries and shapes, and gives the same
    functions ``evaluate(s, tables=...)`` at the centre distances ``s`` to 1e-12 of (|f| + 1).

    Not bit for bit: fitted coefficients move in their last bits with the NumPy / SciPy build
    (up to 5.7e-15 on numpy 2.4.6, scipy 1.17.1)."""
    with np.load(table_file) as stored:
        shipped = dict(stored)
    fresh = {k: v for k, v in fresh.items() if not isinstance(v, str)}
    assert set(shipped) == set(fresh)
    for key, value in fresh.items():
        assert shipped[key].shape == np.shape(value), key
        if np.asarray(value).dtype.kind in "iu":
            assert np.array_equal(shipped[key], value), key
    want = np.asarray(evaluate(s, tables=fresh))
    got = np.asarray(evaluate(s, tables=shipped))
    assert np.all(np.abs(got - want) <= 1e-12 * (np.abs(want) + 1.0))
