"""Which way is up: the side a mesh rests on, from its geometry (``camera.up = "auto"``).

Many files say nothing of their up axis (PLY, OBJ and OFF come both Y-up and Z-up), and
a scan or a part drawn lying on its side is the first thing a user notices.  An object
made to stand somewhere shows it: it rests on a base (Fu et al. 2008, "Upright
orientation of man-made objects": the supporting base, stability).  For each of the six
signed axes as up, this module measures on the mesh lowered onto a table:

- **rest**: the tipping angle -- how far the object can lean before its centre of mass
  leaves the supporting polygon (the convex hull of what touches the table).  Negative:
  it falls over.
- **flat**: how much of that polygon is flat contact -- faces facing the table within
  the contact slab (a part's base, a bust's cut, a plinth, soles).
- **open**: the length of open boundary in the contact slab against the polygon's
  perimeter (a scan whose bottom was cut away along the ground is open there).
- **foot**: the polygon's area against the object's footprint (its bounding box across
  the axis): a stance, not a point or a ridge.

and gives each a tier: 2 for a clear base (rests, with flat contact or an open cut), 1
for a stance (rests broadly), 0 otherwise, and a :func:`quality` (how surely it rests).
Across the three axis planes it measures mirror symmetry on a voxel grid of surface
samples, and for each up axis a front where the shape shows one (:func:`_fronts`: the
end a head sits toward, the way the feet point).  :func:`choose` keeps the prior (the
file format's convention, else +Y) where the object rests on it, unless another axis
rests :data:`SWITCH` times more surely; a strict convention (glTF's +Y) is never turned
upside down.  Everything is measured on the vertices and faces near each extreme and on
bounded samples, so a million faces cost a few tens of milliseconds; the result is
cached with the mesh.
"""

from __future__ import annotations

import numpy as np

from ..camera import NATURAL_FRONT

AXES = ("y", "z", "x", "-y", "-z", "-x")       # the order ties are broken in (after the prior)
SLAB = 0.02            # contact slab: this fraction of the extent along the axis above the lowest point
FLAT_COS = float(np.cos(np.radians(15.0)))     # a face at most 15 degrees from facing the table is contact
DIRECTIONS = 72        # the supporting polygon is sampled by its support function in this many directions
COM_FACES = 10_000     # the centre of mass is estimated over at most this many faces (evenly strided)
GRID = 24              # cells across the bounding box of the mirror-symmetry test
SAMPLES = 10_000       # points on the surface it bins (at least one a face)
SLAB_FACES = 4_000     # the flat contact is measured over at most this many faces of a slab
MIRROR = 0.9           # a mirror similarity this high is a symmetry plane ...
ASYMMETRIC = 0.8       # ... that rules out its normal as up only where another plane is below this
PANEL = 0.25           # a panel: this thin (of the largest extent) front to back ...
PANEL_WIDE = 0.5       # ... and at least this wide and tall: seen face on, it keeps the prior
REST_DEG = 2.0         # leaning this far (degrees) before tipping counts as resting
REST_CAP = 10.0        # ... and this far as resting surely (leaning further adds nothing)
TIER2_FLAT = 0.3       # flat contact covering this much of the supporting polygon is a base ...
TIER2_OPEN = 0.3       # ... or open boundary running this much of its perimeter (a cut scan)
TIER2_FOOT = 0.08      # ... under a polygon at least this fraction of the footprint
TIER1_FOOT = 0.15      # a stance: a polygon at least this fraction of the footprint
LEGS = 1.0             # a stance on legs (sparse contact, a broad polygon, slender just above it)
LEGS_FLAT = 0.15       # ... counts this much more: a table or a chair stands on its legs,
LEGS_FOOT = 0.25       # not on its flat top or back, though those rest as surely
LEGS_SLENDER = 0.3
SWITCH = 1.1           # a resting prior gives way to an axis resting this many times more surely
SECOND = 0.95          # weights of the common alternative to the prior, and of the other axes,
OTHER = 0.9            # where the prior does not rest
HEAD_END = 0.2         # a front by the head: the top this far (of the length) off centre,
HEAD_BULK = 0.2        # ... and this deep (not a chair's back)
FEET_AHEAD = 0.08      # a front by the feet: the base this far ahead of the surface's centre
STRICT_BASE = 0.03     # a strict convention gives way to a flat base holding this much of the surface


def _axis(name: str) -> tuple[int, float]:
    return "xyz".index(name[-1]), -1.0 if name.startswith("-") else 1.0


def evidence(vertices: np.ndarray, faces: np.ndarray, vertex_of: np.ndarray | None = None) -> dict:
    """{"axes": {axis: {rest, flat, open, foot, base, tier, slender}}, "mirror": {x, y, z},
    "front": {axis: [front axis, cue] or None}}: how the mesh rests with each signed axis
    up, how mirror-symmetric it is across the plane through its centre normal to each axis
    (1 = a mirror image), and where it faces with each axis up (:func:`_fronts`).

    ``vertices`` (V, 3) the welded topology vertices (centred: the normalised frame),
    ``faces`` (F, 3) indices of ``vertex_of`` entries (each a vertex index; None: of
    ``vertices`` directly) -- a MeshData's render faces and ``r_vertex``, so the topology
    faces are never gathered whole.
    """
    v = np.asarray(vertices, np.float64)
    faces = np.asarray(faces)
    if len(v) < 3 or len(faces) == 0:
        return {"axes": {a: _empty() for a in AXES}, "mirror": {"x": 0.0, "y": 0.0, "z": 0.0},
                "front": {a: None for a in AXES}, "extent": {"x": 0.0, "y": 0.0, "z": 0.0}}
    cols = np.ascontiguousarray(v.T)            # (3, V): each axis' coordinates in a row
    lo, hi = cols.min(axis=1), cols.max(axis=1)
    ext = hi - lo
    com, surface, mirror, occupied, samples = _mass(v, faces, vertex_of, lo, hi)
    # one byte per vertex, a bit per axis: in that axis' contact slab; one gather of them
    # over the faces finds the few faces near any extreme
    code = np.zeros(len(v), np.uint8)
    for bit, name in enumerate(AXES):
        k, sign = _axis(name)
        tol = SLAB * ext[k]
        near = cols[k] <= lo[k] + tol if sign > 0 else cols[k] >= hi[k] - tol
        code |= near.view(np.uint8) << np.uint8(bit)
    corner = code if vertex_of is None else code[vertex_of]
    fcode = corner[faces]                                    # (F, 3) uint8
    touching = np.flatnonzero(fcode[:, 0] | fcode[:, 1] | fcode[:, 2])
    fcode = fcode[touching]
    inslab = np.flatnonzero(code)
    slab_v, slab_code = v[inslab], code[inslab]
    theta = np.linspace(0.0, 2 * np.pi, DIRECTIONS, endpoint=False)
    dirs = np.stack([np.cos(theta), np.sin(theta)])          # (2, K)
    axes = {}
    for bit, name in enumerate(AXES):
        k, sign = _axis(name)
        b = np.uint8(bit)
        one = np.uint8(1)
        count = ((fcode[:, 0] >> b) & one) + ((fcode[:, 1] >> b) & one) + ((fcode[:, 2] >> b) & one)
        two = count >= 2
        f = faces[touching[two]]
        if vertex_of is not None:
            f = vertex_of[f]
        across = [j for j in range(3) if j != k]
        pts = slab_v[((slab_code >> b) & one).view(bool)][:, across]
        axes[name] = _measure(v, pts, (code >> b) & one, f, count[two] == 3, k, sign, lo, hi, ext, com,
                              surface, dirs)
        axes[name]["slender"] = _slender(occupied, k, sign)
    size = ext / max(float(ext.max()), 1e-300)
    return {"axes": axes, "mirror": mirror, "front": _fronts(samples, mirror, lo, hi),
            "extent": {c: round(float(size[j]), 4) for j, c in enumerate("xyz")}}


def _empty() -> dict:
    return {"rest": -90.0, "flat": 0.0, "open": 0.0, "foot": 0.0, "base": 0.0, "tier": 0}


def _mass(v, faces, vertex_of, lo, hi) -> tuple:
    """(centre, area, mirror, occupied, points): the area-weighted centre of the surface (a
    shell's centre of mass: open scans have no volume to weigh), the surface's area, the
    mirror similarity across each axis -- the share of the surface (binned on a coarse
    grid, blurred a cell) that its mirror image covers -- and that grid's cells the
    surface passes through, and the points spread over the surface that it binned.  Over an
    even stride of at most :data:`COM_FACES` faces (the area scaled back up)."""
    step = max(1, len(faces) // COM_FACES)
    f = np.asarray(faces[::step])
    if vertex_of is not None:
        f = vertex_of[f]
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    total = float(area.sum())
    if not total > 0:
        return v.mean(axis=0), 0.0, {"x": 0.0, "y": 0.0, "z": 0.0}, np.zeros((GRID,) * 3, bool), v
    com = ((a + b + c) * area[:, None]).sum(axis=0) / (3.0 * total)
    # points on the surface, as many on a face as its share of SAMPLES (at least one; a
    # fixed seed): a large face is covered whatever its triangulation's diagonals
    count = np.maximum(np.round(area * (SAMPLES / total)), 1).astype(np.int64)
    owner = np.repeat(np.arange(len(f)), count)
    r = np.random.default_rng(0).random((len(owner), 2))
    flip = r.sum(axis=1) > 1.0
    r[flip] = 1.0 - r[flip]
    pts = a[owner] + r[:, :1] * (b - a)[owner] + r[:, 1:] * (c - a)[owner]
    weight = (area / count)[owner]
    # the grid is centred on the bounding box (the mirror planes of a symmetric object)
    mid, half = (lo + hi) / 2.0, np.maximum((hi - lo) / 2.0, 1e-12)
    cell = np.clip(((pts - mid) / half + 1.0) * (GRID / 2.0), 0, GRID - 1).astype(np.int64)
    grid = np.bincount((cell[:, 0] * GRID + cell[:, 1]) * GRID + cell[:, 2], weights=weight,
                       minlength=GRID ** 3).reshape(GRID, GRID, GRID)
    occupied = grid > 0
    for k in range(3):                 # a box blur of one cell: tessellations need not be symmetric
        pad = np.pad(grid, [(1, 1) if j == k else (0, 0) for j in range(3)])
        grid = sum(np.take(pad, range(i, i + GRID), axis=k) for i in range(3))
    mirror = {"xyz"[k]: round(float(np.minimum(grid, np.flip(grid, axis=k)).sum() / grid.sum()), 3)
              for k in range(3)}
    return com, 0.5 * total * len(faces) / len(f), mirror, occupied, pts


def _fronts(pts: np.ndarray, mirror: dict, lo: np.ndarray, hi: np.ndarray) -> dict:
    """{up axis: [front axis, cue] or None}: where a mirror-symmetric object faces, from
    its shape, for each axis as up.  ``pts`` are points spread evenly over the surface.

    The front lies in the mirror plane (a figure, an animal, a chair are symmetric left
    to right).  Its sign is the end that holds the object's top -- a head raised at the
    end of a long body (``head``: the top quarter of the height sits at least
    :data:`HEAD_END` of the length off centre, and is no thin panel) -- or else the side
    its base reaches out to, beyond its mass -- toes, the seat of a chair (``feet``: the
    lowest tenth at least :data:`FEET_AHEAD` of the length ahead of the centre of the
    surface).  None where neither is clear.
    """
    out = {}
    ext = hi - lo
    for name in AXES:
        k, sign = _axis(name)
        h = pts[:, k] * sign
        top_cut = h.max() - 0.25 * ext[k]
        bottom_cut = h.min() + 0.1 * ext[k]
        top, bottom = h >= top_cut, h <= bottom_cut
        best = None
        for j in (j for j in range(3) if j != k):
            m = 3 - k - j                      # the mirror plane's normal: across the front axis
            if mirror["xyz"[m]] < MIRROR or not ext[j] > 0 or not top.any() or not bottom.any():
                continue
            length, mid = ext[j], (lo[j] + hi[j]) / 2.0
            head = (pts[top, j].mean() - mid) / length
            spread = (np.percentile(pts[top, j], 95) - np.percentile(pts[top, j], 5)) / length
            feet = (pts[bottom, j].mean() - pts[:, j].mean()) / length
            if abs(head) >= HEAD_END and spread >= HEAD_BULK:
                cue = (abs(head) / HEAD_END, head, "head")
            elif abs(feet) >= FEET_AHEAD:
                cue = (abs(feet) / FEET_AHEAD, feet, "feet")
            else:
                continue
            if best is None or cue[0] > best[0]:
                best = (cue[0], ("-" if cue[1] < 0 else "") + "xyz"[j], cue[2])
        out[name] = None if best is None else [best[1], best[2]]
    return out


def _slender(occupied: np.ndarray, k: int, sign: float) -> float:
    """How much of the footprint the object fills just above its base (the grid's layers
    at 8-17 % of the height), against all of it: small on legs, wheels and feet, large for
    a body lying on its side."""
    layers = np.moveaxis(occupied, k, 0)
    if sign < 0:
        layers = layers[::-1]
    footprint = int(layers.any(axis=0).sum())
    above = int(layers[2:4].any(axis=0).sum())
    return round(above / footprint, 3) if footprint else 1.0


def _outline(pts: np.ndarray) -> np.ndarray:
    """The points of ``pts`` (n, 2) outside the octagon of its extremes in eight
    directions (the only ones that can be on the convex hull; Akl and Toussaint's
    heuristic): a contact slab of thousands of points becomes its rim."""
    if len(pts) < 64:
        return pts
    t = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
    d = np.stack([np.cos(t), np.sin(t)])
    corners = pts[(pts @ d).argmax(axis=0)]              # counter-clockwise
    edge = np.roll(corners, -1, axis=0) - corners
    rel = pts[:, None, :] - corners[None, :, :]
    inside = (edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0] > 0).all(axis=1)
    return pts[~inside]


def _measure(v, pts, near, f, full, k, sign, lo, hi, ext, com, surface, dirs) -> dict:
    """The measures of one axis as up: ``pts`` (m, 2) the contact slab's vertices across
    the axis, ``near`` (V,) 1 for the vertices in the slab, ``f`` (n, 3) the faces
    (vertex indices) with two or more corners there, ``full`` (n,) those with all three."""
    low = lo[k] if sign > 0 else -hi[k]          # lowest height up the candidate axis
    if not ext[k] > 0:
        return _empty()
    across = [j for j in range(3) if j != k]
    pts = _outline(pts)
    c2 = com[across]
    com_height = float(com[k] * sign - low)
    # the supporting polygon, by its support function h(u) = max p.u over the contact points
    proj = pts @ dirs
    support = proj.max(axis=0)
    margin = float((support - c2 @ dirs).min())  # >0: the centre of mass projects inside
    rest = float(np.degrees(np.arctan2(margin, max(com_height, 1e-12))))
    poly = pts[proj.argmax(axis=0)]              # its vertices, counter-clockwise
    poly = poly[np.r_[True, np.any(poly[1:] != poly[:-1], axis=1)]]
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))
    perimeter = float(np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1).sum())
    footprint = float(ext[across[0]] * ext[across[1]])
    foot = area / footprint if footprint > 0 else 0.0
    # flat contact: faces in the slab looking down, at the table (an even stride of at most
    # SLAB_FACES of them, the area scaled back up)
    flat_area = 0.0
    idx = np.flatnonzero(full)
    if len(idx):
        step = max(1, len(idx) // SLAB_FACES)
        h = f[idx[::step]]
        a, b, c = v[h[:, 0]], v[h[:, 1]], v[h[:, 2]]
        cr = np.cross(b - a, c - a)
        norm = np.linalg.norm(cr, axis=1)
        flat_area = 0.5 * float(norm[-sign * cr[:, k] > FLAT_COS * norm].sum()) * len(idx) / len(h)
    flat = min(flat_area / area, 1.0) if area > 0 else 0.0
    rests = rest >= REST_DEG
    opened = 0.0
    if rests and foot >= TIER2_FOOT and flat < TIER2_FLAT and len(f):
        # (only where it can make a base) edges with both ends in the slab that one face alone uses
        e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        e = e[(near[e[:, 0]] & near[e[:, 1]]).view(bool)]
        e.sort(axis=1)
        key = e[:, 0].astype(np.int64) * (len(v) + 1) + e[:, 1]
        uniq, counts = np.unique(key, return_counts=True)
        once = uniq[counts == 1]
        if len(once) and perimeter > 0:
            i, j = once // (len(v) + 1), once % (len(v) + 1)
            opened = float(np.linalg.norm(v[i] - v[j], axis=1).sum()) / perimeter
    tier = 0
    if rests and foot >= TIER2_FOOT and (flat >= TIER2_FLAT or opened >= TIER2_OPEN):
        tier = 2
    elif rests and foot >= TIER1_FOOT:
        tier = 1
    base = flat_area / surface if surface > 0 else 0.0
    return {"rest": round(rest, 2), "flat": round(flat, 3), "open": round(opened, 3), "foot": round(foot, 3),
            "base": round(base, 4), "tier": tier}


def quality(e: dict) -> float:
    """How surely the object rests on a side: 0 where it tips over or touches in a point
    or a ridge; else its lean before tipping (up to :data:`REST_CAP`), the polygon against the
    footprint and the flat contact, summed (about 0.5 for a stance, 2.5 for a wide base)."""
    if not (e["rest"] >= REST_DEG and (e["foot"] >= TIER1_FOOT or (e["tier"] == 2 and e["foot"] >= TIER2_FOOT))):
        return 0.0
    return min(e["rest"], REST_CAP) / REST_CAP + min(e["foot"], 1.0) + 0.5 * e["flat"] + LEGS * _on_legs(e)


def _on_legs(e: dict) -> bool:
    return e["flat"] <= LEGS_FLAT and e["foot"] >= LEGS_FOOT and e.get("slender", 1.0) <= LEGS_SLENDER


def choose(evidence: dict, prior: str, strict: bool = False) -> tuple[str, str]:
    """(axis, why): the up axis from :func:`evidence` and the ``prior`` axis (the format's
    convention, else +Y); ``strict``: the convention is a specification (glTF).

    An axis normal to a mirror plane of the object is not its up (a chair, a car, a
    figure are symmetric left to right, and stand with that plane upright) where the object
    is clearly asymmetric across another plane (below :data:`ASYMMETRIC`: a box, symmetric
    every way, may stand on any side).  A panel -- thin front to back across the prior's
    natural front (a relief, a plaque, a sign: at most :data:`PANEL` of its size, at least
    :data:`PANEL_WIDE` wide and tall) -- keeps the prior, which shows it face on.  The
    prior is kept where it rests, unless another axis rests :data:`SWITCH` times more
    surely; where it does not rest, the axis that rests most surely wins, the common
    alternative (+Z for +Y, +Y for +Z) weighed at :data:`SECOND` and the others at
    :data:`OTHER`.  A strict prior is kept where it rests, never turned upside down, and
    gives way only to a quarter turn onto a flat base holding :data:`STRICT_BASE` of the
    surface, or onto any rest where the object is mirror-symmetric across an upright plane
    (a statue, an animal, a vehicle lying on its side): an assembly with no base of its own
    keeps its +Y.
    """
    axes, mirror = evidence["axes"], evidence["mirror"]
    planes = {k for k, m in mirror.items() if m >= MIRROR}
    if min(mirror.values()) >= ASYMMETRIC:
        planes = set()
    allowed = [a for a in AXES if a[-1] not in planes]
    size = evidence.get("extent")
    if size and _panel(size, prior):
        return prior, "it is a panel, seen face on"
    q = {a: quality(axes[a]) if a in allowed else 0.0 for a in AXES}
    second = {"y": "z", "z": "y"}.get(prior)
    if q[prior] > 0:
        best = max((a for a in AXES if a != prior), key=lambda a: q[a])
        if strict or q[best] <= SWITCH * q[prior]:
            return prior, _why_kept(axes[prior])
    else:
        weight = {a: 1.0 if a == prior else SECOND if a == second else OTHER for a in AXES}
        best = max(AXES, key=lambda a: q[a] * weight[a])
        if q[best] == 0.0:
            return prior, _why_kept(axes[prior])
        upright_plane = any(m >= MIRROR for k, m in mirror.items() if k != best[-1])
        if strict and (best[-1] == prior[-1] or not (axes[best]["base"] >= STRICT_BASE or upright_plane)):
            return prior, _why_kept(axes[prior])
    if prior not in allowed and quality(axes[prior]) > 0:
        return best, (f"it stands on {_base_words(axes[best])} with {_label(best)} up; {_label(prior)} is "
                      "normal to its plane of symmetry")
    return best, _why_moved(best, axes[best], prior, axes[prior], q[prior] > 0)


def _panel(size: dict, prior: str) -> bool:
    thin = NATURAL_FRONT[prior][-1]
    wide = [size[c] for c in "xyz" if c != thin]
    return size[thin] <= PANEL and min(wide) >= PANEL_WIDE


def _label(axis: str) -> str:
    return ("-" if axis.startswith("-") else "+") + axis[-1].upper()


def _base_words(e: dict) -> str:
    if e["tier"] == 2 and e["flat"] >= TIER2_FLAT:
        return "a flat base"
    if e["tier"] == 2:
        return "an open base, cut like a scan's"
    return "legs" if _on_legs(e) else "a broad stance"


def _why_kept(e: dict) -> str:
    if quality(e) > 0:
        return f"it stands on {_base_words(e)}"
    return "no side gives it a clear base"


def _why_moved(axis: str, e: dict, prior: str, p: dict, rests: bool) -> str:
    than = "far more surely than" if rests else "and tips over"
    return f"it stands on {_base_words(e)} with {_label(axis)} up, {than} with {_label(prior)} up"
