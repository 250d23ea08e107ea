"""What a benchmark ran on: the CPU, the cores and threads, the versions, the load.

Both ``flatland bench`` and the ray-casting benchmark record :func:`machine` beside
their figures, and :func:`loadavg` before and after (other work on the machine makes
timings noisy).
"""

from __future__ import annotations

import os
import platform
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np


def loadavg() -> float | None:
    """The 1-minute load average (Linux), or None."""
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def best_time(run, repeats: int) -> tuple[float, float]:
    """The fastest of ``repeats`` calls run(r), r = 0 … repeats−1: (wall s, its CPU s).

    The CPU time beside the wall time tells whether the threads were busy: CPU / wall
    near the thread count means they were, and a slower wall time came from other work
    on the machine.
    """
    wall, cpu = float("inf"), float("inf")
    for r in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        run(r)
        w, c = time.perf_counter() - w, time.process_time() - c
        if w < wall:
            wall, cpu = w, c
    return wall, cpu


def machine() -> dict:
    """What the figures were measured on."""
    import numba
    cpu = platform.processor() or platform.machine() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    gcc = shutil.which("gcc")
    gcc_version = None
    if gcc:
        out = subprocess.run([gcc, "--version"], capture_output=True, text=True).stdout
        gcc_version = out.splitlines()[0] if out else "?"
    return {"cpu": cpu, "cores": os.cpu_count(), "numba_threads": numba.config.NUMBA_NUM_THREADS,
            "numba_cpu": numba.core.config.CPU_NAME or "host",
            "python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__,
            "gcc": gcc_version, "platform": platform.platform(),
            "date": time.strftime("%Y-%m-%d %H:%M"), "loadavg": loadavg()}
