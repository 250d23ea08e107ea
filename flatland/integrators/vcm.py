"""Vertex connection and merging (VCM) and merging alone (BPM): the Python API.

docs/vertex_merging.md derives the estimator; kernels/vcm.py runs it.  BPT (the
connections alone) stays ``render_techniques`` / ``render_bpt``, unchanged.

>>> from flatland import load_scene
>>> r = render_vcm(load_scene("pool"), length=4, spp=16, radius=0.01)
>>> r.merge_unweighted.shape         # [merging at x_1 … x_{k−1}, pixels]
(3, 128)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..errors import SceneError
from ..kernels.technique import CAN_SAMPLE, NOT_ENABLED
from ..scene import Scene, compile_scene
from ..technique import Technique, merge_scene_obstacles, merging_techniques, scene_obstacles, \
    techniques_of_length
from .bpt import (PASS_BUDGET, BPTImages, TechniqueImages, check_settings, heuristic_code,
                  mean_and_stderr)

#: chunks of iterations per pass, each run by one thread (fixed, so that sums do not
#: depend on the thread count; each holds its own sub-paths, grid and sums)
MAX_CHUNKS = 8
#: the smallest radius, relative to the scene's size (below it, cell indices of the grid
#: would lose their meaning in float64)
MIN_RELATIVE_RADIUS = 1e-9


@dataclass
class VCMImages(TechniqueImages):
    """Every technique of one path length k under VCM (or BPM): the k + 2 connections as
    in :class:`~flatland.integrators.bpt.TechniqueImages`, and the k − 1 merging
    techniques at x_i, i = ``merge_vertex`` (1 … k−1), each unweighted and weighted
    [k−1, P] with standard errors.  ``image`` is the combined VCM image (Σ of every
    weighted connection and merge).  ``radius`` is the first iteration's radius,
    ``radius_final`` the last's (the same unless ``alpha`` < 1 shrinks it).
    Standard errors come from the spread of the ``spp`` independent iterations.
    """

    merge_vertex: np.ndarray = None
    merge_unweighted: np.ndarray = None
    merge_unweighted_stderr: np.ndarray = None
    merge_weighted: np.ndarray = None
    merge_weighted_stderr: np.ndarray = None
    merge_can_sample: np.ndarray = None
    merge_obstacle: np.ndarray = None
    radius: float = 0.0
    radius_final: float = 0.0
    alpha: float = 1.0
    estimator: str = "vcm"

    @property
    def merge_techniques(self) -> tuple:
        return merging_techniques(self.length)

    @property
    def merge_why_not(self) -> list:
        """Why each merging technique cannot sample any path of the scene (None where it can)."""
        return [Technique.merge(self.length, int(i)).reason(int(c), scene=True)
                for i, c in zip(self.merge_vertex, self.merge_obstacle)]

    @property
    def merge_weights(self) -> np.ndarray:
        """Per-pixel MIS weight of each merging technique: weighted / unweighted."""
        u = self.merge_unweighted
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(u != 0, self.merge_weighted / np.where(u != 0, u, 1), 0.0)

    @property
    def merge_shares(self) -> np.ndarray:
        """Share of the combined pixel that each merging technique carries."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.image != 0, self.merge_weighted / np.where(self.image != 0, self.image, 1), 0.0)

    def to_npz_dict(self) -> dict:
        return dict(super().to_npz_dict(), merge_vertex=self.merge_vertex,
                    merge_unweighted=self.merge_unweighted,
                    merge_unweighted_stderr=self.merge_unweighted_stderr,
                    merge_weighted=self.merge_weighted, merge_weighted_stderr=self.merge_weighted_stderr,
                    merge_can_sample=self.merge_can_sample, merge_obstacle=self.merge_obstacle,
                    radius=self.radius, radius_final=self.radius_final, alpha=self.alpha,
                    estimator=self.estimator)


def radius_schedule(radius: float, alpha: float, n: int, first: int = 0) -> np.ndarray:
    """The radii of iterations first + 1 … first + n (1-based): r_1 = ``radius`` and
    r_{m+1} = r_m (m + α)/(m + 1), the 2D rule (docs/vertex_merging.md; 3D shrinks r²
    by that factor).  α = 1 keeps the radius fixed."""
    r = np.empty(first + n)
    cur = float(radius)
    for m in range(first + n):
        r[m] = cur
        cur *= (m + 1 + alpha) / (m + 2)
    return r[first:]


def check_merge_settings(radius, alpha, scene_size: float):
    """Raise :class:`SceneError` (naming ``radius`` or ``alpha``) unless the merging radius
    is a positive length a fair fraction of the scene and 0 < α ≤ 1."""
    if isinstance(radius, bool) or not isinstance(radius, (int, float, np.floating, np.integer)) \
            or not math.isfinite(radius) or radius <= 0:
        raise SceneError("radius", f"the merging radius must be a positive length in scene units, "
                                   f"got {radius!r}")
    if radius < MIN_RELATIVE_RADIUS * scene_size:
        raise SceneError("radius", f"the merging radius {radius:g} is below "
                                   f"{MIN_RELATIVE_RADIUS:g} × the scene's size ({scene_size:.3g}); "
                                   "use a larger one")
    if radius > scene_size:
        raise SceneError("radius", f"the merging radius {radius:g} exceeds the scene's size "
                                   f"({scene_size:.3g}); use a radius of a small fraction of it")
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float, np.floating, np.integer)) \
            or not math.isfinite(alpha) or not 0 < alpha <= 1:
        raise SceneError("alpha", f"the radius reduction α must be a number in (0, 1] "
                                  f"(1 = a fixed radius), got {alpha!r}")


def run_vcm_passes(sd, kmin, kmax, spp, seed, heuristic, beta, radius, alpha, enabled, merging,
                   progress=False, interruptible=False):
    """Run kernels/vcm.py's iterations in fixed passes; returns ((conn, merge, image), done)."""
    from ..kernels.vcm import vcm_pass

    P = int(sd.cam_pixels)
    Kn = kmax - kmin + 1
    S = kmax + 2
    per_pass = max(1, min(spp, PASS_BUDGET // P))
    passes = [(o, min(per_pass, spp - o)) for o in range(0, spp, per_pass)]
    radii = radius_schedule(radius, alpha, spp)
    bar = None
    if progress and len(passes) > 1:
        from tqdm import tqdm
        bar = tqdm(total=spp, desc="vcm", unit="spp", leave=False)
    conn = np.zeros((4, Kn, S, P))
    merge = np.zeros((4, Kn, kmax, P))
    image = np.zeros((2, Kn + 1, P))
    done = 0
    try:
        for offset, n in passes:
            part = (np.zeros_like(conn), np.zeros_like(merge), np.zeros_like(image))
            n_chunks = min(n, MAX_CHUNKS)
            bad = np.zeros(n_chunks, dtype=np.int64)
            vcm_pass(sd, int(kmin), int(kmax), int(n), int(offset), int(seed), int(heuristic),
                     float(beta), np.ascontiguousarray(radii[offset:offset + n]),
                     np.ascontiguousarray(enabled, dtype=np.bool_), bool(merging), int(n_chunks),
                     *part, bad)
            if bad.sum():
                raise RuntimeError(f"internal error: {int(bad.sum())} non-finite or misplaced "
                                   "estimates; please report the scene and settings")
            for a, b in zip((conn, merge, image), part):
                a += b
            done += n
            if bar is not None:
                bar.update(n)
    except KeyboardInterrupt:
        if not interruptible or done == 0:
            raise
    finally:
        if bar is not None:
            bar.close()
    return (conn, merge, image), done, radii[:max(done, 1)]


def render_vcm_lengths(scene: Scene, min_length: int, max_length: int, spp: int = 16, seed: int = 0,
                       radius: float = 0.01, merge_only: bool = False, alpha: float = 1.0,
                       mis: str = "balance", beta: float = 2.0, progress: bool = False,
                       compiled=None, interruptible: bool = False) -> BPTImages:
    """VCM (or, ``merge_only``, BPM) over lengths min_length … max_length.

    ``spp`` iterations; in each, every pixel traces one camera and one light sub-path
    (the same ones as :func:`~flatland.integrators.bpt.render_bpt` with this seed), and
    every camera sub-path is merged with the N_L = P light sub-paths of the iteration
    within ``radius`` (scene units), shrunk from iteration to iteration by ``alpha``
    (r_{n+1} = r_n (n + α)/(n + 1); 1 = fixed).  VCM weighs all connections and merges
    under one MIS heuristic; BPM runs the merges and s = 0 (a camera path hitting a
    light) only.  Returns a :class:`BPTImages` whose lengths are :class:`VCMImages`.
    """
    check_settings(min_length, spp, seed, name="min_length")
    check_settings(max_length, spp, seed, name="max_length")
    if min_length > max_length:
        raise SceneError("min_length", f"minimum length {min_length} exceeds maximum {max_length}")
    heuristic = heuristic_code(mis, beta)
    sd = compiled if compiled is not None else compile_scene(scene)
    check_merge_settings(radius, alpha, float(sd.scene_size))
    if not isinstance(merge_only, (bool, np.bool_)):
        raise SceneError("merge_only", f"must be True or False, got {merge_only!r}")
    P = sd.cam_pixels
    enabled = np.zeros((max_length + 1, max_length + 2), dtype=np.bool_)
    for k in range(1, max_length + 1):
        enabled[k, 0] = True
        enabled[k, 1:k + 2] = not merge_only
    t0 = time.perf_counter()
    (conn, merge, image), done, radii = run_vcm_passes(
        sd, min_length, max_length, spp, seed, heuristic, beta, float(radius), float(alpha),
        enabled, True, progress, interruptible)
    seconds = time.perf_counter() - t0
    interrupted, n = done < spp, done
    out = []
    for k in range(min_length, max_length + 1):
        kk = k - min_length
        S = k + 2
        s = np.arange(S)
        model = techniques_of_length(k)
        obstacle = np.where(enabled[k, :S], scene_obstacles(scene, k), NOT_ENABLED)
        est = np.array([mean_and_stderr(conn[a, kk, :S], conn[a + 1, kk, :S], n) for a in (0, 2)])
        mest = np.array([mean_and_stderr(merge[a, kk, 1:k], merge[a + 1, kk, 1:k], n) for a in (0, 2)])
        img, img_err = mean_and_stderr(image[0, kk], image[1, kk], n)
        m_obstacle = merge_scene_obstacles(scene, k)
        out.append(VCMImages(
            scene=scene.name, length=k, spp=n, seed=seed, s=s, t=k + 1 - s,
            unweighted=est[0, 0], unweighted_stderr=est[0, 1], weighted=est[1, 0],
            weighted_stderr=est[1, 1], image=img, image_stderr=img_err,
            can_sample=obstacle == CAN_SAMPLE, obstacle=obstacle,
            samples=np.array([tq.sample_count(P) * n for tq in model]), mis=mis, beta=float(beta),
            seconds=seconds, extra=dict(interrupted=True) if interrupted else {},
            merge_vertex=np.arange(1, k), merge_unweighted=mest[0, 0],
            merge_unweighted_stderr=mest[0, 1], merge_weighted=mest[1, 0],
            merge_weighted_stderr=mest[1, 1], merge_can_sample=m_obstacle == CAN_SAMPLE,
            merge_obstacle=m_obstacle, radius=float(radius), radius_final=float(radii[-1]),
            alpha=float(alpha), estimator="bpm" if merge_only else "vcm"))
    Kn = max_length - min_length + 1
    img, img_err = mean_and_stderr(image[0, Kn], image[1, Kn], n)
    return BPTImages(lengths=out, image=img, image_stderr=img_err, seconds=seconds,
                     independent=False, spp=n, interrupted=interrupted)


def render_vcm(scene: Scene, length: int, spp: int = 16, seed: int = 0, radius: float = 0.01,
               merge_only: bool = False, alpha: float = 1.0, mis: str = "balance",
               beta: float = 2.0, progress: bool = False, compiled=None,
               interruptible: bool = False) -> VCMImages:
    """Every technique of path length ``length`` under VCM (``merge_only``: BPM): the
    connections and the merges, unweighted and weighted, and the combined image.
    See :func:`render_vcm_lengths`; returns a :class:`VCMImages`."""
    check_settings(length, spp, seed)
    return render_vcm_lengths(scene, length, length, spp, seed, radius, merge_only, alpha, mis,
                              beta, progress, compiled, interruptible).lengths[0]
