"""Column extremes of long logs (scara.core.columns) equal NumPy's axis-0 reductions."""

from __future__ import annotations

import numpy as np

from scara.core.columns import column_abs_max


def test_column_extremes_equal_numpy_with_and_without_nan(rng) -> None:
    X = rng.normal(size=(60001, 4))
    np.testing.assert_array_equal(column_abs_max(X), np.abs(X).max(axis=0))
    X[123, 2] = np.nan  # a NaN makes its column's maximum NaN, as NumPy's
    np.testing.assert_array_equal(column_abs_max(X), np.abs(X).max(axis=0))
    got = column_abs_max(X)
    assert np.isnan(got[2]) and np.isfinite(got[[0, 1, 3]]).all()
