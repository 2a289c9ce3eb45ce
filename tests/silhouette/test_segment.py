"""The drawn figure (vdanim.silhouette.segment): lines on paper thresholded, gaps closed,
filled from the inside, interior lines ignored; masks and polylines; bad inputs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from vdanim.errors import InputError
from vdanim.silhouette import Figure, find_figure, iou
from vdanim.silhouette.segment import mask_boundary_points

from .helpers import line_drawing

SEEDS = [[120.0, 60.0], [120.0, 200.0]]        # in the head and in the body


def test_a_drawing_with_a_gap_and_interior_lines_gives_the_outer_figure():
    img, truth = line_drawing(gap=10)
    fig = find_figure(img, seeds=SEEDS, close_radius=8)
    assert fig.source == "image" and fig.shape == img.shape
    assert iou(fig.mask, truth) > 0.97
    # the interior lines (belt at y = 170, mouth in the head) are inside the figure …
    assert fig.mask[170, 70:170].all() and fig.mask[68:75, 110:130].all()
    # … and only the outer boundary is traced: one closed polyline, far from the belt
    assert len(fig.boundary) == 1
    b = fig.boundary[0]
    np.testing.assert_allclose(b[0], b[-1])
    assert np.abs(b[:, 1] - 170.0).min() > 0.5 or np.all(
        np.abs(b[np.abs(b[:, 1] - 170.0) < 3, 0] - 120.0) > 55)
    # the boundary runs along the strokes' middle: every point within 1.5 px of the truth's
    edt_out = ndimage.distance_transform_edt(~truth)
    edt_in = ndimage.distance_transform_edt(truth)
    pts = fig.boundary_points
    r = np.clip(pts[:, 1].astype(int), 0, 299)
    c = np.clip(pts[:, 0].astype(int), 0, 239)
    assert np.median(np.maximum(edt_out[r, c], edt_in[r, c])) <= 1.5
    assert fig.stroke_width == pytest.approx(3.0, abs=1.0)


def test_an_rgb_drawing_is_read_like_a_grey_one():
    img, truth = line_drawing(gap=0)
    rgb = np.stack([img, img, img], axis=-1)
    a = find_figure(img, seeds=SEEDS)
    b = find_figure(rgb, seeds=SEEDS)
    assert iou(a.mask, b.mask) > 0.999 and iou(a.mask, truth) > 0.97


def test_a_gap_wider_than_the_closing_leaks_and_says_so():
    img, _ = line_drawing(gap=14)
    with pytest.raises(InputError, match="close_radius"):
        find_figure(img, seeds=SEEDS, close_radius=4)


def test_only_the_components_holding_seeds_are_kept():
    m = np.zeros((100, 120), dtype=bool)
    m[10:40, 10:40] = True                          # the figure
    m[60:90, 70:110] = True                         # a stray blob
    fig = find_figure(m, seeds=[[25.0, 25.0]])
    assert fig.area == 900 and not fig.mask[70, 80]
    both = find_figure(m, seeds=[[25.0, 25.0], [90.0, 75.0]])
    assert both.area == 900 + 1200
    largest = find_figure(m)                        # no seeds: the largest component
    assert largest.area == 1200
    # a seed just outside (within the tolerance) still holds its component
    near = find_figure(m, seeds=[[42.0, 25.0]], seed_tolerance=3)
    assert near.area == 900


def test_mask_boundary_runs_half_way_between_pixel_centres():
    m = np.zeros((20, 30), dtype=bool)
    m[5:12, 8:20] = True                            # rows 5..11, columns 8..19
    pts = mask_boundary_points(m)
    # pixel [r, c] has its centre at (c + ½, r + ½): the edge is at x = 8 and x = 20
    assert pts[:, 0].min() == pytest.approx(8.0) and pts[:, 0].max() == pytest.approx(20.0)
    assert pts[:, 1].min() == pytest.approx(5.0) and pts[:, 1].max() == pytest.approx(12.0)


def test_a_polyline_is_filled_at_the_image_size():
    poly = np.array([[10.0, 10.0], [50.0, 10.0], [50.0, 30.0], [10.0, 30.0]])
    fig = find_figure(poly, image_size=(64, 48))
    assert fig.source == "polyline" and fig.shape == (48, 64)
    assert fig.area == pytest.approx(40 * 20, abs=60)
    assert fig.mask[20, 30] and not fig.mask[5, 5]
    assert fig.boundary_points[:, 0].min() == pytest.approx(10.0, abs=1.0)


def test_a_figure_passes_through_and_its_summary_is_json_safe():
    img, _ = line_drawing(gap=0)
    fig = find_figure(img, seeds=SEEDS)
    assert find_figure(fig, image_size=(240, 300)) is fig
    d = fig.to_dict()
    assert d["image_size"] == [240, 300] and d["source"] == "image"
    assert isinstance(d["boundary"][0][0][0], float)
    assert isinstance(fig, Figure)


@pytest.mark.parametrize("outline, kwargs, match", [
    (np.zeros((20, 20), bool), {}, "empty"),
    (np.ones((2, 20, 20), bool), {}, r"\(H, W\) bool"),
    (np.zeros((20, 20, 2), np.uint8), {}, "sketch image"),
    (np.zeros((20, 30), bool), {"image_size": (20, 20)}, "30×20 pixels but the sketch"),
    (np.full((20, 20), 255, np.uint8), {}, "blank"),
    (np.array([[1.0, 1.0], [5.0, 1.0], [5.0, 5.0]]), {}, "image_size"),
    (np.array([[1.0, 1.0], [5.0, 1.0]]), {"image_size": (9, 9)}, "at least 3"),
    (np.array([[1.0, 1.0], [1.2, 1.0], [1.1, 1.1]]), {"image_size": (9, 9)}, "no pixel"),
    ("sketch.png", {}, "outline must be"),
    (np.zeros((20, 20), np.float32), {}, "outline must be"),
])
def test_bad_outlines(outline, kwargs, match):
    with pytest.raises(InputError, match=match):
        find_figure(outline, **kwargs)


def test_seeds_outside_the_figure_and_bad_options():
    m = np.zeros((50, 50), dtype=bool)
    m[10:20, 10:20] = True
    with pytest.raises(InputError, match="1 of 2 seed points lie outside"):
        find_figure(m, seeds=[[15.0, 15.0], [40.0, 40.0]])
    with pytest.raises(InputError, match="seeds"):
        find_figure(m, seeds=[[15.0, np.nan]])
    img, _ = line_drawing()
    with pytest.raises(InputError, match="threshold"):
        find_figure(img, seeds=SEEDS, threshold=300)
    with pytest.raises(InputError, match="close_radius"):
        find_figure(img, seeds=SEEDS, close_radius=0)
    with pytest.raises(InputError, match="no ink"):
        find_figure(img, seeds=SEEDS, threshold=10)
