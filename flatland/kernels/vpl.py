"""VPL rendering (instant radiosity, Keller 1997) as a path sampling technique.

1. Distribute VPLs = sample light sub-paths: every vertex y_i of n light sub-paths
   is a virtual point light with "power" β^L_i (subpath.py).
2. Camera ray = sample a camera sub-path z_0 z_1.
3. VPL contribution = the connection y_i z_1: technique s = i + 1, t = 2 of length
   k = i + 2, estimated as (1/n) Σ_VPLs β^L_i · c_{s,2} · β^C_1 with the connection
   factor c = f_s(y_{i−1}→y_i→z_1) G(y_i↔z_1) f_s(y_i→z_1→z_0) (Le for i = 0).

The same VPLs serve every pixel: the estimate is unbiased pixel by pixel, but the
error is correlated across pixels, and shows as splotches instead of noise.
Nothing about the connection edge is importance sampled: c diverges as
‖y_i − z_1‖ → 0 (G ∝ 1/r) and is huge for spiky BSDFs.  *Clamping* replaces c by
min(c, c_max) (independent of the number of VPLs; units m⁻¹·rad⁻² for VPLs on
surfaces, while for y_0, the light itself, c carries Le, so a threshold clamps direct
light on a different scale: the figures clamp indirect light, k ≥ 3), which bounds
every VPL's contribution at the price of energy: a bias that darkens exactly where
VPLs are close (corners) or BSDFs are spiky.

Standard errors need independent replicas: the render is repeated with ``replicas``
independent VPL sets (and camera rays), and the spread of the replica images gives
each pixel's standard error.
"""

import math

import numba
import numpy as np

from .rng import seed_stream
from .subpath import F_BETA, NF, NI, NL, camera_subpath, light_subpath
from .techniques import connection


@numba.njit(cache=True)
def distribute_vpls(sd, seed, r, maxv, vf, vi, count, lf, li, state):
    """Step 1 for replica r: light sub-path p (of ≤ maxv vertices) into vf[p], vi[p],
    count[p] its vertices, from the stream (seed, r, 2⁴⁰ | p); returns the VPLs in all."""
    total = 0
    for p in range(vf.shape[0]):
        seed_stream(state, seed, r, 1 << 40 | p)
        count[p] = light_subpath(sd, state, maxv, vf[p], vi[p], lf, li)
        total += count[p]
    return total


@numba.njit(cache=True)
def vpl_set(sd, seed, r, n_paths, maxv):
    """The VPLs of replica r, as :func:`vpl_render` distributes them: (vf, vi, count)."""
    vf = np.zeros((n_paths, maxv, NF))
    vi = np.zeros((n_paths, maxv, NI), dtype=np.int64)
    count = np.zeros(n_paths, dtype=np.int64)
    distribute_vpls(sd, seed, r, maxv, vf, vi, count, np.zeros((maxv, NL)),
                    np.full(maxv, -1, dtype=np.int64), np.zeros(1, dtype=np.uint64))
    return vf, vi, count


@numba.njit(cache=True, parallel=True)
def vpl_render(sd, kmin, kmax, n_paths, spp, seed, replicas, clamps):
    """VPL images of lengths kmin … kmax (≥ 2) for every clamping threshold.

    Returns images [replicas, len(clamps), kmax+1, P] (use inf for "no clamping")
    and n_vpl [replicas] (VPLs distributed per replica).
    """
    P = sd.cam_pixels
    maxv = kmax - 1  # y_0 … y_{kmax-2}
    n_clamp = clamps.shape[0]
    images = np.zeros((replicas, n_clamp, kmax + 1, P))
    n_vpl = np.zeros(replicas, dtype=np.int64)
    vf = np.zeros((n_paths, maxv, NF))
    vi = np.zeros((n_paths, maxv, NI), dtype=np.int64)
    count = np.zeros(n_paths, dtype=np.int64)
    lf = np.zeros((maxv, NL))
    li = np.zeros(maxv, dtype=np.int64)
    no_lf = np.zeros((0, NL))
    no_li = np.zeros(0, dtype=np.int64)
    state = np.zeros(1, dtype=np.uint64)
    for r in range(replicas):
        # 1. distribute VPLs
        n_vpl[r] = distribute_vpls(sd, seed, r, maxv, vf, vi, count, lf, li, state)
        # 2. + 3. camera rays gather every VPL, pixels in parallel
        for j in numba.prange(P):
            Cf = np.zeros((2, NF))
            Ci = np.zeros((2, NI), dtype=np.int64)
            st = np.zeros(1, dtype=np.uint64)
            for i in range(spp):
                seed_stream(st, seed, r, (2 << 40) | (j * spp + i))
                nC = camera_subpath(sd, j, st, 2, Cf, Ci, no_lf, no_li)
                if nC < 2:
                    continue
                for p in range(n_paths):
                    for v in range(count[p]):
                        k = v + 2
                        if k < kmin or k > kmax:
                            continue
                        c, _ = connection(sd, vf[p], vi[p], v + 1, Cf, Ci, 2)
                        if c == 0.0:
                            continue
                        scale = vf[p, v, F_BETA] * Cf[1, F_BETA] / (n_paths * spp)
                        for q in range(n_clamp):
                            images[r, q, k, j] += scale * min(c, clamps[q])
    return images, n_vpl
