"""flatland: bidirectional path sampling in the plane, technique by technique.

The public API:

* scenes: :class:`Scene`, :class:`Camera`, :class:`Material`, :class:`Shape`,
  :class:`PointLight`; :func:`load_scene` (a TOML file or a built-in name, see
  :func:`builtin_names`) — the package :mod:`flatland.scene`;
* rendering: :func:`render_techniques` (every technique of one path length) — the
  package :mod:`flatland.integrators`;
* references: :mod:`flatland.reference` (furnace, quadrature, the slow MIS weights).
"""

from .errors import SceneError
from .integrators.bpt import TechniqueImages, render_techniques
from .scene import (Camera, Material, PointLight, Scene, Shape, builtin_names, compile_scene,
                    load_scene)

__version__ = "0.1.0"

__all__ = ["Camera", "Material", "PointLight", "Scene", "SceneError", "Shape",
           "TechniqueImages", "builtin_names", "compile_scene", "load_scene",
           "render_techniques"]
