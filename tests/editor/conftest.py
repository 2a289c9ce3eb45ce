"""Fixtures of the editor's tests: a temporary copy of the bundled mannequin example (its six
drawn views, marks and all) and a TestClient of the guarded app over it."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import pytest

from vdanim.editor import Session, create_app

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "mannequin"
TOKEN = "t" * 40


@pytest.fixture
def project_dir(tmp_path: Path) -> Path:
    dst = tmp_path / "mannequin"
    shutil.copytree(EXAMPLE, dst, ignore=shutil.ignore_patterns("cache", "render", "out"))
    return dst


@pytest.fixture
def client(project_dir: Path):
    with warnings.catch_warnings():   # Starlette's notice about httpx versions
        warnings.simplefilter("ignore")
        from starlette.testclient import TestClient  # local: imported under the filter above
    session = Session(project_dir)
    app = create_app(session, TOKEN, None)
    with TestClient(app, base_url="http://127.0.0.1:8765",
                    headers={"x-vdanim-token": TOKEN}) as c:
        c.session = session   # type: ignore[attr-defined]
        c.folder = project_dir   # type: ignore[attr-defined]
        yield c
