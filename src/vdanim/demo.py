"""``vdanim demo``: the whole paper on the bundled example, ``examples/mannequin``.

Six pencil sketches of the mannequin from the paper's six directions (front, back, left,
right, top and bottom — the last two close up, in strong perspective), each in its own pose,
the right-hand one with a stretched leg that only a mesh deformation can give, and the marks
clicked on them. The demo copies the example project into the output folder and runs, for
each sketch, camera recovery (§4.2), view-dependent posing (Algorithm 1) and, where there
are point marks, the view-dependent mesh deformation (Algorithm 2); it builds the view sphere
of the six view-dependent models (§5), renders an orbit along the project's camera path in
which the character changes with the view (MP4 and GIF), the match sheet (sketches beside
their key models, paper Fig. 6) and a summary. The pipeline sees only the images and marks;
the ground truth the sketches were drawn from (``ground_truth.json``) is for the tests.

``vdanim demo --camera-only`` runs the older synthetic showcase of the camera engine alone:
the joints of a small mannequin seen by a known camera, marked with pixel noise and one
mis-click, recovered by each camera model and robustly.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np

from vdanim.atomic import atomic_write_text
from vdanim.camera import MODELS, Camera, describe_viewpoint, recover
from vdanim.camera.synthetic import mannequin_joints
from vdanim.errors import InputError
from vdanim.export.project_export import export_project
from vdanim.project import PROJECT_FILE, SKETCH_DIR, load_project
from vdanim.project.output import render_animation, render_sheet
from vdanim.render import write_png

__all__ = ["run_demo", "run_camera_showcase", "bundled_example", "DEFAULT_FRAMES",
           "DEFAULT_SIZE"]

DEFAULT_FRAMES = 96   #: frames of the orbit (4 s at 24 fps)
DEFAULT_SIZE = 512    #: frame width and height, pixels
STRIP_FRAMES = 6      #: frames in the still strip (strip.png)


def bundled_example() -> Path:
    """The example project folder of a source checkout (``examples/mannequin``)."""
    return Path(__file__).resolve().parents[2] / "examples" / "mannequin"


class _Print:
    def __init__(self, out: Any, json_output: bool) -> None:
        self.out = out
        self.json = json_output if out is None else out.json

    def line(self, text: str = "") -> None:
        if self.out is not None:
            self.out.line(text)
        elif not self.json:
            print(text, flush=True)


def run_demo(json_output: bool = False, *, out_dir: str | Path = "out/demo",
             camera_only: bool = False, frames: int | None = None, size: int | None = None,
             example: str | Path | None = None, out: Any = None, progress: bool | None = None
             ) -> int:
    """Run the demo, write its files to ``out_dir`` and print a report (JSON with
    ``json_output``, or into ``out``, the CLI's collector). Returns the exit code (0)."""
    if camera_only:
        return run_camera_showcase(json_output, out=out)

    pr = _Print(out, json_output)
    t_start = time.perf_counter()
    src = Path(example) if example is not None else bundled_example()
    if not (src / PROJECT_FILE).is_file():
        raise InputError(f"the example project {src} is missing (it ships with the source "
                         "repository); pass --example FOLDER, or regenerate it with "
                         "`python examples/make_mannequin_example.py`")
    frames = DEFAULT_FRAMES if frames is None else int(frames)
    size = DEFAULT_SIZE if size is None else int(size)
    if frames < 2:
        raise InputError(f"--frames must be ≥ 2, got {frames}")
    if not 16 <= size <= 4096:
        raise InputError(f"--size must be 16–4096 pixels, got {size}")
    out_dir = Path(out_dir)
    work = out_dir / "project"
    work.mkdir(parents=True, exist_ok=True)
    shutil.copy2(src / PROJECT_FILE, work / PROJECT_FILE)
    shutil.copytree(src / SKETCH_DIR, work / SKETCH_DIR, dirs_exist_ok=True)

    proj = load_project(work)
    pr.line(f"vdanim demo — the view-dependent animation pipeline on {src.name!r}: "
            f"{len(proj.sketches)} sketches")
    t0 = time.perf_counter()
    built = proj.build()
    t_build = time.perf_counter() - t0
    reports = {(r.sketch, r.stage): r for r in built.reports}
    rows = []
    pr.line(f"{'sketch':<8} {'camera':<17} {'cam rms':>8} {'pose rms':>9} {'deform rms':>11}"
            "  key viewpoint")
    for name, m in built.models.items():
        c, p, d = (reports[name, st] for st in ("camera", "pose", "deformation"))
        rows.append({"sketch": name, "camera_model": c.info["model"],
                     "camera_rms_px": c.rms_px, "camera_marks": len(c.residuals),
                     "pose_rms_px": p.rms_px, "pose_marks": len(p.residuals),
                     "deformation_rms_px": d.rms_px if d.residuals else None,
                     "point_marks": len(d.residuals), "viewpoint": m.viewpoint.tolist(),
                     "unreachable": p.info.get("unreachable", []),
                     "requested_camera_model": c.info.get("requested_model", c.info["model"]),
                     "viewpoint_words": describe_viewpoint(m.viewpoint),
                     "bone_scales": p.info.get("bone_scales", {}),
                     "silhouette_iou": d.info.get("iou"),
                     "silhouette_iou_before": d.info.get("iou_before"),
                     "warnings": [f"{r.stage}: {w}" for r in (c, p, d) for w in r.warnings]})
        dtext = (f"{d.rms_px:8.2f} px" if d.residuals else
                 f"IoU {d.info['iou']:.2f}".rjust(11) if "iou" in d.info else f"{'—':>11}")
        pr.line(f"{name:<8} {c.info['model']:<17} {c.rms_px:5.2f} px {p.rms_px:6.2f} px "
                f"{dtext}  ({', '.join(f'{v:+.2f}' for v in m.viewpoint)})"
                + f" {describe_viewpoint(m.viewpoint)}")
        for w in rows[-1]["warnings"]:
            pr.line(f"{'':<8} warning: {w}")
    sph = built.sphere
    pr.line(f"view sphere: {sph.n_keys} key viewpoints, {sph.kind} triangulation "
            f"({0 if sph.triangulation is None else len(sph.triangulation.simplices)} "
            f"triangles); built in {t_build:.1f} s")

    # the orbit: the character changes with the view
    weights_log: list[dict[str, Any]] = []
    strip_at = set((np.arange(STRIP_FRAMES) * frames // STRIP_FRAMES).tolist())  # even in time
    strip: list[np.ndarray] = []
    names = list(built.models)

    def on_frame(i: int, frame: Any, img: np.ndarray) -> None:
        if i in strip_at:
            strip.append(img)
            idx, w = sph.weights(frame.viewpoint)
            order = np.argsort(-w)
            weights_log.append({"frame": i, "time": frame.time,
                                "weights": {names[int(idx[k])]: float(w[k])
                                            for k in order if w[k] > 0.005}})

    t0 = time.perf_counter()
    written = render_animation(proj, built, out_dir, size=(size, size), frames=frames,
                               formats=("mp4", "gif"), gif_width=min(size, 320),
                               progress=progress, frame_callback=on_frame)
    t_render = time.perf_counter() - t0
    strip_path = out_dir / "strip.png"
    write_png(strip_path, np.concatenate(strip, axis=1))
    t0 = time.perf_counter()
    sheet = render_sheet(proj, built, out_dir / "match_sheet.png", panel=min(size, 320),
                         columns=2)
    t_sheet = time.perf_counter() - t0
    # the shot leaves vdanim: both glTF forms (docs/export.md)
    t0 = time.perf_counter()
    exports = {form: export_project(proj, out_dir / name, form, built=built)
               for form, name in (("baked", "mannequin.glb"), ("rigged", "mannequin-rigged.glb"))}
    t_export = time.perf_counter() - t0
    pr.line(f"orbit: {written['frames']} frames {size}×{size} along the camera path "
            f"({written['seconds_of_animation']:.1f} s of animation) rendered in "
            f"{t_render:.1f} s; the blend of key models seen along it:")
    for w in weights_log:
        pr.line(f"  t = {w['time']:4.2f} s  "
                + ", ".join(f"{k} {v:.2f}" for k, v in w["weights"].items()))
    for form, rep in exports.items():
        pr.line(f"exported the {form} form: {rep.files[-1]} ({rep.bytes / 1e6:.2f} MB)")
    total = time.perf_counter() - t_start
    summary = {
        "example": str(src), "project": str(work), "sketches": rows,
        "view_sphere": {"keys": sph.n_keys, "kind": sph.kind},
        "orbit": {"frames": written["frames"], "size": [size, size], "fps": written["fps"],
                  "weights_along_the_orbit": weights_log},
        "files": {"mp4": written["mp4"], "gif": written["gif"], "match_sheet": sheet["sheet"],
                  "strip": str(strip_path), "summary": str(out_dir / "summary.json"),
                  "gltf_baked": str(exports["baked"].files[-1]),
                  "gltf_rigged": str(exports["rigged"].files[-1])},
        "seconds": {"build": t_build, "render": t_render, "sheet": t_sheet,
                    "export": t_export, "total": total},
    }
    atomic_write_text(out_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
    pr.line(f"wrote {out_dir}/: animation.mp4, animation.gif, match_sheet.png, strip.png, "
            f"mannequin.glb, mannequin-rigged.glb, summary.json  ({total:.1f} s)")
    if out is not None:
        out.data.update(summary)
    elif json_output:
        print(json.dumps(summary, indent=2))
    return 0


# ------------------------------------------------------------------------------------------
# the synthetic camera showcase (--camera-only)
# ------------------------------------------------------------------------------------------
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


def _print_summary(pr: _Print, s: dict, label: str) -> None:
    K = np.array(s["K"])
    v = ", ".join(f"{c:+.3f}" for c in s["viewpoint"])
    intr = (f"focal {K[0, 0]:.0f}×{K[1, 1]:.0f} px, principal point ({K[0, 2]:.0f}, "
            f"{K[1, 2]:.0f})" if s["model"] == "projective"
            else f"scale {K[0, 0]:.1f}×{K[1, 1]:.1f} px/m, skew {K[0, 1]:.2f}")
    pr.line(f"  {label:<24} rms {s['rms_px']:6.2f} px   viewpoint ({v})   "
            f"error {s['viewpoint_error_deg']:5.2f}°   {s['iterations']:2d} it")
    pr.line(f"  {'':<24} {intr}")
    if s["rejected"]:
        pr.line(f"  {'':<24} rejected marks: {', '.join(s['rejected'])}")


def run_camera_showcase(json_output: bool = False, *, out: Any = None) -> int:
    """The camera engine alone on a synthetic example; print a report (or JSON). Returns 0."""
    pr = _Print(out, json_output)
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
    if out is not None:
        out.data.update(report)
    elif json_output:
        print(json.dumps(report, indent=2))
        return 0
    tv = ", ".join(f"{c:+.3f}" for c in truth.viewpoint(root))
    pr.line("vdanim demo --camera-only — camera recovery (paper §4.2) on a synthetic mannequin")
    pr.line(f"  {len(names)} joint marks, noise σ = {SIGMA_PX:g} px; true viewpoint ({tv}), "
            f"camera 4 m from the root, focal 2000 px")
    pr.line("\nEach camera model, from the same marks:")
    for model in MODELS:
        _print_summary(pr, results[model], model)
    pr.line(f"\nOne mis-click ({MISCLICK[0]} off by {np.hypot(*MISCLICK[1]):.0f} px), "
            "projective:")
    _print_summary(pr, misclicked, "plain")
    _print_summary(pr, robust, "robust=True (RANSAC)")
    return 0
