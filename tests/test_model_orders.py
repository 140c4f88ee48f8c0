"""Orders derived from the model (harness/orders/model_orders.py, CONTRACTS.md C2)."""
import pytest

from harness.orders.model_orders import default_max_order, derive_orders, tracked_orders, waviness_components
from reducer_fmu.model.schema import with_overrides


def orders_of(tracked):
    return [t.order for t in tracked]


def test_default_model_tracks_the_mesh_orders_waviness_and_its_sidebands(model):
    tracked = tracked_orders(model)
    z1, q = model.pair.z1, model.surface.pinion.waves_per_rev
    assert (z1, q) == (23, 70)
    top = default_max_order(23, 62, [70])
    assert top == 93.0  # q + z1: the waviness order and its first upper sideband
    mesh = [23 * k for k in range(1, 5)]
    sidebands = sorted({abs(m + s * q) for m in mesh for s in (1, -1)} - {0})
    expected = sorted(set(mesh) | {q} | {o for o in sidebands if o <= top})
    assert orders_of(tracked) == expected == [1, 22, 23, 24, 46, 47, 69, 70, 92, 93]
    by_order = {t.order: t for t in tracked}
    assert by_order[23].kind == "mesh" and by_order[23].label == "mesh"
    assert by_order[70].kind == "waviness" and by_order[70].label == "waviness pinion q=70"
    assert by_order[47].kind == "sideband" and by_order[47].label == "sideband 70-23"
    assert by_order[93].label == "sideband 70+23"
    assert by_order[1].label == "sideband 70-69"


@pytest.mark.parametrize("q", [5, 31, 70, 101])
def test_waviness_orders_are_exactly_q_and_mesh_orders_plus_minus_q(q):
    z1, top = 23, 150.0
    got = orders_of(derive_orders(z1, 62, [q], max_order=top))
    mesh = [z1 * k for k in range(1, int(top // z1) + 1)]
    expected = set(mesh) | {q} | {abs(m + s * q) for m in mesh for s in (1, -1)}
    assert got == sorted(o for o in expected if 0 < o <= top)


def test_without_waviness_only_mesh_orders():
    assert orders_of(derive_orders(23, 62, max_order=70)) == [23, 46, 69]


def test_gear_waviness_orders_are_in_pinion_orders_and_hunting_orders_need_both_members():
    z1, z2, q2 = 23, 62, 150
    g = q2 * z1 / z2
    gear_only = derive_orders(z1, z2, [], [q2], max_order=100)
    assert pytest.approx(g) in orders_of(gear_only)
    assert next(t for t in gear_only if abs(t.order - g) < 1e-9).label.startswith("waviness gear q=150")
    assert not any(t.kind == "hunting" for t in gear_only)
    both = derive_orders(z1, z2, [70], [q2], max_order=200)
    hunting = [t.order for t in both if t.kind == "hunting"]
    assert pytest.approx(70 + g) in hunting and pytest.approx(70 - g) in hunting
    # every order of a pair with both members wavy is a multiple of the hunting fundamental
    from math import gcd, lcm

    n = lcm(z1 // gcd(z1, 70), z2 // gcd(z2, q2))
    for o in orders_of(both):
        assert abs(o * n / z1 - round(o * n / z1)) < 1e-9, o


def test_user_orders_are_added_once_and_labelled():
    t = derive_orders(23, 62, [70], max_order=93, extra=[35.5, 23.0])
    assert [x.order for x in t if x.kind == "user"] == [35.5]  # 23 is already the mesh order
    assert next(x for x in t if x.order == 35.5).label == "order 35.5"


def test_orders_follow_the_model_file(model):
    m = with_overrides(model, **{"surface.pinion.waviness_waves_per_rev": 41})
    assert 41 in orders_of(tracked_orders(m)) and 70 not in orders_of(tracked_orders(m))
    flat = with_overrides(model, **{"surface.pinion.waviness_pp_um": 0.0})
    assert orders_of(tracked_orders(flat)) == [23, 46, 69]


def test_waviness_components_reads_one_table_or_a_list():
    class W:
        def __init__(self, q, pp):
            self.waves_per_rev, self.pp = q, pp

    assert waviness_components(W(70, 2.5e-6)) == [(70, 2.5e-6)]
    assert waviness_components([W(70, 2.5e-6), W(0, 1e-6), W(140, 0.0), W(35, 1e-6)]) == [(70, 2.5e-6), (35, 1e-6)]
    assert waviness_components(None) == []
