"""Offscreen rendering: frames, videos and match sheets.

- :class:`Renderer` — toon or plain frames of a mesh through a camera ``P`` (3, 4), with the
  skeleton, lattice and sketch overlays; OpenGL through EGL (the GPU, or Mesa's llvmpipe on
  the CPU). Raises :class:`RenderBackendError` saying what to install when OpenGL is missing.
- :func:`write_png`, :func:`write_video` (MP4 H.264 or GIF, by extension), :func:`read_video`,
  :func:`read_png` — atomic writes (:func:`vdanim.atomic.atomic_path`), with a progress
  bar on long renders.
- :func:`render_match_sheet` — each sketch, its key model through the recovered camera and the
  model over the sketch, with residuals (paper Fig. 6).
- :func:`draw_figure_edge`, :func:`silhouette_line` — the outline a silhouette fit followed
  (the drawn figure's edge, blue) over a sheet panel, and its IoU line.
- :mod:`vdanim.render.camera_gl` — the P → OpenGL clip-matrix conversion (derivation there
  and in ``docs/rendering.md``).

Typical use::

    from vdanim.render import Renderer, write_video
    with Renderer(1280, 720) as r:
        frames = (r.render(V_t, F, cam_t, style="toon") for V_t, cam_t in shots)
        write_video("shot.mp4", frames, fps=24, total=len(shots))
"""

from vdanim.render.gl import RenderBackendError
from vdanim.render.outline import FIGURE_EDGE, draw_figure_edge, silhouette_line
from vdanim.render.progress import ProgressBar
from vdanim.render.renderer import PALETTE, STYLES, Renderer
from vdanim.render.sheet import render_match_sheet, sheet_layout
from vdanim.render.video import read_png, read_video, write_png, write_video

__all__ = [
    "Renderer",
    "RenderBackendError",
    "PALETTE",
    "STYLES",
    "write_png",
    "write_video",
    "read_png",
    "read_video",
    "render_match_sheet",
    "sheet_layout",
    "ProgressBar",
    "draw_figure_edge",
    "silhouette_line",
    "FIGURE_EDGE",
]
