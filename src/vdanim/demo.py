"""``vdanim demo``: the bundled example.

For now (until the full sketch → animation demo exists) it runs the camera recovery engine of
paper §4.2 on a built-in synthetic example: the joints of a small mannequin, seen by a chosen
camera, marked with pixel noise and one mis-click. It recovers the camera with each model,
then robustly, and prints each camera, its residual and its viewpoint error against the truth.
"""

from __future__ import annotations

import json

import numpy as np

from vdanim.camera import MODELS, Camera, recover
from vdanim.camera.synthetic import mannequin_joints

__all__ = ["run_demo"]

SIGMA_PX = 1.0  #: pixel noise on the marks, per coordinate
SEED = 2004  #: the paper's year
MISCLICK = ("l_wrist", (45.0, -70.0))  #: the joint clicked in the wrong place, and by how much


def _angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(u @ v, -1.0, 1.0))))


def _example() -> tuple[list[str], np.ndarray, Camera, np.ndarray, float]:
    """Joint names (J,), joints (J, 3), the true camera, noisy marks (J, 2) and the
    orthographic scale (pixels per metre at the root) a model sheet would give."""
    names, X = mannequin_joints()
    root = X[0]
    az, el, distance, focal = np.radians(35.0), np.radians(12.0), 4.0, 2000.0
    direction = np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
    truth = Camera.look_at(root + distance * direction, root, (0, 1, 0), focal, (1024, 1024))
    rng = np.random.default_rng(SEED)
    marks = truth.project(X) + rng.normal(0.0, SIGMA_PX, X.shape[:1] + (2,))
    return names, X, truth, marks, focal / distance


def _summary(cam: Camera, truth: Camera, root: np.ndarray, names: list[str]) -> dict:
    K, R, t = cam.decompose()
    v = cam.viewpoint(root)
    return {
        "model": cam.model,
        "P": cam.P.tolist(),
        "K": K.tolist(),
        "viewpoint": v.tolist(),
        "viewpoint_error_deg": _angle_deg(v, truth.viewpoint(root)),
        "rms_px": cam.fit.rms,
        "rms_per_coordinate_px": cam.fit.rms_per_coordinate,
        "iterations": cam.fit.iterations,
        "converged": cam.fit.converged,
        "rejected": [names[i] for i in cam.fit.rejected],
    }


def _print_summary(s: dict, label: str) -> None:
    K = np.array(s["K"])
    v = ", ".join(f"{c:+.3f}" for c in s["viewpoint"])
    intr = (f"focal {K[0, 0]:.0f}×{K[1, 1]:.0f} px, principal point ({K[0, 2]:.0f}, "
            f"{K[1, 2]:.0f})" if s["model"] == "projective"
            else f"scale {K[0, 0]:.1f}×{K[1, 1]:.1f} px/m, skew {K[0, 1]:.2f}")
    print(f"  {label:<24} rms {s['rms_px']:6.2f} px   viewpoint ({v})   "
          f"error {s['viewpoint_error_deg']:5.2f}°   {s['iterations']:2d} it")
    print(f"  {'':<24} {intr}")
    if s["rejected"]:
        print(f"  {'':<24} rejected marks: {', '.join(s['rejected'])}")


def run_demo(json_output: bool = False) -> int:
    """Run the demo; print a readable report (or JSON with ``json_output``). Returns 0."""
    names, X, truth, marks, ortho_scale = _example()
    root = X[0]
    bad = marks.copy()
    bad[names.index(MISCLICK[0])] += MISCLICK[1]
    results = {}
    for model in MODELS:
        kw = {"scale": ortho_scale} if model == "orthographic" else {}
        results[model] = _summary(recover(marks, X, model, **kw), truth, root, names)
    misclicked = _summary(recover(bad, X), truth, root, names)
    robust = _summary(recover(bad, X, robust=True), truth, root, names)
    report = {
        "example": {
            "joints": len(names),
            "noise_px": SIGMA_PX,
            "true_viewpoint": truth.viewpoint(root).tolist(),
            "true_P": truth.P.tolist(),
            "orthographic_scale_px_per_m": ortho_scale,
            "misclick": {"joint": MISCLICK[0], "offset_px": list(MISCLICK[1])},
        },
        "models": results,
        "misclicked_plain": misclicked,
        "misclicked_robust": robust,
    }
    if json_output:
        print(json.dumps(report, indent=2))
        return 0
    tv = ", ".join(f"{c:+.3f}" for c in truth.viewpoint(root))
    print("vdanim demo — camera recovery (paper §4.2) on a synthetic mannequin")
    print(f"  {len(names)} joint marks, noise σ = {SIGMA_PX:g} px; true viewpoint ({tv}), "
          f"camera 4 m from the root, focal 2000 px")
    print("\nEach camera model, from the same marks:")
    for model in MODELS:
        _print_summary(results[model], model)
    print(f"\nOne mis-click ({MISCLICK[0]} off by {np.hypot(*MISCLICK[1]):.0f} px), projective:")
    _print_summary(misclicked, "plain")
    _print_summary(robust, "robust=True (RANSAC)")
    return 0
