"""A browser's side of matplotlib's webagg protocol, the one ipympl's canvas speaks.

ipympl's ``Canvas`` is a ``FigureCanvasWebAggCore``: the kernel draws into an Agg buffer
and sends the page *frames*, PNGs of the whole figure, each either ``full`` or a
``diff`` (the changed pixels, fully transparent elsewhere).  A ``draw_idle`` does not
draw: it sends the page a ``draw`` event, and the page asks for the drawing with a
``draw`` message when it is not already waiting for a frame.  :class:`WebAggPage` plays
the page: it answers the draw events (at :meth:`tick`, as a browser's next turn of its
event loop would), keeps the frames with the time each was handed over, and composes
them as the page's canvas does (a full frame replaces it, a diff is drawn over it), so
that what a notebook would show can be compared with a whole draw of the figure.

What it leaves out is the wire and the browser: sending the PNG to it, decoding and
painting it (the real-browser test, tests/test_inspector_real.py, has those).
"""

from __future__ import annotations

import io
import time

import numpy as np
from matplotlib.backend_bases import TimerBase


class Ticks(TimerBase):
    """A timer that schedules nothing: the caller's loop fires it (as the benchmark's
    ``_loop`` does), where a notebook's would be the kernel's event loop."""

    def _timer_start(self):
        pass

    def _timer_stop(self):
        pass


class WebAggPage:
    """The page of a figure drawn on a webagg canvas: ``WebAggPage(fig)`` gives ``fig`` a
    ``FigureCanvasWebAggCore`` and its manager, and connects to them; the canvas's timers
    are :class:`Ticks`.

    ``frames``: (perf_counter when handed over, "full" or "diff", PNG bytes);
    ``on_frame``: called with no argument as each frame arrives.
    """

    def __init__(self, fig, on_frame=None):
        from matplotlib.backends.backend_webagg_core import (FigureCanvasWebAggCore,
                                                             FigureManagerWebAgg)
        self.canvas = FigureCanvasWebAggCore(fig)
        self.canvas.new_timer = Ticks       # no event loop here but the caller's
        self.manager = FigureManagerWebAgg(self.canvas, 0)
        self.mode = "full"
        self.frames: list = []
        self.on_frame = on_frame
        self._waiting = False         # a draw was asked for and its frame has not come
        self._want_draw = False
        self.manager.add_web_socket(self)
        # what mpl.js sends when its socket opens (the refresh asks for a full frame)
        self.canvas.handle_event({"type": "send_image_mode"})
        self.canvas.handle_event({"type": "refresh"})

    # --- what the kernel sends the page ---------------------------------------------------

    def send_json(self, content):
        kind = content.get("type")
        if kind == "draw" and not self._waiting:
            self._want_draw = True
        elif kind == "image_mode":
            self.mode = content["mode"]

    def send_binary(self, data):
        self.frames.append((time.perf_counter(), self.mode, bytes(data)))
        self._waiting = False
        if self.on_frame is not None:
            self.on_frame()

    # --- what the page sends the kernel ---------------------------------------------------

    @property
    def busy(self) -> bool:
        """Whether the page has a draw request to send."""
        return self._want_draw

    def tick(self):
        """The page's turn: ask for the drawing that a draw event announced."""
        if self._want_draw:
            self._want_draw = False
            self._waiting = True
            self.canvas.handle_event({"type": "draw"})

    def shown(self) -> np.ndarray:
        """The page's canvas now, (H, W, 3) uint8: every frame composed in order."""
        from PIL import Image
        page = None
        for _, mode, data in self.frames:
            rgba = np.asarray(Image.open(io.BytesIO(data)).convert("RGBA"))
            if page is None or mode == "full" or rgba.shape != page.shape:
                page = rgba.copy()
            else:
                over = rgba[..., 3] > 0
                page[over] = rgba[over]
        return page[..., :3]
