"""Random streams: where the kernels' uniform numbers come from.

Every sampling routine (light, camera, BSDF, and through them the sub-path walks
of ``subpath.py``) takes a ``state`` and draws from it with :func:`uniform`.  Two
kinds of stream stand behind that one call, told apart by the state's *type*:

* **SplitMix64** (Steele, Lea & Flood 2014), a ``uint64`` array of length 1: a
  counter-based stream, one per (seed, task, sample).  Every Monte Carlo sample
  owns its stream, seeded from the render seed and the sample's coordinates (pixel,
  sample index, ...), never from a shared generator, which makes an image a function
  of (scene, settings, seed) alone, bit for bit, whatever the number of threads.
  SplitMix64 is a 64-bit Weyl sequence passed through a bijective mixing function;
  it passes BigCrush.
* **a primary-sample vector**, a ``float64`` array ``[cursor, u_0, u_1, …]``: the
  walk reads u_0, u_1, … in order, so the same vector replays the same sub-path,
  and a changed vector (a mutation of primary-sample-space Metropolis, ``mlt.py``)
  gives the sub-path those numbers make.  The cursor ``state[0]`` counts the numbers
  read; :func:`rewind` sets it back to 0.  Reading past the end returns 0.5 and
  leaves the cursor beyond the end, which :func:`exhausted` reports: the caller must
  then discard the sample (the MLT kernel counts it as lost; the vectors are sized so
  that this takes many rejections in a glossy lobe's sampler in a row).

The dispatch is at compile time: :func:`uniform` is a ``numba.extending.overload``
on the state's type, so numba compiles each walk once per stream type and the
SplitMix64 path has no branch on the kind of stream — its code, speed and results
are those of a plain SplitMix64 call.  A new kind of stream (a low-discrepancy
sequence, say) is a new array type (dtype, ndim) with its own case in the overload
and its own seeding function; nothing in the walks changes.  The render driver's
``sobol`` sampler is one: a ``uint64`` array of shape [1, 7] (kernels/sobol.py), seeded
by :func:`seed_sample` and moved to the light sub-path's dimensions by
:func:`begin_light`, both of which are plain SplitMix64 (``seed_stream``, nothing) for
the default stream.

A light sub-path and a camera sub-path draw from two *separate* streams (two
vectors, or two rows of one ``[rows, 1 + n]`` array): technique (s, t) reads the
first numbers of each, so a mutation of the light sub-vector leaves the camera
sub-path alone, and a technique with a short light sub-path reads only a prefix
of its vector.  (The BPT driver passes one SplitMix64 state to both walks in turn,
as it always did.)
"""

import numba
import numpy as np
from numba import types
from numba.extending import overload

from .sobol import DIMENSIONS, SOBOL_V, owen_sobol

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0  # 2^-53


@numba.njit(cache=True)
def mix64(z):
    """SplitMix64's finaliser: a bijection of uint64 with good avalanche."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@numba.njit(cache=True)
def seed_stream(state, seed, a, b):
    """Start the SplitMix64 stream for coordinates (a, b) of the render with this seed."""
    h = mix64(np.uint64(seed) + _GOLDEN)
    h = mix64(h ^ (np.uint64(a) + _GOLDEN))
    h = mix64(h ^ (np.uint64(b) + _GOLDEN))
    state[0] = h


@numba.njit(cache=True)
def splitmix_uniform(state):
    """Next uniform number in [0, 1) of a SplitMix64 state, 53 random bits."""
    state[0] = state[0] + _GOLDEN
    return float(mix64(state[0]) >> _S11) * _INV53


@numba.njit(cache=True)
def primary_uniform(ps):
    """Next number of a primary-sample vector ``[cursor, u_0, …]`` (0.5 past its end)."""
    i = int(ps[0])
    ps[0] = i + 1
    if i + 1 < ps.shape[0]:
        return ps[i + 1]
    return 0.5


def uniform(state):
    """Next uniform number in [0, 1) from a stream (see the module docstring).

    In Python this dispatches on the array's dtype; in numba, at compile time.
    """
    if state.dtype == np.uint64:
        return sobol_uniform(state) if state.ndim == 2 else splitmix_uniform(state)
    return primary_uniform(state)


def _stream_kind(state):
    if isinstance(state, types.Array) and state.ndim == 1:
        if state.dtype == types.uint64:
            return "splitmix"
        if state.dtype == types.float64:
            return "primary"
    if isinstance(state, types.Array) and state.ndim == 2 and state.dtype == types.uint64:
        return "sobol"
    return None


# ---- the Owen-scrambled Sobol' stream of the render driver's ``sobol`` sampler ----
# A uint64 [1, SOBOL_WORDS] state: SplitMix64 state, sample index, the pixel's index
# scramble, the next dimension, the dimension it stops at, the pixel's coordinate
# scramble, the replica.  Dimensions 0 … CAMERA_DIMS − 1 go to the camera sub-path,
# CAMERA_DIMS … DIMENSIONS − 1 to the light sub-path (``begin_light``); the numbers a
# sub-path draws beyond its dimensions are SplitMix64 (kernels/sobol.py).
SOBOL_WORDS = 7
S_MIX, S_INDEX, S_SCRAMBLE, S_DIM, S_END, S_DIM_SCRAMBLE, S_REPLICA = range(7)
CAMERA_DIMS = DIMENSIONS // 2
_MASK32 = np.uint64(0xFFFFFFFF)


def sobol_stream(replica: int) -> np.ndarray:
    """A prototype ``sobol`` state for one replica (independent scrambles per replica)."""
    st = np.zeros((1, SOBOL_WORDS), dtype=np.uint64)
    st[0, S_REPLICA] = np.uint64(replica)
    return st


@numba.njit(cache=True)
def sobol_uniform(st):
    """Next number of a ``sobol`` state: its pixel's scrambled Sobol' coordinate while
    dimensions last, then SplitMix64."""
    d = st[0, S_DIM]
    if d < st[0, S_END]:
        st[0, S_DIM] = d + np.uint64(1)
        return owen_sobol(SOBOL_V, st[0, S_INDEX], int(d), st[0, S_SCRAMBLE],
                          mix64(st[0, S_DIM_SCRAMBLE] ^ (d + _GOLDEN)) & _MASK32)
    st[0, S_MIX] = st[0, S_MIX] + _GOLDEN
    return float(mix64(st[0, S_MIX]) >> _S11) * _INV53


@numba.njit(cache=True)
def seed_sobol(st, seed, a, b):
    """Sample b of pixel (task) a: Sobol' point b of the sequence scrambled for (seed,
    replica, a); its SplitMix64 tail seeded as :func:`seed_stream` seeds."""
    h = mix64(np.uint64(seed) + _GOLDEN)
    ha = mix64(h ^ (np.uint64(a) + _GOLDEN))
    st[0, S_MIX] = mix64(ha ^ (np.uint64(b) + _GOLDEN))
    hr = mix64(ha ^ mix64(st[0, S_REPLICA] + np.uint64(0x632BE59BD9B4E019)))
    st[0, S_INDEX] = np.uint64(b)
    st[0, S_SCRAMBLE] = hr & _MASK32
    st[0, S_DIM_SCRAMBLE] = mix64(hr + _GOLDEN)
    st[0, S_DIM] = 0
    st[0, S_END] = CAMERA_DIMS


def seed_sample(state, seed, a, b):
    """Start the stream of sample b of task a (a pixel) whatever its kind: SplitMix64
    (:func:`seed_stream`) or ``sobol`` (:func:`seed_sobol`)."""
    if state.ndim == 2:
        return seed_sobol(state, seed, a, b)
    return seed_stream(state, seed, a, b)


@overload(seed_sample, jit_options={"cache": True})
def _seed_sample_overload(state, seed, a, b):
    kind = _stream_kind(state)
    if kind == "splitmix":
        return lambda state, seed, a, b: seed_stream(state, seed, a, b)
    if kind == "sobol":
        return lambda state, seed, a, b: seed_sobol(state, seed, a, b)
    return None


def begin_light(state):
    """The light sub-path starts: a ``sobol`` stream moves to the light's dimensions
    (nothing for SplitMix64, whose numbers simply continue)."""
    if state.ndim == 2:
        state[0, S_DIM] = CAMERA_DIMS
        state[0, S_END] = DIMENSIONS


@overload(begin_light, jit_options={"cache": True})
def _begin_light_overload(state):
    kind = _stream_kind(state)
    if kind == "splitmix":
        return lambda state: None

    if kind == "sobol":
        def impl(state):
            state[0, S_DIM] = CAMERA_DIMS
            state[0, S_END] = DIMENSIONS
        return impl
    return None


@overload(uniform, jit_options={"cache": True})
def _uniform_overload(state):
    kind = _stream_kind(state)
    if kind == "splitmix":
        return lambda state: splitmix_uniform(state)
    if kind == "primary":
        return lambda state: primary_uniform(state)
    if kind == "sobol":
        return lambda state: sobol_uniform(state)
    return None


@numba.njit(cache=True)
def rewind(ps):
    """Start reading a primary-sample vector from u_0 again."""
    ps[0] = 0.0


@numba.njit(cache=True)
def exhausted(ps):
    """Whether a walk read past the end of the primary-sample vector ps."""
    return ps[0] > ps.shape[0] - 1


def primary_samples(u) -> np.ndarray:
    """A primary-sample stream holding the numbers u (rewound)."""
    u = np.asarray(u, dtype=np.float64).ravel()
    return np.concatenate([[0.0], u])
