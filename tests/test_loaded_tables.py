"""The excitation tables at the reducer's own static misalignment (structure.loaded_tables)."""
import numpy as np
import pytest

from reducer_fmu.excitation import tables as excitation
from reducer_fmu.model.schema import load_model
from reducer_fmu.structure import loaded_tables
from reducer_fmu.structure.assembly import build_structure
from reducer_fmu.structure.static_deflection import lead_slope_um

from conftest import DEFAULT_MODEL, STUDY_MODEL as STUDY


def test_the_study_form_has_no_misalignment():
    assert loaded_tables.mesh_misalignment_um(load_model(STUDY)) is None


@pytest.mark.slow
def test_the_tables_carry_the_static_tilt_and_it_moves_the_load_centre_its_way():
    m = load_model(DEFAULT_MODEL)
    st = build_structure(m)
    f = loaded_tables.mesh_misalignment_um(m, structure=st)
    np.testing.assert_array_equal(f, -lead_slope_um(st.static, m.tables.torque))  # right-hand pinion: h = -1
    assert np.all(np.isfinite(f)) and np.abs(f).max() > 0.1  # a deflecting reducer tilts its gears
    i = int(np.argmax(np.abs(f)))
    torques = [m.tables.torque[i]]
    kw = dict(torques=torques, coast=False, channels=True)
    with_tilt = loaded_tables.build_tables(m, structure=st, **kw)
    np.testing.assert_allclose(with_tilt["misalignment_um"], f[[i]])
    straight = excitation.build_tables(m, **kw)
    # sign convention: f_beta > 0 opens the face end at zeta = +b/2, so the load moves to -zeta
    shift = with_tilt["lc_face"].mean() - straight["lc_face"].mean()
    assert np.sign(shift) == -np.sign(f[i]) and abs(shift) > 0.01 * abs(straight["lc_face"]).max()


def test_the_contact_law_carries_the_tables_misalignment(model, default_tables, geometry):
    """The nonlinear mesh's law and the linear mesh's tables are one flank (issue 21's finding): the law
    carries the static tilt of the operating torque that the tables carry there. Its loaded STE at that
    torque is the table's up to the friction correction of the slice stiffness that the dry law leaves
    out (measured: 0.6 % in the order-23 amplitude; without the tilt the law read 24 % high)."""
    from reducer_fmu.excitation.contact_law import contact_law

    t = default_tables
    i = list(t["torque"]).index(model.operating.torque)
    assert float(t["law_misalignment_um"]) == pytest.approx(t["misalignment_um"][i], rel=1e-12)
    assert abs(float(t["law_misalignment_um"])) > 1.0  # a tilt the test can see
    law = contact_law(t, 0.0, geometry.beta_b)
    load = model.operating.torque / geometry.rb1
    n = law.drive.n_pos
    x = np.array([law.drive.approach_for(load, p, 0.0) for p in range(n)])
    k23 = int(round(23 * float(t["period"]) / (2 * np.pi)))

    def o23(s):
        return abs(np.fft.rfft(s)[k23]) * 2 / n

    ste = t["ste"][:, i, int(np.argmin(np.abs(t["speed"] - 4000 * np.pi / 30)))]  # the friction of 4000 rpm
    assert o23(x) == pytest.approx(o23(ste), rel=0.02)
    assert x.mean() == pytest.approx(ste.mean(), rel=1e-3)


def _approach_across_the_face(st, model, q, normal, zeta):
    """Normal approach (m) of the rigid gear bodies at the contact point ``X = P + h zeta e_z`` (pitch
    point, slice coordinate ``zeta``), from the static displacements ``q``: ``n . (u1 + th1 x (X - O1))
    - n . (u2 + th2 x (X - O2))`` (an independent reading of the tilt: no lead_slope, no tables)."""
    from reducer_fmu.structure.mesh import helix_sign, mesh_layout

    lay = mesh_layout(st.geometry, model.structure.mounting_angle, model.structure.pinion_hand,
                      pinion_centre=st.coordinates[st.pinion_node])
    X = lay.point + helix_sign(model.structure.pinion_hand) * zeta * np.array([0.0, 0.0, 1.0])
    u = q[st.mesh.dof_map()]
    n = np.asarray(normal, dtype=float)
    return float(n @ (u[:3] + np.cross(u[3:6], X - lay.pinion_centre))
                 - n @ (u[6:9] + np.cross(u[9:12], X - lay.gear_centre)))


def test_the_tables_tilt_is_the_slices_own_separation_slope(model):
    """The sign of the misalignment in the slice coordinate the tables use: the separation at ``zeta =
    +b/2`` minus that at ``-b/2`` of the statically deflected gears, from the contact points' own
    approaches (transverse: over cos(beta_b)). Fails without the helix sign h (the right-hand pinion's
    slice coordinate runs along -z): the tables then carry the tilt mirrored."""
    import math

    from reducer_fmu.structure.static_deflection import solve

    st = build_structure(model)
    T = model.operating.torque
    q = solve(st.static, T).q
    b, cb = st.geometry.b, math.cos(st.geometry.beta_b)
    opening = -(_approach_across_the_face(st, model, q, st.mesh.V[:3], b / 2)
                - _approach_across_the_face(st, model, q, st.mesh.V[:3], -b / 2)) / cb
    f = loaded_tables.mesh_misalignment_um(model, [T], structure=st)[0]
    assert abs(opening) > 1e-6  # a tilt the test can see
    assert f == pytest.approx(opening * 1e6, rel=1e-9)


def test_the_coast_tilt_is_the_coast_slices_own_separation_slope(model):
    """Item 3 of issue 21: the coast flank's static tilt, under the coast load, read along its own
    normal in the slice coordinate, against the contact points' own approaches; and the coast load's
    direction: the helix thrust on the locating bearings reverses with the flank, same magnitude."""
    import math

    from reducer_fmu.structure.mesh import coast_mesh_vector
    from reducer_fmu.structure.static_deflection import AXIAL, solve

    st = build_structure(model)
    T = model.operating.torque
    Vc = coast_mesh_vector(st.geometry, model.structure.mounting_angle, model.structure.pinion_hand,
                           pinion_centre=st.coordinates[st.pinion_node])
    drive, coast = solve(st.static, T), solve(st.static, T, V=Vc)
    for s, wd, wc in zip(st.static.supports, drive.W, coast.W):
        if not s.floating:
            assert abs(wd[AXIAL]) > 10.0 and wc[AXIAL] == pytest.approx(-wd[AXIAL], rel=0.05), s.name
    b, cb = st.geometry.b, math.cos(st.geometry.beta_b)
    opening = -(_approach_across_the_face(st, model, coast.q, Vc[:3], b / 2)
                - _approach_across_the_face(st, model, coast.q, Vc[:3], -b / 2)) / cb
    f = loaded_tables.mesh_misalignment_um(model, [-T], structure=st, flank="coast")[0]
    assert abs(opening) > 1e-6
    assert f == pytest.approx(opening * 1e6, rel=1e-9)
    assert f != pytest.approx(loaded_tables.mesh_misalignment_um(model, [T], structure=st)[0], rel=0.05)


@pytest.mark.slow
def test_the_coast_tables_and_law_carry_the_coast_tilt_its_way(model):
    """With its tilt the coast flank's load centre moves its sign's way (f > 0 opens zeta = +b/2), in the
    coast tables and in the coast law's loaded contact alike; the drive flank's tables are unchanged."""
    st = build_structure(model)
    T, speed = model.operating.torque, model.operating.speed
    kw = dict(torques=[T], speeds=[speed], channels=True)
    tilted = loaded_tables.build_tables(model, structure=st, **kw)
    f = float(tilted["coast_misalignment_um"][0])
    assert abs(f) > 0.5
    assert float(tilted["coast_law_misalignment_um"]) == pytest.approx(f, rel=1e-12)
    aligned = loaded_tables.build_tables(model, structure=st, coast_misalignment_um=[0.0], **kw)
    np.testing.assert_array_equal(tilted["ste"], aligned["ste"])
    shift = tilted["coast_lc_face"].mean() - aligned["coast_lc_face"].mean()
    assert np.sign(shift) == -np.sign(f) and abs(shift) > 0.01 * abs(aligned["coast_lc_face"]).max()
    assert not np.array_equal(tilted["coast_law_eps"], aligned["coast_law_eps"])
