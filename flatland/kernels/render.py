"""The parallel driver: every technique of every length in [kmin, kmax], one pass.

Work is cut into ``n_chunks`` fixed chunks of pixels (pixel j belongs to chunk
j mod n_chunks).  Each sample draws its own random stream from (seed, pixel, sample
index), each chunk writes only its own pixels, and what its light paths splat into
any pixel goes to a splat buffer of its own, which is added to the image's splat
sums in chunk order, chunk 0 first: the result is the same bit for bit whatever the
number of threads, and whichever thread renders which chunk.

A *unit* is one pixel sample (pixel j, index i).  Two ways of sampling:

* reuse (bidirectional path tracing as usually implemented): the unit traces one
  camera sub-path through j and one light sub-path, and every technique (k, s) is
  evaluated on that pair; each sub-path only as long as the enabled techniques need
  (:func:`subpath_lengths`: a path tracer traces no light sub-path beyond y_0);
* independent: every technique (k, s) of the unit traces its own camera sub-path
  of t vertices and light sub-path of s vertices, from its own random stream.

Either way technique (k, s) gets one sample per unit: those with t ≥ 2 (and s = 0)
estimate pixel j from the spp units of pixel j; light tracing (t = 1) and t = 0
land anywhere, so each pixel gets its estimate from all P·spp units.

Accumulated (sums and second central moments M2, for means and standard errors,
kernels/moments.py — never sums of squares, which cannot resolve σ below ~1e-8 of the
mean): each
technique's unweighted and MIS-weighted estimate, and the combined image of each
length and of all lengths together; lengths are indexed k − kmin.  The combined value of pixel j is
I_j = (1/spp) Σ_{units of j} A + (1/(P spp)) Σ_{all units} B_j, where A is the unit's
weighted sum over techniques with t ≥ 2 and B_j what its t ≤ 1 techniques splat
into j.  A unit's A and B_j are correlated when it splats into its own pixel, so
the co-moment Σ (A − Ā)(B_j − B̄_j) and Σ B_j over the units of pixel j are kept as well,
for the sample covariance (see integrators/bpt.py, ``combined_image``).

Zero contributions are skipped: a technique's accumulator (a pixel's, or a chunk's
splat buffer entry) keeps shifted data, Σx, Σ(x − k)² and the count of its non-zero
samples, k being the first of them, turned into M2 when its pixel or chunk is done
(kernels/moments.py).  The merge joins a chunk's moments to the image's (Chan's formula
for two batches); an image entry remembers how many units it holds (``last``) and takes
the zeros it is owed when its next chunk comes, and at the end of the pass
(:func:`render_pass`).

Splat buffers.  A chunk's splats can land in any pixel, so a buffer spans the whole
image, [4, lengths, 2, P] and [2, lengths + 1, P].  Only a small pool of them is
kept, two per thread: a thread takes a free buffer, then the next chunk; when the
chunk is done it publishes (chunk → buffer) and, holding a spin lock, adds every
published chunk that is next in chunk order to the sums and frees its buffer
(:func:`merge_published`).  Memory is O(threads · lengths · P) however many chunks
there are, and a buffer is cleared only where its chunk splatted (its list of touched
pixels).
Taking the buffer before the chunk keeps the pool from running dry: every chunk
taken and not yet published has a buffer and a thread working on it, so the chunk
that the merge waits for is always under way.  If a thread fails, it raises the
ABORT flag, so that no other thread waits for its chunk forever.

Path classes (opt-in, ``classes``).  With a class layout (flatland/path_class.py),
every estimate is also added to the slot of its path's class (kernels/path_class.py),
with the same bookkeeping as the lengths: per technique Σ v, Σ v², Σ wv, Σ (wv)²,
and for the combined image per class a unit's own-pixel part A_c, its splats B_c
and Σ A_c·B_c.  The sums live in pixel-major arrays, [P, classes, …], written by the
chunk that owns the pixel; the class splats go through the chunks' buffers like the
others.  Without a layout the argument is None, and every branch on ``cls_owned is
not None`` is removed when numba compiles for it (it prunes branches on an argument
that is None): a render without classes compiles none of the class code (some 1.5 s
of a first run), and is the same, bit for bit; a render with classes compiles its
own specialization of :func:`render_chunks` and :func:`merge_published`.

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
from numba.core import cgutils
from numba.extending import intrinsic

from .mis import mis_buffers, mis_weight
from .moments import batch_m2, fold_zeros, reciprocals, shifted_m2, welford_m2, zeros_m2
from .nrt import borrow, filled, hold, scene_ref
from .path_class import path_class
from .rng import begin_light, seed_sample
from .subpath import camera_subpath, light_subpath, subpath_buffers
from .technique import splats
from .techniques import technique_contribution

# the shared counters of a pass: next chunk to take, the merge lock, next chunk to merge,
# "stop": a thread failed, so the chunk the merge waits for may never come, and the
# units (pixel samples) of the chunks merged so far
NEXT_CHUNK, MERGE_LOCK, NEXT_MERGE, ABORT, MERGED_UNITS = 0, 1, 2, 3, 4


def _int64_array(ty):
    return isinstance(ty, types.Array) and ty.dtype == types.int64 and ty.ndim == 1


def _element(context, builder, aryty, ary, index):
    return cgutils.get_item_pointer(context, builder, aryty,
                                    context.make_array(aryty)(context, builder, ary), [index])


@intrinsic
def _fetch_add(typingctx, ary, index):
    """Atomically ``ary[index] += 1`` (int64); returns the old value."""
    if not _int64_array(ary):
        return None

    def codegen(context, builder, sig, args):
        ptr = _element(context, builder, sig.args[0], args[0], args[1])
        return builder.atomic_rmw("add", ptr, ir.Constant(ir.IntType(64), 1), "seq_cst")
    return types.int64(ary, types.intp), codegen


@intrinsic
def _compare_exchange(typingctx, ary, index, expected, new):
    """Atomically: if ``ary[index] == expected``, set it to ``new``; returns the old value."""
    if not _int64_array(ary):
        return None

    def codegen(context, builder, sig, args):
        ptr = _element(context, builder, sig.args[0], args[0], args[1])
        res = builder.cmpxchg(ptr, args[2], args[3], "seq_cst", "seq_cst")
        return builder.extract_value(res, 0)
    return types.int64(ary, types.intp, types.int64, types.int64), codegen


@intrinsic
def _load(typingctx, ary, index):
    """An atomic read of ``ary[index]`` (int64): sees every write made before the store."""
    if not _int64_array(ary):
        return None

    def codegen(context, builder, sig, args):
        ptr = _element(context, builder, sig.args[0], args[0], args[1])
        return builder.load_atomic(ptr, "seq_cst", 8)
    return types.int64(ary, types.intp), codegen


@intrinsic
def _store(typingctx, ary, index, value):
    """An atomic ``ary[index] = value`` (int64): publishes every write made before it."""
    if not _int64_array(ary):
        return None

    def codegen(context, builder, sig, args):
        ptr = _element(context, builder, sig.args[0], args[0], args[1])
        builder.store_atomic(args[2], ptr, "seq_cst", 8)
        return context.get_dummy_value()
    return types.none(ary, types.intp, types.int64), codegen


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


@numba.njit(cache=True, inline="always")
def chunk_units(c, n_chunks, n_pixels, spp):
    """Units (pixel samples) of chunk c: its pixels c, c + n_chunks, … times spp."""
    return ((n_pixels - 1 - c) // n_chunks + 1) * spp


@numba.njit(cache=True, inline="always")
def _add_to_class(cls, j, b, slot, s, t, pix, splat, v, wv, n_pixels, a_slot, a_val, n_a,
                  b_key, b_val, n_b):
    """Add one estimate to its path class's sums (see the module docstring); returns the
    lengths of the unit's lists of own-pixel parts A_c and splats B_c."""
    if splat:
        e = cls[8]   # the chunk buffer's class splats [B, P, classes, 2, 4]
        e[b, pix, slot, t, 0] += v
        e[b, pix, slot, t, 1] += v * v
        e[b, pix, slot, t, 2] += wv
        e[b, pix, slot, t, 3] += wv * wv
        return n_a, _add_splat(b_key, b_val, n_b, slot * n_pixels + pix, wv)
    e = cls[3]       # per-pixel techniques [P, classes, S, 4]
    e[j, slot, s, 0] += v
    e[j, slot, s, 1] += v * v
    e[j, slot, s, 2] += wv
    e[j, slot, s, 3] += wv * wv
    return _add_splat(a_slot, a_val, n_a, slot, wv), n_b


@numba.njit(cache=True, inline="always")
def _close_class_unit(cls, j, b, n_pixels, a_slot, a_val, n_a, b_key, b_val, n_b):
    """A unit's combined image per class: Σ A_c, Σ A_c² in pixel j, Σ B_c, Σ B_c² where
    it splatted, and Σ A_c·B_c, Σ B_c where that is pixel j."""
    own, cross, image = cls[4], cls[5], cls[9]
    for q in range(n_a):
        own[j, a_slot[q], 0] += a_val[q]
        own[j, a_slot[q], 1] += a_val[q] * a_val[q]
    for q in range(n_b):
        slot = b_key[q] // n_pixels
        pix = b_key[q] - slot * n_pixels
        bv = b_val[q]
        image[b, pix, slot, 0] += bv
        image[b, pix, slot, 1] += bv * bv
        if pix == j:
            a = 0.0
            for r in range(n_a):
                if a_slot[r] == slot:
                    a = a_val[r]
            cross[j, slot, 0] += a * bv
            cross[j, slot, 1] += bv


@numba.njit(cache=True, nogil=True)
def merge_published(sync, published, pool_free, pool_splat, pool_image, pool_pixels, pool_count,
                    pool_mark, pool_last_s, pool_last_i, pool_shift_s, pool_shift_i, splat,
                    image_splat, last_s, last_i, spp, cls):
    """Add every published chunk that is next in chunk order to the splat sums and
    moments (two batches joined: kernels/moments.py), and the path classes' splats.

    Holds the merge lock meanwhile; frees each merged chunk's buffer, cleared where
    the chunk splatted; ``cls``: the path classes' arrays, or None (see the module
    docstring).  A chunk published while another thread holds the lock is
    merged by whoever holds it next: its own thread calls this right after publishing.
    """
    while _compare_exchange(sync, MERGE_LOCK, 0, 1) != 0:
        if _load(sync, ABORT) != 0:
            return
    n = sync[NEXT_MERGE]
    Kn = splat.shape[1]
    P = pool_mark.shape[1]
    while n < published.shape[0]:
        b = _load(published, n)
        if b < 0:
            break
        ng = sync[MERGED_UNITS]
        uc = chunk_units(n, published.shape[0], P, spp)
        for q in range(pool_count[b]):
            pix = pool_pixels[b, q]
            for kk in range(Kn):
                for tt in range(2):
                    mc = pool_last_s[b, kk, tt, pix]
                    if mc == 0:
                        continue   # only zeros from this chunk: the image's entry owes them
                    n0 = last_s[kk, tt, pix]
                    for a in (0, 2):
                        sc = pool_splat[b, a, kk, tt, pix]
                        m2c = shifted_m2(sc, pool_splat[b, a + 1, kk, tt, pix],
                                         pool_shift_s[b, a // 2, kk, tt, pix], mc, uc)
                        sg = splat[a, kk, tt, pix]
                        splat[a + 1, kk, tt, pix] += zeros_m2(sg, n0, ng) + m2c + batch_m2(sg, ng, sc, uc)
                        splat[a, kk, tt, pix] += sc
                        pool_splat[b, a, kk, tt, pix] = 0.0
                        pool_splat[b, a + 1, kk, tt, pix] = 0.0
                    last_s[kk, tt, pix] = ng + uc
                    pool_last_s[b, kk, tt, pix] = 0
            for kk in range(Kn + 1):
                mc = pool_last_i[b, kk, pix]
                if mc == 0:
                    continue
                sc = pool_image[b, 0, kk, pix]
                m2c = shifted_m2(sc, pool_image[b, 1, kk, pix], pool_shift_i[b, kk, pix], mc, uc)
                sg = image_splat[0, kk, pix]
                image_splat[1, kk, pix] += zeros_m2(sg, last_i[kk, pix], ng) + m2c + batch_m2(sg, ng, sc, uc)
                image_splat[0, kk, pix] += sc
                pool_image[b, 0, kk, pix] = 0.0
                pool_image[b, 1, kk, pix] = 0.0
                last_i[kk, pix] = ng + uc
                pool_last_i[b, kk, pix] = 0
            if cls is not None:
                # the path classes' splats (see _add_to_class), element by element: an
                # array-valued assignment would compile numba's shape-mismatch message
                # formatting (some 4 s of a first run) for an error that cannot happen
                tech_c, tech_b, image_c, image_b = cls[6], cls[8], cls[7], cls[9]
                for slot in range(tech_c.shape[1]):
                    for tt in range(2):
                        for a in range(4):
                            tech_c[pix, slot, tt, a] += tech_b[b, pix, slot, tt, a]
                            tech_b[b, pix, slot, tt, a] = 0.0
                    for a in range(2):
                        image_c[pix, slot, a] += image_b[b, pix, slot, a]
                        image_b[b, pix, slot, a] = 0.0
            pool_mark[b, pix] = 0
        pool_count[b] = 0
        sync[MERGED_UNITS] = ng + uc
        _store(pool_free, b, 1)
        n += 1
    sync[NEXT_MERGE] = n
    _store(sync, MERGE_LOCK, 0)


@numba.njit(cache=True, inline="always")
def _take_buffer(pool_free, sync):
    """A free splat buffer, waiting for one if need be (see the module docstring);
    −1 if the pass is aborted meanwhile."""
    while True:
        for b in range(pool_free.shape[0]):
            if _compare_exchange(pool_free, b, 1, 0) == 1:
                return b
        if _load(sync, ABORT) != 0:
            return -1


@numba.njit(cache=True, inline="always")
def _touch(mark, pixels, n, pix):
    """Note that the chunk splatted into pix; returns the number of pixels noted."""
    if mark[pix] == 0:
        mark[pix] = 1
        pixels[n] = pix
        return n + 1
    return n


@numba.njit(cache=True)
def subpath_lengths(enabled, kmin, kmax):
    """(camera, light) sub-path vertices that the enabled techniques of lengths kmin … kmax
    use: t and s at most (at least 1 each: z_0 and y_0).  With every technique both are
    k_max + 1; a path tracer (s ≤ 1) traces only y_0, the light point of next-event
    estimation, and light tracing (t ≤ 1) only z_0.  A light sub-path is drawn after the
    camera sub-path from the same stream, so cutting the light sub-path leaves every
    number the camera sub-path and y_0 use as it was; cutting the camera sub-path shifts
    the light sub-path's numbers (another sample, as good)."""
    max_s, max_t = 1, 1
    for k in range(kmin, kmax + 1):
        for s in range(k + 2):
            if enabled[k, s]:
                max_s = max(max_s, s)
                max_t = max(max_t, k + 1 - s)
    return max_t, max_s


@numba.njit(cache=True, nogil=True)
def render_chunks(sd, kmin, kmax, spp, sample_offset, seed, heuristic, beta, independent,
                  enabled, stream, sync, published, pool_free, pool_splat, pool_image, pool_pixels,
                  pool_count, pool_mark, pool_last_s, pool_last_i, pool_shift_s, pool_shift_i,
                  tech, own, cross, splat, image_splat, last_s, last_i, n_bad, cls_owned):
    """Render chunks until none is left (see :func:`render_pass` and the module docstring).

    ``cls_owned``: the path-class layout and sums, None without classes (see
    :func:`pass_arguments` and the module docstring)."""
    P = sd.cam_pixels
    n_chunks = published.shape[0]
    Kn = kmax - kmin + 1   # lengths kmin … kmax at kk = k − kmin; kk = Kn: all of them
    S = kmax + 2
    maxv = kmax + 1
    sdr = scene_ref(sd)
    n_cam, n_light = subpath_lengths(enabled, kmin, kmax)
    sub_owned = subpath_buffers(maxv)
    mis_owned = mis_buffers(S)
    Lf, Li, Cf, Ci, lf, li, no_lf, no_li = borrow(sub_owned)
    pf, pr, dl, logp, valid = borrow(mis_owned)
    en = borrow(enabled)
    state_owned = stream.copy()   # the kind of random stream (kernels/rng.py)
    state = borrow(state_owned)
    # a pixel's sums and moments: techniques [4, Kn, S] (shifted data: Σv, Σ(v − k)²,
    # Σwv, Σ(wv − k')², with the shifts and the count of non-zero samples), own
    # [2, Kn+1], cross [2, Kn+1]; a unit's A
    f8, i8 = np.float64, np.int64
    acc_t = filled((4, Kn, S), 0.0, f8)
    shift_t = filled((2, Kn, S), 0.0, f8)
    held_t = filled((Kn, S), 0, i8)
    acc_o = filled((2, Kn + 1), 0.0, f8)
    acc_x = filled((2, Kn + 1), 0.0, f8)
    A = filled(Kn + 1, 0.0, f8)
    lists_owned = (filled(2 * Kn, 0, i8), filled(2 * Kn, 0.0, f8), filled(2, 0, i8),
                   filled(2, 0.0, f8))
    spl_pix, spl_val, len_pix, len_val = borrow(lists_owned)
    if cls_owned is not None:
        cls = borrow(cls_owned)
        cls_digit, cls_base, cls_off = cls[0], cls[1][0], cls[2]
        # a unit's own-pixel parts A_c and splats B_c per class slot (short lists)
        cls_lists_owned = (filled(Kn * S, 0, i8), filled(Kn * S, 0.0, f8),
                           filled(2 * Kn, 0, i8), filled(2 * Kn, 0.0, f8))
        ca_slot, ca_val, cb_key, cb_val = borrow(cls_lists_owned)
    while True:
        b = _take_buffer(pool_free, sync)
        if b < 0:
            break
        c = _fetch_add(sync, NEXT_CHUNK)
        if c >= n_chunks:
            _store(pool_free, b, 1)
            break
        sb = pool_splat[b]
        ib = pool_image[b]
        held_s = pool_last_s[b]
        held_i = pool_last_i[b]
        shift_s = pool_shift_s[b]
        shift_i = pool_shift_i[b]
        touched = pool_pixels[b]
        mark = pool_mark[b]
        n_touched = 0
        for j in range(c, P, n_chunks):
            acc_t[:] = 0.0
            held_t[:] = 0
            shift_t[:] = 0.0
            acc_o[:] = 0.0
            acc_x[:] = 0.0
            for i in range(spp):
                unit = sample_offset + i
                r_i, r_i1 = reciprocals(i)
                nC = 0
                nL = 0
                if not independent:
                    seed_sample(state, seed, j, unit)
                    nC = camera_subpath(sdr, j, state, n_cam, Cf, Ci, no_lf, no_li)
                    begin_light(state)
                    nL = light_subpath(sdr, state, n_light, Lf, Li, lf, li)
                A[:] = 0.0
                n_spl = 0
                n_ca = 0
                n_cb = 0
                for k in range(kmin, kmax + 1):
                    kk = k - kmin
                    n_len = 0
                    for s in range(k + 2):
                        if not en[k, s]:
                            continue
                        t = k + 1 - s
                        if independent:
                            # this technique's own sub-paths: t camera and s light vertices
                            seed_sample(state, seed, j + P * (1 + k * S + s), unit)
                            nC = camera_subpath(sdr, j, state, max(t, 1), Cf, Ci, no_lf, no_li)
                            begin_light(state)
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
                        if cls_owned is not None:
                            slot = cls_off[kk] + path_class(sdr, k, s, Li, Ci, cls_digit, cls_base)
                            n_ca, n_cb = _add_to_class(cls, j, b, slot, s, t, pix, splats(k, s),
                                                       v, wv, P, ca_slot, ca_val, n_ca,
                                                       cb_key, cb_val, n_cb)
                        if splats(k, s):
                            n_touched = _touch(mark, touched, n_touched, pix)
                            if held_s[kk, t, pix] == 0:
                                shift_s[0, kk, t, pix] = v
                                shift_s[1, kk, t, pix] = wv
                            held_s[kk, t, pix] += 1
                            d0 = v - shift_s[0, kk, t, pix]
                            d1 = wv - shift_s[1, kk, t, pix]
                            sb[0, kk, t, pix] += v
                            sb[1, kk, t, pix] += d0 * d0
                            sb[2, kk, t, pix] += wv
                            sb[3, kk, t, pix] += d1 * d1
                            n_len = _add_splat(len_pix, len_val, n_len, pix, wv)
                            n_spl = _add_splat(spl_pix, spl_val, n_spl, pix, wv)
                        else:
                            if held_t[kk, s] == 0:
                                shift_t[0, kk, s] = v
                                shift_t[1, kk, s] = wv
                            held_t[kk, s] += 1
                            d0 = v - shift_t[0, kk, s]
                            d1 = wv - shift_t[1, kk, s]
                            acc_t[0, kk, s] += v
                            acc_t[1, kk, s] += d0 * d0
                            acc_t[2, kk, s] += wv
                            acc_t[3, kk, s] += d1 * d1
                            A[kk] += wv
                    # the combined image of length k: its splats, then this pixel's A
                    b_own = 0.0
                    for q in range(n_len):
                        pix = len_pix[q]
                        _splat_shifted(ib, shift_i, held_i, kk, pix, len_val[q])
                        if pix == j:
                            b_own = len_val[q]
                    _own_and_cross(acc_o, acc_x, kk, r_i, r_i1, A[kk], b_own)
                    A[Kn] += A[kk]
                # the combined image of all lengths
                b_own = 0.0
                for q in range(n_spl):
                    pix = spl_pix[q]
                    _splat_shifted(ib, shift_i, held_i, Kn, pix, spl_val[q])
                    if pix == j:
                        b_own = spl_val[q]
                _own_and_cross(acc_o, acc_x, Kn, r_i, r_i1, A[Kn], b_own)
                if cls_owned is not None:
                    _close_class_unit(cls, j, b, P, ca_slot, ca_val, n_ca, cb_key, cb_val, n_cb)
            # pixel j is this chunk's alone: its sums and moments go to the shared images
            # once (the techniques' shifted data turned into M2 over all spp samples)
            for kk in range(Kn):
                for s in range(S):
                    for a in range(2):
                        acc_t[2 * a + 1, kk, s] = shifted_m2(acc_t[2 * a, kk, s], acc_t[2 * a + 1, kk, s],
                                                             shift_t[a, kk, s], held_t[kk, s], spp)
            for a in range(4):
                for kk in range(Kn):
                    for s in range(S):
                        tech[a, kk, s, j] += acc_t[a, kk, s]
            for a in range(2):
                for kk in range(Kn + 1):
                    own[a, kk, j] += acc_o[a, kk]
                    cross[a, kk, j] += acc_x[a, kk]
        pool_count[b] = n_touched
        _store(published, c, b)
        merge_published(sync, published, pool_free, pool_splat, pool_image, pool_pixels,
                        pool_count, pool_mark, pool_last_s, pool_last_i, pool_shift_s,
                        pool_shift_i, splat, image_splat, last_s, last_i, spp, cls_owned)
    hold(sub_owned)
    if cls_owned is not None:
        hold(cls_lists_owned)
        hold(cls_owned)
    hold(mis_owned)
    hold(lists_owned)
    hold(state_owned)


@numba.njit(cache=True, inline="always")
def _splat_shifted(ib, shift_i, held_i, kk, pix, x):
    """A unit's splat x into pixel pix of the combined image kk: shifted data (the
    chunk's Σx, Σ(x − k)², k and count; kernels/moments.py)."""
    if held_i[kk, pix] == 0:
        shift_i[kk, pix] = x
    held_i[kk, pix] += 1
    d = x - shift_i[kk, pix]
    ib[0, kk, pix] += x
    ib[1, kk, pix] += d * d


@numba.njit(cache=True, inline="always")
def _own_and_cross(acc_o, acc_x, kk, r_i, r_i1, a, b_own):
    """Unit i of the pixel, (r_i, r_i1) = reciprocals(i): A = a into Σ A and its M2,
    B_j = b_own into Σ B_j and the co-moment Σ (A − Ā)(B_j − B̄_j) (kernels/moments.py)."""
    acc_x[0, kk] += (a - acc_o[0, kk] * r_i) * (b_own - (acc_x[1, kk] + b_own) * r_i1)
    acc_o[1, kk] += welford_m2(acc_o[0, kk], r_i, r_i1, a)
    acc_o[0, kk] += a
    acc_x[1, kk] += b_own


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


def _render_or_abort(args, sync):
    """render_chunks(*args); if it fails, tell the other threads to stop waiting for it."""
    try:
        render_chunks(*args)
    except BaseException:
        sync[ABORT] = 1
        raise


def render_pass(sd, kmin, kmax, spp, sample_offset, seed, n_chunks, heuristic, beta, independent,
                enabled, stream=None, classes=None):
    """Sums over samples sample_offset … sample_offset + spp − 1 of every pixel.

    ``enabled[k, s]`` selects the techniques to run (all, for bidirectional path
    tracing; s ≤ 1 for a path tracer with next-event estimation); MIS weights are
    computed over the enabled techniques only.  Runs on ``numba.get_num_threads()``
    threads (see the module docstring); the result does not depend on their number.

    Returns a tuple of arrays (Kn = kmax − kmin + 1 lengths, indexed k − kmin;
    S = kmax + 2, P pixels, C chunks); M2 is a second central moment Σ (x − x̄)²
    (kernels/moments.py):
      tech [4, Kn, S, P]    per-pixel techniques (t ≥ 2, s = 0) over pixel j's spp units:
                            Σ unweighted, its M2, Σ weighted, its M2, indexed [., k − kmin, s, j]
      splat [4, Kn, 2, P]   the same for t = 1 (index 1) and t = 0 (index 0), over all P·spp units
      own [2, Kn+1, P]      Σ A and its M2 per length (index Kn: all lengths), over spp units
      image_splat [2, Kn+1, P]  Σ B_j and its M2, over P·spp units
      cross [2, Kn+1, P]    over the units of pixel j: the co-moment Σ (A − Ā)(B_j − B̄_j)
                            and Σ B_j (B_j: what the unit splats into its own pixel)
      n_bad [C]             non-finite estimates (there must be none)

    ``classes`` (a ``flatland.path_class.ClassSums``, optional) receives the pass's sums
    split by path class (see the module docstring) in the arrays its ``kernel_arrays``
    made; its ``commit`` adds them to the render's once the pass has finished.
    """
    n = max(1, min(_threads(), int(n_chunks)))
    args = pass_arguments(sd, kmin, kmax, spp, sample_offset, seed, n_chunks, heuristic, beta,
                          independent, enabled, n_buffers=2 * n, stream=stream, classes=classes)
    sync = args[11]
    if n == 1:
        render_chunks(*args)
    else:
        futures = [_executor(n - 1).submit(_render_or_abort, args, sync) for _ in range(n - 1)]
        try:
            _render_or_abort(args, sync)
        finally:
            for f in futures:
                f.exception()   # wait for every thread, then raise the first error
        for f in futures:
            f.result()
    if sync[NEXT_MERGE] != int(n_chunks):
        raise RuntimeError(f"internal error: {int(sync[NEXT_MERGE])} of {n_chunks} chunks merged")
    tech, own, cross, splat, image_splat, last_s, last_i, n_bad = args[-9:-1]
    # the zeros still owed: every pixel's splat moments span all P·spp units
    units = int(sd.cam_pixels) * int(spp)
    splat[1] = fold_zeros(splat[0], splat[1], last_s, units)
    splat[3] = fold_zeros(splat[2], splat[3], last_s, units)
    image_splat[1] = fold_zeros(image_splat[0], image_splat[1], last_i, units)
    return tech, splat, own, image_splat, cross, n_bad


def pass_arguments(sd, kmin, kmax, spp, sample_offset, seed, n_chunks, heuristic, beta,
                   independent, enabled, n_buffers, stream=None, classes=None):
    """The arguments of :func:`render_chunks` for one pass: the settings, the random
    stream's kind, the shared counters, a pool of min(n_buffers, n_chunks) splat buffers
    (sums, moments and the samples each holds), zeroed sums, and the path classes'
    layout, sums and buffers (``classes.kernel_arrays``; None without ``classes``)."""
    P = int(sd.cam_pixels)
    n_chunks = int(n_chunks)
    Kn = int(kmax) - int(kmin) + 1
    S = int(kmax) + 2
    B = max(1, min(int(n_buffers), n_chunks))   # any B ≥ 1 is free of deadlock (module doc)
    sync = np.zeros(5, dtype=np.int64)
    published = np.full(n_chunks, -1, dtype=np.int64)
    pool = (np.ones(B, dtype=np.int64), np.zeros((B, 4, Kn, 2, P)), np.zeros((B, 2, Kn + 1, P)),
            np.zeros((B, P), dtype=np.int64), np.zeros(B, dtype=np.int64),
            np.zeros((B, P), dtype=np.uint8), np.zeros((B, Kn, 2, P), dtype=np.int64),
            np.zeros((B, Kn + 1, P), dtype=np.int64), np.zeros((B, 2, Kn, 2, P)),
            np.zeros((B, Kn + 1, P)))
    sums = (np.zeros((4, Kn, S, P)), np.zeros((2, Kn + 1, P)), np.zeros((2, Kn + 1, P)),
            np.zeros((4, Kn, 2, P)), np.zeros((2, Kn + 1, P)), np.zeros((Kn, 2, P), dtype=np.int64),
            np.zeros((Kn + 1, P), dtype=np.int64), np.zeros(n_chunks, dtype=np.int64))
    cls = None if classes is None else classes.kernel_arrays(B)
    # fixed argument types: one compiled signature per kind of stream, with or without
    # path classes, whatever the caller passes
    return (sd, int(kmin), int(kmax), int(spp), int(sample_offset), int(seed), int(heuristic),
            float(beta), bool(independent), np.ascontiguousarray(enabled, dtype=np.bool_),
            np.zeros(1, dtype=np.uint64) if stream is None else stream, sync, published, *pool,
            *sums, cls)
