"""Borrowed views and plain-loop copies of the compiled core (compiled code only).

A numba array that owns memory is reference-counted each time compiled code passes it
on or reads it from a tuple; the views made here (`view_f`, `view_i` of an address,
`borrow_f1` .. `borrow_i2` of an array) own nothing, the Python caller keeps the memory
alive while they are used. They are compiled with numba's runtime (NRT) on, as
``numba.carray`` requires, and called from the core's entry points, which are compiled
without it (``core_step``): the arrays they return carry no reference count either way.
"""

from __future__ import annotations

from numba import carray, njit, types
from numba.extending import intrinsic


def _ptr_intrinsic(dtype):
    @intrinsic
    def ptr(typingctx, addr):
        sig = types.CPointer(dtype)(types.intp)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

        return sig, codegen

    return ptr


_fptr = _ptr_intrinsic(types.float64)
_iptr = _ptr_intrinsic(types.int64)
_jptr = _ptr_intrinsic(types.int32)


# copies and fills of the small arrays as plain loops: numba's slice assignment
# (``a[:] = b``) checks shapes, broadcasts and guards overlap, ~1 KB of machine code
# per site, and the sample's code is larger than the instruction cache; and its
# overlap guard allocates, which code compiled without NRT cannot


@njit(cache=True)
def copy1(dst, src):
    """``dst[:] = src`` for 1-d arrays of one length."""
    for j in range(dst.shape[0]):
        dst[j] = src[j]


@njit(cache=True)
def copy2(dst, src):
    """``dst[:, :] = src`` for 2-d arrays of one shape."""
    for r in range(dst.shape[0]):
        for c in range(dst.shape[1]):
            dst[r, c] = src[r, c]


@njit(cache=True)
def copy3(dst, src):
    """``dst[:, :, :] = src`` for 3-d arrays of one shape."""
    for r in range(dst.shape[0]):
        for c in range(dst.shape[1]):
            for j in range(dst.shape[2]):
                dst[r, c, j] = src[r, c, j]


@njit(cache=True)
def fill1(a, value):
    """``a[:] = value`` for a 1-d array."""
    for j in range(a.shape[0]):
        a[j] = value


@njit(cache=True)
def fill2(a, value):
    """``a[:, :] = value`` for a 2-d array."""
    for r in range(a.shape[0]):
        for c in range(a.shape[1]):
            a[r, c] = value


@njit(cache=True, _nrt=True)
def view_f(addr, shape):
    """A float64 array of ``shape`` at address ``addr`` (owning nothing, as `borrow_f1`)."""
    return carray(_fptr(addr), shape)


@njit(cache=True, _nrt=True)
def view_i(addr, shape):
    """An int64 array of ``shape`` at address ``addr`` (owning nothing)."""
    return carray(_iptr(addr), shape)


@njit(cache=True, _nrt=True)
def borrow_f1(a):
    """``a`` as an array that does not own its memory (no reference count: no atomic
    increments and decrements each time compiled code passes it on); the caller keeps
    ``a`` alive while the view is used."""
    return carray(_fptr(a.ctypes.data), a.shape)


@njit(cache=True, _nrt=True)
def borrow_f2(a):
    """`borrow_f1` of a 2-d float array."""
    return carray(_fptr(a.ctypes.data), a.shape)


@njit(cache=True, _nrt=True)
def borrow_i2(a):
    """`borrow_f1` of a 2-d int64 array."""
    return carray(_iptr(a.ctypes.data), a.shape)
