"""The editor's mark drag (issue 12: "under 30 ms median, so dragging is live"), on the
bundled mannequin example: one drag preview of a joint mark — the request, Algorithm 1 for
the mark's chain, the float32 reply, and the mesh from the posed lattice (as the page computes
it, ``B · lattice``) — through the guarded ASGI app in process (httpx TestClient).

Baseline: the same preview without the web layer (``vdanim.editor.ops.drag_preview`` and
``views.mesh_arrays`` called directly), so the ratio is the API's overhead. Beside it, the
saved version of the same move (``/marks``: the edit under the write lock, project.json
written, the pose stage re-run) — what happens once, on release.
"""

from __future__ import annotations

import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np

from _common import row, time_call
from vdanim.editor import Session, create_app, ops, views
from vdanim.editor.binary import unpack

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "mannequin"
TOKEN = "b" * 40


def run() -> list[dict]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from starlette.testclient import TestClient  # local: imported under the filter above
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "mannequin"
        shutil.copytree(EXAMPLE, folder, ignore=shutil.ignore_patterns("cache", "render"))
        session = Session(folder)
        client = TestClient(create_app(session, TOKEN, None), base_url="http://127.0.0.1:1",
                            headers={"x-vdanim-token": TOKEN})
        sk = client.get("/api/sketch/front").json()["sketch"]
        roots = {c[0] for c in sk["chains"]}
        joint = next(c[-1] for c in sk["chains"] if c[-1] not in roots)
        xy0 = np.array(sk["spec"]["joint_marks"][joint])
        rig = session.project.rig()
        corners, bary = rig.binding.corners, rig.binding.bary
        k = iter(range(10**9))

        def target() -> list[float]:   # a small circle around the mark, as a hand drags
            a = next(k) * 0.3
            return (xy0 + 12 * np.array([np.cos(a), np.sin(a)])).tolist()

        def api() -> None:
            r = client.post("/api/sketch/front/drag",
                            json={"kind": "joint", "name": joint, "xy": target()})
            _, arrays = unpack(r.content)
            np.einsum("vk,vkd->vd", bary, arrays["lattice"][corners])

        def direct() -> None:
            out = ops.drag_preview(session, "front", "joint", joint, tuple(target()))
            a = views.mesh_arrays(rig, out["pose"], out["deformation"])
            np.einsum("vk,vkd->vd", bary, a["lattice"][corners])

        def save() -> None:
            client.post("/api/sketch/front/marks",
                        json={"put": [{"kind": "joint", "name": joint, "xy": target()}]})

        t_direct = time_call(direct, repeat=40)
        t_api = time_call(api, repeat=40)
        t_save = time_call(save, repeat=8, warmup=1)
        n = f"{joint}'s chain on the mannequin ({rig.character.n_vertices} vertices)"
        rows.append(row("editor: mark drag preview, median", t_api.median_ms, "ms",
                        t_direct.median_ms, f"request → Algorithm 1 → reply → mesh; {n}; "
                        "baseline: the same solve without HTTP; issue 12's bound: 30 ms"))
        rows.append(row("editor: mark drag preview, min", t_api.min_ms, "ms", t_direct.min_ms,
                        "as above, the least disturbed run"))
        rows.append(row("editor: mark saved on release, median", t_save.median_ms, "ms",
                        t_api.median_ms, "edit under the lock, project.json written, pose "
                        "stage re-run; baseline: one drag preview"))
    return rows
