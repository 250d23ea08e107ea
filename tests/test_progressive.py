"""Rendering to a budget (--seconds) or a target (--until): the stopping rule against an
injected clock, the target reached in real renders, and progressive passes equal to one
render of their spp."""

import math

import numpy as np
import pytest

from flatland import load_scene
from flatland.errors import SceneError
from flatland.integrators.bpt import render_bpt, render_techniques
from flatland.integrators.progressive import StoppingRule, parse_error, relative_error


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def simulate(rule, clock, cost_per_spp, overhead=0.0, error_at_1=1.0, max_pass=512, noise=0.2,
             seed=0):
    """Run the rule's passes on a model machine: a pass of n spp takes
    overhead + n·cost_per_spp·(1 ± noise), and the error is error_at_1/√spp."""
    rng = np.random.default_rng(seed)
    rule.begin()
    done, passes = 0, 0
    while True:
        error = error_at_1 / math.sqrt(done) if done else math.inf
        n = rule.next_pass(done, error, max_pass)
        if n == 0:
            return done, error, passes
        assert 1 <= n <= max_pass
        clock.t += overhead + n * cost_per_spp * (1 + noise * rng.uniform(-1, 1))
        done += n
        passes += 1


@pytest.mark.parametrize("cost", [3e-5, 1e-3, 2e-2, 0.1])
@pytest.mark.parametrize("seed", range(4))
def test_a_3_second_budget_stops_within_10_percent_of_3_seconds(cost, seed):
    """Whatever a sample costs (1e-5 … 3 % of the budget per spp, ±20 % from pass to
    pass, 2 ms overhead per pass), the render ends within 10 % of 3 s."""
    clock = FakeClock()
    rule = StoppingRule(seconds=3.0, clock=clock)
    done, _, passes = simulate(rule, clock, cost, overhead=2e-3, seed=seed)
    assert rule.stopped_by == "seconds"
    assert abs(clock.t - 3.0) <= 0.3, f"stopped at {clock.t:.3f} s after {done} spp, {passes} passes"


@pytest.mark.parametrize("target", [0.1, 0.02, 0.01, 0.003])
def test_until_reaches_the_target_without_overshooting_much(target):
    clock = FakeClock()
    rule = StoppingRule(until=target, clock=clock)
    done, error, passes = simulate(rule, clock, 1e-3, error_at_1=0.3)
    needed = math.ceil((0.3 / target) ** 2)
    assert rule.stopped_by == "until" and error <= target
    assert done <= 1.1 * needed + 2, f"{done} spp for a target needing {needed}"
    assert passes <= 2 * math.log2(needed + 1) + 4


def test_whichever_limit_comes_first():
    clock = FakeClock()
    rule = StoppingRule(seconds=1.0, until=1e-6, clock=clock)
    simulate(rule, clock, 1e-3)
    assert rule.stopped_by == "seconds"
    clock = FakeClock()
    rule = StoppingRule(seconds=100.0, until=0.05, clock=clock)
    simulate(rule, clock, 1e-3)
    assert rule.stopped_by == "until" and clock.t < 1.0
    clock = FakeClock()
    rule = StoppingRule(seconds=100.0, max_spp=300, clock=clock)
    done, _, _ = simulate(rule, clock, 1e-3)
    assert rule.stopped_by == "spp" and done == 300


@pytest.mark.parametrize("text,value", [("1%", 0.01), ("0.5 %", 0.005), ("0.02", 0.02), (0.1, 0.1)])
def test_parse_error(text, value):
    assert parse_error(text) == pytest.approx(value)


@pytest.mark.parametrize("kw", [dict(until="x%"), dict(until="-1%"), dict(until=0), dict(seconds=0),
                                dict(seconds=float("nan")), dict(seconds=True), dict()])
def test_bad_limits_are_refused(kw):
    with pytest.raises(SceneError):
        StoppingRule(**kw)


def test_until_2_percent_reaches_it_and_equals_a_render_of_that_spp():
    """A real render to 2 %: the target met (measured the way the rule measures it),
    the spp recorded, and the images those of one render of that spp (the same samples:
    streams per seed, pixel and sample index), to rounding."""
    scene = load_scene("cornell")
    r = render_bpt(scene, 1, 4, seed=3, until="2%")
    assert r.stopped_by == "until" and r.spp > 1 and not r.interrupted
    assert relative_error(r.image, r.image_stderr) <= 0.02
    one = render_bpt(scene, 1, 4, spp=r.spp, seed=3)
    np.testing.assert_allclose(r.image, one.image, rtol=1e-12)
    np.testing.assert_allclose(r.image_stderr, one.image_stderr, rtol=1e-9)
    for a, b in zip(r.lengths, one.lengths):
        np.testing.assert_allclose(a.unweighted, b.unweighted, rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(a.weighted_stderr, b.weighted_stderr, rtol=1e-9, atol=1e-300)
        assert a.spp == r.spp and a.extra["stopped_by"] == "until"


def test_a_budget_render_records_its_spp():
    scene = load_scene("furnace")
    r = render_techniques(scene, 3, seed=1, seconds=0.3, max_spp=40)
    assert r.extra["stopped_by"] in ("seconds", "spp") and 1 <= r.spp <= 40
    assert np.all(r.samples[r.t >= 2] == r.spp)
