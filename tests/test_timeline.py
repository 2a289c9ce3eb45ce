"""The VDA timeline: IK and view-dependent segments, transitions without jumps, animated
view-dependent models, precomputed frames."""

import numpy as np
import pytest

from vdanim import viewsphere
from vdanim.animation import PoseTrack
from vdanim.camera import Camera
from vdanim.camerapath import CameraKey, KeyframedPath, orbit
from vdanim.deform import KeyDeformation
from vdanim.errors import DegenerateInputError, InputError
from vdanim.io import load_character
from vdanim.pose import Pose
from vdanim.timeline import IKSegment, Timeline, ViewDependentSegment
from vdanim.vdd import Sketch, ViewDependentModel
from vdanim.viewsphere import ViewSphere


@pytest.fixture(scope="module")
def ch():
    return load_character("mannequin")


def _pose(ch, shoulder=0.0, elbow=0.0, dx=0.0):
    sk = ch.skeleton
    p = Pose.rest(sk)
    p.rotations[sk.index("L_Shoulder")] = [0.0, 0.0, shoulder]
    p.rotations[sk.index("R_Elbow")] = [elbow, 0.0, 0.0]
    p.root[0] += dx
    return p


def _bump(ch, seed, size=0.04):
    lat = ch.default_rig.lattice
    rng = np.random.default_rng(seed)
    c = lat.vertices[rng.integers(lat.n_vertices)]
    r = np.linalg.norm(lat.vertices - c, axis=1)
    return KeyDeformation(size * np.exp(-((r / 0.2) ** 2))[:, None] * rng.normal(size=3))


def _root(ch):
    return ch.skeleton.rest_positions[0]


def _vd_models(ch, shift=0.0):
    dirs = [[1, 0, 0], [0, 0, -1], [-1, 0, 0], [0, 1, 0], [0, -1, 0]]
    return [ViewDependentModel(d, _pose(ch, shoulder=0.5 * i - 1.0 + shift), _bump(ch, i))
            for i, d in enumerate(dirs)]


def _timeline(ch, mode):
    """IK [0, 1] → view-dependent [1, 3] → IK [3, 4], the camera orbiting throughout."""
    ik1 = IKSegment(0.0, 1.0, PoseTrack.from_poses(
        [0.0, 1.0], [_pose(ch), _pose(ch, shoulder=0.7, elbow=0.4, dx=0.1)]))
    vd = ViewDependentSegment(1.0, 3.0, [(1.0, _vd_models(ch)), (3.0, _vd_models(ch, 0.3))])
    ik2 = IKSegment(3.0, 4.0, PoseTrack.from_poses(
        [3.5, 4.0], [_pose(ch, elbow=-0.5), _pose(ch, shoulder=-0.3)]))
    cam = orbit(_root(ch), 4.0, elevation_deg=20, start_azimuth_deg=10, turns=0.8, duration=4)
    return Timeline(ch, [ik1, vd, ik2], cam, mode=mode)


@pytest.fixture(scope="module", params=["vertex", "layered"])
def timeline(request, ch):
    return _timeline(ch, request.param)


def _mesh(tl, t):
    return tl.frame(t).vertices.copy()


def _P(frame):
    P = frame.camera.P
    return P / np.linalg.norm(P)


def test_no_jump_at_segment_boundaries(timeline):
    """Approaching a boundary from either side gives the same mesh and camera; the jump over
    a step h shrinks with h, as inside a segment."""
    for T in (1.0, 3.0):
        at = _mesh(timeline, T)
        P = _P(timeline.frame(T))
        for h in (1e-3, 1e-6):
            before, after = _mesh(timeline, T - h), _mesh(timeline, T + h)
            assert np.abs(before - at).max() < 50 * h
            assert np.abs(after - at).max() < 50 * h
            for f in (timeline.frame(T - h), timeline.frame(T + h)):
                assert np.abs(_P(f) - P).max() < 10 * h
        assert timeline.frame(T - 1e-9).segment == timeline.frame(T).segment - 1
        # and the step across the boundary is no bigger than the steps beside it
        h = 1e-3
        across = np.abs(_mesh(timeline, T + h / 2) - _mesh(timeline, T - h / 2)).max()
        beside = max(np.abs(_mesh(timeline, T + 1.5 * h) - _mesh(timeline, T + h / 2)).max(),
                     np.abs(_mesh(timeline, T - h / 2) - _mesh(timeline, T - 1.5 * h)).max())
        assert across < 3 * beside + 1e-9


@pytest.mark.parametrize("ik_times, fade", [((1.5, 2.0), None), ((1.0, 3.5), None),
                                            ((1.5, 2.0), 5.0)])
@pytest.mark.parametrize("mode", ["vertex", "layered"])
def test_no_jump_view_dependent_first_then_ik_then_view_dependent(ch, mode, ik_times, fade):
    """VD [0, 1] → IK [1, 2] → VD [2, 3]: both transitions, the other way round, with
    sharpened spheres and a keyframed camera; also when the IK track's next key (or the
    fade) reaches past the IK segment, so the leftover of the first transition must be gone
    before the second."""
    root = _root(ch)
    vd1 = ViewDependentSegment(0.0, 1.0, [(0.0, _vd_models(ch))], sharpness=3.0)
    ik = IKSegment(1.0, 2.0, PoseTrack.from_poses(list(ik_times), [_pose(ch, elbow=0.6),
                                                                  _pose(ch, shoulder=0.4)]))
    vd2 = ViewDependentSegment(2.0, 3.0, [(2.0, _vd_models(ch, 0.2)), (3.0, _vd_models(ch))])
    cam = KeyframedPath([CameraKey(0.0, root + [3.0, 1.0, 2.0], root, fov_deg=40),
                         CameraKey(1.5, root + [0.5, 1.5, 3.5], root, fov_deg=35),
                         CameraKey(3.0, root + [-3.0, 0.5, 2.0], root, fov_deg=45)])
    tl = Timeline(ch, [vd1, ik, vd2], cam, mode=mode, fade=fade)
    for T in (1.0, 2.0):
        at = _mesh(tl, T)
        P = _P(tl.frame(T))
        for h in (1e-3, 1e-6):
            for t in (T - h, T + h):
                assert np.abs(_mesh(tl, t) - at).max() < 50 * h
                assert np.abs(_P(tl.frame(t)) - P).max() < 10 * h
    # the IK → VD transition key is the IK pose at t = 2, at the camera's viewpoint there
    np.testing.assert_allclose(_mesh(tl, 2.0), ch.posed_vertices(tl._parts[1].track.pose(2.0)),
                               atol=1e-9)


def test_ik_to_view_dependent_transition_key_is_the_last_ik_pose(timeline, ch):
    last = timeline.segments[0].track.pose(1.0)
    np.testing.assert_allclose(_mesh(timeline, 1.0), ch.posed_vertices(last), atol=1e-12)
    sph = timeline._parts[1].spheres[0]
    assert sph.n_keys == 6  # five sketched keys + the transition key
    np.testing.assert_allclose(sph.viewpoints[0], timeline.camera.viewpoint(1.0), atol=1e-12)


def test_view_dependent_to_ik_keys_the_blended_pose_and_fades(timeline, ch):
    ik = timeline._parts[2]
    assert 3.0 in ik.track.times and ik.fade_end == 3.5
    # past the fade the IK segment is the plain posed mesh model
    p = ik.track.pose(3.7)
    np.testing.assert_allclose(_mesh(timeline, 3.7), ch.posed_vertices(p), atol=1e-12)
    assert ik.fade(3.0) == 1.0 and ik.fade(3.25) == 0.5 and ik.fade(3.6) == 0.0


def test_ik_segment_is_slerped_poses(timeline, ch):
    p = timeline.segments[0].track.pose(0.4)
    np.testing.assert_allclose(_mesh(timeline, 0.4), ch.posed_vertices(p), atol=1e-12)
    assert timeline.frame(0.4).kind == "ik"


def test_continuous_inside_the_view_dependent_segment(timeline):
    jumps = []
    for n in (20, 80):
        t = np.linspace(1.0, 3.0, n + 1)
        m = [_mesh(timeline, x) for x in t]
        jumps.append(max(np.abs(a - b).max() for a, b in zip(m, m[1:], strict=False)))
    assert jumps[1] < 0.4 * jumps[0]


def test_animated_view_dependent_models(ch):
    """At a keyframe time, seen from one of its key viewpoints, the mesh is that key."""
    m0, m1 = _vd_models(ch), _vd_models(ch, 0.6)
    vd = ViewDependentSegment(0.0, 2.0, [(0.0, m0), (2.0, m1)])
    root = _root(ch)
    cam = KeyframedPath([CameraKey(0.0, root + [4.0, 0, 0], root, fov_deg=40),
                         CameraKey(2.0, root + [0, 0, -4.0], root, fov_deg=40)],
                        interpolation="slerp")
    for mode in ("vertex", "layered"):
        tl = Timeline(ch, [vd], cam, mode=mode)
        np.testing.assert_allclose(_mesh(tl, 0.0), m0[0].mesh(ch), atol=1e-12)
        np.testing.assert_allclose(_mesh(tl, 2.0), m1[1].mesh(ch), atol=1e-12)
        # halfway in time: the two spheres' results, interpolated
        d = cam.viewpoint(1.0)
        s0 = tl._parts[0].spheres[0].deform(d, mode)
        s1 = tl._parts[0].spheres[1].deform(d, mode)
        mid = _mesh(tl, 1.0)
        if mode == "vertex":
            np.testing.assert_allclose(mid, 0.5 * (s0 + s1), atol=1e-12)
        else:  # poses slerped, offsets averaged: near the vertex average, not equal
            assert np.abs(mid - 0.5 * (s0 + s1)).max() < 0.05


@pytest.mark.parametrize("mode", ["vertex", "layered"])
def test_frames_are_precomputed(ch, monkeypatch, mode):
    """Iterating frames rebuilds no hull, binding, rig, key meshes or key layers."""
    from vdanim import blending, deform, rig
    from vdanim.lattice.model import Lattice

    tl = _timeline(ch, mode)

    def boom(*a, **k):
        raise AssertionError("rebuilt during a frame")

    monkeypatch.setattr(viewsphere, "ConvexHull", boom)
    monkeypatch.setattr(viewsphere, "triangulate_viewpoints", boom)
    monkeypatch.setattr(Lattice, "bind", boom)
    monkeypatch.setattr(rig, "build_lattice", boom)
    monkeypatch.setattr(rig.Rig, "__init__", boom)
    monkeypatch.setattr(deform, "deformed_vertices", boom)
    for cls in (blending.MeshBlender, blending.KeyMeshes, blending.KeyLayers, ViewSphere):
        monkeypatch.setattr(cls, "__init__", boom)
    frames = list(tl.frames(fps=5))
    assert len(frames) == 21 and frames[-1].time == 4.0
    assert {f.kind for f in frames} == {"ik", "view_dependent"}
    f = frames[7]
    np.testing.assert_allclose(f.camera.viewpoint(_root(ch)), f.viewpoint, atol=1e-9)
    out = np.empty_like(f.vertices)
    assert tl.frame(1.4, out=out).vertices is out
    assert tl.frame(3.2, out=out).vertices is out  # also in the fade after a VD segment


def test_entry_sketch_camera_must_match_the_path(ch):
    root = _root(ch)
    names = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "Spine2", "Spine3", "Neck", "L_Collar",
             "R_Collar", "Head"]
    sk_cam = Camera.look_at(root + [2.0, 0.5, 3.0], root, focal_px=1000, image_size=(800, 800))
    sketch = Sketch((800, 800), dict(zip(names, sk_cam.project(ch.marker_positions(names)),
                                         strict=True)))
    ik = IKSegment(0.0, 1.0, PoseTrack.from_poses([0.0], [Pose.rest(ch.skeleton)]))
    vd = ViewDependentSegment(1.0, 2.0, [(1.0, _vd_models(ch)[1:4])], entry_sketch=sketch)
    off = KeyframedPath([CameraKey(0.0, root + [0, 0, 4.0], root, fov_deg=40)])
    with pytest.raises(DegenerateInputError, match="entry sketch"):
        Timeline(ch, [ik, vd], off)
    on = off.with_key(CameraKey.from_camera(1.0, sk_cam, root))
    tl = Timeline(ch, [ik, vd], on)
    np.testing.assert_allclose(tl._parts[1].spheres[0].viewpoints[0],
                               sk_cam.viewpoint(root), atol=1e-9)
    np.testing.assert_allclose(_mesh(tl, 1.0), ch.posed_vertices(Pose.rest(ch.skeleton)),
                               atol=1e-12)


def test_transition_key_on_top_of_a_sketched_key_is_a_clear_error(ch):
    root = _root(ch)
    ik = IKSegment(0.0, 1.0, PoseTrack.from_poses([0.0], [Pose.rest(ch.skeleton)]))
    vd = ViewDependentSegment(1.0, 2.0, [(1.0, _vd_models(ch))])
    cam = KeyframedPath([CameraKey(0.0, root + [4.0, 0, 0], root, fov_deg=40)])  # on key 0
    with pytest.raises(DegenerateInputError, match="transition key"):
        Timeline(ch, [ik, vd], cam)


@pytest.mark.parametrize(
    "segments, match",
    [
        ([], "at least one"),
        (["ik"], "not a segment"),
        ([("ik", 0, 1), ("ik", 1.5, 2)], "consecutive"),
        ([("ik", 0, 2), ("ik", 1, 3)], "consecutive"),    # overlapping
        ([("ik", 1, 2), ("ik", 0, 1)], "consecutive"),    # out of order
        ([("ik", 1, 0)], "before it starts"),
        ([("ik", 1, 1)], "before it starts"),
        ([("ik", np.nan, 1)], "finite"),
        ([("ik", 0, np.inf)], "finite"),
        ([("ik", "0", 1)], "number of seconds"),
        ([("ik", 0, 1), ("vd", 1, 2, 0.5)], "first keyframe"),
        ([("vd", 0, 1, np.nan)], "keyframe 0 time"),
    ],
)
def test_bad_timelines(ch, segments, match):
    track = PoseTrack.from_poses([0.0], [Pose.rest(ch.skeleton)])
    built = []
    for s in segments:
        if s == "ik":
            built.append(s)
        elif s[0] == "ik":
            built.append(IKSegment(s[1], s[2], track))
        else:
            built.append(ViewDependentSegment(s[1], s[2], [(s[3], _vd_models(ch))]))
    with pytest.raises(InputError, match=match):
        Timeline(ch, built, orbit(_root(ch)))


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda ch, tr: IKSegment(0, 1, "track"), "needs a PoseTrack"),
        (lambda ch, tr: IKSegment(0, 1, PoseTrack.from_poses(
            [0.0], [Pose(np.zeros(3), np.zeros((3, 3)))])), "joint rotations"),
        (lambda ch, tr: ViewDependentSegment(0, 1, []), "≥ 1 model"),
        (lambda ch, tr: ViewDependentSegment(0, 1, [(0.0, [])]), "≥ 1 model"),
        (lambda ch, tr: ViewDependentSegment(0, 1, _vd_models(ch)), "keyframe 0 must be"),
        (lambda ch, tr: ViewDependentSegment(0, 1, [(0.0, [[0, 0, 1]])]),
         "not a ViewDependentModel"),
        (lambda ch, tr: ViewDependentSegment(0, 1, [(0.0, _vd_models(ch)),
                                                   (0.0, _vd_models(ch))]), "distinct"),
        (lambda ch, tr: ViewDependentSegment(0, 1, [(0.0, _vd_models(ch)[:3])], base="rest"),
         "base must be a Pose"),
        (lambda ch, tr: ViewDependentSegment(0, 1, [(0.0, _vd_models(ch))], sharpness=-2),
         "sharpness"),
        (lambda ch, tr: ViewDependentSegment(0, 1, [(0.0, _vd_models(ch))],
                                             sharpening="soft"), "sharpening"),
    ],
)
def test_bad_segments(ch, make, match):
    with pytest.raises(InputError, match=match):
        Timeline(ch, [make(ch, None)], orbit(_root(ch)))


def test_bad_timeline_arguments(ch):
    seg = IKSegment(0, 1, PoseTrack.from_poses([0.0], [Pose.rest(ch.skeleton)]))
    vd = ViewDependentSegment(0, 1, [(0.0, _vd_models(ch))])
    ik = IKSegment(1, 2, PoseTrack.from_poses([2.0], [_pose(ch, elbow=0.3)]))
    cam = orbit(_root(ch))
    for fade in (0.0, -1.0, np.nan, "long"):
        with pytest.raises(InputError, match="fade"):
            Timeline(ch, [vd, ik], cam, fade=fade)
    with pytest.raises(InputError, match="dtype"):
        Timeline(ch, [seg], cam, dtype=np.int16)
    with pytest.raises(InputError, match="Character"):
        Timeline(ch.skeleton, [seg], cam)
    with pytest.raises(InputError, match="sequence of IKSegment"):
        Timeline(ch, seg, cam)


def test_frame_times_must_be_in_the_timeline(timeline):
    for t in (-0.5, 4.01, np.inf, np.nan):
        with pytest.raises(InputError, match="outside the timeline|finite"):
            timeline.frame(t)
    with pytest.raises(InputError, match="number of seconds"):
        timeline.frame("1.0")
    assert timeline.frame(4.0 + 1e-12).time == 4.0  # rounding at the end is the end
    for fps in (0.0, -24, np.nan, np.inf, "fast"):
        with pytest.raises(InputError, match="fps"):
            next(timeline.frames(fps))


def test_two_ik_or_two_view_dependent_segments_must_meet(ch):
    """No transition rule joins two segments of one kind: a jump is refused, a meeting allowed."""
    cam = orbit(_root(ch), 4.0, elevation_deg=20, turns=0.5, duration=2)
    a = IKSegment(0, 1, PoseTrack.from_poses([0.0, 1.0], [_pose(ch), _pose(ch, elbow=0.5)]))
    b_jump = IKSegment(1, 2, PoseTrack.from_poses([1.0, 2.0], [_pose(ch), _pose(ch)]))
    with pytest.raises(DegenerateInputError, match="both IK"):
        Timeline(ch, [a, b_jump], cam)
    b_meet = IKSegment(1, 2, PoseTrack.from_poses([1.0, 2.0], [_pose(ch, elbow=0.5),
                                                               _pose(ch)]))
    tl = Timeline(ch, [a, b_meet], cam)
    assert np.abs(_mesh(tl, 1.0 - 1e-6) - _mesh(tl, 1.0)).max() < 1e-4
    v1 = ViewDependentSegment(0, 1, [(0.0, _vd_models(ch))])
    v2 = ViewDependentSegment(1, 2, [(1.0, _vd_models(ch, 0.5))])
    with pytest.raises(DegenerateInputError, match="both view-dependent"):
        Timeline(ch, [v1, v2], cam)
    v2_same = ViewDependentSegment(1, 2, [(1.0, _vd_models(ch))])
    Timeline(ch, [v1, v2_same], cam, mode="layered")


def test_key_deformations_keep_their_lattice_blend(ch):
    """A timeline of dual-quaternion key deformations skins with that blend: at a key the mesh
    is the model's own; mixing blends is an error."""
    ms = [ViewDependentModel(m.viewpoint, m.pose, KeyDeformation(m.deformation.offsets,
                                                                 blend="dual_quaternion"))
          for m in _vd_models(ch)]
    root = _root(ch)
    cam = KeyframedPath([CameraKey(0.0, root + [4.0, 0, 0], root, fov_deg=40)])
    for mode in ("vertex", "layered"):
        tl = Timeline(ch, [ViewDependentSegment(0, 1, [(0.0, ms)])], cam, mode=mode)
        assert tl.blender.blend == "dual_quaternion"
        np.testing.assert_allclose(_mesh(tl, 0.5), ms[0].mesh(ch), atol=1e-12)
    with pytest.raises(InputError, match="mix lattice blends"):
        Timeline(ch, [ViewDependentSegment(0, 1, [(0.0, ms[:2] + _vd_models(ch)[2:])])], cam)


def test_bad_mode_and_camera(ch):
    seg = IKSegment(0, 1, PoseTrack.from_poses([0.0], [Pose.rest(ch.skeleton)]))
    with pytest.raises(InputError, match="blend mode"):
        Timeline(ch, [seg], orbit(), mode="mesh")
    with pytest.raises(InputError, match="CameraPath"):
        Timeline(ch, [seg], Camera.look_at([0, 0, 3.0]))
