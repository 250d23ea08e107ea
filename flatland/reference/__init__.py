"""References: exact, deterministic, or slow and obviously correct.

* :mod:`.furnace`: the furnace's closed form;
* :mod:`.quadrature`: nested Gauss–Legendre quadrature of the path integral (k ≤ 3),
  on the small scenes of :mod:`.scenes`;
* :mod:`.mis`: every technique's path pdf p_s(x̄) of one path from scratch, and the
  MIS weights from their definitions;
* :mod:`.contribution`: the measurement contribution f_j(x̄) of one path, and each
  technique's estimate f_j / p_s of it.

The furnace and the quadrature use neither the Monte Carlo renderers nor numba: plain
numpy, with their own ray casting and visibility tests, so that they can check the
renderers.  The per-path references share only the elementary pdfs, BSDFs and the ray
caster with the kernels (called from Python, one path at a time), never the fast
bookkeeping they check.
"""
