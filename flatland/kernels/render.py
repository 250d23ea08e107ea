"""The parallel driver: every technique of every length in [kmin, kmax], one pass.

Work is cut into ``n_chunks`` fixed chunks of pixels (pixel j belongs to chunk
j mod n_chunks).  Each sample draws its own random stream from (seed, pixel, sample
index), each chunk writes only its own pixels and its own splat buffer, and the
splat buffers are summed afterwards in chunk order: the result is the same bit for
bit whatever the number of threads, and whichever thread renders which chunk.

A *unit* is one pixel sample (pixel j, index i).  Two ways of sampling:

* reuse (bidirectional path tracing as usually implemented): the unit traces one
  camera sub-path through j and one light sub-path, and every technique (k, s) is
  evaluated on that pair;
* independent: every technique (k, s) of the unit traces its own camera sub-path
  of t vertices and light sub-path of s vertices, from its own random stream.

Either way technique (k, s) gets one sample per unit: those with t ≥ 2 (and s = 0)
estimate pixel j from the spp units of pixel j; light tracing (t = 1) and t = 0
land anywhere, so each pixel gets its estimate from all P·spp units.

Accumulated (sums and sums of squares, for means and standard errors): each
technique's unweighted and MIS-weighted estimate, and the combined image of each
length and of all lengths together.  The combined value of pixel j is
I_j = (1/spp) Σ_{units of j} A + (1/(P spp)) Σ_{all units} B_j, where A is the unit's
weighted sum over techniques with t ≥ 2 and B_j what its t ≤ 1 techniques splat
into j.  A unit's A and B_j are correlated when it splats into its own pixel, so
the sums Σ A·B_j and Σ B_j over the units of pixel j are kept as well, for the
sample covariance (see render.py).

Threads.  :func:`render_pass` runs :func:`render_chunks`, compiled ``nogil``, on
``numba.get_num_threads()`` Python threads at once; each takes the next chunk from a
shared atomic counter until none is left (dynamic scheduling: a thread slowed down
by other work on the machine simply renders fewer chunks).  No ``parallel=True``:
numba's parfor machinery compiled the kernel twice as slowly and would schedule the
chunks statically.  A pixel's sums are kept in small per-thread arrays while its
samples run and added to the shared images once per pixel, so two threads working
on neighbouring pixels do not write to one cache line sample after sample.  The
kernel passes the scene down by reference and its work arrays as borrowed views
(kernels/nrt.py): no reference counting, no copying of the SceneData per call.
"""

import math
import threading
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from .mis import mis_buffers, mis_weight
from .nrt import borrow, hold, scene_ref
from .rng import seed_stream
from .subpath import camera_subpath, light_subpath, subpath_buffers
from .technique import splats
from .techniques import technique_contribution


@intrinsic
def _take(typingctx, counter):
    """Atomically ``counter[0] += 1``; returns the old value (an int64 array of one)."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None

    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        return builder.atomic_rmw("add", ary.data, ir.Constant(ir.IntType(64), 1), "monotonic")
    return types.int64(counter), codegen


@numba.njit(cache=True, inline="always")
def _add_splat(pix_list, val_list, n, pix, val):
    """Add val to the entry for pix in a short (pixel, value) list; returns its length."""
    for q in range(n):
        if pix_list[q] == pix:
            val_list[q] += val
            return n
    pix_list[n] = pix
    val_list[n] = val
    return n + 1


@numba.njit(cache=True, nogil=True)
def render_chunks(sd, kmin, kmax, spp, sample_offset, seed, heuristic, beta, independent,
                  enabled, counter, tech, splat, own, image_splat, cross, n_bad):
    """Render chunks c = _take(counter) … until c ≥ n_chunks (see :func:`render_pass`)."""
    P = sd.cam_pixels
    n_chunks = splat.shape[0]
    K = kmax + 1
    S = kmax + 2
    maxv = kmax + 1
    sdr = scene_ref(sd)
    sub_owned = subpath_buffers(maxv)
    mis_owned = mis_buffers(S)
    Lf, Li, Cf, Ci, lf, li, no_lf, no_li = borrow(sub_owned)
    pf, pr, dl, logp, valid = borrow(mis_owned)
    en = borrow(enabled)
    state_owned = np.zeros(1, dtype=np.uint64)
    state = borrow(state_owned)
    # a pixel's sums: techniques [4, K, S], own [2, K+1], cross [2, K+1]; a unit's A
    acc_t = np.zeros((4, K, S))
    acc_o = np.zeros((2, K + 1))
    acc_x = np.zeros((2, K + 1))
    A = np.zeros(K + 1)
    lists_owned = (np.zeros(2 * K, dtype=np.int64), np.zeros(2 * K),
                   np.zeros(2, dtype=np.int64), np.zeros(2))
    spl_pix, spl_val, len_pix, len_val = borrow(lists_owned)
    while True:
        c = _take(counter)
        if c >= n_chunks:
            break
        for j in range(c, P, n_chunks):
            acc_t[:] = 0.0
            acc_o[:] = 0.0
            acc_x[:] = 0.0
            for i in range(spp):
                unit = sample_offset + i
                nC = 0
                nL = 0
                if not independent:
                    seed_stream(state, seed, j, unit)
                    nC = camera_subpath(sdr, j, state, maxv, Cf, Ci, no_lf, no_li)
                    nL = light_subpath(sdr, state, maxv, Lf, Li, lf, li)
                A[:] = 0.0
                n_spl = 0
                for k in range(kmin, kmax + 1):
                    n_len = 0
                    for s in range(k + 2):
                        if not en[k, s]:
                            continue
                        t = k + 1 - s
                        if independent:
                            # this technique's own sub-paths: t camera and s light vertices
                            seed_stream(state, seed, j + P * (1 + k * S + s), unit)
                            nC = camera_subpath(sdr, j, state, max(t, 1), Cf, Ci, no_lf, no_li)
                            nL = light_subpath(sdr, state, max(s, 1), Lf, Li, lf, li) if s > 0 else 0
                        v, pix = technique_contribution(sdr, k, s, Lf, Li, nL, Cf, Ci, nC, lf, li, j)
                        if v == 0.0:
                            continue
                        if not math.isfinite(v) or pix < 0:
                            n_bad[c] += 1
                            continue
                        w = mis_weight(sdr, heuristic, beta, k, s, Lf, Li, Cf, Ci, lf, en[k],
                                       pf, pr, dl, logp, valid)
                        wv = w * v
                        if not math.isfinite(wv):
                            n_bad[c] += 1
                            continue
                        if splats(k, s):
                            splat[c, 0, k, t, pix] += v
                            splat[c, 1, k, t, pix] += v * v
                            splat[c, 2, k, t, pix] += wv
                            splat[c, 3, k, t, pix] += wv * wv
                            n_len = _add_splat(len_pix, len_val, n_len, pix, wv)
                            n_spl = _add_splat(spl_pix, spl_val, n_spl, pix, wv)
                        else:
                            acc_t[0, k, s] += v
                            acc_t[1, k, s] += v * v
                            acc_t[2, k, s] += wv
                            acc_t[3, k, s] += wv * wv
                            A[k] += wv
                    # the combined image of length k
                    acc_o[0, k] += A[k]
                    acc_o[1, k] += A[k] * A[k]
                    A[K] += A[k]
                    for q in range(n_len):
                        image_splat[c, 0, k, len_pix[q]] += len_val[q]
                        image_splat[c, 1, k, len_pix[q]] += len_val[q] * len_val[q]
                        if len_pix[q] == j:
                            acc_x[0, k] += A[k] * len_val[q]
                            acc_x[1, k] += len_val[q]
                # the combined image of all lengths
                acc_o[0, K] += A[K]
                acc_o[1, K] += A[K] * A[K]
                for q in range(n_spl):
                    image_splat[c, 0, K, spl_pix[q]] += spl_val[q]
                    image_splat[c, 1, K, spl_pix[q]] += spl_val[q] * spl_val[q]
                    if spl_pix[q] == j:
                        acc_x[0, K] += A[K] * spl_val[q]
                        acc_x[1, K] += spl_val[q]
            # pixel j is this chunk's alone: its sums go to the shared images once
            for a in range(4):
                for k in range(K):
                    for s in range(S):
                        tech[a, k, s, j] += acc_t[a, k, s]
            for a in range(2):
                for k in range(K + 1):
                    own[a, k, j] += acc_o[a, k]
                    cross[a, k, j] += acc_x[a, k]
    hold(sub_owned)
    hold(mis_owned)
    hold(lists_owned)
    hold(state_owned)


_pool = None
_pool_lock = threading.Lock()


def _threads() -> int:
    """numba's thread count (numba.set_num_threads), without starting numba's own pool
    when nobody has set it."""
    from numba.np.ufunc import parallel
    if getattr(parallel, "_is_initialized", True):
        return numba.get_num_threads()
    return numba.config.NUMBA_NUM_THREADS


def _executor(n: int) -> ThreadPoolExecutor:
    global _pool
    with _pool_lock:
        if _pool is None or _pool._max_workers < n:
            _pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="flatland")
        return _pool


def render_pass(sd, kmin, kmax, spp, sample_offset, seed, n_chunks, heuristic, beta, independent,
                enabled):
    """Sums over samples sample_offset … sample_offset + spp − 1 of every pixel.

    ``enabled[k, s]`` selects the techniques to run (all, for bidirectional path
    tracing; s ≤ 1 for a path tracer with next-event estimation); MIS weights are
    computed over the enabled techniques only.  Runs on ``numba.get_num_threads()``
    threads (see the module docstring); the result does not depend on their number.

    Returns a tuple of arrays (K = kmax + 1, S = kmax + 2, P pixels, C chunks):
      tech [4, K, S, P]     per-pixel techniques (t ≥ 2, s = 0): Σ unweighted, Σ its
                            square, Σ weighted, Σ its square, indexed [., k, s, j]
      splat [C, 4, K, 2, P] the same for t = 1 (index 1) and t = 0 (index 0)
      own [2, K+1, P]       Σ A and Σ A² per length (index kmax+1: all lengths)
      image_splat [C, 2, K+1, P]  Σ B_j and Σ B_j²
      cross [2, K+1, P]     over the units of pixel j: Σ A·B_j and Σ B_j (B_j: what the
                            unit splats into its own pixel)
      n_bad [C]             non-finite estimates (there must be none)
    """
    P = int(sd.cam_pixels)
    n_chunks = int(n_chunks)
    K = int(kmax) + 1
    S = int(kmax) + 2
    tech = np.zeros((4, K, S, P))
    splat = np.zeros((n_chunks, 4, K, 2, P))
    own = np.zeros((2, K + 1, P))
    image_splat = np.zeros((n_chunks, 2, K + 1, P))
    cross = np.zeros((2, K + 1, P))
    n_bad = np.zeros(n_chunks, dtype=np.int64)
    counter = np.zeros(1, dtype=np.int64)
    # fixed argument types: one compiled signature whatever the caller passes
    args = (sd, int(kmin), int(kmax), int(spp), int(sample_offset), int(seed), int(heuristic),
            float(beta), bool(independent), np.ascontiguousarray(enabled, dtype=np.bool_),
            counter, tech, splat, own, image_splat, cross, n_bad)
    n = max(1, min(_threads(), n_chunks))
    if n == 1:
        render_chunks(*args)
    else:
        futures = [_executor(n - 1).submit(render_chunks, *args) for _ in range(n - 1)]
        render_chunks(*args)
        for f in futures:
            f.result()
    return tech, splat, own, image_splat, cross, n_bad
