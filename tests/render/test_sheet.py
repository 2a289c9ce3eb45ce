"""Match sheets (vdanim.render.sheet): layout arithmetic and the drawn sheet."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.errors import InputError
from vdanim.render.sheet import render_match_sheet, sheet_layout
from vdanim.render.video import read_png, write_png


def test_layout_size_closed_form():
    lay = sheet_layout(5, 2, columns=2, panel_size=(100, 80), line_height=18, title=True,
                       margin=16, gap=24, pad=8)
    assert (lay.columns, lay.rows) == (2, 3)
    cw, ch = 2 * 100 + 8, 18 + 8 + 80 + 8 + 2 * 18
    assert lay.cell_size == (cw, ch)
    assert lay.size == (2 * 16 + 2 * cw + 24, 2 * 16 + (18 + 24) + 3 * ch + 2 * 24)
    assert lay.origin(3) == (16 + cw + 24, 16 + 18 + 24 + ch + 24)


def test_layout_with_three_panels_closed_form():
    lay = sheet_layout(4, 3, columns=2, panel_size=(100, 80), line_height=18, title=False,
                       margin=16, gap=24, pad=8, panels=3)
    cw, ch = 3 * 100 + 2 * 8, 18 + 8 + 80 + 8 + 3 * 18
    assert lay.cell_size == (cw, ch)
    assert lay.size == (2 * 16 + 2 * cw + 24, 2 * 16 + 2 * ch + 24)
    x, y = lay.origin(3)
    assert (x, y) == (16 + cw + 24, 16 + ch + 24)
    assert lay.panel_box(3, 0) == (x, y + 18 + 8, 100, 80)
    assert lay.panel_box(3, 2) == (x + 2 * (100 + 8), y + 18 + 8, 100, 80)
    assert lay.panel_box(3, 2)[0] + 100 == x + cw   # the last panel ends the cell


def test_sheet_with_overlays_and_captions(tmp_path):
    """Three panels a cell: sketch, render, overlay, each pasted into its own box; a cell
    without an overlay leaves its third panel blank; captions label the panels."""
    from vdanim.render.sheet import PANEL, text_line_height

    sketch = np.full((60, 80, 3), 30, np.uint8)
    render = np.full((60, 80, 3), 120, np.uint8)
    overlay = np.full((60, 80, 3), 210, np.uint8)
    entries = [(sketch, render, overlay, "key 1", ["camera 1.0 px"]),
               (sketch, render, "key 2", ["camera 2.0 px", "pose 3.0 px"])]
    out = render_match_sheet(entries, tmp_path / "s.png", panel_size=(80, 60),
                             captions=("sketch", "key model", "over the sketch"))
    lay = sheet_layout(2, 2, panel_size=(80, 60), line_height=text_line_height(14),
                       panels=3)
    assert out.shape == (lay.size[1], lay.size[0], 3)
    for i, expected in ((0, (30, 120, 210)), (1, (30, 120, None))):
        for k, v in enumerate(expected):
            x, y, w, h = lay.panel_box(i, k)
            centre = out[y + h // 2, x + w // 2]
            assert np.all(centre == (PANEL if v is None else v)), (i, k, centre)
            # the caption tab: some ink in the panel's top-left corner, none at its centre
            corner = out[y : y + 14, x : x + 40].astype(int)
            assert (np.abs(corner - corner[-1, -1]).sum(axis=2) > 100).sum() > 10, (i, k)
    with pytest.raises(InputError, match="4 captions for 3 panels"):
        render_match_sheet(entries, captions=("a", "b", "c", "d"))


def test_rendered_sheet_has_the_layout_size(tmp_path):
    rng = np.random.default_rng(0)
    sketch_path = write_png(tmp_path / "sketch.png",
                            rng.integers(0, 255, (90, 120, 3), dtype=np.uint8))
    render = np.full((60, 80, 3), 200, np.uint8)
    entries = [
        (sketch_path, render, "key 1", ["camera residual 1.2 px (projective)",
                                        "pose residual 2.8 px"]),
        (rng.integers(0, 255, (50, 50), dtype=np.uint8), render, "key 2", ["camera 0.9 px"]),
        (np.zeros((40, 80, 4), np.uint8), render, "key 3", []),
    ]
    out = render_match_sheet(entries, tmp_path / "sheet.png", panel_size=(160, 120),
                             title="Hugo — match sheet")
    line_height = _line_height()
    lay = sheet_layout(3, 2, panel_size=(160, 120), line_height=line_height, title=True)
    assert out.shape == (lay.size[1], lay.size[0], 3) and out.dtype == np.uint8
    np.testing.assert_array_equal(read_png(tmp_path / "sheet.png"), out)
    # the render is pasted into the right-hand panel of cell 0, scaled to fit (aspect kept)
    x, y = lay.origin(0)
    top = y + lay.line_height + lay.pad
    cx, cy = x + 160 + lay.pad + 80, top + 60
    assert np.all(out[cy, cx] == 200)
    # some ink was put down for the titles and text
    assert (out.sum(axis=2) < 300).sum() > 200


def _line_height():
    from vdanim.render.sheet import _font

    b = _font(14).getbbox("Hg")
    return int(b[3] - b[1]) + 6


def test_bad_sheet_input_is_rejected(tmp_path):
    img = np.zeros((10, 10, 3), np.uint8)
    with pytest.raises(InputError, match="at least one"):
        render_match_sheet([])
    with pytest.raises(InputError, match="entry 0"):
        render_match_sheet([(img, img)])
    with pytest.raises(InputError, match="entry 0 overlay must be"):
        render_match_sheet([(img, img, img.astype(float), "t", [])])
    with pytest.raises(InputError, match="list of strings"):
        render_match_sheet([(img, img, "t", "one string")])
    with pytest.raises(InputError, match="no such image"):
        render_match_sheet([(tmp_path / "nope.png", img, "t", [])])
    with pytest.raises(InputError, match="uint8"):
        render_match_sheet([(img.astype(float), img, "t", [])])
