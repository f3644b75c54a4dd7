"""Borrowed arrays (scara.core.borrow): the same memory, shape and strides as the arrays they
borrow, so that the compiled loop reads and writes its caller's arrays as before."""

from __future__ import annotations

import numpy as np
from numba import njit

from scara.core.borrow import borrowed


@njit
def _fill_row(S, r, value):
    """Write ``value`` into row r of a borrowed S and return the sum of a borrowed view."""
    B = borrowed(S)
    row = B[r]
    for i in range(row.size):
        row[i] = value + i
    return B[r].sum()


@njit
def _tuple(t):
    """Borrow a nested tuple of arrays and numbers, write through every array in it."""
    a, (b, x), n = borrowed(t)
    a[0] = x
    b[1, 0] = n
    return a.shape[0] + b.shape[0] * b.shape[1], x, n


@njit
def _column_sum(X):
    """A strided view: the second column of X, through a borrowed X."""
    col = borrowed(X)[:, 1]
    s = 0.0
    for i in range(col.size):
        s += col[i]
    return s, col.strides[0]


def test_a_borrowed_array_writes_into_its_owner() -> None:
    S = np.zeros((3, 4))
    total = _fill_row(S, 1, 10.0)
    np.testing.assert_array_equal(S[1], [10.0, 11.0, 12.0, 13.0])
    np.testing.assert_array_equal(S[[0, 2]], 0.0)
    assert total == 46.0


def test_a_borrowed_tuple_keeps_its_numbers_and_nested_arrays() -> None:
    a, b = np.zeros(5), np.zeros((2, 3))
    size, x, n = _tuple((a, (b, 2.5), 7))
    assert (size, x, n) == (11, 2.5, 7)
    assert a[0] == 2.5 and b[1, 0] == 7.0
    assert np.count_nonzero(a) == 1 and np.count_nonzero(b) == 1


def test_a_borrowed_array_keeps_its_strides() -> None:
    X = np.arange(12.0).reshape(4, 3)
    s, stride = _column_sum(X)
    assert s == X[:, 1].sum()  # 1 + 4 + 7 + 10, exact
    assert stride == X.strides[0]
