"""Compiling a scene: the validated model flattened into the arrays the kernels read.

:func:`compile_scene` turns a :class:`~flatland.scene.Scene` into a
:class:`flatland.kernels.scenedata.SceneData`: segments, materials and lights as flat
numpy arrays, the lights' selection probabilities and the BVH.
"""

from __future__ import annotations

import numpy as np

from .model import Scene


def compile_scene(scene: Scene):
    """Flatten a validated scene into :class:`SceneData` arrays and build its BVH.

    Lights are chosen in proportion to their power: a point light emits
    Φ = 2π I; a segment light emits Φ = 2 · Le · length per emitting side
    (∫ Le |cos θ| dθ over a half-plane of directions is 2 Le).
    """
    from ..kernels import scenedata as sd
    from ..kernels.bvh import build_bvh, leaf_segments

    names = list(scene.materials)
    index = {n: i for i, n in enumerate(names)}
    mats = [scene.materials[n] for n in names]
    mtype = sd.MATERIAL_TYPES
    f64 = lambda x: np.ascontiguousarray(x, dtype=np.float64)
    i64 = lambda x: np.ascontiguousarray(x, dtype=np.int64)

    seg_a, seg_b, seg_mat = [], [], []
    for s in scene.shapes:
        a, b = s.segments()
        seg_a.append(a)
        seg_b.append(b)
        seg_mat.extend(index[m] for m in s.materials)
    seg_a = np.concatenate(seg_a)
    seg_b = np.concatenate(seg_b)
    seg_mat = np.array(seg_mat, dtype=np.int64)
    e = seg_b - seg_a
    seg_len = np.hypot(e[:, 0], e[:, 1])
    seg_n = np.stack([e[:, 1], -e[:, 0]], axis=1) / seg_len[:, None]

    emit_front = np.array([m.emission > 0 and m.emission_side in ("both", "front") for m in mats], float)
    emit_back = np.array([m.emission > 0 and m.emission_side in ("both", "back") for m in mats], float)
    emission = np.array([m.emission for m in mats], float)

    light_type, light_pos, light_seg, light_value, power = [], [], [], [], []
    for l in scene.lights:
        if l.intensity > 0:
            light_type.append(sd.POINT_LIGHT)
            light_pos.append(l.position)
            light_seg.append(-1)
            light_value.append(l.intensity)
            power.append(2 * np.pi * l.intensity)
    seg_light = np.full(len(seg_a), -1, dtype=np.int64)
    for i in range(len(seg_a)):
        m = seg_mat[i]
        sides = emit_front[m] + emit_back[m]
        if emission[m] > 0 and sides > 0:
            seg_light[i] = len(light_type)
            light_type.append(sd.SEGMENT_LIGHT)
            light_pos.append(0.5 * (seg_a[i] + seg_b[i]))
            light_seg.append(i)
            light_value.append(emission[m])
            power.append(2 * emission[m] * seg_len[i] * sides)
    power = np.array(power, dtype=np.float64)
    light_prob = power / power.sum()
    light_cdf = np.cumsum(light_prob)
    light_cdf[-1] = 1.0

    bvh = build_bvh(f64(seg_a), f64(seg_b))
    lo, hi = scene.bounds()
    size = float(np.hypot(*(hi - lo)))
    cam = scene.camera
    thin = cam.type == "thin_lens"
    return sd.SceneData(
        seg_a=f64(seg_a), seg_b=f64(seg_b), seg_n=f64(seg_n), seg_len=f64(seg_len),
        seg_mat=i64(seg_mat), seg_light=i64(seg_light),
        mat_type=i64([mtype[m.type] for m in mats]),
        mat_albedo=f64([m.reflectance if m.type == "mirror" else m.albedo for m in mats]),
        mat_ior=f64([m.ior for m in mats]), mat_ior_out=f64([m.ior_outside for m in mats]),
        mat_exponent=f64([m.exponent for m in mats]), mat_emission=f64(emission),
        mat_emit_front=f64(emit_front), mat_emit_back=f64(emit_back),
        light_type=i64(light_type), light_pos=f64(np.reshape(light_pos, (-1, 2))),
        light_seg=i64(light_seg), light_value=f64(light_value), light_prob=f64(light_prob),
        light_cdf=f64(light_cdf),
        bvh_min=bvh.node_min, bvh_max=bvh.node_max, bvh_left=bvh.node_left,
        bvh_start=bvh.node_start, bvh_count=bvh.node_count, bvh_prims=bvh.prims,
        bvh_segs=leaf_segments(bvh, f64(seg_a), f64(seg_b)),
        cam_type=sd.THIN_LENS if thin else sd.PINHOLE,
        cam_pos=f64(cam.position), cam_dir=f64(cam.direction), cam_right=f64(cam.right),
        cam_tan_half=float(cam.tan_half), cam_pixels=int(cam.pixels),
        cam_du=float(cam.pixel_width), cam_aperture=float(cam.aperture) if thin else 0.0,
        cam_focus=float(cam.focus_distance) if thin else 1.0,
        scene_size=size,
    )
