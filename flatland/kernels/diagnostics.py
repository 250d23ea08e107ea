"""Batch wrappers of the sampling kernels, for tests, lessons and the inspector.

Each takes a seed and draws sample i from stream (seed, i, tag), so a batch is
reproducible and independent of how it is split.  Angles are world-frame polar
angles φ of the direction (cos φ, sin φ).
"""

import math

import numba
import numpy as np

from .bsdf import bsdf_eval, bsdf_pdf, bsdf_sample
from .camera import camera_sample_ray
from .lights import sample_light_direction, sample_light_point
from .rng import seed_stream


@numba.njit(cache=True)
def sample_bsdf_batch(sd, m, nx, ny, wox, woy, mode, seed, n):
    """n samples of bsdf_sample: (angle, weight, pdf, delta) arrays; weight 0 = lost."""
    angle = np.zeros(n)
    weight = np.zeros(n)
    pdf = np.zeros(n)
    delta = np.zeros(n, dtype=np.bool_)
    state = np.zeros(1, dtype=np.uint64)
    for i in range(n):
        seed_stream(state, seed, i, 1)
        wx, wy, w, p, d = bsdf_sample(sd, m, nx, ny, wox, woy, mode, state)
        angle[i] = math.atan2(wy, wx)
        weight[i] = w
        pdf[i] = p
        delta[i] = d
    return angle, weight, pdf, delta


@numba.njit(cache=True)
def bsdf_batch(sd, m, nx, ny, wox, woy, angles):
    """(f_s, p_σ) at each direction (cos φ, sin φ) for the given wo."""
    f = np.zeros(angles.shape[0])
    p = np.zeros(angles.shape[0])
    for i in range(angles.shape[0]):
        wx, wy = math.cos(angles[i]), math.sin(angles[i])
        f[i] = bsdf_eval(sd, m, nx, ny, wox, woy, wx, wy)
        p[i] = bsdf_pdf(sd, m, nx, ny, wox, woy, wx, wy)
    return f, p


@numba.njit(cache=True)
def sample_light_batch(sd, seed, n):
    """n light samples: (light, x, y, pdf_pos, angle, pdf_dir) arrays."""
    light = np.zeros(n, dtype=np.int64)
    x = np.zeros(n)
    y = np.zeros(n)
    pdf_pos = np.zeros(n)
    angle = np.zeros(n)
    pdf_dir = np.zeros(n)
    state = np.zeros(1, dtype=np.uint64)
    for i in range(n):
        seed_stream(state, seed, i, 2)
        l, px, py, seg, nx, ny, pp = sample_light_point(sd, state)
        wx, wy, pd = sample_light_direction(sd, l, nx, ny, state)
        light[i] = l
        x[i] = px
        y[i] = py
        pdf_pos[i] = pp
        angle[i] = math.atan2(wy, wx)
        pdf_dir[i] = pd
    return light, x, y, pdf_pos, angle, pdf_dir


@numba.njit(cache=True)
def sample_camera_batch(sd, pixel, seed, n):
    """n camera rays through ``pixel``: (ox, oy, angle, pdf_pos, pdf_dir) arrays."""
    ox = np.zeros(n)
    oy = np.zeros(n)
    angle = np.zeros(n)
    pdf_pos = np.zeros(n)
    pdf_dir = np.zeros(n)
    state = np.zeros(1, dtype=np.uint64)
    for i in range(n):
        seed_stream(state, seed, i, 3)
        x, y, wx, wy, pp, pd = camera_sample_ray(sd, pixel, state)
        ox[i] = x
        oy[i] = y
        angle[i] = math.atan2(wy, wx)
        pdf_pos[i] = pp
        pdf_dir[i] = pd
    return ox, oy, angle, pdf_pos, pdf_dir
