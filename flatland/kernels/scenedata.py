"""The scene as flat arrays (struct of arrays), the only form the kernels see.

Built by :func:`flatland.scene.compile_scene`; every array is float64 or int64 and
C-contiguous.  Numba receives the whole ``SceneData`` tuple as one argument.
"""

from typing import NamedTuple

import numpy as np

# material types (mat_type)
DIFFUSE = 0
MIRROR = 1
DIELECTRIC = 2
GLOSSY = 3
#: the scene file's material types and their codes
MATERIAL_TYPES = {"diffuse": DIFFUSE, "mirror": MIRROR, "dielectric": DIELECTRIC, "glossy": GLOSSY}

# light types (light_type)
POINT_LIGHT = 0
SEGMENT_LIGHT = 1

# camera types (cam_type)
PINHOLE = 0
THIN_LENS = 1


class SceneData(NamedTuple):
    # segments, S of them
    seg_a: np.ndarray        # [S, 2] start point
    seg_b: np.ndarray        # [S, 2] end point
    seg_n: np.ndarray        # [S, 2] unit front normal (edge turned clockwise)
    seg_len: np.ndarray      # [S] length
    seg_mat: np.ndarray      # [S] material index
    seg_light: np.ndarray    # [S] index of the segment light it carries, -1 if none
    # materials, M of them
    mat_type: np.ndarray     # [M] DIFFUSE | MIRROR | DIELECTRIC | GLOSSY
    mat_albedo: np.ndarray   # [M] albedo (diffuse, glossy) or reflectance (mirror)
    mat_ior: np.ndarray      # [M] index of refraction on the back side (dielectric)
    mat_ior_out: np.ndarray  # [M] index of refraction on the front side (dielectric)
    mat_exponent: np.ndarray  # [M] glossy lobe exponent
    mat_emission: np.ndarray  # [M] emitted radiance Le
    mat_emit_front: np.ndarray  # [M] 1.0 if it emits on the front side
    mat_emit_back: np.ndarray   # [M] 1.0 if it emits on the back side
    # lights, L of them (point lights and emitting segments)
    light_type: np.ndarray   # [L] POINT_LIGHT | SEGMENT_LIGHT
    light_pos: np.ndarray    # [L, 2] position (point lights)
    light_seg: np.ndarray    # [L] segment index (segment lights), -1 for point lights
    light_value: np.ndarray  # [L] intensity I (point) or radiance Le (segment)
    light_prob: np.ndarray   # [L] probability of choosing the light (∝ power)
    light_cdf: np.ndarray    # [L] cumulative light_prob, last entry exactly 1
    # bounding-volume hierarchy over the segments (see kernels/bvh.py)
    bvh_min: np.ndarray      # [N, 2]
    bvh_max: np.ndarray      # [N, 2]
    bvh_left: np.ndarray     # [N] left child, -1 for a leaf (right child = left + 1)
    bvh_start: np.ndarray    # [N] first entry in bvh_prims (leaves)
    bvh_count: np.ndarray    # [N] number of segments (leaves)
    bvh_prims: np.ndarray    # [S] segment indices in leaf order
    bvh_segs: np.ndarray     # [S, 4] (a, b) of segment bvh_prims[i]: leaf order (bvh.leaf_segments)
    # camera
    cam_type: int
    cam_pos: np.ndarray      # [2] pinhole / lens centre c
    cam_dir: np.ndarray      # [2] view direction d
    cam_right: np.ndarray    # [2] r = d turned clockwise
    cam_tan_half: float      # tan(fov / 2)
    cam_pixels: int          # P
    cam_du: float            # Δu = 2 tan(fov/2) / P
    cam_aperture: float      # lens width a (thin lens), 0 for a pinhole
    cam_focus: float         # focus distance F (thin lens)
    # scale
    scene_size: float        # diagonal of the bounding box
