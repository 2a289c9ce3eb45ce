"""PNG, MP4 and GIF writing (vdanim.render.video): written atomically, read back whole."""

from __future__ import annotations

import io

import numpy as np
import pytest

from vdanim.errors import InputError
from vdanim.render.progress import ProgressBar
from vdanim.render.video import read_png, read_video, write_png, write_video

W, H = 64, 48


def frames(n, w=W, h=H):
    """``n`` distinct frames: a bright square moving across a dark gradient."""
    out = []
    yy, xx = np.mgrid[0:h, 0:w]
    for i in range(n):
        f = np.stack([xx * 2, yy * 2, np.full_like(xx, 40)], -1).astype(np.uint8)
        x0 = 4 + 5 * i
        f[10:26, x0 : x0 + 16] = (250, 230, 40)
        out.append(f)
    return out


def test_png_round_trip(tmp_path):
    img = frames(1)[0]
    path = write_png(tmp_path / "frame.png", img)
    np.testing.assert_array_equal(read_png(path), img)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frame.png"]  # no temp file left


@pytest.mark.parametrize("ext", [".mp4", ".gif"])
def test_video_has_the_right_frame_count_and_size(tmp_path, ext):
    src = frames(7)
    n = write_video(tmp_path / f"clip{ext}", iter(src), fps=12, total=7, progress=False)
    assert n == 7
    back = read_video(tmp_path / f"clip{ext}")
    assert back.shape == (7, H, W, 3)
    # lossy, but the content survives: the square is where it was in each frame
    for a, b in zip(src, back, strict=True):
        assert np.abs(a.astype(int) - b.astype(int)).mean() < 12
        cols = np.nonzero(b[18, :, 0] > 180)[0]
        assert abs(cols.mean() - np.nonzero(a[18, :, 0] > 180)[0].mean()) < 1.5
    assert [p.name for p in tmp_path.iterdir()] == [f"clip{ext}"]


def test_mp4_is_h264(tmp_path):
    import subprocess

    import imageio_ffmpeg

    write_video(tmp_path / "c.mp4", frames(3), fps=24, progress=False)
    probe = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(tmp_path / "c.mp4")],
        capture_output=True, text=True,
    )
    assert "h264" in probe.stderr.lower() and "yuv420p" in probe.stderr


@pytest.mark.parametrize("name", ["frame.png", "clip.mp4", "clip.gif"])
def test_written_files_are_readable_by_all_and_keep_their_mode(tmp_path, name):
    """Not 0600 (what a bare mkstemp gives): a render is shared, served, copied."""
    path = tmp_path / name

    def write():
        if name.endswith(".png"):
            write_png(path, frames(1)[0])
        else:
            write_video(path, frames(3), fps=12, progress=False)

    write()
    assert (path.stat().st_mode & 0o777) == 0o644
    path.chmod(0o640)
    write()
    assert (path.stat().st_mode & 0o777) == 0o640


def test_failed_write_leaves_nothing_behind(tmp_path):
    target = tmp_path / "clip.mp4"
    target.write_bytes(b"previous version")

    def broken():
        yield from frames(2)
        raise RuntimeError("render failed")

    with pytest.raises(RuntimeError, match="render failed"):
        write_video(target, broken(), progress=False)
    assert target.read_bytes() == b"previous version"  # the old file is untouched
    assert [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]


def test_bad_video_input_is_rejected(tmp_path):
    with pytest.raises(InputError, match="even"):
        write_video(tmp_path / "odd.mp4", frames(2, w=63), progress=False)
    with pytest.raises(InputError, match="same size"):
        write_video(tmp_path / "mix.gif", [frames(1)[0], frames(1, w=32)[0]], progress=False)
    with pytest.raises(InputError, match="no frames"):
        write_video(tmp_path / "none.gif", [], progress=False)
    with pytest.raises(InputError, match=r"\.mp4 or \.gif"):
        write_video(tmp_path / "clip.avi", frames(2))
    with pytest.raises(InputError, match="uint8"):
        write_video(tmp_path / "f.gif", [np.zeros((H, W, 3))], progress=False)
    with pytest.raises(InputError, match="fps"):
        write_video(tmp_path / "f.gif", frames(2), fps=0)
    with pytest.raises(InputError, match="does not exist"):
        write_png(tmp_path / "missing" / "f.png", frames(1)[0])
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())


def test_progress_bar_draws_on_its_stream():
    out = io.StringIO()
    with ProgressBar(4, "render", stream=out, enabled=True, max_rate=1e9) as bar:
        for _ in range(4):
            bar.update()
    text = out.getvalue()
    assert "render" in text and "4/4" in text and "[" + "#" * 30 + "]" in text
    assert text.endswith("\n")
    quiet = io.StringIO()
    with ProgressBar(4, stream=quiet) as bar:  # not a terminal: silent by default
        bar.update(4)
    assert quiet.getvalue() == ""


@pytest.mark.parametrize("ext", ["mp4", "gif"])
def test_a_ctrl_c_swallowed_by_a_finaliser_still_stops_the_video(tmp_path, ext):
    """SIGINT's KeyboardInterrupt raised inside a finaliser is only printed as "ignored";
    the recorded interrupt stops the video at the next frame, and the old file stays."""
    from vdanim import interrupt

    path = tmp_path / f"v.{ext}"
    write_video(path, frames(2), fps=10)
    old = path.read_bytes()

    def frames_with_a_lost_interrupt():
        for i, f in enumerate(frames(8)):
            if i == 3:
                try:   # what happens when the signal lands in a __del__
                    interrupt._handler(2, None)
                except KeyboardInterrupt:
                    pass
            yield f

    interrupt.reset()
    try:
        with pytest.raises(KeyboardInterrupt):
            write_video(path, frames_with_a_lost_interrupt(), fps=10)
    finally:
        interrupt.reset()
    assert path.read_bytes() == old
    assert [p.name for p in tmp_path.iterdir()] == [path.name]
