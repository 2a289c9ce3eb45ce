"""Issue 11, done-when: a property suite (Hypothesis) on the files ``vdanim`` reads from the user
through the CLI, in-process — marks JSON and CSV, COCO and OpenPose keypoint files (read through
the mannequin's built-in mapping or a mutated mapping file) and project.json itself. For every
input the command exits 0 or 2 (a vdanim error, one line, no traceback: never 5); on exit 2
nothing in the project is written (every file's bytes are as before, no temporary file is
left); and no file is opened outside the project, the files named on the command line (a
symlink the user names is followed: it is their choice), their folder and the installed
mannequin (checked by an ``open`` audit hook, :mod:`_audit`).

The inputs are mutations of valid files (a value replaced deep inside by another JSON value,
lures for paths such as ``../outside/secret.json`` or ``/etc/passwd`` included) and raw
bytes. Runs are derandomised; ``VDANIM_FUZZ_EXAMPLES`` sets how many per test (default 60),
``VDANIM_FUZZ_RANDOM=1`` gives other examples.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from _audit import assert_opened_only_inside, opened_files
from project_helpers import marks_for, run, write_png
from vdanim.atomic import TEMP_TAG
from vdanim.cli import EXIT_BAD_INPUT, EXIT_OK
from vdanim.io.mannequin import asset_path
from vdanim.project import load_project

FUZZ = settings(
    max_examples=int(os.environ.get("VDANIM_FUZZ_EXAMPLES", "60")),
    deadline=None,
    derandomize="VDANIM_FUZZ_RANDOM" not in os.environ,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)

LURES = ["../outside/secret.json", "/etc/passwd", "/proc/self/environ", "/dev/zero",
         "link.png", "pipe.png", "sketches/../../outside/secret.png", "sketches/front.png",
         "character/x.glb", "mannequin", "", "front", "Pelvis", "L_Wrist", "nose"]
json_leaf = st.one_of(
    st.none(), st.booleans(), st.integers(-2**40, 2**40),
    st.sampled_from([-1, 0, 1, 2, 3, 17, 2**31, 2**63, 10**30, 10**400]),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(LURES),
    st.text(max_size=8))
json_value = st.recursive(json_leaf, lambda kids: st.one_of(
    st.lists(kids, max_size=4),
    st.dictionaries(st.sampled_from(["rigid", "joints", "points", "chains", "x", "xy", "point",
                                     "face", "barycentric", "image", "size", "name",
                                     "keypoints", "people", "pose_keypoints_2d", "map"])
                    | st.text(max_size=5), kids, max_size=4)), max_leaves=12)


def _mutate(doc, data):
    """``doc`` with one value somewhere inside replaced by a drawn JSON value (or a key
    removed)."""
    doc = json.loads(json.dumps(doc))
    if not isinstance(doc, dict | list) or not doc:
        return data.draw(json_value, label="value")
    parent, key = None, None
    node = doc
    for _ in range(data.draw(st.integers(0, 5), label="depth")):
        if isinstance(node, dict) and node:
            k = data.draw(st.sampled_from(sorted(node)), label="key")
        elif isinstance(node, list) and node:
            k = data.draw(st.integers(0, len(node) - 1), label="index")
        else:
            break
        parent, key, node = node, k, node[k]
    if parent is None:
        parent, key = doc, data.draw(st.sampled_from(sorted(doc) if isinstance(doc, dict)
                                                     else range(len(doc))), label="top")
    if isinstance(parent, dict) and data.draw(st.booleans(), label="delete"):
        del parent[key]
    else:
        parent[key] = data.draw(json_value, label="value")
    return doc


def _raw(data, valid: bytes) -> bytes:
    """Bytes: the valid file cut, with a byte flipped, or a short random string."""
    kind = data.draw(st.sampled_from(["cut", "flip", "random", "deep", "bom"]), label="raw")
    if kind == "cut":
        return valid[:data.draw(st.integers(0, len(valid)), label="at")]
    if kind == "flip":
        i = data.draw(st.integers(0, len(valid) - 1), label="at")
        return valid[:i] + bytes([data.draw(st.integers(0, 255), label="byte")]) + valid[i + 1:]
    if kind == "deep":
        n = data.draw(st.sampled_from([100, 5000, 100_000]), label="deep")
        return b"[" * n + b"]" * n
    if kind == "bom":
        return b"\xef\xbb\xbf" + valid
    return data.draw(st.binary(max_size=48), label="bytes")


@pytest.fixture(scope="module")
def lair(tmp_path_factory):
    """(project, input folder): a project with one marked sketch; beside it an "outside"
    folder with a secret; in the input folder lures (a symlink out of it, a FIFO)."""
    base = tmp_path_factory.mktemp("clifuzz")
    root, inputs, out = base / "proj", base / "in", base / "outside"
    inputs.mkdir()
    out.mkdir()
    (out / "secret.json").write_text(json.dumps(marks_for("front")))
    write_png(out / "secret.png")
    assert run("new", root)[0] == EXIT_OK
    assert run("add-sketch", root, write_png(inputs / "front.png"), "--name", "front")[0] == 0
    (inputs / "m.json").write_text(json.dumps(marks_for("front")))
    assert run("mark", root, "front", inputs / "m.json")[0] == EXIT_OK
    (root / "sketches" / "link.png").symlink_to(out / "secret.png")
    os.mkfifo(root / "sketches" / "pipe.png")
    (inputs / "link.json").symlink_to(out / "secret.json")
    os.mkfifo(inputs / "pipe.json")
    return root, inputs


def _snapshot(root: Path) -> dict[str, bytes | None]:
    out: dict[str, bytes | None] = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        out[rel] = p.read_bytes() if p.is_file() and not p.is_symlink() and p.suffix != "" \
            and p.stat().st_size < 2**22 else None
    return out


def _check(root: Path, inputs: Path, *argv) -> int:
    """Run ``vdanim argv`` and check the properties; returns the exit code. On success the
    project is put back as it was (for the next example)."""
    before = _snapshot(root)
    with opened_files() as log:
        code, _, err = run(*argv)
    assert code in (EXIT_OK, EXIT_BAD_INPUT), (code, err)
    assert "Traceback" not in err
    named = {Path(os.path.realpath(a)) for a in argv if isinstance(a, Path)}  # the user's files
    assert_opened_only_inside([p for p in log if not p.is_relative_to(inputs) and p not in named
                               and not p.is_relative_to(asset_path().parent)], root)
    assert not [p for p in root.rglob("*") if TEMP_TAG in p.name]
    if code == EXIT_BAD_INPUT:
        assert len(err.strip().splitlines()) == 1, err
        assert _snapshot(root) == before, "a failed command wrote into the project"
    else:
        (root / "project.json").write_bytes(before["project.json"])
    return code


MARKS = marks_for("front")
CHAINS = {**MARKS, "chains": [["L_Elbow", "L_Wrist"]], "camera_model": "affine"}


@FUZZ
@given(data=st.data())
def test_marks_json_fuzz(lair, data):
    root, inputs = lair
    if data.draw(st.booleans(), label="structured"):
        doc = _mutate(data.draw(st.sampled_from([MARKS, CHAINS]), label="base"), data)
        for _ in range(data.draw(st.integers(0, 2), label="more")):
            doc = _mutate(doc, data)
        raw = json.dumps(doc).encode()
    else:
        raw = _raw(data, json.dumps(MARKS).encode())
    (inputs / "f.json").write_bytes(raw)
    name = data.draw(st.sampled_from(["f.json", "f.json", "link.json", "pipe.json",
                                      "missing.json"]), label="file")
    _check(root, inputs, "mark", root, "front", inputs / name,
           *(["--replace"] if data.draw(st.booleans(), label="replace") else []))


def _csv_rows(data) -> str:
    row = st.tuples(st.sampled_from(["rigid", "joint", "point", "kind", "#", "", "Rigid", "x"]),
                    st.sampled_from(["Pelvis", "L_Wrist", "200", "nose", "Pelvs", "", "-1",
                                     "99999999", "a,b", '"q"']),
                    st.sampled_from(["10", "1e12", "nan", "-5", "", "x", "399.5", "1e400"]),
                    st.sampled_from(["20", "inf", "0", "299", "", "y"]))
    rows = data.draw(st.lists(row, max_size=12), label="rows")
    head = "kind,name,x,y\n" if data.draw(st.booleans(), label="header") else ""
    extra = data.draw(st.sampled_from(["", ",extra", "\x00", "\r"]), label="extra")
    return head + "\n".join(",".join(r) + extra for r in rows)


@FUZZ
@given(data=st.data())
def test_marks_csv_fuzz(lair, data):
    root, inputs = lair
    if data.draw(st.booleans(), label="rows"):
        raw = _csv_rows(data).encode()
    else:
        raw = _raw(data, b"kind,name,x,y\nrigid,Pelvis,200,150\njoint,L_Wrist,316,64\n")
    (inputs / "f.csv").write_bytes(raw)
    _check(root, inputs, "mark", root, "front", inputs / "f.csv")


def _coco() -> dict:
    kp = []
    for i in range(17):
        kp += [100.0 + 10 * i, 50.0 + 8 * i, 2]
    return {"images": [{"id": 1, "file_name": "front.png", "width": 400, "height": 300}],
            "annotations": [{"image_id": 1, "keypoints": kp, "num_keypoints": 17}]}


def _openpose(n: int) -> dict:
    kp = []
    for i in range(n):
        kp += [120.0 + 9 * i, 40.0 + 9 * i, 0.9]
    return {"version": 1.3, "people": [{"person_id": [-1], "pose_keypoints_2d": kp}]}


MAPPING = {"map": {"left_shoulder": "L_Shoulder", "right_shoulder": "R_Shoulder",
                   "left_hip": "L_Hip", "right_hip": "R_Hip", "left_wrist": "L_Wrist",
                   "Neck": "Neck", "MidHip": "Pelvis"},
           "rigid": ["L_Hip", "R_Hip", "L_Shoulder", "R_Shoulder"]}


@FUZZ
@given(data=st.data())
def test_keypoint_files_fuzz(lair, data):
    root, inputs = lair
    base = data.draw(st.sampled_from([_coco(), _openpose(25), _openpose(18)]), label="format")
    if data.draw(st.integers(0, 3), label="how"):
        doc = _mutate(base, data)
        raw = json.dumps(doc).encode()
    else:
        raw = _raw(data, json.dumps(base).encode())
    (inputs / "k.json").write_bytes(raw)
    extra = []
    if data.draw(st.booleans(), label="mapping"):
        m = _mutate(MAPPING, data) if data.draw(st.booleans(), label="bad map") else MAPPING
        (inputs / "map.json").write_text(json.dumps(m))
        extra += ["--mapping", inputs / "map.json"]
    if data.draw(st.booleans(), label="person"):
        extra += ["--person", str(data.draw(st.sampled_from([0, 1, -1, 10**9]), label="p"))]
    _check(root, inputs, "mark", root, "front", inputs / "k.json", *extra)


@FUZZ
@given(data=st.data())
def test_project_json_fuzz(lair, data):
    """A mutated project.json: ``status`` and ``mark`` load it — either it is refused in one
    line and nothing is written (the mutated file itself stays as it was), or it loads."""
    root, inputs = lair
    good = (root / "project.json").read_bytes()
    try:
        if data.draw(st.integers(0, 3), label="how"):
            doc = json.loads(good)
            for _ in range(data.draw(st.integers(1, 3), label="mutations")):
                doc = _mutate(doc, data)
            raw = json.dumps(doc).encode()
        else:
            raw = _raw(data, good)
        (root / "project.json").write_bytes(raw)
        command = data.draw(st.sampled_from(["status", "mark"]), label="command")
        argv = ["status", root] if command == "status" else ["mark", root, "front",
                                                            inputs / "m.json"]
        code = _check(root, inputs, *argv)
        if code == EXIT_OK:
            load_project(root)      # what a command accepted, the API loads too
    finally:
        (root / "project.json").write_bytes(good)


def test_the_lair_is_intact(lair):
    root, _ = lair
    assert load_project(root).sketch("front").rigid_marks
