"""The FMI 2.0 co-simulation FMUs of the reducer: two kinds, one set of variables (docs/fmu.md).

* :mod:`.variables`: parameters, inputs and outputs of both kinds; :mod:`.description`:
  variable metadata and model structure of modelDescription.xml, with :mod:`.fmi_units`
  (units, display units), :mod:`.fmi_schema` (element order) and :mod:`.cosim_capabilities`;
* the pythonfmu FMU: :mod:`.slave` (with :mod:`.configuration`, :mod:`.propagators`,
  :mod:`.compiled_core`, :mod:`.state`, :mod:`.bundle`), its build
  :mod:`.build` (:func:`build_fmu`), and :mod:`.pythonfmu_exit`, the guard against
  pythonfmu 0.7.0's exit-time abort;
* the native FMU: the C core and FMI layer with their ctypes binding and resource writer in
  :mod:`.native`, its build :mod:`.native_build` (:func:`build_native_fmu`).
"""
from reducer_fmu import _lazy

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submod_attrs={
    "build": ["build_fmu", "read_build_info"],
    "native_build": ["build_native_fmu", "rewrite_resource"],
    "variables": ["parameters_for", "model_outputs"],
    "pythonfmu_exit": ["guard_exit"],
})
