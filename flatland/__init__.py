"""flatland: bidirectional path sampling in the plane, technique by technique.

The public API:

* scenes: :class:`Scene`, :class:`Camera`, :class:`Material`, :class:`Shape`,
  :class:`PointLight`; :func:`load_scene` (a TOML file or a built-in name, see
  :func:`builtin_names`) — the package :mod:`flatland.scene`;
* rendering: :func:`render_techniques` (every technique of one path length) — the
  package :mod:`flatland.integrators`;
* references: :mod:`flatland.reference` (furnace, quadrature, the slow MIS weights);
* the live inspector: :func:`inspect` (in JupyterLab after ``%matplotlib widget``) —
  the package :mod:`flatland.inspector`.
"""

from .errors import SceneError
from .integrators.bpt import TechniqueImages, render_techniques
from .scene import (Camera, Material, PointLight, Scene, Shape, builtin_names, compile_scene,
                    load_scene)

__version__ = "0.1.0"


def inspect(scene, length: int = 3, **options):
    """The live inspector of ``scene`` (a Scene or a built-in name), shown once in a notebook.

    In JupyterLab::

        %matplotlib widget
        import flatland; ins = flatland.inspect("cornell", length=3)

    Returns the :class:`flatland.inspector.Inspector`; ``options`` are those of
    :func:`flatland.inspector.app.inspect` (technique, mis, spp, seed, beta, pixel, show,
    figsize …).  Needs the ``[notebook]`` extra (ipympl) for the live widget.
    """
    from .inspector.app import inspect as _inspect   # matplotlib: only when asked for
    return _inspect(scene, length=length, **options)


__all__ = ["Camera", "Material", "PointLight", "Scene", "SceneError", "Shape",
           "TechniqueImages", "builtin_names", "compile_scene", "inspect", "load_scene",
           "render_techniques"]
