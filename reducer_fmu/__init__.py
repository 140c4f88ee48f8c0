"""reducer-fmu: gear whine of electric-vehicle reducers, from tooth-flank errors to housing vibration.

The chain, one package a layer; each imports only the layers below it (the import contracts
in pyproject.toml, checked by tests/test_layout.py):

* :mod:`reducer_fmu.model`: the model file: schema, validation, SI conversion, model hash;
* :mod:`reducer_fmu.excitation`: gear geometry, surface errors, friction, mesh stiffness, loaded
  transmission error, contact laws, both flanks -> the excitation tables and their validity;
* :mod:`reducer_fmu.structure`: shafts, gears, bearings, mesh element, driveline, housing
  (the frame housing, and the solid FE housing in :mod:`reducer_fmu.structure.solid`),
  assembly, damping, modal analysis, calibration;
* :mod:`reducer_fmu.dynamics`: the modal model the FMU steps, its linear and nonlinear mesh
  steps, the steady-state order response, each excitation channel's response;
* :mod:`reducer_fmu.fmu`: the FMI 2.0 co-simulation FMUs: variables, modelDescription, the
  pythonfmu slave, the native C FMU (:mod:`reducer_fmu.fmu.native`), their builds.

The fmpy harness (order tracking, the jobs, the ``reducer`` command) is :mod:`harness`, above
all of these. Units are SI inside; mm, um and rpm only at the edges, always labelled.
"""
# Enters the FMU caches' keys (harness.runup.fmu_cache.cached_fmu): an FMU built under another
# layout of the package is never reused.
LAYOUT_VERSION = 2

