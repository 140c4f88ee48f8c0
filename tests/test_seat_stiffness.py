"""Point stiffness of the bearing seats of the housing on its mounts (solid/seat_stiffness.py)."""
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from reducer_fmu.structure.solid.seat_stiffness import DIRECTIONS, mounted_stiffness, seat_point_stiffness
from reducer_fmu.structure.solid.superelement import InterfaceNode, Superelement


def _chain(k_link, k_mount, k_sensor):
    """Seat -- link springs -- mount node -- mount springs -- ground, and a sensor hung on the seat
    by its own springs (a free node: it carries no static load)."""
    nodes = (InterfaceNode("input_left", "seat", (0.0, 0.0, 0.0), 6),
             InterfaceNode("bolt", "mount", (0.0, -0.1, 0.0), 6),
             InterfaceNode("probe", "sensor", (0.0, 0.05, 0.0), 3))
    K = np.zeros((15, 15))
    L = np.diag(k_link)
    K[:6, :6] += L
    K[6:12, 6:12] += L
    K[:6, 6:12] -= L
    K[6:12, :6] -= L
    S = np.diag(k_sensor)
    K[:3, :3] += S
    K[12:, 12:] += S
    K[:3, 12:] -= S
    K[12:, :3] -= S
    return Superelement(K=K, M=np.eye(15), nodes=nodes, n_modal=0, reduction="static")


def test_seat_stiffness_of_springs_in_series_is_the_closed_form():
    k_link = np.array([3e8, 2e8, 5e7, 4e4, 6e4, 1e4])
    km = np.array([5e8, 4e8, 1e8, 2e5, 1e5, 3e5])
    se = _chain(k_link, km, np.array([1e7, 2e7, 3e7]))
    k = seat_point_stiffness(se, km[:3], km[3:])["input_left"]
    for name, j in DIRECTIONS:
        assert k[name] == pytest.approx(1.0 / (1.0 / k_link[j] + 1.0 / km[j]), rel=1e-12), name
    K = mounted_stiffness(se, km[:3], km[3:])
    np.testing.assert_array_equal(np.diag(K)[6:12], k_link + km)  # springs on the mount node only
    np.testing.assert_array_equal(np.diag(K)[:6], np.diag(se.K)[:6])  # none on the seat
    with pytest.raises(ValueError, match="not held"):  # no mount springs: the chain is free
        seat_point_stiffness(se, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])


@pytest.mark.slow
def test_reduced_seat_stiffness_matches_a_static_solve_of_the_full_fe_housing(housing_60mm, monkeypatch, tmp_path):
    """The shipped kind of superelement (here Guyan on a 60 mm mesh: the claim is the reduction's,
    not the mesh's) against the full coupled FE housing (every FE DOF) on the same mount springs,
    solved by a sparse direct solve with a unit load on each seat master DOF: equal to solver
    precision, since a static interface load is exactly what the constraint modes represent. The
    superelement is built by the look-up from the session's full FE housing (conftest.housing_60mm),
    not meshed again."""
    from reducer_fmu.model.schema import with_overrides
    from reducer_fmu.structure.solid import housing_build, superelement_lookup
    from reducer_fmu.structure.solid.superelement_lookup import housing_superelement

    model, geometry, fe, system, _ = housing_60mm
    m = with_overrides(model, **{"housing.reduction": "static", "housing.superelement_file": ""})
    built = []

    def coupled_housing(geom, *args, **kwargs):  # the build's full housing: the session's
        assert geom == geometry
        built.append(geom)
        return fe, system, {"mesh": 0.0, "assembly": 0.0}, int(fe.mesh.t.shape[1])

    monkeypatch.setattr(housing_build, "coupled_housing", coupled_housing)
    monkeypatch.setattr(superelement_lookup, "_MEMO", {})  # a build, not a look-up
    monkeypatch.setenv("REDUCER_FMU_CACHE", str(tmp_path))
    se = housing_superelement(m, use_cache=False)
    assert len(built) == 1
    km = np.concatenate([m.mounts.translational, m.mounts.rotational])
    reduced = seat_point_stiffness(se, km[:3], km[3:])
    n = system.K.shape[0]
    d = np.zeros(n)
    row = n - system.n_boundary
    seat_rows = {}
    for c in system.couplings:
        if c.kind == "mount":
            d[row:row + 6] = km
        elif c.kind == "seat":
            seat_rows[c.name] = row
        row += c.n_dof
    K = (system.K + sp.diags(d)).tocsc()
    rows = [seat_rows[name] + j for name in seat_rows for _, j in DIRECTIONS]
    F = np.zeros((n, len(rows)))
    F[rows, np.arange(len(rows))] = 1.0
    # SuperLU in its symmetric mode (K is SPD): 5x cheaper than spsolve's general LU, same result
    lu = spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    U = lu.solve(F)
    full = 1.0 / U[rows, np.arange(len(rows))]
    got = np.array([reduced[name][d_] for name in seat_rows for d_, _ in DIRECTIONS])
    print(f"{n} FE DOF; seat stiffness full FE vs reduced, max rel diff", np.abs(got / full - 1).max())
    np.testing.assert_allclose(got, full, rtol=1e-6)
