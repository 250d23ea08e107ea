"""The technique model: one wording, one sample count, one "can it sample this path" rule.

flatland/technique.py names the techniques and explains them; kernels/technique.py
holds the rules, compiled for the kernels and run as plain Python by the model.  The
renderer, the slow MIS reference, the inspector, the figures, the PNG strips and the
lesson checks must all take them from there.
"""

import re
from pathlib import Path

import numpy as np
import pytest

from flatland import Camera, Material, PointLight, Scene, Shape, load_scene, render_techniques
from flatland.kernels import technique as rules
from flatland.output import technique_strips, weight_strips
from flatland.technique import (Technique, can_sample_scene, scene_obstacles, techniques_of_length,
                                why_not_in_scene)

ROOT = Path(__file__).resolve().parent.parent


def test_names_follow_the_course():
    assert [t.name for t in techniques_of_length(4)] == [
        "hits the light", "next event", "connection", "VPL", "light tracing", "hits the lens"]
    # where two descriptions fit, one name: at k = 1, s = 1 = t is light tracing; at k = 2
    # s = 1, t = 2 is next event
    assert [t.name for t in techniques_of_length(1)] == ["hits the light", "light tracing", "hits the lens"]
    assert Technique(2, 1).name == "next event"
    assert Technique(4, 1).label == "s=1 t=4  next event"
    with pytest.raises(ValueError):
        Technique(3, 5)


@pytest.mark.parametrize("k", [1, 2, 3, 6])
def test_compiled_rules_equal_the_python_ones(k):
    for s in range(k + 2):
        assert rules.splats(k, s) == rules.splats.py_func(k, s) == (k + 1 - s <= 1)
        assert rules.sample_count(k, s, 37) == Technique(k, s).sample_count(37) == (37 if s >= k else 1)
        for bits in range(2 ** (k + 1)):
            delta = np.array([(bits >> i) & 1 for i in range(k + 1)], dtype=np.int64)
            for point, pinhole in ((False, False), (True, True), (True, False)):
                assert rules.path_obstacle(delta, k, s, point, pinhole) \
                    == Technique(k, s).obstacle(delta.astype(bool), point, pinhole)


def test_what_a_technique_can_sample():
    # L D S D E (k = 4): x_2 is a mirror; s = 2 and s = 3 connect at it, the others can
    delta = np.array([0, 0, 1, 0, 0], bool)
    able = [Technique(4, s).can_sample(delta, point_light=False, pinhole=True) for s in range(6)]
    assert able == [True, True, False, False, True, False]
    assert Technique(4, 2).obstacle(delta, False, True) == rules.DELTA_AT_CAMERA_END
    assert Technique(4, 3).obstacle(delta, False, True) == rules.DELTA_AT_LIGHT_END
    assert "x₂ is specular" in Technique(4, 3).why_not(delta, False, True)
    assert "pinhole" in Technique(4, 5).why_not(delta, False, True)
    # the end vertices do not scatter: a light on a mirror and the lens are no obstacle
    ends = np.array([1, 0, 0, 0, 1], bool)
    assert all(Technique(4, s).can_sample(ends, False, False) for s in range(6))
    assert not Technique(4, 0).can_sample(ends, point_light=True, pinhole=False)


def test_what_a_scene_allows():
    assert can_sample_scene(load_scene("cornell"), 3).tolist() == [True] * 4 + [False]
    assert can_sample_scene(load_scene("thin_lens"), 3).all()
    mirrors = Scene(camera=Camera(position=(0, -0.5), look_at=(0, 1), fov=60, pixels=4),
                    materials={"m": Material("m", type="mirror")},
                    shapes=[Shape(points=[[-1, -1], [1, -1], [1, 1], [-1, 1]], materials="m", closed=True)],
                    lights=[PointLight((0.2, 0.3), 1.0)])
    obstacles = scene_obstacles(mirrors, 3).tolist()
    assert obstacles == [rules.POINT_LIGHT_CANNOT_BE_HIT, rules.DELTA_AT_CAMERA_END,
                         rules.DELTA_AT_LIGHT_END, rules.DELTA_AT_LIGHT_END, rules.PINHOLE_CANNOT_BE_HIT]
    assert can_sample_scene(mirrors, 1).tolist() == [False, True, False]
    assert why_not_in_scene(mirrors, 1)[1] is None
    assert "point light" in why_not_in_scene(mirrors, 1)[0]


def test_every_view_uses_the_one_wording():
    r = render_techniques(load_scene("cornell").with_camera(pixels=8), length=3, spp=2)
    labels = [t.label for t in techniques_of_length(3)]
    assert [strip.label for strip in technique_strips(r)] == labels
    assert [strip.label for strip in weight_strips(r)] == labels
    assert r.why_not == [None] * 4 + [why_not_in_scene(load_scene("cornell"), 3)[4]]
    assert np.array_equal(r.samples, [Technique(3, s).sample_count(8) * 2 for s in range(5)])


# Copies of the rules as they were once written out: each must stand in kernels/technique.py
# alone.  (A pattern that stops matching a copy makes this test pass vacuously; the list
# is a guard against the old copies coming back, not a proof.)
COPIES = [
    (r"\+ 1 - \w+ <= 1", "the sample-count rule t ≤ 1"),
    (r"\bt <= 1\b", "the sample-count rule t ≤ 1"),
    (r"delta\[\w+ - 1\]\s*(==\s*0)?\s*and\s*(not\s*)?\w*\.?delta\[", "the connection rule"),
    (r'"next event"', "a technique's name"),
    (r'"hits the light"', "a technique's name"),
]


def test_one_definition_of_each_rule():
    home = {ROOT / "flatland" / "kernels" / "technique.py", ROOT / "flatland" / "technique.py"}
    found = []
    # the lessons' solutions write the rules out: that is the exercise
    lessons = [p for p in (ROOT / "lessons").rglob("*.py") if "solutions" not in p.parts]
    for path in list((ROOT / "flatland").rglob("*.py")) + lessons:
        if path in home:
            continue
        text = path.read_text(encoding="utf-8")
        for pattern, what in COPIES:
            for m in re.finditer(pattern, text):
                line = text.count("\n", 0, m.start()) + 1
                found.append(f"{path.relative_to(ROOT)}:{line}: {what}")
    assert not found, "copies of a technique rule outside the technique model:\n" + "\n".join(found)


def test_merging_techniques_in_the_model():
    from flatland.technique import all_techniques, merge_scene_obstacles, merging_techniques
    merges = merging_techniques(4)
    assert [t.vertex for t in merges] == [1, 2, 3]
    assert [t.label for t in merges] == ["merge at x₁", "merge at x₂", "merge at x₃"]
    assert all(t.name == "merging" and t.is_merge and not t.splats for t in merges)
    # merging at x_i: light vertices y_0 … y_i, camera vertices z_0 … z_{k−i}
    assert [(t.light_vertices, t.t) for t in merges] == [(2, 4), (3, 3), (4, 2)]
    assert len(all_techniques(4)) == 4 + 2 + 4 - 1
    assert merging_techniques(1) == ()
    with pytest.raises(ValueError):
        Technique.merge(3, 0)
    with pytest.raises(ValueError):
        Technique.merge(3, 3)
    with pytest.raises(AttributeError):
        Technique(3, 1).vertex
    # N_L samples per pixel sample: the camera sub-path meets every light sub-path
    assert Technique.merge(3, 1).sample_count(64) == 64
    assert Technique.merge(3, 1).sample_count(64, n_light_paths=10) == 10
    # a specular merge vertex is the only obstacle; a point light and a pinhole are none
    delta = np.array([0, 0, 1, 0, 0], bool)
    able = [t.can_sample(delta, point_light=True, pinhole=True) for t in merges]
    assert able == [True, False, True]
    assert Technique.merge(4, 2).obstacle(delta, True, True) == rules.DELTA_AT_MERGE_VERTEX
    assert Technique.merge(4, 2).why_not(delta, True, True) == "x₂ is specular: no merging there"
    for k in (2, 3, 5):
        for bits in range(2 ** (k + 1)):
            d = np.array([(bits >> i) & 1 for i in range(k + 1)], dtype=np.int64)
            for i in range(1, k):
                assert rules.merge_obstacle(d, k, i) == Technique.merge(k, i).obstacle(d.astype(bool), 0, 0)
    assert merge_scene_obstacles(load_scene("pool"), 4).tolist() == [rules.CAN_SAMPLE] * 3
    mirrors = Scene(camera=Camera(position=(0, -0.5), look_at=(0, 1), fov=60, pixels=4),
                    materials={"m": Material("m", type="mirror")},
                    shapes=[Shape(points=[[-1, -1], [1, -1], [1, 1], [-1, 1]], materials="m", closed=True)],
                    lights=[PointLight((0.2, 0.3), 1.0)])
    assert merge_scene_obstacles(mirrors, 3).tolist() == [rules.DELTA_AT_MERGE_VERTEX] * 2
    assert "merge" in Technique.merge(3, 1).reason(rules.DELTA_AT_MERGE_VERTEX, scene=True)
