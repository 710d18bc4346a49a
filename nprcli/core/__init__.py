"""The render core: the engine (GL resources), targets, frames and the pass-kind contract.

``engine`` owns the GL resources, ``targets`` the render-target tables, ``frame`` what a
pass sees while a frame renders, ``passkind`` the contract every pass kind follows,
``outline`` the image-space outline any style may add.  See docs/architecture.md.
"""
