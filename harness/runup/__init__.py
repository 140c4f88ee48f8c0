"""The run-up through the FMU, the main job (``reducer runup``, docs/usage.md).

* :mod:`.ramp`: options and their checks, the default duration, the input signal, the
  in-process run-up, the resonance table;
* :mod:`.job`: the job: FMU cache, simulation through fmpy, order analysis, result files;
* :mod:`.channel_shares`: each excitation channel's share of the response;
* :mod:`.report`: plots, UFF files and ``report.html``.
"""
import lazy_loader

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    "ramp": ["CHANNELS", "OptionError", "check_options", "default_duration", "input_signal",
            "simulate_in_process", "resonance_table", "format_resonance_table", "model_channels"],
    "job": ["DEFAULT_SAMPLE_RATE", "cached_fmu", "simulate", "analyse", "run"],
})
