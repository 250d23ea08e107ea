"""The inspector shows the clicked pixel's path classes (flatland/path_class.py): their
shares of the pixel, and which techniques cannot sample them (red rows)."""

import numpy as np
import pytest

from flatland import load_scene
from flatland.inspector.state import InspectorState
from flatland.kernels.technique import CAN_SAMPLE
from flatland.reference.scenes import glass_mirror_room


def test_the_pixel_classes_and_who_misses_them():
    st = InspectorState(glass_mirror_room(32), length=3, spp=64)
    st.refine()
    assert st.split_by_class
    c = st.images().classes
    assert c is not None and len(c.names) > 3
    # the passes combined: the classes still add up to the combined image
    np.testing.assert_allclose(c.image.sum(axis=0), st.images().image, atol=1e-12)
    lit = np.flatnonzero(st.images().image > 0)
    for j in lit[::5]:
        rows = st.pixel_classes(int(j))
        assert abs(sum(share for _, share, _ in rows) - 1) < 1e-12
        for name, share, unable in rows:
            i = c.index(name)
            assert unable == [s for s in range(1, 4) if c.obstacle[s, i] != CAN_SAMPLE]
        for s in range(5):
            missed = sum(share for _, share, unable in rows if s in unable)
            if s < 4:    # t = 0 cannot sample the room at all (a pinhole)
                assert st.pixel_missing_share(s, int(j)) == pytest.approx(missed, abs=1e-12)


def test_the_pixel_table_lists_the_classes(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    from flatland.inspector.app import screenshot
    ins = screenshot(load_scene("pool"), tmp_path / "pool.png", length=4, spp=64, pixel=65,
                     size=(1280, 720))
    try:
        texts = [t.get_text() for t in ins.view._est_lines]
        assert any(t.startswith("classes L") and "(not s=" in t for t in texts), texts
        assert not [p for p in ins.view.text_problems() if "classes" in p]
    finally:
        ins.close()


def test_an_all_diffuse_scene_is_not_split():
    """One kind of surface, one class per length: nothing to list, no time spent."""
    st = InspectorState(load_scene("cornell").with_camera(pixels=16), length=3, spp=16)
    assert not st.split_by_class and st.images().classes is None and st.pixel_classes() == []
