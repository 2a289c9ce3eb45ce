"""A silhouette sketch through the project and the CLI (issue 14): a loose drawing in other
proportions than the mannequin, its figure followed; a mask file beside it overrides the
automatic segmentation and reruns the fit."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from project_helpers import run, run_json
from vdanim.io.outline import mask_path

DRAWINGS = Path(__file__).resolve().parents[1] / "data" / "drawings"
TORSO = ["Pelvis", "Spine1", "Spine3", "Neck", "L_Shoulder", "R_Shoulder", "L_Hip", "R_Hip"]


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    base = tmp_path_factory.mktemp("silhouette")
    root = base / "proj"
    assert run("new", root)[0] == 0
    meta = json.loads((DRAWINGS / "arms_up.json").read_text())
    img = base / "arms_up.png"
    shutil.copy(DRAWINGS / "arms_up.png", img)
    code, out, err = run("add-sketch", root, img, "--view", "front", "--silhouette")
    assert code == 0, err
    assert "outline fitted" in out
    marks = meta["joint_marks"]
    doc = {"rigid": {n: marks[n] for n in TORSO},
           "joints": {n: v for n, v in marks.items() if n not in TORSO}}
    (base / "marks.json").write_text(json.dumps(doc))
    code, _, err = run("mark", root, "arms_up", base / "marks.json")
    assert code == 0, err
    return root


def test_the_deformation_follows_the_drawn_figure(project):
    code, data, err = run_json("deform", project, "--max-rms", "100%")
    assert code == 0, err
    i = data["results"][0]
    assert i["iou"] > i["iou_before"] + 0.05 and i["iou"] >= 0.8, (i["iou_before"], i["iou"])
    assert i["contour_px"] < i["contour_px_before"]
    assert i["silhouette"]["figure"]["source"] != "mask"
    # cached: the same figure is not fitted twice
    code, data, _ = run_json("deform", project, "--max-rms", "100%")
    assert data["results"][0]["cached"]
    code, out, _ = run("deform", project, "--max-rms", "100%")
    assert "silhouette IoU" in out


def test_a_mask_file_overrides_the_segmentation(project, tmp_path):
    root = tmp_path / "proj"
    shutil.copytree(project, root)
    spec = json.loads((root / "project.json").read_text())["sketches"][0]
    assert spec["silhouette"] is True
    truth = np.asarray(Image.open(DRAWINGS / "arms_up_truth.png")) > 0
    Image.fromarray((truth * 255).astype(np.uint8)).save(mask_path(root / spec["image"]))
    code, data, err = run_json("deform", root, "--max-rms", "100%")
    assert code == 0, err
    r = data["results"][0]
    assert not r["cached"]                      # a new mask reruns the fit
    assert r["silhouette"]["figure"]["source"] == "mask"
    assert r["iou"] >= 0.85


def test_the_sheet_draws_the_followed_outline(project, tmp_path):
    root = tmp_path / "proj"
    shutil.copytree(project, root)
    code, data, err = run_json("sheet", root)
    assert code == 0, err
    sheet = np.asarray(Image.open(data["sheet"]).convert("RGB")).astype(int)
    r, g, b = sheet[..., 0], sheet[..., 1], sheet[..., 2]
    blue = (b > 150) & (b - r > 80) & (b - g > 30)       # the figure's edge (FIGURE_EDGE)
    assert blue.sum() > 500


def test_the_flag_is_checked_in_project_json(project, tmp_path):
    root = tmp_path / "proj"
    shutil.copytree(project, root)
    data = json.loads((root / "project.json").read_text())
    data["sketches"][0]["silhouette"] = "yes"
    (root / "project.json").write_text(json.dumps(data))
    code, _, err = run("status", root)
    assert code == 2 and "silhouette" in err and len(err.strip().splitlines()) == 1
