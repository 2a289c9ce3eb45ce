"""Camera paths: slerp closed forms, keys hit exactly, C¹ smoothness, presets."""

import numpy as np
import pytest

from vdanim.camera import Camera
from vdanim.camerapath import (
    CameraKey,
    CameraState,
    KeyframedPath,
    OrbitPath,
    crane,
    freeze_frame,
    orbit,
    slerp_directions,
    smoothstep,
    sphere_exp,
    sphere_log,
)
from vdanim.errors import DegenerateInputError, InputError


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _angle(a, b):
    return np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b))


def test_slerp_closed_forms():
    x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    np.testing.assert_allclose(slerp_directions(x, y, 0.5), _unit([1, 1, 0]), atol=1e-15)
    np.testing.assert_allclose(slerp_directions(x, y, 0.0), x, atol=1e-15)
    np.testing.assert_allclose(slerp_directions(x, y, 1.0), y, atol=1e-15)
    t = np.linspace(0, 1, 9)
    d = slerp_directions(x, y, t)  # vectorised over t
    np.testing.assert_allclose(d, np.stack([np.cos(t * np.pi / 2), np.sin(t * np.pi / 2),
                                            0 * t], axis=1), atol=1e-15)
    # constant angular speed on a generic pair, also for a tiny angle
    rng = np.random.default_rng(0)
    for eps in (1.0, 1e-5, 1e-11):
        a = _unit(rng.normal(size=3))
        b = _unit(a + eps * rng.normal(size=3))
        om = _angle(a, b)
        for s in (0.25, 0.7):
            p = slerp_directions(a, b, s)
            assert abs(np.linalg.norm(p) - 1) < 1e-14
            assert abs(_angle(a, p) - s * om) < 1e-12 * max(1, om) + 1e-15
    with pytest.raises(DegenerateInputError, match="opposite"):
        slerp_directions(x, -x, 0.5)


def test_slerp_normalises_non_unit_directions():
    x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    np.testing.assert_allclose(slerp_directions(3 * x, 0.5 * y, 0.5), _unit([1, 1, 0]),
                               atol=1e-15)
    np.testing.assert_allclose(sphere_log(2 * x, 5 * y), [0, np.pi / 2, 0], atol=1e-15)


def test_sphere_log_exp_roundtrip():
    rng = np.random.default_rng(1)
    for _ in range(20):
        u, v = _unit(rng.normal(size=3)), _unit(rng.normal(size=3))
        w = sphere_log(u, v)
        assert abs(np.dot(w, u)) < 1e-12
        assert abs(np.linalg.norm(w) - _angle(u, v)) < 1e-12
        np.testing.assert_allclose(sphere_exp(u, w), v, atol=1e-12)


def test_smoothstep():
    np.testing.assert_allclose(smoothstep([0, 0.5, 1, -1, 2]), [0, 0.5, 1, 0, 1])


def _keys(fov=True):
    eyes = [[0, 1, 4], [3, 2, 1], [1, 0.5, -3], [-3, 1, -1], [-2, 3, 2]]
    targets = [[0, 1, 0], [0, 1.1, 0], [0.2, 1, 0], [0, 0.9, 0.1], [0, 1, 0]]
    out = []
    for i, (e, g) in enumerate(zip(eyes, targets, strict=True)):
        kw = {"fov_deg": 30 + 5 * i} if fov else {"scale": 100 + 20 * i}
        out.append(CameraKey(0.7 * i + 0.1 * i * i, e, g, **kw))
    return out


@pytest.mark.parametrize("interpolation", ["slerp", "smooth"])
@pytest.mark.parametrize("fov", [True, False])
def test_path_passes_through_every_key(interpolation, fov):
    keys = _keys(fov)
    path = KeyframedPath(keys, interpolation=interpolation)
    for k in keys:
        st = path.state(k.time)
        np.testing.assert_allclose(st.target, k.target, atol=1e-12)
        np.testing.assert_allclose(st.viewpoint, _unit(k.eye - k.target), atol=1e-12)
        if fov:
            np.testing.assert_allclose(st.eye, k.eye, atol=1e-12)
            assert abs(st.fov_deg - k.fov_deg) < 1e-9
        else:
            assert abs(st.scale - k.scale) < 1e-9
        cam = path.camera(k.time)
        assert cam.is_affine == (not fov)
        # the convention: Camera.viewpoint points from the target toward the camera
        np.testing.assert_allclose(cam.viewpoint(k.target), st.viewpoint, atol=1e-9)


def test_slerp_mode_is_slerp_of_directions_and_geometric_distance():
    k0 = CameraKey(0.0, [0, 0, 2], fov_deg=40)
    k1 = CameraKey(2.0, [8, 0, 0], fov_deg=40)
    path = KeyframedPath([k0, k1], interpolation="slerp")
    st = path.state(1.0)
    np.testing.assert_allclose(st.viewpoint, _unit([1, 0, 1]), atol=1e-14)
    assert abs(st.distance - 4.0) < 1e-12  # √(2·8): distances interpolate in log space
    # held constant outside [start, end]
    np.testing.assert_allclose(path.state(-5).eye, k0.eye)
    np.testing.assert_allclose(path.state(9).eye, k1.eye)


def _velocity(path, t, h=1e-6):
    return (path.viewpoint(t + h) - path.viewpoint(t - h)) / (2 * h), \
        (path.viewpoint(t) - path.viewpoint(t - h)) / h, (path.viewpoint(t + h) -
                                                           path.viewpoint(t)) / h


def test_smooth_mode_is_c1_at_keys_and_slerp_mode_is_not():
    keys = _keys()
    smooth = KeyframedPath(keys, interpolation="smooth")
    kinked = KeyframedPath(keys, interpolation="slerp")
    for k in keys[1:-1]:
        _, left, right = _velocity(smooth, k.time)
        assert np.linalg.norm(left - right) < 1e-4 * np.linalg.norm(left)
        _, left, right = _velocity(kinked, k.time)
        assert np.linalg.norm(left - right) > 0.05 * np.linalg.norm(left)
    # the eye distance and the fov are C¹ too
    for k in keys[1:-1]:
        h = 1e-6
        d = [smooth.state(k.time + s).distance for s in (-h, 0, h)]
        assert abs((d[1] - d[0]) - (d[2] - d[1])) < 1e-4 * h + 1e-10


def test_smooth_path_stays_on_the_sphere_and_builds_cameras():
    path = KeyframedPath(_keys())
    for t in np.linspace(path.start, path.end, 37):
        st = path.state(t)
        assert abs(np.linalg.norm(st.viewpoint) - 1) < 1e-12
        cam = st.camera()
        np.testing.assert_allclose(cam.project(st.target), np.array(st.image_size) / 2,
                                   atol=1e-6)


def test_orbit_closed_form():
    path = orbit([0, 1, 0], 5.0, elevation_deg=30, start_azimuth_deg=0, turns=1, duration=4)
    for t in np.linspace(0, 4, 9):
        a = np.radians(90 * t)
        e = np.radians(30)
        vp = np.array([np.cos(e) * np.sin(a), np.sin(e), np.cos(e) * np.cos(a)])
        np.testing.assert_allclose(path.viewpoint(t), vp, atol=1e-12)
        assert abs(path.state(t).distance - 5) < 1e-12
        np.testing.assert_allclose(path.camera(t).viewpoint([0, 1, 0]), vp, atol=1e-9)
    # azimuth 0 is the character's front (+Z)
    np.testing.assert_allclose(path.viewpoint(0.0), [0, 0.5, np.sqrt(3) / 2], atol=1e-12)


def test_freeze_frame_eases_in_and_out():
    path = freeze_frame([0, 1, 0], 3.0, arc_deg=180, duration=2.0)
    h = 1e-4
    v0 = np.linalg.norm(path.viewpoint(h) - path.viewpoint(0)) / h
    vmid = np.linalg.norm(path.viewpoint(1 + h) - path.viewpoint(1)) / h
    v1 = np.linalg.norm(path.viewpoint(2) - path.viewpoint(2 - h)) / h
    assert v0 < 1e-2 * vmid and v1 < 1e-2 * vmid
    np.testing.assert_allclose(path.viewpoint(2.0), [0, 0, -1], atol=1e-12)  # half way round
    assert abs(path.viewpoint(1.0)[1]) < 1e-12  # at the subject's height throughout


def test_crane_goes_top_to_bottom_over_the_pole():
    path = crane([0, 1, 0], 4.0, top_deg=90, bottom_deg=-20, duration=3)
    np.testing.assert_allclose(path.viewpoint(0), [0, 1, 0], atol=1e-12)
    elev = [np.degrees(np.arcsin(path.viewpoint(t)[1])) for t in np.linspace(0, 3, 31)]
    assert abs(elev[-1] + 20) < 1e-9 and np.all(np.diff(elev) <= 1e-12)
    cam = path.camera(0.0)  # looking straight down: the up vector must not degenerate
    np.testing.assert_allclose(cam.viewpoint([0, 1, 0]), [0, 1, 0], atol=1e-9)


def test_affine_orbit():
    path = orbit(radius=10, scale=120.0, fov_deg=None, model="orthographic")
    cam = path.camera(1.0)
    assert cam.is_affine
    np.testing.assert_allclose(cam.viewpoint(np.zeros(3)), path.viewpoint(1.0), atol=1e-12)


@pytest.mark.parametrize("affine", [False, True])
def test_key_from_a_recovered_camera_keeps_its_viewpoint(affine):
    target = np.array([0.0, 1.0, 0.0])
    if affine:
        cam = Camera.affine_look_at(_unit([1, 0.5, 2]), target, scale=150.0,
                                    image_size=(800, 600), model="weak_perspective")
    else:
        cam = Camera.look_at([2, 2, 3], target, focal_px=900, image_size=(800, 600))
    key = CameraKey.from_camera(1.5, cam, target)
    path = KeyframedPath([key, CameraKey(3.0, [0, 1, 5], target,
                                         **({"scale": 100.0} if affine else {"fov_deg": 40}))],
                         image_size=(800, 600), model="weak_perspective" if affine else None)
    again = path.camera(1.5)
    np.testing.assert_allclose(again.viewpoint(target), cam.viewpoint(target), atol=1e-9)
    X = np.random.default_rng(2).normal(size=(5, 3)) * 0.3 + target
    np.testing.assert_allclose(again.project(X), cam.project(X), atol=1e-6)


def test_with_key_replaces_and_adds():
    path = KeyframedPath(_keys())
    t1 = path.keys[1].time
    p2 = path.with_key(CameraKey(t1, [0, 5, 5], [0, 1, 0], fov_deg=50))
    np.testing.assert_allclose(p2.state(t1).eye, [0, 5, 5], atol=1e-12)
    assert len(p2.keys) == len(path.keys)
    p3 = path.with_key(CameraKey(0.5, [0, 5, 5], [0, 1, 0], fov_deg=50))
    assert len(p3.keys) == len(path.keys) + 1
    np.testing.assert_allclose(p3.state(0.5).eye, [0, 5, 5], atol=1e-12)


@pytest.mark.parametrize(
    "make, err, match",
    [
        (lambda: KeyframedPath([]), InputError, "at least one"),
        (lambda: KeyframedPath(_keys(), interpolation="cubic"), InputError, "interpolation"),
        (lambda: KeyframedPath([_keys()[0], _keys(False)[1]]), InputError, "mix"),
        (lambda: KeyframedPath([CameraKey(0, [0, 0, 1], fov_deg=40),
                                CameraKey(0, [1, 0, 0], fov_deg=40)]), InputError, "distinct"),
        (lambda: KeyframedPath([CameraKey(0, [0, 0, 1], fov_deg=40),
                                CameraKey(1, [0, 0, -1], fov_deg=40)]),
         DegenerateInputError, "opposite"),
        (lambda: CameraKey(0, [0, 0, 0], fov_deg=40), DegenerateInputError, "eye equals"),
        (lambda: CameraKey(0, [0, 0, 1]), InputError, "exactly one"),
        (lambda: CameraKey(0, [0, 0, 1], fov_deg=200), InputError, "fov_deg"),
        (lambda: OrbitPath(np.zeros(3), 1.0, (0, 1), (0, 0), easing="bouncy"), InputError,
         "easing"),
        (lambda: orbit(radius=-1.0), InputError, "radius"),
        (lambda: crane(top_deg=10, bottom_deg=20), InputError, "bottom_deg"),
        (lambda: crane(top_deg=np.nan), InputError, "top_deg must be finite"),
        (lambda: KeyframedPath([1, 2]), InputError, "must be CameraKey"),
        (lambda: KeyframedPath(CameraKey(0, [0, 0, 1], fov_deg=40)), InputError, "list of"),
        (lambda: KeyframedPath([CameraKey(0, [0, 0, 1], fov_deg=40)], image_size=(0, 10)),
         InputError, "image_size"),
        (lambda: KeyframedPath([CameraKey(0, [0, 0, 1], fov_deg=40)], image_size="ab"),
         InputError, "image_size"),
        (lambda: KeyframedPath([CameraKey(0, [0, 0, 1], scale=40)], model="fisheye"),
         InputError, "camera model"),
        (lambda: KeyframedPath([CameraKey(0, [0, 0, 1], fov_deg=40)]).state(np.nan),
         InputError, "t must be finite"),
        (lambda: KeyframedPath([CameraKey(0, [0, 0, 1], fov_deg=40)]).state("0"),
         InputError, "t must be a number"),
        (lambda: CameraKey(np.nan, [0, 0, 1], fov_deg=40), InputError, "time must be finite"),
        (lambda: CameraKey(0, [0, 0, 1], fov_deg=np.nan), InputError, "fov_deg"),
        (lambda: CameraKey(0, [0, 0, 1], fov_deg=40, up=[0, 0, 0]), InputError, "zero vector"),
        (lambda: CameraKey(0, [0, 0, 1], fov_deg=40, up=[0, 0, 2]), DegenerateInputError,
         "parallel"),
        (lambda: CameraKey(0, [0, np.nan, 1], fov_deg=40), InputError, "NaN"),
        (lambda: orbit(radius=np.nan), InputError, "radius"),
        (lambda: orbit(duration=-1.0), InputError, "after start"),
        (lambda: orbit(duration=np.nan), InputError, "duration must be finite"),
        (lambda: orbit(elevation_deg=np.nan), InputError, "elevation_deg must be finite"),
        (lambda: orbit(turns="two"), InputError, "turns must be a number"),
        (lambda: orbit(model="fisheye"), InputError, "camera model"),
        (lambda: orbit(fov_deg=500), InputError, "fov_deg"),
        (lambda: orbit(scale=100), InputError, "exactly one"),
        (lambda: orbit(scale=100, fov_deg=None), InputError, "needs fov_deg"),
        (lambda: orbit(fov_deg=None, scale=-1, model="orthographic"), InputError, "scale"),
        (lambda: orbit(image_size=(10, -1)), InputError, "image_size"),
        (lambda: orbit().state(np.inf), InputError, "t must be finite"),
        (lambda: freeze_frame(arc_deg=np.nan), InputError, "arc_deg must be finite"),
        (lambda: slerp_directions(np.zeros(3), np.ones(3), 0.5), InputError, "zero vector"),
        (lambda: slerp_directions([np.nan, 0, 0], np.ones(3), 0.5), InputError, "NaN"),
        (lambda: slerp_directions(np.ones(2), np.ones(2), 0.5), InputError, "shape"),
        (lambda: slerp_directions(np.ones(3), [1, 0, 0], np.nan), InputError, "t must be"),
        (lambda: sphere_log(np.zeros(3), np.ones(3)), InputError, "zero vector"),
        (lambda: sphere_exp(np.ones(3), [np.inf, 0, 0]), InputError, "NaN"),
        (lambda: KeyframedPath(_keys()).with_key((1.0, [0, 0, 1])), InputError, "CameraKey"),
        (lambda: CameraState(np.ones(3), np.zeros(3), fov_deg=None), InputError, "fov_deg"),
        (lambda: CameraState(np.ones(3), np.zeros(3), model="orthographic"), InputError,
         "scale"),
    ],
)
def test_bad_paths(make, err, match):
    with pytest.raises(err, match=match):
        make()
