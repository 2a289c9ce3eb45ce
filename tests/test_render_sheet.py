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
    with pytest.raises(InputError, match="list of strings"):
        render_match_sheet([(img, img, "t", "one string")])
    with pytest.raises(InputError, match="no such image"):
        render_match_sheet([(tmp_path / "nope.png", img, "t", [])])
    with pytest.raises(InputError, match="uint8"):
        render_match_sheet([(img.astype(float), img, "t", [])])
