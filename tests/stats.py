"""Shared statistical assertions for render results against exact references."""

import numpy as np

from flatland.testing import chi2_sf, z_score

Z_MAX = 4.0      # |mean − ref| < 4σ for an image mean
P_MIN = 1e-4     # per-pixel χ² of the z-scores


#: the unit roundoff of float64
UNIT_ROUNDOFF = 2.0 ** -53


def assert_image_matches(image, stderr, reference, where="", reference_err=0.0, samples=None):
    """An image against a reference: its mean within 4σ, and a per-pixel χ²; σ combines
    the image's standard error with the reference's own error (quadrature), which
    matters where an estimate is deterministic to rounding (its standard error is then
    ~1e-16 of it, kernels/moments.py).  With ``samples`` (the most samples summed into a
    pixel), the difference is first reduced by the worst-case rounding error of a
    float64 sum of that many terms of one sign, (n − 1)·u·|reference| (Higham,
    *Accuracy and Stability of Numerical Algorithms*, §4.2): a deterministic estimate
    is exact only to that, which its standard error cannot show.

    σ of the mean comes from the per-pixel standard errors (for light tracing this
    overestimates it: one light path lands in one pixel, so pixels are negatively
    correlated).  The χ² is Σ_j z_j² over pixels with non-zero standard error,
    against χ²_P; pixels whose estimate has zero variance (s = 0 in the furnace is
    exact) must equal the reference to rounding.
    """
    reference = np.broadcast_to(np.asarray(reference, dtype=float), image.shape)
    stderr = np.sqrt(np.asarray(stderr, dtype=float) ** 2
                     + np.broadcast_to(np.asarray(reference_err, dtype=float), image.shape) ** 2)
    assert np.all(np.isfinite(image)) and np.all(np.isfinite(stderr)), f"{where}: non-finite values"
    P = len(image)
    if samples is not None:
        bound = max(int(samples) - 1, 0) * UNIT_ROUNDOFF * np.abs(reference)
        image = reference + np.sign(image - reference) * np.maximum(np.abs(image - reference) - bound, 0.0)
    z_mean = z_score(image.mean(), reference.mean(), np.sqrt((stderr ** 2).sum()) / P)
    assert abs(z_mean) < Z_MAX, f"{where}: mean {image.mean():.6g} vs {reference.mean():.6g}, z = {z_mean:.2f}"
    z = z_score(image, reference, stderr)
    assert np.all(np.isfinite(z)), f"{where}: zero-variance pixels differ from the reference: {image} vs {reference}"
    varied = stderr > 0
    if varied.sum() >= 2:
        chi2 = float((z[varied] ** 2).sum())
        p = chi2_sf(chi2, int(varied.sum()))
        assert p > P_MIN, f"{where}: per-pixel χ² = {chi2:.1f} on {varied.sum()} pixels, p = {p:.2g}"


def assert_techniques_match(result, reference, label="", unable=(), reference_err=0.0):
    """Every technique that can sample matches ``reference`` [P]; the others are exactly 0.

    ``unable`` lists techniques s that the scene as a whole allows but that cannot
    sample the particular paths of this length (a mirror at every connection): they
    too must be exactly 0.
    """
    for i, s in enumerate(result.s):
        where = f"{label} k={result.length} s={s} t={result.t[i]}"
        if not result.can_sample[i] or s in unable:
            assert not result.unweighted[i].any(), f"{where}: cannot sample but image is non-zero"
            continue
        assert_image_matches(result.unweighted[i], result.unweighted_stderr[i], reference, where,
                             reference_err, samples=result.samples[i])


def assert_chains_match(chain_images, reference, where=""):
    """Independent Markov chains' images [C, P] against a reference [P] (or a scalar).

    The chains are i.i.d. estimates, but the pixels of one chain are not independent
    (they share its normalisation b̂), so the image mean is tested on the C chains'
    own means, and each pixel on its C values; both by Student's t with C − 1 degrees
    of freedom (the standard error is itself estimated from C chains): the mean's
    |t| < 4, and every pixel's two-sided p-value, Bonferroni-corrected over the
    pixels, above P_MIN.  A pixel whose chains all agree must equal the reference to
    rounding.
    """
    from scipy import stats as sstats
    chain_images = np.asarray(chain_images, dtype=float)
    C, P = chain_images.shape
    reference = np.broadcast_to(np.asarray(reference, dtype=float), (P,))
    assert np.all(np.isfinite(chain_images)), f"{where}: non-finite values"
    means = chain_images.mean(axis=1)
    se = means.std(ddof=1) / np.sqrt(C)
    t_mean = z_score(means.mean(), reference.mean(), se)
    assert abs(t_mean) < Z_MAX, (f"{where}: mean {means.mean():.6g} vs {reference.mean():.6g}, "
                                 f"t = {t_mean:.2f} ({C} chains)")
    image = chain_images.mean(axis=0)
    stderr = chain_images.std(axis=0, ddof=1) / np.sqrt(C)
    flat = stderr == 0
    assert np.allclose(image[flat], reference[flat], rtol=1e-9, atol=1e-12), \
        f"{where}: zero-spread pixels differ from the reference"
    if (~flat).any():
        t = np.abs(image[~flat] - reference[~flat]) / stderr[~flat]
        p = 2 * sstats.t.sf(t, C - 1) * int((~flat).sum())
        worst = int(np.argmin(p))
        assert p[worst] > P_MIN, (f"{where}: pixel t = {t[worst]:.2f}, Bonferroni p = "
                                  f"{p[worst]:.2g} over {int((~flat).sum())} pixels ({C} chains)")
