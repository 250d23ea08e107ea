"""Checks for the exercises of the lessons (``lessons/*.py``), and their figure output.

The lessons use this package as ``from flatland import lessons as lc``.  One module per
lesson (:mod:`.path_integral`, :mod:`.path_and_light_tracing`, :mod:`.vpl`,
:mod:`.mis_1d`, :mod:`.bidirectional`, :mod:`.sds`, :mod:`.merging`, :mod:`.metropolis`, named as the lesson files), the
machinery they share in :mod:`.diagnosis`, the figures in :mod:`.plots`; everything a
lesson calls is re-exported here.

Every exercise of a lesson is one function the student writes.  ``check_<name>(fn)``
calls it on inputs drawn with a fixed seed, compares each answer with flatland's own,
and then either prints one line, ``✓ Exercise 1.1: geometry_term is correct (…)``, or
raises :class:`ExerciseError` (an ``AssertionError``) whose message names the mistake
and shows the input where it showed::

    Exercise 1.1 (geometry_term): one power of distance too many: 1/r² instead of 1/r.
      In the plane, the angle a short piece of segment subtends falls off like an arc's …
      yours / right = ‖x − y‖⁻¹ on every input.
      First seen at x = (-1.46, -0.363), n_x = …: yours 0.193, right 0.435.

How a mistake is diagnosed
--------------------------
1. A stub that still raises ``NotImplementedError`` is left alone: its message (what
   to write) is the lesson's error.  Any other exception, a non-number or a nan is
   reported with the input that caused it.
2. Answers that differ from the right ones are held against *known mistakes*: a
   candidate wrong implementation per mistake (counts ignored, ratios inverted, the
   clamp applied to the whole contribution, an off-by-one pixel …).  If the answers
   match one on every input, the message names that mistake.
3. Otherwise the ratio yours / right is fitted, on every input at once, by a
   constant times integer powers of the quantities involved (the cosines, the
   distance, Δu, …).  An exact fit *is* the diagnosis: ratio = 1/|cos θ_y| is a
   missing cosine, ratio = 1/r is 1/r² in place of 1/r, ratio = 2/π is ρ/π in
   place of ρ/2.  Sign and zero patterns are read the same way (a signed cosine
   where |cos| belongs; cos clamped to zero on the back side).
4. For MIS weights, weights that do not sum to 1 over the techniques are reported
   with the sum and the offending input.
5. Anything else: the first input where yours and the right answer differ.

The reference answers are flatland's: the MIS weights of paths sampled in the built-in
scenes come from :func:`flatland.reference.mis.reference_weights`; the camera's
importance and pixel from :func:`flatland.kernels.camera.camera_importance`; the
other references are the formulas of docs/conventions.md, written once in the lesson's
module (``reference_<name>``).

Figures
-------
:func:`pyplot` gives matplotlib's pyplot with the Agg backend when a lesson runs as a
script, and :func:`show` then saves the figure to ``<lesson dir>/figures/`` (or
``$FLATLAND_LESSON_FIGURES``); in a notebook :func:`show` displays it inline.
"""


from .bidirectional import check_mis_weight, mis_test_paths
from .diagnosis import ExerciseError
from .merging import (check_merge_estimate, check_merging_pdf, check_vcm_weight,
                      reference_merge_estimate, reference_merging_pdf, reference_vcm_weight)
from .metropolis import (check_acceptance, check_normalization, reference_acceptance,
                         reference_normalization)
from .mis_1d import (check_balance_heuristic, check_power_heuristic, reference_balance_heuristic,
                     reference_power_heuristic)
from .path_and_light_tracing import (check_light_tracing_contribution, check_next_event_point_light,
                                     reference_light_tracing_contribution,
                                     reference_next_event_point_light)
from .path_integral import (check_angle_to_area, check_geometry_term, reference_angle_to_area,
                            reference_geometry_term)
from .plots import draw_scene, figure_dir, in_notebook, pyplot, show
from .sds import check_can_sample, reference_can_sample
from .vpl import check_vpl_contribution, reference_vpl_contribution

__all__ = [
    "ExerciseError", "check_geometry_term", "check_angle_to_area", "check_next_event_point_light",
    "check_light_tracing_contribution", "check_vpl_contribution", "check_balance_heuristic",
    "check_power_heuristic", "check_mis_weight", "check_can_sample", "check_merge_estimate",
    "check_merging_pdf", "check_vcm_weight", "check_acceptance", "check_normalization",
    "reference_acceptance", "reference_normalization",
    "reference_geometry_term", "reference_angle_to_area", "reference_next_event_point_light",
    "reference_light_tracing_contribution", "reference_vpl_contribution",
    "reference_balance_heuristic", "reference_power_heuristic", "reference_can_sample",
    "reference_merge_estimate", "reference_merging_pdf", "reference_vcm_weight",
    "mis_test_paths", "pyplot", "show", "draw_scene", "in_notebook", "figure_dir",
]
