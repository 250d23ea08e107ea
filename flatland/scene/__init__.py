"""Scenes: the model, its TOML file format, the built-in scenes, and compilation.

* :mod:`.model`: :class:`Scene`, :class:`Camera`, :class:`Material`, :class:`Shape`,
  :class:`PointLight`: plain data, validated on construction;
* :mod:`.file`: :func:`load_scene` (a ``.toml`` file or a built-in name),
  :func:`scene_from_dict`, :func:`builtin_names`; the built-in scenes are
  ``builtin/*.toml``;
* :mod:`.compile`: :func:`compile_scene`, the model flattened into the arrays the
  numba kernels read.
"""

from .compile import compile_scene
from .file import builtin_names, load_scene, scene_from_dict
from .model import (CAMERA_TYPES, EMISSION_SIDES, MATERIAL_TYPES, Camera, Material, PointLight,
                    Scene, Shape)

__all__ = ["CAMERA_TYPES", "EMISSION_SIDES", "MATERIAL_TYPES", "Camera", "Material", "PointLight",
           "Scene", "Shape", "builtin_names", "compile_scene", "load_scene", "scene_from_dict"]
