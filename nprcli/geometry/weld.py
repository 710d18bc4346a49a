"""Merging vertices by position (quantised): the one welder of npr."""

from __future__ import annotations

import numpy as np


def unique_rows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(index of the first of each distinct row, inverse) for an integer array (N, k).

    A lexsort and a diff: several times faster than ``np.unique(axis=0)`` on millions
    of rows.  Distinct rows are numbered in sorted order.
    """
    a = np.asarray(a)
    if a.ndim == 1:
        a = a[:, None]
    order = np.lexsort(a.T[::-1])
    sa = a[order]
    new = np.ones(len(a), bool)
    if len(a) > 1:
        new[1:] = np.any(sa[1:] != sa[:-1], axis=1)
    ids = np.cumsum(new) - 1
    inverse = np.empty(len(a), np.int64)
    inverse[order] = ids
    return order[new], inverse


def weld(vertices: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than ``tol`` (by quantisation); returns (unique, inverse)."""
    q = np.round(vertices / tol).astype(np.int64)
    q -= q.min(axis=0)
    span = q.max(axis=0) + 1
    if np.prod(span.astype(np.float64)) < 2.0**62:   # one int64 key per vertex: a 1-D unique
        key = (q[:, 0] * span[1] + q[:, 1]) * span[2] + q[:, 2]
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    elif float(span[0]) * float(span[1]) < 2.0**62:    # two keys: the same order as three, a third less sorting
        first, inverse = unique_rows(np.column_stack([q[:, 0] * span[1] + q[:, 1], q[:, 2]]))
    else:
        first, inverse = unique_rows(q)
    return np.take(vertices, first, axis=0), inverse.reshape(-1)
