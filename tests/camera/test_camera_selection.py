"""vdanim.camera.selection through ``recover(model='auto')``: GRIC chooses the model that
generated the marks, says which and why, and every fit warns when its marks cannot check it."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest

from vdanim.camera import CAMERA_MODELS, DOF, Camera, recover
from vdanim.camera.selection import CHECK_MARGIN, SIGMA_FLOOR_PX, gric
from vdanim.camera.synthetic import (
    closeup_camera,
    distant_camera,
    pinhole_camera,
    random_direction,
    random_points,
    torso_joints,
)
from vdanim.errors import InputError

SIZE = (1024, 1024)


def _scene(rng: np.random.Generator, kind: str, n: int, sigma: float = 1.0):
    X = random_points(rng, n)
    c = X.mean(axis=0)
    if kind == "pinhole":  # a close-up satisfying the perspective priors
        cam = pinhole_camera(random_direction(rng), c, rng.uniform(1.5, 3.0),
                             rng.uniform(600.0, 1000.0), SIZE)
    elif kind == "general":  # an 11-dof close-up: unequal focal lengths, skew, offset centre
        cam = closeup_camera(rng, c, SIZE)
    elif kind == "anisotropic":  # a pinhole with pixels 15 % taller than wide: not square
        K, R, t = pinhole_camera(random_direction(rng), c, rng.uniform(1.5, 3.0),
                                 rng.uniform(600.0, 1000.0), SIZE).decompose()
        cam = Camera.from_KRt(K @ np.diag([1.0, 1.15, 1.0]), R, t, SIZE)
    else:
        cam = distant_camera(rng, c, kind, SIZE)
    return X, cam.project(X) + rng.normal(0.0, sigma, (n, 2)), cam


# ----------------------------------------------------------------------------- auto
@pytest.mark.parametrize("kind, family, n", [
    ("affine", {"affine"}, 12),
    ("weak_perspective", {"weak_perspective"}, 12),
    ("pinhole", {"perspective"}, 12),
    ("pinhole", {"perspective", "projective"}, 8),
    ("general", {"perspective", "projective"}, 25),
    ("anisotropic", {"projective"}, 25),
])
def test_auto_picks_the_generating_model(kind: str, family: set, n: int) -> None:
    """Over 20 seeded scenes the generating model (family) wins in at least 17."""
    rng = np.random.default_rng(41)
    wins = Counter()
    for _ in range(20):
        X, x, _ = _scene(rng, kind, n)
        cam = recover(x, X, "auto", image_size=SIZE)
        sel = cam.fit.selection
        assert sel is not None and sel.winner == cam.fit.model
        wins[sel.winner] += 1
    assert sum(wins[m] for m in family) >= 17, wins


def test_auto_reports_its_selection() -> None:
    rng = np.random.default_rng(42)
    X, x, truth = _scene(rng, "pinhole", 15)
    cam = recover(x, X, "auto", image_size=SIZE)
    sel = cam.fit.selection
    assert sel.criterion == "GRIC" and sel.winner == "perspective"
    assert cam.model == "projective" and cam.fit.model == "perspective" and cam.fit.dof == 7
    assert [c.model for c in sel.candidates] == sorted(
        [c.model for c in sel.candidates], key=lambda m: {c.model: c.score
                                                          for c in sel.candidates}[m])
    assert {c.model for c in sel.candidates} == {"perspective", "affine", "weak_perspective",
                                                  "projective"}
    assert sel.reason.startswith("perspective has the lowest GRIC")
    assert "estimated from" in sel.sigma_source
    for cand in sel.candidates:  # each score is GRIC of that model's own fit
        alone = recover(x, X, cand.model, **({"image_size": SIZE}
                                             if cand.model == "perspective" else {}))
        assert cand.rms == pytest.approx(alone.fit.rms, rel=1e-9)
        assert cand.dof == DOF[cand.model]
        assert cand.score == pytest.approx(gric(alone.fit.residuals, sel.sigma, cand.dof))
    np.testing.assert_allclose(cam.P, recover(x, X, "perspective", image_size=SIZE).P)


def test_gric_formula() -> None:
    """GRIC = Σ min(e²/σ², 4) + k ln(2n) (Torr 2002 with r = 2, d = 0)."""
    r = np.array([0.5, 1.0, 3.0, 0.0])
    assert gric(r, 1.0, 7) == pytest.approx(0.25 + 1.0 + 4.0 + 0.0 + 7 * np.log(8.0))
    assert gric(r, 2.0, 6) == pytest.approx((0.0625 + 0.25 + 2.25) + 6 * np.log(8.0))


def test_noise_given_or_estimated() -> None:
    rng = np.random.default_rng(43)
    X, x, _ = _scene(rng, "weak_perspective", 40, sigma=2.0)
    given = recover(x, X, "auto", noise_px=1.5)
    assert given.fit.selection.sigma == 1.5 and given.fit.selection.sigma_source.startswith(
        "given")
    est = recover(x, X, "auto")
    assert est.fit.selection.sigma == pytest.approx(2.0, rel=0.25)
    clean = recover(Camera.affine_look_at((0, 0, 1), X.mean(axis=0), (0, 1, 0), 300.0, SIZE,
                                          "weak_perspective").project(X), X, "auto")
    assert clean.fit.selection.sigma == SIGMA_FLOOR_PX  # noise-free: the floor
    assert clean.fit.selection.winner == "weak_perspective"


def test_auto_on_six_torso_marks_chooses_a_checked_model() -> None:
    """The case of issue 10: six nearly planar rigid marks. Projective (11 dof from 12
    numbers) and affine (depth axis from a 2 % thickness) are not scored; perspective wins
    and nothing warns."""
    names, X = torso_joints()
    root = X[0]
    truth = pinhole_camera((0.4, 0.2, 0.9), root, 2.5, 900.0, SIZE, aim=(0, 0.3, 0))
    x = truth.project(X) + np.random.default_rng(44).normal(0.0, 1.0, (6, 2))
    cam = recover(x, X, "auto", image_size=SIZE, view_origin=root)
    sel = cam.fit.selection
    assert sel.winner == "perspective" and cam.fit.warnings == ()
    skipped = dict(sel.skipped)
    assert "nearly coplanar" in skipped["projective"] and "nearly coplanar" in skipped["affine"]
    v = truth.viewpoint(root)
    assert np.degrees(np.arccos(np.clip(cam.viewpoint(root) @ v, -1, 1))) < 5.0


def test_auto_with_three_marks_has_nothing_checked_and_warns() -> None:
    rng = np.random.default_rng(45)
    X, x, _ = _scene(rng, "weak_perspective", 3, sigma=0.0)
    cam = recover(x, X, "auto", image_size=SIZE)
    assert cam.fit.selection.winner == "weak_perspective"
    assert any("3 marks fix the 6 dof of a weak_perspective camera exactly" in w
               for w in cam.fit.warnings)
    assert "no fit has residual degrees of freedom" in cam.fit.selection.sigma_source


def test_auto_with_scale_includes_orthographic() -> None:
    rng = np.random.default_rng(46)
    X = random_points(rng, 15)
    truth = Camera.affine_look_at(random_direction(rng), X.mean(axis=0), (0, 1, 0), 250.0,
                                  SIZE, "orthographic")
    x = truth.project(X) + rng.normal(0.0, 1.0, (15, 2))
    cam = recover(x, X, "auto", scale=250.0)
    assert "orthographic" in {c.model for c in cam.fit.selection.candidates}
    assert cam.fit.selection.winner == "orthographic"
    weak = {c.model: c for c in cam.fit.selection.candidates}["weak_perspective"]
    assert weak.rms == pytest.approx(recover(x, X, "weak_perspective").fit.rms)  # own scale


def test_auto_options_are_checked() -> None:
    rng = np.random.default_rng(47)
    X, x, _ = _scene(rng, "affine", 10)
    for bad in (0.0, -1.0, np.nan, "loud"):
        with pytest.raises(InputError, match="noise_px must be"):
            recover(x, X, "auto", noise_px=bad)
    with pytest.raises(InputError, match="noise_px= is the mark noise model='auto'"):
        recover(x, X, "affine", noise_px=1.0)


def test_selection_round_trips_through_json() -> None:
    rng = np.random.default_rng(48)
    X, x, _ = _scene(rng, "pinhole", 12)
    cam = recover(x, X, "auto", image_size=SIZE, view="front", view_tolerance_deg=180.0)
    back = Camera.from_dict(json.loads(json.dumps(cam.to_dict())))
    assert back.fit.selection == cam.fit.selection
    assert back.fit.model == cam.fit.model and back.fit.warnings == cam.fit.warnings
    assert back.fit.view.angle_deg == pytest.approx(cam.fit.view.angle_deg)
    assert len(back.fit.alternatives) == len(cam.fit.alternatives)


# ----------------------------------------------------------------------------- warnings
_WARNS = {  # (model, n): whether 2n − dof < CHECK_MARGIN
    ("projective", 6): True, ("projective", 7): True, ("projective", 8): False,
    ("affine", 4): True, ("affine", 5): True, ("affine", 6): False,
    ("perspective", 4): True, ("perspective", 5): True, ("perspective", 6): False,
    ("weak_perspective", 4): True, ("weak_perspective", 5): False,
    ("orthographic", 4): True, ("orthographic", 5): False,
}


@pytest.mark.parametrize("model, n", list(_WARNS))
def test_warnings_exist_exactly_when_the_marks_cannot_check_the_camera(model, n) -> None:
    """Well spread points, a camera of the model, 0.5 px noise: the redundancy warning is
    there exactly when 2n − dof < 4, and then it is the only one."""
    rng = np.random.default_rng(50 + n)
    kind = {"projective": "general", "perspective": "pinhole"}.get(model, model)
    X, x, truth = _scene(rng, kind, n, sigma=0.5)
    kw = {"image_size": SIZE} if model == "perspective" else {}
    if model == "orthographic":
        kw["scale"] = float(np.linalg.norm(truth.P[0, :3]))
    cam = recover(x, X, model, **kw)
    assert (2 * n - cam.fit.dof < CHECK_MARGIN) == _WARNS[(model, n)]
    if _WARNS[(model, n)]:
        assert len(cam.fit.warnings) == 1
        assert f"{n} marks" in cam.fit.warnings[0] and f"{cam.fit.dof} dof of a {model}" in \
            cam.fit.warnings[0]
    else:
        assert cam.fit.warnings == ()


@pytest.mark.parametrize("model", CAMERA_MODELS)
def test_every_fit_has_a_model_and_warnings(model: str) -> None:
    rng = np.random.default_rng(60)
    kind = {"projective": "general"}.get(model, model)
    X, x, truth = _scene(rng, kind, 20, sigma=0.5)
    kw = {"scale": float(np.linalg.norm(truth.P[0, :3]))} if model == "orthographic" else {}
    cam = recover(x, X, model, **kw)
    assert cam.fit.model == model and cam.fit.warnings == () and cam.fit.selection is None
    assert cam.fit.alternatives == () and not cam.fit.ambiguous


def test_auto_candidates_restrict_the_choice() -> None:
    """An affine drawing (a figure stretched along an axis): free, auto takes the affine
    camera; among the rotation models only, it must take a rotation model — and says so."""
    rng = np.random.default_rng(5)
    X, x, _ = _scene(rng, "affine", 12)
    assert recover(x, X, "auto", image_size=SIZE).fit.model == "affine"
    cam = recover(x, X, "auto", image_size=SIZE,
                  candidates=("perspective", "weak_perspective"))
    assert cam.fit.model in ("perspective", "weak_perspective")
    tried = {c.model for c in cam.fit.selection.candidates}
    assert tried <= {"perspective", "weak_perspective"}
    # orthographic joins only with a scale
    ortho = recover(x, X, "auto", image_size=SIZE, candidates=("orthographic",), scale=300.0)
    assert ortho.fit.model == "orthographic"
    with pytest.raises(InputError, match="needs scale"):
        recover(x, X, "auto", image_size=SIZE, candidates=("orthographic",))
    with pytest.raises(InputError, match="candidates"):
        recover(x, X, "auto", candidates=("fisheye",))
    with pytest.raises(InputError, match="candidates"):
        recover(x, X, "auto", candidates=())
    with pytest.raises(InputError, match="model='auto'"):
        recover(x, X, "affine", candidates=("affine",))
