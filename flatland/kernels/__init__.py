"""numba kernels: flat arrays in, numbers out; no Python objects in hot loops.

Compiled kernels are cached on disk (``cache=True``).  numba checks a cached
kernel against its own source file only, so a change to a kernel it inlines from
another file would leave a stale, wrong binary behind.  We therefore key the whole
cache by a hash of every kernel source: the cache lives in
``$NUMBA_CACHE_DIR/flatland-<hash>`` (default ``~/.cache/flatland``), and any edit to
any kernel starts a fresh one.  This must run before the kernels are decorated,
hence here.
"""

import hashlib
import os
from pathlib import Path

import numba


def _cache_dir() -> str:
    here = Path(__file__).parent
    h = hashlib.sha256(numba.__version__.encode())
    for f in sorted(here.glob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    root = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "flatland")
    return os.path.join(root, f"flatland-{h.hexdigest()[:16]}")


numba.config.CACHE_DIR = _cache_dir()


def compiled(kernel: str = "render.render_chunks") -> bool:
    """Whether ``module.function`` has a compiled copy in the cache (else its first call
    compiles it, which for the render kernel takes some 15–20 s)."""
    module, function = kernel.split(".")
    return any(Path(numba.config.CACHE_DIR).glob(f"*/{module}.{function}-*.nbi"))
