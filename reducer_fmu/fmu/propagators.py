"""The numpy step's propagators in the pythonfmu slave, one per communication step size.

A communication step ``h`` is stepped as ``chunks`` equal steps of one propagator
(:func:`reducer_fmu.dynamics.forced_response.propagator`), so that no step spans more
than :data:`MAX_SUBSTEPS` table increments at the top speed. The propagators of the
recent step sizes are kept (:class:`StepPropagators`), keyed by the canonical step, so
that fmpy's jittering steps and a replay after a state restore use the same one.
"""
from __future__ import annotations

import math
from collections import OrderedDict

from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.fmu.native import resource as core_resource

MAX_SUBSTEPS = core_resource.MAX_SUBSTEPS


def canonical_step(h: float) -> float:
    """The step size ``h`` (s) to 12 significant digits."""
    # fmpy's steps jitter in the last bits ((n+1)h - nh); 12 digits make the propagator
    # (and so a replay after a state restore) independent of that history
    return float(f"{h:.12g}")


class StepPropagators:
    """The propagators of one DynamicModel ``dm`` by step size (small caches)."""

    def __init__(self, dm):
        self.dm = dm
        self._props = OrderedDict()  # canonical step -> (propagator, chunks)
        self._by_step = {}  # step size as received -> the same entry (skips canonicalising)

    def __call__(self, h: float):
        """(propagator, chunks): ``chunks`` equal steps of ``prop.h`` make the step ``h`` (s)."""
        entry = self._by_step.get(h)
        if entry is None:
            entry = self._propagator_for(canonical_step(h))
            if len(self._by_step) >= 64:
                self._by_step.clear()
            self._by_step[h] = entry
        return entry

    def _propagator_for(self, hc: float):
        if hc in self._props:
            self._props.move_to_end(hc)
            return self._props[hc]
        dm = self.dm
        m_max = min(MAX_SUBSTEPS, len(dm.sub_steps) - 2)
        m_total = math.ceil(float(dm.speed[-1]) * hc / dm.d_angle - 1e-9)
        chunks = max(1, math.ceil(m_total / m_max))
        entry = (dynamics.propagator(dm, hc / chunks), chunks)
        self._props[hc] = entry
        while len(self._props) > 8:
            self._props.popitem(last=False)
        return entry
