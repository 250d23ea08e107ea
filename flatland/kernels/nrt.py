"""Cheap calls: borrowed arrays and the scene by reference.

Two costs of calling one numba function from another, both measured on the BPT
kernel (a Cornell box sample, one camera and one light sub-path and every technique
of length 4, made ~30 calls that take the scene):

* reference counting.  numba counts references to every array it passes around: a
  function that receives the SceneData (some thirty arrays) increments each count on
  entry and decrements it on exit unless numba's pruning of those pairs succeeds,
  which depends on the shape of the function's code.  About 2000 such calls per
  sample remained; each is an out-of-line call, and an atomic operation on the
  array's memory info — on several threads rendering one scene, the *same* memory,
  whose cache lines then travel between the cores on every call.
* argument passing.  numba passes a tuple by value, flattened into scalars: the
  SceneData is ~250 machine words, stored to the stack for every call.

Together they took ~80% of the kernel's time.  Inlining everything at numba's level
removes both but doubles the compile time.  Instead:

* :class:`BorrowedArray` is an array type whose data model has no memory info that
  numba would count (the field is still there, null, so the layout and every array
  operation are numba's own).  :func:`borrow` turns an array, or a tuple of them, into
  borrowed views.  A view does not keep its memory alive: the caller must hold the
  original (see :func:`hold`) for as long as the views are used.
* :class:`SceneRef` is a pointer to a (borrowed) SceneData kept in the creating
  function's stack frame; ``scene_ref(sd)`` makes one.  Attribute access works as on
  the tuple (``sd.seg_n[i, 0]``, ``sd.cam_pixels``), so every kernel accepts either
  form; a call passes one word.  The reference is valid while the function that
  created it runs: pass it down, never return or store it.

The render driver (kernels/render.py) makes both once per call of render_chunks; kernels
called from Python or from tests with a plain SceneData work as before.

Cheap to compile: :func:`filled`, the kernels' work arrays.  numba's ``np.zeros`` and
``np.full`` compile three functions of their own for every shape rank and dtype (some
0.1 s each on a first run); ``np.empty`` and an assignment, inlined, compile one.
"""

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.datamodel import models, register_default
from numba.core.errors import TypingError
from numba.core.imputils import impl_ret_borrowed
from numba.core.typing.templates import AttributeTemplate, infer_getattr
from numba.extending import intrinsic, lower_getattr_generic


# ----------------------------------------------------------------------------------
# borrowed arrays

class BorrowedArray(types.Array):
    """A numpy array view that numba does not reference-count (see module doc)."""

    def __init__(self, dtype, ndim, layout, readonly=False, aligned=True):
        name = "borrowed %s(%s, %sd, %s)" % ("readonly array" if readonly else "array",
                                             dtype, ndim, layout)
        super().__init__(dtype, ndim, layout, readonly=readonly, name=name, aligned=aligned)

    def copy(self, dtype=None, ndim=None, layout=None, readonly=None):
        # views of a borrowed array (slices, rows) are borrowed too
        return BorrowedArray(self.dtype if dtype is None else dtype,
                             self.ndim if ndim is None else ndim,
                             self.layout if layout is None else layout,
                             readonly=(not self.mutable) if readonly is None else readonly,
                             aligned=self.aligned)

    @property
    def key(self):
        return super().key + ("borrowed",)

    def unify(self, typingctx, other):
        u = super().unify(typingctx, other)
        if u is not None and isinstance(other, BorrowedArray):
            return BorrowedArray(u.dtype, u.ndim, u.layout, readonly=not u.mutable,
                                 aligned=u.aligned)
        return u


@register_default(BorrowedArray)
class BorrowedArrayModel(models.StructModel):
    """numba's ArrayModel, with the memory info typed as a plain pointer."""

    def __init__(self, dmm, fe_type):
        ndim = fe_type.ndim
        members = [
            ("meminfo", types.voidptr),
            ("parent", types.voidptr),
            ("nitems", types.intp),
            ("itemsize", types.intp),
            ("data", types.CPointer(fe_type.dtype)),
            ("shape", types.UniTuple(types.intp, ndim)),
            ("strides", types.UniTuple(types.intp, ndim)),
        ]
        super().__init__(dmm, fe_type, members)


def _borrowed_type(ty):
    if isinstance(ty, BorrowedArray):
        return ty
    if isinstance(ty, types.Array):
        return BorrowedArray(ty.dtype, ty.ndim, ty.layout, readonly=not ty.mutable,
                             aligned=ty.aligned)
    if isinstance(ty, types.BaseNamedTuple):
        return types.NamedTuple([_borrowed_type(t) for t in ty.types], ty.instance_class)
    if isinstance(ty, types.BaseTuple):
        return types.Tuple([_borrowed_type(t) for t in ty.types])
    return ty


def _borrowed_value(context, builder, ty, value):
    """The LLVM value of ``ty`` as its borrowed type: null memory infos."""
    if isinstance(ty, types.Array):
        ary = context.make_array(ty)(context, builder, value)
        ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
        ary.parent = cgutils.get_null_value(ary.parent.type)
        return ary._getvalue()
    if isinstance(ty, types.BaseTuple):
        for i, t in enumerate(ty.types):
            if _borrowed_type(t) != t:
                item = _borrowed_value(context, builder, t, builder.extract_value(value, i))
                value = builder.insert_value(value, item, i)
        return value
    return value


@intrinsic
def borrow(typingctx, x):
    """``x`` (an array, or a tuple of arrays and scalars) as borrowed views."""
    if not isinstance(x, (types.Array, types.BaseTuple)):
        raise TypingError(f"borrow() takes an array or a tuple, got {x}")
    out = _borrowed_type(x)

    def codegen(context, builder, sig, args):
        return _borrowed_value(context, builder, sig.args[0], args[0])
    return out(x), codegen


@intrinsic
def hold(typingctx, x):
    """Nothing: a use of ``x``, which keeps it (and views borrowed from it) alive to here."""
    def codegen(context, builder, sig, args):
        return context.get_dummy_value()
    return types.none(x), codegen


# ----------------------------------------------------------------------------------
# the scene by reference

class SceneRef(types.Type):
    """Pointer to a borrowed SceneData tuple in the stack frame of its creator."""

    def __init__(self, tuple_type):
        self.tuple_type = tuple_type
        super().__init__(name=f"SceneRef({tuple_type})")

    @property
    def key(self):
        return self.tuple_type


@register_default(SceneRef)
class SceneRefModel(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):
        be_type = dmm.lookup(fe_type.tuple_type).get_value_type().as_pointer()
        super().__init__(dmm, fe_type, be_type)


@infer_getattr
class _SceneRefAttributes(AttributeTemplate):
    key = SceneRef

    def generic_resolve(self, ty, attr):
        tt = ty.tuple_type
        if attr in tt.fields:
            return tt.types[tt.fields.index(attr)]
        return None


@lower_getattr_generic(SceneRef)
def _scene_ref_getattr(context, builder, ty, value, attr):
    tt = ty.tuple_type
    i = tt.fields.index(attr)
    i32 = ir.IntType(32)
    field = builder.load(builder.gep(value, [i32(0), i32(i)], inbounds=True))
    return impl_ret_borrowed(context, builder, tt.types[i], field)


def scene_tuple(context, builder, ty, value):
    """(tuple type, LLVM tuple value) of a SceneData or SceneRef value (for intrinsics)."""
    if isinstance(ty, SceneRef):
        return ty.tuple_type, builder.load(value)
    return ty, value


@intrinsic
def scene_ref(typingctx, sd):
    """A :class:`SceneRef` to a borrowed copy of the SceneData ``sd`` (see module doc)."""
    if isinstance(sd, SceneRef):
        return sd(sd), lambda context, builder, sig, args: args[0]
    if not isinstance(sd, types.BaseNamedTuple):
        raise TypingError(f"scene_ref() takes a SceneData, got {sd}")
    ref = SceneRef(_borrowed_type(sd))

    def codegen(context, builder, sig, args):
        value = _borrowed_value(context, builder, sig.args[0], args[0])
        slot = cgutils.alloca_once(builder, value.type)
        builder.store(value, slot)
        return slot
    return ref(sd), codegen


# ----------------------------------------------------------------------------------
# work arrays

@numba.njit(cache=True, inline="always")
def filled(shape, value, dtype):
    """A new C-contiguous array of ``shape`` and ``dtype`` holding ``value`` everywhere:
    ``np.full(shape, value, dtype)``, cheaper to compile (see the module docstring)."""
    a = np.empty(shape, dtype)
    a[:] = value
    return a
