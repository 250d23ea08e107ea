"""The friendly face of the engine: render every technique of a path length.

>>> from flatland import load_scene, render_techniques
>>> result = render_techniques(load_scene("furnace"), length=3, spp=64, seed=1)
>>> result.unweighted.shape          # [techniques s = 0 … k+1, pixels]
(5, 64)
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .errors import SceneError
from .scene import Scene, compile_scene

#: pixel-samples per kernel call; a fixed constant so that the way a render is cut
#: into passes (and hence the order of floating-point sums) depends on the settings
#: alone, never on the machine or the progress bar.
PASS_BUDGET = 1 << 16


@dataclass
class TechniqueImages:
    """Every technique s = 0 … k+1 of one path length k, unweighted.

    ``unweighted[s, j]`` is technique s's estimate of the length-k part of pixel j
    (W·m⁻¹·rad⁻¹, the mean radiance through the pixel), ``unweighted_stderr`` its
    standard error, ``samples[s]`` the number of samples behind each pixel of it
    (spp for techniques that start at the camera; P·spp for light tracing, t = 1,
    and for t = 0, whose light sub-paths land in any pixel).
    ``can_sample[s]`` is False for techniques that cannot sample any path of this
    scene (s = 0 without an area light, t = 0 without a lens, a connection with no
    non-delta surface to connect at): their images are exactly zero.
    """

    scene: str
    length: int
    spp: int
    seed: int
    s: np.ndarray
    t: np.ndarray
    unweighted: np.ndarray
    unweighted_stderr: np.ndarray
    can_sample: np.ndarray
    samples: np.ndarray
    seconds: float
    extra: dict = field(default_factory=dict)

    def to_npz_dict(self) -> dict:
        return dict(s=self.s, t=self.t, unweighted=self.unweighted,
                    unweighted_stderr=self.unweighted_stderr, can_sample=self.can_sample,
                    samples=self.samples, length=self.length, spp=self.spp, seed=self.seed,
                    scene=self.scene, seconds=self.seconds, **self.extra)


def can_sample(scene: Scene, length: int) -> np.ndarray:
    """Which techniques s = 0 … k+1 can sample some length-k path of the scene at all."""
    has_area_light = any(scene.materials[m].emission > 0 for sh in scene.shapes for m in sh.materials)
    has_lens = scene.camera.type == "thin_lens"
    has_smooth = any(scene.materials[m].type in ("diffuse", "glossy")
                     for sh in scene.shapes for m in sh.materials)
    out = np.zeros(length + 2, dtype=bool)
    for s in range(length + 2):
        t = length + 1 - s
        if s == 0:
            out[s] = has_area_light
        elif t == 0:
            out[s] = has_lens
        else:
            # a connection between two sub-path end points: a surface end point must scatter smoothly
            out[s] = has_smooth or (s == 1 and t == 1)
    return out


def _check_settings(length: int, spp: int, seed: int, max_length: int = 64):
    if isinstance(length, bool) or not isinstance(length, (int, np.integer)) or not 1 <= length <= max_length:
        raise SceneError("--length", f"path length must be a whole number in 1 … {max_length}, got {length!r}")
    if isinstance(spp, bool) or not isinstance(spp, (int, np.integer)) or spp < 1:
        raise SceneError("--spp", f"samples per pixel must be a whole number ≥ 1, got {spp!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**63:
        raise SceneError("--seed", f"seed must be a whole number in 0 … 2^63 − 1, got {seed!r}")


def run_passes(sd, kmin: int, kmax: int, spp: int, seed: int, progress: bool = False,
               desc: str = "render"):
    """Run the kernel in fixed passes and sum them; returns per-pixel sums.

    Returns (pix_sum, pix_sq, splat_sum, splat_sq) with shapes
    [kmax+1, kmax+2, P] and [kmax+1, 2, P].
    """
    from .kernels.render import render_pass

    P = sd.cam_pixels
    n_chunks = min(P, 64)
    per_pass = max(1, min(spp, PASS_BUDGET // P))
    passes = [(o, min(per_pass, spp - o)) for o in range(0, spp, per_pass)]
    bar = None
    if progress and len(passes) > 1:
        from tqdm import tqdm
        bar = tqdm(total=spp, desc=desc, unit="spp", leave=False)
    totals = None
    for offset, n in passes:
        ps, pq, ss, sq, bad = render_pass(sd, kmin, kmax, n, offset, seed, n_chunks)
        if bad.sum():
            raise RuntimeError(f"internal error: {int(bad.sum())} non-finite or misplaced "
                               "estimates; please report the scene and settings")
        part = (ps, pq, ss.sum(axis=0), sq.sum(axis=0))
        totals = part if totals is None else tuple(a + b for a, b in zip(totals, part))
        if bar is not None:
            bar.update(n)
    if bar is not None:
        bar.close()
    return totals


def mean_and_stderr(total, total_sq, n):
    """Sample mean and its standard error from a sum and a sum of squares over n samples."""
    mean = total / n
    var = np.maximum(total_sq / n - mean * mean, 0.0) * (n / max(n - 1, 1))
    return mean, np.sqrt(var / n)


def render_techniques(scene: Scene, length: int, spp: int = 16, seed: int = 0,
                      progress: bool = False, compiled=None) -> TechniqueImages:
    """Every technique of path length ``length`` as its own unbiased estimator.

    Each pixel gets ``spp`` camera sub-paths and as many light sub-paths; every
    technique is evaluated on every pair (its estimate is unbiased on its own).
    """
    return render_lengths(scene, length, length, spp, seed, progress, compiled)[0]


def render_lengths(scene: Scene, min_length: int, max_length: int, spp: int = 16,
                   seed: int = 0, progress: bool = False, compiled=None) -> list[TechniqueImages]:
    """Every technique of every length min_length … max_length, from the same sub-paths.

    One camera and one light sub-path per sample serve every length; each length's
    techniques are unbiased on their own (the lengths share samples, so they are
    correlated with each other).
    """
    _check_settings(min_length, spp, seed)
    _check_settings(max_length, spp, seed)
    if min_length > max_length:
        raise SceneError("--length", f"minimum length {min_length} exceeds maximum {max_length}")
    sd = compiled if compiled is not None else compile_scene(scene)
    P = sd.cam_pixels
    start = time.perf_counter()
    pix_sum, pix_sq, splat_sum, splat_sq = run_passes(sd, min_length, max_length, spp, seed, progress)
    seconds = time.perf_counter() - start
    out = []
    for k in range(min_length, max_length + 1):
        S = k + 2
        s = np.arange(S)
        t = k + 1 - s
        samples = np.where(t <= 1, spp * P, spp)
        unweighted = np.zeros((S, P))
        stderr = np.zeros((S, P))
        for si in range(S):
            if t[si] <= 1:
                total, total_sq = splat_sum[k, t[si]], splat_sq[k, t[si]]
            else:
                total, total_sq = pix_sum[k, si], pix_sq[k, si]
            unweighted[si], stderr[si] = mean_and_stderr(total, total_sq, samples[si])
        out.append(TechniqueImages(scene=scene.name, length=k, spp=spp, seed=seed, s=s, t=t,
                                   unweighted=unweighted, unweighted_stderr=stderr,
                                   can_sample=can_sample(scene, k), samples=samples,
                                   seconds=seconds))
    return out
