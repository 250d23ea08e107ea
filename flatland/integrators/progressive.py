"""Rendering to a budget or a target: when to stop, and how many samples the next pass gets.

A render given ``seconds`` (a time budget) or ``until`` (a target relative error) runs
the kernel in passes of consecutive sample indices, offset 0, n₁, n₁ + n₂, …: each
pixel sample draws its stream from (seed, pixel, sample index), so the passes together
hold exactly the samples of one render of their total spp, and their sums and moments
join into that render's (integrators/bpt.py ``join_passes``; equal to rounding, and bit
for bit when the passes are cut the same).

The error measured after each pass is the image's relative RMS standard error,

    E = sqrt(mean_j σ_j²) / mean_j I_j,

the RMSE a render expects against the truth, relative to the mean pixel (the speed
figures' measure, figures/speed.py).  Since E ∝ 1/√spp, the spp that reaches a target
E* from E at n spp is n (E / E*)².

The schedule: the first pass is one sample per pixel (so a render always has one),
each next pass at most doubles the samples so far (an early estimate of the time per
sample or of E is noisy) and never exceeds ``max_pass``; a target's pass is sized to
end at the predicted spp, a budget's to take half the time left (so the last passes
are short and a misjudged one costs little).  A budget's render stops when less than
half a sample per pixel's time is left.  Tests drive the rule with a model machine
and an injected clock (tests/test_progressive.py); ``flatland bench`` times it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import SceneError


def relative_error(image, stderr) -> float:
    """sqrt(mean_j σ_j²) / mean_j I_j (inf for an image whose mean is not positive)."""
    mean = float(np.mean(image))
    if not mean > 0:
        return math.inf
    return math.sqrt(float(np.mean(np.asarray(stderr) ** 2))) / mean


def parse_error(text) -> float:
    """A relative error from "1%", "0.5 %" or "0.01" (a float); SceneError otherwise."""
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        value = float(text)
    else:
        s = str(text).strip()
        try:
            value = float(s[:-1]) / 100 if s.endswith("%") else float(s)
        except ValueError:
            raise SceneError("until", f"a relative error such as 1% or 0.01, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise SceneError("until", f"the target relative error must be positive, got {text!r}")
    return value


@dataclass
class StoppingRule:
    """Stop at ``seconds`` of rendering, or once the relative error is at most ``until``,
    or at ``max_spp`` samples per pixel: whichever comes first (None: no such limit).

    ``clock`` (seconds, monotonic) is time.perf_counter unless a test injects one.
    """

    seconds: float | None = None
    until: float | None = None
    max_spp: int | None = None
    clock: object = time.perf_counter
    start: float = field(default=0.0, init=False)
    stopped_by: str = field(default="", init=False)

    def __post_init__(self):
        if self.seconds is not None:
            if isinstance(self.seconds, bool) or not isinstance(self.seconds, (int, float)) \
                    or not (math.isfinite(self.seconds) and self.seconds > 0):
                raise SceneError("seconds", f"a time budget must be a positive number of seconds, "
                                 f"got {self.seconds!r}")
            self.seconds = float(self.seconds)
        if self.until is not None:
            self.until = parse_error(self.until)
        if self.seconds is None and self.until is None and self.max_spp is None:
            raise SceneError("seconds", "give a time budget, a target error or a sample count")

    def begin(self):
        self.start = self.clock()

    def elapsed(self) -> float:
        return self.clock() - self.start

    def next_pass(self, done: int, error: float, max_pass: int) -> int:
        """Samples per pixel of the next pass after ``done`` (with relative error
        ``error``), or 0 to stop (then ``stopped_by`` says why)."""
        if done == 0:
            return 1
        n = min(done, max_pass)                       # at most double
        if self.max_spp is not None:
            if done >= self.max_spp:
                self.stopped_by = "spp"
                return 0
            n = min(n, self.max_spp - done)
        if self.until is not None:
            if error <= self.until:
                self.stopped_by = "until"
                return 0
            if math.isfinite(error):
                needed = math.ceil(done * (error / self.until) ** 2 * 1.02)  # a little past it
                n = min(n, max(1, needed - done))
        if self.seconds is not None:
            elapsed = self.elapsed()
            per_spp = elapsed / done
            left = self.seconds - elapsed
            # start a pass of n only if ending it is nearer the budget than stopping now
            fits = int(left / per_spp) if per_spp > 0 else n
            if fits < 1 and left > per_spp / 2:   # one more spp overshoots less than stopping
                fits = 1
            if left <= 0 or fits < 1:
                self.stopped_by = "seconds"
                return 0
            # half of what is left: the last passes, short, land near the budget even
            # when a pass takes ±20 % longer than predicted
            n = min(n, max(1, fits // 2))
        return max(1, n)
