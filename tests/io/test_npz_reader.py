"""Tests of vdanim.io.npzfile and the character .npz loader on files that are not what they say."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from vdanim.errors import AssetError, InputError
from vdanim.io import load_character, npzfile
from vdanim.io.npzfile import read_npz


def test_read_npz_gives_what_np_savez_stored(tmp_path):
    arrays = {"v": np.arange(12.0).reshape(4, 3), "f": np.asfortranarray(np.eye(3, dtype="<i4")),
              "big_endian": np.arange(5, dtype=">u2"), "empty": np.zeros((0, 3)),
              "header": np.array(json.dumps({"a": 1}))}
    np.savez_compressed(tmp_path / "a.npz", **arrays)
    np.savez(tmp_path / "b.npz", **arrays)
    for name in ("a.npz", "b.npz"):
        got = read_npz(tmp_path / name)
        assert sorted(got) == sorted(arrays)
        for k, a in arrays.items():
            assert got[k].dtype == a.dtype and got[k].shape == a.shape
            np.testing.assert_array_equal(got[k], a)
            assert got[k].flags.writeable
    assert str(read_npz(tmp_path / "a.npz")["header"]) == '{"a": 1}'


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def _npy(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=True)
    return buf.getvalue()


def _truncated_zip() -> bytes:
    full = _zip({"v.npy": _npy(np.arange(1000.0))})
    return full[: len(full) // 2]


@pytest.mark.parametrize("content, match", [
    (b"", "not an .npz file"),
    (b"hello, I am a text file\n", "not an .npz file"),
    (bytes(range(256)) * 4, "not an .npz file"),
    (_npy(np.arange(3.0)), "not an .npz file"),                # a bare .npy renamed
    (b"PK\x03\x04" + b"\x00" * 60, "not an .npz file"),
    (_truncated_zip(), "not an .npz file"),
    (_zip({"notes.txt": b"hi"}), r"member 'notes.txt' is not a \.npy array"),
    (_zip({"v.npy": _npy(np.array([{"a": 1}], dtype=object))}), "Python objects"),
    (_zip({"v.npy": b"\x93NUMPY\x01\x00garbage"}), r"array 'v' is damaged"),
    (_zip({"v.npy": _npy(np.arange(100.0))[:-8]}), "cut short"),
])
def test_not_an_npz_is_a_clear_asset_error(tmp_path, content, match):
    p = tmp_path / "x.npz"
    p.write_bytes(content)
    with pytest.raises(AssetError, match=match) as info:
        read_npz(p)
    assert str(info.value).startswith(f"{p}: ") and str(info.value).count(str(p)) == 1
    with pytest.raises(AssetError, match=match):
        load_character(p)                               # no exit-5 internal error


def test_a_header_claiming_a_huge_array_is_refused_before_allocating(tmp_path):
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    p = tmp_path / "x.npz"
    p.write_bytes(_zip({"v.npy": header.getvalue() + b"\x00" * 64}))
    with pytest.raises(AssetError, match=r"claims \(1000000000000,\) float64 \(7450.6 GiB\), "
                                         r"more than the 192 bytes stored"):
        read_npz(p)


def test_a_zip_bomb_is_refused_before_decompressing(tmp_path, monkeypatch):
    p = tmp_path / "bomb.npz"
    np.savez_compressed(p, zeros=np.zeros(2**20))              # 8 MiB packed into ~8 KiB
    assert p.stat().st_size < 100_000
    monkeypatch.setattr(npzfile, "MAX_NPZ_UNPACKED_BYTES", 2**20)
    with pytest.raises(AssetError, match=r"unpack to 8.0 MiB, more than the limit of 1 MiB"):
        read_npz(p)


def test_the_character_npz_header_is_checked(tmp_path):
    def write(**arrays):
        base = {"vertices": np.zeros((3, 3)), "faces": np.array([[0, 1, 2]]),
                "surface_faces": np.zeros(0, int), "surface_barycentric": np.zeros((0, 3))}
        np.savez(tmp_path / "c.npz", **(base | arrays))
        return tmp_path / "c.npz"

    with pytest.raises(AssetError, match="no 'header' array"):
        load_character(write())
    with pytest.raises(AssetError, match="must be one JSON string"):
        load_character(write(header=np.arange(3)))
    with pytest.raises(AssetError, match=r"c.npz: header: JSON nested 5000 levels"):
        load_character(write(header=np.array("[" * 5000 + "]" * 5000)))
    with pytest.raises(AssetError, match="c.npz: header: not valid JSON"):
        load_character(write(header=np.array("{")))
    head = {"format": "vdanim.character", "version": 1, "skeleton": {}, "surface_names": 5}
    with pytest.raises(AssetError, match="surface_names must be a list of strings"):
        load_character(write(header=np.array(json.dumps(head))))
    with pytest.raises(InputError, match="x.npz: no such file"):
        read_npz(tmp_path / "x.npz", error=InputError)
