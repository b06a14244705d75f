"""Every scene file shipped in scenes/ (and the accuracy study's) loads, and its meshes load;
the small ones render to a finite image."""
from pathlib import Path

import numpy as np
import pytest

from renderer import pipeline
from renderer.scene_file import check_scene, load_scene

ROOT = Path(__file__).resolve().parent.parent
SCENES = sorted((ROOT / "scenes").glob("*.toml")) + sorted(
    (ROOT / "docs" / "accuracy" / "scenes").glob("*.toml"))


def test_there_are_scenes():
    assert len(SCENES) >= 7


@pytest.mark.parametrize("path", SCENES, ids=lambda p: str(p.relative_to(ROOT)))
def test_scene_is_valid_and_renders_small(path):
    assert check_scene(path) == []
    # A thumbnail: the whole pipeline, every effect the scene uses, at 1/8 the size.
    scene = load_scene(path, ["render.width=48", "render.height=32", "render.samples=1"])
    res = pipeline.render(scene)
    assert np.isfinite(res.rgba).all()
    assert res.stats["pixels_shaded"] > 0
