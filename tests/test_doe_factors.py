"""DOE study runner: the factors (display units and raw FMU parameters, in SI at the FMU) and
the study's tracked orders (the run-up's, following the varied waviness).
"""
from __future__ import annotations

import math

import pytest

from harness.doe import metrics as metrics
from harness.doe import worker as worker
from harness.doe.design import StudyError, resolve_factors
from harness.doe.study import FACTOR_PARAMETERS
from reducer_fmu.model.units import DEG, UM

from conftest import DEFAULT_MODEL
from doe_helpers import FMU_PARAMS


# ------------------------------------------------------------------ factors
def test_factors_map_to_fmu_parameters_in_si():
    f = resolve_factors([], FMU_PARAMS, FACTOR_PARAMETERS)
    assert [(x.name, x.parameter) for x in f] == [("ra_um", "Ra"), ("waviness_pp_um", "waviness_pp"),
                                                  ("waviness_angle_deg", "waviness_angle")]
    assert (f[0].low, f[0].high, f[1].low, f[1].high, f[2].low, f[2].high) == (0.4, 1.6, 2.5, 10.0, 10.0, 40.0)
    plan = metrics.SamplingPlan(1e-4, 3, 4, 1, 1, 4)
    point = {"run_id": "abc", "ra_um": 0.8, "waviness_pp_um": 5.0, "waviness_angle_deg": 30.0}
    spec = worker.build_specs(f, [point], 400.0, 50.0, plan, ("dte",))[0]
    params = dict(spec.parameters)
    assert params["Ra"] == pytest.approx(0.8e-6, rel=1e-15)
    assert params["waviness_pp"] == pytest.approx(5e-6, rel=1e-15)
    assert params["waviness_angle"] == pytest.approx(math.pi / 6, rel=1e-15)
    assert dict(spec.record) == {"ra_um": 0.8, "waviness_pp_um": 5.0, "waviness_angle_deg": 30.0}

    f = resolve_factors(["ra_um=0.5:1.0", "mesh_damping_ratio=0.03:0.1"], FMU_PARAMS, FACTOR_PARAMETERS)
    assert [(x.name, x.low, x.high, x.scale) for x in f][::3] == [("ra_um", 0.5, 1.0, 1e-6),
                                                               ("mesh_damping_ratio", 0.03, 0.1, 1.0)]
    # a raw SI name replaces the default factor that sets the same parameter, in its place
    f = resolve_factors(["Ra=4e-7:1.6e-6"], FMU_PARAMS, FACTOR_PARAMETERS)
    assert [(x.name, x.parameter, x.scale) for x in f][0] == ("Ra", "Ra", 1.0) and len(f) == 3
    for bad, msg in [(["Ra=4e-7:1.6e-6", "ra_um=0.4:1"], "both set"), (["nope=1:2"], "unknown"),
                     (["waviness_waves_per_rev=10:80"], "Integer"), (["ra_um=1:2", "ra_um=1:3"], "twice"),
                     (["ra_um=2:1"], "low")]:
        with pytest.raises(StudyError, match=msg):
            resolve_factors(bad, FMU_PARAMS, FACTOR_PARAMETERS)
    with pytest.raises(StudyError, match="does not have"):
        resolve_factors([], {"Ra": "Real"}, FACTOR_PARAMETERS)


def test_tracked_orders_of_the_default_model():
    """The DOE tracks the run-up's orders (CONTRACTS.md C2): the same tracked_orders call with the
    same default top order. The default model (z1 = 23, pinion q = 70) gives the mesh orders
    23 k up to 4 x 23 and the waviness order 70 with its sidebands |23 k +/- 70| up to 70 + 23.
    A model without waviness of its own gets the orders of the waviness its runs will have."""
    from harness.doe.study import study_orders
    from harness.orders.model_orders import tracked_orders
    from reducer_fmu.model.schema import load_model, with_overrides

    model = load_model(DEFAULT_MODEL)
    factors = resolve_factors([], FMU_PARAMS, FACTOR_PARAMETERS)
    got = study_orders(model, factors)
    assert got == tracked_orders(model)
    top = 70 + 23
    expected = {23.0 * k for k in range(1, 5)} | {70.0} | {float(abs(23 * k + s * 70)) for k in range(1, 5)
                                                            for s in (-1, 1)}
    assert [o.order for o in got] == sorted(o for o in expected if 0 < o <= top)
    assert [o.order for o in got if o.kind == "mesh"] == [23.0, 46.0, 69.0, 92.0]
    assert study_orders(model, factors, 3.5 * 23) == tracked_orders(model, 3.5 * 23)  # --max-order
    ideal = with_overrides(model, **{"surface.pinion.waviness_pp_um": 0.0})
    assert [o.kind for o in tracked_orders(ideal)] == ["mesh"] * 3
    assert study_orders(ideal, factors) == tracked_orders(model)  # the waviness_pp factor brings q = 70 in


def test_every_waviness_component_and_ra_are_factors_and_the_orders_follow_them():
    """Issue 10 in the DOE: any Real field of any waviness component of either member is a factor
    (display units, or the raw FMU parameter in SI), reaching the FMU in SI; the study's orders and
    period are those of the model with each varied amplitude at the top of its range."""
    from harness.doe.study import factor_aliases, study_orders, wavy_model
    from harness.orders.model_orders import tracked_orders
    from reducer_fmu.fmu.variables import parameters_for
    from reducer_fmu.model.schema import load_model, with_overrides
    from reducer_fmu.excitation.waviness import excitation_period
    from reducer_fmu.excitation.geometry import pair_geometry

    base = load_model(DEFAULT_MODEL)
    model = with_overrides(base, **{"surface.pinion.components": [{"pp_um": 0.0, "waves_per_rev": 31,
                                                                   "angle_deg": 0.0, "phase_deg": 0.0}],
                                    "surface.gear.waviness_waves_per_rev": 37})
    params = {p.name: "Integer" if p.integer else "Boolean" if p.boolean else "Real" for p in parameters_for(model)}
    aliases = factor_aliases(model)
    assert aliases["waviness_2_pp_um"] == ("waviness_2_pp", UM) and aliases["gear_waviness_angle_deg"][1] == DEG
    assert "waviness_2_waves_per_rev" not in aliases  # Integer: not a continuous factor
    specs = ["waviness_2_pp_um=0:4", "waviness_2_phase_deg=0:90", "gear_waviness_pp_um=0:2", "ra_um=0.4:1.6"]
    f = resolve_factors(specs, params, aliases)
    assert [x.parameter for x in f] == ["Ra", "waviness_pp", "waviness_angle", "waviness_2_pp", "waviness_2_phase",
                                        "gear_waviness_pp"]
    plan = metrics.SamplingPlan(1e-4, 3, 4, 1, 1, 4)
    point = {"run_id": "abc", "ra_um": 1.2, "waviness_pp_um": 5.0, "waviness_angle_deg": 30.0,
             "waviness_2_pp_um": 3.0, "waviness_2_phase_deg": 45.0, "gear_waviness_pp_um": 1.5}
    got = dict(worker.build_specs(f, [point], 400.0, 50.0, plan, ("dte",))[0].parameters)
    assert got["waviness_2_pp"] == pytest.approx(3e-6, rel=1e-15) and got["Ra"] == pytest.approx(1.2e-6, rel=1e-15)
    assert got["waviness_2_phase"] == pytest.approx(math.pi / 4, rel=1e-15)
    assert got["gear_waviness_pp"] == pytest.approx(1.5e-6, rel=1e-15)
    with pytest.raises(StudyError, match="Integer"):
        resolve_factors(["waviness_2_waves_per_rev=10:80"], params, aliases)
    # orders and period: every varied amplitude at its top (the model itself has them at 0)
    wavy = with_overrides(model, **{"surface.pinion.waviness_pp_um": 10.0, "surface.pinion.components.0.pp_um": 4.0,
                                    "surface.gear.waviness_pp_um": 2.0})
    assert wavy_model(model, f).hash == wavy.hash
    orders = [o.order for o in study_orders(model, f)]
    assert orders == [o.order for o in tracked_orders(wavy)]
    assert {31.0, 70.0, 23.0 + 31.0, 23.0 * 2 - 31.0} <= set(orders)
    assert 31.0 not in [o.order for o in tracked_orders(model)]  # the model itself has no second component
    assert any(abs(o - 37 * 23 / base.pair.z2) < 1e-9 for o in orders)  # the gear's, in pinion orders
    g = pair_geometry(model.pair)
    assert excitation_period(g, wavy_model(model, f).surface) == excitation_period(g, wavy.surface)
