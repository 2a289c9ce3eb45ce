"""The outline the silhouette fit followed, drawn for the match sheet (issue 14): the edge of
the drawn figure (the segmented sketch, or its mask file) as a line of its own colour over a
panel, and the IoU as a text line.

On the sheet's "over the sketch" panel the model's outline is red
(``vdanim.project.output.SHEET_OUTLINE``) and the marks green; the figure's edge is blue
(:data:`FIGURE_EDGE`), so the three read apart. Typical use, with ``fit`` a
:class:`vdanim.silhouette.SilhouetteFit` of sketch ``w × h`` and ``over`` its panel
(``rw × rh``, the same view scaled)::

    over = draw_figure_edge(over, fit.figure.mask)
    lines.append(silhouette_line(fit.iou, fit.iou_before, fit.mean_residual))
    # → "silhouette: IoU 0.95 (was 0.71), 0.8 px"

The edge is traced at level ½ between pixel centres (``skimage.measure.find_contours``), so it
runs where the figure's pixels meet the paper's; a sketch pixel ``[row, col]`` is centred at
``(col + ½, row + ½)`` and lands at that point × ``scale`` in the panel.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from vdanim.errors import InputError, as_number

__all__ = ["FIGURE_EDGE", "figure_edges", "draw_figure_edge", "silhouette_line"]

#: the drawn figure's edge on the sheet (RGB 0–255): a clear blue
FIGURE_EDGE = (30, 100, 220)


def figure_edges(mask: np.ndarray, scale: float = 1.0) -> list[np.ndarray]:
    """The edge of ``mask`` (H, W) bool: closed polylines (K, 2) in pixels × ``scale``
    (x right, y down), longest first."""
    m = np.asarray(mask)
    if m.dtype != bool or m.ndim != 2:
        raise InputError(f"mask must be an (H, W) bool array, got {m.dtype} {m.shape}")
    # scikit-image loads ~0.5 s: a render module imported by every command defers it to here
    from skimage import measure

    padded = np.pad(m, 1).astype(np.float32)     # a figure touching the border still closes
    parts = measure.find_contours(padded, 0.5)
    # (row, col) of the padded array → pixels: x = col - 1 + ½
    out = [(c[:, ::-1] - 0.5) * float(scale) for c in parts if len(c) >= 3]
    return sorted(out, key=len, reverse=True)


def draw_figure_edge(image: np.ndarray, mask: np.ndarray, *, scale: float | None = None,
                     color: tuple[int, int, int] = FIGURE_EDGE, width: int = 2) -> np.ndarray:
    """``image`` (h, w, 3) uint8 with the edge of the drawn figure ``mask`` (H, W) bool drawn
    over it as a ``width``-pixel line of ``color``; returns a new array. scale: panel pixels
    per sketch pixel (default ``w / W``: the image is the sketch's view scaled, as the sheet's
    panels are)."""
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] not in (3, 4):
        raise InputError(f"image must be an (h, w, 3) uint8 array, got {img.dtype} "
                         f"{img.shape}")
    m = np.asarray(mask)
    if m.ndim != 2:
        raise InputError(f"mask must be an (H, W) bool array, got {m.dtype} {m.shape}")
    k = img.shape[1] / m.shape[1] if scale is None else as_number("scale", scale,
                                                                  positive=True)
    if len(color) != 3:
        raise InputError(f"color must be (r, g, b) 0–255, got {color!r}")
    w = max(1, int(width))
    canvas = Image.fromarray(np.ascontiguousarray(img[:, :, :3]))
    draw = ImageDraw.Draw(canvas)
    rgb = tuple(int(c) for c in color)
    for line in figure_edges(m, k):
        draw.line([tuple(p) for p in line], fill=rgb, width=w, joint="curve")
    return np.asarray(canvas)


def silhouette_line(iou: float, iou_before: float | None = None,
                    residual: float | None = None) -> str:
    """The sheet's text line for a silhouette fit, e.g. ``"silhouette: IoU 0.95 (was 0.71),
    0.8 px"`` (the IoU of the model's projected mask with the drawn figure after the fit,
    before it, and the mean residual of the matched contour points; ASCII, for any font)."""
    text = f"silhouette: IoU {float(iou):.2f}"
    if iou_before is not None:
        text += f" (was {float(iou_before):.2f})"
    if residual is not None:
        text += f", {float(residual):.1f} px"
    return text
