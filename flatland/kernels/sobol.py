"""Owen-scrambled Sobol' points, one randomized sequence per pixel (the ``sobol``
sampler of the render driver).

The Sobol' sequence (Sobol' 1967; direction numbers of Joe & Kuo 2008 for the first
dimensions) is a (t, s)-sequence in base 2: every prefix of 2^m points puts one
point in each of the 2^m intervals [k/2^m, (k+1)/2^m) of every dimension, and its
first two dimensions form a (0, m, 2)-net.  Nested uniform (Owen) scrambling, here by
Burley's hash-based permutation ("Practical hash-based Owen scrambling", JCGT 2020),
keeps that stratification and makes each point uniformly distributed on [0, 1)^D, so
an estimate from the scrambled points is unbiased; the variance it has is what
independent *replicas* (different scrambles) measure: the samples of one pixel are
not independent of each other, so the spread within a pixel says nothing.

Pixel j, sample index i, dimension d gives
    u = owen(sobol_d(owen_index(i, h_j)), h_{j,d}),
the index shuffled by an Owen scramble too (so each pixel walks its own order of
the sequence), with the hashes h from (seed, pixel, dimension).  Units: none; 32 bits.
"""

import numba
import numpy as np

#: dimensions with a Sobol' coordinate; the rest of a sample's numbers are SplitMix64
DIMENSIONS = 8
_BITS = 32
_MASK = np.uint64(0xFFFFFFFF)

# Joe & Kuo (2008) direction numbers, dimensions 2 … 8: (degree s, polynomial a, m_1 … m_s)
_JOE_KUO = [(1, 0, (1,)), (2, 1, (1, 3)), (3, 1, (1, 3, 1)), (3, 2, (1, 1, 1)),
            (4, 1, (1, 1, 3, 3)), (4, 4, (1, 3, 5, 13)), (5, 2, (1, 1, 5, 5, 17))]


def direction_numbers(n_dims: int = DIMENSIONS) -> np.ndarray:
    """V[d, b] (uint64 holding 32 bits): the Sobol' generator matrices' columns."""
    V = np.zeros((n_dims, _BITS), dtype=np.uint64)
    for b in range(_BITS):
        V[0, b] = 1 << (31 - b)                       # dimension 1: van der Corput
    for d in range(1, n_dims):
        s, a, m = _JOE_KUO[d - 1]
        mm = list(m)
        for b in range(s, _BITS):
            x = mm[b - s] ^ (mm[b - s] << s)
            for k in range(1, s):
                if (a >> (s - 1 - k)) & 1:
                    x ^= mm[b - k] << k
            mm.append(x)
        for b in range(_BITS):
            V[d, b] = (mm[b] << (31 - b)) & 0xFFFFFFFF
    return V


SOBOL_V = direction_numbers()


@numba.njit(cache=True, inline="always")
def _reverse32(x):
    x = ((x >> np.uint64(1)) & np.uint64(0x55555555)) | ((x & np.uint64(0x55555555)) << np.uint64(1))
    x = ((x >> np.uint64(2)) & np.uint64(0x33333333)) | ((x & np.uint64(0x33333333)) << np.uint64(2))
    x = ((x >> np.uint64(4)) & np.uint64(0x0F0F0F0F)) | ((x & np.uint64(0x0F0F0F0F)) << np.uint64(4))
    x = ((x >> np.uint64(8)) & np.uint64(0x00FF00FF)) | ((x & np.uint64(0x00FF00FF)) << np.uint64(8))
    return ((x >> np.uint64(16)) | (x << np.uint64(16))) & _MASK


@numba.njit(cache=True, inline="always")
def _laine_karras(x, seed):
    """Burley's hash permutation of bit-reversed x: each bit flipped by a hash of the
    bits below it (= above it in x), so it is a nested (Owen) scramble."""
    x = (x + seed) & _MASK
    x = (x ^ (x * np.uint64(0x6C50B47C))) & _MASK
    x = (x ^ (x * np.uint64(0xB82F1E52))) & _MASK
    x = (x ^ (x * np.uint64(0xC7AFE638))) & _MASK
    x = (x ^ (x * np.uint64(0x8D22F6E6))) & _MASK
    return x


@numba.njit(cache=True, inline="always")
def owen_scramble(x, seed):
    """Nested uniform scramble of a 32-bit fraction x (as an integer) with ``seed``."""
    return _reverse32(_laine_karras(_reverse32(x), seed))


@numba.njit(cache=True)
def sobol_bits(V, index, d):
    """The 32-bit Sobol' coordinate d of point ``index`` (Gray-code free: XOR of the
    columns of the set bits)."""
    x = np.uint64(0)
    i = np.uint64(index)
    b = 0
    while i != np.uint64(0) and b < 32:
        if i & np.uint64(1):
            x ^= V[d, b]
        i >>= np.uint64(1)
        b += 1
    return x


@numba.njit(cache=True)
def owen_sobol(V, index, d, seed_index, seed_dim):
    """u in [0, 1): coordinate d of point ``index`` of the sequence whose index order is
    scrambled by ``seed_index`` and whose coordinate d is scrambled by ``seed_dim``."""
    i = owen_scramble(np.uint64(index) & _MASK, seed_index)
    x = owen_scramble(sobol_bits(V, i, d), seed_dim)
    return float(x) * (1.0 / 4294967296.0)
