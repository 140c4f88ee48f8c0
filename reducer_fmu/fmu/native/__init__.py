"""The native FMU's numerics: the C core and FMI 2.0 layer (``*.c``, ``*.h`` here), their
ctypes binding and compiler call (:mod:`.binding`), and the resource file the C core reads
(:mod:`.resource`, format ``EVRCORE3``).
"""
from reducer_fmu import _lazy

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submod_attrs={
    "binding": ["compile_library", "load_library", "CompileError", "Core"],
    "resource": ["write_core_resource"],
})
