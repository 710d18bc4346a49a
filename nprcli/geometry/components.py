"""Connected components of an undirected graph given as edge lists.

Small graphs (the sample, CAD parts) are labelled in numpy, so a render that needs no
other part of scipy does not pay for importing ``scipy.sparse``; large ones
use scipy's breadth-first search.  Both number components alike: in order of their
lowest node.
"""

from __future__ import annotations

import numpy as np

SCIPY_FROM = 50_000          # edges; below this the numpy labelling is as fast as the import


def connected_components(n: int, a: np.ndarray, b: np.ndarray) -> tuple[int, np.ndarray]:
    """(number of components, label (n,) int) of the graph on nodes 0..n-1 with edges
    (a[i], b[i]); labels 0.. in order of each component's lowest node."""
    a = np.asarray(a, np.int64).reshape(-1)
    b = np.asarray(b, np.int64).reshape(-1)
    if len(a) >= SCIPY_FROM:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components as cc

        graph = coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(n, n))
        return cc(graph, directed=False)
    root = np.arange(n, dtype=np.int64)
    while True:
        # hook every node to the lowest root seen across its edges, then compress the paths
        low = np.minimum(root[a], root[b])
        new = root.copy()
        np.minimum.at(new, root[a], low)
        np.minimum.at(new, root[b], low)
        while True:
            nxt = new[new]
            if np.array_equal(nxt, new):
                break
            new = nxt
        if np.array_equal(new, root):
            break
        root = new
    uniq, labels = np.unique(root, return_inverse=True)
    return len(uniq), labels.reshape(-1)
