"""Line drawings from mesh geometry, after Freestyle's select -> chain -> shade:
``types`` (the line-type table), ``sources`` (what selects lines: feature edges,
silhouettes, smooth and suggestive contours), ``settings`` (per-type colour and width),
``vector`` (visible polylines for SVG).  The ``lines`` pass kind
(:mod:`nprcli.passes.lines`) draws them.  See docs/styles.md and docs/architecture.md.
"""
