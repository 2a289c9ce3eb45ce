"""three.js in headless Chromium (Debian's chromium through playwright-core) shows each export
form as vdanim renders it: at every key viewpoint and along the camera path the silhouette the
viewer page draws matches vdanim's own render of the same view (IoU ≥ 0.98)."""

from __future__ import annotations

import numpy as np
import pytest
from web_tools import browser

from vdanim.camera import Camera
from vdanim.export.bundles import write_viewer
from vdanim.render import Renderer, read_png

SIZE = 256
FOV = 40.0


def _views(built, path, tl, origin):
    views = []
    for m in built.models.values():            # each key viewpoint, 4 m away, up +y (or +z)
        up = [0.0, 1.0, 0.0] if abs(m.viewpoint[1]) < 0.9 else [0.0, 0.0, -1.0]
        views.append({"eye": list(map(float, origin + 4.0 * m.viewpoint)),
                      "target": list(map(float, origin)), "up": up, "fovDeg": FOV, "time": None})
    for t in np.linspace(tl.start, tl.end, 8, endpoint=False):
        s = path.state(float(t))
        views.append({"eye": list(map(float, s.eye)), "target": list(map(float, s.target)),
                      "up": list(map(float, s.up)), "fovDeg": float(s.fov_deg),
                      "time": float(t)})
    return views


def _mask(img: np.ndarray) -> np.ndarray:
    return img[..., :3].astype(int).sum(axis=-1) < 3 * 128


@pytest.mark.parametrize("form, mode", [("baked", "vertex"), ("rigged", "layered")])
def test_the_browser_shows_vdanims_render(example, tmp_path, form, mode):
    proj, built, path, tl, files = example
    page = write_viewer(files[form].files[0], tmp_path / f"{form}.html")
    origin = proj.character().skeleton.rest_positions[0]
    views = _views(built, path, tl, origin)
    got, info = browser(page, views, (SIZE, SIZE), tmp_path)
    tlm = tl.with_mode(mode)
    faces = proj.character().faces
    ious = []
    with Renderer(SIZE, SIZE) as r:
        for v, png in zip(views, got, strict=True):
            if v["time"] is None:
                d = (np.asarray(v["eye"]) - origin) / 4.0
                verts = built.sphere.deform(d, mode)
            else:
                verts = tlm.frame(v["time"]).vertices
            f = SIZE / 2.0 / np.tan(np.radians(v["fovDeg"]) / 2.0)
            cam = Camera.look_at(v["eye"], v["target"], v["up"], f, (SIZE, SIZE))
            ours = _mask(r.render(verts, faces, cam, style="plain", color=(0.0, 0.0, 0.0),
                                  background=(1.0, 1.0, 1.0), outline=False))
            theirs = _mask(read_png(png))
            ious.append((ours & theirs).sum() / max(1, (ours | theirs).sum()))
            assert ours.sum() > 500                 # the character is in the frame
    # every view ≥ 0.98, the rigged form's too where the stretched back key has weight (its
    # bone scales blended as vdanim blends them, the stretch nodes set; before, a linearly
    # fading morph target: 0.953 there). Measured: rigged 0.992 at worst, 0.995 at worst
    # where the back key has weight (5 of the 14 views); baked 0.992
    stretched = [_back_weight(built, tl, origin, v) > 0 for v in views]
    assert sum(stretched) >= 2                  # views where the back key blends in
    assert min(ious) >= 0.98, [round(x, 4) for x in ious]


def _back_weight(built, tl, origin, v):
    """The example's stretched back key's weight in a view (the static model's, or the
    timeline's at the view's time)."""
    back = list(built.models).index("back")
    if v["time"] is None:
        idx, w = built.sphere.weights(np.asarray(v["eye"]) - origin)
        return float(sum(b for a, b in zip(idx, w, strict=True) if a == back))
    b = tl.blend(v["time"])
    return float(sum(w for _, k, w in b.keys if k == back))
