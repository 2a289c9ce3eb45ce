"""Real drawings through the project and the CLI (issue 10): keypoint files (COCO, OpenPose),
CSV comments, view hints, the relative --max-rms and its diagnosis, mark --replace."""

from __future__ import annotations

import json

import numpy as np
import pytest

from project_helpers import SIZE, mannequin, run, run_json, write_marks, write_png
from vdanim import camera as camera_mod
from vdanim.camera import Camera
from vdanim.cli import parser
from vdanim.errors import InputError
from vdanim.project import marks as marks_mod
from vdanim.project.diagnose import RmsLimit
from vdanim.project.keypoints import (
    COCO_17,
    MANNEQUIN_MAP,
    MANNEQUIN_RIGID,
    OPENPOSE_BODY_25,
    OPENPOSE_COCO_18,
    KeypointMap,
    read_mapping,
)
from vdanim.project.schema import ProjectError

MANNEQUIN = KeypointMap(MANNEQUIN_MAP, MANNEQUIN_RIGID)


def test_the_cli_choices_are_the_camera_packages():
    # the parser spells them out (it must not import the camera package to print --help)
    assert set(parser.SKETCH_CAMERA_MODELS) == set(camera_mod.MODELS)
    assert set(parser.VIEW_NAMES) == set(camera_mod.VIEWS)


@pytest.mark.parametrize("text, value, unit", [("1%", 1.0, "%"), ("2.5 %", 2.5, "%"),
                                               ("5px", 5.0, "px"), ("5", 5.0, "px")])
def test_max_rms_parses_percent_and_pixels(text, value, unit):
    lim = RmsLimit.parse(text)
    assert (lim.value, lim.unit) == (value, unit)
    assert lim.pixels(400.0) == pytest.approx(value if unit == "px" else value * 4.0)


@pytest.mark.parametrize("text", ["nan", "-1", "0", "inf", "abc", "5 m"])
def test_max_rms_refuses_what_is_not_a_limit(text):
    with pytest.raises(InputError, match="--max-rms"):
        RmsLimit.parse(text)


# --- keypoint files, from the mannequin seen by a known camera -------------------------------

#: a near-front camera, far enough for the weak-perspective family
def _front_camera():
    ch = mannequin()
    root = ch.skeleton.rest_positions[0]
    eye = root + np.array([0.35, 0.15, 6.0])
    return Camera.look_at(eye, root, focal_px=900, image_size=SIZE)


def _joint_pixels():
    """Every mapped mannequin joint's pixel position through the front camera."""
    ch, cam = mannequin(), _front_camera()
    joints = sorted(set(MANNEQUIN_MAP.values()))
    return dict(zip(joints, cam.project(ch.marker_positions(joints)), strict=True))


def _coco_doc(extra_person=False):
    px = _joint_pixels()
    kp = []
    for name in COCO_17:
        joint = MANNEQUIN_MAP.get(name)
        if joint is None:        # face keypoints: present, but no joint of the mannequin
            kp += [200.0, 40.0, 2]
        else:
            kp += [float(px[joint][0]), float(px[joint][1]), 2]
    anns = [{"image_id": 1, "keypoints": kp, "num_keypoints": 17}]
    if extra_person:   # a second, smaller annotation with most keypoints unlabelled (v = 0)
        anns.append({"image_id": 1, "keypoints": [0, 0, 0] * 15 + [5, 5, 2, 6, 6, 2],
                     "num_keypoints": 2})
    return {"images": [{"id": 1, "width": SIZE[0], "height": SIZE[1]}], "annotations": anns}


def _openpose_doc(names):
    px = _joint_pixels()
    flat = []
    for name in names:
        joint = MANNEQUIN_MAP.get(name)
        if name == "MidHip":
            joint = "Pelvis"
        if joint is None:
            flat += [0.0, 0.0, 0.0]   # not detected
        else:
            flat += [float(px[joint][0]), float(px[joint][1]), 0.9]
    return {"version": 1.3, "people": [{"pose_keypoints_2d": flat}]}


def test_coco_keypoints_become_rigid_and_joint_marks(tmp_path):
    f = tmp_path / "kp.json"
    f.write_text(json.dumps(_coco_doc(extra_person=True)))
    up = marks_mod.read_marks_file(f, mapping=MANNEQUIN)
    px = _joint_pixels()
    assert up.format == "coco" and up.people == 2 and up.person == 0   # the fuller person
    assert up.image_size == SIZE
    assert set(up.rigid) == {"L_Hip", "R_Hip", "L_Shoulder", "R_Shoulder"}
    assert {"L_Wrist", "R_Ankle", "L_Elbow"} <= set(up.joints)
    for name, xy in {**up.rigid, **up.joints}.items():
        np.testing.assert_allclose(xy, px[name], atol=1e-9)
    # the face keypoints are listed, never guessed onto a joint
    assert set(up.unmapped) == {"nose", "left_eye", "right_eye", "left_ear", "right_ear"}


@pytest.mark.parametrize("names", [OPENPOSE_BODY_25, OPENPOSE_COCO_18],
                         ids=["body25", "coco18"])
def test_openpose_gives_the_same_marks_as_coco(tmp_path, names):
    f = tmp_path / "op.json"
    f.write_text(json.dumps(_openpose_doc(names)))
    up = marks_mod.read_marks_file(f, mapping=MANNEQUIN)
    assert up.format == ("openpose-body25" if len(names) == 25 else "openpose-coco18")
    px = _joint_pixels()
    for name, xy in {**up.rigid, **up.joints}.items():
        np.testing.assert_allclose(xy, px[name], atol=1e-9)
    assert "Neck" in up.rigid and "L_Knee" in up.joints
    assert ("Pelvis" in up.rigid) == (len(names) == 25)   # MidHip exists only in BODY_25


def test_a_keypoint_file_without_a_mapping_says_how_to_give_one(tmp_path):
    f = tmp_path / "kp.json"
    f.write_text(json.dumps(_coco_doc()))
    with pytest.raises(ProjectError, match="--mapping"):
        marks_mod.read_marks_file(f, mapping=None)


def test_a_mapping_file_is_checked(tmp_path):
    m = read_mapping({"map": {"left_wrist": "hand_L"}, "rigid": ["hip"]}, "map.json")
    assert m.map == {"left_wrist": "hand_L"} and m.rigid == ("hip",)
    with pytest.raises(ProjectError, match="unknown field"):
        read_mapping({"map": {}, "joints": {}}, "map.json")
    with pytest.raises(ProjectError, match="must be a joint name"):
        read_mapping({"map": {"left_wrist": 3}}, "map.json")
    with pytest.raises(ProjectError, match="JSON object"):
        read_mapping(["left_wrist"], "map.json")
    # two keypoints onto one joint is refused, naming both
    f = tmp_path / "kp.json"
    f.write_text(json.dumps(_coco_doc()))
    clash = KeypointMap({"left_wrist": "L_Wrist", "right_wrist": "L_Wrist"}, ())
    with pytest.raises(ProjectError, match="two keypoints to one joint"):
        marks_mod.read_marks_file(f, mapping=clash)


def test_csv_comments_and_blank_lines_are_skipped(tmp_path):
    f = tmp_path / "m.csv"
    f.write_text("# marks of the front sketch\n"
                 "kind,name,x,y\n"
                 "\n"
                 "rigid,Pelvis,10,20   # the hips' centre\n"
                 "  # a comment after spaces\n"
                 "joint,L_Wrist,30.5,40\n")
    up = marks_mod.read_marks_file(f)
    assert up.rigid == {"Pelvis": (10.0, 20.0)}
    assert up.joints == {"L_Wrist": (30.5, 40.0)}


def _new_project(tmp_path, *add_args):
    root = tmp_path / "proj"
    assert run("new", root)[0] == 0
    img = write_png(tmp_path / "blank.png")
    code, out, err = run("add-sketch", root, img, "--name", "front", *add_args)
    assert code == 0, err
    return root


def _sketch_entry(root):
    data = json.loads((root / "project.json").read_text())
    return data["sketches"][0]


def test_marks_from_a_coco_file_recover_the_camera(tmp_path):
    root = _new_project(tmp_path, "--view", "front")
    f = tmp_path / "kp.json"
    f.write_text(json.dumps(_coco_doc()))
    code, out, err = run("mark", root, "front", f)
    assert code == 0, err
    assert "coco" in out.lower() and "nose" in out    # the left-out keypoints are named
    code, data, err = run_json("camera", root)
    assert code == 0, err
    res = data["results"][0]
    assert res["marks"] == 4 and res["view"]["hint"] == "front"
    # the recovered viewpoint is the camera's (6 m away, 3.6° right and 1.4° above)
    truth = _front_camera()
    ch = mannequin()
    want = truth.viewpoint(ch.skeleton.rest_positions[0])
    got = np.asarray(res["viewpoint"])
    angle = np.degrees(np.arccos(np.clip(got @ want, -1, 1)))
    assert angle < 3.0, (angle, res["viewpoint_words"])
    assert res["viewpoint_words"].startswith("front")


def test_view_hints_are_saved_and_checked(tmp_path):
    root = _new_project(tmp_path, "--view", "0,0.2,1", "--view-tolerance", "20")
    s = _sketch_entry(root)
    np.testing.assert_allclose(s["view"], [0, 0.2, 1])
    assert s["view_tolerance_deg"] == 20
    code, out, err = run("add-sketch", root, tmp_path / "blank.png", "--name", "x",
                         "--view", "sideways")
    assert code == 2 and "front" in err and "sideways" in err and len(err.splitlines()) == 1


def test_mark_replace_without_a_camera_model_resets_it(tmp_path):
    root = _new_project(tmp_path, "--camera-model", "projective")
    assert _sketch_entry(root)["camera_model"] == "projective"
    assert run("mark", root, "front", write_marks(tmp_path, "front"))[0] == 0
    assert _sketch_entry(root)["camera_model"] == "projective"    # a plain mark keeps it
    code, _, err = run("mark", root, "front", write_marks(tmp_path, "front"), "--replace")
    assert code == 0, err
    assert _sketch_entry(root)["camera_model"] == "auto"


def test_a_failing_check_names_the_misclicked_mark(tmp_path):
    root = _new_project(tmp_path, "--camera-model", "projective")
    marks = json.loads(write_marks(tmp_path, "front").read_text())
    marks["rigid"]["Head"][0] += 40.0          # one wrong click, 40 px off
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(marks))
    assert run("mark", root, "front", f)[0] == 0
    code, data, err = run_json("camera", root, "--max-rms", "0.5px")
    assert code == 1 and not data["ok"]
    why = json.dumps(data["why"])
    assert "Head" in why and "click" in why.lower()
    # the same marks pass a loose limit, in either unit
    assert run("camera", root, "--max-rms", "100px")[0] == 0
    assert run("camera", root, "--max-rms", "50%")[0] == 0
    code, _, err = run("camera", root, "--max-rms", "nan")
    assert code == 2 and "--max-rms" in err
