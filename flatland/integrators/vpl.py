"""VPL rendering (instant radiosity) with clamping: the Python face of kernels/vpl.py.

>>> r = render_vpl(load_scene("cornell"), 2, 4, n_paths=256, spp=4, clamps=[np.inf, 10.0])
>>> r.image(np.inf, 3)      # unclamped length-3 image: technique s = 2, t = 2 in expectation
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import SceneError
from ..scene import Scene, compile_scene


@dataclass
class VPLImages:
    """VPL images per clamping threshold and length, with standard errors.

    ``mean[q, k, j]`` is the mean over replicas for threshold ``clamps[q]`` (inf =
    unclamped) at length k, ``stderr`` the standard error from the spread of the
    independent replicas; ``total`` / ``total_stderr`` sum the lengths.
    """

    clamps: np.ndarray
    min_length: int
    max_length: int
    mean: np.ndarray
    stderr: np.ndarray
    total: np.ndarray
    total_stderr: np.ndarray
    replica_images: np.ndarray
    n_vpl: float
    seconds: float

    def index(self, clamp) -> int:
        hits = np.nonzero(self.clamps == clamp)[0]
        if not len(hits):
            raise KeyError(f"no render with clamp {clamp}; have {self.clamps.tolist()}")
        return int(hits[0])

    def image(self, clamp, length=None):
        q = self.index(clamp)
        return self.total[q] if length is None else self.mean[q, length]

    def image_stderr(self, clamp, length=None):
        q = self.index(clamp)
        return self.total_stderr[q] if length is None else self.stderr[q, length]


def render_vpl(scene: Scene, min_length: int = 2, max_length: int = 4, n_paths: int = 256,
               spp: int = 4, seed: int = 0, replicas: int = 16, clamps=(np.inf,),
               compiled=None) -> VPLImages:
    """Distribute VPLs from ``n_paths`` light sub-paths and gather them at ``spp`` camera
    rays per pixel, ``replicas`` times independently; one image per clamp threshold.

    Lengths start at 2 (the shortest VPL path: light → surface seen by the camera).
    """
    if not (isinstance(min_length, int) and isinstance(max_length, int) and 2 <= min_length <= max_length <= 64):
        raise SceneError("length", f"VPL paths have lengths 2 … 64, got {min_length} … {max_length}")
    for name, v in (("n_paths", n_paths), ("spp", spp), ("replicas", replicas)):
        if not isinstance(v, (int, np.integer)) or v < 1:
            raise SceneError(name, f"must be a whole number ≥ 1, got {v!r}")
    if replicas < 2:
        raise SceneError("replicas", "need at least 2 replicas for a standard error")
    clamps = np.asarray(clamps, dtype=np.float64)
    if clamps.ndim != 1 or not len(clamps) or np.any(~(clamps > 0)):
        raise SceneError("clamps", f"thresholds must be positive numbers (inf = no clamping), got {clamps}")
    from ..kernels.vpl import vpl_render
    sd = compiled if compiled is not None else compile_scene(scene)
    start = time.perf_counter()
    images, n_vpl = vpl_render(sd, min_length, max_length, n_paths, spp, seed, replicas, clamps)
    seconds = time.perf_counter() - start
    mean = images.mean(axis=0)
    stderr = images.std(axis=0, ddof=1) / np.sqrt(replicas)
    totals = images[:, :, min_length:].sum(axis=2)
    return VPLImages(clamps=clamps, min_length=min_length, max_length=max_length, mean=mean,
                     stderr=stderr, total=totals.mean(axis=0),
                     total_stderr=totals.std(axis=0, ddof=1) / np.sqrt(replicas),
                     replica_images=images, n_vpl=float(n_vpl.mean()), seconds=seconds)


def vpl_positions(scene: Scene, max_length: int, n_paths: int, seed: int = 0, replica: int = 0,
                  compiled=None) -> dict:
    """The VPLs that :func:`render_vpl` (same ``max_length``, ``n_paths``, ``seed``) distributes
    in ``replica``: for each VPL y_i (i ≥ 1, on a surface) its position, its vertex index i
    (it lights paths of length i + 2) and its power β^L_i (W, the flux its sub-path carries
    to it).  The points y_0 on the light are left out (they are the light itself)."""
    from ..kernels.subpath import F_BETA, F_PX, F_PY
    from ..kernels.vpl import vpl_set
    sd = compiled if compiled is not None else compile_scene(scene)
    vf, vi, count = vpl_set(sd, seed, replica, n_paths, max_length - 1)
    pos, power, index = [], [], []
    for p in range(n_paths):
        for v in range(1, int(count[p])):
            pos.append((vf[p, v, F_PX], vf[p, v, F_PY]))
            power.append(vf[p, v, F_BETA])
            index.append(v)
    return {"position": np.array(pos).reshape(-1, 2), "power": np.array(power),
            "vertex": np.array(index, dtype=int)}
