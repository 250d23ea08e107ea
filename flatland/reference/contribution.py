"""The measurement contribution f_j(x̄) of a path, and what every technique makes of it.

:func:`measurement_contribution` evaluates f_j(x̄) of a complete path from its
definition (emission, geometry terms, BSDFs, camera importance; visibility by the
engine's ray caster); :func:`path_numbers` adds, for every technique s, the path pdf
p_s(x̄) and the MIS weight w_s(x̄) (from :mod:`flatland.reference.mis`) and so the
technique's own estimate f_j / p_s and its weighted one w_s f_j / p_s.  One path at a
time, in Python: for tests, figures and the lessons, not renders.
"""

from __future__ import annotations

import numpy as np

from .mis import PathPdfs, direction_and_distance, reference_weights


def measurement_contribution(sd, pos, seg, light) -> tuple[float, int]:
    """f_j(x̄) of a path x_0 … x_k whose inner vertices are non-delta, and its pixel j.

    f_j = Le(x_0→x_1) G(x_0↔x_1) ∏_{i=1}^{k−1} f_s(x_{i−1}→x_i→x_{i+1}) G(x_i↔x_{i+1})
    · W_e(x_{k−1}→x_k), with G = V |cos θ| |cos θ'| / ‖x − x'‖ (docs/conventions.md): at a
    point light |cos θ_0| is 1 (its intensity stands for Le |cos θ_0|), at the camera
    θ is measured from the view direction.  Returns (0, −1) for a path that carries
    nothing (blocked, outside the image, a surface seen from the wrong side).
    """
    from ..kernels.bsdf import bsdf_eval, is_delta
    from ..kernels.camera import camera_importance
    from ..kernels.geometry import visible
    from ..kernels.lights import emitted, light_cos
    from ..kernels.scenedata import POINT_LIGHT

    pos = np.asarray(pos, float)
    seg = np.asarray(seg, int)
    k = len(pos) - 1
    point = sd.light_type[light] == POINT_LIGHT
    lseg = -1 if point else int(sd.light_seg[light])
    n0 = np.zeros(2) if point else sd.seg_n[lseg]
    segs = [lseg] + [int(seg[i]) for i in range(1, k)] + [-1]
    for i in range(1, k):
        if segs[i] < 0 or is_delta(sd, sd.seg_mat[segs[i]]):
            raise ValueError(f"x_{i} is not on a non-delta surface: f_j has a delta there")
    w, _ = direction_and_distance(pos[0], pos[1])
    f = emitted(sd, light, n0[0], n0[1], w[0], w[1]) * light_cos(sd, light, n0[0], n0[1], w[0], w[1])
    for i in range(k):
        w, r = direction_and_distance(pos[i], pos[i + 1])
        if not r > 0 or not visible(sd, pos[i, 0], pos[i, 1], segs[i], pos[i + 1, 0],
                                    pos[i + 1, 1], segs[i + 1]):
            return 0.0, -1
        if i > 0:                                   # |cos| at the start of the edge
            n = sd.seg_n[segs[i]]
            f *= abs(n[0] * w[0] + n[1] * w[1])
        if i + 1 < k:                               # f_s and |cos| at the end
            n = sd.seg_n[segs[i + 1]]
            wn, _ = direction_and_distance(pos[i + 1], pos[i + 2])
            f *= abs(n[0] * w[0] + n[1] * w[1]) * bsdf_eval(
                sd, sd.seg_mat[segs[i + 1]], n[0], n[1], -w[0], -w[1], wn[0], wn[1])
        else:                                       # the camera
            d = sd.cam_dir
            f *= abs(d[0] * w[0] + d[1] * w[1])
        f /= r
    w, _ = direction_and_distance(pos[k], pos[k - 1])
    We, pixel = camera_importance(sd, pos[k, 0], pos[k, 1], w[0], w[1])
    f *= We
    return (float(f), int(pixel)) if f > 0 else (0.0, -1)


def path_numbers(sd, pos, seg, light, heuristic: int, beta: float) -> dict:
    """Everything a figure or a test wants to know about one path x̄, for every technique s.

    ``pdf[s]`` = p_s(x̄), ``can_sample[s]``, ``weights[s]`` = w_s(x̄) (from
    :func:`~flatland.reference.mis.reference_weights`), ``unweighted[s]`` = f_j / p_s
    (technique s's own estimate, 0 where it cannot sample x̄) and
    ``weighted[s]`` = w_s f_j / p_s; ``why_not[s]``, why technique s cannot sample x̄
    (None where it can); ``f`` = f_j(x̄), ``pixel`` = j.
    """
    path = PathPdfs(sd, pos, seg, light)
    k = path.k
    f, pixel = measurement_contribution(sd, pos, seg, light)
    able = np.array([path.can_sample(s) for s in range(k + 2)])
    pdf = np.array([path.technique_pdf(s) for s in range(k + 2)])
    with np.errstate(divide="ignore", invalid="ignore"):
        unweighted = np.where(able & (pdf > 0), f / np.where(pdf > 0, pdf, 1.0), 0.0)
    weights = reference_weights(sd, pos, seg, light, heuristic, beta)
    return dict(pos=np.asarray(pos, float), seg=np.asarray(seg, int), light=int(light), k=k,
                f=f, pixel=pixel, pdf=pdf, can_sample=able, weights=weights,
                unweighted=unweighted, weighted=weights * unweighted,
                why_not=[path.why_not(s) for s in range(k + 2)])
