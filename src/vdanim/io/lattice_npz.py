"""vdanim's lattice file (``.npz``): a :class:`~vdanim.lattice.Lattice` saved losslessly,
with its cell bones, vertex weights, grid, and the mesh's recorded cells.

Format (:data:`LATTICE_FORMAT`, version :data:`LATTICE_VERSION`): an ``np.savez_compressed``
archive with a JSON ``header`` (format, version, ``bone_names``, ``smoothing``,
``max_influences``, ``grid`` origin/spacing/shape or null, ``weights_from``) and the arrays
``vertices (L, 3)`` float64, ``tets (T, 4)`` int64, ``cell_bones (T,)`` int64, ``weights
(L, J)`` float64, ``grid_cubes (C, 3)`` int64 (with a grid), ``mesh_vertices (V, 3)`` and
``mesh_cells (V,)`` (when recorded). Version 1 files (no ``weights_from``) still load.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
import zlib
from pathlib import Path

import numpy as np

from vdanim.atomic import atomic_write_bytes
from vdanim.errors import AssetError, DegenerateInputError, InputError
from vdanim.lattice.cells import as_int_array
from vdanim.lattice.grid import GridInfo
from vdanim.lattice.model import WEIGHT_SOURCES, Lattice
from vdanim.lattice.weights import DEFAULT_MAX_INFLUENCES

__all__ = ["LATTICE_FORMAT", "LATTICE_VERSION", "save_lattice", "load_lattice"]

LATTICE_FORMAT = "vdanim-lattice"
#: the version :func:`save_lattice` writes (a project's lattice cache key includes it)
LATTICE_VERSION = 2


def save_lattice(lattice: Lattice, path: str | os.PathLike) -> Path:
    """Write ``lattice`` to ``path`` (.npz) atomically (temp file + ``os.replace``); returns
    the path. Parent folders are created."""
    if not isinstance(lattice, Lattice):
        raise InputError(f"expected a vdanim Lattice, got {type(lattice).__name__}")
    header = {
        "format": LATTICE_FORMAT, "version": LATTICE_VERSION,
        "bone_names": list(lattice.bone_names), "smoothing": int(lattice.smoothing),
        "max_influences": int(lattice.max_influences),
        "grid": None if lattice.grid is None else lattice.grid.to_dict(),
        "weights_from": lattice.weights_from,
    }
    arrays = {"vertices": lattice.vertices, "tets": lattice.tets, "cell_bones": lattice.cell_bones,
              "weights": lattice.weights}
    if lattice.grid is not None:
        arrays["grid_cubes"] = lattice.grid.cubes
    if lattice.mesh_cells is not None:
        arrays["mesh_vertices"] = lattice.mesh_vertices
        arrays["mesh_cells"] = lattice.mesh_cells
    buf = io.BytesIO()
    np.savez_compressed(buf, header=np.array(json.dumps(header)), **arrays)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_bytes(path, buf.getvalue())


def load_lattice(path: str | os.PathLike) -> Lattice:
    """Read a lattice written by :func:`save_lattice`; :class:`AssetError` names what is wrong
    (not a lattice, truncated or corrupt, a newer version, a missing or malformed field)."""
    try:
        path = Path(path)
    except TypeError:
        raise InputError(f"path must be a file name, got {type(path).__name__}") from None
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise AssetError(f"{path} is a single .npy array, not a lattice file")
            arrays = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise InputError(f"no lattice file at {path}") from None
    except AssetError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise AssetError(f"{path} is not a lattice file, or it is truncated or corrupt "
                         f"({type(exc).__name__}: {exc})") from None
    try:
        header = json.loads(str(arrays.pop("header")))
    except (KeyError, json.JSONDecodeError):
        raise AssetError(f"{path} has no valid lattice header") from None
    if not isinstance(header, dict):
        raise AssetError(f"{path} has no valid lattice header (not a JSON object)")
    if header.get("format") != LATTICE_FORMAT:
        raise AssetError(f"{path} is not a vdanim lattice (format {header.get('format')!r})")
    version = header.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise AssetError(f"{path}: the lattice version must be a whole number ≥ 1, got "
                         f"{version!r}")
    if version > LATTICE_VERSION:
        raise AssetError(f"{path} is lattice version {version}; this vdanim reads "
                         f"up to {LATTICE_VERSION}: upgrade vdanim")
    for name in ("vertices", "tets", "cell_bones", "weights"):
        if name not in arrays:
            raise AssetError(f"{path} is missing the lattice field {name!r}")
    names = header.get("bone_names")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise AssetError(f"{path}: the header's bone_names must be a list of joint names")
    for name, default in (("smoothing", 0), ("max_influences", DEFAULT_MAX_INFLUENCES)):
        value = header.get(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise AssetError(f"{path}: the header's {name} must be a whole number, got "
                             f"{value!r}")
    weights_from = header.get("weights_from", "cells")
    if weights_from not in WEIGHT_SOURCES:
        raise AssetError(f"{path}: the header's weights_from must be one of "
                         f"{', '.join(WEIGHT_SOURCES)}, got {weights_from!r}")
    grid = None
    if header.get("grid") is not None:
        g = header["grid"]
        if "grid_cubes" not in arrays:
            raise AssetError(f"{path} has a grid but no grid_cubes")
        try:
            grid = GridInfo(np.asarray(g["origin"], dtype=np.float64),
                            float(g["spacing"]), np.asarray(g["shape"], dtype=np.int64),
                            as_int_array("grid_cubes", arrays["grid_cubes"], (None, 3)))
        except (KeyError, TypeError, ValueError) as exc:
            raise AssetError(f"{path}: the header's grid must have origin, spacing and shape "
                             f"({type(exc).__name__}: {exc})") from None
    if ("mesh_vertices" in arrays) != ("mesh_cells" in arrays):
        raise AssetError(f"{path} has one of mesh_vertices and mesh_cells but not the other")
    try:
        return Lattice(arrays["vertices"], arrays["tets"], arrays["cell_bones"],
                       arrays["weights"], tuple(names), grid, header.get("smoothing", 0),
                       header.get("max_influences", DEFAULT_MAX_INFLUENCES),
                       arrays.get("mesh_vertices"), arrays.get("mesh_cells"), weights_from)
    except (InputError, AssetError, DegenerateInputError) as exc:
        raise AssetError(f"{path} holds an invalid lattice: {exc}") from None
