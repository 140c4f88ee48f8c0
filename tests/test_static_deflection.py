"""Static deflection under the mesh force (reducer_fmu/structure/static_deflection.py): a hand beam
calculation, the equilibrium of the default model's shafts, the lead-slope sign convention."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from reducer_fmu.model.schema import load_model
from reducer_fmu.structure import assembly
from reducer_fmu.structure import static_deflection as sd
from reducer_fmu.structure.beam import ShaftElement
from reducer_fmu.structure.global_assembly import assemble
from reducer_fmu.structure.mesh import MeshElement

from conftest import ROOT

E, NU, RHO, D = 2.06e11, 0.3, 7850.0, 0.02
L, A_LOAD = 0.4, 0.1  # span and load position from the left bearing: a slender, simply supported shaft
RIGID = 1e14  # the bearings' radial stiffness and the seats' hold on ground


def _beam_model(n_el=8, torque=40.0):
    """One shaft of ``n_el`` elements on two rigid radial bearings at its ends, the pinion node at
    A_LOAD; the "gear" is a node held rigidly. Normal along +y, spur (beta_b = 0)."""
    n = n_el + 1
    z = np.linspace(0.0, L, n)
    k_load = int(round(A_LOAD / L * n_el))
    els = [ShaftElement((i, i + 1), z[i + 1] - z[i], D, 0.0, E, NU, RHO) for i in range(n_el)]
    seats, gear = (n, n + 1), n + 2
    n_dof = 6 * (n + 3)
    _, K, _ = assemble(els, n_dof)
    for node in seats + (gear,):  # seats and gear node fixed to ground
        K[6 * node:6 * node + 6, 6 * node:6 * node + 6] += RIGID * np.eye(6)
    K[2, 2] += RIGID  # the shaft located axially at its left end, torsion held there
    K[5, 5] += RIGID
    dofs = lambda node: 6 * node + np.arange(6)  # noqa: E731
    sups = (sd.Support("left", dofs(0), dofs(seats[0]), diagonal=(RIGID, RIGID, 0, 0, 0, 0)),
            sd.Support("right", dofs(n - 1), dofs(seats[1]), diagonal=(RIGID, RIGID, 0, 0, 0, 0)))
    r1 = 0.03  # mesh point 30 mm from the shaft axis along +x; normal +y
    nvec = np.array([0.0, 1.0, 0.0])
    V = np.concatenate([nvec, np.cross([r1, 0, 0], nvec), -nvec, np.zeros(3)])
    mesh = MeshElement(nodes=(k_load, gear), V=V, k=1.0, c=0.0, beta_b=0.0)
    g = SimpleNamespace(rb1=r1, beta_b=0.0, b=0.02)
    return sd.StaticModel(K_nb=K, supports=sups, mesh=mesh, geometry=g), torque / r1, k_load


def test_simply_supported_shaft_against_the_beam_formulas():
    sm, F, k = _beam_model()
    state = sd.solve(sm, 40.0)
    a, b = A_LOAD, L - A_LOAD
    I = math.pi * D**4 / 64
    # the pinion gets -F n: a load -F along y; reactions F b / L and F a / L on the seats, same sign
    assert state.W[0][1] == pytest.approx(-F * b / L, rel=1e-6)
    assert state.W[1][1] == pytest.approx(-F * a / L, rel=1e-6)
    q = state.q
    v = q[6 * k + 1]
    assert v == pytest.approx(-F * a**2 * b**2 / (3 * E * I * L), rel=0.01)  # shear adds ~0.1 % here
    # section rotation at the load, EB's slope exactly (the shear term integrates to zero)
    th = F * a * b * (b - a) / (3 * E * I * L)
    assert q[6 * k + 3] == pytest.approx(th, rel=1e-6)  # thx = -dv/dz, and v' = -th under the load -F
    # lead slope: separation grows towards +z by b_face * thx (normal +y)
    assert sd.lead_slope(sm, q) == pytest.approx(0.02 * q[6 * k + 3], rel=1e-9)


def test_the_static_solve_runs_on_one_blas_thread_whatever_the_callers_count(monkeypatch):
    """A job's own process may run BLAS on every core: the static solve takes one thread (a second
    only spin-waits on its small solves, and the state is then the same on any machine) and gives
    the caller's count back."""
    import scipy.linalg
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas_threads():
        return [p["num_threads"] for p in threadpool_info() if p.get("user_api") == "blas"]

    seen, real = [], scipy.linalg.solve

    def solve(*args, **kwargs):
        seen.append(blas_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(scipy.linalg, "solve", solve)
    sm, F, _ = _beam_model()
    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        state = sd.solve(sm, 40.0)
        after = blas_threads()
    assert state.W[0][1] == pytest.approx(-F * (L - A_LOAD) / L, rel=1e-6)
    assert seen and all(n == 1 for threads in seen for n in threads), seen
    assert after == before and (not before or 2 in before)


@pytest.fixture(scope="module")
def structure():
    return assembly.build_structure(load_model(ROOT / "models" / "ev_reducer.toml"))


def test_default_model_shafts_are_in_equilibrium_and_the_locating_bearings_take_the_thrust(structure):
    sm, state = structure.static, structure.static_state
    g = structure.geometry
    F_n = state.torque / (g.rb1 * math.cos(g.beta_b))
    n = structure.mesh.V[:3]
    W = np.array(state.W)
    # force on the pinion -F_n n is carried by the input bearings; +F_n n on the gear by the output's
    np.testing.assert_allclose(W[0, :3] + W[1, :3], -F_n * n, rtol=1e-6, atol=1e-6 * F_n)
    np.testing.assert_allclose(W[2, :3] + W[3, :3], F_n * n, rtol=1e-6, atol=1e-6 * F_n)
    names = [s.name for s in sm.supports]
    floating = [s.floating for s in sm.supports]
    assert floating == [False, True, False, True], names
    assert W[1, 2] == 0.0 and W[3, 2] == 0.0
    assert abs(W[0, 2]) == pytest.approx(F_n * abs(n[2]), rel=1e-6)


def test_bearing_stiffness_follows_the_torque(structure):
    k = [[float(K[0, 0]) for K in sd.solve(structure.static, T).K] for T in (10.0, 50.0, 200.0)]
    assert np.all(np.diff(np.array(k), axis=0) > 0)


def test_lead_slope_sign_from_the_face_end_separations(structure):
    """f_beta against the flank separation at both face ends computed from the gear motions."""
    sm = structure.static
    q = sd.solve(sm, 100.0).q
    mesh, g = sm.mesh, sm.geometry
    n = mesh.V[:3]
    u1, t1 = q[6 * mesh.nodes[0]:6 * mesh.nodes[0] + 3], q[6 * mesh.nodes[0] + 3:6 * mesh.nodes[0] + 6]
    u2, t2 = q[6 * mesh.nodes[1]:6 * mesh.nodes[1] + 3], q[6 * mesh.nodes[1] + 3:6 * mesh.nodes[1] + 6]
    ez = np.array([0.0, 0.0, 1.0])

    def separation(z):  # along n, of the gear flank from the pinion's, at face position z (rigid parts)
        return -n @ ((u1 + np.cross(t1, z * ez)) - (u2 + np.cross(t2, z * ez)))

    expected = (separation(g.b / 2) - separation(-g.b / 2)) / math.cos(g.beta_b)
    assert sd.lead_slope(sm, q) == pytest.approx(expected, rel=1e-9)
    assert sd.lead_slope_um(sm, [100.0])[0] == pytest.approx(expected * 1e6, rel=1e-9)
