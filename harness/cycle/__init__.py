"""Drive cycles (``reducer cycle``, docs/cycle.md): a speed/torque trace through the FMU.

:mod:`.trace` (the trace file, its checks, resampling, tip-in/tip-out events),
:mod:`.analysis` (contact, event peaks, spectrograms and orders), :mod:`.plots`, and the
job :mod:`.job`.
"""
import lazy_loader

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    "trace": ["read_trace", "Trace", "TraceError", "torque_reversals"],
    "job": ["simulate", "run"],
})
