"""The small jobs of the ``reducer`` command, each a module with ``add_arguments`` and ``run``:
:mod:`.excitation` (``reducer excitation``), :mod:`.modes`, :mod:`.housing`,
:mod:`.calibrate`, :mod:`.orders` (the steady-state order response) and :mod:`.flanks`
(measured flank traces). Usage: docs/usage.md.
"""
import lazy_loader

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    "orders": ["steady_state_study"],
})
