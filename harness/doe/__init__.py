"""Sensitivity studies (``reducer doe``, docs/doe.md): which surface error acts on which order.

:mod:`.design` (nested Sobol' design, factors), :mod:`.worker` and :mod:`.backends` (runs
through the FMU, serial or on dask), :mod:`.records` (``runs.csv``, resume),
:mod:`.metrics`, :mod:`.study`, :mod:`.surrogates`, :mod:`.contributions`,
:mod:`.adaptive` (the design doubles until the surrogates validate), :mod:`.plots`,
:mod:`.report`, and the job :mod:`.job` (:mod:`.phases`: the phase split it prints).
"""
import lazy_loader

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    "study": ["prepare_study", "Study"],
    "design": ["StudyError", "Factor", "parse_factor"],
    "job": ["run"],
})
