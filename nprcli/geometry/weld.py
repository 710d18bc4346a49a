"""Merging vertices by position (quantised): the one welder of npr."""

from __future__ import annotations

import numpy as np


def unique_ints(key: np.ndarray, inverse_dtype=np.int64) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(key, return_index=True, return_inverse=True)[1:]`` for a 1-D array of
    non-negative integers: (index of the first of each distinct value, inverse), values
    numbered in sorted order.  ``inverse_dtype``: the inverse's integer type (np.uint32
    for render indices: made in it, not converted after).

    Where the values' range is at most a few times their count (group labels, vertex
    ids) they are counted over that range instead of sorted: linear instead of a sort,
    and the temporaries are the range's, not a sort's (permutation, sorted copy,
    flags, cumulative sums).  Other keys fall back to ``np.unique``.
    """
    key = np.asarray(key).reshape(-1)
    n = len(key)
    if n == 0 or int(key.min()) < 0 or int(key.max()) >= 4 * n + 1024:
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        return first, inverse.reshape(-1).astype(inverse_dtype, copy=False)
    span = int(key.max()) + 1
    present = np.zeros(span, bool)
    present[key] = True
    rank = np.cumsum(present, dtype=inverse_dtype)
    rank -= 1           # (unsigned: the values before the first present one wrap, never taken)
    inverse = rank[key]             # (np.take would copy int32 keys to int64 first)
    del rank
    first = np.full(span, n, np.int64)
    for s in range(0, n, 1 << 20):              # in chunks: no (n,) index array
        np.minimum.at(first, key[s:s + (1 << 20)], np.arange(s, min(s + (1 << 20), n), dtype=np.int64))
    return first[present], inverse


def key_order(key: np.ndarray, bound: int, ids: np.ndarray | None = None, id_range: int | None = None,
              dtype=np.int64) -> tuple[np.ndarray, np.ndarray]:
    """(order, the keys sorted) for int64 keys ``0 <= key < bound``, which it sorts in
    place: ``order`` lists the entries' ``ids`` (ascending; default 0..len-1, all below
    ``id_range``) as a stable argsort of the keys would, as ``dtype``.

    Where ``bound * id_range`` fits an int64, each key and its id are packed into one
    value and sorted in place: the stable argsort's order, without its int64 permutation
    beside the keys (half-edges of a few million faces fit); else the argsort."""
    n = len(key)
    if id_range is None:
        id_range = n if ids is None or n == 0 else int(ids[-1]) + 1
    r = max(id_range, 1)
    step = 1 << 18
    if bound * r < 2**63:
        key *= r
        for s in range(0, n, step):
            key[s:s + step] += ids[s:s + step] if ids is not None else np.arange(s, min(s + step, n))
        key.sort()
        order = np.empty(n, dtype)
        c = None
        for s in range(0, n, step):                # unpacked in chunks, the keys in place
            c = key[s:s + step]
            order[s:s + step] = c % r
            np.floor_divide(c, r, out=c)
        del c                                      # (a view: it would keep the keys alive)
        return order, key
    perm = np.argsort(key, kind="stable")
    key.sort()                                     # = key[perm], in place
    order = perm if ids is None else ids[perm]
    return order.astype(dtype, copy=False), key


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
        first, inverse = unique_ints(key)           # counted where the grid is coarse
    elif float(span[0]) * float(span[1]) < 2.0**62:    # two keys: the same order as three, a third less sorting
        first, inverse = unique_rows(np.column_stack([q[:, 0] * span[1] + q[:, 1], q[:, 2]]))
    else:
        first, inverse = unique_rows(q)
    return np.take(vertices, first, axis=0), inverse.reshape(-1)
