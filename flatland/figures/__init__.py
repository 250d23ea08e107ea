"""The course figures: one module per topic of Křivánek's course, and what they share.

Topics (each has ``write(out_dir, quick, seed)`` or, for :mod:`.techniques`,
``write_technique_figures``):

* :mod:`.vpl`: VPL rendering is one bidirectional technique; splotches and clamping;
* :mod:`.mis1d`: multiple importance sampling in one dimension;
* :mod:`.veach`: Veach's MIS scene, BSDF sampling against light sampling;
* :mod:`.techniques`: the table of techniques, every technique of one path, and the
  singularity that MIS cancels;
* :mod:`.sds`: specular–diffuse–specular paths, which no connection samples;
* :mod:`.speed`: error against samples and against time;
* :mod:`.plane`: the plane lit (fluence by length, the camera's importance, the SDS
  problem in one picture).

Shared by them: :mod:`.page` (colours, font, text, matplotlib figures on the page),
:mod:`.strips` (1D images as strips, the cannot-sample hatch), :mod:`.draw` (scene
diagrams and paths), :mod:`.surfaces` (which surface each pixel sees).
:mod:`.gallery` is ``flatland figures``: every module, ``index.json`` and the README
gallery.
"""
