"""Offscreen rendering: frames, videos and match sheets.

- :class:`Renderer` — toon or plain frames of a mesh through a camera ``P`` (3, 4), with the
  skeleton, lattice and sketch overlays; OpenGL through EGL (GPU, or Mesa's llvmpipe on CPU).
- :func:`write_png`, :func:`write_video` (MP4 H.264 or GIF, by extension) — atomic writes.
- :func:`render_match_sheet` — sketches beside their key models with residuals (paper Fig. 6).
- :mod:`vdanim.render.camera_gl` — the P → OpenGL clip-matrix conversion (derivation inside
  and in ``docs/rendering.md``).
"""

from vdanim.render.gl import RenderBackendError
from vdanim.render.renderer import PALETTE, STYLES, Renderer

__all__ = ["Renderer", "RenderBackendError", "PALETTE", "STYLES"]
