"""The run-up through the FMU, the main job (``reducer runup``, docs/usage.md).

* :mod:`.ramp`: options and their checks, the modes' sweep-rate rules (linear default
  duration, the ``a = c n^2`` constant), the linear input signal, the in-process run-up, the
  resonance table;
* :mod:`.sweep`: the adaptive speed profile (the modes' rules and the steady state's curvature);
* :mod:`.settings`: the sampling and processing settings (sample rate, block lengths);
* :mod:`.options`: the command-line options and their parsing;
* :mod:`.fmu_cache`: the FMU built once per model and code;
* :mod:`.fmu_model`: the model bundled in an FMU, the FMU's dynamic model, the modal table;
* :mod:`.host_loop`: the FMI host loop (one setReal, doStep, getReal per step; compiled loop), also
  at fmpy's communication points with fmpy's interpolated inputs (the cycle's run);
* :mod:`.simulation`: the FMU run through the host loop (pythonfmu in a worker process), its
  outputs and units;
* :mod:`.analysis`: order cuts, peaks, steady state, map, Campbell, resonances.json's sections;
* :mod:`.result_files`: runup.npz, runup.csv and runup.mf4;
* :mod:`.job`: the job (``reducer runup``) over all of them;
* :mod:`.channel_shares`: each excitation channel's share of the response;
* :mod:`.report`: plots, UFF files and ``report.html``.
"""
import lazy_loader

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    "ramp": ["CHANNELS", "OptionError", "check_options", "default_duration", "mode_rule_constant",
             "input_signal",
            "simulate_in_process", "runup_record", "resonance_table", "format_resonance_table", "model_channels"],
    "settings": ["DEFAULT_SAMPLE_RATE"],
    "fmu_cache": ["cached_fmu"],
    "simulation": ["simulate"],
    "host_loop": ["run_fmu", "fmpy_points", "fmpy_inputs"],
    "sweep": ["adaptive_profile", "profile_signal"],
    "analysis": ["analyse"],
    "job": ["run"],
})
