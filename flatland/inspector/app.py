"""The live inspector: an :class:`InspectorState`, its view, its widgets and its events.

In a notebook (JupyterLab with ipympl)::

    %matplotlib widget
    import flatland; ins = flatland.inspect("cornell", length=3)

In a script: ``flatland.inspect(scene).show()`` (a desktop window), or on the command
line ``flatland inspect SCENE``; headless, :func:`screenshot` saves a PNG.

Mouse and keys (listed in the figure's help panel, :data:`flatland.inspector.view.HELP`):
click a strip pixel to select it (a technique's rows, or their label, also select the
technique; the combined strip selects all of them); drag a light; scroll over a light
(or the light-size slider) to resize it, over the other sliders to step them; n / →
and p / ← for the next and previous path; ] / [ for the pixel to the right / left;
0 … 9 select technique s, a all of them; e re-exposes the strips; m turns VCM (vertex
merging, radius ``merge=`` or --merge R) on and off.

matplotlib's own keys would clash (p is its pan mode, after which dragging pans the
scene; ← / → are back / forward): for this figure the inspector disconnects
matplotlib's key handler and passes on only the keys that do not clash — save (s,
ctrl+s), full screen (f, ctrl+f), close (q, ctrl+w) and copy (ctrl+c).  The axes are
not navigable, so the toolbar's pan and zoom leave them alone too.

Responsiveness: every handler changes the state and marks the view dirty; a single
timer does the work — it applies the latest light position of a drag (the motions in
between are dropped), renders progressive passes for a time budget, and updates the
artists and asks for a draw only when the previous draw has reached the screen.  With
nothing left to do the timer stops and nothing draws: the kernel goes idle.  A change
that restarts the render is drawn by the timer with its first passes (a render that
would end soon after is drawn once, finished), the image before the pixel's paths; a
click draws at once, with the paths of the pixel's first batch of sub-path pairs (the
larger batch, where a technique found none, follows at the next tick).  A draw redraws
only the changed panels over a cached background (every Agg canvas: Tk, Qt, Agg and
ipympl's, where the blit is sent as one diff frame, :mod:`flatland.inspector.frames`);
the texts are drawn from cached glyphs (:mod:`flatland.inspector.text`).
:class:`Inspector`'s ``click_pixel``, ``drag_light``, ``scroll_light``, ``press_key``,
``set_length`` … drive the same handlers with synthesized events, for tests, scripted
figures and the benchmark (:mod:`flatland.bench.inspector`).
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.backend_bases import KeyEvent, MouseEvent, key_press_handler
from matplotlib.widgets import RadioButtons, Slider

from ..errors import SceneError
from ..kernels.mis import HEURISTICS
from .frames import sends_frames, use_fast_frames
from .state import InspectorState
from .view import ACCENT, BG, COOL, FG, InspectorView

#: matplotlib keymaps whose keys the inspector passes on (the rest would clash)
PASSED_KEYMAPS = ("keymap.save", "keymap.fullscreen", "keymap.quit", "keymap.copy",
                  "keymap.quit_all")
#: window size (inches at 100 dpi) of a desktop window and of a notebook cell
WINDOW_SIZE = (16, 9)
NOTEBOOK_SIZE = (9.6, 8.4)


def in_notebook() -> bool:
    """Whether matplotlib draws into ipympl widgets (``%matplotlib widget``)."""
    return "ipympl" in matplotlib.get_backend() or matplotlib.get_backend() == "widget"


def _inline() -> bool:
    return "inline" in matplotlib.get_backend()


def can_blit(canvas) -> bool:
    """Whether the inspector blits on ``canvas``: every Agg canvas can (it has
    ``copy_from_bbox`` and ``restore_region``), Tk's, Qt's, Agg's own and the webagg
    canvas that ipympl draws on.

    matplotlib does not advertise blitting on webagg (``supports_blit`` is False there)
    because its widgets' blitting misbehaved in notebooks; the inspector's blit is its
    own — restore the changed panels, draw their artists, send one frame — and the
    frames a browser receives are checked against a whole draw
    (tests/test_inspector_frames.py, and in a real browser tests/test_inspector_real.py).
    """
    return hasattr(canvas, "copy_from_bbox") and hasattr(canvas, "restore_region")


class Inspector:
    """The live inspector: ``Inspector(scene, length=3, technique=None, mis="balance", spp=1024)``.

    ``scene``: a :class:`flatland.Scene` or a built-in name.  ``.state``, ``.view``,
    ``.fig``.  ``live=False`` never starts the timer (call :meth:`refine`; motions apply
    at once), as in headless use.  Making one never displays it: :meth:`show` does,
    once (:func:`inspect` makes one and shows it).
    """

    SPP_LOG2 = (0, 14)

    def __init__(self, scene, length: int = 3, technique=None, mis: str = "balance",
                 spp: int = 1024, seed: int = 0, beta: float = 2.0, pixel=None, fig=None,
                 figsize=None, dpi: float | None = None, max_length: int = 8, live: bool = True,
                 blit: bool | None = None, **state_options):
        if isinstance(scene, str):
            from ..scene import load_scene
            scene = load_scene(scene)
        self.state = InspectorState(scene, length=length, technique=technique, mis=mis, spp=spp,
                                    seed=seed, beta=beta, pixel=pixel, **state_options)
        self.max_length = max(int(max_length), self.state.length)
        if fig is None:
            if figsize is None:
                figsize = NOTEBOOK_SIZE if in_notebook() else WINDOW_SIZE
            with plt.ioff():        # shown by show(), once: never by pyplot on its own
                fig = plt.figure(figsize=figsize, dpi=dpi or 100, facecolor=BG)
        self.fig = fig
        self.view = InspectorView(self.state, fig, mis_options=len(HEURISTICS))
        self.live = live
        # live, a click shows the pixel's first batch of paths and the timer draws the larger
        # batch (if some technique found none) after it: a click answers at once
        self.state.quick_paths = live
        self._drag = None
        self._pending_move = None       # the latest light position of a drag, not yet rendered
        self._syncing = False
        self._shown = False
        self._dirty = True
        self._draw_pending = False
        self._draw_requested = None
        self.draw_seconds = 0.0         # request → drawn, of the latest draw
        self.draws = 0                  # completed draws (draw_event), for the benchmark
        self.blits = 0                  # of which blits of the dynamic artists only
        #: the latest completed draws: (perf_counter, spp shown, render revision, paths shown)
        self.draw_log = deque(maxlen=64)
        self._picture = None             # what the requested draw shows (for draw_log)
        self._picture_revision = None   # the render revision the latest picture showed
        # blit=False draws the whole figure every time (for the benchmark and the tests)
        can = can_blit(fig.canvas)
        self.blit = can if blit is None else bool(blit) and can
        self._one_blit = sends_frames(fig.canvas)
        self.fast_frames = use_fast_frames(fig.canvas)
        self._background = None
        self._background_key = None
        self.drag_render_seconds: list[float] = []   # first-pass times during drags
        self._make_widgets()
        canvas = self.fig.canvas
        self._take_keys(canvas)
        self._cids = [canvas.mpl_connect("button_press_event", self._on_press),
                      canvas.mpl_connect("motion_notify_event", self._on_motion),
                      canvas.mpl_connect("button_release_event", self._on_release),
                      canvas.mpl_connect("scroll_event", self._on_scroll),
                      canvas.mpl_connect("key_press_event", self._on_key),
                      canvas.mpl_connect("resize_event", self._on_resize),
                      canvas.mpl_connect("draw_event", self._on_draw)]
        self.timer = canvas.new_timer(interval=self.TICK_MS)
        self.timer.add_callback(self._on_timer)
        # the first tick after a start, sooner: a timer of its own, firing once (changing a
        # running timer's interval is not honoured by every backend)
        self.first_tick = canvas.new_timer(interval=self.FIRST_TICK_MS)
        self.first_tick.single_shot = True
        self.first_tick.add_callback(self._on_timer)
        self._first_pending = False
        self._timer_running = False
        self.redraw()
        self._kick()

    def __repr__(self):
        st = self.state
        return (f"<flatland Inspector: {st.scene.name}, length {st.length}, pixel {st.pixel}, "
                f"{st.rendered_spp}/{st.spp} spp>")

    # --- keys ---------------------------------------------------------------------------------

    def _take_keys(self, canvas):
        """Disconnect matplotlib's key handler from this figure (see the module docstring)."""
        manager = getattr(canvas, "manager", None)
        cid = getattr(manager, "key_press_handler_id", None)
        if cid is not None:
            canvas.mpl_disconnect(cid)
            manager.key_press_handler_id = None

    def _pass_on_key(self, event):
        """matplotlib's handler, with only the keymaps that do not clash."""
        blocked = {k: [] for k in matplotlib.rcParams if k.startswith("keymap.")
                   and k not in PASSED_KEYMAPS}
        with matplotlib.rc_context(blocked):
            key_press_handler(event, self.fig.canvas, getattr(self.fig.canvas, "toolbar", None))

    # --- widgets ------------------------------------------------------------------------------

    def _make_widgets(self):
        v, st = self.view, self.state
        style = dict(color=COOL, track_color=(0.88, 0.88, 0.86), initcolor="none")
        self.length_slider = Slider(v.length_ax, "length k", 1, self.max_length, valinit=st.length,
                                    valstep=1, valfmt="%d", **style)
        self.spp_slider = Slider(v.spp_ax, "spp", *self.SPP_LOG2,
                                 valinit=round(math.log2(st.spp)), valstep=1, **style)
        lo, hi = self._size_range()
        size0 = st.lights[0].size if st.lights else 0.0
        self.size_slider = Slider(v.size_ax, "light size", lo, hi, valinit=self._size_to_slider(size0),
                                  **style)
        if not st.lights:
            self.size_slider.set_active(False)
        self.length_slider.on_changed(self._on_length)
        self.spp_slider.on_changed(self._on_spp)
        self.size_slider.on_changed(self._on_size)
        names = list(HEURISTICS)
        # useblit=False: under ipympl a blitting RadioButtons redraws the figure without end
        self.mis_radio = RadioButtons(v.mis_ax, names, active=names.index(st.mis),
                                      activecolor=ACCENT, useblit=False)
        self.mis_radio.on_clicked(self._on_mis)
        self._mis_title = v.mis_ax.text(0, 1, "MIS heuristic", transform=v.mis_ax.transAxes,
                                        va="top", color=FG, weight="bold")
        self._style_widgets()
        self._sync_widgets()

    def _style_widgets(self):
        """Font sizes and the radio buttons' places, for the current layout."""
        v = self.view
        fs, L = v.layout.font, v.layout
        for s in (self.length_slider, self.spp_slider, self.size_slider):
            s.label.set_fontsize(fs)
            s.valtext.set_fontsize(fs)
        self._mis_title.set_fontsize(fs)
        n = len(self.mis_radio.labels)
        ys = [1 - (1.5 + i * 1.3) * L.mis_line for i in range(n)]
        for lab, y in zip(self.mis_radio.labels, ys):
            lab.set_fontsize(fs)
            lab.set_position((0.2, y))
        self.mis_radio._buttons.set_offsets(np.column_stack([np.full(n, 0.08), ys]))
        self.mis_radio._buttons.set_sizes(np.full(n, (0.8 * fs) ** 2))
        self._widget_layout = v._layout_key

    def _size_range(self):
        D = self.view.size
        return math.log10(D / 2000), math.log10(D / 2)

    def _size_to_slider(self, size):
        lo, hi = self._size_range()
        return lo if size <= 0 else float(np.clip(math.log10(size), lo, hi))

    def _slider_to_size(self, v):
        lo, _ = self._size_range()
        return 0.0 if v <= lo + 1e-9 else 10 ** v

    def _sync_widgets(self):
        """Widgets show the state (without firing their callbacks)."""
        was = self._syncing
        self._syncing = True
        try:
            if self._widget_layout != self.view._layout_key:
                self._style_widgets()
            if round(self.length_slider.val) != self.state.length:
                self.length_slider.set_val(self.state.length)
            self.spp_slider.valtext.set_text(f"{self.state.spp}")
            if self.mis_radio.value_selected != self.state.mis:
                self.mis_radio.set_active(list(HEURISTICS).index(self.state.mis))
            if self.state.lights:
                size = self.state.lights[self.view.active_light].size
                if abs(self._slider_to_size(self.size_slider.val) - size) > 1e-12 * (1 + size):
                    self.size_slider.set_val(self._size_to_slider(size))
                self.size_slider.valtext.set_text("point" if size == 0 else f"{size:.3g}")
            else:
                self.size_slider.valtext.set_text("no light")
        finally:
            self._syncing = was

    # --- drawing: coalesced ----------------------------------------------------------------------

    def redraw(self, groups=None, paths: bool = True):
        """Update the artists and show them now (handlers call :meth:`_touch` instead).

        ``groups``: the panels that changed (:data:`InspectorView.GROUPS`), or None for all:
        when blitting, only their regions are drawn again.  ``paths=False``: paths that a
        change dropped are left out, not sampled (:meth:`InspectorView.update`).
        """
        st = self.state
        self.view.update(paths=paths)
        self._set_animated(self.blit)   # before a widget's own draw_idle draws the figure
        self._sync_widgets()
        self._dirty = False
        self._picture_revision = st.revision
        self._picture = (st.rendered_spp, st.revision, st.has_pixel_paths)
        self._request_draw(groups)

    def _drawn(self):
        now = time.perf_counter()
        if self._draw_requested is not None:
            self.draw_seconds = now - self._draw_requested
        self._draw_requested = None
        self.draws += 1
        if self._picture is not None:
            self.draw_log.append((now, *self._picture))

    def _request_draw(self, groups=None):
        """Blit the changed artists over the cached background if the canvas can and nothing
        else changed since it was cached; else ask for a full draw when idle."""
        self._draw_requested = time.perf_counter()
        if self.blit and self._background is not None \
                and self._background_key == self._background_now():
            self._set_animated(True)
            self._blit_dynamic(groups)
            self.blits += 1
            self._drawn()
            return
        self._draw_pending = True
        self._set_animated(self.blit)
        self.fig.canvas.draw_idle()

    def _background_now(self):
        """What a cached background must have been drawn with: the static artists, the
        canvas's size and dpi (ipympl changes them on a resize or a high-density screen)."""
        return (self.view.layout_revision(), self.fig.canvas.get_width_height(physical=True),
                self.fig.dpi)

    def _set_animated(self, flag: bool):
        for a in self.view.dynamic_artists():
            a.set_animated(flag)

    def _blit_dynamic(self, groups=None, restore: bool = True):
        """Restore each group's region from the background, draw its artists, blit it."""
        canvas = self.fig.canvas
        dynamic = self.view.dynamic_groups()
        names = self.view.GROUPS if groups is None else groups
        H = canvas.get_width_height(physical=True)[1]
        for name in names:
            x0, y0, x1, y1 = self.view.group_region(name)
            if restore:
                # restore_region's box counts y down from the top; xy is an offset (none)
                box = (max(0, int(math.floor(x0))), max(0, int(math.floor(H - y1))),
                       int(math.ceil(x1)), int(math.ceil(H - y0)))
                canvas.restore_region(self._background, bbox=box, xy=(0, 0))
            for a in dynamic[name]:
                if a.get_visible():
                    self.fig.draw_artist(a)
        if groups is None or not restore or self._one_blit:
            canvas.blit(self.fig.bbox)
        else:
            from matplotlib.transforms import Bbox
            for name in names:
                x0, y0, x1, y1 = self.view.group_region(name)
                canvas.blit(Bbox.from_extents(x0, y0, x1, y1))

    def _on_draw(self, event):
        """After a full draw (without the dynamic artists, when blitting): cache it, draw them."""
        if self.fig.canvas.is_saving():     # savefig's own draw, of every artist: not shown;
            self._background = None         # at another dpi (or transparent) it leaves the
            return                          # canvas a new, blank buffer: draw whole next
        if self.blit:
            canvas = self.fig.canvas
            dynamic = self.view.dynamic_artists()
            if all(a.get_animated() for a in dynamic):     # a clean background: keep it
                self._background = canvas.copy_from_bbox(self.fig.bbox)
                self._background_key = self._background_now()
            else:                                        # drawn in it: the next draw is whole
                self._background = None
            self._set_animated(True)
            self._blit_dynamic(restore=False)
        self._draw_pending = False
        self._drawn()

    #: light sub-paths behind the backdrop (about a second), and its width in cells
    BACKDROP_PATHS = 100_000
    BACKDROP_CELLS = 192

    def toggle_backdrop(self):
        """Key b: the plane's fluence (``flatland view``, lengths 1 … k, of the scene as it
        is now) under the scene, or off again."""
        if self.view.backdrop is not None:
            self.view.set_backdrop(None, None)
            return
        from ..figures.plane import auto_white, tone
        from ..integrators.plane import render_plane
        st, ax = self.state, self.view.scene_ax
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        W = self.BACKDROP_CELLS
        H = max(1, round(W * (y1 - y0) / (x1 - x0)))
        r = render_plane(st.scene, "fluence", 1, st.length, self.BACKDROP_PATHS, (W, H),
                         (x0, x1, y0, y1), seed=0)
        rgb = np.asarray(tone(r.image, auto_white([r.image])))
        self.view.set_backdrop(rgb[::-1], (x0, x1, y0, y1))   # row 0 of r is at the top

    def _touch(self):
        """The state changed: show it now, or (live) at the next tick if a draw is still on
        its way or the change restarted the render (the timer draws it with its first passes)."""
        if self.live and ((self._draw_pending and self._timer_running) or not self.state.passes):
            self._dirty = True
            self._kick()
            return
        self.redraw()
        self._kick()

    def _on_resize(self, event):
        if self.view.apply_layout():
            self.redraw()

    # --- handlers: each changes the state, then _touch ---------------------------------------

    def _on_length(self, val):
        if self._syncing:
            return
        self.state.set_length(int(round(val)))
        self._touch()
        self._kick()

    def _on_spp(self, val):
        if self._syncing:
            return
        self.state.set_spp(2 ** int(round(val)))
        self._touch()
        self._kick()

    def _on_size(self, val):
        if self._syncing or not self.state.lights:
            return
        self.state.set_light_size(self.view.active_light, self._slider_to_size(val))
        self._touch()
        self._kick()

    def _on_mis(self, label):
        if self._syncing:
            return
        self.state.set_mis(label)
        self._touch()
        self._kick()

    def _strip_hit(self, event):
        """(pixel or None, row or None) under an event over the strips or their labels, or None."""
        ax = self.view.strip_ax
        if event.x is None or event.y is None:
            return None
        bb = ax.bbox
        x0 = bb.x0 - self.view.layout.label_width * bb.width
        if not (x0 <= event.x <= bb.x1 and bb.y0 <= event.y <= bb.y1 + 0.5 * self.view.layout.line):
            return None
        on_label = event.x < bb.x0
        xd, yd = ax.transData.inverted().transform((max(event.x, bb.x0 + 0.01), event.y))
        P = self.state.n_pixels
        j = None if on_label else int(np.clip(math.floor(xd), 0, P - 1))
        row = next((r for r in self.view.strip_rows if r["y0"] - 0.04 <= yd <= r["y1"] + 0.04), None)
        if on_label and row is None:     # between a technique's two rows: still that technique
            group = int(math.floor(yd))
            row = next((r for r in self.view.strip_rows
                        if r["kind"] == "unweighted" and math.floor(r["y0"]) == group), None)
        return j, row

    def _light_tolerance(self):
        ax = self.view.scene_ax
        x0, x1 = ax.get_xlim()
        return 14 * (x1 - x0) / max(ax.bbox.width, 1)

    def _on_press(self, event):
        if event.button not in (1, None):
            return
        hit = self._strip_hit(event)
        if hit is not None:
            j, row = hit
            if j is not None:
                self.state.select_pixel(j)
            if row is not None:
                self.state.set_technique(row["s"])     # the combined strip: every technique
            self._touch()
            return
        if event.inaxes is self.view.scene_ax and event.xdata is not None:
            xy = np.array([event.xdata, event.ydata])
            i = self.state.light_at(xy, self._light_tolerance())
            if i is not None:
                self.view.active_light = i
                self._drag = dict(light=i, offset=np.asarray(self.state.lights[i].centre) - xy,
                                  budget=self.state.max_pairs, moved=False)
                self.state.max_pairs = min(self.state.max_pairs, 1024)   # keep dragging smooth
                self._sync_widgets()

    def _on_motion(self, event):
        if self._drag is None or event.inaxes is not self.view.scene_ax or event.xdata is None:
            return
        self._pending_move = np.array([event.xdata, event.ydata]) + self._drag["offset"]
        self._drag["moved"] = True
        if self.live:
            self._kick()            # the timer renders the latest position only
        else:
            self._apply_move()

    def _apply_move(self):
        """Move the dragged light to the latest position and render one first pass."""
        d, xy = self._drag, self._pending_move
        self._pending_move = None
        if d is None or xy is None:
            return
        self.state.move_light(d["light"], xy)
        self.state.step()
        self.drag_render_seconds.append(self.state.first_render_seconds)
        self.redraw()

    def _on_release(self, event):
        if self._drag is None:
            return
        d = self._drag
        if event.inaxes is self.view.scene_ax and event.xdata is not None:
            self._pending_move = np.array([event.xdata, event.ydata]) + d["offset"]
        here = np.asarray(self.state.lights[d["light"]].centre)
        if self._pending_move is not None and not np.allclose(self._pending_move, here,
                                                              rtol=0, atol=1e-12):
            self._apply_move()       # where the button came up, unless the light is there
        self._pending_move = None
        self._drag = None
        self.state.max_pairs = d["budget"]
        if d["moved"]:
            self.state.drop_pixel_paths()     # sampled again with the full pair budget
            self._touch()
        self._kick()

    def _on_scroll(self, event):
        st, v = self.state, self.view
        if event.inaxes is v.scene_ax and event.xdata is not None and st.lights:
            i = st.light_at((event.xdata, event.ydata), self._light_tolerance())
            if i is None:
                return
            v.active_light = i
            self._scale_light(i, event.step)
        elif event.inaxes is v.size_ax and st.lights:
            self._scale_light(v.active_light, event.step)
        elif event.inaxes is v.length_ax:
            st.set_length(int(np.clip(st.length + np.sign(event.step), 1, self.max_length)))
        elif event.inaxes is v.spp_ax:
            e = int(np.clip(round(math.log2(st.spp)) + np.sign(event.step), *self.SPP_LOG2))
            st.set_spp(2 ** e)
        else:
            return
        self._touch()
        self._kick()

    def _scale_light(self, i, step):
        size = self.state.lights[i].size
        lo = 10 ** self._size_range()[0]
        if size == 0:
            new = 4 * lo if step > 0 else 0.0
        else:
            new = size * 1.25 ** step
            new = 0.0 if new < lo else min(new, 10 ** self._size_range()[1])
        self.state.set_light_size(i, new)

    def _on_key(self, event):
        st, key = self.state, event.key
        if key in ("n", "right"):
            st.select_path(st.path_index + 1)
        elif key in ("p", "left"):
            st.select_path(st.path_index - 1)
        elif key in ("]", "["):
            st.select_pixel(int(np.clip(st.pixel + (1 if key == "]" else -1), 0, st.n_pixels - 1)))
        elif key == "e":
            self.view.white = None
        elif key == "b":
            self.toggle_backdrop()
        elif key == "m":
            st.toggle_vcm()
        elif key == "a":
            st.set_technique(None)
        elif key is not None and len(key) == 1 and key.isdigit():
            if int(key) > st.length + 1:
                return
            st.set_technique(int(key))
        else:
            self._pass_on_key(event)
            return
        self._touch()

    # --- the timer: drags, passes, draws -----------------------------------------------------

    #: milliseconds between the timer's ticks (a tick with nothing to do stops it), and
    #: from its start to its first tick
    TICK_MS = 5
    FIRST_TICK_MS = 1
    #: seconds of passes before the first picture of a restarted render, and between two
    #: later pictures, at least (and ≥ 4 draws' time: the draws add at most a quarter to
    #: the refinement); a render whose rest would take less than that is drawn finished
    FIRST_PICTURE = 0.1
    PASS_BUDGET = 0.3
    #: the pixel's paths wait for a render that ends within this many seconds
    PATHS_WAIT = 1.0
    #: a draw asked for but not done after this many seconds (no front end to show it,
    #: e.g. a notebook run by nbclient) is given up on
    DRAW_TIMEOUT = 2.0

    def _paths_wait(self) -> bool:
        """Whether the pixel's paths (or their larger batch) wait for the render: it ends
        within PATHS_WAIT seconds, and sampling them first would delay its last picture."""
        st = self.state
        return not st.done and st.remaining_seconds() <= self.PATHS_WAIT

    def _render(self, budget):
        """Passes for about ``budget`` seconds, and on to the last one if what is left would
        take less than that again: a picture only where the refinement has far to go (each
        picture delays the final one by a draw)."""
        st, start = self.state, time.perf_counter()
        while st.step():
            if time.perf_counter() - start > budget and st.remaining_seconds() > budget:
                break

    def _on_timer(self):
        """One tick: the first that applies of a light's latest position, waiting for the
        last draw, a restarted render's first picture or the rest of a render nearly done
        (its passes, then the image), the pixel's paths or their larger batch (unless the
        render ends within PATHS_WAIT: then after it), more passes, a changed state; else
        stop."""
        st = self.state
        self._first_pending = False
        if not self._timer_running:     # stopped since (the first tick's timer fires once)
            return
        if self._pending_move is not None:
            self._apply_move()
            return
        if self._draw_pending and time.perf_counter() - self._draw_requested < self.DRAW_TIMEOUT:
            return                  # the last picture is not on screen yet: wait for it
        self._draw_pending = False
        first = self._picture_revision != st.revision
        if not st.done and (first or st.remaining_seconds() <= self.PASS_BUDGET):
            # a restarted render's first picture, or the end of one that is nearly done;
            # the paths a change dropped come after a finished image, or one that will be
            # soon, and with one that will not
            self._render(self.FIRST_PICTURE if first else self.PASS_BUDGET)
            self.redraw(groups=None if first or self._dirty else ("header", "strips", "pixel_table"),
                        paths=not (st.done or self._paths_wait()))
        elif not st.pixel_paths_complete and not self._paths_wait():
            if st.has_pixel_paths:          # the larger batch of sub-path pairs
                st.complete_pixel_paths()
            self.redraw(groups=None if self._dirty else ("header", "scene", "path_table"))
        elif not st.done:
            self._render(max(self.PASS_BUDGET, 4 * self.draw_seconds))
            self.redraw(groups=None if self._dirty else ("header", "strips", "pixel_table"),
                        paths=not (st.done or self._paths_wait()))
        elif self._dirty:
            self.redraw()
        else:
            self._stop()

    def _kick(self):
        """Start the timer if there is work: a first tick after FIRST_TICK_MS (a change
        waits for no one), then every TICK_MS (the motions between two ticks are
        coalesced)."""
        if self.live and not self._timer_running and self.busy:
            self.first_tick.start()
            self.timer.start()
            self._first_pending = True
            self._timer_running = True

    @property
    def next_tick_ms(self) -> float:
        """Milliseconds from now to the timer's next tick (for a loop that fires it)."""
        return self.FIRST_TICK_MS if self._first_pending else self.TICK_MS

    def _stop(self):
        self.first_tick.stop()
        self.timer.stop()
        self._first_pending = False
        self._timer_running = False

    @property
    def busy(self) -> bool:
        """Whether anything is left to do: a pass, a draw, a light move, the pixel's paths."""
        st = self.state
        return (not st.done or self._dirty or self._draw_pending or self._pending_move is not None
                or not st.pixel_paths_complete)

    # --- driving it from code: synthesized events through the same handlers ---------------------

    def _event(self, name, ax, xy, **kw):
        ax.apply_aspect()
        x, y = ax.transData.transform(xy)
        return self._event_px(name, x, y, **kw)

    def _event_px(self, name, x, y, **kw):
        if name == "key_press_event":
            ev = KeyEvent(name, self.fig.canvas, kw["key"], x, y)
        else:
            ev = MouseEvent(name, self.fig.canvas, x, y, **kw)
        self.fig.canvas.callbacks.process(name, ev)
        return ev

    def strip_point(self, j: int, technique=None, row: str = "unweighted"):
        """Canvas pixel (x, y) of pixel j's cell in the combined strip, or in a technique's row."""
        r = self.view.strip_row("image") if technique is None else \
            self.view.strip_row(row, technique)
        self.view.strip_ax.apply_aspect()
        return self.view.strip_ax.transData.transform((j + 0.5, 0.5 * (r["y0"] + r["y1"])))

    def click_pixel(self, j: int, technique=None):
        """Click pixel j of the combined strip (every technique), or of technique s's strip."""
        x, y = self.strip_point(j, technique)
        self._event_px("button_press_event", x, y, button=1)
        self._event_px("button_release_event", x, y, button=1)

    def drag_light(self, i: int, to_xy, steps: int = 3):
        """Press on light i, move in ``steps`` motions to ``to_xy`` (its new centre), release."""
        start = np.asarray(self.state.lights[i].centre, float)
        grab = self._grab_point(i)
        to = np.asarray(to_xy, float) + (grab - start)
        ax = self.view.scene_ax
        self._event("button_press_event", ax, grab, button=1)
        for u in np.linspace(0, 1, steps + 1)[1:]:
            self._event("motion_notify_event", ax, grab + u * (to - grab), button=1)
        self._event("button_release_event", ax, to, button=1)

    def _grab_point(self, i):
        """A point on light i (its centre may lie off a bent polyline)."""
        spec = self.state.lights[i]
        pts = spec.points()
        if len(pts) == 1:
            return pts[0]
        return 0.5 * (pts[0] + pts[1])

    def scroll_light(self, i: int, steps: int = 1):
        self._event("scroll_event", self.view.scene_ax, self._grab_point(i),
                    button="up" if steps > 0 else "down", step=steps)

    def press_key(self, key: str):
        ax = self.view.scene_ax
        centre = (np.mean(ax.get_xlim()), np.mean(ax.get_ylim()))
        self._event("key_press_event", ax, centre, key=key)

    def set_length(self, k: int):
        self.length_slider.set_val(k)

    def set_spp(self, n: int):
        self.spp_slider.set_val(round(math.log2(n)))

    def set_mis(self, name: str):
        self.mis_radio.set_active(list(HEURISTICS).index(name))

    def set_technique(self, s):
        """Select technique s (None: every technique), as its key (0 … 9, a) does."""
        self.state.set_technique(s)
        self._touch()

    def set_light_size(self, size: float):
        """Move the light-size slider (it acts on the last light grabbed or scrolled)."""
        self.size_slider.set_val(self._size_to_slider(size))

    def refine(self, max_seconds: float | None = None):
        """What the timer does, synchronously: passes until done (or ``max_seconds``)."""
        start = time.perf_counter()
        while not self.state.done:
            self.state.step()
            if max_seconds is not None and time.perf_counter() - start > max_seconds:
                break
        self.redraw()

    def save(self, path, dpi: float | None = None):
        """A PNG of the figure (by default at its own size: 16 × 9 in at 100 dpi, 1600 × 900)."""
        self.view.update()
        self._sync_widgets()
        self._set_animated(False)       # savefig leaves animated artists out
        try:
            self.fig.savefig(path, dpi=dpi or self.fig.dpi, facecolor=self.fig.get_facecolor())
        finally:
            self._set_animated(self.blit)
            self._background = None     # savefig drew at another size, maybe

    def show(self, block=None):
        """Display it: once in a notebook (ipympl), else a window (``plt.show``)."""
        if in_notebook() or _inline():
            if self._shown:
                return
            from IPython.display import display
            canvas = self.fig.canvas
            for name, value in (("header_visible", False), ("footer_visible", False),
                                ("toolbar_visible", False), ("capture_scroll", True),
                                ("resizable", True)):
                if hasattr(canvas, name):
                    setattr(canvas, name, value)
            display(canvas if in_notebook() else self.fig)
            self._shown = True
            return
        plt.show(block=block)

    def close(self):
        self._stop()
        plt.close(self.fig)


def inspect(scene, length: int = 3, *, technique=None, mis: str = "balance", spp: int = 1024,
            seed: int = 0, beta: float = 2.0, pixel=None, show: bool = True, **options) -> Inspector:
    """The inspector of ``scene`` (a :class:`flatland.Scene` or a built-in name), shown once.

    In JupyterLab, after ``%matplotlib widget`` (ipympl: ``pip install "flatland[notebook]"``),
    it appears in the cell's output, 960 px wide, and stays live: click the strips, drag
    the lights, press the keys of its help panel.  Returns the :class:`Inspector`
    (``.state`` holds the numbers: ``ins.state.selected_path.weights``).  Under the
    inline backend it is a still picture (a line on stderr says so); in a script, call
    ``plt.show()`` (or pass ``show=False`` and call ``.show()``) to open the window.

    ``length``: the path length k; ``technique``: s, or None for every technique;
    ``spp``: the sample count the progressive render refines to; ``options``: those of
    :class:`Inspector` (``figsize``, ``max_length``, ``paths_per_technique``, ``merge``: a
    merging radius, to start with VCM on …).
    """
    if _inline():
        print("flatland.inspect: the inline backend draws a still picture; type "
              "%matplotlib widget first for the live inspector", file=sys.stderr)
    ins = Inspector(scene, length=length, technique=technique, mis=mis, spp=spp, seed=seed,
                    beta=beta, pixel=pixel, **options)
    if show and (in_notebook() or _inline()):
        if _inline():
            ins.refine()
        ins.show()
    return ins


def screenshot(scene, path, length: int = 3, spp: int = 256, pixel=None, technique=None,
               mis: str = "balance", seed: int = 0, size=(1920, 1080), beta: float = 2.0,
               dpi: float = 100, merge: float | None = None) -> Inspector:
    """Render headless to ``spp``, select a pixel (default: one with paths of every technique
    that can sample the scene), save a ``size`` = (width, height) px PNG.  ``merge``: VCM
    with that merging radius."""
    ins = Inspector(scene, length=length, spp=spp, seed=seed, mis=mis, beta=beta,
                    technique=technique, pixel=pixel, live=False,
                    figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi, merge=merge)
    ins.refine()
    if pixel is None:
        ins.state.select_pixel(ins.state.suggest_pixel())
        ins.redraw()
    ins.save(path)
    return ins


def run(args) -> int:
    """``flatland inspect``: open the window, or save a screenshot with --screenshot.

    ``args`` carries the options that flatland/cli.py defines for ``inspect``: scene,
    length, spp, seed, pixel, technique, pixels, mis, beta, merge, screenshot.
    """
    from .. import load_scene

    if args.screenshot and not str(args.screenshot).lower().endswith(".png"):
        raise SceneError("--screenshot", f"a screenshot is a .png file, got {args.screenshot!r}")
    scene = load_scene(args.scene)
    if args.pixels is not None:
        scene = scene.with_camera(pixels=args.pixels)
    options = dict(length=args.length, spp=args.spp, seed=args.seed, mis=args.mis, beta=args.beta,
                   technique=args.technique, pixel=args.pixel, merge=args.merge)
    if args.screenshot:
        plt.switch_backend("Agg")
        ins = screenshot(scene, args.screenshot, **options)
        st = ins.state
        vcm = f", VCM r = {st.merge_radius:g}" if st.vcm else ""
        print(f"wrote {args.screenshot}: {scene.name}, length {st.length}{vcm}, pixel {st.pixel}, "
              f"{st.rendered_spp} spp (first pass {st.first_render_seconds:.3f} s)")
        ins.close()
        return 0
    backend = plt.get_backend().lower()
    if backend in ("agg", "pdf", "ps", "svg", "pgf", "cairo", "template"):
        print(f"flatland: error: matplotlib has no window to open (backend {backend!r}; no "
              "display?): use --screenshot FILE, or flatland.inspect in JupyterLab after "
              "%matplotlib widget (pip install \"flatland[notebook]\")", file=sys.stderr)
        return 2
    ins = Inspector(scene, **options)
    ins.show()
    return 0
