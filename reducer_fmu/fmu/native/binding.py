"""The compiled C step (``reducer_fmu/fmu/native/evr_core.c``) from Python, through ctypes.

:func:`compile_library` builds it with the system C compiler (``cc``/``gcc``, or ``$CC``):
the native FMU's binary links it with the FMI layer, and the pythonfmu FMU carries it
as ``resources/libevr_core.so`` so that its slave steps in C (:class:`Core`) with the
numpy path of :mod:`reducer_fmu.dynamics.forced_response` as the fallback when no compiled core loads.
Both paths agree to 1e-12 (tests/test_native_core.py); they are not bit-identical
(summation order differs).

:class:`Core` owns one C model (parsed from resource bytes, :mod:`reducer_fmu.fmu.native.resource`)
and one C instance. ``state`` and ``outputs`` are numpy views of the C arrays: read
them after each call, copy them to keep them.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from reducer_fmu._cache_folder import cache_dir

SOURCE_DIR = Path(__file__).resolve().parent
# one concept per .c file, each with its own header; a file calls only the files below it
# (model <- contact laws <- mesh step <- core <- FMI layer <- FMU state: tests/test_native_sources.py)
CORE_SOURCES = ("evr_model.c", "evr_core.c", "evr_mesh.c", "evr_contact.c", "evr_periodic.c")  # the model and its
# tables, the core, the mesh-input step, the flanks' contact laws and their solve, the periodic start
FMI_SOURCES = CORE_SOURCES + ("evr_fmi2.c", "evr_state.c")  # + the FMI 2.0 API, the FMU state
HEADERS = ("evr_model.h", "evr_instance.h", "evr_contact.h", "evr_mesh.h", "evr_core.h", "evr_periodic.h", "evr_fmi2.h",
           "evr_state.h", "fmi2_api.h")  # evr_instance.h: the core instance's types, shared by the core and the mesh step
LIBRARY_NAME = "libevr_core.so"
CFLAGS = ("-O3", "-std=c99", "-fPIC", "-shared", "-fvisibility=hidden")


class CompileError(RuntimeError):
    """The C compiler is missing or failed (its output is in the message)."""


def compiler() -> str:
    """The C compiler command: ``$CC``, else ``cc`` or ``gcc`` on PATH."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise CompileError("no C compiler found (set CC, or install gcc: apt-get install gcc)")
    return cc


def compile_command(sources, output, include_dir=SOURCE_DIR) -> list[str]:
    """The compiler command line that builds ``sources`` into the shared library ``output``."""
    return [compiler(), *CFLAGS, f"-I{include_dir}", "-o", str(output), *map(str, sources), "-lm"]


def compile_library(output, sources=CORE_SOURCES, source_dir=SOURCE_DIR, defines=(), cache=True) -> Path:
    """Compile ``sources`` (names in ``source_dir``) into the shared library ``output``
    (``defines``: extra ``-D`` macros, e.g. the benchmark's ``EVR_NULL_STEP``).

    ``cache``: reuse the library an earlier call compiled from the same inputs (:func:`compile_key`:
    the compiler, the flags, the sources and the headers beside them) from the cache folder
    (``$REDUCER_FMU_CACHE`` or ``~/.cache/reducer-fmu``, ``native/``): a compile of the core or of
    the FMU's binary takes 2.5-3 CPU-s, and the compiler gives the same bytes for the same inputs."""
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    paths = [str(Path(source_dir) / s) for s in sources]
    cmd = compile_command(paths, output, source_dir)
    cmd[1:1] = [f"-D{d}" for d in defines]
    entry = None
    if cache:  # the key takes the options, not the paths (the sources enter by name and content)
        flags = [a for a in cmd[1:] if a not in {"-o", str(output), f"-I{source_dir}", *paths}]
        key = compile_key(cmd[0], flags, sources, source_dir)
        entry = cache_dir() / "native" / f"{output.stem}-{key}{output.suffix}"
        if entry.is_file():
            _copy_whole(entry, output)  # a new file, as the linker makes one
            return output
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CompileError(f"{' '.join(cmd)} failed:\n{proc.stdout}{proc.stderr}")
    if entry is not None:
        try:  # a cache that cannot be written is no cache
            entry.parent.mkdir(parents=True, exist_ok=True)
            _copy_whole(output, entry)
        except OSError:
            pass
    return output


def _copy_whole(src: Path, dst: Path) -> None:
    """``src``'s bytes and mode as a new file renamed over ``dst``: a reader sees a whole file or none,
    and a process that has the old ``dst`` loaded keeps it intact (copying into it would change its
    mapped pages)."""
    partial = dst.with_name(f".{dst.name}.{os.getpid()}.tmp")
    shutil.copy(src, partial)
    os.replace(partial, dst)


_COMPILERS: dict = {}  # compiler command -> what identifies it
# the variables by which gcc finds headers, libraries and its own parts outside the command line
_COMPILER_ENV = ("CPATH", "C_INCLUDE_PATH", "LIBRARY_PATH", "GCC_EXEC_PREFIX", "COMPILER_PATH")


def compile_key(cc: str, flags, sources, source_dir) -> str:
    """SHA-256 (24 hex digits) of what a compile's output depends on: the compiler (its resolved path,
    ``--version``, the machine and the environment variables it reads), ``flags`` (the command's
    options and macros), the sources' names and contents, and every header in ``source_dir`` (the
    sources' includes). Not the folder: the build copies the sources to a stage, and the output is
    the same from any folder."""
    if cc not in _COMPILERS:
        path = shutil.which(cc) or cc
        try:
            version = subprocess.run([path, "--version"], capture_output=True, text=True).stdout
        except OSError:
            version = ""
        _COMPILERS[cc] = f"{os.path.realpath(path)}\0{version}\0{platform.machine()}"
    h = hashlib.sha256(_COMPILERS[cc].encode())
    h.update("\0".join(f"{v}={os.environ.get(v)}" for v in _COMPILER_ENV).encode())
    h.update("\0".join(flags).encode())
    source_dir = Path(source_dir)
    headers = sorted(p.name for p in source_dir.glob("*.h"))
    for name in [*sources, *headers]:
        h.update(f"\0{name}\0".encode())
        h.update((source_dir / name).read_bytes())
    return h.hexdigest()[:24]


_LIBS: dict = {}


def load_library(path):
    """The ctypes library at ``path`` with the core's signatures (loaded once per path)."""
    key = str(Path(path).resolve())
    if key in _LIBS:
        return _LIBS[key]
    lib = ctypes.CDLL(key)
    vp, dp, ip, c = ctypes.c_void_p, ctypes.POINTER(ctypes.c_double), ctypes.c_int, ctypes.c_double
    sigs = {
        "evr_model_parse": (vp, [ctypes.c_char_p, ctypes.c_size_t, ctypes.c_char_p, ctypes.c_size_t]),
        "evr_model_free": (None, [vp]),
        "evr_core_new": (vp, [vp]),
        "evr_core_free": (None, [vp]),
        "evr_core_configure": (ip, [vp, c, dp, dp]),
        "evr_core_init": (ip, [vp, c, c, c, c]),
        "evr_core_step": (ip, [vp, c, c, c]),
        "evr_core_check_inputs": (ip, [vp, c, c]),
        "evr_core_state_size": (ip, [vp]),
        "evr_core_output_size": (ip, [vp]),
        "evr_core_state": (dp, [vp]),
        "evr_core_outputs": (dp, [vp]),
        "evr_core_message": (ctypes.c_char_p, [vp]),
        "evr_canonical_step": (c, [c]),
        "evr_core_set_mesh_model": (ip, [vp, ip]),
        "evr_core_mesh_model": (ip, [vp]),
        "evr_core_periodic_start": (ip, [vp, c, c, c, dp, ctypes.POINTER(ctypes.c_int)]),
    }
    for name, (res, args) in sigs.items():
        f = getattr(lib, name)
        f.restype, f.argtypes = res, args
    _LIBS[key] = lib
    return lib


class CoreError(ValueError):
    """The C core refused a call (the message is the core's)."""


class Core:
    """One C model and instance: ``init``, ``step``, ``state``/``outputs`` (numpy views)."""

    def __init__(self, library, resource: bytes):
        self._lib = library if not isinstance(library, (str, Path)) else load_library(library)
        err = ctypes.create_string_buffer(1024)
        self._data = bytes(resource)
        self._model = self._lib.evr_model_parse(self._data, len(self._data), err, len(err))
        if not self._model:
            raise CoreError(err.value.decode(errors="replace"))
        self._core = self._lib.evr_core_new(self._model)
        if not self._core:
            self._lib.evr_model_free(self._model)
            raise CoreError("the core could not be created (out of memory or invalid damping)")
        self._views()
        self._step = self._lib.evr_core_step

    def _views(self) -> None:
        n_x, n_y = self._lib.evr_core_state_size(self._core), self._lib.evr_core_output_size(self._core)
        self.state = np.ctypeslib.as_array(self._lib.evr_core_state(self._core), shape=(n_x,))
        self.outputs = np.ctypeslib.as_array(self._lib.evr_core_outputs(self._core), shape=(n_y,))

    @property
    def mesh_model(self) -> str:
        return "nonlinear" if self._lib.evr_core_mesh_model(self._core) else "linear"

    def set_mesh_model(self, mesh_model: str) -> None:
        """"linear" or "nonlinear" (before :meth:`init`); the state grows by the contact state
        (:data:`reducer_fmu.dynamics.nonlinear_mesh.STATE_EXTRA`) in the nonlinear mesh: take ``state`` anew."""
        if mesh_model not in ("linear", "nonlinear"):
            raise ValueError(f"mesh model must be 'linear' or 'nonlinear', got {mesh_model!r}")
        self._check(self._lib.evr_core_set_mesh_model(self._core, int(mesh_model == "nonlinear")))
        self._views()

    def _check(self, rc: int) -> None:
        if rc != 0:
            raise CoreError(self._lib.evr_core_message(self._core).decode(errors="replace"))

    def configure(self, gain: float, switches=None, damping=None) -> None:
        def arr(a):
            if a is None:
                return None
            a = np.ascontiguousarray(a, dtype=float)
            return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

        self._check(self._lib.evr_core_configure(self._core, float(gain), arr(switches), arr(damping)))

    def init(self, speed: float, torque: float, angle: float = 0.0, time: float = 0.0) -> None:
        self._check(self._lib.evr_core_init(self._core, speed, torque, angle, time))

    def step(self, h: float, speed: float, torque: float) -> None:
        """Advance one communication step; raises :class:`CoreError` (state unchanged) on bad input."""
        if self._step(self._core, h, speed, torque) != 0:
            raise CoreError(self._lib.evr_core_message(self._core).decode(errors="replace"))

    def periodic_start(self, h: float, speed: float, torque: float) -> tuple[float, int]:
        """After :meth:`init`: the state on the periodic steady state for steps of ``h`` (s)
        (:mod:`reducer_fmu.dynamics.periodic_start`); returns (residual left, periods stepped);
        raises :class:`CoreError` (state unchanged)."""
        ratio, periods = ctypes.c_double(), ctypes.c_int()
        rc = self._lib.evr_core_periodic_start(self._core, h, speed, torque, ctypes.byref(ratio), ctypes.byref(periods))
        self._check(min(rc, 0))  # 1: converged short of the tolerance (the caller sees the residual)
        return ratio.value, periods.value

    def close(self) -> None:
        if getattr(self, "_core", None):
            self._lib.evr_core_free(self._core)
            self._lib.evr_model_free(self._model)
            self._core = self._model = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter teardown
            pass


def simulate(core: Core, speed, torque, h: float):
    """Like :func:`reducer_fmu.dynamics.forced_response.simulate` on the C core: ``(times, y (n+1, outputs), state)``."""
    speed = np.asarray(speed, dtype=float)
    torque = np.broadcast_to(np.asarray(torque, dtype=float), speed.shape)
    core.init(float(speed[0]), float(torque[0]))
    rows, times = [core.outputs.copy()], [core.state[1]]
    for s, t in zip(speed, torque):
        core.step(h, float(s), float(t))
        rows.append(core.outputs.copy())
        times.append(core.state[1])
    return np.array(times), np.array(rows), core.state.copy()


if __name__ == "__main__":  # python -m reducer_fmu.fmu.native.binding OUT.so
    print(compile_library(sys.argv[1] if len(sys.argv) > 1 else LIBRARY_NAME))
