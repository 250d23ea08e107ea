"""The live inspector: how did this pixel get its value, technique by technique?

:class:`InspectorState` (``state.py``) holds the scene, its progressive renders and the
sample paths through the selected pixel, without matplotlib; :class:`Inspector`
(``view.py``) draws it in a matplotlib figure and wires the mouse and the widgets to
it.  ``flatland inspect SCENE`` opens it; ``--screenshot FILE`` saves a PNG instead.
"""

from .state import InspectorState, PixelPaths, SamplePath


def __getattr__(name):
    # the view imports matplotlib: only when asked for
    if name == "Inspector":
        from .view import Inspector
        return Inspector
    raise AttributeError(name)


__all__ = ["Inspector", "InspectorState", "PixelPaths", "SamplePath"]
