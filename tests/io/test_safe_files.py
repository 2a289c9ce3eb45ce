"""Tests of vdanim.io.files: references kept inside a folder, regular files only, sizes capped,
and nothing outside the folder opened (audited with tests/_audit.py)."""

from __future__ import annotations

import os
from pathlib import Path, PurePosixPath

import pytest

from _audit import assert_opened_only_inside, opened_files, outside
from vdanim.errors import AssetError, InputError
from vdanim.io.files import (
    check_regular,
    format_bytes,
    read_regular,
    reference_path,
    resolve_inside,
)


@pytest.fixture
def folder(tmp_path) -> Path:
    """tmp/asset/{a.bin, sub/b.bin}, and tmp/outside/secret.bin beside it."""
    (tmp_path / "asset" / "sub").mkdir(parents=True)
    (tmp_path / "asset" / "a.bin").write_bytes(b"A" * 10)
    (tmp_path / "asset" / "sub" / "b.bin").write_bytes(b"B" * 20)
    (tmp_path / "outside").mkdir()
    (tmp_path / "outside" / "secret.bin").write_bytes(b"S" * 12345)
    return tmp_path / "asset"


@pytest.mark.parametrize("ref, rule", [
    ("../outside/secret.bin", "'..' part"),
    ("../../../../etc/passwd", "'..' part"),
    ("sub/../../outside/secret.bin", "'..' part"),
    ("sub/../a.bin", "'..' part"),              # read as written, even when it comes back
    ("..\\outside\\secret.bin", "'..' part"),
    ("/etc/passwd", "absolute path"),
    ("/proc/self/environ", "absolute path"),
    ("/dev/zero", "absolute path"),
    ("\\\\server\\share\\x.bin", "absolute path"),
    ("C:\\Windows\\x.bin", "absolute path"),
    ("file:///etc/passwd", "URL or drive path"),
    ("https://example.com/a.bin", "URL or drive path"),
    ("a\x00.bin", "NUL"),
    ("", "non-empty"),
])
def test_resolve_inside_refuses_every_way_out(folder, ref, rule):
    with pytest.raises(InputError, match="the reference") as info:
        resolve_inside(folder, ref, what="the reference")
    assert rule in str(info.value)
    assert "12345" not in str(info.value)   # nothing of the outside file is shown


def test_resolve_inside_follows_symlinks_and_refuses_an_escape(folder):
    (folder / "inner.bin").symlink_to(folder / "sub" / "b.bin")
    (folder / "escape.bin").symlink_to(folder.parent / "outside" / "secret.bin")
    (folder / "linkdir").symlink_to(folder.parent / "outside", target_is_directory=True)
    assert resolve_inside(folder, "inner.bin", what="x") == (folder / "sub" / "b.bin").resolve()
    assert resolve_inside(folder, "./sub//b.bin", what="x") == (folder / "sub" / "b.bin")
    for ref in ("escape.bin", "linkdir/secret.bin"):
        with pytest.raises(InputError, match="symbolic link that leads outside"):
            resolve_inside(folder, ref, what=ref)
    with pytest.raises(AssetError, match="absolute"):   # the caller's error class
        resolve_inside(folder, "/etc/passwd", what="x", error=AssetError)


def test_check_regular_refuses_folders_devices_fifos_and_big_files(folder):
    assert check_regular(folder / "a.bin", what="a", max_bytes=10) == 10
    with pytest.raises(InputError, match="more than the limit of 9 bytes"):
        check_regular(folder / "a.bin", what="a", max_bytes=9)
    with pytest.raises(InputError, match="a folder, not a regular file"):
        check_regular(folder / "sub", what="sub", max_bytes=100)
    with pytest.raises(InputError, match="no such file"):
        check_regular(folder / "none.bin", what="none", max_bytes=100)
    os.mkfifo(folder / "pipe.bin")
    with opened_files() as log:
        with pytest.raises(InputError, match="FIFO or socket, not a regular file"):
            read_regular(folder / "pipe.bin", what="pipe", max_bytes=100)
        if Path("/dev/zero").exists():
            with pytest.raises(InputError, match="device"):
                read_regular("/dev/zero", what="zero", max_bytes=100)
    assert log == []                     # refused by stat: neither was opened


def test_read_regular_reads_no_more_than_asked(folder):
    assert read_regular(folder / "sub" / "b.bin", what="b", max_bytes=100, length=5) == b"B" * 5
    with pytest.raises(InputError, match="has 20 bytes, 21 were expected"):
        read_regular(folder / "sub" / "b.bin", what="b", max_bytes=100, length=21)
    with opened_files() as log:
        assert read_regular(folder / "a.bin", what="a", max_bytes=10) == b"A" * 10
    assert log == [(folder / "a.bin").resolve()]
    assert_opened_only_inside(log, folder)
    assert outside(log, folder / "sub") == log


def test_reference_path_is_the_path_resolve_inside_reads(folder):
    for ref in ("sub/b.bin", "./sub//b.bin", "sub\\b.bin", "sub/./b.bin"):
        assert reference_path(ref) == PurePosixPath("sub/b.bin")
        assert resolve_inside(folder, ref, what=ref) == folder / reference_path(ref)


def test_format_bytes():
    assert [format_bytes(n) for n in (17, 2048, 3 * 2**20 + 2**19, 2**30)] == [
        "17 bytes", "2 KiB", "3.5 MiB", "1 GiB"]
