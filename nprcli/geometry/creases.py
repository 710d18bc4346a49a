"""Which sharp edges are creases: the surface's real edges, not the noise of a scan.

An edge whose faces meet at more than the crease angle is a *candidate*.  Candidates are
joined into *chains* -- at a shared vertex a chain goes on into the candidate edge that
continues its direction (turning by at most ``MAX_TURN`` degrees) and folds the same way
(ridge into ridge, valley into valley).  A chain is a crease when it is long (at least
``min_length`` of the model's bounding radius: the mesh is normalised to the unit sphere)
or sharp (its length-weighted mean angle at least ``sharp_angle``: a CAD edge is a crease
however short).  Scan noise gives short, zig-zagging, shallow candidates: none survive.

The line sources (``creases``) and the render normals (``render.crease_angle``) both
decide this way; docs/styles.md tells the defaults.
"""

from __future__ import annotations

import numpy as np

#: a chain continues into an edge whose direction turns by at most this (degrees)
MAX_TURN = 40.0
#: default shortest crease chain, as a fraction of the model's bounding radius
MIN_LENGTH = 0.08
#: default mean angle (degrees) from which a chain is a crease whatever its length
SHARP_ANGLE = 70.0


def crease_chains(vertices: np.ndarray, edges: np.ndarray, dihedral: np.ndarray,
                  min_length: float = MIN_LENGTH, sharp_angle: float = SHARP_ANGLE,
                  max_turn: float = MAX_TURN) -> np.ndarray:
    """Which of the candidate ``edges`` (K,2) vertex indices, with signed angles
    ``dihedral`` (K,) degrees (+ ridge, - valley), are creases (K,) bool.  ``min_length``
    <= 0 keeps every candidate."""
    edges = np.asarray(edges, np.int64).reshape(-1, 2)
    dihedral = np.asarray(dihedral, np.float64).reshape(-1)
    k = len(edges)
    keep = np.zeros(k, bool)
    if k == 0:
        return keep
    if min_length <= 0:
        keep[:] = True
        return keep
    v = np.asarray(vertices, np.float64)
    d = v[edges[:, 1]] - v[edges[:, 0]]
    length = np.sqrt(np.einsum("ij,ij->i", d, d))
    d = d / np.maximum(length, 1e-30)[:, None]
    sign = np.where(dihedral >= 0, 1, -1)
    # edge ends: (edge, vertex, direction leaving the vertex along the edge)
    inc_e = np.concatenate([np.arange(k), np.arange(k)])
    inc_v = np.concatenate([edges[:, 0], edges[:, 1]])
    inc_d = np.concatenate([d, -d])
    order = np.lexsort((inc_e, inc_v))
    inc_e, inc_v, inc_d = inc_e[order], inc_v[order], inc_d[order]
    starts = np.flatnonzero(np.r_[True, inc_v[1:] != inc_v[:-1]])
    degree = np.diff(np.r_[starts, len(inc_v)])
    cos_lim = -np.cos(np.radians(max_turn))          # leaving directions nearly opposite
    rows, cols = [], []
    for deg in np.unique(degree[degree >= 2]):
        s = starts[degree == deg]
        for a in range(deg):
            for b in range(a + 1, deg):
                ea, eb = inc_e[s + a], inc_e[s + b]
                ok = (np.einsum("ij,ij->i", inc_d[s + a], inc_d[s + b]) <= cos_lim) & (sign[ea] == sign[eb])
                rows.append(ea[ok])
                cols.append(eb[ok])
    from .components import connected_components

    r = np.concatenate(rows) if rows else np.zeros(0, np.int64)
    c = np.concatenate(cols) if cols else np.zeros(0, np.int64)
    n_chains, chain = connected_components(k, r, c)
    total = np.bincount(chain, weights=length, minlength=n_chains)
    mean_angle = np.bincount(chain, weights=np.abs(dihedral) * length, minlength=n_chains) / np.maximum(total, 1e-30)
    return ((total >= min_length) | (mean_angle >= sharp_angle))[chain]
