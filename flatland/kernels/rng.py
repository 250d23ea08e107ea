"""Counter-based random streams: one independent stream per (seed, task, sample).

Every Monte Carlo sample owns its stream, seeded from the render seed and the
sample's coordinates (pixel, sample index, ...), never from a shared generator.
This is what makes an image a function of (scene, settings, seed) alone, bit for
bit, whatever the number of threads.

The generator is SplitMix64 (Steele, Lea & Flood 2014): a 64-bit Weyl sequence
passed through a bijective mixing function.  It passes BigCrush, and its state is
one ``uint64`` kept in a length-1 array so kernels can advance it in place.
"""

import numba
import numpy as np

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
    """Start the stream for coordinates (a, b) of the render with this seed."""
    h = mix64(np.uint64(seed) + _GOLDEN)
    h = mix64(h ^ (np.uint64(a) + _GOLDEN))
    h = mix64(h ^ (np.uint64(b) + _GOLDEN))
    state[0] = h


@numba.njit(cache=True)
def uniform(state):
    """Next uniform number in [0, 1), 53 random bits."""
    state[0] = state[0] + _GOLDEN
    return float(mix64(state[0]) >> _S11) * _INV53
