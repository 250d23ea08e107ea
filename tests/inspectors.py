"""Inspectors for the tests: built-in scenes with a small camera, made headless (live=False)
and closed when the test ends; the strips' values as arrays."""

import numpy as np

from flatland import load_scene


def small(name, pixels):
    return load_scene(name).with_camera(pixels=pixels)


def made(pixels, **defaults):
    """A fixture's body: yields ``make(scene="cornell", **kw)`` (a built-in scene's name
    gets a camera of ``pixels``; ``defaults`` fill in ``kw``), then closes what it made."""
    from flatland.inspector.app import Inspector
    inspectors = []

    def make(scene="cornell", **kw):
        for key, value in defaults.items():
            kw.setdefault(key, value)
        ins = Inspector(small(scene, pixels) if isinstance(scene, str) else scene, live=False, **kw)
        inspectors.append(ins)
        return ins

    yield make
    for ins in inspectors:
        ins.close()


def strip_data(ins, kind, s=None):
    return np.asarray(ins.view.strip_values[(kind, s)]).ravel().copy()
