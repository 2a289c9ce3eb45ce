"""Renderer (vdanim.render.renderer): frames through known cameras, on the real GL backend.

A missing GL backend FAILS these tests (CI must install the system libraries), it never skips.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from scipy import ndimage

from _common import look_at_P as _look_at_P
from vdanim.errors import InputError
from vdanim.render import PALETTE, RenderBackendError, Renderer

W, H = 160, 120


@pytest.fixture(scope="module")
def renderer():
    try:
        r = Renderer(W, H)
    except RenderBackendError as exc:
        pytest.fail(f"OpenGL is not available, so the renderer cannot be tested: {exc}")
    yield r
    r.close()


# ---------------------------------------------------------------------------- scene helpers



def look_at_P(eye, target, f, size=(W, H), up=(0.0, 1.0, 0.0)):
    """The suite's hand-built pinhole, at this file's frame size."""
    return _look_at_P(eye, target, f, size, up)


def affine_P(direction, scale, target=(0.0, 0.0, 0.0), size=(W, H), up=(0.0, 1.0, 0.0)):
    """Rows [s·r1, tx; s·r2, ty; 0 0 0 1]; ``target`` projects to the image centre."""
    fwd = -np.asarray(direction, float) / np.linalg.norm(direction)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    P = np.zeros((3, 4))
    P[0, :3], P[1, :3] = scale * right, scale * down
    P[:2, 3] = np.array(size) / 2 - P[:2, :3] @ np.asarray(target, float)
    P[2, 3] = 1.0
    return P


def project(P, X):
    x = X @ P[:, :3].T + P[:, 3]
    return x[:, :2] / x[:, 2:]


def uv_sphere(radius=1.0, center=(0.0, 0.0, 0.0), n_lat=24, n_lon=48):
    """A closed UV sphere: vertices (V, 3), faces (F, 3) wound counter-clockwise outside."""
    lat = np.linspace(0.0, np.pi, n_lat + 1)[1:-1]
    lon = np.linspace(0.0, 2 * np.pi, n_lon, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    ring = np.stack([np.sin(la) * np.cos(lo), np.cos(la), -np.sin(la) * np.sin(lo)], -1)
    V = np.concatenate([[[0, 1, 0]], ring.reshape(-1, 3), [[0, -1, 0]]])
    idx = 1 + np.arange((n_lat - 1) * n_lon).reshape(n_lat - 1, n_lon)
    nxt = np.roll(idx, -1, axis=1)
    faces = [np.stack([np.zeros(n_lon, int), idx[0], nxt[0]], 1)]
    a, b, c, d = idx[:-1], nxt[:-1], idx[1:], nxt[1:]
    faces += [np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)]
    last = len(V) - 1
    faces.append(np.stack([np.full(n_lon, last), nxt[-1], idx[-1]], 1))
    return radius * V + np.asarray(center, float), np.concatenate(faces).astype(np.int64)


def markers(centres, radius):
    """A small octahedron at each centre: vertices (6M, 3), faces (8M, 3)."""
    o = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    f = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
                  [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    V = (np.asarray(centres)[:, None, :] + radius * o).reshape(-1, 3)
    F = (f[None] + 6 * np.arange(len(centres))[:, None, None]).reshape(-1, 3)
    return V, F


def blob_centroids(mask):
    """Centroids (N, 2) of the connected blobs of ``mask`` in pixel coordinates (x, y),
    pixel (r, c) having its centre at (c + ½, r + ½). Take the mask as every lit pixel: the
    lit side of a marker is brighter, so a higher threshold would bias the centroid."""
    labels, n = ndimage.label(mask)
    rc = np.array(ndimage.center_of_mass(mask, labels, range(1, n + 1))).reshape(-1, 2)
    return rc[:, ::-1] + 0.5


def match(found, expected):
    """Distance from each expected point to the nearest found one."""
    d = np.linalg.norm(expected[:, None, :] - found[None, :, :], axis=2)
    return d.min(axis=1)


BLACK = (0.0, 0.0, 0.0)
WHITE = (1.0, 1.0, 1.0)

# marker centres spread in x, y and depth (the first and last are the nearest and farthest)
CENTRES = np.array([
    [0.0, 0.0, 0.9], [-0.9, 0.6, 0.3], [0.9, 0.6, -0.2], [-0.9, -0.6, -0.5],
    [0.9, -0.6, 0.6], [0.0, 0.7, 0.0], [0.0, -0.7, -0.3], [0.5, 0.0, -0.9],
])


def cameras():
    return {
        "projective": look_at_P([0.8, 0.5, 4.0], [0.0, 0.0, 0.0], 110.0),
        "affine": affine_P([0.3, 0.25, 1.0], 45.0),
    }


# ---------------------------------------------------------------------------------- tests

@pytest.mark.parametrize("kind", ["projective", "affine"])
def test_markers_land_where_P_projects_them(renderer, kind):
    """Pins the P → clip conversion: x, y (y down), and a depth range that clips nothing."""
    P = cameras()[kind]
    V, F = markers(CENTRES, 0.15)
    img = renderer.render(V, F, P, style="plain", color=WHITE, background=BLACK)
    found = blob_centroids(img.max(axis=2) > 0)
    expected = project(P, CENTRES)
    assert len(found) == len(CENTRES), f"{len(found)} markers visible of {len(CENTRES)}"
    err = match(found, expected)
    # a half-pixel slip in the pixel convention would show as ≥ 0.5 px here
    assert err.max() < 0.35, f"marker centroids off by up to {err.max():.2f} px"


@pytest.mark.parametrize("kind", ["projective", "affine"])
def test_camera_sign_and_scale_do_not_matter(renderer, kind):
    P = cameras()[kind]
    V, F = markers(CENTRES, 0.15)
    a = renderer.render(V, F, P, style="plain", color=WHITE, background=BLACK)
    b = renderer.render(V, F, -3.0 * P, style="plain", color=WHITE, background=BLACK)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("kind", ["projective", "affine"])
def test_nearer_surface_hides_farther_one(renderer, kind):
    """Depth test direction: of two overlapping squares, the one nearer the camera shows."""
    P = cameras()[kind]
    sq = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    eye_dir = np.array([0.8, 0.5, 4.0]) if kind == "projective" else np.array([0.3, 0.25, 1])
    eye_dir = eye_dir / np.linalg.norm(eye_dir)
    near_sq, far_sq = sq + 0.4 * eye_dir, sq - 0.4 * eye_dir
    V = np.concatenate([far_sq, near_sq])  # far one first in the buffer
    F = np.concatenate([f, f + 4])
    col = np.repeat([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], 4, axis=0)  # far red, near blue
    img = renderer.render(V, F, P, style="plain", color=col, background=BLACK)
    c = project(P, np.zeros((1, 3)))[0].astype(int)
    px = img[c[1] - 2 : c[1] + 3, c[0] - 2 : c[0] + 3].reshape(-1, 3).astype(int)
    assert np.all(px[:, 2] > px[:, 0] + 30), "the nearer (blue) square must cover the far one"


def test_convention_image_y_down_in_frames(renderer):
    """World +Y (up) appears nearer the top of the frame (smaller row index)."""
    P = cameras()["affine"]
    V, F = markers(np.array([[0.0, 0.8, 0.0]]), 0.1)
    img = renderer.render(V, F, P, style="plain", color=WHITE, background=BLACK)
    rows = np.nonzero(img.max(axis=(1, 2)) > 40)[0]
    assert rows.mean() < H / 2 - 20


def mask_of_projection(P, V, F, size=(W, H)):
    """Independent reference: the projected triangles rasterised by Pillow."""
    from PIL import Image, ImageDraw

    x = project(P, V)
    im = Image.new("L", size, 0)
    draw = ImageDraw.Draw(im)
    for tri in x[F]:
        # Pillow fills pixel (c, r) when its integer corner-origin point is inside: shift by
        # −½ so that the test is on pixel centres
        draw.polygon([tuple(p - 0.5) for p in tri], fill=255)
    return np.asarray(im) > 0


@pytest.mark.parametrize("kind", ["projective", "affine"])
def test_toon_silhouette_covers_the_projected_mesh_and_outline_is_dark(renderer, kind):
    P = cameras()[kind]
    V, F = uv_sphere(0.8, (0.0, 0.0, 0.0))
    bg = np.array([1.0, 1.0, 1.0])
    img = renderer.render(V, F, P, style="toon", background=bg).astype(int)
    expected = mask_of_projection(P, V, F)
    drawn = np.any(img < 250, axis=2)  # anything that is not the white paper
    inter = np.logical_and(drawn, expected).sum()
    union = np.logical_or(drawn, expected).sum()
    assert expected.sum() > 1000
    assert inter / union > 0.93, f"silhouette IoU {inter / union:.3f}"
    assert abs(drawn.sum() - expected.sum()) < 0.08 * expected.sum()
    # outlines: the pixels on the silhouette boundary are dark; the interior well inside is not
    lum = img.mean(axis=2)
    boundary = expected & ~ndimage.binary_erosion(expected)
    interior = ndimage.binary_erosion(expected, iterations=4)
    # (the outline's soft diagonal fringe is mid-grey, ~120)
    assert np.mean(lum[boundary] < 130) > 0.9, "the silhouette must be outlined in dark pixels"
    assert np.mean(lum[interior] > 90) > 0.97, "the inside of the model must not be dark"
    # cel shading: a few flat tone bands, not a smooth gradient (and not blank)
    tones, counts = np.unique(img[interior].reshape(-1, 3), axis=0, return_counts=True)
    main = counts[counts > 0.05 * counts.sum()]
    assert 2 <= len(main) <= 4, f"{len(main)} main tones inside the toon model"
    assert main.sum() > 0.75 * counts.sum()  # the rest: anti-aliased band edges, highlight


def test_plain_style_has_no_outline_and_smooth_shading(renderer):
    P = cameras()["affine"]
    V, F = uv_sphere(0.8)
    img = renderer.render(V, F, P, style="plain", background=(1.0, 1.0, 1.0)).astype(int)
    expected = mask_of_projection(P, V, F)
    boundary = expected & ~ndimage.binary_erosion(expected)
    assert np.mean(img.mean(axis=2)[boundary] < 60) < 0.1
    interior = ndimage.binary_erosion(expected, iterations=4)
    assert len(np.unique(img[interior].reshape(-1, 3), axis=0)) > 30


def test_inner_contour_where_a_surface_passes_in_front(renderer):
    """A small sphere in front of a big one gets an outline inside the big one's silhouette."""
    P = cameras()["affine"]
    Vb, Fb = uv_sphere(0.9)
    Vs, Fs = uv_sphere(0.3, center=0.95 * np.array([0.3, 0.25, 1.0]) / np.linalg.norm(
        [0.3, 0.25, 1.0]))
    V = np.concatenate([Vb, Vs])
    F = np.concatenate([Fb, Fs + len(Vb)])
    img = renderer.render(V, F, P, style="toon", background=(1.0, 1.0, 1.0)).astype(int)
    small = mask_of_projection(P, Vs, Fs)
    ring = small & ~ndimage.binary_erosion(small)
    assert np.mean(img.mean(axis=2)[ring] < 90) > 0.8


def test_outline_only_overlay_shows_the_background(renderer):
    P = cameras()["affine"]
    V, F = uv_sphere(0.8)
    yy, xx = np.mgrid[0:H, 0:W]
    sketch = np.stack([xx * 255 // W, yy * 255 // H, np.full_like(xx, 128)], -1).astype(np.uint8)
    expected = mask_of_projection(P, V, F)
    interior = ndimage.binary_erosion(expected, iterations=4)
    img0 = renderer.render(V, F, P, background=sketch, overlay_alpha=0.0).astype(int)
    assert np.abs(img0[interior] - sketch[interior]).max() <= 2  # outline only: sketch shows
    boundary = expected & ~ndimage.binary_erosion(expected)
    assert np.mean(img0.mean(axis=2)[boundary] < 90) > 0.9
    img1 = renderer.render(V, F, P, background=sketch, overlay_alpha=1.0).astype(int)
    img5 = renderer.render(V, F, P, background=sketch, overlay_alpha=0.5).astype(int)
    mid = (img0[interior] + img1[interior]) / 2
    assert np.abs(img5[interior] - mid).max() <= 2
    far = ~ndimage.binary_dilation(expected, iterations=3)
    assert np.abs(img1[far] - sketch[far]).max() <= 2


def test_grey_and_rgba_sketches_are_accepted_as_background(renderer):
    P = cameras()["affine"]
    V, F = uv_sphere(0.8)
    grey = np.tile(np.linspace(0, 255, W).astype(np.uint8), (H, 1))
    img = renderer.render(V, F, P, background=grey, overlay_alpha=0.0).astype(int)
    far = ~ndimage.binary_dilation(mask_of_projection(P, V, F), iterations=3)
    assert np.abs(img[far] - grey[far][:, None]).max() <= 2
    rgba = np.zeros((H, W, 4), np.uint8)  # fully transparent: white paper shows
    img = renderer.render(V, F, P, background=rgba, overlay_alpha=0.0)
    assert np.all(img[far] == 255)


def test_skeleton_joints_are_drawn_at_their_projections(renderer):
    P = cameras()["projective"]
    joints = CENTRES[[0, 1, 2, 3, 4]]
    parents = np.array([-1, -1, -1, -1, -1])  # dots only
    empty_v, empty_f = np.zeros((0, 3)), np.zeros((0, 3), int)
    img = renderer.render(empty_v, empty_f, P, background=BLACK, skeleton=(joints, parents))
    found = blob_centroids(img.max(axis=2) > 0)
    err = match(found, project(P, joints))
    assert len(found) == len(joints) and err.max() < 0.5
    # with bones: pixels light up along the segment between joint 0 and joint 1
    img2 = renderer.render(empty_v, empty_f, P, background=BLACK,
                           skeleton=(joints, np.array([-1, 0, 0, 0, 0])))
    a, b = project(P, joints[[0, 1]])
    mid = ((a + b) / 2).astype(int)
    assert img2[mid[1] - 1 : mid[1] + 2, mid[0] - 1 : mid[0] + 2].max() > 100


def test_lattice_edges_are_drawn(renderer):
    P = cameras()["affine"]
    pts = np.array([[-0.8, 0.0, 0.0], [0.8, 0.0, 0.0]])
    img = renderer.render(np.zeros((0, 3)), np.zeros((0, 3), int), P, background=BLACK,
                          lattice=(pts, np.array([[0, 1]])))
    a, b = project(P, pts)
    mid = ((a + b) / 2).astype(int)
    assert img[mid[1] - 1 : mid[1] + 2, mid[0]].max() > 60
    assert img[5, 5].max() == 0


def test_image_size_scales_the_camera_frame(renderer):
    """A camera of a 320×240 sketch, rendered into 160×120: every pixel coordinate halves."""
    P = look_at_P([0.8, 0.5, 4.0], [0.0, 0.0, 0.0], 220.0, size=(320, 240))
    V, F = markers(CENTRES, 0.15)
    img = renderer.render(V, F, P, style="plain", color=WHITE, background=BLACK,
                          image_size=(320, 240))
    found = blob_centroids(img.max(axis=2) > 0)
    err = match(found, project(P, CENTRES) / 2)
    assert len(found) == len(CENTRES) and err.max() < 0.35


def test_camera_object_with_image_size(renderer):
    from vdanim.camera import Camera

    cam = Camera.look_at([0.8, 0.5, 4.0], [0.0, 0.0, 0.0], (0, 1, 0), 220.0, (320, 240))
    V, F = markers(CENTRES, 0.15)
    img = renderer.render(V, F, cam, style="plain", color=WHITE, background=BLACK)
    found = blob_centroids(img.max(axis=2) > 0)
    assert len(found) == len(CENTRES)
    assert match(found, cam.project(CENTRES) / 2).max() < 0.35


def test_renderer_reuses_buffers_across_meshes_and_frames(renderer):
    P = cameras()["affine"]
    V1, F1 = markers(CENTRES[:2], 0.06)
    V2, F2 = uv_sphere(0.5)
    a = renderer.render(V1, F1, P, background=BLACK, color=WHITE, style="plain")
    b = renderer.render(V2, F2, P, background=BLACK, color=WHITE, style="plain")  # grows
    c = renderer.render(V1, F1, P, background=BLACK, color=WHITE, style="plain")  # shrinks
    np.testing.assert_array_equal(a, c)
    assert (b.max(axis=2) > 40).sum() > (a.max(axis=2) > 40).sum()
    moved = renderer.render(V1 + [0.2, 0.0, 0.0], F1, P, background=BLACK, color=WHITE,
                            style="plain")
    assert not np.array_equal(moved, a)


def test_default_look_uses_the_palette(renderer):
    P = cameras()["affine"]
    V, F = uv_sphere(0.8)
    img = renderer.render(V, F, P)
    corner = img[2, 2].astype(float) / 255
    np.testing.assert_allclose(corner, PALETTE["background"], atol=2 / 255)
    assert img.shape == (H, W, 3) and img.dtype == np.uint8


def test_bad_input_is_rejected(renderer):
    P = cameras()["affine"]
    V, F = markers(CENTRES[:1], 0.1)
    with pytest.raises(InputError, match="style"):
        renderer.render(V, F, P, style="cel")
    with pytest.raises(InputError, match="faces must index"):
        renderer.render(V, F + 100, P)
    with pytest.raises(InputError, match=r"faces must be ints"):
        renderer.render(V, F.astype(float), P)
    with pytest.raises(InputError, match="vertices"):
        renderer.render(V[:, :2], F, P)
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        renderer.render(V, F, P, color=(2.0, 0.0, 0.0))
    with pytest.raises(InputError, match="aspect"):
        renderer.render(V, F, P, image_size=(100, 100))
    with pytest.raises(InputError, match="overlay_alpha"):
        renderer.render(V, F, P, overlay_alpha=1.5)
    with pytest.raises(InputError, match="skeleton"):
        renderer.render(V, F, P, skeleton=(np.zeros((2, 3)), np.array([-1, 5])))
    with pytest.raises(InputError, match="lattice"):
        renderer.render(V, F, P, lattice=(np.zeros((2, 3)), np.array([[0, 2]])))
    with pytest.raises(InputError, match="frame size"):
        Renderer(0, 10)


def test_missing_gl_gives_an_install_hint(monkeypatch):
    import moderngl

    from vdanim.render import gl

    def broken(**kwargs):
        raise Exception("libEGL.so: cannot open shared object file")

    monkeypatch.setattr(gl, "_local", threading.local())   # no context made yet
    monkeypatch.setattr(moderngl, "create_standalone_context", broken)
    with pytest.raises(RenderBackendError, match="apt-get install libegl1 libegl-mesa0"):
        gl.gl_context()


# ------------------------------------------- the mannequin through vdanim.camera.Camera objects

JOINTS = ["Pelvis", "Head", "L_Elbow", "R_Elbow", "L_Wrist", "R_Wrist", "L_Knee", "R_Knee",
          "L_Ankle", "R_Ankle"]


@pytest.fixture(scope="module")
def posed_mannequin():
    """(character, posed vertices, posed joints (J, 3) of ``JOINTS``, the whole skeleton's
    posed joints and parents)."""
    from vdanim.io import load_character
    from vdanim.pose import Pose

    ch = load_character("mannequin")
    sk = ch.skeleton
    p = Pose.rest(sk)
    p.rotations[sk.index("L_Shoulder")] = [0.0, 0.0, 1.1]
    p.rotations[sk.index("R_Elbow")] = [0.0, -0.9, 0.0]
    p.rotations[sk.index("L_Hip")] = [-0.6, 0.0, 0.0]
    X = sk.joint_positions(p)
    return ch, ch.posed_vertices(p), X[[sk.index(j) for j in JOINTS]], X, sk.parents


def mannequin_cameras(ch):
    """A projective and an affine vdanim Camera looking at the mannequin, each for a
    960×720 sketch (the frame is rendered at 480×360: every pixel coordinate halves), and a
    camera *recovered* by vdanim.camera.recover from the projective one's marks."""
    from vdanim.camera import Camera, recover

    sk = ch.skeleton
    root = sk.rest_positions[0]
    size = (960, 720)
    proj = Camera.look_at(root + np.array([1.2, 0.5, 3.6]), root, (0, 1, 0), 900.0, size)
    aff = Camera.affine_look_at((0.4, 0.3, 1.0), root, (0, 1, 0), 320.0, size, "affine")
    X = np.unique(sk.rest_positions, axis=0)   # (zero-length hand bones share a position)
    recovered = recover(proj.project(X), X, "projective", image_size=size)
    return {"projective": proj, "affine": aff, "recovered": recovered}


@pytest.mark.parametrize("kind", ["projective", "affine", "recovered"])
def test_a_frame_through_a_camera_puts_the_joints_where_camera_project_says(posed_mannequin,
                                                                           kind):
    """The posed mannequin, toon, with its skeleton drawn, through a vdanim.camera.Camera:
    the joints' white dots are centred where ``Camera.project`` puts the joints, and the
    model covers them."""
    ch, V, J, _, _ = posed_mannequin
    cam = mannequin_cameras(ch)[kind]
    expected = cam.project(J) / 2.0          # 960×720 sketch pixels → 480×360 frame pixels
    with Renderer(480, 360) as r:
        img = r.render(V, ch.faces, cam, skeleton=(J, -np.ones(len(J), np.int64)))
        bare = r.render(V, ch.faces, cam)
    white = np.all(img >= 250, axis=2)      # the dots' fill; the model and paper are not white
    found = blob_centroids(white)
    err = match(found, expected)
    assert len(found) == len(JOINTS), f"{len(found)} joint dots of {len(JOINTS)}"
    assert err.max() < 0.35, f"joint dots off Camera.project by up to {err.max():.2f} px"
    # without the overlay the joints are inside the drawn model (not paper)
    paper = np.all(np.abs(bare.astype(int) - np.round(np.array(PALETTE["background"]) * 255))
                   <= 2, axis=2)
    px = np.floor(expected).astype(int)
    assert not paper[px[:, 1], px[:, 0]].any()


def test_the_toon_frame_of_the_mannequin_is_not_blank(posed_mannequin):
    """Through a Camera, 1280×720: the model fills a good part of the frame, in a few cel
    tones plus dark outlines, and the skeleton overlay draws every bone."""
    ch, V, _, X, parents = posed_mannequin
    from vdanim.camera import Camera

    root = ch.skeleton.rest_positions[0]
    cam = Camera.look_at(root + np.array([0.6, 0.3, 2.4]), root, (0, 1, 0), 900.0, (1280, 720))
    with Renderer(1280, 720) as r:
        img = r.render(V, ch.faces, cam).astype(int)
        sk = r.render(V, ch.faces, cam, skeleton=(X, parents)).astype(int)
    paper = np.round(np.array(PALETTE["background"]) * 255)
    model = np.any(np.abs(img - paper) > 6, axis=2)
    frac = model.mean()
    assert 0.04 < frac < 0.6, f"the model covers {100 * frac:.1f} % of the frame"
    lum = img.mean(axis=2)
    outline = model & (lum < 60)
    assert outline.sum() > 0.03 * model.sum(), "the silhouette is outlined"
    inside = ndimage.binary_erosion(model & ~outline, iterations=2)
    tones, counts = np.unique(img[inside].reshape(-1, 3), axis=0, return_counts=True)
    main = counts[counts > 0.02 * counts.sum()]
    assert 3 <= len(main) <= 6 and main.sum() > 0.7 * counts.sum(), "a few flat cel tones"
    assert np.abs(sk - img).max(axis=2).astype(bool).sum() > 2000   # the bones are drawn


def test_outline_colour_is_an_option(renderer):
    P = cameras()["affine"]
    V, F = uv_sphere(0.8)
    img = renderer.render(V, F, P, background=WHITE, outline_color=(0.9, 0.1, 0.1))
    ring = mask_of_projection(P, V, F)
    ring = ring & ~ndimage.binary_erosion(ring)
    px = img[ring].astype(int)
    assert np.mean((px[:, 0] > 150) & (px[:, 1] < 90) & (px[:, 2] < 90)) > 0.8
    with pytest.raises(InputError, match="outline_color"):
        renderer.render(V, F, P, outline_color=(2.0, 0.0, 0.0))


@pytest.mark.parametrize("mesh", ["sphere", "inward sphere", "open sphere", "mannequin"])
def test_back_face_culling_changes_no_pixel(posed_mannequin, mesh):
    """Culling the back faces of closed parts (turned outward first when wound inward) gives
    the very frame two-sided drawing gives; open parts are never culled (their inside shows
    through the hole)."""
    from vdanim.render.culling import cull_order

    P = cameras()["projective"]
    if mesh == "mannequin":
        ch, V, _, _, _ = posed_mannequin
        F = ch.faces
        root = ch.skeleton.rest_positions[0]
        P = look_at_P(root + np.array([0.9, 0.4, 2.6]), root, 140.0)
    else:
        V, F = uv_sphere(0.8)
        if mesh == "inward sphere":
            F = F[:, [0, 2, 1]]
        elif mesh == "open sphere":
            F = F[: -48]   # the bottom cap removed: the inside shows from below
            P = look_at_P([0.3, -3.0, 1.5], [0.0, 0.0, 0.0], 110.0)
    order = cull_order(F, V)
    assert order.n_closed == (0 if mesh == "open sphere" else len(F))
    for style in ("toon", "plain"):
        with Renderer(W, H) as culled, Renderer(W, H, cull=False) as both:
            a = culled.render(V, F, P, style=style)
            b = both.render(V, F, P, style=style)
        np.testing.assert_array_equal(a, b)
        assert a.std() > 10


def test_the_direct_path_matches_the_composite(renderer):
    """An opaque toon model is drawn straight into the frame and its outlines blended over
    it; a fill of 0.999 goes through the composite pass instead: the same frame to 8-bit
    rounding."""
    P = cameras()["projective"]
    V, F = uv_sphere(0.8)
    yy, xx = np.mgrid[0:H, 0:W]
    sketch = np.stack([xx * 255 // W, yy * 255 // H, np.full_like(xx, 128)], -1).astype(np.uint8)
    for bg in (None, sketch):
        a = renderer.render(V, F, P, background=bg, overlay_alpha=1.0).astype(int)
        b = renderer.render(V, F, P, background=bg, overlay_alpha=0.999).astype(int)
        assert np.abs(a - b).max() <= 2


@pytest.mark.parametrize("case", ["mannequin", "mannequin close-up", "affine", "overlay",
                                  "long thin triangles"])
def test_the_banded_passes_change_no_pixel(posed_mannequin, monkeypatch, case):
    """The screen-space passes run only in bands around the projected mesh; the frame is the
    one a pass over the mesh's whole screen box gives."""
    from vdanim.camera import Camera

    ch, V, _, _, _ = posed_mannequin
    F = ch.faces
    root = ch.skeleton.rest_positions[0]
    size = (320, 240)
    kw = {}
    if case == "mannequin":
        cam = Camera.look_at(root + np.array([1.0, 0.4, 3.0]), root, (0, 1, 0), 240.0, size)
    elif case == "mannequin close-up":   # the head and hands fill the frame, some cut off
        cam = Camera.look_at(root + np.array([0.2, 0.9, 0.9]), root + [0, 0.5, 0], (0, 1, 0),
                             260.0, size)
    elif case == "affine":
        cam = Camera.affine_look_at((0.4, 0.3, 1.0), root, (0, 1, 0), 110.0, size, "affine")
    elif case == "overlay":   # the composite pass, translucent fill over a sketch
        cam = Camera.look_at(root + np.array([1.0, 0.4, 3.0]), root, (0, 1, 0), 240.0, size)
        yy, xx = np.mgrid[0:240, 0:320]
        kw = {"background": np.stack([xx % 256, yy, np.full_like(xx, 90)], -1).astype(
            np.uint8), "overlay_alpha": 0.4}
    else:   # a fan of slivers from one far vertex: bands as high as the tallest edge
        t = np.linspace(-0.6, 0.6, 40)
        V = np.concatenate([[[0.0, 1.5, 0.0]], np.stack([t, np.full_like(t, -0.8),
                                                          0.1 * np.sin(9 * t)], 1)])
        F = np.stack([np.zeros(39, int), np.arange(1, 40), np.arange(2, 41)], 1)
        cam = Camera.look_at([0.3, 0.2, 3.0], [0.0, 0.2, 0.0], (0, 1, 0), 200.0, size)
    with Renderer(*size) as r:
        banded = r.render(V, F, cam, **kw)
        n_bands = len(r._screen_rects(r.last_camera, _box(V), V.astype(np.float32)))
        monkeypatch.setattr(Renderer, "_screen_rects",
                            lambda self, cam, box, X: [] if self._screen_rect(cam, box) is None
                            else [self._screen_rect(cam, box)])
        whole = r.render(V, F, cam, **kw)
    np.testing.assert_array_equal(banded, whole)
    assert banded.std() > 10
    if case in ("mannequin", "affine"):
        assert n_bands >= 3


def _box(V):
    from vdanim.render.frame_helpers import box_corners as _box_corners

    return _box_corners(np.asarray(V, float))


def test_a_render_in_another_thread_leaves_this_threads_renderer_working():
    """The editor renders in a background thread: each thread has its own EGL context, so a
    frame rendered there is the frame rendered here, and rendering here still works after."""
    V, F = uv_sphere()
    P = look_at_P([0.8, 0.5, 4.0], [0.0, 0.0, 0.0], 110.0)
    with Renderer(W, H) as r:
        here = r.render(V, F, P)
    out = {}

    def work():
        with Renderer(W, H) as r:
            out["there"] = r.render(V, F, P)

    t = threading.Thread(target=work)
    t.start()
    t.join()
    with Renderer(W, H) as r:
        again = r.render(V, F, P)
    np.testing.assert_array_equal(out["there"], here)
    np.testing.assert_array_equal(again, here)
