"""`flatland bench --quick` runs (so it cannot rot) and reports every figure.

Its numbers are printed, never asserted: speed targets live in the benchmark and in
benchmarks/RESULTS.md, not in tests.  This test only checks that every section ran
and produced finite, positive figures.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

# a minute of benchmarking: CI runs it after the README's test command (-m slow)
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]


def test_bench_quick_reports_every_section(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    out = tmp_path / "bench.json"
    r = subprocess.run([sys.executable, "-m", "flatland.cli", "bench", "--quick", "--json", str(out)],
                       capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "HEADLINE" in r.stdout and "samples per second" in r.stdout and "start-up" in r.stdout
    res = json.loads(out.read_text())
    for key in ("machine", "raycast", "techniques", "length_scaling", "threads", "plane", "mlt",
                "budget", "sampler", "startup"):
        assert key in res, key
    assert all(row["samples_per_second"] > 0 and math.isfinite(row["samples_per_second"])
               for row in res["techniques"])
    assert all(s > 0 for s in res["length_scaling"]["seconds_per_sample"])
    assert res["threads"]["speedup"] > 0
    assert all(b["seconds"] > 0 and b["spp"] >= 1 for b in res["budget"]["budget"])
    assert all(t["stopped_by"] == "until" and t["error"] <= t["target"] for t in res["budget"]["targets"])
    assert res["plane"]["all_threads_seconds"] > 0 and res["plane"]["paths"] > 0
    assert "mutations/s" in r.stdout
    assert all(res["mlt"][key] > 0 for key in ("bpt_samples_per_second", "pssmlt_mutations_per_second",
                                                 "multiplexed_mutations_per_second"))
    st = res["startup"]
    for run in ("first_ever", "warm", "warm_512_pixels"):
        assert st[run]["wall_seconds"] > 0 and st[run]["peak_memory_mb"] > 0
    assert [(m["pixels"], m["length"]) for m in st["memory"]] == [(1024, 16), (16384, 4), (16384, 16)]
    assert all(m["peak_memory_mb"] > 0 for m in st["memory"])
