"""The integrators: estimators of the path integral built from sampled paths.

* :mod:`.bpt`: bidirectional path tracing, every technique (s, t) of every length,
  with MIS (:func:`~.bpt.render_techniques`, :func:`~.bpt.render_lengths`,
  :func:`~.bpt.render_bpt`);
* :mod:`.vpl`: VPL rendering (instant radiosity) with clamping;
* :mod:`.mis1d`: multiple importance sampling of a 1D integral, the course's first
  MIS slide, with exact variances.
"""
