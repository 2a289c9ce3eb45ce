"""Write the README's pictures, ``docs/img/demo_orbit.png``, ``docs/img/demo_shot.png`` and
``docs/img/match_sheet.png``, from a run of ``vdanim demo`` (small PNGs: six frames of the
orbit, seven of the shot, and the match sheet).

    .venv/bin/python examples/make_readme_images.py
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from vdanim.demo import run_demo

ROOT = Path(__file__).resolve().parents[1]
FRAME_PX = 200      #: height of each frame in the strips
SHEET_WIDTH = 1400  #: width of the match sheet (two cells of three panels a row)


def strip_row(path: Path):
    """The frames of a demo strip (square frames side by side), cropped to the box of ink
    they share (the empty paper around the character) and scaled to :data:`FRAME_PX` high."""
    from PIL import Image

    strip = Image.open(path).convert("RGB")
    n = strip.width // strip.height
    frames = [strip.crop((i * strip.height, 0, (i + 1) * strip.height, strip.height))
              for i in range(n)]
    arr = np.stack([np.asarray(f) for f in frames])
    ink = (arr.min(axis=3) < 200).any(axis=0)
    ys, xs = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    pad = 8
    box = (max(0, xs[0] - pad), max(0, ys[0] - pad), min(strip.height, xs[-1] + pad),
           min(strip.height, ys[-1] + pad))
    frames = [f.crop(box) for f in frames]
    w = round(frames[0].width * FRAME_PX / frames[0].height)
    frames = [f.resize((w, FRAME_PX), Image.Resampling.LANCZOS) for f in frames]
    row = Image.new("RGB", (w * len(frames), FRAME_PX), (255, 255, 255))
    for i, f in enumerate(frames):
        row.paste(f, (i * w, 0))
    return row


def main() -> int:
    from PIL import Image

    out = ROOT / "docs" / "img"
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        run_demo(out_dir=tmp, progress=False)
        strip_row(Path(tmp) / "strip.png").save(out / "demo_orbit.png", optimize=True)
        strip_row(Path(tmp) / "shot_strip.png").save(out / "demo_shot.png", optimize=True)
        sheet = Image.open(Path(tmp) / "match_sheet.png").convert("RGB")
        h = round(sheet.height * SHEET_WIDTH / sheet.width)
        sheet.resize((SHEET_WIDTH, h), Image.Resampling.LANCZOS).quantize(
            colors=96, dither=Image.Dither.NONE).save(out / "match_sheet.png", optimize=True)
    for name in ("demo_orbit.png", "demo_shot.png", "match_sheet.png"):
        p = out / name
        print(f"wrote {p.relative_to(ROOT)} ({p.stat().st_size // 1024} KB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
