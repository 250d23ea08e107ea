"""The rules of a technique, written once for the kernels and the Python model.

Technique s of a path of length k (t = k + 1 − s) takes x_0 … x_{s−1} from a light
sub-path and x_s … x_k from a camera sub-path and joins them by the connection edge
x_{s−1} x_s.  Two rules decide how it enters MIS; each is a plain function here,
compiled for the kernels and called through ``.py_func`` by ``flatland/technique.py``
(names, labels, the "why not" sentences), so that there is exactly one of each.

**Where it lands, how many samples it spends.**  Light tracing (t = 1) connects to
the camera and t = 0 enters the lens: their estimate lands in whichever pixel that
selects, so each pixel sample spends P of them over the image (:func:`splats`).
Every other technique estimates its own pixel, one sample per pixel sample.  In
Veach's multi-sample model the heuristics compare n_s p_s with

    n_s = P for t ≤ 1,  1 otherwise                                (:func:`sample_count`)

**What it can sample.**  A technique samples a path only if every vertex it creates
has a chance to be where the path has it (:func:`path_obstacle`):

* s = 0 must hit the light with a camera sub-path: impossible for a point light;
* t = 0 must hit the lens with a light sub-path: impossible for a pinhole;
* a connection needs both of its ends to scatter smoothly: a mirror or a dielectric
  (a Dirac delta in direction) at x_{s−1} or x_s sends light in one direction only,
  which a connection to a given point misses with probability one.

x_0 and x_k do not scatter (x_0 emits, x_k receives), so their scattering is no
obstacle, whatever material the light sits on: an emitting mirror is an area light
like any other.  A delta vertex elsewhere on the path is no obstacle either (see
kernels/mis.py).

**Vertex merging** (kind ``MERGE``, docs/vertex_merging.md).  Merging at x_i
(1 ≤ i ≤ k − 1) takes x_0 … x_i from a light sub-path and x_i … x_k from a camera
sub-path, and accepts a light vertex y_i that falls within the radius r of the
camera's x_i along its surface.  Its estimate lands in the camera sub-path's own
pixel; it compares each camera sub-path with all N_L light sub-paths of an
iteration, so it spends N_L samples per pixel sample (:func:`merge_sample_count`).
It needs x_i to scatter smoothly: a mirror's or a dielectric's single direction
has no density to blur over (:func:`merge_obstacle`).  No other vertex matters:
a point light and a pinhole are no obstacle (both sub-paths are random walks).
"""

import numba

# technique kinds
CONNECTION = 0
MERGE = 1

# why a technique cannot sample a path; CAN_SAMPLE if it can
CAN_SAMPLE = 0
POINT_LIGHT_CANNOT_BE_HIT = 1   # s = 0 and x_0 is a point light
PINHOLE_CANNOT_BE_HIT = 2       # t = 0 and the camera is a pinhole
DELTA_AT_LIGHT_END = 3          # x_{s−1} scatters by a Dirac delta
DELTA_AT_CAMERA_END = 4         # x_s scatters by a Dirac delta
NOT_ENABLED = 5                 # the render does not run this technique
DELTA_AT_MERGE_VERTEX = 6       # merging at x_i, and x_i scatters by a Dirac delta


@numba.njit(cache=True)
def splats(k, s):
    """Whether technique s of length k lands in a pixel of its own choosing (t ≤ 1)."""
    return k + 1 - s <= 1


@numba.njit(cache=True)
def sample_count(k, s, n_pixels):
    """n_s: samples that technique s spends per pixel sample, P if it splats, else 1."""
    return n_pixels if splats(k, s) else 1


@numba.njit(cache=True)
def connection_obstacle(light_end_delta, camera_end_delta):
    """Why a connection x_{s−1} x_s cannot be made (CAN_SAMPLE if it can), given whether
    its light end x_{s−1} and its camera end x_s scatter by a Dirac delta."""
    if light_end_delta:
        return DELTA_AT_LIGHT_END
    if camera_end_delta:
        return DELTA_AT_CAMERA_END
    return CAN_SAMPLE


@numba.njit(cache=True)
def path_obstacle(delta, k, s, x0_point, xk_pinhole):
    """Why technique s cannot sample the length-k path (CAN_SAMPLE if it can).

    ``delta[i]`` flags that x_i scatters by a Dirac delta; ``x0_point``, that x_0 is
    a point light; ``xk_pinhole``, that the camera is a pinhole.  ``delta[0]`` and
    ``delta[k]`` are never read (the end vertices do not scatter).
    """
    if s == 0:
        return POINT_LIGHT_CANNOT_BE_HIT if x0_point else CAN_SAMPLE
    if s == k + 1:
        return PINHOLE_CANNOT_BE_HIT if xk_pinhole else CAN_SAMPLE
    return connection_obstacle(s >= 2 and delta[s - 1] != 0, s <= k - 1 and delta[s] != 0)


@numba.njit(cache=True)
def merge_sample_count(n_light_paths):
    """n_M: samples that a merging technique spends per pixel sample: its camera
    sub-path is merged with every one of the N_L light sub-paths of its iteration."""
    return n_light_paths


@numba.njit(cache=True)
def merge_obstacle(delta, k, i):
    """Why merging at x_i cannot sample the length-k path (CAN_SAMPLE if it can).

    ``delta[i]`` flags that x_i scatters by a Dirac delta; merging needs
    1 ≤ i ≤ k − 1 (x_0 and x_k do not scatter) and a smooth BSDF at x_i.
    """
    if delta[i] != 0:
        return DELTA_AT_MERGE_VERTEX
    return CAN_SAMPLE
