"""The suite's own helpers: the hand-built camera and the dtype tolerance rule."""

from __future__ import annotations

import numpy as np
import pytest

from _common import assert_close, look_at, tolerances
from vdanim.camera import Camera


def test_look_at_agrees_with_the_camera_package():
    eye, target = np.array([0.7, 1.4, 3.0]), np.array([0.0, 0.9, 0.0])
    P, R = look_at(eye, target, f=600.0, size=(400, 300))
    cam = Camera.look_at(eye, target, focal_px=600.0, image_size=(400, 300))
    X = np.random.default_rng(0).normal(0, 0.5, (20, 3)) + target
    xh = np.c_[X, np.ones(20)] @ P.T
    assert_close(cam.project(X), xh[:, :2] / xh[:, 2:], atol=1e-9)
    assert_close(R @ R.T, np.eye(3), atol=1e-12)
    assert_close(P @ np.r_[eye, 1.0], np.zeros(3), atol=1e-9)   # the centre projects to 0


def test_tolerances_follow_the_loosest_dtype():
    a64, a32 = np.zeros(3), np.zeros(3, np.float32)
    assert tolerances(a64, a64) == (1e-9, 1e-12)
    assert tolerances(a64, a32) == (1e-5, 1e-6)
    assert tolerances([1, 2], [1, 2]) == (1e-9, 1e-12)
    assert_close(np.float32(1.0) + np.float32(3e-6), 1.0)     # float32 round-off passes
    with pytest.raises(AssertionError):
        assert_close(1.0 + 3e-6, 1.0)                          # in float64 it does not
