"""The class of a path: its vertex kinds in Heckbert's notation, written once.

A path x̄ = x_0 … x_k is named by what happens at each vertex (Heckbert 1990):

    L    x_0, on a light (a point or a segment light; emitting is all it does there)
    D    an inner vertex that scatters diffusely
    G    an inner vertex that scatters glossily (kept apart from D: a connection can
         end there, but MIS weighs it very differently)
    S    an inner vertex that scatters by a Dirac delta (a mirror or a dielectric)
    E    x_k, the eye (the camera)

so "L D S E" is light → diffuse → mirror → camera.  A path of length k has k − 1 inner
vertices, so 3^(k−1) classes; a scene only has the letters of its materials, so its
classes of length k are counted in base b ≤ 3, the number of letters it has.

The index of a class is its inner letters read as a number in base b, x_1 the most
significant digit (:func:`path_class`): with the digits ``digit[kind]`` of the scene's
letters, c = Σ_{i=1}^{k−1} digit(x_i) b^(k−1−i).  ``flatland/path_class.py`` turns
indices back into names and tells, through the technique model's rule
(``kernels/technique.path_obstacle``), which techniques can sample each class.

A class fixes which vertices are deltas (S), which is all the technique model's rule
asks of a path besides its ends: every path of a class can be sampled by the same
techniques (in a scene whose lights are all points or all segments).
"""

import numba

from .scenedata import DIELECTRIC, DIFFUSE, GLOSSY, MIRROR
from .subpath import I_MAT

# vertex kinds of inner vertices, and their letters
DIFFUSE_KIND = 0
GLOSSY_KIND = 1
SPECULAR_KIND = 2
KIND_LETTERS = "DGS"
N_KINDS = 3


@numba.njit(cache=True)
def vertex_kind(mat_type):
    """The kind of an inner vertex on a material of type ``mat_type`` (scenedata codes):
    S for a mirror or a dielectric (their scattering is a Dirac delta), G glossy, D diffuse."""
    if mat_type == MIRROR or mat_type == DIELECTRIC:
        return SPECULAR_KIND
    if mat_type == GLOSSY:
        return GLOSSY_KIND
    return DIFFUSE_KIND


@numba.njit(cache=True)
def path_class(sd, k, s, Li, Ci, digit, base):
    """The class index of the length-k path that technique s builds from its sub-paths.

    x_i = y_i (light sub-path ``Li``) for i < s and x_i = z_{k−i} (camera sub-path
    ``Ci``) for i ≥ s.  ``digit[kind]`` is the digit of each kind present in the
    scene, ``base`` their number.  Returns Σ_{i=1}^{k−1} digit(x_i) base^(k−1−i).
    """
    c = 0
    for i in range(1, k):
        m = Li[i, I_MAT] if i < s else Ci[k - i, I_MAT]
        c = c * base + digit[vertex_kind(sd.mat_type[m])]
    return c

