"""Means and variances accumulated without cancellation (Welford 1962; Chan, Golub &
LeVeque 1979).

A stream of n samples x_1 … x_n is kept as its sum S_n = Σ x_i and its second central
moment M2_n = Σ (x_i − S_n/n)², never as Σ x_i²: the textbook Σ x²/n − mean² loses
every digit of the variance below ~2⁻⁵² mean² (an estimate with σ < 1e-8 of its mean
reads as 0 or as rounding noise), while M2 keeps σ to the precision of the samples.
The mean stays S_n / n, the same number, bit for bit, as from a plain sum.

* one more sample x (Welford):  M2_{n+1} = M2_n + (x − S_n/n)(x − S_{n+1}/(n+1));
* m zeros after n samples (the kernels skip zero contributions and catch up later):
  M2_{n+m} = M2_n + (S_n/n)(S_n/(n+m)) m, Welford's step summed in closed form;
* two batches a and b (chunks, passes; Chan et al.):
  M2 = M2_a + M2_b + (S_b/n_b − S_a/n_a)² n_a n_b / (n_a + n_b);
* sparse streams, where most samples are zero and a pixel's accumulator sees only the
  others (the kernels' techniques), are kept as shifted data (Chan, Golub & LeVeque 1983):
  S, Σ (x − k)² over the non-zero samples, with k the first of them, and their count m;
  M2 = Σ (x − k)² + (n − m) k² − (S − n k)² / n.  It costs one subtraction per sample
  more than a sum of squares, and with k a sample of the stream the subtracted term is
  of the order of M2 itself (nothing cancels);
* a co-moment C = Σ (x_i − x̄)(y_i − ȳ) the same way:
  C_{n+1} = C_n + (x − S^x_n/n)(y − S^y_{n+1}/(n+1)), and for batches the product of
  the two mean differences in place of the square.

Units: M2 has the units of x², C those of x·y.
"""

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def reciprocals(n):
    """(1/n, 1/(n + 1)) for :func:`welford_m2`, with 1/0 read as 0 (the first sample)."""
    return (1.0 / n if n > 0 else 0.0), 1.0 / (n + 1)


@numba.njit(cache=True, inline="always")
def welford_m2(s, r_n, r_n1, x):
    """The increase of M2 when x follows n samples of sum s, given (r_n, r_n1) =
    :func:`reciprocals` (n) (one division per sample index, not per accumulator);
    0 for the first sample."""
    return (x - s * r_n) * (x - (s + x) * r_n1)


@numba.njit(cache=True, inline="always")
def zeros_m2(s, n, n_new):
    """The increase of M2 when n_new − n zeros follow n samples of sum s."""
    if n == 0 or n_new <= n:
        return 0.0
    return (s / (n * n_new)) * s * (n_new - n)


@numba.njit(cache=True, inline="always")
def batch_m2(s_a, n_a, s_b, n_b):
    """The increase of M2 when a batch of n_b samples of sum s_b joins n_a of sum s_a
    (add the batch's own M2 as well)."""
    if n_a == 0 or n_b == 0:
        return 0.0
    d = s_b / n_b - s_a / n_a
    return d * d * (n_a * n_b / (n_a + n_b))


def combine(s_a, m2_a, n_a, s_b, m2_b, n_b):
    """Sum and M2 of two batches (arrays of sums, M2s; whole-number counts n_a, n_b)."""
    if n_a == 0:
        return s_b, m2_b
    d = s_b / n_b - s_a / n_a
    return s_a + s_b, m2_a + m2_b + d * d * (n_a * n_b / (n_a + n_b))


def combine_comoment(c_a, sx_a, sy_a, n_a, c_b, sx_b, sy_b, n_b):
    """Co-moment Σ(x − x̄)(y − ȳ) of two batches, from theirs and their sums of x and y."""
    if n_a == 0:
        return c_b
    return c_a + c_b + (sx_b / n_b - sx_a / n_a) * (sy_b / n_b - sy_a / n_a) * (n_a * n_b / (n_a + n_b))


def fold_zeros(s, m2, n, n_new):
    """M2 (array) after n_new − n zeros follow n samples of sum s; n an array of counts
    (0 where nothing was added: there s = 0 and M2 stays 0)."""
    n = np.asarray(n, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        extra = np.where(n > 0, (s / np.where(n > 0, n, 1.0)) * (s / n_new) * (n_new - n), 0.0)
    return m2 + extra


def variance(m2, n):
    """The unbiased sample variance M2 / (n − 1) (M2 / 1 for one sample)."""
    return np.maximum(m2, 0.0) / max(n - 1, 1)


@numba.njit(cache=True, inline="always")
def shifted_m2(s, q, k, m, n):
    """M2 of n samples of which m are non-zero, with sum s and Σ (x − k)² = q over the
    non-zero ones (k: the first of them), the other n − m being zeros (shifted data)."""
    if m == 0:
        return 0.0
    d = s - n * k          # Σ (x − k) over all n samples: each zero gives −k
    return max(q + (n - m) * k * k - d * d / n, 0.0)


def m2_from_squares(s, sq, n):
    """M2 from a sum and a sum of squares, Σx² − (Σx)²/n (≥ 0): for sums kept the old
    way (the opt-in path classes), with their cancellation below ~1e-8 of the mean."""
    return np.maximum(sq - s * s / n, 0.0)
