"""The one way the cores compile their inner loops: ``numba.njit`` with fixed flags.

The learner, world, camera and IR cores are written as plain Python functions over numpy
arrays and scalars, readable beside the paper; :func:`jit` compiles them with numba, the same
machine code for the batch engine (K experiments) and for the nodes (K = 1). The flags are
chosen for determinism and start-up time, and are set here once:

* ``cache=True``: the compiled code is kept on disk next to the module (``__pycache__``), so
  a process that imports a core compiles nothing the second time;
* no ``fastmath``: every floating-point operation is the IEEE one written in the source, in
  the order written (no reassociation, no fused multiply-add contraction), so a result does
  not depend on how many experiments run together or in which process;
* ``error_model='numpy'``: a division by zero gives inf or NaN as in numpy instead of a
  Python exception (the cores check their inputs before they compute).

``NUMBA_DISABLE_JIT=1`` in the environment runs the same functions as plain Python (slow, for
debugging with a Python debugger).
"""
from __future__ import annotations

import numba


def jit(function):
    """Compile ``function`` with the cores' flags (see the module doc)."""
    return numba.njit(cache=True, error_model='numpy')(function)
