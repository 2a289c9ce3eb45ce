"""What ``vdanim export`` writes beside a glTF file: the example page ``viewer.html`` (the
three.js runtime bundled, the export embedded: it opens from disk) and the Blender add-on
zip. Both come from the source checkout: the viewer bundle is built by ``web/``
(``npm run build`` → ``web/vdanim-three/dist/viewer.js``), the add-on is the folder
``blender/vdanim_import``."""

from __future__ import annotations

import base64
import html
import io
import json
import os
import zipfile
from pathlib import Path

from vdanim.atomic import atomic_write_bytes, atomic_write_text
from vdanim.errors import InputError, MissingDependencyError

__all__ = ["write_viewer", "write_blender_addon", "viewer_bundle", "addon_folder",
           "VIEWER_NAME", "ADDON_NAME"]

ROOT = Path(__file__).resolve().parents[3]
VIEWER_NAME = "viewer.html"
ADDON_NAME = "vdanim_import"


def viewer_bundle() -> Path:
    """The built viewer script, or :class:`MissingDependencyError` saying how to build it."""
    p = ROOT / "web" / "vdanim-three" / "dist" / "viewer.js"
    if not p.is_file():
        raise MissingDependencyError(
            f"the viewer bundle {p} is missing: build it with `cd web && npm ci && npm run "
            "build` (`make web-test` does) in a source checkout of vdanim")
    return p


def addon_folder() -> Path:
    """The Blender add-on's folder (``blender/vdanim_import``)."""
    p = ROOT / "blender" / ADDON_NAME
    if not (p / "__init__.py").is_file():
        raise MissingDependencyError(f"the Blender add-on {p} is missing; it ships with the "
                                     "source repository of vdanim")
    return p


_PAGE = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title} — vdanim viewer</title>
<style>
html, body {{ margin: 0; height: 100%; background: #f4f1ea; font: 14px system-ui, sans-serif; }}
#view {{ width: 100%; height: 100%; display: block; }}
#bar {{ position: fixed; left: 12px; top: 10px; right: 12px; display: flex; gap: 12px;
        align-items: center; color: #333; pointer-events: none; }}
#bar button {{ pointer-events: auto; }}
</style>
</head>
<body>
<canvas id="view"></canvas>
<div id="bar"><button id="play">Play the shot</button><span id="info">loading {title} …</span></div>
<script type="application/json" id="vdanim-export">{data}</script>
<script>{script}</script>
</body>
</html>
"""


def write_viewer(export: str | os.PathLike[str], path: str | os.PathLike[str] | None = None
                 ) -> Path:
    """Write ``viewer.html`` (default: beside ``export``, a ``.glb`` or ``.gltf`` with its
    ``.bin``): one self-contained page, the viewer bundle inlined and the export embedded
    (base64), that loads it with three.js's GLTFLoader and lets you orbit it; the runtime
    changes the character with the view. Returns the page's path."""
    export = Path(export)
    if not export.is_file():
        raise InputError(f"cannot make a viewer for {export}: no such file")
    files = {export.name: export.read_bytes()}
    if export.suffix.lower() == ".gltf":
        doc = json.loads(files[export.name])
        for b in doc.get("buffers", []):
            uri = b.get("uri", "")
            if uri and not uri.startswith("data:"):
                files[uri] = (export.parent / uri).read_bytes()
    script = viewer_bundle().read_text(encoding="utf-8")
    data = json.dumps({"main": export.name,
                       "files": {k: base64.b64encode(v).decode("ascii")
                                 for k, v in files.items()}})
    page = _PAGE.format(title=html.escape(export.stem), data=data,
                        script=script.replace("</script", "<\\/script"))
    out = export.parent / VIEWER_NAME if path is None else Path(path)
    return atomic_write_text(out, page)


def write_blender_addon(path: str | os.PathLike[str]) -> Path:
    """Write the Blender add-on as a zip Blender installs (Preferences › Add-ons › Install
    from Disk): the folder ``vdanim_import/`` with its Python files. Returns the zip's path."""
    out = Path(path)
    if out.suffix.lower() != ".zip":
        raise InputError(f"the Blender add-on is a .zip, got {out}")
    src = addon_folder()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(src.rglob("*.py")):
            if "__pycache__" in f.parts:
                continue
            z.write(f, Path(ADDON_NAME) / f.relative_to(src))
    return atomic_write_bytes(out, buf.getvalue())
