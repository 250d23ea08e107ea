"""Path classes: each path named by its vertex kinds (L D S E, …), every image split by
class, and which classes each technique cannot sample.

The rule is kernels/path_class.py (the letter of a vertex, the index of a class);
flatland/path_class.py names the classes and asks the technique model's path rule
which techniques can sample them.  Checked here: the classes of hand-built paths,
as every technique would build them; that the classes add up to the images exactly
and leave the render without classes unchanged; that a class's image matches the
quadrature reference; and that in a room with glass, a mirror and a glossy floor the
classes a technique cannot sample are what it misses against the combined image.
"""

import numpy as np
import pytest

from flatland import compile_scene, load_scene, render_techniques
from flatland.integrators.bpt import render_bpt
from flatland.errors import SceneError
from flatland.kernels.path_class import path_class
from flatland.kernels.subpath import I_MAT, NI
from flatland.kernels.technique import CAN_SAMPLE, DELTA_AT_CAMERA_END, DELTA_AT_LIGHT_END
from flatland.path_class import (cannot_sample, class_of, delta_flags, name, names,
                                 scene_letters, specular_word)
from flatland.reference.quadrature import quadrature_image
from flatland.reference.scenes import glass_mirror_room, mirror_floor_lamp
from flatland.technique import Technique

from stats import Z_MAX, assert_image_matches


def test_names_in_heckberts_notation():
    assert names(1, "D") == ("L E",)
    assert names(3, "DS") == ("L D D E", "L D S E", "L S D E", "L S S E")
    assert len(names(4, "DGS")) == 27 and names(4, "DGS")[5] == "L D G S E"
    assert class_of(["diffuse", "mirror", "glossy", "dielectric"]) == "L D S G S E"
    assert list(delta_flags("L G S D E")) == [False, False, True, False, False]
    with pytest.raises(ValueError):
        delta_flags("L X E")
    room = glass_mirror_room()
    assert scene_letters(room) == "DGS" and specular_word(room) == "the glass or mirror"
    assert scene_letters(load_scene("cornell")) == "D"
    assert specular_word(load_scene("pool")) == "the water"


@pytest.mark.parametrize("inner", [("floor", "mirror", "wall"), ("glass", "glass", "floor"),
                                   ("wall",), ("mirror", "floor", "glass", "wall", "floor")])
def test_every_technique_gives_a_hand_built_path_its_class(inner):
    """x_0 on the lamp, the inner vertices on these materials, x_k the camera: whichever
    technique built it (light vertices x_0 … x_{s−1}, camera vertices x_k … x_s), the
    kernel names the same class, the one its materials spell."""
    room = glass_mirror_room()
    sd = compile_scene(room)
    mats = list(room.materials)
    k = len(inner) + 1
    path = [mats.index("lamp"), *(mats.index(m) for m in inner), -1]
    letters = scene_letters(room)
    digit = np.array([letters.index(x) for x in "DGS"], dtype=np.int64)
    expected = class_of([room.materials[m].type for m in inner])
    for s in range(k + 2):
        Li = np.zeros((k + 1, NI), dtype=np.int64)
        Ci = np.zeros((k + 1, NI), dtype=np.int64)
        for i in range(k + 1):
            if i < s:
                Li[i, I_MAT] = path[i]
            else:
                Ci[k - i, I_MAT] = path[i]
        c = path_class(sd, k, s, Li, Ci, digit, len(letters))
        assert name(k, c, letters) == expected, (s, name(k, c, letters))


def test_which_techniques_cannot_sample_a_class_follows_the_path_rule():
    # L S D E: the connections touching x₁ (s = 1, 2) cannot be made; s = 0 and s = 3 can
    why = cannot_sample(3, "L S D E", point_light=False, pinhole=False, specular="the mirror")
    assert why == {1: "its connection x₀ x₁ touches the mirror at x₁",
                   2: "its connection x₁ x₂ touches the mirror at x₁"}
    assert set(cannot_sample(3, "L D D E", point_light=True, pinhole=True)) == {0, 4}
    for s in range(5):
        t = Technique(3, s)
        code = t.obstacle(delta_flags("L D S E"), False, False)
        assert code == {2: DELTA_AT_CAMERA_END, 3: DELTA_AT_LIGHT_END}.get(s, CAN_SAMPLE)


def test_classes_add_up_to_the_images_and_change_nothing_else():
    """Σ_c over the classes of each technique's image is the technique's image (to
    rounding: the same estimates, summed in another order), and so for the combined
    image; the images of the render without classes are the same, bit for bit."""
    room = glass_mirror_room(pixels=24)
    for independent in (False, True):
        plain = render_techniques(room, length=4, spp=64, seed=3, independent=independent)
        r = render_techniques(room, length=4, spp=64, seed=3, independent=independent,
                              classes=True)
        for key in ("unweighted", "unweighted_stderr", "weighted", "weighted_stderr", "image",
                    "image_stderr"):
            assert np.array_equal(getattr(plain, key), getattr(r, key)), key
        c = r.classes
        assert len(c.names) >= 10        # the room has light in many classes
        scale = r.image.max()
        np.testing.assert_allclose(c.unweighted.sum(axis=1), r.unweighted, rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(c.weighted.sum(axis=1), r.weighted, rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(c.image.sum(axis=0), r.image, rtol=0, atol=1e-13 * scale)
        # a technique has nothing in the classes it cannot sample
        for s in r.s:
            assert not c.unweighted[s, c.missing(s)].any()
    # one class only (all diffuse): the class's images and standard errors are the images'
    cornell = render_bpt(load_scene("cornell").with_camera(pixels=16), 2, 3, 32, seed=1,
                         classes=True)
    for r in cornell.lengths:
        assert r.classes.names == (name(r.length, 0, "D"),)
        np.testing.assert_allclose(r.classes.image_stderr[0], r.image_stderr, rtol=1e-12, atol=0)
        np.testing.assert_allclose(r.classes.unweighted_stderr[:, 0], r.unweighted_stderr,
                                   rtol=1e-12, atol=0)


def test_class_images_match_the_quadrature_reference():
    """Length 2 of a lamp seen on a floor and in a mirror: class L D E is the quadrature's
    paths with no mirror, L S E those with one; the combined image and every technique
    that can sample the class match it, per class, within 4σ (χ² over pixels)."""
    scene = mirror_floor_lamp(pixels=12)
    r = render_techniques(scene, length=2, spp=8192, seed=5, classes=True)
    c = r.classes
    assert set(c.names) == {"L D E", "L S E"}
    for m, cls in ((0, "L D E"), (1, "L S E")):
        ref = quadrature_image(scene, 2, mirrors=m)
        i = c.index(cls)
        assert_image_matches(c.image[i], c.image_stderr[i], ref, f"combined {cls}")
        for s in r.s:
            if c.obstacle[s, i] == CAN_SAMPLE:
                assert_image_matches(c.unweighted[s, i], c.unweighted_stderr[s, i], ref,
                                     f"s={s} {cls}")
            else:
                assert not c.unweighted[s, i].any()
        # its share of the brightest pixel of the class
        j = int(np.argmax(ref))
        total = quadrature_image(scene, 2)[j]
        share = c.shares(j)[i]
        err = np.hypot(c.image_stderr[i, j], c.image_stderr[1 - i, j]) / c.image[:, j].sum()
        assert abs(share - ref[j] / total) < Z_MAX * err, (cls, share, ref[j] / total)


def _mean_and_error(image, stderr):
    return image.mean(), np.sqrt((stderr ** 2).sum()) / image.shape[-1]


@pytest.mark.parametrize("k", [3, 4])
def test_missing_classes_account_for_the_shortfall(k):
    """The room of glass, mirror and glossy floor: each technique's unweighted image
    falls short of the combined image by what its missing classes carry.

    Technique s (render B) is compared with the combined image restricted to the
    classes s can sample (render A, another seed: independent).  The restricted sum's
    standard error is bounded by the sum of its classes' (they are correlated within
    one render), a conservative σ.  The shortfall itself is far outside it for the
    techniques that miss most, so the agreement says something.
    """
    room = glass_mirror_room(pixels=32)
    A = render_techniques(room, length=k, spp=2048, seed=11, classes=True)
    B = render_techniques(room, length=k, spp=1024, seed=12, classes=True)
    c = A.classes
    big_shortfalls = 0
    for s in A.s:
        if not A.can_sample[s]:
            continue
        able = [i for i in range(len(c.names)) if i not in c.missing(s)]
        m_s, e_s = _mean_and_error(B.unweighted[s], B.unweighted_stderr[s])
        m_ref = c.image[able].mean(axis=1).sum()
        e_ref = sum(_mean_and_error(c.image[i], c.image_stderr[i])[1] for i in able)
        z = (m_s - m_ref) / np.hypot(e_s, e_ref)
        assert abs(z) < Z_MAX, (s, m_s, m_ref, z)
        m_all, e_all = _mean_and_error(A.image, A.image_stderr)
        if (m_all - m_ref) > 10 * (e_all + e_ref):
            big_shortfalls += 1
    assert big_shortfalls >= 2


def test_too_many_classes_are_refused_before_rendering():
    with pytest.raises(SceneError, match="path classes of length 20"):
        render_techniques(glass_mirror_room(pixels=256), length=20, spp=1, classes=True)


def test_render_classes_on_the_command_line(tmp_path, capsys):
    """`flatland render --classes`: the printout names what each technique misses and
    the combined image's classes; the .npz holds the class arrays; the .png the panel."""
    from PIL import Image

    from flatland.cli import main
    out = tmp_path / "pool.npz"
    assert main(["render", "pool", "--length", "3", "--spp", "16", "--pixels", "32", "--classes",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "cannot sample L D S E (100 %: its connection x₁ x₂ touches the water at x₂)" in text
    assert "path classes of the combined image" in text and "not s = 2, 3" in text
    d = np.load(out)
    C = len(d["class_names"])
    assert d["class_unweighted"].shape == (5, C, 32) and d["class_image_stderr"].shape == (C, 32)
    assert d["class_obstacle"].shape == (5, C)
    np.testing.assert_allclose(d["class_image"].sum(axis=0), d["image"], atol=1e-12)
    png = tmp_path / "pool.png"
    assert main(["render", "pool", "--length", "3", "--spp", "16", "--pixels", "32", "--classes",
                 "--quiet", "--out", str(png)]) == 0
    plain = tmp_path / "plain.png"
    assert main(["render", "pool", "--length", "3", "--spp", "16", "--pixels", "32",
                 "--out", str(plain)]) == 0
    assert "--classes says which" in capsys.readouterr().out
    assert Image.open(png).height > Image.open(plain).height   # the panel of classes


def test_renders_combine_class_by_class():
    """Two renders as one (as the inspector's passes are): the union of their classes,
    sample-weighted means that still add up to the combined means of the images."""
    from flatland.path_class import PathClasses
    room = glass_mirror_room(pixels=16)
    a = render_techniques(room, length=3, spp=16, seed=1, classes=True)
    b = render_techniques(room, length=3, spp=48, seed=2, classes=True)
    one = PathClasses.combine([(16, a.classes)])
    assert one.names == a.classes.names and np.array_equal(one.image, a.classes.image)
    np.testing.assert_allclose(one.image_stderr, a.classes.image_stderr, rtol=1e-15)
    both = PathClasses.combine([(16, a.classes), (48, b.classes)])
    assert set(both.names) == set(a.classes.names) | set(b.classes.names)
    assert list(both.names) == [x for x in names(3, "DGS") if x in both.names]
    np.testing.assert_allclose(both.image.sum(axis=0), (16 * a.image + 48 * b.image) / 64,
                               atol=1e-14)
    np.testing.assert_allclose(both.unweighted.sum(axis=1), (16 * a.unweighted + 48 * b.unweighted) / 64,
                               atol=1e-14)


def test_every_obstacle_has_a_class_sentence():
    from flatland.technique import CLASS_REASONS, PATH_REASONS
    assert set(CLASS_REASONS) == set(PATH_REASONS)
    for code in CLASS_REASONS:
        assert Technique(3, 2).class_reason(code, "the mirror")


def test_point_and_segment_lights_say_what_s0_misses():
    """A class does not say which light a path starts on: with point and segment lights,
    s = 0 misses the point lights' part of every class, and its summary says so."""
    from flatland import PointLight
    from dataclasses import replace
    room = glass_mirror_room(pixels=16)
    mixed = replace(room, lights=[PointLight((0.5, 0.6), intensity=0.5, name="bulb")])
    c = render_techniques(mixed, length=2, spp=16, seed=1, classes=True).classes
    assert c.mixed_lights
    assert "the point lights' part of every class" in c.summary(0)
    assert not render_techniques(room, length=2, spp=16, seed=1, classes=True).classes.mixed_lights
