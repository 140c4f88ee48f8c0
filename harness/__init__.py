"""The fmpy harness: what an engineer runs against the reducer FMU, above all of :mod:`reducer_fmu`.

Layers, each importing only those below it (pyproject.toml's import contracts):

* :mod:`harness.cli`: the ``reducer`` command, one sub-command per job;
* the jobs, independent of each other: :mod:`harness.doe` (sensitivity studies),
  :mod:`harness.cycle` (drive cycles) and :mod:`harness.jobs` (the small jobs: excitation,
  modes, housing, calibration, steady-state orders, measured flanks);
* :mod:`harness.runup`: the main job, the run-up through the FMU, which the others build on;
* :mod:`harness.orders`: order tracking: angle domain, spectra, cuts and maps, peaks,
  Campbell diagram, the orders a model excites;
* :mod:`harness.output`: the shared outputs: NVH files (UFF 58, MDF4), plots, HTML, progress.
"""
import lazy_loader

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    "cli": ["main"],
})
