"""flatland: bidirectional path sampling in the plane, technique by technique.

The public API:

* scenes: :class:`Scene`, :class:`Camera`, :class:`Material`, :class:`Shape`,
  :class:`PointLight`; :func:`load_scene` (a TOML file or a built-in name);
* rendering: :func:`render_techniques` (every technique of one path length);
* references: :mod:`flatland.reference` (furnace, quadrature).
"""

from .errors import SceneError
from .render import TechniqueImages, render_techniques
from .scene import Camera, Material, PointLight, Scene, Shape, compile_scene

__version__ = "0.1.0"


def load_scene(source):
    """A scene from a TOML file path or a built-in scene name (see ``builtin_names()``)."""
    from .scenefile import load_scene as _load
    return _load(source)


def builtin_names():
    from .scenefile import builtin_names as _names
    return _names()


__all__ = ["Camera", "Material", "PointLight", "Scene", "SceneError", "Shape",
           "TechniqueImages", "builtin_names", "compile_scene", "load_scene",
           "render_techniques"]
