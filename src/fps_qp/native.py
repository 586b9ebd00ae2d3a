"""C functions called by their address from a compiled kernel.

A kernel that calls DAQP's solver (:mod:`~fps_qp.methods.daqp_direct`) or LAPACK
(:mod:`~fps_qp.methods.closed_form`) takes the function's address as an int64 and every
argument as an address too (arrays by ``.ctypes.data``), and calls :data:`call3`,
:data:`call5` or :data:`call8`: a numba intrinsic that emits one LLVM call through the
address. A ctypes function as a global or an argument would instead stop numba's on-disk
cache or cost a slow ``typeof`` on every call. Interpreted (no numba), the same names call
through ctypes.

LAPACK is scipy's: the addresses of ``scipy.linalg.cython_lapack``'s functions, the very
routines ``scipy.linalg.lapack`` wraps, so a kernel's factorisation is theirs bit for bit.
"""

from __future__ import annotations

import ctypes

from .compiled import COMPILED

__all__ = ["call3", "call5", "call8", "lapack_address"]


def _python_call(arity: int):
    prototype = ctypes.CFUNCTYPE(None, *([ctypes.c_int64] * arity))

    def call(address, *args):
        """Call the C function ``void f(void*, ...)`` at ``address`` (through ctypes)."""
        prototype(address)(*args)

    return call


def _compiled_calls() -> tuple:
    """numba intrinsics ``call(address, a1, ..., ak)`` of a ``void f(void*, ...)``, k = 3, 5, 8."""
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    def typed(arity: int):
        def codegen(context, builder, sig, args):
            word = ir.IntType(64)
            function = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [word] * arity).as_pointer())
            builder.call(function, args[1:])
            return context.get_dummy_value()

        return types.void(*([types.int64] * (arity + 1))), codegen

    @intrinsic
    def call3(typingctx, address, a1, a2, a3):
        return typed(3)

    @intrinsic
    def call5(typingctx, address, a1, a2, a3, a4, a5):
        return typed(5)

    @intrinsic
    def call8(typingctx, address, a1, a2, a3, a4, a5, a6, a7, a8):
        return typed(8)

    return call3, call5, call8


call3, call5, call8 = _compiled_calls() if COMPILED else (_python_call(3), _python_call(5), _python_call(8))


def lapack_address(name: str, signature: str) -> int:
    """The address of scipy's LAPACK routine ``name`` (``dgesv``, ``dpotrf``...): the
    function behind ``scipy.linalg.cython_lapack.<name>`` (Fortran's convention: every
    argument by address), checked to have the C ``signature`` its caller passes.

    Raises:
        KeyError: scipy exports no such routine.
        ImportError: It has another signature (another int size, say): calling it would
            corrupt memory.
    """
    from scipy.linalg import cython_lapack

    capsule = cython_lapack.__pyx_capi__[name]
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
    get_pointer.restype, get_pointer.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    found = get_name(capsule)
    if found.decode() != signature:
        raise ImportError(f"scipy's LAPACK {name} has the signature {found.decode()!r}, not {signature!r}")
    return int(get_pointer(capsule, found))
