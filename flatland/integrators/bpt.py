"""Bidirectional path tracing: every technique (s, t) of every path length, with MIS.

The friendly face of the engine (kernels/render.py): settings checked, the kernel run
in fixed passes, sums turned into images with standard errors.

>>> from flatland import load_scene, render_techniques
>>> result = render_techniques(load_scene("furnace"), length=3, spp=64, seed=1)
>>> result.unweighted.shape          # [techniques s = 0 … k+1, pixels]
(5, 64)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import SceneError
from ..kernels.moments import combine, combine_comoment, variance
from ..kernels.technique import CAN_SAMPLE, NOT_ENABLED
from ..technique import Technique, scene_obstacles, techniques_of_length
from .progressive import StoppingRule, relative_error
from .sampler import check_sampler, combine_replicas
from ..scene import Scene, compile_scene

#: pixel-samples per kernel call; a fixed constant so that the way a render is cut
#: into passes (and hence the order of floating-point sums) depends on the settings
#: alone, never on the machine or the progress bar.
PASS_BUDGET = 1 << 16


@dataclass
class TechniqueImages:
    """Every technique s = 0 … k+1 of one path length k.

    ``unweighted[s, j]`` is technique s's own estimate of the length-k part of pixel
    j (W·m⁻¹·rad⁻¹, the mean radiance through the pixel), ``weighted[s, j]`` its
    MIS-weighted contribution, and ``image[j]`` = Σ_s weighted[s, j] the combined
    (bidirectional) estimate of the length-k image.  Each has a ``*_stderr``.
    ``samples[s]`` is the number of samples behind each pixel of technique s (spp
    for techniques that start at the camera; P·spp for light tracing, t = 1, and
    for t = 0, whose light sub-paths land in any pixel).
    ``can_sample[s]`` is False for techniques that cannot sample any path of this
    scene (s = 0 without an area light, t = 0 without a lens, a connection with no
    non-delta surface to connect at): their images are exactly zero.  A technique that
    can sample the scene may still miss some of its paths (a connection cannot touch a
    mirror): ``classes`` (a :class:`~flatland.path_class.PathClasses`, with
    ``classes=True``) splits every image by path class and says which classes each
    technique cannot sample.
    """

    scene: str
    length: int
    spp: int
    seed: int
    s: np.ndarray
    t: np.ndarray
    unweighted: np.ndarray
    unweighted_stderr: np.ndarray
    weighted: np.ndarray
    weighted_stderr: np.ndarray
    image: np.ndarray
    image_stderr: np.ndarray
    can_sample: np.ndarray
    obstacle: np.ndarray
    samples: np.ndarray
    mis: str
    beta: float
    seconds: float
    extra: dict = field(default_factory=dict)
    classes: object = None

    @property
    def why_not(self) -> list:
        """Why each technique cannot sample any path of the scene (None where it can)."""
        return [Technique(self.length, int(s)).reason(int(c), scene=True)
                for s, c in zip(self.s, self.obstacle)]

    @property
    def weights(self) -> np.ndarray:
        """Per-pixel MIS weight of each technique: weighted / unweighted (0 where both are 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.unweighted != 0, self.weighted / np.where(self.unweighted != 0, self.unweighted, 1), 0.0)

    @property
    def shares(self) -> np.ndarray:
        """Share of the combined pixel that each technique carries: weighted / image."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.image != 0, self.weighted / np.where(self.image != 0, self.image, 1), 0.0)

    def to_npz_dict(self) -> dict:
        return dict(s=self.s, t=self.t, unweighted=self.unweighted,
                    unweighted_stderr=self.unweighted_stderr, weighted=self.weighted,
                    weighted_stderr=self.weighted_stderr, image=self.image,
                    image_stderr=self.image_stderr, can_sample=self.can_sample, obstacle=self.obstacle,
                    samples=self.samples, length=self.length, spp=self.spp, seed=self.seed,
                    scene=self.scene, mis=self.mis, beta=self.beta, seconds=self.seconds,
                    **self.extra, **(self.classes.to_npz_dict() if self.classes else {}))


@dataclass
class BPTImages:
    """Bidirectional path tracing over lengths min_length … max_length.

    ``lengths[i]`` holds every technique of one length; ``image`` = Σ over lengths
    of their combined images, with ``image_stderr``.
    """

    lengths: list
    image: np.ndarray
    image_stderr: np.ndarray
    seconds: float
    independent: bool
    spp: int = 0                 # samples per pixel behind the images
    interrupted: bool = False    # stopped early by Ctrl-C (``interruptible`` renders only)
    stopped_by: str = "spp"      # what ended it: "spp", "seconds", "until" (or "interrupted")
    sampler: str = "independent"  # or "sobol" (integrators/sampler.py), with its replicas
    replicas: int = 0

    def by_length(self, k: int) -> TechniqueImages:
        return next(r for r in self.lengths if r.length == k)


def check_settings(length: int, spp: int, seed: int, max_length: int = 64, name: str = "length"):
    """Raise :class:`SceneError` (naming the parameter: ``name`` for the length) unless
    length, spp and seed are valid.  The command line shows the names as its flags."""
    if isinstance(length, bool) or not isinstance(length, (int, np.integer)) or not 1 <= length <= max_length:
        raise SceneError(name, f"path length must be a whole number in 1 … {max_length}, got {length!r}")
    if isinstance(spp, bool) or not isinstance(spp, (int, np.integer)) or spp < 1:
        raise SceneError("spp", f"samples per pixel must be a whole number ≥ 1, got {spp!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**63:
        raise SceneError("seed", f"seed must be a whole number in 0 … 2^63 − 1, got {seed!r}")


def technique_mask(kmax: int, techniques=None) -> np.ndarray:
    """enabled[k, s] for 1 ≤ k ≤ kmax: all techniques, or those for which techniques(k, s)
    is true (row k = 0, no path, stays False).

    Presets: ``"pt"`` (path tracing with next-event estimation: s ≤ 1),
    ``"lt"`` (light tracing: t ≤ 1), or a callable (k, s) → bool.
    """
    presets = {"pt": lambda k, s: s <= 1, "lt": lambda k, s: Technique(k, s).splats}
    if isinstance(techniques, str):
        if techniques not in presets:
            raise SceneError("techniques", f"unknown preset {techniques!r}; expected one of {', '.join(presets)}")
        techniques = presets[techniques]
    mask = np.zeros((kmax + 1, kmax + 2), dtype=np.bool_)
    for k in range(1, kmax + 1):
        for s in range(k + 2):
            mask[k, s] = True if techniques is None else bool(techniques(k, s))
    return mask


def run_passes(sd, kmin: int, kmax: int, spp: int, seed: int, heuristic: int = 0,
               beta: float = 2.0, independent: bool = False, progress: bool = False,
               desc: str = "render", enabled=None, interruptible: bool = False, stop=None,
               stream=None, classes=None):
    """Run the kernel in fixed passes and sum them (see kernels/render.py).

    With ``interruptible``, Ctrl-C (KeyboardInterrupt) ends the render after the last
    finished pass instead of losing it (unless no pass has finished).  With ``stop``
    (a :class:`~flatland.integrators.progressive.StoppingRule`), ``spp`` is ignored:
    passes run until the rule stops them, sized by it, the error it watches being that
    of the image of all lengths.  ``classes`` (a
    :class:`~flatland.path_class.ClassSums`) receives the sums split by path class.

    Returns ((tech, splat, own, image_splat, cross), spp_done): the sums and moments
    over the passes that ran (see kernels/render.py ``render_pass``; passes joined by
    :func:`join_passes`), and the samples per pixel behind them.  Lengths are indexed
    k − kmin (Kn = kmax − kmin + 1 of them; index Kn: all lengths together):
    tech [4, Kn, S, P], splat [4, Kn, 2, P], own [2, Kn+1, P], image_splat [2, Kn+1, P],
    cross [2, Kn+1, P].
    """
    from ..kernels.render import render_pass

    P = sd.cam_pixels
    n_chunks = min(P, 64)
    if enabled is None:
        enabled = technique_mask(kmax)
    max_pass = max(1, PASS_BUDGET // P)
    if stop is None:
        per_pass = min(spp, max_pass)
        passes = iter([(o, min(per_pass, spp - o)) for o in range(0, spp, per_pass)])
    else:
        stop.begin()
        passes = _progressive_passes(stop, max_pass, lambda: totals, lambda: done, kmax - kmin + 1, P)
    bar = None
    if progress and (stop is not None or spp > max_pass):
        from tqdm import tqdm
        bar = tqdm(total=None if stop is not None else spp, desc=desc, unit="spp", leave=False)
    totals, done = None, 0
    try:
        for offset, n in passes:
            tech, splat, own, image_splat, cross, bad = render_pass(
                sd, kmin, kmax, n, offset, seed, n_chunks, heuristic, float(beta), independent,
                enabled, stream, classes=classes)
            if bad.sum():
                raise RuntimeError(f"internal error: {int(bad.sum())} non-finite or misplaced "
                                   "estimates; please report the scene and settings")
            part = (tech, splat, own, image_splat, cross)
            totals = part if totals is None else join_passes(totals, done, part, n, P)
            if classes is not None:
                classes.commit()
            done += n
            if bar is not None:
                bar.update(n)
    except KeyboardInterrupt:
        if not interruptible or totals is None:
            raise
    finally:
        if bar is not None:
            bar.close()
    return totals, done


def join_passes(a, n_a, b, n_b, n_pixels):
    """The sums and moments of two passes of n_a and n_b spp (tuples as from
    ``render_pass``: tech, splat, own, image_splat, cross) as those of one: sums add
    (so the means are those of one long pass, bit for bit, when the passes' sums are),
    moments join by Chan's formula (kernels/moments.py)."""
    out = []
    for x, y, per in zip(a[:4], b[:4], (1, n_pixels, 1, n_pixels)):
        z = np.empty_like(x)
        for m in range(0, x.shape[0], 2):
            z[m], z[m + 1] = combine(x[m], x[m + 1], n_a * per, y[m], y[m + 1], n_b * per)
        out.append(z)
    (own_a, cross_a), (own_b, cross_b) = (a[2], a[4]), (b[2], b[4])
    cross = np.empty_like(cross_a)
    cross[0] = combine_comoment(cross_a[0], own_a[0], cross_a[1], n_a,
                                cross_b[0], own_b[0], cross_b[1], n_b)
    cross[1] = cross_a[1] + cross_b[1]
    return (*out, cross)


def _progressive_passes(stop, max_pass, totals, done, Kn, P):
    """(offset, spp) of each pass a stopping rule asks for; ``totals()`` and ``done()``
    read the sums so far (index Kn: the image of all lengths)."""
    while True:
        d = done()
        error = math.inf
        if d and stop.until is not None:
            _, own, image_splat, cross = totals()[1:]
            image, image_err = combined_image(own[0, Kn], own[1, Kn], image_splat[0, Kn],
                                              image_splat[1, Kn], cross[:, Kn], d, P)
            error = relative_error(image, image_err)
        n = stop.next_pass(d, error, max_pass)
        if n == 0:
            return
        yield d, n


def mean_and_stderr(total, m2, n):
    """Sample mean and its standard error from a sum and its second central moment
    M2 = Σ (x − x̄)² over n samples (kernels/moments.py)."""
    return total / n, np.sqrt(variance(m2, n) / n)


def combined_image(own_sum, own_m2, splat_sum, splat_m2, cross, spp, n_pixels):
    """I_j = mean of A over pixel j's units + mean of B_j over all units, and its stderr.

    Var I_j = Var A / spp + Var B_j / N + 2 Cov(A, B_j) / N with N = P·spp: a unit's
    own-pixel part A and its splat into the same pixel are correlated (they share a
    light sub-path), every other pair of terms is independent.  The covariance is
    the sample covariance over pixel j's own units, (Σ A B − Σ A Σ B / spp)/(spp − 1),
    whose noise cancels with A's (a mean of B over all units would not).
    ``own_m2``, ``splat_m2`` are second central moments and ``cross[0]`` the co-moment
    Σ (A − Ā)(B_j − B̄_j) (kernels/moments.py).
    """
    N = spp * n_pixels
    a_mean = own_sum / spp
    b_mean = splat_sum / N
    var_a = variance(own_m2, spp)
    var_b = variance(splat_m2, N)
    cov = cross[0] / max(spp - 1, 1)
    var = np.maximum(var_a / spp + var_b / N + 2 * cov / N, 0.0)
    return a_mean + b_mean, np.sqrt(var)


def heuristic_code(mis: str, beta: float) -> int:
    """The kernels' code of the MIS heuristic named ``mis`` (kernels/mis.py HEURISTICS);
    raises :class:`SceneError` for an unknown name or an invalid power exponent ``beta``."""
    from ..kernels.mis import HEURISTICS
    if mis not in HEURISTICS:
        raise SceneError("mis", f"unknown heuristic {mis!r}; expected one of {', '.join(HEURISTICS)}")
    if not (isinstance(beta, (int, float)) and np.isfinite(beta) and beta > 0):
        raise SceneError("beta", f"the power heuristic's exponent must be a positive number, got {beta!r}")
    return HEURISTICS[mis]


def render_techniques(scene: Scene, length: int, spp: int = 16, seed: int = 0, mis: str = "balance",
                      beta: float = 2.0, progress: bool = False, compiled=None,
                      independent: bool = False, techniques=None,
                      interruptible: bool = False, seconds=None, until=None, max_spp=None,
                      clock=None, sampler: str = "independent", replicas=None,
                      classes: bool = False) -> TechniqueImages:
    """Every technique of path length ``length``: unweighted, MIS-weighted, combined.

    Each pixel gets ``spp`` camera sub-paths and as many light sub-paths; every
    technique is evaluated on every pair (each technique's estimate is unbiased on
    its own, and so is their MIS combination).  ``independent=True`` gives every
    technique its own sub-paths instead.

    ``mis`` is the heuristic ("balance", "power" with exponent ``beta``, "max",
    "uniform", or "none": every weight 1); ``techniques`` restricts the techniques
    used ("pt", "lt" or a callable (k, s) → bool; see :func:`technique_mask`);
    ``compiled`` reuses a ``compile_scene(scene)``; ``progress`` shows a bar;
    ``interruptible``: Ctrl-C keeps the passes already finished (``extra["interrupted"]``
    is then True, and ``spp`` says how many samples are behind the images);
    ``classes``: also split every image by path class (``result.classes``, a
    :class:`~flatland.path_class.PathClasses`; slower, and the other images unchanged).
    ``seconds``, ``until``, ``max_spp``, ``clock``: render to a budget or a target
    instead of ``spp`` (see :func:`render_bpt`; ``extra["stopped_by"]`` says which
    ended it).  ``sampler``, ``replicas``: see :func:`render_bpt`.
    Returns a :class:`TechniqueImages`.
    """
    check_settings(length, spp, seed)
    return render_bpt(scene, length, length, spp, seed, mis, beta, progress, compiled,
                      independent, techniques, interruptible, seconds, until, max_spp,
                      clock, sampler, replicas, classes=classes).lengths[0]


def render_lengths(scene: Scene, min_length: int, max_length: int, spp: int = 16,
                   seed: int = 0, mis: str = "balance", beta: float = 2.0,
                   progress: bool = False, compiled=None) -> list[TechniqueImages]:
    """Every technique of every length min_length … max_length, from the same sub-paths."""
    return render_bpt(scene, min_length, max_length, spp, seed, mis, beta, progress, compiled).lengths


def render_bpt(scene: Scene, min_length: int, max_length: int, spp: int = 16, seed: int = 0,
               mis: str = "balance", beta: float = 2.0, progress: bool = False, compiled=None,
               independent: bool = False, techniques=None,
               interruptible: bool = False, seconds=None, until=None, max_spp=None,
               clock=None, sampler: str = "independent", replicas=None,
               classes: bool = False, _stream=None) -> BPTImages:
    """Bidirectional path tracing of lengths min_length … max_length.

    With sub-path reuse (the default), one camera and one light sub-path per sample
    serve every technique of every length; with ``independent=True`` every technique
    samples its own.  Both are unbiased; the lengths' images and their sum are
    returned with standard errors.  ``techniques`` restricts the techniques used
    (see :func:`technique_mask`; ``"pt"`` is a path tracer with next-event
    estimation): MIS then combines the enabled ones only, and the others' images
    are zero.  ``interruptible``: Ctrl-C keeps the passes already finished
    (``interrupted`` and ``spp`` of the result say so).  ``classes``: each length's
    images split by path class as well (``TechniqueImages.classes``).

    To a budget or a target (integrators/progressive.py): with ``seconds`` (of
    rendering) and/or ``until`` (a relative error of the image of all lengths, such
    as 0.01 or "1%"), ``spp`` is ignored: passes run until the first of them is met,
    or ``max_spp`` samples per pixel; ``spp`` of the result says how many were taken
    and ``stopped_by`` which limit ended it.  ``clock`` replaces time.perf_counter
    (tests).  The result is that of a render of its spp, to rounding.

    ``sampler="sobol"``: Owen-scrambled Sobol' points per pixel instead of independent
    numbers, in ``replicas`` (default 8) independent scrambles of spp // replicas
    samples each; standard errors from the replicas' spread (integrators/sampler.py).
    """
    check_settings(min_length, spp, seed, name="min_length")
    check_settings(max_length, spp, seed, name="max_length")
    if min_length > max_length:
        raise SceneError("min_length", f"minimum length {min_length} exceeds maximum {max_length}")
    heuristic = heuristic_code(mis, beta)
    R = check_sampler(sampler, replicas, spp)
    if R is not None:
        if seconds is not None or until is not None:
            raise SceneError("sampler", "--seconds and --until take the independent sampler (a "
                             "sobol render's error comes from its replicas, known at the end)")
        if classes:
            raise SceneError("sampler", "--classes takes the independent sampler")
        from ..kernels.rng import sobol_stream
        sd = compiled if compiled is not None else compile_scene(scene)
        runs = [render_bpt(scene, min_length, max_length, spp // R, seed, mis, beta, progress, sd,
                           independent, techniques, _stream=sobol_stream(r)) for r in range(R)]
        out = combine_replicas(runs)
        out.sampler, out.replicas = "sobol", R
        return out
    stop = None
    if seconds is not None or until is not None:
        if max_spp is not None:
            check_settings(min_length, max_spp, seed, name="min_length")
        stop = StoppingRule(seconds, until, max_spp, clock if clock is not None else time.perf_counter)
    sd = compiled if compiled is not None else compile_scene(scene)
    P = sd.cam_pixels
    start = time.perf_counter()
    enabled = technique_mask(max_length, techniques)
    sums = None
    if classes:
        from ..kernels.render import _threads
        from ..path_class import class_sums
        sums = class_sums(scene, min_length, max_length, P, 2 * _threads())
    (tech, splat, own, image_splat, cross), done = run_passes(
        sd, min_length, max_length, spp, seed, heuristic, beta, independent, progress,
        enabled=enabled, interruptible=interruptible, stop=stop, stream=_stream, classes=sums)
    took = time.perf_counter() - start
    if stop is None:
        interrupted, stopped_by = done < spp, "spp"
    else:
        interrupted, stopped_by = not stop.stopped_by, stop.stopped_by
    spp = done
    extra = dict(interrupted=True) if interrupted else {}
    if stop is not None:
        extra["stopped_by"] = stopped_by or "interrupted"
    out = []
    for k in range(min_length, max_length + 1):
        kk = k - min_length
        S = k + 2
        s = np.arange(S)
        t = k + 1 - s
        model = techniques_of_length(k)
        obstacle = np.where(enabled[k, :S], scene_obstacles(scene, k), NOT_ENABLED)
        samples = np.array([tq.sample_count(P) * spp for tq in model])
        est = np.zeros((4, S, P))   # unweighted, its stderr, weighted, its stderr
        for si in range(S):
            src = splat[:, kk, t[si]] if model[si].splats else tech[:, kk, si]
            est[0, si], est[1, si] = mean_and_stderr(src[0], src[1], samples[si])
            est[2, si], est[3, si] = mean_and_stderr(src[2], src[3], samples[si])
        image, image_err = combined_image(own[0, kk], own[1, kk], image_splat[0, kk],
                                          image_splat[1, kk], cross[:, kk], spp, P)
        out.append(TechniqueImages(
            scene=scene.name, length=k, spp=spp, seed=seed, s=s, t=t,
            unweighted=est[0], unweighted_stderr=est[1], weighted=est[2], weighted_stderr=est[3],
            image=image, image_stderr=image_err, can_sample=obstacle == CAN_SAMPLE, obstacle=obstacle,
            samples=samples, mis=mis, beta=float(beta), seconds=took, extra=dict(extra),
            classes=None if sums is None else sums.result(scene, k, spp, samples, enabled[k, :S])))
    Kn = max_length - min_length + 1
    image, image_err = combined_image(own[0, Kn], own[1, Kn], image_splat[0, Kn], image_splat[1, Kn],
                                      cross[:, Kn], spp, P)
    return BPTImages(lengths=out, image=image, image_stderr=image_err, seconds=took,
                     independent=independent, spp=spp, interrupted=interrupted,
                     stopped_by=stopped_by or "interrupted")


def compare_reuse(scene: Scene, min_length: int, max_length: int, spp: int = 64, seed: int = 0,
                  mis: str = "balance", beta: float = 2.0, progress: bool = False) -> dict:
    """Sub-path reuse against independently sampled techniques, same spp and seed.

    Returns, for "reuse" and "independent": seconds, the mean pixel value of the full
    image, the mean per-pixel variance of one sample, and the efficiency
    1 / (variance per sample × seconds per sample).  Both estimators are unbiased;
    the course's point is that reuse buys speed (one pair of sub-paths serves every
    technique), not robustness (MIS does that).
    """
    sd = compile_scene(scene)
    render_bpt(scene, min_length, max_length, 1, seed, mis, beta, compiled=sd)  # compile, warm caches
    out = {}
    for name, independent in (("reuse", False), ("independent", True)):
        r = render_bpt(scene, min_length, max_length, spp, seed, mis, beta, progress, sd, independent)
        var = float(np.mean(r.image_stderr ** 2) * spp)
        out[name] = dict(seconds=r.seconds, mean=float(r.image.mean()), variance=var,
                         efficiency=(1.0 / (var * r.seconds / spp)) if var > 0 else float("inf"),
                         result=r)
    return out
