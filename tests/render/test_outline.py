"""The outline a silhouette fit followed, drawn for the match sheet (vdanim.render.outline):
the figure's edge lands where the mask's pixels meet the paper's, at the panel's scale."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.errors import InputError
from vdanim.render import FIGURE_EDGE, draw_figure_edge, silhouette_line
from vdanim.render.outline import figure_edges


def _disc(shape=(200, 160), centre=(80.0, 90.0), r=50.0):
    yy, xx = np.mgrid[: shape[0], : shape[1]] + 0.5
    return (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= r * r


def test_the_edge_of_a_square_runs_between_its_pixels():
    m = np.zeros((40, 50), bool)
    m[10:30, 5:25] = True                            # pixels x 5…24, y 10…29
    (edge,) = figure_edges(m)
    # at level ½ between pixel centres: x from 5.5 - ½ … 24.5 + ½ on the corners' diagonals
    assert edge[:, 0].min() == pytest.approx(5.0) and edge[:, 0].max() == pytest.approx(25.0)
    assert edge[:, 1].min() == pytest.approx(10.0) and edge[:, 1].max() == pytest.approx(30.0)
    np.testing.assert_allclose(figure_edges(m, 0.5)[0], edge * 0.5)
    # a figure touching the border still gives a closed edge
    full = np.zeros((20, 20), bool)
    full[:, :8] = True
    (e,) = figure_edges(full)
    np.testing.assert_allclose(e[0], e[-1])
    assert e[:, 0].min() == pytest.approx(0.0)


def test_the_edge_is_drawn_at_the_panels_scale():
    mask = _disc()                                    # a 50 px disc in a 160 × 200 sketch
    panel = np.full((100, 80, 3), 255, np.uint8)     # the sheet's panel: half the size
    out = draw_figure_edge(panel, mask, width=2)
    assert out.shape == panel.shape and (panel == 255).all()       # a new array
    blue = np.all(out == FIGURE_EDGE, axis=2)
    assert blue.sum() > 0.8 * 2 * np.pi * 25          # a ring of ~2 π r at r = 25 px
    yy, xx = np.nonzero(blue)
    r = np.hypot(xx + 0.5 - 40.0, yy + 0.5 - 45.0)    # the disc's centre at half scale
    assert np.abs(r - 25.0).max() < 2.0
    # the scale can be given (a panel that is not the whole sketch's view)
    other = draw_figure_edge(panel, mask, scale=0.25, color=(200, 0, 0))
    yy, xx = np.nonzero(np.all(other == (200, 0, 0), axis=2))
    assert np.abs(np.hypot(xx + 0.5 - 20.0, yy + 0.5 - 22.5) - 12.5).max() < 2.0


def test_the_sheet_line_and_bad_input():
    assert silhouette_line(0.951, 0.712, 0.84) == "silhouette: IoU 0.95 (was 0.71), 0.8 px"
    assert silhouette_line(0.9) == "silhouette: IoU 0.90"
    panel = np.zeros((10, 10, 3), np.uint8)
    with pytest.raises(InputError, match="mask"):
        figure_edges(np.ones((4, 4)))
    with pytest.raises(InputError, match="image"):
        draw_figure_edge(panel[:, :, 0], np.ones((4, 4), bool))
    with pytest.raises(InputError, match="scale"):
        draw_figure_edge(panel, np.ones((4, 4), bool), scale=0)
