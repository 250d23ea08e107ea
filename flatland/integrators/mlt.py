"""Metropolis light transport in primary sample space (PSSMLT), over the BPT estimator.

:func:`render_mlt` renders the paths of one length k with independent Markov chains
(the kernels and the mathematics are in ``flatland/kernels/mlt.py``):

* ``multiplexed=False`` — Kelemen et al. 2002: a state is the random numbers of one
  camera and one light sub-path, the target the sum over every technique s of its
  MIS-weighted BPT estimate (sub-path reuse);
* ``multiplexed=True`` — Hachisuka et al. 2014: the technique s is part of the state
  (one more primary number), the target that technique's MIS-weighted estimate from
  sub-paths of exactly s light and t = k + 1 − s camera vertices; the chain moves
  between techniques, and ``technique_share`` says how long it stayed in each.

Normalisation and errors.  Each chain draws its own bootstrap of ``bootstrap``
independent primary points: their mean contribution b̂ normalises the chain, and the
chain starts from one of them chosen in proportion to its contribution, which makes
each chain's image unbiased (no start-up bias).  The chains share nothing (each has
its streams from (seed, chain)), so their images are independent, identically
distributed estimates, and the standard error of their mean is the spread of the C
chain images over √C.  C = 16 (the default) gives the standard error to ±18 %
(relative error of a sample standard deviation ≈ 1/√(2(C − 1))): a 4σ test then holds
with a margin of no less than 3.3 true σ, and Student's t with 15 degrees of freedom
puts P(|t| > 4) at 0.1 %.  Fewer than 2 chains give no standard error and are refused.
The chains run on ``numba.get_num_threads()`` threads; each writes only its own row,
so the result does not depend on the thread count.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import SceneError
from ..scene import Scene, compile_scene
from .bpt import heuristic_code

DEFAULT_CHAINS = 16
DEFAULT_LARGE_STEP = 0.3
MAX_LENGTH = 32


@dataclass
class MLTImage:
    """The result of :func:`render_mlt` (pixel values in the units of BPT's images).

    ``image``/``stderr`` [P]: mean over chains and its standard error; ``chain_images``
    [C, P]; ``acceptance``: the accepted fraction of all proposals (``acceptance_large``,
    ``acceptance_small``: of the large and the small steps); ``technique_share`` [k+2]:
    the fraction of steps spent in each technique s (multiplexed form, else None);
    ``normalization`` [C]: each chain's bootstrap estimate b̂ of Σ_j I_j; ``found_path``:
    whether any chain's bootstrap found a path (if not, the image is zero and
    ``warning`` says why); ``trace``: the first proposals of chain 0
    (``kernels/mlt.py``, ``_record``).
    """

    scene_name: str
    length: int
    multiplexed: bool
    image: np.ndarray
    stderr: np.ndarray
    chain_images: np.ndarray
    acceptance: float
    acceptance_large: float
    acceptance_small: float
    technique_share: np.ndarray | None
    normalization: np.ndarray
    found_path: bool
    mutations: int
    bootstrap: int
    large_step: float
    seed: int
    seconds: float
    lost: int
    warning: str = ""
    trace: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def chains(self) -> int:
        return self.chain_images.shape[0]


def _whole(name, value, lo, hi, what):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise SceneError(name, f"{what} must be a whole number in {lo} … {hi}, got {value!r}")


def check_mlt_settings(length, mutations, chains, large_step, seed, bootstrap):
    """Raise :class:`SceneError` naming the parameter unless every setting is valid."""
    _whole("length", length, 1, MAX_LENGTH, "path length")
    _whole("mutations", mutations, 1, 10**12, "mutations per chain")
    _whole("chains", chains, 2, 4096, "the number of chains (≥ 2 for a standard error)")
    if isinstance(large_step, bool) or not isinstance(large_step, (int, float, np.floating)) \
            or not 0.0 <= float(large_step) <= 1.0:
        raise SceneError("large-step", f"the large-step probability must be a number in [0, 1], got {large_step!r}")
    _whole("seed", seed, 0, 2**40 - 1, "seed")
    _whole("bootstrap", bootstrap, 1, 10**12, "bootstrap points per chain")


def default_bootstrap(mutations: int) -> int:
    """Bootstrap points per chain: a tenth of the mutations, at least 10 000."""
    return max(10_000, mutations // 10)


def render_mlt(scene: Scene, length: int, mutations: int, chains: int = DEFAULT_CHAINS,
               large_step: float = DEFAULT_LARGE_STEP, seed: int = 0, bootstrap: int | None = None,
               multiplexed: bool = False, mis: str = "balance", beta: float = 2.0,
               start: str = "resampled", trace: int = 0, compiled=None) -> MLTImage:
    """Primary-sample-space MLT of the paths of length ``length`` (module docstring).

    ``mutations``: steps per chain; ``chains``: independent chains (≥ 2);
    ``large_step``: probability of a large step; ``bootstrap``: independent points per
    chain for the normalisation and the start (default :func:`default_bootstrap`);
    ``start``: "resampled" (unbiased) or "first" (the first bootstrap point that found
    a path, with start-up bias: for figures only); ``trace``: record chain 0's first
    ``trace`` proposals.  Returns an :class:`MLTImage`.
    """
    from ..kernels.mlt import (NST, ST_ACCEPT, ST_B, ST_LARGE, ST_LARGE_ACCEPT, ST_LOST,
                               START_FIRST, START_RESAMPLED, primary_dimension, run_chain)
    from ..kernels.render import _executor, _threads
    bootstrap = default_bootstrap(mutations) if bootstrap is None and isinstance(mutations, int) \
        else bootstrap
    check_mlt_settings(length, mutations, chains, large_step, seed, bootstrap)
    starts = {"resampled": START_RESAMPLED, "first": START_FIRST}
    if start not in starts:
        raise SceneError("start", f"unknown start {start!r}; expected one of {', '.join(starts)}")
    _whole("trace", trace, 0, 10**7, "the number of traced proposals")
    heuristic = heuristic_code(mis, beta)
    sd = compiled if compiled is not None else compile_scene(scene)
    k = int(length)
    P = int(sd.cam_pixels)
    D = primary_dimension(sd, k)
    enabled = np.ones(k + 2, dtype=np.bool_)
    images = np.zeros((chains, P))
    stats = np.zeros((chains, NST))
    steps = np.zeros((chains, k + 2), dtype=np.int64)
    kv = k + 1
    traces = [np.zeros((trace if c == 0 else 0, 6 + 4 * kv)) for c in range(chains)]
    begin = time.perf_counter()

    def one(c):
        run_chain(sd, k, bool(multiplexed), heuristic, float(beta), enabled, int(bootstrap),
                  int(mutations), float(large_step), int(seed), int(c), starts[start], int(D),
                  images[c], stats[c], steps[c], traces[c])

    n = max(1, min(_threads(), chains))
    if n == 1:
        for c in range(chains):
            one(c)
    else:
        for f in [_executor(n).submit(one, c) for c in range(chains)]:
            f.result()
    seconds = time.perf_counter() - begin
    found = stats[:, ST_B] > 0
    warning = ""
    if not found.all():
        where = "no chain's" if not found.any() else f"{int((~found).sum())} of {chains} chains'"
        warning = (f"{where} bootstrap ({bootstrap} independent points each) found a path of "
                   f"length {k} with a nonzero contribution: "
                   + ("the image is zero — no technique of this length samples the scene's "
                      "paths, or they are too rare to find" if not found.any() else
                      "those chains give a zero image; more bootstrap points would help"))
    image = images.mean(axis=0)
    stderr = images.std(axis=0, ddof=1) / math.sqrt(chains)
    total = chains * mutations
    large = stats[:, ST_LARGE].sum()
    acc = stats[:, ST_ACCEPT].sum()
    acc_large = stats[:, ST_LARGE_ACCEPT].sum()
    share = None
    if multiplexed:
        s_total = steps.sum()
        share = steps.sum(axis=0) / s_total if s_total > 0 else np.zeros(k + 2)
    ran = found.sum() * mutations
    return MLTImage(
        scene_name=getattr(scene, "name", ""), length=k, multiplexed=bool(multiplexed),
        image=image, stderr=stderr, chain_images=images,
        acceptance=float(acc / ran) if ran else 0.0,
        acceptance_large=float(acc_large / large) if large else 0.0,
        acceptance_small=float((acc - acc_large) / (ran - large)) if ran > large else 0.0,
        technique_share=share, normalization=stats[:, ST_B].copy(), found_path=bool(found.any()),
        mutations=int(mutations), bootstrap=int(bootstrap), large_step=float(large_step),
        seed=int(seed), seconds=seconds, lost=int(stats[:, ST_LOST].sum()), warning=warning,
        trace=traces[0] if trace else None,
        extra={"total_mutations": total, "chains_without_path": int((~found).sum())})
