"""The plane lit: a track-length estimate of the fluence in every cell of a grid.

The fluence at a point x is φ(x) = ∫ L(x, ω) dθ (W·m⁻¹ in the plane: radiance
W·m⁻¹·rad⁻¹ integrated over the circle of directions).  Its mean over a cell A is
estimated from light sub-paths by the *track length* of their rays in the cell:

    φ̂_A = (1 / (N |A|)) Σ_paths Σ_rays β · ℓ(ray ∩ A),

with β the flux the ray carries (W, the sub-path throughput, subpath.py) and ℓ its
length inside the cell.  Why: a beam of flux dΦ = L dℓ⊥ dθ that crosses A along a
length ℓ covers the area ℓ dℓ⊥ of it, so it adds L dθ · ℓ dℓ⊥ = dΦ · ℓ to
∫_A ∫ L dθ dA = |A| φ_A.  Each ray adds its exact clipped length to every cell it
crosses (Amanatides & Woo's grid walk), so the picture is anti-aliased by
construction.  The ray from y_{k−1} to y_k carries light that has travelled k edges:
it is the length-k part of the fluence (a camera at x on that ray would close a path of
length k).  A ray that leaves the scene is followed to the edge of the grid.

The same walk from the camera (camera sub-paths, RADIANCE mode, β^C dimensionless,
β^C_1 = 1) gives the camera's importance spread through the plane,
ψ(x) = ∫ W(x, ω) dθ, for the sensor "mean of all pixel values" (pixel j drawn uniformly,
so the pixel index is n mod P): ψ(x) is the mean pixel value that a point light of unit
intensity at x would produce, its length-k part through paths of length k.  In m⁻¹ for
a pinhole; in free space, within the field of view, ψ = 1 / (2 tan(fov/2) r cos²θ).

Grid: H rows by W columns over [X0, X1] × [Y0, Y1]; cell (i, j) is centred at
x = X0 + (j + ½)Δx, y = Y1 − (i + ½)Δy (row 0 at the top, like an image).

Randomness: path n draws its stream from (seed, n, LIGHT_STREAM or CAMERA_STREAM);
:func:`plane_batch` rasterizes paths [first, first + count) into its own image, in
path order, so a batch is a function of its paths alone, whoever runs it.
"""

import math

import numba
import numpy as np

from .nrt import borrow, hold, scene_ref
from .rng import seed_stream
from .subpath import (ESCAPED, F_BETA, F_PX, F_PY, F_WX, F_WY, I_KIND, NF, NI, NL,
                      camera_subpath, light_subpath)

LIGHT_STREAM = np.int64(3 << 40)
CAMERA_STREAM = np.int64(4 << 40)


@numba.njit(cache=True)
def rasterize_ray(img, ox, oy, dx, dy, tmax, weight, X0, X1, Y0, Y1):
    """Add ``weight`` × (length inside each cell) of the ray o + t·d, 0 ≤ t ≤ tmax, to img.

    ``d`` is a unit vector; tmax may be inf (a ray that leaves the scene).  img is
    [H, W] over [X0, X1] × [Y0, Y1], row 0 at Y1.  The ray is first clipped to the
    box (slabs), then walked cell by cell; each step adds the exact length between
    two consecutive grid-line crossings.
    """
    H, W = img.shape
    t0, t1 = 0.0, tmax
    # clip to the box, slab by slab
    if dx != 0.0:
        ta, tb = (X0 - ox) / dx, (X1 - ox) / dx
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
    elif ox < X0 or ox > X1:
        return
    if dy != 0.0:
        ta, tb = (Y0 - oy) / dy, (Y1 - oy) / dy
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
    elif oy < Y0 or oy > Y1:
        return
    if not t1 > t0:
        return
    cw = (X1 - X0) / W
    ch = (Y1 - Y0) / H
    # the cell of the entry point; if rounding puts it on the wrong side of a grid line,
    # the first step has zero length and moves on
    xs, ys = ox + t0 * dx, oy + t0 * dy
    j = min(max(int(math.floor((xs - X0) / cw)), 0), W - 1)
    i = min(max(int(math.floor((Y1 - ys) / ch)), 0), H - 1)
    # t of the next vertical (x) and horizontal (y) grid line, and the t between lines
    if dx > 0.0:
        sj, tx, dtx = 1, (X0 + (j + 1) * cw - ox) / dx, cw / dx
    elif dx < 0.0:
        sj, tx, dtx = -1, (X0 + j * cw - ox) / dx, -cw / dx
    else:
        sj, tx, dtx = 0, math.inf, math.inf
    if dy > 0.0:        # y grows = row index falls
        si, ty, dty = -1, (Y1 - i * ch - oy) / dy, ch / dy
    elif dy < 0.0:
        si, ty, dty = 1, (Y1 - (i + 1) * ch - oy) / dy, -ch / dy
    else:
        si, ty, dty = 0, math.inf, math.inf
    t = t0
    while True:
        if tx < ty:
            tn = tx
            if tn >= t1:
                img[i, j] += weight * (t1 - t)
                return
            img[i, j] += weight * (tn - t)
            t = tn
            tx += dtx
            j += sj
            if j < 0 or j >= W:
                return
        else:
            tn = ty
            if tn >= t1:
                img[i, j] += weight * (t1 - t)
                return
            img[i, j] += weight * (tn - t)
            t = tn
            ty += dty
            i += si
            if i < 0 or i >= H:
                return


@numba.njit(cache=True, nogil=True)
def plane_batch(sd, seed, first, count, camera, kmin, kmax, per_length, box, out):
    """Rasterize paths first … first+count−1 into ``out`` [n_images, H, W] (added to).

    ``camera`` = 0: light sub-paths (fluence); 1: camera sub-paths (importance).
    Rays of lengths kmin … kmax count, into image k − kmin when ``per_length``, all into
    image 0 otherwise.  ``box`` = (X0, X1, Y0, Y1).  Values are Σ β·ℓ, not yet divided by
    the number of paths nor by the cell area.
    """
    X0, X1, Y0, Y1 = box[0], box[1], box[2], box[3]
    maxv = kmax + 1
    P = sd.cam_pixels
    # the scene by reference and borrowed work arrays: cheap calls (kernels/nrt.py)
    sdr = scene_ref(sd)
    owned = (np.zeros((maxv, NF)), np.zeros((maxv, NI), dtype=np.int64), np.zeros((0, NL)),
             np.zeros(0, dtype=np.int64), np.zeros(1, dtype=np.uint64))
    vf, vi, no_lf, no_li, state = borrow(owned)
    images = borrow(out)
    for n in range(first, first + count):
        if camera:
            seed_stream(state, seed, n, CAMERA_STREAM)
            nv = camera_subpath(sdr, n % P, state, maxv, vf, vi, no_lf, no_li)
        else:
            seed_stream(state, seed, n, LIGHT_STREAM)
            nv = light_subpath(sdr, state, maxv, vf, vi, no_lf, no_li)
        # the ray that arrives at vertex v has travelled v edges
        for v in range(max(1, kmin), min(nv, kmax + 1)):
            ax, ay = vf[v - 1, F_PX], vf[v - 1, F_PY]
            ex, ey = vf[v, F_PX] - ax, vf[v, F_PY] - ay
            t = math.sqrt(ex * ex + ey * ey)
            if not t > 0.0:
                continue
            img = images[v - kmin] if per_length else images[0]
            rasterize_ray(img, ax, ay, ex / t, ey / t, t, vf[v, F_BETA], X0, X1, Y0, Y1)
        if nv < maxv and nv >= kmin and vi[nv, I_KIND] == ESCAPED:
            img = images[nv - kmin] if per_length else images[0]
            rasterize_ray(img, vf[nv - 1, F_PX], vf[nv - 1, F_PY], -vf[nv, F_WX],
                          -vf[nv, F_WY], math.inf, vf[nv, F_BETA], X0, X1, Y0, Y1)
    hold(owned)
    hold(out)
