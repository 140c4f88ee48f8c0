"""The reducer's forced response: the modal model the FMU steps (method.md eqs. 38-42).

* :mod:`.modal_model`: modes, damping, the excitation columns (:func:`build_dynamic_model`);
* :mod:`.mesh_forces`: the load-centre and friction channels as generalised forces on the mesh nodes;
* :mod:`.table_lookup`: the tables' layout in the model and their reads at a step's angles;
* :mod:`.integrators`: exact modal integrators (ZOH/FOH) and Newmark;
* :mod:`.input_checks`: the speed and torque the model accepts (:func:`check_inputs`);
* :mod:`.forced_response`: the linear drive-flank step (:func:`step`, :func:`simulate`), handing
  the coast flank and the nonlinear mesh to :mod:`.mesh_step`;
* :mod:`.nonlinear_mesh`, :mod:`.both_flanks`, :mod:`.mesh_step`: the mesh force as an input, both
  flanks with backlash (the scheme, the model's data, the step);
* :mod:`.steady_state`: the steady-state order response (eqs. S1-S3), no time simulation;
* :mod:`.channel_response`: each excitation channel's own response.

Nothing here knows about FMI. SI throughout; accelerations m/s2.
"""
from reducer_fmu import _lazy

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submod_attrs={
    "modal_model": ["build_dynamic_model", "DynamicModel", "InputError", "modal_damping_ratios",
                   "DEFAULT_CUTOFF_HZ", "SCALAR_OUTPUTS", "STATE_SIZE_FIXED"],
    "forced_response": ["step", "simulate", "initial_state", "propagator", "outputs",
                       "validity_message", "mean_ste", "acc_output_names", "seat_response"],
    "input_checks": ["check_inputs"],
    "steady_state": ["steady_state_orders", "SteadyState"],
    "channel_response": ["only_channel", "simulate_channels"],
})
