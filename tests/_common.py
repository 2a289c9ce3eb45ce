"""Helpers shared by the whole test suite (fixtures are in conftest.py): the mannequin's rigid
torso marks, a pinhole camera built by hand, and one tolerance rule by dtype."""

from __future__ import annotations

from functools import cache

import numpy as np

#: the mannequin's torso joints that stay rigid in the synthetic sketches (camera marks)
RIGID_TORSO = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "Spine2", "Spine3", "Neck", "L_Collar",
               "R_Collar", "Head"]


@cache
def load_mannequin():
    """The bundled mannequin, loaded once per test process (Character is frozen: sharing it
    between tests cannot leak a change)."""
    from vdanim.io import load_character

    return load_character("mannequin")


def look_at(eye, target, f=500.0, size=(640, 480), up=(0.0, 1.0, 0.0)):
    """(P, R): P = K [R | t] built by hand, independently of ``vdanim.camera`` — rows of R
    are the camera's x (right), y (down) and z (forward); K has square pixels, no skew and the
    principal point at the image centre."""
    eye = np.asarray(eye, float)
    fwd = np.asarray(target, float) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    R = np.stack([right, down, fwd])
    K = np.array([[f, 0.0, size[0] / 2], [0.0, f, size[1] / 2], [0.0, 0.0, 1.0]])
    return K @ np.column_stack([R, -R @ eye]), R


def look_at_P(eye, target, f=500.0, size=(640, 480), up=(0.0, 1.0, 0.0)):
    """The (3, 4) matrix of :func:`look_at`."""
    return look_at(eye, target, f, size, up)[0]


#: (rtol, atol) by the floating type of the arrays compared (kornia's ``assert_close``
#: habit): what round-off leaves after a few dozen operations in that precision
_TOLERANCES = {np.dtype(np.float16): (1e-3, 1e-3), np.dtype(np.float32): (1e-5, 1e-6),
               np.dtype(np.float64): (1e-9, 1e-12)}


def tolerances(*arrays) -> tuple[float, float]:
    """(rtol, atol) for comparing ``arrays``: the loosest of their floating types (integers
    and bools compare as float64)."""
    kinds = [np.asarray(a).dtype for a in arrays]
    floats = [k for k in kinds if k in _TOLERANCES] or [np.dtype(np.float64)]
    return max((_TOLERANCES[k] for k in floats), key=lambda t: t[0])


def assert_close(actual, expected, *, rtol: float | None = None, atol: float | None = None,
                 err_msg: str = "") -> None:
    """``np.testing.assert_allclose`` with tolerances picked by dtype (:func:`tolerances`)
    unless given: a float32 result is not held to float64's round-off."""
    r, a = tolerances(actual, expected)
    np.testing.assert_allclose(actual, expected, rtol=r if rtol is None else rtol,
                               atol=a if atol is None else atol, err_msg=err_msg)


def gltf_samples():
    """The folder of the Khronos glTF samples (CC BY 4.0, not shipped): $VDANIM_TESTDATA (or
    its gltf/), else shared/testdata/gltf beside the checkout or any folder above it; None when
    there is none."""
    import os
    from pathlib import Path

    env = os.environ.get("VDANIM_TESTDATA")
    candidates = ([Path(env) / "gltf", Path(env)] if env else []) + [
        p / "shared/testdata/gltf" for p in Path(__file__).resolve().parents]
    return next((c for c in candidates if (c / "RiggedFigure.gltf").is_file()), None)


def gltf_sample(name: str):
    """The path of one glTF sample; skips the test (saying how to get them) without them."""
    import pytest

    d = gltf_samples()
    if d is None:
        pytest.skip("glTF sample files not found (set VDANIM_TESTDATA to the testdata folder)")
    return d / name
