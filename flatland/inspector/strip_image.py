"""The strips' image: an RGBA image put on the canvas pixel for pixel, without resampling.

The inspector's strips are one RGBA image (a row of pixels per strip, repeated
:data:`flatland.inspector.view.InspectorView.STRIP_ROWS` times a group) stretched over
the strip axes, redrawn at every refinement pass.  matplotlib's AxesImage resamples
it through Agg at every draw (and converts it to floating point first): ~15 ms idle, a
third of a pass's draw.  :class:`StripImage` picks each screen pixel's nearest image
pixel with two index arrays instead (the nearest-neighbour resampling the strips asked
for; a strip's edges may land one screen pixel from where Agg puts them), and hands the
result to ``draw_image`` as it is.  Anything else (scalar data, a magnification, vector
output) draws as an AxesImage does.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.image import AxesImage
from matplotlib.transforms import Bbox, TransformedBbox


class StripImage(AxesImage):
    """An AxesImage of uint8 RGBA data drawn by nearest screen pixel (see the module)."""

    def make_image(self, renderer, magnification=1.0, unsampled=False):
        A = self._A
        if unsampled or magnification != 1.0 or A is None or A.ndim != 3 or A.dtype != np.uint8:
            return super().make_image(renderer, magnification, unsampled)
        x1, x2, y1, y2 = self.get_extent()
        box = TransformedBbox(Bbox([[x1, y1], [x2, y2]]), self.get_transform())
        clip = (self.get_clip_box() or self.axes.bbox) if self.get_clip_on() \
            else self.get_figure(root=True).bbox
        out = Bbox.intersection(box, clip)
        if out is None:
            return None, 0, 0, None
        # as AxesImage: the clipped box rounded to whole pixels, the image where it is;
        # each screen pixel shows the image pixel under its centre: columns left → right,
        # rows top → bottom (draw_image's first row is the top one)
        X0, Y0 = math.floor(out.x0 + 0.5), math.ceil(out.y0 - 0.5 - 1e-8)
        X1, Y1 = math.floor(out.x1 + 0.5 + 1e-8), math.ceil(out.y1 - 0.5)
        if X1 <= X0 or Y1 <= Y0:
            return None, 0, 0, None
        rows, cols = A.shape[:2]
        u = (np.arange(X0, X1) + 0.5 - box.x0) / box.width
        v = (box.y1 - (np.arange(Y1 - 1, Y0 - 1, -1) + 0.5)) / box.height
        c = np.clip(np.floor(u * cols).astype(int), 0, cols - 1)
        r = np.clip(np.floor(v * rows).astype(int), 0, rows - 1)
        # an RGBA pixel as one uint32: a quarter of the elements to gather (no mask: RGBA)
        pixels = np.ascontiguousarray(np.ma.getdata(A)).view(np.uint32)[..., 0]
        pix = np.ascontiguousarray(np.take(pixels[r], c, axis=1))
        return pix.view(np.uint8).reshape(*pix.shape, 4), X0, Y0, None
