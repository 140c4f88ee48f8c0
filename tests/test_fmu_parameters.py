"""The product FMU's (issue 4) parameters: they select the tables (bundled or recomputed) and
the modal model, switch excitation channels and flag the linear model's validity; every
waviness component is a parameter. Each case equals the in-process model.
"""
from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.structure import loaded_tables  # as the FMU builds and recomputes them
from reducer_fmu.fmu.build import build_fmu
from reducer_fmu.fmu.configuration import structure_and_modes
from reducer_fmu.fmu.variables import parameters_for
from reducer_fmu.structure.assembly import build_structure
from reducer_fmu.excitation.geometry import pair_geometry
from reducer_fmu.model.units import RPM
from reducer_fmu.model.schema import load_model, with_overrides

from conftest import DEFAULT_MODEL
from fmu_helpers import H, OUTPUTS, PARAMETER_RUN, rel_diff, run_script


def _constant(speed, torque, n):
    return {"speed": [speed] * n, "torque": [torque] * n}


def test_only_the_damping_leaves_the_static_key(default_model):
    """The FMU keeps the bundled tables' static misalignment when a change leaves the static key
    (reducer_fmu.fmu.bundle.static_key): the damping parameters do; the mounts and the operating
    torque (the bearings' static load) do not (that the damping does not move the misalignment is
    checked by solving in test_parameters_select_tables_and_model)."""
    from reducer_fmu.fmu.bundle import static_key, structure_key

    damped = with_overrides(default_model, **{"damping.mesh_damping_ratio": 0.1, "damping.modal_ratio": 0.03})
    assert structure_key(damped) != structure_key(default_model)
    assert static_key(damped) == static_key(default_model)
    for key, value in (("mounts.translational_stiffness_n_per_m", [2.0e8, 5.0e8, 5.0e8]),
                       ("operating.input_torque_nm", 60.0), ("housing.youngs_modulus_pa", 7.0e10)):
        assert static_key(with_overrides(default_model, **{key: value})) != static_key(default_model), key


@pytest.mark.slow
def test_parameters_select_tables_and_model(fmu_path, tmp_path, default_model, built, default_modes):
    """Ideal surfaces: recomputed tables, mesh-order spectrum; gain 0: static mesh force;
    a damping change: bundled tables, another modal model. Each equals the in-process model."""
    f_mesh = 1000.0  # Hz: a mesh period of exactly 20 communication steps
    speed = f_mesh / default_model.pair.z1 * 2.0 * math.pi
    n_ideal = 3000
    ramp_t = list(np.linspace(50.0, 280.0, 200))  # from 50 N.m: the crowned default flanks flag 25 N.m
    spec = {"ideal": {"params": {"waviness_pp": 0.0}} | _constant(speed, 50.0, n_ideal),
            "no_excitation": {"params": {"excitation_gain": 0.0}, "speed": [speed] * 200, "torque": ramp_t},
            "damping": {"params": {"mesh_damping_ratio": 0.1}} | _constant(speed, 50.0, 200),
            # issue 10: the load-centre and friction channels off = the single TE channel
            "te_only": {"params": {"channel_load_centre": False, "channel_friction": False},
                        # from 50 N.m: the crowned default flanks flag the 25 N.m column
                        "speed": list(np.linspace(speed, 3 * speed, 300)), "torque": list(np.linspace(50, 90, 300))},
            "no_friction": {"params": {"channel_friction": False}} | _constant(speed, 50.0, 200),
            # 10 and 25 N.m are flagged in the default tables (contact opens): one warning per instance
            # (the linear mesh's warning: the default model runs the nonlinear mesh, which models the loss)
            "flagged": {"params": {"nonlinear_mesh": False}, "speed": [speed] * 300,
                        "torque": list(np.linspace(50.0, 10.0, 300))}}
    for case in spec.values():  # the linear mesh's parameters and properties (the default model runs the nonlinear)
        case["params"]["nonlinear_mesh"] = False
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    info = json.loads(run_script(PARAMETER_RUN, fmu_path, tmp_path / "p.npz", tmp_path / "spec.json"))
    got = dict(np.load(tmp_path / "p.npz"))
    for name in spec:
        assert info[name]["init_status"] == 0, info[name]["messages"]
    logs = {k: "\n".join(m for _, m in v["messages"]) for k, v in info.items()}
    assert "excitation tables: recomputed" in logs["ideal"]
    assert "excitation tables: bundled" in logs["damping"] and "mesh_damping_ratio" in logs["damping"]
    assert "excitation tables: bundled" in logs["te_only"] and "channels te, linear mesh, model" in logs["te_only"]

    # the in-process models and tables of the default structure share its assembly and modes (surface
    # errors, channels and gain do not enter them; the FMU shares them the same way,
    # reducer_fmu.fmu.configuration; the tables built with it equal those built without, bit for bit)
    st, modes = default_modes["structure"], default_modes["modes"]  # as structure_and_modes gives them
    # and its static misalignments (a static solve per flank and table torque), solved once; a damping
    # change does not move them (checked at two torques: the FMU keeps the bundled tables for it
    # without solving, reducer_fmu.fmu.bundle.static_key)
    misalignments = {"misalignment_um": loaded_tables.mesh_misalignment_um(default_model, None, st),
                     "coast_misalignment_um": loaded_tables.mesh_misalignment_um(default_model, None, st, flank="coast")}
    m_damp = with_overrides(default_model, **{"damping.mesh_damping_ratio": 0.1})
    st_damp = build_structure(m_damp)
    ends = [0, -1]
    for key, flank in (("misalignment_um", "drive"), ("coast_misalignment_um", "coast")):
        solved = loaded_tables.mesh_misalignment_um(m_damp, np.asarray(default_model.tables.torque)[ends], st_damp,
                                                    flank=flank)
        assert np.array_equal(solved, misalignments[key][ends]), key

    def model_of(m, tabs, **kw):
        return dynamics.build_dynamic_model(m, tabs, structure=st, modes=modes, mesh_model="linear", **kw)

    # channels off: the single-channel model (to 1e-12: the FMU steps in the compiled core), and
    # in process bit for bit the one of tables without channel arrays
    te_tables = loaded_tables.build_tables(default_model, channels=False, structure=st, **misalignments)
    y_te = []
    for tabs in (built["tables"], te_tables):
        dm_te = model_of(default_model, tabs, channels=("te",))
        y_te.append(dynamics.simulate(dm_te, spec["te_only"]["speed"], spec["te_only"]["torque"], H)[1])
    assert np.array_equal(y_te[0], y_te[1])
    assert rel_diff(got["te_only"][:, :-1], y_te[0]) <= 1e-12
    dm_nf = model_of(default_model, built["tables"], channels=("te", "load_centre"))
    _, y_nf, _ = dynamics.simulate(dm_nf, spec["no_friction"]["speed"], spec["no_friction"]["torque"], H)
    assert rel_diff(got["no_friction"][:, :-1], y_nf) <= 1e-12
    # validity: one warning per instance, naming the point and the reason; none at the default point
    warned = [m for s_, m in info["flagged"]["messages"] if s_ == 1 and "outside the linear model" in m]
    assert len(warned) == 1 and "contact loss" in warned[0], info["flagged"]["messages"]
    assert not any("outside the linear model" in m for v in info.values() if v is not info["flagged"]
                   for _, m in v["messages"])

    # ideal surfaces == in-process model with the same override and freshly built tables
    m_ideal = with_overrides(default_model, **{"surface.pinion.waviness_pp_um": 0.0})
    dm_ideal = model_of(m_ideal, loaded_tables.build_tables(m_ideal, structure=st, **misalignments))
    _, y_ideal, _ = dynamics.simulate(dm_ideal, spec["ideal"]["speed"], spec["ideal"]["torque"], H)
    assert rel_diff(got["ideal"][:, :-1], y_ideal) <= 1e-12
    dm_damp = dynamics.build_dynamic_model(m_damp, built["tables"], mesh_model="linear", structure=st_damp)
    _, y_damp, _ = dynamics.simulate(dm_damp, spec["damping"]["speed"], spec["damping"]["torque"], H)
    assert rel_diff(got["damping"][:, :-1], y_damp) <= 1e-12
    dm_default = model_of(default_model, built["tables"])
    _, y_default, _ = dynamics.simulate(dm_default, spec["damping"]["speed"], spec["damping"]["torque"], H)
    assert rel_diff(got["damping"][:, :12], y_default[:, :12]) > 1e-6  # the damping did change

    # spectrum after the transient: 0.1 s = 100 mesh periods, lines on bins of 10 Hz
    acc = got["ideal"][-2000:, :12]
    spectrum = (np.abs(np.fft.rfft(acc - acc.mean(axis=0), axis=0)) ** 2).sum(axis=1)
    freqs = np.fft.rfftfreq(acc.shape[0], H)
    top = freqs[np.argsort(spectrum)[::-1][:5]]
    assert np.allclose(top / f_mesh, np.round(top / f_mesh)) and np.all(top > 0), top
    harmonics = np.isclose(freqs / f_mesh, np.round(freqs / f_mesh)) & (freqs > 0)
    assert spectrum[harmonics].sum() > 0.999 * spectrum.sum()

    # no excitation: the mesh force is the static load, nothing vibrates
    g = pair_geometry(default_model.pair)
    static = np.array(ramp_t) / (g.rb1 * math.cos(g.beta_b))
    y0 = got["no_excitation"]
    assert np.allclose(y0[1:, OUTPUTS.index("mesh_force")], static, rtol=1e-12, atol=0.0)
    assert np.all(y0[:, :12] == 0.0)


@pytest.mark.slow
def test_every_waviness_component_is_a_parameter(tmp_path, default_model, capfd):
    """A model with a waviness spectrum on both members: each component's fields are FMU parameters,
    and setting them gives the in-process model with the same overrides. The build computes its
    own tables here, and writes nothing to stdout (build_fmu.py prints only the FMU's path:
    test_fmu_build gives its builds the session's tables)."""
    text = DEFAULT_MODEL.read_text()
    text = text.replace("[surface.gear]", "[[surface.pinion.components]]\npp_um = 1.0\nwaves_per_rev = 46\n"
                                          "angle_deg = -10.0\nphase_deg = 30.0\n\n[surface.gear]", 1)
    text = text.replace("waviness_pp_um = 0.0                # ASSUMPTION: the study puts waviness on the pinion only",
                        "waviness_pp_um = 0.5", 1).replace("waviness_waves_per_rev = 0\n", "waviness_waves_per_rev = 31\n", 1)
    text = text.replace("torque_nm = [10.0, 25.0, 50.0, 100.0, 150.0, 200.0, 300.0]", "torque_nm = [25.0, 50.0, 100.0]")
    text = text.replace("speed_rpm = [500.0, 1000.0, 2000.0, 4000.0, 6000.0, 8000.0, 10000.0]",
                        "speed_rpm = [1000.0, 4000.0, 6000.0]")
    path = tmp_path / "spectrum.toml"
    path.write_text(text)
    shutil.copy(DEFAULT_MODEL.parent / "ev_reducer.housing.npz", tmp_path)  # the shipped housing superelement
    m = load_model(path)
    assert len(m.surface.pinion.components) == 1 and m.surface.gear.waves_per_rev == 31
    names = {p.name: p for p in parameters_for(m)}
    assert names["waviness_2_pp"].key == "surface.pinion.components.0.pp_um"
    assert names["waviness_2_waves_per_rev"].integer and names["gear_waviness_pp"].key == "surface.gear.waviness_pp_um"
    capfd.readouterr()
    fmu = build_fmu(path, tmp_path / "fmu")
    assert capfd.readouterr().out == ""
    speed = 3000 * RPM
    spec = {"base": {"params": {}} | _constant(speed, 50.0, 150),
            "changed": {"params": {"waviness_2_pp": 2.0e-6, "waviness_2_angle": math.radians(15.0),
                                   "gear_waviness_pp": 1.0e-6, "channel_friction": False}} | _constant(speed, 50.0, 150)}
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    info = json.loads(run_script(PARAMETER_RUN, fmu, tmp_path / "p.npz", tmp_path / "spec.json"))
    got = dict(np.load(tmp_path / "p.npz"))
    logs = {k: "\n".join(msg for _, msg in v["messages"]) for k, v in info.items()}
    assert "excitation tables: recomputed" in logs["changed"]
    # the default parameters load the modal model the build bundled; others build their own
    assert "modal model: bundled" in logs["base"] and "modal model: built in this process" in logs["changed"]
    st, modes = structure_and_modes(m)  # the surface errors do not enter them: one for both models
    misalignments = {"misalignment_um": loaded_tables.mesh_misalignment_um(m, None, st),  # nor these
                     "coast_misalignment_um": loaded_tables.mesh_misalignment_um(m, None, st, flank="coast")}
    for name, over, channels in (("base", {}, None), ("changed", {"surface.pinion.components.0.pp_um": 2.0,
                                                                  "surface.pinion.components.0.angle_deg": 15.0,
                                                                  "surface.gear.waviness_pp_um": 1.0},
                                                      ("te", "load_centre"))):
        mm = with_overrides(m, **over) if over else m
        d = dynamics.build_dynamic_model(mm, loaded_tables.build_tables(mm, structure=st, **misalignments),
                                         channels=channels, structure=st, modes=modes)
        _, y, _ = dynamics.simulate(d, spec[name]["speed"], spec[name]["torque"], H)
        assert rel_diff(got[name][:, :-1], y) <= 1e-12, name
    assert rel_diff(got["changed"][:, :12], got["base"][:, :12]) > 1e-3
