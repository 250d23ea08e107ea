"""Scene diagrams for slides: the scene, the camera, the lights and paths through them.

A diagram is drawn on a *canvas* ``supersample`` times larger than the figure and
shrunk with a Lanczos filter at the end, so that every line, dot and letter is
anti-aliased::

    canvas, tf = draw_scene(scene, size=(800, 600))          # canvas: 4 × (800, 600)
    draw_path(ImageDraw.Draw(canvas), tf, points, s=2)       # x_0 … x_k, technique s
    image = finish(canvas, tf)                               # 800 × 600, crisp

Lengths given to these functions (line widths, dot radii, font sizes, offsets) are in
pixels of the *finished* figure; ``tf.px`` turns them into canvas pixels.  World
points map to the finished figure with ``tf(p)`` and to the canvas with
``tf.canvas(p)`` (y up in the world, down in the image).

How the scene is drawn.  Diffuse surfaces are grey lines, thicker for a higher
albedo; mirrors are silver with hatching on their back; dielectrics light blue with
a tinted band on their back (the side that holds ``ior``); glossy surfaces gold.
Emitters glow yellow on the side(s) they emit from.  A point light is a small sun,
the camera a wedge as wide as its field of view (with the lens drawn across it for a
thin lens).  A path shows its light sub-path vertices x_0 … x_{s−1} in a warm colour,
its camera sub-path vertices x_s … x_k in a cool one, sampled edges solid with an
arrow in the direction they were sampled, and the connection edge x_{s−1} x_s dashed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw

from ..scene import Scene
from ..technique import subscript, vertex_name
from .page import BACKGROUND, INK, font

# --- colours (RGB) -------------------------------------------------------------------
LIGHT_PATH = (226, 112, 18)      # warm: vertices and edges of the light sub-path
CAMERA_PATH = (34, 102, 196)     # cool: vertices and edges of the camera sub-path
CONNECTION = (40, 40, 40)        # the dashed connection edge
GREYED = (178, 178, 176)         # a path that the technique cannot sample
DIFFUSE = (92, 92, 92)
MIRROR = (150, 158, 170)
DIELECTRIC = (96, 170, 226)
GLOSSY = (196, 146, 30)
EMITTER = (246, 196, 0)
EMITTER_EDGE = (196, 130, 0)
GLOW = (255, 214, 40)
CAMERA = (70, 86, 112)
CAMERA_FILL = (150, 176, 214)


@dataclass(frozen=True)
class Transform:
    """World → image: ``tf(p)`` in finished-figure pixels, ``tf.canvas(p)`` on the canvas.

    ``scale`` is figure pixels per world unit; the world window ``view`` =
    (xmin, ymin, xmax, ymax) is centred in ``size`` = (W, H) with y pointing up.
    """

    view: tuple[float, float, float, float]
    size: tuple[int, int]
    scale: float
    offset: tuple[float, float]
    supersample: int
    #: world points that labels keep away from (the camera's body), set by draw_scene
    keep_clear: tuple = ()

    def __call__(self, p) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        x = self.offset[0] + (p[..., 0] - self.view[0]) * self.scale
        y = self.offset[1] + (self.view[3] - p[..., 1]) * self.scale
        return np.stack([x, y], axis=-1)

    def canvas(self, p) -> np.ndarray:
        return self(p) * self.supersample

    def px(self, n: float) -> float:
        """A length in figure pixels, in canvas pixels."""
        return n * self.supersample

    def inverse(self, xy) -> np.ndarray:
        """Figure pixels → world."""
        xy = np.asarray(xy, dtype=float)
        x = self.view[0] + (xy[..., 0] - self.offset[0]) / self.scale
        y = self.view[3] - (xy[..., 1] - self.offset[1]) / self.scale
        return np.stack([x, y], axis=-1)

    def canvas_size(self) -> tuple[int, int]:
        return (self.size[0] * self.supersample, self.size[1] * self.supersample)


def make_transform(view, size, supersample: int = 4, margin: float = 16) -> Transform:
    """The transform that fits the world window ``view`` into ``size`` (figure px), centred."""
    xmin, ymin, xmax, ymax = (float(v) for v in view)
    W, H = size
    w = max(xmax - xmin, 1e-12)
    h = max(ymax - ymin, 1e-12)
    scale = min((W - 2 * margin) / w, (H - 2 * margin) / h)
    offset = ((W - w * scale) / 2, (H - h * scale) / 2)
    return Transform((xmin, ymin, xmax, ymax), (int(W), int(H)), float(scale), offset,
                     int(supersample))


def scene_view(scene: Scene, pad: float = 0.04) -> tuple[float, float, float, float]:
    """A world window around the scene's surfaces, lights and camera wedge."""
    lo, hi = scene.bounds()
    cam = scene.camera
    size = float(np.hypot(*(hi - lo)))
    wedge = _wedge(cam, size)
    pts = np.vstack([lo, hi, wedge])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    m = pad * float(np.hypot(*(hi - lo)))
    return (lo[0] - m, lo[1] - m, hi[0] + m, hi[1] + m)


def finish(canvas: Image.Image, tf: Transform) -> Image.Image:
    """The canvas shrunk to the figure's size (Lanczos), as RGB."""
    img = canvas.convert("RGB")
    if tf.supersample == 1:
        return img
    return img.resize(tf.size, Image.LANCZOS)


# --- the scene -----------------------------------------------------------------------

def draw_scene(scene: Scene, size=(800, 600), view=None, supersample: int = 4,
               margin: float = 16, background=BACKGROUND, camera: bool = True,
               lights: bool = True, wedge_length: float | None = None, backdrop=None):
    """Draw the scene; returns (canvas, transform).

    The canvas is ``supersample`` × ``size``; draw paths on it with
    :func:`draw_path` and shrink it with :func:`finish`.  ``view`` = (xmin, ymin,
    xmax, ymax) picks a world window (default: the whole scene and the camera),
    which lets a figure show a close-up (an inset) with the same styles.
    ``wedge_length`` is the length of the camera's fov wedge in world units
    (default: 13 % of the scene's diagonal).  ``backdrop`` = (image, (X0, X1, Y0, Y1)):
    a picture of that world rectangle (e.g. the plane's fluence) laid under the scene.
    """
    view = scene_view(scene) if view is None else view
    tf = make_transform(view, size, supersample, margin)
    canvas = Image.new("RGBA", tf.canvas_size(), tuple(background) + (255,))
    if backdrop is not None:
        _paste_backdrop(canvas, tf, *backdrop)
    lo, hi = scene.bounds()
    diag = float(np.hypot(*(hi - lo)))

    glow = Image.new("RGBA", canvas.size, (0, 0, 0, 0))
    gdraw = ImageDraw.Draw(glow)
    draw = ImageDraw.Draw(canvas)
    segments = []
    for shape in scene.shapes:
        a, b = shape.segments()
        for i in range(len(a)):
            segments.append((a[i], b[i], scene.materials[shape.materials[i]]))

    # glows and tinted bands go underneath every line
    for a, b, m in segments:
        n = _front_normal(a, b)
        if m.emission > 0:
            sides = {"both": (1, -1), "front": (1,), "back": (-1,)}[m.emission_side]
            for side in sides:
                _glow(gdraw, tf, a, b, side * n, width=14, color=GLOW)
        elif m.type == "dielectric":
            _band(gdraw, tf, a, b, -n, width=6, color=DIELECTRIC + (70,))
    canvas.alpha_composite(glow)
    draw = ImageDraw.Draw(canvas)

    for a, b, m in segments:
        n = _front_normal(a, b)
        if m.emission > 0:
            _line(draw, tf, a, b, 5.0, EMITTER_EDGE)
            _line(draw, tf, a, b, 3.0, EMITTER)
        elif m.type == "diffuse":
            _line(draw, tf, a, b, 1.5 + 3.5 * m.albedo, DIFFUSE)
        elif m.type == "mirror":
            _hatch(draw, tf, a, b, -n, spacing=7, length=6, width=1.2, color=MIRROR)
            _line(draw, tf, a, b, 3.0, MIRROR)
        elif m.type == "dielectric":
            _line(draw, tf, a, b, 2.2, DIELECTRIC)
        elif m.type == "glossy":
            _line(draw, tf, a, b, 1.5 + 3.0 * m.albedo, GLOSSY)

    if lights:
        for light in scene.lights:
            if light.intensity > 0:
                draw_sun(draw, tf, light.position)
    # labels keep clear of the surfaces (points every 10 figure px) and of the camera
    clear = []
    for a, b, _ in segments:
        n = max(1, int(np.hypot(*np.subtract(b, a)) * tf.scale / 10))
        clear.extend(tuple(a + (b - a) * (i / n)) for i in range(n + 1))
    if camera:
        draw_camera(canvas, tf, scene, wedge_length if wedge_length is not None else 0.13 * diag)
        body = np.asarray(scene.camera.position) - scene.camera.direction * 7 / tf.scale
        wedge = _wedge(scene.camera, 0.0, wedge_length if wedge_length is not None else 0.13 * diag)
        clear += [tuple(body), tuple(wedge.mean(axis=0))]
        for end in wedge[1:]:                     # along the wedge's two edges
            clear += [tuple(wedge[0] + (end - wedge[0]) * u) for u in (0.35, 0.7, 1.0)]
    from dataclasses import replace
    return canvas, replace(tf, keep_clear=tuple(clear))


def _paste_backdrop(canvas, tf, image, extent):
    """``image`` stretched over the world rectangle ``extent`` = (X0, X1, Y0, Y1)."""
    X0, X1, Y0, Y1 = extent
    (x0, y0), (x1, y1) = tf.canvas(np.array([[X0, Y1], [X1, Y0]]))
    w, h = max(1, int(round(x1 - x0))), max(1, int(round(y1 - y0)))
    canvas.paste(image.convert("RGB").resize((w, h), Image.BILINEAR), (int(round(x0)), int(round(y0))))


def _front_normal(a, b) -> np.ndarray:
    e = np.subtract(b, a)
    n = np.array([e[1], -e[0]])
    return n / np.hypot(*n)


def _line(draw, tf, a, b, width, color, cap: bool = True):
    pa, pb = tf.canvas(a), tf.canvas(b)
    w = tf.px(width)
    draw.line([tuple(pa), tuple(pb)], fill=color, width=max(1, round(w)))
    if cap:
        r = w / 2
        for p in (pa, pb):
            draw.ellipse([p[0] - r, p[1] - r, p[0] + r, p[1] + r], fill=color)


def _offset_quad(tf, a, b, n_world, d0, d1):
    """Canvas polygon of the band between offsets d0 and d1 (figure px) along n."""
    pa, pb = tf.canvas(a), tf.canvas(b)
    n = np.array([n_world[0], -n_world[1]])          # y flips on the image
    q = [pa + n * tf.px(d0), pb + n * tf.px(d0), pb + n * tf.px(d1), pa + n * tf.px(d1)]
    return [tuple(p) for p in q]


def _glow(gdraw, tf, a, b, n, width, color, steps: int = 12):
    for i in range(steps):
        d0 = width * i / steps
        d1 = width * (i + 1) / steps
        alpha = int(200 * (1 - (i + 0.5) / steps) ** 1.6)
        gdraw.polygon(_offset_quad(tf, a, b, n, d0, d1), fill=color + (alpha,))


def _band(gdraw, tf, a, b, n, width, color):
    gdraw.polygon(_offset_quad(tf, a, b, n, 0, width), fill=color)


def _hatch(draw, tf, a, b, n, spacing, length, width, color):
    """Short slanted ticks on the side n of the segment (the back of a mirror)."""
    pa, pb = tf.canvas(a), tf.canvas(b)
    e = pb - pa
    L = float(np.hypot(*e))
    if L <= 0:
        return
    u = e / L
    nn = np.array([n[0], -n[1]])
    tick = (nn * 0.8 + u * 0.6) * tf.px(length)
    count = max(1, int(L / tf.px(spacing)))
    for i in range(count + 1):
        p = pa + e * (i / count)
        draw.line([tuple(p), tuple(p + tick)], fill=color, width=max(1, round(tf.px(width))))


def draw_sun(draw, tf, position, radius: float = 7.0):
    """A point light: a yellow disc with rays."""
    c = tf.canvas(position)
    r = tf.px(radius)
    for i in range(8):
        a = i * math.pi / 4 + math.pi / 8
        d = np.array([math.cos(a), math.sin(a)])
        draw.line([tuple(c + d * r * 1.35), tuple(c + d * r * 2.05)], fill=EMITTER_EDGE,
                  width=round(tf.px(2)))
    draw.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=EMITTER, outline=EMITTER_EDGE,
                 width=round(tf.px(1.5)))


def _wedge(cam, diag, length=None) -> np.ndarray:
    L = 0.13 * diag if length is None else length
    d = cam.direction
    half = math.radians(cam.fov) / 2
    pts = [np.asarray(cam.position)]
    for sgn in (-1, 1):
        c, s = math.cos(sgn * half), math.sin(sgn * half)
        pts.append(np.asarray(cam.position) + L * np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]]))
    return np.array(pts)


def draw_camera(canvas, tf, scene: Scene, length: float):
    """The camera as a wedge as wide as its fov (``length`` world units long), and its lens."""
    cam = scene.camera
    wedge = tf.canvas(_wedge(cam, 0.0, length))
    layer = Image.new("RGBA", canvas.size, (0, 0, 0, 0))
    ImageDraw.Draw(layer).polygon([tuple(p) for p in wedge], fill=CAMERA_FILL + (110,))
    canvas.alpha_composite(layer)
    draw = ImageDraw.Draw(canvas)
    w = round(tf.px(1.6))
    draw.line([tuple(wedge[1]), tuple(wedge[0]), tuple(wedge[2])], fill=CAMERA, width=w,
              joint="curve")
    # the body: a small box behind the centre of projection
    c = tf.canvas(cam.position)
    d = np.array([cam.direction[0], -cam.direction[1]])
    r = np.array([cam.right[0], -cam.right[1]])
    bw, bl = tf.px(7), tf.px(11)
    body = [c - d * tf.px(2) + r * bw, c - d * tf.px(2) - r * bw, c - d * bl - r * bw, c - d * bl + r * bw]
    draw.polygon([tuple(p) for p in body], fill=CAMERA)
    if cam.type == "thin_lens":
        half = max(cam.aperture / 2 * tf.scale, 6.0)         # figure px, at least visible
        thick = tf.px(3.5)
        lens = []
        for i in range(25):                                  # a biconvex outline
            v = -1 + 2 * i / 24
            lens.append(c + r * tf.px(half) * v + d * thick * math.sqrt(max(0.0, 1 - v * v)))
        for i in range(25):
            v = 1 - 2 * i / 24
            lens.append(c + r * tf.px(half) * v - d * thick * math.sqrt(max(0.0, 1 - v * v)))
        draw.polygon([tuple(p) for p in lens], fill=DIELECTRIC, outline=CAMERA)


# --- paths ---------------------------------------------------------------------------

def _dashed(draw, p, q, color, width, dash, gap):
    e = q - p
    L = float(np.hypot(*e))
    if L <= 0:
        return
    u = e / L
    period = dash + gap
    n = max(1, int(round((L + gap) / period)))
    # stretch the pattern so that the edge starts and ends with a dash
    scale = (L + gap) / (n * period)
    for i in range(n):
        a = p + u * (i * period * scale)
        b = p + u * min(L, (i * period + dash) * scale)
        draw.line([tuple(a), tuple(b)], fill=color, width=max(1, round(width)))
        r = width / 2
        for c in (a, b):
            draw.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=color)


def _arrow(draw, p, q, color, size):
    """An arrowhead at the middle of p → q."""
    e = q - p
    L = float(np.hypot(*e))
    if L < 3.5 * size:
        return
    u = e / L
    v = np.array([-u[1], u[0]])
    tip = p + e * 0.5 + u * size * 0.6
    draw.polygon([tuple(tip), tuple(tip - u * size * 1.6 + v * size * 0.75),
                  tuple(tip - u * size * 1.6 - v * size * 0.75)], fill=color)


def path_note(s: int, k: int) -> str | None:
    """The label for a technique without a connection edge (s = 0 or t = 0)."""
    if s == 0:
        return "s = 0: no connection: the camera path hits the light"
    if s == k + 1:
        return "t = 0: no connection: the light path hits the lens"
    return None


def vertex_dot(draw, c, r, ring, color):
    """A path vertex: a dot of radius r (px) at canvas point c in a white ring of width ring."""
    draw.ellipse([c[0] - r - ring, c[1] - r - ring, c[0] + r + ring, c[1] + r + ring],
                 fill=(255, 255, 255))
    draw.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=color)


def draw_path(draw, tf: Transform, points, s: int, light_color=LIGHT_PATH,
              camera_color=CAMERA_PATH, connection_color=CONNECTION, width: float = 3.0,
              radius: float = 5.5, arrows: bool = True, labels: bool = True,
              label_size: int = 15, note: bool | str = True, note_at=None):
    """Draw the path x_0 … x_k (``points``, world) as technique s builds it.

    x_0 … x_{s−1} come from the light sub-path (``light_color``), x_s … x_k from the
    camera sub-path (``camera_color``); sampled edges are solid with an arrow in the
    direction of sampling (away from the light, or away from the camera), the
    connection edge x_{s−1} x_s is dashed.  s = 0 and t = 0 (s = k + 1) have no
    connection edge; ``note`` then writes that in the canvas's top-left corner (or
    at ``note_at``, figure px); a string replaces the text, False omits it.
    ``labels`` names the vertices x₀ … xₖ.  Sizes are figure pixels.
    """
    P = tf.canvas(np.asarray(points, dtype=float))
    k = len(P) - 1
    if not 0 <= s <= k + 1:
        raise ValueError(f"technique s must be in 0 … {k + 1}, got {s}")
    w = tf.px(width)
    for i in range(k):
        p, q = P[i], P[i + 1]
        if i == s - 1:                                   # the connection x_{s−1} x_s
            _dashed(draw, p, q, connection_color, w * 0.85, tf.px(8), tf.px(5))
            continue
        light_side = i + 1 < s
        color = light_color if light_side else camera_color
        draw.line([tuple(p), tuple(q)], fill=color, width=max(1, round(w)))
        if arrows:
            a, b = (p, q) if light_side else (q, p)
            _arrow(draw, a, b, color, tf.px(6.5))
    r = tf.px(radius)
    ring = tf.px(1.6)
    for i in range(k + 1):
        vertex_dot(draw, P[i], r, ring, light_color if i < s else camera_color)
    if labels:
        f = font(round(tf.px(label_size)))
        placed = list(tf.canvas(np.asarray(tf.keep_clear, float))) if tf.keep_clear else []
        for i in range(k + 1):
            c = _label_spot(P, i, tf.px(radius + label_size * 0.85), placed, tf.px(label_size))
            placed.append(c)
            color = light_color if i < s else camera_color
            _text_halo(draw, tuple(c), vertex_name(i), f, color, tf.px(2))
    text = path_note(s, k) if note is True else (note or None)
    if text:
        f = font(round(tf.px(14)))
        at = tf.px(np.asarray(note_at, float)) if note_at is not None else (tf.px(10), tf.px(8))
        draw.text(tuple(at), text, font=f, fill=INK)
    return text


def _label_spot(P, i, offset, avoid, size):
    """A spot for vertex i's label: clear of the path's edges and of ``avoid`` points.

    Tries 16 directions around the vertex; prefers the one pointing away from the
    vertex's neighbours when several are equally clear.
    """
    k = len(P) - 1
    away = np.zeros(2)
    for j in (i - 1, i + 1):
        if 0 <= j <= k:
            e = P[i] - P[j]
            L = np.hypot(*e)
            if L > 0:
                away += e / L
    away = away / np.hypot(*away) if np.hypot(*away) > 1e-9 else np.array([0.0, -1.0])
    best, best_score = None, -np.inf
    for a in np.arange(16) * (np.pi / 8):
        u = np.array([math.cos(a), math.sin(a)])
        c = P[i] + u * offset
        clear = np.inf
        for j in range(k):
            clear = min(clear, _seg_dist(c, P[j], P[j + 1]))
        for q in avoid:
            clear = min(clear, float(np.hypot(*(c - q))) - 0.3 * size)
        score = min(clear, 1.2 * size) + 0.15 * size * float(u @ away)
        if score > best_score:
            best, best_score = c, score
    return best


def _seg_dist(p, a, b) -> float:
    e = b - a
    ee = float(e @ e)
    t = 0.0 if ee == 0 else min(1.0, max(0.0, float((p - a) @ e) / ee))
    return float(np.hypot(*(a + t * e - p)))




def _text_halo(draw, xy, text, f, color, halo):
    draw.text(xy, text, font=f, fill=color, anchor="mm", stroke_width=max(1, round(halo)),
              stroke_fill=BACKGROUND)


def legend(draw, xy, items, size: int = 15, tf: Transform | None = None):
    """A one-line legend: items are (kind, colour, text) with kind 'dot', 'line' or 'dash'.

    Drawn at figure px ``xy`` on a finished image (``tf`` None) or on a canvas.
    Returns the x where it ends.
    """
    k = (lambda v: v) if tf is None else tf.px
    f = font(round(k(size)))
    x, y = k(xy[0]), k(xy[1])
    for kind, color, text in items:
        if kind == "dot":
            r = k(size * 0.36)
            draw.ellipse([x, y - r, x + 2 * r, y + r], fill=color)
            x += 2 * r + k(6)
        elif kind == "line":
            draw.line([(x, y), (x + k(28), y)], fill=color, width=round(k(3)))
            x += k(34)
        elif kind == "dash":
            for i in range(3):
                draw.line([(x + k(11) * i, y), (x + k(11) * i + k(7), y)], fill=color,
                          width=round(k(2.6)))
            x += k(38)
        draw.text((x, y), text, font=f, fill=INK, anchor="lm")
        x += f.getlength(text) + k(22)
    return x


def scene_thumbnail(ax, scene: Scene, size=(360, 360)):
    """The scene diagram in a matplotlib axes, or its name if drawing fails."""
    try:
        canvas, tf = draw_scene(scene, size=size)
        ax.imshow(np.asarray(finish(canvas, tf)))
    except Exception as e:  # the diagram is a courtesy; a figure without it still makes its point
        ax.text(0.5, 0.5, f"{scene.name}\n(diagram unavailable: {type(e).__name__})", ha="center",
                va="center", transform=ax.transAxes)
    ax.set_xticks([])
    ax.set_yticks([])
    for side in ax.spines.values():
        side.set_visible(False)


__all__ = ["Transform", "draw_path", "draw_scene", "finish", "legend", "make_transform",
           "path_note", "scene_thumbnail", "scene_view", "subscript", "vertex_name",
           "LIGHT_PATH", "CAMERA_PATH", "CONNECTION", "GREYED"]
