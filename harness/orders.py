"""Order analysis of run-up signals: one import for the whole chain.

The chain lives in one module per concept; this module gathers their public names so
that ``from harness import orders`` keeps working:

* :mod:`harness.angle_domain`: shaft angle, anti-alias FIR, resampling to a uniform angle
  grid (computed order tracking), the unit and order conventions (eq. 43);
* :mod:`harness.order_spectra`: order spectra, the order-amplitude estimator, order cuts
  and maps of the resampled signal;
* :mod:`harness.campbell`: the frequency x rpm Campbell diagram;
* :mod:`harness.order_peaks`: the peak estimator of order cuts, natural-frequency matching;
* :mod:`harness.model_orders`: the orders a model's gear pair excites.
"""
from __future__ import annotations

from .angle_domain import (RPM_PER_RAD_S, TWO_PI, AntiAliasDesign, anti_alias_design,
                           anti_alias_filter, excitation_frequency_hz, order_of, resample_angle,
                           samples_per_rev_for, shaft_angle)
from .campbell import campbell
from .model_orders import TrackedOrder, tracked_orders
from .order_peaks import (PEAK_ESTIMATOR, FrequencyMatches, ResonancePeaks, cut_maximum,
                          match_natural_frequencies, parabolic_vertex, resonance_peaks)
from .order_spectra import (SCALINGS, BlockSettings, OrderCut, order_amplitudes, order_cut,
                            order_map, order_spectra, track_orders)

__all__ = [
    "RPM_PER_RAD_S",
    "TWO_PI",
    "AntiAliasDesign",
    "anti_alias_design",
    "anti_alias_filter",
    "excitation_frequency_hz",
    "order_of",
    "resample_angle",
    "samples_per_rev_for",
    "shaft_angle",
    "campbell",
    "TrackedOrder",
    "tracked_orders",
    "PEAK_ESTIMATOR",
    "FrequencyMatches",
    "ResonancePeaks",
    "cut_maximum",
    "match_natural_frequencies",
    "parabolic_vertex",
    "resonance_peaks",
    "SCALINGS",
    "BlockSettings",
    "OrderCut",
    "order_amplitudes",
    "order_cut",
    "order_map",
    "order_spectra",
    "track_orders",
]
