"""vdanim.export.viewsphere_data: the view sphere as JSON-safe data, the numpy reference that
computes the weights from the data alone, its schema in docs/export.md, and the committed test
vectors of the TypeScript runtime (web/vdanim-three/test/vectors)."""

from __future__ import annotations

import copy
import importlib.util
import json
import re
from pathlib import Path

import numpy as np
import pytest

from vdanim.errors import InputError
from vdanim.export import KINDS, ViewSphereData, view_sphere_data, weights_from_data
from vdanim.export.viewsphere_data import FIELDS
from vdanim.viewsphere import SHARPENING, SNAP, ViewSphere

ROOT = Path(__file__).resolve().parents[2]


def _load_script():
    spec = importlib.util.spec_from_file_location("make_web_vectors",
                                                  ROOT / "scripts" / "make_web_vectors.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


VEC = _load_script()
CASES = [(name, rule, alpha) for name in VEC.SPHERES for rule, alpha in VEC.SETTINGS]


def _dense(idx: np.ndarray, w: np.ndarray, n_keys: int) -> np.ndarray:
    out = np.zeros(n_keys)
    np.add.at(out, np.asarray(idx, dtype=np.int64), w)
    return out


def test_the_key_sets_cover_every_kind() -> None:
    kinds = {ViewSphere.from_viewpoints(v).kind for v in VEC.SPHERES.values()}
    assert kinds == set(KINDS)


@pytest.mark.parametrize(("name", "rule", "alpha"), CASES)
def test_weights_from_the_data_equal_the_spheres(name: str, rule: str, alpha: float) -> None:
    """From the JSON text alone, weights and rest equal ViewSphere's to 1e-12 on 200 random
    directions of random length, and exactly at every key and virtual viewpoint."""
    vps = VEC.SPHERES[name]
    sphere = ViewSphere.from_viewpoints(vps, alpha, sharpening=rule)
    text = json.dumps(view_sphere_data(sphere), allow_nan=False)
    data = ViewSphereData.from_dict(json.loads(text))
    assert data.kind == sphere.kind and data.n_keys == sphere.n_keys
    rng = np.random.default_rng(3)
    dirs = rng.normal(size=(200, 3)) * rng.uniform(0.01, 100.0, (200, 1))
    ref = sphere.weights_batch(dirs)
    want = ref.dense(sphere.n_keys)
    worst = 0.0
    for n, d in enumerate(dirs):
        idx, w, rest = data.weights(d)
        assert len(idx) <= 3 and np.all(w >= 0) and rest >= 0
        assert w.sum() + rest == pytest.approx(1.0, abs=1e-12)
        worst = max(worst, np.abs(_dense(idx, w, sphere.n_keys) - want[n]).max(),
                    abs(rest - ref.rest[n]))
    assert worst <= 1e-12
    for k, v in enumerate(sphere.viewpoints):
        idx, w, rest = data.weights(v)
        np.testing.assert_array_equal(_dense(idx, w, sphere.n_keys), np.eye(sphere.n_keys)[k])
        assert rest == 0.0
    for v in data.virtual:
        idx, w, rest = data.weights(v)
        assert rest == 1.0 and np.all(w == 0.0)


def test_the_data_carries_the_spheres_own_unit_vectors_bit_for_bit() -> None:
    sphere = ViewSphere.from_viewpoints(VEC.SPHERES["one_sided_3"], 2.0, sharpening="power")
    d = json.loads(json.dumps(view_sphere_data(sphere)))
    tri = sphere.triangulation
    assert tri is not None
    np.testing.assert_array_equal(np.asarray(d["keys"] + d["virtual"]), tri.points)
    np.testing.assert_array_equal(np.asarray(d["triangles"]), tri.simplices)
    assert (d["kind"], d["sharpness"], d["sharpening"], d["snap"]) == (
        "one_sided", 2.0, "power", SNAP)
    assert sorted(d) == sorted(FIELDS)
    inf = view_sphere_data(ViewSphere.from_viewpoints(np.eye(3), np.inf))
    assert inf["sharpness"] == "inf" and ViewSphereData.from_dict(inf).sharpness == np.inf
    pair = view_sphere_data(ViewSphere.from_viewpoints([[0, 0, 3.0], [4.0, 0, 0]]))
    assert pair["keys"] == [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]] and pair["triangles"] == []


def test_weights_from_data_takes_the_dict_and_checks_the_direction() -> None:
    sphere = ViewSphere.from_viewpoints(VEC.SPHERES["hull_axes"], 3.0)
    data = view_sphere_data(sphere)
    d = np.array([0.3, -0.2, 0.9])
    idx, w, rest = weights_from_data(data, d)
    ref_idx, ref_w = sphere.weights(d)
    np.testing.assert_allclose(_dense(idx, w, 6), _dense(ref_idx, ref_w, 6), atol=1e-12)
    assert rest == 0.0
    for bad, match in [([0, 0, 0], "zero vector"), ([1, np.nan, 0], "NaN"),
                       ([1, 0], r"shape \(3,\)")]:
        with pytest.raises(InputError, match=match):
            weights_from_data(data, bad)


def _mutations() -> list[tuple[str, object, str]]:
    """(field, bad value, message) for the hull of the six axes."""
    return [
        ("version", 2, "version 2 is not supported"),
        ("version", True, "version True"),
        ("kind", "sphere", "unknown kind 'sphere'"),
        ("kind", "pair", "cannot have 6 keys"),
        ("kind", "one_sided", "virtual viewpoints"),
        ("keys", [[1, 0, 0]] * 5 + [[2.0, 0, 0]], r"keys\[5\] is not a unit vector"),
        ("keys", [[1, 0]] * 6, "shape"),
        ("keys", "north", "numeric array"),
        ("virtual", [[0.0, 0.0, 1.0]], "virtual viewpoints"),
        ("triangles", [], "needs triangles"),
        ("triangles", [[0, 1, 2.5]] * 8, "integer indices"),
        ("triangles", [[0, 1, 9]] * 8, "out of range"),
        ("triangles", [[0, 0, 1]] * 8, "repeats a corner"),
        ("triangles", [[0, 1, 2]] * 8, r"viewpoints \[3, 4, 5\] are in no triangle"),
        ("triangles", "all", "list of index triples"),
        ("sharpness", 0.0, "must be > 0"),
        ("sharpness", "Infinity", "a number > 0"),
        ("sharpness", True, "a number > 0"),
        ("sharpening", "cubic", "unknown sharpening"),
        ("snap", 0.5, r"snap must be in \[0, 0.5\)"),
        ("snap", None, "snap must be"),
    ]


@pytest.mark.parametrize(("field", "value", "match"), _mutations())
def test_malformed_data_is_an_input_error_naming_the_field(field: str, value: object,
                                                           match: str) -> None:
    data = view_sphere_data(ViewSphere.from_viewpoints(VEC.SPHERES["hull_axes"]))
    ViewSphereData.from_dict(data)  # the unmodified data is fine
    bad = copy.deepcopy(data)
    bad[field] = value
    with pytest.raises(InputError, match=match):
        ViewSphereData.from_dict(bad)


def test_missing_unknown_and_flat_data_are_input_errors() -> None:
    data = view_sphere_data(ViewSphere.from_viewpoints(VEC.SPHERES["hull_axes"]))
    with pytest.raises(InputError, match="JSON object"):
        ViewSphereData.from_dict([data])
    with pytest.raises(InputError, match=r"missing the fields \['snap'\]"):
        ViewSphereData.from_dict({k: v for k, v in data.items() if k != "snap"})
    with pytest.raises(InputError, match=r"unknown fields \['weights'\]"):
        ViewSphereData.from_dict({**data, "weights": []})
    # a triangle through the centre (two antipodal corners) holds no direction
    flat = copy.deepcopy(data)
    keys = np.asarray(flat["keys"])
    t = flat["triangles"]
    a = int(np.argmin(keys @ keys[t[0][0]]))  # the antipode of the first corner
    t[0] = [t[0][0], a, t[0][1] if t[0][1] != a else t[0][2]]
    with pytest.raises(InputError, match="flat or passes through the centre"):
        ViewSphereData.from_dict(flat)
    with pytest.raises(InputError, match="needs a ViewSphere"):
        view_sphere_data(data)


def _doc_schema() -> dict:
    """The JSON schema of docs/export.md: the ```json block after the heading "### Schema"
    of the section "The view-sphere data"."""
    text = (ROOT / "docs" / "export.md").read_text()
    section = text.split("## The view-sphere data", 1)[1]
    m = re.search(r"### Schema.*?```json\n(.*?)\n```", section, re.S)
    assert m, "docs/export.md: no ```json schema block under '### Schema'"
    return json.loads(m.group(1))


def test_the_schema_in_the_docs_describes_the_data() -> None:
    """The schema lists exactly the fields view_sphere_data writes, all required, no others,
    with the kinds, sharpening rules and version the code has. (The TypeScript tests validate
    every vector file's data against the same schema with a JSON-schema validator.)"""
    schema = _doc_schema()
    assert schema["type"] == "object" and schema["additionalProperties"] is False
    assert sorted(schema["required"]) == sorted(FIELDS)
    assert sorted(schema["properties"]) == sorted(FIELDS)
    props = schema["properties"]
    assert props["version"]["const"] == 1
    assert props["kind"]["enum"] == list(KINDS)
    assert props["sharpening"]["enum"] == list(SHARPENING)
    assert {"const": "inf"} in props["sharpness"]["oneOf"]


def _assert_close(fresh: object, committed: object, where: str, tol: float) -> None:
    """Same structure and strings, numbers within tol (ints exactly)."""
    if isinstance(fresh, dict):
        assert isinstance(committed, dict) and sorted(fresh) == sorted(committed), where
        for k in fresh:
            _assert_close(fresh[k], committed[k], f"{where}.{k}", tol)
    elif isinstance(fresh, list):
        assert isinstance(committed, list) and len(fresh) == len(committed), where
        if fresh and all(isinstance(x, float | int) and not isinstance(x, bool)
                         for x in fresh + committed):
            diff = np.abs(np.asarray(fresh, float) - np.asarray(committed, float)).max()
            assert diff <= tol, f"{where}: differs by {diff:.3g}"
        else:
            for i, (a, b) in enumerate(zip(fresh, committed, strict=True)):
                _assert_close(a, b, f"{where}[{i}]", tol)
    elif isinstance(fresh, float):
        assert isinstance(committed, float | int) and abs(fresh - committed) <= tol, where
    else:
        assert fresh == committed, f"{where}: {fresh!r} != {committed!r}"


def test_the_committed_vectors_are_pythons_current_output() -> None:
    """Regenerated in memory, every vector file equals the committed one to 1e-9 (key
    indices exactly, except where a direction sits on a shared edge: there the dense weights
    are compared). A change in Python's weights or blends fails here until the vectors are
    rewritten (``python scripts/make_web_vectors.py``) — and then Vitest fails until the
    TypeScript follows."""
    fresh = VEC.build_vectors()
    committed_names = sorted(p.name for p in VEC.VECTORS.glob("*.json"))
    assert committed_names == sorted(fresh), "run python scripts/make_web_vectors.py"
    for name, obj in fresh.items():
        committed = json.loads((VEC.VECTORS / name).read_text())
        if name.startswith("viewsphere_"):
            for k, (case, ref) in enumerate(zip(obj["cases"], committed["cases"], strict=True)):
                # dense weights: on a tie between two triangles (a direction on their shared
                # edge) either triangle is right
                K = len(case["data"]["keys"])
                a = _dense_rows(case["idx"], case["w"], K)
                b = _dense_rows(ref.pop("idx"), ref.pop("w"), K)
                assert np.abs(a - b).max() <= 1e-9, f"{name} case {k}: weights differ"
                case.pop("idx"), case.pop("w")
                # a degenerate hull (keys on a great circle) comes in qhull's order, which
                # changes with scipy's version: the same triangles, in any order
                tri = [case["data"].pop("triangles"), ref["data"].pop("triangles")]
                assert (sorted(sorted(t) for t in tri[0])
                        == sorted(sorted(t) for t in tri[1])), f"{name} case {k}: triangles"
        _assert_close(obj, committed, name, 1e-9)


def _dense_rows(idx: list, w: list, n_keys: int) -> np.ndarray:
    """(N, n_keys) dense weights of (N, 3) corner indices (−1: none) and weights."""
    idx, w = np.asarray(idx), np.asarray(w, dtype=np.float64)
    out = np.zeros((idx.shape[0], n_keys))
    rows = np.repeat(np.arange(idx.shape[0]), idx.shape[1]).reshape(idx.shape)
    ok = idx >= 0
    np.add.at(out, (rows[ok], idx[ok]), w[ok])
    return out
