"""Where the inspector's panels go, for a figure of a given size in pixels.

No matplotlib here: :func:`compute_layout` turns the canvas size (pixels and dpi), the
number of technique rows and the lengths of the text panels into rectangles, a font
size and a line height, so that a 1000-px-wide notebook cell, a 1280 × 720 window and a
1920 × 1080 one, at any path length up to 16, all show every panel whole.

The figure has two columns under a header (the title, the legend):

    ┌ title ·························································· status ┐
    │ legend                                                                   │
    ├──────────── left ───────────┬─────────────────── right ──────────────────┤
    │                             │ row labels │ strips: combined, then f/p_s   │
    │   scene (paths, lights,     │            │ and share for every technique  │
    │   the pixel's cone)         │            │                                │
    │                             ├────────────┴───────┬────────────────────────┤
    │ sliders: k, spp, light size │ pixel table        │ path table             │
    │ MIS radio  │ help (keys)    │                    │                        │
    └─────────────────────────────┴────────────────────┴────────────────────────┘

The font size is the largest (up to :data:`MAX_FONT` pt) at which both columns fit their
lines: the right column needs the strips (:data:`GROUP_LINES` lines per technique) above
the tables (one line per technique, plus headers), the left one a usable scene above the
controls.  Widths are counted in characters of the monospace table font (a DejaVu Sans
Mono character is 0.602 em wide).
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: font sizes in points: the base (tables, labels) is clipped to this range
MIN_FONT, MAX_FONT = 6.0, 12.0
#: line height / font size
LEADING = 1.42
#: DejaVu Sans Mono advance width / font size
MONO_EM = 0.602
#: height of one strip group (f/p_s row and share row, or the combined image) in lines
GROUP_LINES = 2.3
#: characters the two tables need across the right column (the strip labels sit above
#: the pixel table, beside the strips)
TABLE_CHARS = 47 + 47
LABEL_CHARS = 17
#: characters the left column's controls need (MIS radio + help)
HELP_CHARS = 13.5 + 34
#: lines the scene needs at least (a square of about this many lines)
SCENE_LINES = 12


@dataclass
class Layout:
    """Panel rectangles in figure fractions [x0, y0, width, height] (y up), and sizes.

    ``font`` is the base font size (points), ``line`` the line height in pixels;
    ``table_line`` the line height as a fraction of a table's axes height, ``help_line``
    of the help axes', ``label_width`` the strip labels' width as a fraction of the strip
    axes' width.  ``boxes`` names every rectangle (for checks).
    """

    width: int
    height: int
    dpi: float
    font: float
    line: float
    rects: dict = field(default_factory=dict)
    table_line: float = 0.0
    help_line: float = 0.0
    mis_line: float = 0.0
    label_width: float = 0.0

    def __getitem__(self, name):
        return self.rects[name]

    def pixels(self, name):
        """Rectangle ``name`` in pixels (x0, y0, x1, y1), y up."""
        x, y, w, h = self.rects[name]
        return (x * self.width, y * self.height, (x + w) * self.width, (y + h) * self.height)


def table_lines(n_techniques: int) -> float:
    """Lines of the taller table (the path table): title, value, header, rows, Σ, note."""
    return n_techniques + 5.6


def compute_layout(width: int, height: int, dpi: float, n_techniques: int,
                   help_lines: int, mis_options: int) -> Layout:
    """The layout of a ``width`` × ``height`` px canvas at ``dpi`` for ``n_techniques`` rows."""
    W, H = float(width), float(height)
    px = dpi / 72.0                                  # pixels per point
    left_frac = 0.34 if W / H < 1.45 else 0.36

    # lines each column needs, at one line per unit
    header = 2.7
    right_lines = header + 1.4 + (n_techniques + 1) * GROUP_LINES + 2.4 + table_lines(n_techniques) + 0.6
    controls = 3 * 1.75 + max(help_lines * 1.12 + 1.3, (mis_options + 1) * 1.3) + 0.5
    left_lines = header + SCENE_LINES + controls
    font_h = H / (max(right_lines, left_lines) * LEADING * px)
    char_w = MONO_EM * px                            # a character per point of font
    font_w_right = (W * (1 - left_frac) - 24) / (TABLE_CHARS * char_w)
    font_w_left = (W * left_frac - 16) / (HELP_CHARS * char_w)
    font = max(MIN_FONT, min(MAX_FONT, font_h, font_w_right, font_w_left))
    L = LEADING * font * px                          # line height, px
    ch = char_w * font                               # character width, px
    m = 0.6 * L                                      # margin

    def rect(x0, y_top, x1, y_bottom):
        """Pixels, y down from the top → figure fractions, y up."""
        return [x0 / W, 1 - y_bottom / H, (x1 - x0) / W, (y_bottom - y_top) / H]

    out = Layout(width=int(W), height=int(H), dpi=float(dpi), font=float(font), line=float(L))
    top = header * L
    split = round(W * left_frac)

    # right column: the tables at the bottom, the strips above them
    table_h = table_lines(n_techniques) * L
    table_top = H - m - table_h
    right_x0 = split + m
    label_w = LABEL_CHARS * ch * 0.92
    strip_x0 = right_x0 + label_w
    strip_top = top + 1.4 * L                       # room for the exposure and the colour bar
    strip_bottom = table_top - 2.4 * L              # room for the pixel ticks and "pixel j"
    out.rects["strips"] = rect(strip_x0, strip_top, W - m, strip_bottom)
    est_w = (W - m - right_x0) * 47 / TABLE_CHARS
    out.rects["pixel_table"] = rect(right_x0, table_top, right_x0 + est_w - m, H - m)
    out.rects["path_table"] = rect(right_x0 + est_w, table_top, W - m, H - m)
    out.table_line = L / table_h
    out.label_width = label_w / (W - m - strip_x0)

    # left column: the controls at the bottom, the sliders above them, the scene on top
    help_h = max(help_lines * 1.12 + 1.3, (mis_options + 1) * 1.3) * L
    help_top = H - m - help_h
    mis_w = 13.5 * ch
    out.rects["mis"] = rect(m, help_top, m + mis_w, help_top + (mis_options + 1) * 1.3 * L)
    out.rects["help"] = rect(m + mis_w + m, help_top, split - m, H - m)
    out.help_line = 1.12 * L / help_h
    out.mis_line = L / ((mis_options + 1) * 1.3 * L)
    slider_label = 8.5 * ch
    slider_h = 1.0 * L
    y = help_top - 0.6 * L
    for name in ("size", "spp", "length"):
        y_top = y - slider_h
        out.rects[name] = rect(m + slider_label, y_top, split - m - 13 * ch, y)
        y = y_top - 0.75 * L
    scene_bottom = y - 0.2 * L
    out.rects["scene"] = rect(m, top + 0.3 * L, split - m, scene_bottom)
    return out


def overlaps(layout: Layout, names=None) -> list[tuple[str, str]]:
    """Pairs of rectangles that overlap (sharing an edge is fine)."""
    names = list(layout.rects) if names is None else list(names)
    out = []
    for i, a in enumerate(names):
        ax0, ay0, ax1, ay1 = layout.pixels(a)
        for b in names[i + 1:]:
            bx0, by0, bx1, by1 = layout.pixels(b)
            if min(ax1, bx1) - max(ax0, bx0) > 0.5 and min(ay1, by1) - max(ay0, by0) > 0.5:
                out.append((a, b))
    return out
