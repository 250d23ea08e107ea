"""The plane lit (``flatland view``): the fluence and the camera's importance against
exact references, the rasterizer's clipped lengths, determinism, the npz and bad options.

The references are written here, from the physics alone (docs/conventions.md), sharing
nothing with the estimator:

* furnace: uniform radiance Le ρ^(k−1) at length k, so φ_k = 2π Le ρ^(k−1) inside;
* a point light of intensity I in empty space: φ = I / r (the flux I dθ spread over
  the arc r dθ), averaged over each cell by Gauss–Legendre quadrature;
* a point light over a diffuse floor: φ_1 = I / r above the floor, and φ_2(x) =
  ∫ L_o(y) |cos θ_y| / |x − y| dy over the floor, L_o = (ρ/2) I h / |y − p|²;
* a pinhole in empty space: ψ = 1 / (2 tan(fov/2) r cos²θ) inside the field of view, 0
  outside (the mean pixel value a unit point light at x gives).
"""

import math

import numba
import numpy as np
import pytest

from flatland import load_scene
from flatland.cli import main
from flatland.errors import SceneError
from flatland.integrators.plane import render_plane
from flatland.scene import Camera, Material, PointLight, Scene, Shape
from flatland.testing import chi2_sf

Z_MAX = 4.0
P_MIN = 1e-4
GL = np.polynomial.legendre.leggauss(12)


def assert_cells_match(image, stderr, reference, where):
    """Every cell's χ² of z-scores (p > 1e-4); cells with no variance equal the reference."""
    z2 = np.zeros(image.shape)
    varied = stderr > 0
    z2[varied] = ((image[varied] - reference[varied]) / stderr[varied]) ** 2
    assert np.all(image[~varied] == reference[~varied]), f"{where}: zero-variance cells differ"
    chi2 = float(z2.sum())
    p = chi2_sf(chi2, int(varied.sum()))
    assert p > P_MIN, f"{where}: χ² = {chi2:.1f} on {varied.sum()} cells, p = {p:.2g}"


def assert_within(value, stderr, reference, where):
    z = (value - reference) / stderr
    assert abs(z) < Z_MAX, f"{where}: {value:.6g} ± {stderr:.2g} vs {reference:.6g}, z = {z:.2f}"


def cell_average(f, extent, shape, n_sub=3):
    """Mean of f(x, y) over every cell of the grid (Gauss–Legendre, n_sub² pieces per cell)."""
    H, W = shape
    X0, X1, Y0, Y1 = extent
    dx, dy = (X1 - X0) / W, (Y1 - Y0) / H
    u, w = GL
    t = (np.arange(n_sub)[:, None] + (u[None, :] + 1) / 2).ravel() / n_sub   # in (0, 1)
    wt = np.tile(w / 2, n_sub) / n_sub
    xs = X0 + (np.arange(W)[:, None] + t[None, :]) * dx          # [W, q]
    ys = Y1 - (np.arange(H)[:, None] + t[None, :]) * dy          # [H, q]
    vals = f(xs[None, :, None, :], ys[:, None, :, None])         # [H, W, q, q]
    return np.einsum("hwab,a,b->hw", vals, wt, wt)


def far_black_segment():
    """A scene needs a shape: an absorbing one far outside every extent used here."""
    return Shape(points=[[100.0, -1.0], [100.0, 1.0]], materials=("black",))


def free_point_light(I=1.5, at=(0.05, 0.03)):
    return Scene(camera=Camera(position=(0.0, -50.0), look_at=(0.0, -60.0)),
                 materials={"black": Material("black", "diffuse", albedo=0.0)},
                 shapes=[far_black_segment()], lights=[PointLight(at, I)], name="free point light")


# ---- the rasterizer --------------------------------------------------------------------

def _clip_length(ox, oy, dx, dy, t1, box):
    """Length of o + t d, 0 ≤ t ≤ t1, inside box = (x0, x1, y0, y1): slab clipping."""
    lo, hi = 0.0, t1
    for o, d, a, b in ((ox, dx, box[0], box[1]), (oy, dy, box[2], box[3])):
        if d == 0:
            if not a <= o <= b:
                return 0.0
            continue
        ta, tb = sorted(((a - o) / d, (b - o) / d))
        lo, hi = max(lo, ta), min(hi, tb)
    return max(0.0, hi - lo)


@pytest.mark.parametrize("ray", [(0.13, -0.4, 0.6, 0.8, 2.0), (-1.5, 0.21, 1.0, 0.0, 5.0),
                                 (0.3, 0.3, 0.0, -1.0, math.inf), (0.5, -0.5, -0.6, 0.8, 0.7),
                                 (-0.25, 0.5, 0.8, -0.6, 0.0001), (0.1, 0.2, 1.0, 0.0, 0.3)])
def test_each_cell_gets_the_exact_length_of_the_ray_inside_it(ray):
    from flatland.kernels.plane import rasterize_ray
    ox, oy, dx, dy, t1 = ray
    n = math.hypot(dx, dy)
    dx, dy = dx / n, dy / n
    box = (-1.0, 1.0, -0.5, 0.7)
    H, W = 6, 10
    img = np.zeros((H, W))
    rasterize_ray(img, ox, oy, dx, dy, t1, 2.0, *box)
    cw, ch = 2.0 / W, 1.2 / H
    want = np.array([[2.0 * _clip_length(ox, oy, dx, dy, t1, (-1 + j * cw, -1 + (j + 1) * cw,
                                                                0.7 - (i + 1) * ch, 0.7 - i * ch))
                      for j in range(W)] for i in range(H)])
    np.testing.assert_allclose(img, want, rtol=0, atol=1e-12)


# ---- references ------------------------------------------------------------------------

def test_furnace_fluence_is_2_pi_le_rho_to_the_k_minus_1_inside():
    sc = load_scene("furnace")      # Le = 1, ρ = 0.5
    inside = (-0.9, 0.9, -0.9, 0.9)
    r = render_plane(sc, max_length=3, paths=60_000, size=(1, 1), extent=inside, by_length=True,
                     seed=3)
    for i, k in enumerate(r.lengths):
        assert_within(r.by_length[i, 0, 0], r.by_length_stderr[i, 0, 0], 2 * math.pi * 0.5 ** (k - 1),
                      f"furnace, k = {k}")
    assert_within(r.image[0, 0], r.stderr[0, 0], 2 * math.pi * 1.75, "furnace, k ≤ 3")
    g = render_plane(sc, max_length=3, paths=60_000, size=(9, 9), extent=inside, seed=4, batches=64)
    assert_cells_match(g.image, g.stderr, np.full((9, 9), 2 * math.pi * 1.75), "furnace grid")


def test_point_light_in_empty_space_gives_i_over_r():
    I = 1.5
    sc = free_point_light(I)
    ext = (-2.0, 2.0, -2.0, 2.0)
    r = render_plane(sc, max_length=2, paths=200_000, size=(20, 20), extent=ext, seed=5, batches=64)
    ref = cell_average(lambda x, y: I / np.hypot(x - 0.05, y - 0.03), ext, (20, 20))
    light_cell = (10 - 1, 10)        # the cell that holds the light: 1/r is singular there
    keep = np.ones((20, 20), bool)
    keep[light_cell] = False
    assert_cells_match(r.image[keep], r.stderr[keep], ref[keep], "point light, I / r")
    # at several distances, one cell each, within 4σ
    xs, ys = r.centres()
    for j in (11, 13, 16, 19):
        rr = math.hypot(xs[j] - 0.05, ys[9] - 0.03)
        assert_within(r.image[9, j], r.stderr[9, j], ref[9, j], f"I / r at r = {rr:.2f}")
    assert 0.5 < r.image[9, 19] * 1.85 / I < 2.0     # about I / r, not I / r² (r ≈ 1.85)


def test_point_light_over_a_floor_matches_quadrature():
    I, h, rho, L = 2.0, 0.5, 0.6, 3.0
    sc = Scene(camera=Camera(position=(0.0, -50.0), look_at=(0.0, -60.0)),
               materials={"floor": Material("floor", "diffuse", albedo=rho),
                          "black": Material("black", "diffuse", albedo=0.0)},
               shapes=[Shape(points=[[-L, 0.0], [L, 0.0]], materials=("floor",)), far_black_segment()],
               lights=[PointLight((0.0, h), I)], name="point light over a floor")
    ext = (-1.0, 1.2, 0.2, 1.3)
    shape = (6, 11)
    r = render_plane(sc, max_length=3, paths=300_000, size=shape[::-1], extent=ext, seed=6,
                     by_length=True, batches=64)
    direct = cell_average(lambda x, y: I / np.hypot(x, y - h), ext, shape)
    # the floor: y on [−L, L] in 60 pieces of 12 nodes
    u, w = GL
    edges = np.linspace(-L, L, 61)
    yf = ((edges[:-1, None] + edges[1:, None]) / 2 + (edges[1:, None] - edges[:-1, None]) / 2 * u).ravel()
    wf = ((edges[1:, None] - edges[:-1, None]) / 2 * w).ravel()
    Lo = rho / 2 * I * h / (yf ** 2 + h ** 2)             # radiance leaving the floor

    def from_floor(x, y):
        x, y = np.broadcast_arrays(x, y)
        out = np.zeros(x.shape)
        for yy, ww, lo in zip(yf, wf, Lo):
            out += ww * lo * y / ((x - yy) ** 2 + y ** 2)
        return out
    bounce = cell_average(from_floor, ext, shape, n_sub=1)
    assert_cells_match(r.by_length[0], r.by_length_stderr[0], direct, "over a floor, k = 1")
    assert_cells_match(r.by_length[1], r.by_length_stderr[1], bounce, "over a floor, k = 2")
    assert np.all(r.by_length[2] == 0), "a flat floor cannot light anything at k = 3"
    for i, j in ((0, 0), (3, 5), (5, 10)):
        assert_within(r.by_length[1, i, j], r.by_length_stderr[1, i, j], bounce[i, j],
                      f"floor bounce, cell {i, j}")


def test_pinhole_importance_in_empty_space():
    fov = 60.0
    sc = Scene(camera=Camera(position=(0.0, 0.0), look_at=(1.0, 0.0), fov=fov, pixels=16),
               materials={"black": Material("black", "diffuse", albedo=0.0)},
               shapes=[far_black_segment()], lights=[PointLight((0.0, -40.0), 1.0)], name="free camera")
    T = math.tan(math.radians(fov / 2))
    ext = (-0.5, 2.5, -1.5, 1.5)
    shape = (15, 15)
    r = render_plane(sc, "importance", max_length=2, paths=200_000, size=shape, extent=ext, seed=7,
                     batches=64)
    ref = cell_average(lambda x, y: np.where((x > 0) & (np.abs(y) < T * x),
                                             1 / (2 * T * np.hypot(x, y) * (x / np.hypot(x, y)) ** 2),
                                             0.0), ext, shape)
    xs, ys = r.centres()
    dx, dy = r.cell
    X, Y = np.meshgrid(xs, ys)
    corners = [(X + a * dx / 2, Y + b * dy / 2) for a in (-1, 1) for b in (-1, 1)]
    inside = np.all([(cx > 0.3) & (np.abs(cy) < T * cx) for cx, cy in corners], axis=0)
    outside = np.all([(cx < 0) | (np.abs(cy) > T * cx) for cx, cy in corners], axis=0)
    outside &= (np.abs(X) > dx) | (np.abs(Y) > dy)      # not the cell around the pinhole
    assert inside.sum() > 40 and outside.sum() > 40
    assert_cells_match(r.image[inside], r.stderr[inside], ref[inside], "pinhole importance")
    assert np.all(r.image[outside] == 0), "importance outside the field of view"


# ---- determinism, output, bad options ------------------------------------------------

def test_same_seed_same_bits_on_any_thread_count():
    sc = load_scene("cornell")
    old = numba.get_num_threads()
    try:
        out = []
        for threads in (1, 2):
            numba.set_num_threads(threads)
            r = render_plane(sc, max_length=3, paths=3000, size=(40, 30), seed=11, by_length=True)
            out.append(np.concatenate([r.image.ravel(), r.stderr.ravel(), r.by_length.ravel()]))
    finally:
        numba.set_num_threads(old)
    assert np.array_equal(out[0], out[1])
    other = render_plane(sc, max_length=3, paths=3000, size=(40, 30), seed=12)
    assert not np.array_equal(other.image, r.image)


def test_view_writes_the_npz_and_the_png(tmp_path, capsys):
    npz = tmp_path / "plane.npz"
    assert main(["view", "cornell", "--out", str(npz), "--paths", "2000", "--size", "16", "12",
                 "--by-length", "--max-length", "3", "--what", "both", "--extent", "-1", "1", "-1",
                 "0.5", "--quiet"]) == 0
    d = np.load(npz)
    assert d["fluence"].shape == (12, 16) and d["fluence_stderr"].shape == (12, 16)
    assert d["fluence_by_length"].shape == (3, 12, 16)
    assert d["importance"].shape == (12, 16)
    np.testing.assert_allclose(d["fluence_by_length"].sum(axis=0), d["fluence"], rtol=1e-12)
    assert d["extent"].tolist() == [-1, 1, -1, 0.5] and d["length"].tolist() == [1, 2, 3]
    assert int(d["paths"]) == 2000
    png = tmp_path / "plane.png"
    assert main(["view", "cornell", "--out", str(png), "--paths", "2000", "--size", "32", "32",
                 "--length", "2"]) == 0
    assert png.stat().st_size > 10_000
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize("args, expect", [
    (["--size", "0", "10"], "--size: must be a whole number 1"),
    (["--paths", "1"], "--paths: must be a whole number 2"),
    (["--extent", "1", "0", "0", "1"], "--extent: need X0 < X1"),
    (["--extent", "0", "1", "0", "nan"], "--extent: give four finite numbers"),
    (["--max-length", "0"], "--max-length: must be a whole number 1"),
    (["--length", "2", "--by-length"], "--by-length: --length K shows one length"),
    (["--length", "2", "--max-length", "4"], "--max-length: --length K shows one length"),
    (["--length", "0"], "--length: must be a whole number 1"),
    (["--seed", "-1"], "--seed: must be a whole number 0"),
    (["--size", "20000", "20000"], "--size: must be a whole number 1 … 16384"),
    (["--size", "8000", "8000"], "--size: 8000 × 8000 cells is more than"),
    (["--size", "4000", "4000", "--by-length"], "GiB: give a smaller --size"),
])
def test_bad_options_are_one_line_before_any_work(tmp_path, capsys, args, expect):
    assert main(["view", "cornell", "--out", str(tmp_path / "x.npz"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expect in err, err
    assert not (tmp_path / "x.npz").exists()


def test_python_api_refuses_bad_settings():
    sc = load_scene("cornell")
    with pytest.raises(SceneError, match="what"):
        render_plane(sc, "radiance")
    with pytest.raises(SceneError, match="min_length"):
        render_plane(sc, min_length=4, max_length=3)


def test_row_0_is_at_the_top_and_column_0_at_the_left():
    sc = free_point_light(1.0, at=(-1.5, 1.5))
    r = render_plane(sc, max_length=1, paths=20_000, size=(20, 20), extent=(-2.0, 2.0, -2.0, 2.0))
    i, j = np.unravel_index(np.argmax(r.image), r.image.shape)
    xs, ys = r.centres()
    assert (i, j) == (2, 2) and abs(xs[j] + 1.5) <= 0.1 and abs(ys[i] - 1.5) <= 0.1
