"""numba kernels: flat arrays in, numbers out; no Python objects in hot loops.

Compiled kernels are cached on disk (``cache=True``).  numba checks a cached
kernel against its own source file only, so a change to a kernel it inlines from
another file would leave a stale, wrong binary behind.  We therefore key the whole
cache by a hash of every kernel source: the cache lives in
``$NUMBA_CACHE_DIR/flatland-<hash>`` (default ``~/.cache/flatland``), and any edit to
any kernel starts a fresh one.  This must run before the kernels are decorated,
hence here.  Which process uses which directory, and the pruning of old ones, is
``flatland/cache.py``.
"""

import hashlib
from pathlib import Path

import numba

from .. import cache as _cache


def _cache_dir() -> Path:
    here = Path(__file__).parent
    h = hashlib.sha256(numba.__version__.encode())
    for f in sorted(here.glob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return _cache.cache_root() / f"{_cache.PREFIX}{h.hexdigest()[:16]}"


_dir = _cache_dir()
numba.config.CACHE_DIR = str(_dir)
if _cache.use(_dir):                 # a new directory: this process compiles; prune old ones
    _cache.prune(_cache.cache_root(), keep=_dir)


def compiled(kernel: str = "render.render_chunks") -> bool:
    """Whether ``module.function`` has a compiled copy in the cache (else its first call
    compiles it, which for the render kernel takes some 15–20 s)."""
    module, function = kernel.split(".")
    return any(Path(numba.config.CACHE_DIR).glob(f"*/{module}.{function}-*.nbi"))
