"""Order analysis of run-up signals (docs/method.md section 8), one module per concept:

* :mod:`.angle_domain`: shaft angle, anti-alias FIR, resampling to a uniform angle grid
  (computed order tracking), the unit and order conventions (eq. 43);
* :mod:`.spectra`: order spectra, the order-amplitude estimator, order cuts and maps;
* :mod:`.peaks`: the peak estimator of order cuts, natural-frequency matching;
* :mod:`.campbell_diagram`: the frequency x rpm Campbell diagram;
* :mod:`.model_orders`: the orders a model's gear pair excites, labelled;
* :mod:`.plots`: order-cut figures.

Plain functions over arrays; rpm and Hz at the edges, labelled.
"""
import lazy_loader

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    "angle_domain": ["RPM_PER_RAD_S", "TWO_PI", "AntiAliasDesign", "anti_alias_design", "anti_alias_filter",
                    "excitation_frequency_hz", "order_of", "resample_angle", "samples_per_rev_for",
                    "shaft_angle"],
    "campbell_diagram": ["campbell"],
    "model_orders": ["TrackedOrder", "tracked_orders"],
    "peaks": ["PEAK_ESTIMATOR", "FrequencyMatches", "ResonancePeaks", "cut_maximum",
             "match_natural_frequencies", "parabolic_vertex", "resonance_peaks"],
    "spectra": ["SCALINGS", "BlockSettings", "OrderCut", "order_amplitudes", "order_cut", "order_map",
               "order_spectra", "track_orders"],
})
