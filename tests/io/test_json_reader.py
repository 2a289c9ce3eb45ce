"""Tests of vdanim.io.jsonfile: strict, bounded JSON; every failure a one-line vdanim error."""

from __future__ import annotations

import json
import os

import pytest

from _audit import opened_files
from vdanim.errors import AssetError, InputError
from vdanim.io import jsonfile
from vdanim.io.jsonfile import MAX_JSON_DEPTH, json_depth, parse_json, read_json
from vdanim.io.skeleton_json import load_skeleton, save_skeleton


def test_read_json_reads_utf8_with_or_without_a_bom(tmp_path):
    doc = {"name": "Zoë", "xs": [1, 2.5, -3e-7], "nested": {"a": [None, True]}}
    (tmp_path / "a.json").write_text(json.dumps(doc, ensure_ascii=False), encoding="utf-8")
    (tmp_path / "b.json").write_bytes(b"\xef\xbb\xbf" + json.dumps(doc).encode())
    assert read_json(tmp_path / "a.json") == doc
    assert read_json(tmp_path / "b.json") == doc


def test_a_100000_deep_file_is_refused_without_recursion(tmp_path):
    p = tmp_path / "deep.json"
    p.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(InputError, match=rf"deep.json: JSON nested 100000 levels deep, more "
                                         rf"than {MAX_JSON_DEPTH}"):
        read_json(p)
    deep_dict = '{"a":' * 100_000 + "1" + "}" * 100_000
    with pytest.raises(AssetError, match="nested 100000 levels"):
        parse_json(deep_dict, where="marks", error=AssetError)
    ok = "[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH
    assert json_depth(ok.encode()) == MAX_JSON_DEPTH
    parse_json(ok, where="x")                                  # the limit itself is fine
    with pytest.raises(InputError, match="nested"):
        parse_json("[" + ok + "]", where="x")


def test_json_depth_ignores_brackets_in_strings():
    text = r'["[[[\"[[", {"a": "}}}{{{\\", "b": [[]]}]'
    assert json.loads(text)[0] == '[[["[['
    assert json_depth(text.encode()) == 4
    assert json_depth(b'"just a string"') == 0 and json_depth(b"12") == 0


def test_numbers_python_would_choke_on_are_refused():
    with pytest.raises(InputError, match=r"p.json: an integer has 5001 digits, more than 4300"):
        parse_json("[" + "7" * 5001 + "]", where="p.json")
    with pytest.raises(InputError, match="digits"):
        parse_json("-" + "7" * 5001, where="p.json")
    assert parse_json("[" + "7" * 4300 + "]", where="x")[0] == int("7" * 4300)
    for bad, msg in (("[NaN]", "NaN is not a JSON number"),
                     ("[-Infinity]", "-Infinity is not a JSON number"),
                     ("[1e999]", "too large for a 64-bit float")):
        with pytest.raises(InputError, match=msg):
            parse_json(bad, where="x")
    assert parse_json("[NaN, 1e999]", where="x", allow_nan=True)[1] == float("inf")


def test_non_utf8_and_syntax_errors_say_what_is_wrong(tmp_path):
    p = tmp_path / "latin1.json"
    p.write_bytes('{"name": "Zoë"}'.encode("latin-1"))
    with pytest.raises(InputError, match=r"latin1.json: not UTF-8 text \(byte 0xeb at offset "
                                         r"12\); save it as UTF-8"):
        read_json(p)
    with pytest.raises(InputError, match=r"x: not valid JSON \(line 2, column 7: Expecting "
                                         r"value\)"):
        parse_json('{"a": 1,\n "b": }', where="x")


def test_read_json_refuses_non_regular_and_big_files(tmp_path, monkeypatch):
    os.mkfifo(tmp_path / "pipe.json")
    with opened_files() as log, pytest.raises(InputError, match="FIFO"):
        read_json(tmp_path / "pipe.json")
    assert log == []
    (tmp_path / "big.json").write_text("[" + "0," * 100 + "0]")
    with pytest.raises(AssetError, match="more than the limit of 100 bytes"):
        read_json(tmp_path / "big.json", max_bytes=100, error=AssetError)
    monkeypatch.setattr(jsonfile, "MAX_JSON_DEPTH", 2000)   # beyond the recursion limit
    with pytest.raises(InputError, match="nested too deeply to read"):
        parse_json("[" * 1900 + "]" * 1900, where="x")


def test_the_skeleton_loader_uses_it(tmp_path):
    (tmp_path / "in.json").write_text(json.dumps({"joints": [
        {"name": "hips", "parent": None, "head": [0, 1, 0]},
        {"name": "spine", "parent": "hips", "head": [0, 1.2, 0]}]}))
    sk = load_skeleton(tmp_path / "in.json")
    save_skeleton(sk, tmp_path / "sk.json")
    assert load_skeleton(tmp_path / "sk.json").names == ["hips", "spine"]
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(AssetError, match="deep.json: JSON nested 100000 levels"):
        load_skeleton(tmp_path / "deep.json")
    (tmp_path / "latin.json").write_bytes(b'{"joints": "\xe9"}')
    with pytest.raises(AssetError, match="latin.json: not UTF-8 text"):
        load_skeleton(tmp_path / "latin.json")
