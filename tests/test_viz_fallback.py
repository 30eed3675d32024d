"""A mesh the browser cannot draw falls back to collision geometry, and the page loads.

tests/data/broken_obj/mixed.obj mixes faces with and without texture coordinates, as
the OBJ meshes of pybullet's panda (link5, link6, hand) do; meshcat's OBJ loader throws
on it and, before the fallback, the whole page failed to load.
"""

from __future__ import annotations

from pathlib import Path

import browser
import numpy as np
import pytest

from arsmc import load_robot
from arsmc.viz import Animation
from arsmc.viz.scene import scene_objects, undrawable

DATA = Path(__file__).parent / "data" / "broken_obj"


def _animation(robot) -> Animation:
    t = np.linspace(0.0, 1.0, 31)
    q = 0.5 * np.sin(2 * np.pi * t)[:, None]
    return Animation.from_trajectory(robot, t, q)


def test_a_mixed_obj_is_named_and_drawn_with_its_collision_box():
    robot = load_robot(DATA / "arm.urdf")
    [visual] = robot.visual_model.geometryObjects
    assert "mix vertices with and without texture" in undrawable(visual)
    with pytest.warns(UserWarning, match=r"mesh mixed\.obj of 'link1_0' cannot be drawn"):
        objects = scene_objects(robot.visual_model, fallback=robot.collision_model)
    [box] = objects
    assert box.source == "box" and box.object["geometries"][0]["type"] == "BoxGeometry"
    # without a collision geometry: a box around the mesh's vertices
    with pytest.warns(UserWarning, match="drawn as a box around its vertices"):
        [around] = scene_objects(robot.visual_model)
    assert around.object["geometries"][0]["width"] == pytest.approx(0.1)


@pytest.mark.skipif(browser.chromium() is None, reason="chromium is not installed")
def test_the_page_with_a_broken_obj_loads_in_the_browser(tmp_path, monkeypatch):
    robot = load_robot(DATA / "arm.urdf")
    with pytest.warns(UserWarning, match="cannot be drawn"):
        page = _animation(robot).save(tmp_path / "broken.html", play=False)
    dom = browser.dump_dom(page.as_uri())
    assert "data-arsmc-error" not in dom
    assert "data-arsmc-commands=" in dom
    # The test data is broken indeed: embedded as it is, the page does not load.
    monkeypatch.setattr("arsmc.viz.scene.undrawable", lambda geometry: "")
    page = _animation(load_robot(DATA / "arm.urdf")).save(tmp_path / "raw.html", play=False)
    assert "data-arsmc-error" in browser.dump_dom(page.as_uri())
