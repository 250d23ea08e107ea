"""The live inspector: how did this pixel get its value, technique by technique?

:class:`InspectorState` (``state.py``) holds the scene, its progressive renders and the
sample paths through the selected pixel, without matplotlib; ``layout.py`` places the
panels for a canvas size, without matplotlib; :class:`InspectorView` (``view.py``) owns
the figure's axes and artists and makes them show the state; :class:`Inspector`
(``app.py``) adds the widgets, the mouse and the keys, and the timer that refines.
:func:`inspect` makes one and shows it (in JupyterLab: ``%matplotlib widget`` first).
``flatland inspect SCENE`` opens it; ``--screenshot FILE`` saves a PNG instead.
"""

from .state import InspectorState, PixelPaths, SamplePath


def __getattr__(name):
    # the view and the app import matplotlib: only when asked for
    if name in ("Inspector", "inspect", "screenshot"):
        from . import app
        return getattr(app, name)
    if name == "InspectorView":
        from .view import InspectorView
        return InspectorView
    raise AttributeError(name)


__all__ = ["Inspector", "InspectorState", "InspectorView", "PixelPaths", "SamplePath", "inspect",
           "screenshot"]
