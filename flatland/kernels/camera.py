"""The 1D camera: ray sampling, importance W_e, pdfs, and the lens as a target.

Image line at unit distance along d, u ∈ [−T, T] with T = tan(fov/2), P pixels of
width Δu = 2T/P; pixel j covers u ∈ [−T + jΔu, −T + (j+1)Δu].  r is d turned
clockwise; a direction ω at angle θ from d has tan θ = (ω·r)/(ω·d).

Pinhole at c.  Pixel value I_j = (1/Δu) ∫_{pixel} L(c ← ω(u)) du, and since
u = tan θ, du = dθ / cos²θ:  I_j = ∫ W_e L cos θ dθ with
W_e(θ) = 1 / (Δu cos³θ) inside the pixel.  Sampling u uniformly in the pixel gives
p_σ(θ) = 1/(Δu cos²θ), i.e. the projected-angle pdf p_σ⊥ = W_e: a camera ray's
weight W_e cos θ / p_σ is exactly 1.

Thin lens of width a (perpendicular to d, centred on c), focused at distance F.
A lens point l = c + v r and an image point u define the ray from l toward the
focus-plane point q = c + F (d + u r); its angle θ from d has tan θ = u − v/F.
The pixel value is the mean over the pixel and the lens,
I_j = (1/(Δu a)) ∫∫ L du dv.  With du = dθ/cos²θ at fixed v and
dθ = |cos θ_y| dA(y) / ‖y − l‖, this is the path integral with the camera vertex
x_k = l on the lens (arc length dv), the geometry term's cosine at the lens being
cos θ, and importance W_e(l, θ) = 1 / (a Δu cos³θ) for u = tan θ + v/F in the
pixel.  Sampling v uniformly (p_A = 1/a) and u uniformly in the pixel again gives a
camera-ray weight of exactly 1.  For a pinhole read a = 1 and a delta in position.
"""

import math

import numba

from .rng import uniform
from .scenedata import THIN_LENS


@numba.njit(cache=True)
def lens_area(sd):
    """a for a thin lens; 1 for a pinhole (whose position is a delta)."""
    return sd.cam_aperture if sd.cam_type == THIN_LENS else 1.0


@numba.njit(cache=True)
def camera_pdf_area(sd):
    """p_A of the camera vertex: 1/a on the lens; 1 (a delta) for a pinhole."""
    return 1.0 / lens_area(sd)


@numba.njit(cache=True)
def sample_lens_point(sd, state):
    """A uniformly chosen point on the lens (the pinhole itself for a pinhole)."""
    cx, cy = sd.cam_pos[0], sd.cam_pos[1]
    if sd.cam_type != THIN_LENS:
        return cx, cy
    v = (uniform(state) - 0.5) * sd.cam_aperture
    return cx + v * sd.cam_right[0], cy + v * sd.cam_right[1]


@numba.njit(cache=True)
def camera_sample_ray(sd, pixel, state):
    """A camera ray through ``pixel``.  Returns (ox, oy, wx, wy, pdf_area, pdf_angle).

    pdf_angle = 1/(Δu cos²θ) is the plane-angle density of the direction.
    """
    dx, dy = sd.cam_dir[0], sd.cam_dir[1]
    rx, ry = sd.cam_right[0], sd.cam_right[1]
    u = -sd.cam_tan_half + (pixel + uniform(state)) * sd.cam_du
    ox, oy = sample_lens_point(sd, state)
    if sd.cam_type == THIN_LENS:
        F = sd.cam_focus
        qx = sd.cam_pos[0] + F * (dx + u * rx)
        qy = sd.cam_pos[1] + F * (dy + u * ry)
        wx, wy = qx - ox, qy - oy
    else:
        wx, wy = dx + u * rx, dy + u * ry
    norm = math.sqrt(wx * wx + wy * wy)
    wx /= norm
    wy /= norm
    cos = wx * dx + wy * dy
    return ox, oy, wx, wy, camera_pdf_area(sd), 1.0 / (sd.cam_du * cos * cos)


@numba.njit(cache=True)
def camera_importance(sd, lx, ly, wx, wy):
    """W_e for the camera vertex at l (on the lens) looking along unit w.

    Returns (W_e, pixel): W_e = 1/(a Δu cos³θ) and the pixel the ray belongs to,
    or (0, −1) if it leaves through no pixel (behind the camera, outside the fov).
    """
    c = wx * sd.cam_dir[0] + wy * sd.cam_dir[1]
    if c <= 0.0:
        return 0.0, -1
    u = (wx * sd.cam_right[0] + wy * sd.cam_right[1]) / c
    if sd.cam_type == THIN_LENS:
        v = (lx - sd.cam_pos[0]) * sd.cam_right[0] + (ly - sd.cam_pos[1]) * sd.cam_right[1]
        u += v / sd.cam_focus
    x = (u + sd.cam_tan_half) / sd.cam_du
    if not (x >= 0.0 and x < sd.cam_pixels):
        return 0.0, -1
    return 1.0 / (lens_area(sd) * sd.cam_du * c * c * c), int(x)


@numba.njit(cache=True)
def camera_pdf_angle(sd, wx, wy):
    """p_σ(w) = 1/(Δu cos²θ) of a camera ray in direction w, 0 behind the camera."""
    c = wx * sd.cam_dir[0] + wy * sd.cam_dir[1]
    if c <= 0.0:
        return 0.0
    return 1.0 / (sd.cam_du * c * c)


@numba.njit(cache=True)
def intersect_lens(sd, ox, oy, wx, wy):
    """Distance along the unit ray (o, w) to the thin lens's front, inf if missed.

    Only rays travelling toward the camera (w·d < 0) can enter the lens.  Returns
    (t, lx, ly).
    """
    if sd.cam_type != THIN_LENS:
        return math.inf, 0.0, 0.0
    dx, dy = sd.cam_dir[0], sd.cam_dir[1]
    den = wx * dx + wy * dy
    if den >= 0.0:
        return math.inf, 0.0, 0.0
    t = ((sd.cam_pos[0] - ox) * dx + (sd.cam_pos[1] - oy) * dy) / den
    if not t > 0.0:
        return math.inf, 0.0, 0.0
    lx, ly = ox + t * wx, oy + t * wy
    v = (lx - sd.cam_pos[0]) * sd.cam_right[0] + (ly - sd.cam_pos[1]) * sd.cam_right[1]
    if abs(v) > 0.5 * sd.cam_aperture:
        return math.inf, 0.0, 0.0
    return t, lx, ly
