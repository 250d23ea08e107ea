"""The same seed gives the same image bit for bit, with 1 thread and with all threads.

Splats land in any pixel, so each chunk of pixels splats into a buffer of its own and
the buffers are added in chunk order as chunks finish (kernels/render.py); more
threads than cores make chunks finish far out of order, which must not change a bit.
"""

import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from flatland import Camera, Material, PointLight, Scene, Shape
from flatland.integrators.bpt import render_lengths

SCENE = Scene(
    camera=Camera(position=(0.0, -0.8), look_at=(0.0, 1.0), fov=90, pixels=24, type="thin_lens",
                  aperture=0.1, focus_distance=1.0),
    materials={"wall": Material("wall", albedo=0.7), "lamp": Material("lamp", albedo=0.2, emission=3.0),
               "gloss": Material("gloss", type="glossy", albedo=0.8, exponent=50.0),
               "glass": Material("glass", type="dielectric", ior=1.5)},
    shapes=[Shape(points=[[-1, -1], [1, -1], [1, 1], [-1, 1]], materials=["wall", "gloss", "wall", "wall"], closed=True),
            Shape(points=[[-0.2, 0.9], [0.2, 0.9]], materials="lamp"),
            Shape(points=[[-0.3, 0.0], [0.3, 0.0], [0.0, 0.4]], materials="glass", closed=True)],
    lights=[PointLight((0.5, 0.5), 1.0)])


def _images(threads):
    old = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        rs = render_lengths(SCENE, 1, 5, spp=40, seed=123)
    finally:
        numba.set_num_threads(old)
    return _flatten(rs)


def _flatten(results):
    keys = ("unweighted", "unweighted_stderr", "weighted", "weighted_stderr", "image", "image_stderr")
    return np.concatenate([getattr(r, key).ravel() for r in results for key in keys])


def test_same_seed_same_bits_any_thread_count():
    one = _images(1)
    many = _images(numba.config.NUMBA_NUM_THREADS)
    assert one.tobytes() == many.tobytes()
    assert one.any()


def test_different_seeds_differ():
    a = render_lengths(SCENE, 3, 3, spp=8, seed=1)[0].unweighted
    b = render_lengths(SCENE, 3, 3, spp=8, seed=2)[0].unweighted
    assert not np.array_equal(a, b)


def test_more_threads_than_cores_same_bits():
    """Six threads on this machine's cores, in a child process (the thread count is
    fixed when numba starts), against one thread here."""
    code = ("import sys, numpy as np; sys.path.insert(0, sys.argv[1]); "
            "import test_determinism as t; from flatland.integrators.bpt import render_lengths; "
            "sys.stdout.buffer.write(t._flatten(render_lengths(t.SCENE, 1, 5, spp=40, seed=123)).tobytes())")
    here = os.path.dirname(os.path.abspath(__file__))
    env = dict(os.environ, NUMBA_NUM_THREADS="6")
    out = subprocess.run([sys.executable, "-c", code, here], env=env, capture_output=True, check=True).stdout
    assert out == _images(1).tobytes()


def test_an_aborted_pass_stops_waiting():
    """A thread that fails after taking a splat buffer and a chunk never publishes the
    chunk: the others must stop waiting for it (the ABORT flag), not spin forever."""
    code = """
from flatland import compile_scene, load_scene
from flatland.integrators.bpt import technique_mask
from flatland.kernels import render as R
sd = compile_scene(load_scene("cornell").with_camera(pixels=8))
args = R.pass_arguments(sd, 1, 3, 2, 0, 1, 8, 0, 2.0, False, technique_mask(3), n_buffers=2)
sync, pool_free = args[11], args[13]
pool_free[:] = 0                 # every buffer is held by a thread that failed
sync[R.ABORT] = 1
R.render_chunks(*args)           # returns instead of waiting for a buffer
assert sync[R.NEXT_CHUNK] == 0
sync[R.MERGE_LOCK] = 1           # and the failed thread held the merge lock
R.merge_published(*args[11:23], *args[26:30], args[3], args[31])
print("stopped")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "stopped" in out.stdout, out.stderr[-2000:]


def test_vcm_same_seed_same_bits_any_thread_count():
    """VCM's chunks of iterations are taken by whichever thread is free; their sums are
    added in chunk order, so the thread count changes no bit (a progressive radius too)."""
    from flatland.integrators.vcm import render_vcm_lengths
    keys = ("merge_unweighted", "merge_weighted", "merge_weighted_stderr", "image", "image_stderr",
            "weighted")

    def images(threads):
        old = numba.get_num_threads()
        numba.set_num_threads(threads)
        try:
            rs = render_vcm_lengths(SCENE, 2, 4, spp=20, seed=7, radius=0.05, alpha=0.8)
        finally:
            numba.set_num_threads(old)
        return np.concatenate([np.asarray(getattr(r, key)).ravel() for r in rs.lengths for key in keys])

    one = images(1)
    assert one.tobytes() == images(numba.config.NUMBA_NUM_THREADS).tobytes()
    assert one.any()
