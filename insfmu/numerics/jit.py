"""Compiled kernels: :func:`kernel`, numba's ``@njit`` as insfmu uses it.

A block's per-step arithmetic on 3-vectors as numpy calls costs a call's overhead each,
hundreds of calls per tick for the chain at one run (BENCHMARKS.md); a kernel that loops
over the run axis does the same arithmetic at compiled speed for one run and keeps
numpy's speed for a thousand. Every block runs its kernels for any number of runs, so an FMU (one run) and a
batch lane run the same machine code.

* ``error_model="numpy"``: a division by zero gives inf/nan as in numpy, not an exception;
* no ``fastmath``: IEEE arithmetic, no reassociation or contraction, so a lane's numbers
  do not depend on how many lanes the loop vectorises over;
* sin and cos: ``math.sin``, ``math.cos`` in a kernel call the C library's (numba without
  SVML, which needs Intel's ``icc_rt``), as numpy's float64 ``sin`` and ``cos`` do on x86
  (no SIMD loop for them), so a kernel gives numpy's bits (``tests/test_aldebaran.py``
  checks it); other transcendental functions (``power``, ``exp``, ``log1p``, ``arctan2``)
  have SIMD loops in numpy that round otherwise, and stay numpy's where numbers must not move;
* ``cache=True`` with a cache keyed on the **content** of the source file
  (:class:`ContentCacheLocator`), in ``$INSFMU_CACHE`` or the user's cache folder
  (``~/.cache/insfmu/numba``): numba's own in-tree cache is keyed on the file's folder,
  and an FMU's sources are extracted to a new temporary folder by every importer (fmpy,
  libcosim, our master), so it would compile the kernels again in every process. With
  the content key every copy of the same source shares one compilation: the first
  process compiles (the start-up cost ``make bench`` reports), later ones load.

Public: :func:`kernel`, :class:`ContentCacheLocator`, :data:`CACHE`, :func:`compiled_marker`,
:func:`mark_compiled`, :class:`PlainArgumentDispatcher`.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
from numba.core import caching, types
from numba.core.registry import CPUDispatcher

#: where compiled kernels are kept (one folder per source file content)
CACHE = Path(os.environ.get("INSFMU_CACHE") or
             Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "insfmu") / "numba"


#: this file's content, read as it is imported (an FMU host may delete the folder it was
#: extracted to while the process runs on: fmpy does after a run)
_OWN_SOURCE = Path(__file__).read_bytes()


class ContentCacheLocator(caching.InTreeCacheLocator):
    """numba cache locator: ``CACHE/<module>-<sha256>``, whatever folder the source file
    is in. The digest covers the function's source file and the files of every kernel it
    calls (found in its globals, recursively) and of the layouts they read: numba compiles a
    callee into its caller, and its own cache check looks at the caller's file only; and this
    file's, whose :func:`kernel` sets the options a kernel is compiled with (numba's own key
    holds none of them)."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        digest = hashlib.sha256(_OWN_SOURCE)
        for source in sorted(_kernel_sources(py_func, {py_file})):
            digest.update(Path(source).read_bytes())
        self._cache_path = str(CACHE / f"{Path(py_file).stem}-{digest.hexdigest()[:20]}")


def _kernel_sources(py_func, found: set[str]) -> set[str]:
    """The source files of the kernels ``py_func`` refers to by global name, and theirs, and
    of the layouts (:func:`insfmu.numerics.layout.layout`) they read: numba freezes a global's value
    into the machine code."""
    for value in py_func.__globals__.values():
        layout_source = getattr(type(value), "source", None) if isinstance(value, tuple) else None
        if layout_source is not None:
            found.add(layout_source)
        callee = getattr(value, "py_func", None)
        if isinstance(value, numba.core.registry.CPUDispatcher) and callee is not None:
            source = callee.__code__.co_filename
            if source not in found:
                found.add(source)
                _kernel_sources(callee, found)
    return found


if ContentCacheLocator not in caching.CacheImpl._locator_classes:
    caching.CacheImpl._locator_classes.insert(0, ContentCacheLocator)


def compiled_marker(code: str, lanes: tuple[int, ...] = (1,)) -> Path:
    """The file that says the kernels of ``code`` (a digest of the sources,
    :func:`insfmu.study.campaign_file.code_digest`) are compiled on this machine for blocks
    of ``lanes`` runs; written by :func:`mark_compiled` after a run that used them."""
    return CACHE / f"compiled-{code[:20]}-lanes-{'-'.join(map(str, lanes))}"


def mark_compiled(marker: Path) -> None:
    """Note that the kernels of a code version are compiled (after a run that used them)."""
    try:
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.touch()
    except OSError:   # a read-only cache: the message shows again, nothing else changes
        pass


def kernel(function=None, *, allocates: bool = False):
    """``@kernel``: compile ``function`` with numba (see the module docstring), called from
    Python or from another kernel. A helper is not inlined at numba's level: LLVM inlines
    the small ones all the same, and each caller's compilation no longer re-types the
    helper's body (BENCHMARKS.md, "Cold start": the same outputs bit for bit, less CPU).

    Without numba's reference counting (its runtime, NRT, off: ``_nrt=False``) unless
    ``@kernel(allocates=True)``: numba counts references to every array a function is
    handed (an atomic add and subtract each, some 20 cycles apiece), so a kernel handed a
    block's dozen arrays, handing them on to its helpers, spent more on counting than on
    its arithmetic at one run (BENCHMARKS.md, "Kernels without reference counts"). The
    arrays a kernel is handed are held by its caller for the call, so a kernel that
    allocates no array (no ``np.empty``, no new array returned) needs no counting; one that
    does must say so: without NRT numba refuses to compile it (a TypingError: "No
    implementation of function ... empty"). The arithmetic is the same, bit for bit."""
    def compile(py_func):
        if numba.config.DISABLE_JIT:
            return py_func
        dispatcher = PlainArgumentDispatcher(py_func=py_func, locals={}, targetoptions={
            "nopython": True, "error_model": "numpy", "_nrt": allocates})
        dispatcher.enable_caching()
        return dispatcher
    return compile if function is None else compile(function)


class PlainArgumentDispatcher(CPUDispatcher):
    """numba's CPU dispatcher, typing a kernel called from a kernel on its arguments'
    plain types: numba's own types a constant argument as its value (``Literal[int](0)``)
    and compiles the callee once per constant, so a helper called for axes 0, 1 and 2
    compiled three times, its callees three times each (a third of the SensorCorrection's
    compilation, BENCHMARKS.md). The machine code is the same: LLVM folds the constant
    after inlining either way."""

    def get_call_template(self, args, kws):
        return super().get_call_template(tuple(types.unliteral(a) for a in args),
                                         {key: types.unliteral(a) for key, a in kws.items()})
