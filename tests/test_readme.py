"""The README's Python example runs as printed and does what it says."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs_and_matches_its_sketch(capsys):
    text = README.read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README has no Python example"
    scope: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), scope)  # noqa: S102 - our own README
    # the recovered camera is the chosen one, and the posed joints land on their marks
    assert scope["cam"].fit.rms < 1e-6
    np.testing.assert_allclose(scope["cam"].viewpoint(scope["sk"].rest_positions[0]),
                               scope["truth"].viewpoint(scope["sk"].rest_positions[0]),
                               atol=1e-6)
    assert max(scope["model"].results["pose"].residuals.values()) < 0.05
    assert scope["mesh"].shape == scope["ch"].vertices.shape
    assert list(scope["idx"]) == [0] and np.allclose(scope["w"], [1.0])
