"""The outline of a sketch file (vdanim.io.outline): a mask file beside the sketch
(``<stem>.mask.png``) overrides the automatic segmentation, read back exactly; bad masks are
refused with what to fix."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from vdanim.errors import InputError
from vdanim.io.outline import load_outline, mask_path, read_mask, save_mask
from vdanim.posing import pose_to_sketch
from vdanim.silhouette import find_figure, fit_silhouette, iou

from .helpers import line_drawing, load_drawing


def _sketch(tmp_path, gap=0.0):
    img, truth = line_drawing(gap=gap)
    path = tmp_path / "walk.png"
    Image.fromarray(img).save(path)
    return path, img, truth


def test_the_mask_file_is_beside_the_sketch(tmp_path):
    assert mask_path(tmp_path / "walk.png") == tmp_path / "walk.mask.png"
    assert mask_path("a/b.c.jpg") == mask_path("a/b.c.png")
    with pytest.raises(InputError, match="itself a mask"):
        mask_path(tmp_path / "walk.mask.png")


def test_without_a_mask_the_sketch_is_segmented(tmp_path):
    path, img, truth = _sketch(tmp_path)
    out = load_outline(path)
    assert out.source == "sketch" and out.mask is None and out.mask_file is None
    assert out.size == (img.shape[1], img.shape[0])
    np.testing.assert_array_equal(out.outline[:, :, 0], img)
    fig = find_figure(out.outline, seeds=[[120.0, 60.0], [120.0, 180.0]])
    assert fig.source == "image" and iou(fig.mask, truth) > 0.95


def test_a_mask_file_overrides_a_leaking_segmentation(tmp_path):
    # a 40 px gap in the body's outline: the fill leaks out, no figure is found …
    path, _, truth = _sketch(tmp_path, gap=40.0)
    seeds = [[120.0, 60.0], [120.0, 180.0]]
    with pytest.raises(InputError, match="close_radius"):
        find_figure(load_outline(path).outline, seeds=seeds)
    # … so the animator paints the figure beside the sketch, and it is followed as drawn
    written = save_mask(path, truth)
    assert written == tmp_path / "walk.mask.png"
    out = load_outline(path)
    assert out.source == "mask file" and out.mask_file == written
    np.testing.assert_array_equal(out.outline, truth)
    fig = find_figure(out.outline, seeds=seeds)
    assert fig.source == "mask" and iou(fig.mask, truth) == 1.0
    # use_mask=False ignores it
    assert load_outline(path, use_mask=False).source == "sketch"


def test_a_transparent_mask_is_read_by_its_alpha(tmp_path):
    path, _, truth = _sketch(tmp_path)
    rgba = np.zeros(truth.shape + (4,), np.uint8)
    rgba[..., :3] = 30                                # dark paint: only the alpha counts
    rgba[..., 3] = np.where(truth, 255, 0)
    Image.fromarray(rgba, "RGBA").save(mask_path(path))
    np.testing.assert_array_equal(load_outline(path).mask, truth)


def test_bad_masks_say_what_to_fix(tmp_path):
    path, _, truth = _sketch(tmp_path)
    m = mask_path(path)
    Image.fromarray(np.where(truth[:, :-10], 255, 0).astype(np.uint8)).save(m)
    with pytest.raises(InputError, match="sketch's size"):
        load_outline(path)
    Image.fromarray(np.zeros(truth.shape, np.uint8)).save(m)
    with pytest.raises(InputError, match="no figure pixel"):
        read_mask(m)
    Image.fromarray(np.full(truth.shape, 255, np.uint8)).save(m)
    with pytest.raises(InputError, match="black on white"):
        load_outline(path)
    m.write_text("not a png")
    with pytest.raises(InputError):
        load_outline(path)
    with pytest.raises(InputError, match="bool"):
        save_mask(path, truth.astype(np.uint8))
    with pytest.raises(InputError, match="no figure"):
        save_mask(path, np.zeros_like(truth))


def test_the_fit_follows_a_corrected_mask(tmp_path, mannequin_rig):
    # a loose drawing with its right side erased over 60 px: the fill leaks out of the gap …
    img, truth, cam, marks = load_drawing("stocky")
    broken = img.copy()
    cols = np.flatnonzero(truth.any(axis=0))
    broken[300:360, (cols[0] + cols[-1]) // 2:] = 255
    path = tmp_path / "stocky.png"
    Image.fromarray(broken).save(path)
    pose = pose_to_sketch(mannequin_rig, cam, marks).pose
    with pytest.raises(InputError, match="close_radius"):
        fit_silhouette(mannequin_rig, pose, cam, load_outline(path).outline, joint_marks=marks)
    # … the animator paints the figure beside the sketch, and the fit follows it
    save_mask(path, truth)
    res = fit_silhouette(mannequin_rig, pose, cam, load_outline(path).outline,
                         joint_marks=marks)
    assert res.figure.source == "mask" and iou(res.figure.mask, truth) == 1.0
    assert res.iou >= 0.9 > res.iou_before
