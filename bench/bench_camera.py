"""Camera recovery: vdanim.camera.recover beside OpenCV's calibrateCamera, recovery time
against the number of marks for every model, and the priors (perspective, auto, view hints)
against the projective baseline from the six nearly planar torso marks of a drawing.

Baseline: ``cv2.calibrateCamera`` on the same 12 marks of one view, with
CALIB_USE_INTRINSIC_GUESS (a generic guess: f = image width, principal point at the image
centre), no distortion (K1–K3 fixed, tangential zero): a 10-dof pinhole fit (fx, fy, cx, cy and
the pose). vdanim fits the full 11-dof projective camera (normalised DLT + Gold Standard),
including its input checks. Scenes are seeded perspective close-ups (1.5–3 m, focal
600–1000 px, no skew so that both models are exact), σ = 1 px noise.
"""

from __future__ import annotations

import numpy as np

from _common import row, time_call
from vdanim.camera import CAMERA_MODELS, DOF, MIN_POINTS, ml_residual, recover
from vdanim.camera.synthetic import (
    closeup_camera,
    distant_camera,
    make_scene,
    pinhole_camera,
    random_points,
    torso_joints,
)
from vdanim.errors import VdanimError

IMAGE = (1024, 1024)
N_MARKS = 12
SIGMA = 1.0


def _cv2():
    try:
        import cv2
    except ImportError as exc:  # the bench extra: pip install -e '.[bench]'
        raise RuntimeError(
            "OpenCV is the baseline of this benchmark: pip install -e '.[bench]'"
        ) from exc
    return cv2


def _closeup(rng: np.random.Generator, n: int):
    X = random_points(rng, n)
    target = X.mean(axis=0)
    cam = closeup_camera(rng, target, IMAGE, max_skew=0.0)
    x = cam.project(X) + rng.normal(0.0, SIGMA, (n, 2))
    return cam, X, x, target


def _opencv_fit(cv2, X: np.ndarray, x: np.ndarray):
    flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1
             | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3)
    obj = [X.astype(np.float32)]
    img = [x.astype(np.float32)]
    guess = np.array([[IMAGE[0], 0.0, IMAGE[0] / 2], [0.0, IMAGE[0], IMAGE[1] / 2],
                      [0.0, 0.0, 1.0]])
    dist = np.zeros(5)

    def fit():
        return cv2.calibrateCamera(obj, img, IMAGE, guess.copy(), dist.copy(), flags=flags)

    return fit


def _opencv_viewpoint(cv2, result, target: np.ndarray) -> np.ndarray:
    _, _, _, rvecs, tvecs = result
    R, _ = cv2.Rodrigues(rvecs[0])
    C = -R.T @ np.asarray(tvecs[0], dtype=np.float64).ravel()
    d = C - target
    return d / np.linalg.norm(d)


def _angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(u @ v, -1.0, 1.0))))


def _versus_opencv() -> list[dict]:
    cv2 = _cv2()
    rng = np.random.default_rng(20240)
    t_ours, t_cv, e_ours, e_cv, r_ours, r_cv = [], [], [], [], [], []
    for trial in range(100):
        truth, X, x, target = _closeup(rng, N_MARKS)
        fit_cv = _opencv_fit(cv2, X, x)
        cam = recover(x, X)
        res = fit_cv()
        true_v = truth.viewpoint(target)
        e_ours.append(_angle_deg(cam.viewpoint(target), true_v))
        e_cv.append(_angle_deg(_opencv_viewpoint(cv2, res, target), true_v))
        r_ours.append(cam.fit.rms)
        r_cv.append(float(res[0]))
        if trial < 20:  # time on the first 20 scenes
            t_ours.append(time_call(lambda x=x, X=X: recover(x, X), repeat=40).median)
            t_cv.append(time_call(fit_cv, repeat=40).median)
    ms_ours, ms_cv = 1e3 * np.median(t_ours), 1e3 * np.median(t_cv)
    note = f"{N_MARKS} marks, sigma {SIGMA:g} px, median over scenes"
    return [
        row("camera: projective recover (11 dof) vs cv2.calibrateCamera (10 dof)", ms_ours,
            "ms", ms_cv, note + "; per-scene median of 40 calls, 20 scenes"),
        row("camera: viewpoint error, vdanim vs OpenCV", float(np.median(e_ours)), "deg",
            float(np.median(e_cv)), note + ", 100 scenes"),
        row("camera: reprojection RMS, vdanim vs OpenCV", float(np.median(r_ours)), "px",
            float(np.median(r_cv)), note + ", 100 scenes (RMS per mark)"),
    ]


def _scaling() -> list[dict]:
    rows = []
    for model in CAMERA_MODELS:
        for n in (6, 12, 25, 50, 100):
            if n < MIN_POINTS[model]:
                continue
            rng = np.random.default_rng(n)
            X = random_points(rng, n)
            target = X.mean(axis=0)
            if model == "projective":
                cam = closeup_camera(rng, target, IMAGE)
            else:
                cam = distant_camera(rng, target, model, IMAGE)
            x = cam.project(X) + rng.normal(0.0, SIGMA, (n, 2))
            kw = {"scale": float(np.linalg.norm(cam.P[0, :3]))} if model == "orthographic" else {}
            t = time_call(lambda x=x, X=X, kw=kw, model=model: recover(x, X, model, **kw),
                          repeat=30)
            rows.append(row(f"camera: {model} recover, N={n}", t.median_ms, "ms",
                            note=f"min {t.min_ms:.3f} ms"))
    for n in (6, 12, 25, 50, 100):  # perspective and auto on pinhole close-ups, vs projective
        rng = np.random.default_rng(n)
        X = random_points(rng, n)
        cam = pinhole_camera(_direction(rng.uniform(-180, 180), rng.uniform(-30, 40)),
                             X.mean(axis=0), rng.uniform(1.5, 3.0), rng.uniform(600, 1000),
                             IMAGE)
        x = cam.project(X) + rng.normal(0.0, SIGMA, (n, 2))
        base = time_call(lambda x=x, X=X: recover(x, X), repeat=30)
        for model in ("perspective", "auto"):
            t = time_call(lambda x=x, X=X, m=model: recover(x, X, m, image_size=IMAGE),
                          repeat=30)
            rows.append(row(f"camera: {model} recover, N={n}", t.median_ms, "ms",
                            base.median_ms, f"baseline = projective recover of the same marks "
                            f"(a pinhole close-up); min {t.min_ms:.3f} ms"))
    rng = np.random.default_rng(5)
    _, X, x, _ = _closeup(rng, 20)
    x[[2, 11]] += 80.0
    t = time_call(lambda: recover(x, X, robust=True), repeat=10)
    rows.append(row("camera: projective recover robust=True, N=20, 2 mis-clicks", t.median_ms,
                    "ms", note=f"min {t.min_ms:.3f} ms"))
    return rows


def _accuracy() -> list[dict]:
    """HZ Result 5.2 and viewpoint error against n, 200 seeded scenes per cell, σ = 1 px.
    Projective: close-ups; affine: general affine cameras; weak perspective / orthographic:
    scaled orthographic cameras (each model fitted to data it can explain exactly)."""
    rows = []
    for model in CAMERA_MODELS:
        for n in (8, 12, 25, 50, 100):
            rng = np.random.default_rng(1000 + n)
            eps, errs = [], []
            for _ in range(200):
                sc = make_scene(rng, n, model, SIGMA)
                kw = ({"scale": float(np.linalg.norm(sc.camera.P[0, :3]))}
                      if model == "orthographic" else {})
                cam = recover(sc.marks, sc.points3d, model, **kw)
                eps.append(cam.fit.rms_per_coordinate)
                errs.append(_angle_deg(cam.viewpoint(sc.target), sc.camera.viewpoint(sc.target)))
            expected = ml_residual(SIGMA, n, DOF[model])
            pooled = float(np.sqrt(np.mean(np.square(eps))))
            rows.append(row(f"camera: {model} residual per coordinate, n={n}", pooled, "px",
                            expected, f"baseline = ML sigma*sqrt(1-d/2n), d={DOF[model]}; "
                            f"mean per-trial ratio {np.mean(np.array(eps) / expected):.3f}"))
            rows.append(row(f"camera: {model} viewpoint error, n={n}", float(np.median(errs)),
                            "deg", note=f"median of 200; 90th pct {np.percentile(errs, 90):.3f}"))
    return rows


# ------------------------------------------------------------------------------------------
# priors: six nearly planar torso marks (pelvis, hips, shoulders, head; 2 % thick)
# ------------------------------------------------------------------------------------------
TORSO_SCENES = 100
#: (label, model, options); the first is the baseline of every row
ROUTES = (
    ("projective", "projective", {}),
    ("affine", "affine", {}),
    ("weak_perspective", "weak_perspective", {}),
    ("perspective", "perspective", {"image_size": IMAGE}),
    ("perspective upright", "perspective", {"image_size": IMAGE, "upright": True}),
    ("auto", "auto", {"image_size": IMAGE}),
)
HINTED = (
    ("perspective view=front", "perspective", {"image_size": IMAGE, "view": "front"}),
    ("weak_perspective view=front", "weak_perspective", {"view": "front"}),
    ("auto view=front", "auto", {"image_size": IMAGE, "view": "front"}),
)


def _direction(az_deg: float, el_deg: float) -> np.ndarray:
    az, el = np.radians(az_deg), np.radians(el_deg)
    return np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])


def _torso_scenes(seed: int, max_az: float, max_el: float, sigma: float,
                  widen: float = 1.0) -> list:
    """Seeded drawings of the torso marks: a pinhole with the priors (square pixels, centred
    principal point, no roll) 2–6 m away, 200–400 px per metre at the figure, looking at the
    chest; |azimuth| ≤ max_az, |elevation| ≤ max_el degrees; noise sigma px. ``widen``: the
    drawn body is that much wider than the model's (x scaled about the root) — a drawing in
    other proportions, fitted with the model's."""
    _, X = torso_joints()
    root = X[0]
    drawn = root + (X - root) * np.array([widen, 1.0, 1.0])
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(TORSO_SCENES):
        v = _direction(rng.uniform(-max_az, max_az), rng.uniform(-max_el, max_el))
        dist = rng.uniform(2.0, 6.0)
        cam = pinhole_camera(v, root, dist, dist * rng.uniform(200.0, 400.0), IMAGE,
                             aim=np.array([0.0, 0.3, 0.0]) + rng.normal(0.0, 0.05, 3))
        out.append((cam, cam.project(drawn) + rng.normal(0.0, sigma, X.shape[:1] + (2,))))
    return out


def _route_errors(scenes: list, model: str, kw: dict) -> tuple[np.ndarray, np.ndarray]:
    """Viewpoint errors (deg) of the chosen camera and of the best of it and its
    alternatives; a fit that raises counts as 180°."""
    _, X = torso_joints()
    root = X[0]
    chosen, best = [], []
    for truth, x in scenes:
        v = truth.viewpoint(root)
        try:
            cam = recover(x, X, model, view_origin=root, **kw)
        except VdanimError:
            chosen.append(180.0)
            best.append(180.0)
            continue
        errs = [_angle_deg(c.viewpoint(root), v) for c in (cam, *cam.fit.alternatives)]
        chosen.append(errs[0])
        best.append(min(errs))
    return np.array(chosen), np.array(best)


def _prior_rows(label: str, scenes: list, routes: tuple, base: float, note: str) -> list[dict]:
    rows = []
    for name, model, kw in routes:
        e, b = _route_errors(scenes, model, kw)
        rows.append(row(f"camera priors: {name} viewpoint error, {label}", float(np.median(e)),
                        "deg", base, f"{note}; median; p90 {np.percentile(e, 90):.1f}, "
                        f"{100 * np.mean(e > 30):.0f} % over 30°, best of the alternatives "
                        f"{np.median(b):.2f} (p90 {np.percentile(b, 90):.1f}, "
                        f"{100 * np.mean(b > 30):.0f} % over 30°)"))
    return rows


def _priors() -> list[dict]:
    """Viewpoint error from the six torso marks per route, the projective fit (of the same
    marks) as the baseline of every row; then recovery times against projective's."""
    rows = []
    for sigma in (1.0, 2.0):
        scenes = _torso_scenes(70, 50.0, 30.0, sigma)
        base = float(np.median(_route_errors(scenes, "projective", {})[0]))
        note = (f"6 torso marks, sigma {sigma:g} px, {TORSO_SCENES} views |az| <= 50, |el| "
                f"<= 30; baseline = projective")
        rows += _prior_rows(f"sigma {sigma:g}", scenes, ROUTES, base, note)
    near = _torso_scenes(71, 20.0, 10.0, 1.0)
    base = float(np.median(_route_errors(near, "projective", {})[0]))
    note = f"6 torso marks, sigma 1 px, {TORSO_SCENES} near-front views |az| <= 20, |el| <= 10"
    rows += _prior_rows("near front", near, ROUTES[2:4] + HINTED, base,
                        note + "; baseline = projective")
    wide = _torso_scenes(73, 20.0, 10.0, 1.0, widen=1.3)
    base = float(np.median(_route_errors(wide, "projective", {})[0]))
    tight = ("perspective view=front, 15°", "perspective",
             {"image_size": IMAGE, "view": "front", "view_tolerance_deg": 15.0})
    rows += _prior_rows("drawn 30 % wider", wide, ROUTES[2:4] + HINTED[:1] + (tight,), base,
                        note.replace("near-front views", "near-front views of a body drawn "
                                     "30 % wider than the model") + "; baseline = projective")
    _, X = torso_joints()
    timed = _torso_scenes(72, 50.0, 30.0, 1.0)[:20]
    t_proj = np.median([time_call(lambda x=x: recover(x, X), repeat=10).median
                        for _, x in timed])
    for name, model, kw in (ROUTES[3], ROUTES[5], HINTED[0]):
        t = np.median([time_call(lambda x=x, m=model, kw=kw: recover(x, X, m, **kw),
                                 repeat=10).median for _, x in timed])
        rows.append(row(f"camera priors: {name} recover time, 6 torso marks", 1e3 * t, "ms",
                        1e3 * t_proj, "baseline = projective recover of the same marks; "
                        "median over 20 scenes of the median of 10 calls"))
    return rows


def run() -> list[dict]:
    return _versus_opencv() + _scaling() + _accuracy() + _priors()


if __name__ == "__main__":
    from _common import format_table

    print(format_table(run()))
