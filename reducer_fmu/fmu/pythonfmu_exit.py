"""Guard against pythonfmu 0.7.0's use-after-free at process exit (see docs/fmu.md, "The exit bug").

pythonfmu 0.7.0's native wrapper (``binaries/<platform>/<model>.so``) keeps its
interpreter state in a namespace-scope ``std::shared_ptr<PyState> pyState``. Its
destructor is registered with ``__cxa_atexit`` when the library is loaded; the library's
``__attribute__((destructor)) onLibraryUnload()`` runs later, from ``_dl_fini``, and calls
``finalizePythonInterpreter()``, which assigns ``pyState = nullptr`` to the shared_ptr
that was already destroyed: it releases the freed control block a second time. Whether
that aborts the host ("corrupted double-linked list", SIGABRT) depends on the heap.

The guard, called by the slave at its first instantiation in a process (per library):

1. pins the library: ``dlopen(lib, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE)`` on the
   already loaded library, so no ``dlclose`` can unmap it before exit (glibc already
   treats it as undeletable because of its ``STB_GNU_UNIQUE`` symbols; the flag makes it
   explicit and independent of how the wrapper was compiled);
2. registers the library's own exported ``finalizePythonInterpreter`` as a C exit handler
   (``__cxa_atexit`` with no DSO handle: it runs at ``exit()``). Exit handlers run last
   registered first, so this one runs before the ``shared_ptr`` destructor that was
   registered when the library was loaded, and long before ``_dl_fini``. It resets the
   state while it is alive; the destructor and ``onLibraryUnload`` then find an empty
   pointer and do nothing.

Why a C exit handler and not Python's ``atexit``: it is right in both kinds of host.

* Python host (fmpy, libcosimpy's Python, the harness): the interpreter belongs to the
  host, so pythonfmu's ``PyState`` never initialised it and its destructor only wakes and
  joins a worker thread that has already finished; no Python API is called. The handler
  runs after ``Py_FinalizeEx``, inside ``exit()``.
* Non-Python host (C, C++, OSP, Simulink...): ``PyState`` owns the interpreter and its
  destructor finalises Python on pythonfmu's worker thread. A Python ``atexit`` callback
  would run *inside* that finalisation, i.e. inside the destructor it would re-enter.
  The C handler runs before it, from the host's ``exit()``, and starts that
  finalisation the normal way, from outside.

Linux only (Windows uses ``DllMain``, where the order differs; macOS is not built by
pythonfmu 0.7). The environment variable ``REDUCER_FMU_NO_EXIT_GUARD=1`` switches the
guard off: it exists so that the tests can show the fault it removes.
"""
from __future__ import annotations

import ctypes
import os
import sys
from pathlib import Path

DISABLE_ENV = "REDUCER_FMU_NO_EXIT_GUARD"
_GUARDED: dict = {}  # library file identity (st_dev, st_ino) -> message


def library_path(resources, model_identifier: str) -> Path:
    """The FMU's Linux binary next to its ``resources`` folder."""
    return Path(resources).parent / "binaries" / "linux64" / f"{model_identifier}.so"


def guard_exit(resources, model_identifier: str) -> str:
    """Install the exit-path guard for the FMU extracted around ``resources``, once per library.

    Returns a one-line description for the FMU log. Never raises: a guard that cannot be
    installed is reported, and the FMU works as before.
    """
    if not sys.platform.startswith("linux"):
        return "exit guard: not needed on this platform"
    if os.environ.get(DISABLE_ENV, "") not in ("", "0"):
        return f"exit guard: disabled by {DISABLE_ENV}"
    lib = library_path(resources, model_identifier)
    try:
        st = lib.stat()
    except OSError as exc:
        return f"exit guard: not installed, the FMU binary {lib} is not readable ({exc})"
    key = (st.st_dev, st.st_ino)
    if key in _GUARDED:
        return _GUARDED[key]
    try:
        # RTLD_NOLOAD: only the copy the host already loaded, never a second one
        pinned = ctypes.CDLL(str(lib), mode=os.RTLD_NOW | os.RTLD_NOLOAD | os.RTLD_NODELETE)
    except OSError as exc:
        return f"exit guard: not installed, {lib} is not the library this process loaded ({exc})"
    try:
        finalize = ctypes.cast(pinned.finalizePythonInterpreter, ctypes.c_void_p)
    except AttributeError:
        msg = "exit guard: not needed, the FMU binary has no finalizePythonInterpreter"
        _GUARDED[key] = msg
        return msg
    libc = ctypes.CDLL(None)
    register = libc.__cxa_atexit
    register.argtypes = (ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p)
    register.restype = ctypes.c_int
    # finalizePythonInterpreter takes no argument; an exit handler receives one (NULL here),
    # which the x86-64 and AArch64 calling conventions let the callee ignore
    if register(finalize, None, None) != 0:
        return "exit guard: not installed, __cxa_atexit failed"
    msg = f"exit guard: installed for {lib} (pythonfmu 0.7 exit path)"
    _GUARDED[key] = msg
    return msg
