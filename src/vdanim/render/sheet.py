"""Match sheets: each sketch beside the key model rendered through its recovered camera, and
the model over the sketch (the overlay an animator checks a match with), with the residuals
printed under them — the paper's Figure 6, made automatically.

A sheet is a grid of *cells*, ``columns`` per row. A cell is a title line, then ``panels``
images of ``panel_size`` pixels side by side (typically the sketch, the key model rendered
through the recovered camera, and the model over the sketch; each image scaled to fit its
panel, aspect kept, centred, with an optional small caption in its corner), then the cell's
text lines::

    ┌ margin ─────────────────────────────────────────────────────────┐
    │ sheet title (optional)                                          │
    │ ┌ cell ───────────────────────────────┐ gap ┌ cell ───────────┐ │
    │ │ title                               │     │ …               │ │
    │ │ [sketch] pad [render] pad [overlay] │     │                 │ │
    │ │ text line 1                         │     │                 │ │
    │ │ text line 2                         │     │                 │ │
    │ └─────────────────────────────────────┘     └─────────────────┘ │
    └─────────────────────────────────────────────────────────────────┘

:func:`sheet_layout` computes the geometry (pure arithmetic; :meth:`SheetLayout.panel_box`
is where each image goes); :func:`render_match_sheet` draws it with Pillow (DejaVu Sans where
installed, else Pillow's default font; :func:`text_line_height` is its line height).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vdanim.errors import InputError
from vdanim.render.video import read_png, write_png

__all__ = ["SheetLayout", "sheet_layout", "render_match_sheet", "text_line_height"]

#: sheet colours (0–255 RGB)
PAPER = (250, 249, 246)
PANEL = (236, 234, 228)
INK = (40, 38, 44)
FAINT = (110, 106, 116)


@dataclass(frozen=True)
class SheetLayout:
    """Geometry of a match sheet, pixels. ``size`` is (width, height) of the whole sheet;
    ``cell_size`` (w, h) of one cell; ``origin(i)`` the top-left of cell ``i``;
    ``panel_box(i, k)`` the box (x, y, w, h) of image ``k`` of cell ``i``."""

    columns: int
    rows: int
    panel_size: tuple[int, int]
    line_height: int
    text_lines: int
    margin: int
    gap: int
    pad: int
    header: int
    panels: int = 2

    @property
    def cell_size(self) -> tuple[int, int]:
        pw, ph = self.panel_size
        return self.panels * pw + (self.panels - 1) * self.pad, (
            self.line_height + self.pad + ph + self.pad + self.text_lines * self.line_height)

    @property
    def size(self) -> tuple[int, int]:
        cw, ch = self.cell_size
        w = 2 * self.margin + self.columns * cw + (self.columns - 1) * self.gap
        h = 2 * self.margin + self.header + self.rows * ch + (self.rows - 1) * self.gap
        return w, h

    def origin(self, i: int) -> tuple[int, int]:
        cw, ch = self.cell_size
        r, c = divmod(i, self.columns)
        return self.margin + c * (cw + self.gap), self.margin + self.header + r * (ch + self.gap)

    def panel_box(self, i: int, k: int) -> tuple[int, int, int, int]:
        """(x, y, w, h) of image ``k`` (0 = left) of cell ``i``."""
        x, y = self.origin(i)
        pw, ph = self.panel_size
        return x + k * (pw + self.pad), y + self.line_height + self.pad, pw, ph


def sheet_layout(
    n_entries: int,
    text_lines: int,
    *,
    columns: int | None = None,
    panel_size: tuple[int, int] = (320, 240),
    line_height: int = 18,
    title: bool = False,
    margin: int = 16,
    gap: int = 24,
    pad: int = 8,
    panels: int = 2,
) -> SheetLayout:
    """The :class:`SheetLayout` for ``n_entries`` cells with up to ``text_lines`` lines each
    and ``panels`` images side by side in each.

    ``columns`` defaults to ``min(n, 2)`` (a sheet that reads top to bottom, two keys a row).
    With ``title`` a header of ``line_height + gap`` pixels goes above the grid.
    """
    if n_entries < 1:
        raise InputError("a match sheet needs at least one entry")
    if int(panels) < 1:
        raise InputError(f"panels must be ≥ 1, got {panels}")
    if columns is None:
        columns = min(n_entries, 2)
    if columns < 1:
        raise InputError(f"columns must be ≥ 1, got {columns}")
    pw, ph = int(panel_size[0]), int(panel_size[1])
    if pw < 8 or ph < 8:
        raise InputError(f"panel_size must be at least 8×8 pixels, got {panel_size}")
    columns = min(columns, n_entries)
    rows = math.ceil(n_entries / columns)
    header = line_height + gap if title else 0
    return SheetLayout(columns, rows, (pw, ph), line_height, text_lines, margin, gap, pad, header,
                       int(panels))


def _font(size: int) -> Any:
    """DejaVu Sans when the system has it (it covers —, ×, σ, ° …), else Pillow's default
    font (Aileron, which draws those as boxes), else Pillow's fixed bitmap font."""
    from PIL import ImageFont

    try:
        return ImageFont.truetype("DejaVuSans.ttf", size)
    except OSError:
        pass
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError):  # Pillow without FreeType
        return ImageFont.load_default()


def text_line_height(font_size: int = 14) -> int:
    """Pixels per text line of a sheet drawn with ``font_size`` (the font's "Hg" height + 6)."""
    bbox = _font(font_size).getbbox("Hg")
    return int(bbox[3] - bbox[1]) + 6


def _as_image(name: str, value: object) -> np.ndarray:
    if isinstance(value, str | os.PathLike):
        return read_png(value)
    img = np.asarray(value)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or img.dtype != np.uint8:
        raise InputError(
            f"{name} must be an image path or a uint8 (H, W[, 3|4]) array, "
            f"got {img.dtype} {img.shape}"
        )
    return img[:, :, :3]


def _paste_fit(canvas: Any, img: np.ndarray, box: tuple[int, int, int, int]) -> None:
    """Scale ``img`` to fit ``box`` (x, y, w, h) keeping its aspect, centred, on the panel."""
    from PIL import Image, ImageDraw

    x, y, w, h = box
    ImageDraw.Draw(canvas).rectangle((x, y, x + w - 1, y + h - 1), fill=PANEL)
    ih, iw = img.shape[:2]
    s = min(w / iw, h / ih)
    tw, th = max(1, round(iw * s)), max(1, round(ih * s))
    im = Image.fromarray(np.ascontiguousarray(img)).resize((tw, th), Image.Resampling.LANCZOS)
    canvas.paste(im, (x + (w - tw) // 2, y + (h - th) // 2))


def render_match_sheet(
    entries: Sequence[tuple[Any, ...]],
    path: str | os.PathLike[str] | None = None,
    *,
    columns: int | None = None,
    panel_size: tuple[int, int] = (320, 240),
    title: str | None = None,
    font_size: int = 14,
    captions: Sequence[str] | None = None,
) -> np.ndarray:
    """Lay out sketches and their renders in a grid; returns the sheet (H, W, 3) uint8 and
    writes it as a PNG to ``path`` if given.

    ``entries``: a list of ``(sketch, render, title, lines)`` or ``(sketch, render, overlay,
    title, lines)``: ``sketch`` an image path or a uint8 array (H, W[, 3|4]); ``render`` a
    uint8 array, typically the key model through the recovered camera
    (``Renderer.render(V, F, camera)``); ``overlay`` (optional) the model over the sketch
    through that camera (``Renderer.render(..., background=sketch)``); ``title`` a str;
    ``lines`` a list of str (e.g. ``"camera residual 1.4 px"``, ``"pose residual 2.9 px"``).
    Every cell has as many panels as the longest entry (an entry without an overlay leaves
    its third panel empty). ``captions``: one short label per panel, drawn small in the
    panel's top-left corner (e.g. ``("sketch", "key model", "over the sketch")``).
    ``columns``, ``panel_size`` (w, h) pixels and ``title`` as in :func:`sheet_layout`; the
    sheet's size is ``sheet_layout(..., line_height=text_line_height(font_size),
    panels=...).size``.
    """
    from PIL import Image, ImageDraw

    entries = list(entries)
    checked = []
    for i, e in enumerate(entries):
        if not isinstance(e, Sequence) or isinstance(e, str) or len(e) not in (4, 5):
            raise InputError(
                f"entry {i} must be (sketch, render, title, lines) or (sketch, render, "
                f"overlay, title, lines), got {type(e).__name__}"
                + (f" of length {len(e)}" if isinstance(e, Sequence) else ""))
        *images, name, lines = e
        if isinstance(lines, str):
            raise InputError(f"entry {i}: lines must be a list of strings, not one string")
        labels = ("sketch", "render", "overlay")
        checked.append(([_as_image(f"entry {i} {labels[k]}", im) for k, im in
                         enumerate(images)], str(name), [str(s) for s in lines]))
    n_panels = max((len(c[0]) for c in checked), default=2)
    if captions is not None and len(captions) > n_panels:
        raise InputError(f"{len(captions)} captions for {n_panels} panels")
    font = _font(font_size)
    small = _font(max(8, font_size - 3))
    width = sheet_layout(len(checked), 0, columns=columns, panel_size=panel_size,
                         line_height=text_line_height(font_size), title=title is not None,
                         panels=n_panels).cell_size[0]
    checked = [(im, name, [w for line in lines for w in _wrap(line, font, width)])
               for im, name, lines in checked]
    layout = sheet_layout(
        len(checked), max((len(c[2]) for c in checked), default=0), columns=columns,
        panel_size=panel_size, line_height=text_line_height(font_size),
        title=title is not None, panels=n_panels,
    )
    canvas = Image.new("RGB", layout.size, PAPER)
    draw = ImageDraw.Draw(canvas)
    if title is not None:
        draw.text((layout.margin, layout.margin), title, fill=INK, font=font)
    for i, (images, name, lines) in enumerate(checked):
        x, y = layout.origin(i)
        draw.text((x, y), name, fill=INK, font=font)
        for k in range(n_panels):
            box = layout.panel_box(i, k)
            if k < len(images):
                _paste_fit(canvas, images[k], box)
            else:
                draw.rectangle((box[0], box[1], box[0] + box[2] - 1, box[1] + box[3] - 1),
                               fill=PANEL)
            if captions is not None and k < len(captions) and captions[k]:
                _caption(draw, box, captions[k], small)
        ty = layout.panel_box(i, 0)[1] + layout.panel_size[1] + layout.pad
        for k, line in enumerate(lines):
            draw.text((x, ty + k * layout.line_height), line, fill=FAINT if k else INK,
                      font=font)
    out = np.asarray(canvas)
    if path is not None:
        write_png(Path(path), out)
    return out


def _wrap(line: str, font: Any, width: int) -> list[str]:
    """``line`` broken at spaces into lines no wider than ``width`` pixels in ``font``
    (continuation lines indented; a word longer than the width stays whole)."""
    words, out, cur = line.split(" "), [], ""
    for w in words:
        trial = w if not cur else f"{cur} {w}"
        if cur and font.getlength(trial) > width:
            out.append(cur)
            cur = "    " + w
        else:
            cur = trial
    out.append(cur)
    return out


def _caption(draw: Any, box: tuple[int, int, int, int], text: str, font: Any) -> None:
    """A small label on a paper-coloured tab in the top-left corner of a panel."""
    x, y = box[0], box[1]
    l, t, r, b = draw.textbbox((x + 4, y + 3), text, font=font)
    draw.rectangle((x, y, r + 4, b + 3), fill=PAPER)
    draw.text((x + 4, y + 3), text, fill=FAINT, font=font)
