"""Model updating: writing values back into a model file, a short recovery from a perturbed start, CLI round trip."""
import math
import re

import numpy as np
import pytest

from harness.cli import main
from reducer_fmu.model.schema import load_model
from reducer_fmu.structure import assembly, calibration
from reducer_fmu.structure import model_parameters
from reducer_fmu.structure.calibration import CALIBRATED_MARK, DEFAULT_PARAMETERS, rewrite_values

from conftest import STUDY_MODEL


@pytest.fixture(scope="session")
def model(study_model):
    """These tests are of the study's 180-DOF form (models/ev_reducer_study.toml)."""
    return study_model

TEXT = """# top comment
[a]
x = 1.0            # first comment
y = [1.0, 2.0, 3.0]  # an array
z = "keep # this"  # string with a hash

[a.b]
x = 5.0
"""


def test_rewrite_values_replaces_only_the_given_keys_and_keeps_comments():
    out = rewrite_values(TEXT, {"a.x": 2.5e8, "a.y[1]": 7.0, "a.b.x": 3.0})
    lines = out.splitlines()
    assert lines[0] == "# top comment"
    mark = re.escape(CALIBRATED_MARK)
    assert re.match(rf"x = 250000000\.0\s+# {mark}; start value 1\.0, first comment$", lines[2])
    assert re.match(rf"y = \[1\.0, 7\.0, 3\.0\]\s+# {mark}; start value \[1\.0, 2\.0, 3\.0\], an array$",
                    lines[3])
    assert lines[4] == 'z = "keep # this"  # string with a hash'
    assert lines[7] == f"x = 3.0  # {CALIBRATED_MARK}; start value 5.0"
    # calibrating again neither stacks marks nor forgets the first start value
    again = rewrite_values(out, {"a.x": 1.0})
    assert again.splitlines()[2].startswith("x = 1.0 ")
    assert again.splitlines()[2].count(CALIBRATED_MARK) == 1
    assert again.splitlines()[2].endswith("; start value 1.0, first comment")
    with pytest.raises(KeyError, match="a.w"):
        rewrite_values(TEXT, {"a.w": 1.0})


def test_every_parameter_key_is_in_the_default_model(model):
    values = calibration.parameter_values(model, DEFAULT_PARAMETERS)
    for p, v in zip(DEFAULT_PARAMETERS, values):
        for k in p.keys:
            assert model_parameters.get_raw(model.raw, k) == pytest.approx(v, rel=1e-12), k  # tied keys agree
        assert p.lower <= v <= p.upper, p.name


def test_calibrated_lines_of_the_default_model_are_marked():
    text = STUDY_MODEL.read_text()
    m = load_model(STUDY_MODEL)
    marked = [line for line in text.splitlines() if CALIBRATED_MARK in line]
    n_keys = len({re.sub(r"\[\d+\]$", "", k) for p in DEFAULT_PARAMETERS for k in p.keys})
    assert len(marked) == n_keys
    assert m.calibration is not None


@pytest.fixture(scope="module")
def k_mesh(model):
    return assembly.mean_mesh_stiffness(model)


def test_the_objectives_mass_and_stiffness_are_the_structures_bit_for_bit(model, k_mesh):
    """The calibration's eigenproblem (assembly.mass_and_stiffness: no damping) is build_structure's M
    and K byte for byte, with the housing built or given, at scattered parameters."""
    rng = np.random.default_rng(11)
    v0 = calibration.parameter_values(model, DEFAULT_PARAMETERS)
    for _ in range(3):
        m = calibration.apply_parameters(model, DEFAULT_PARAMETERS, v0 * 3.0 ** rng.uniform(-1, 1, v0.size))
        st = assembly.build_structure(m, k_mesh=k_mesh)
        housing = assembly.housing_matrices(m, assembly.seat_positions(m))
        for given in (None, housing):
            M, K = assembly.mass_and_stiffness(m, k_mesh=k_mesh, housing=given)
            assert M.tobytes() == st.M.tobytes() and K.tobytes() == st.K.tobytes()


def test_short_calibration_recovers_from_a_perturbed_start(model, k_mesh):
    """Three parameters of the calibrated model knocked off by 1.6-2.5x; a local search brings
    the frequencies back within the goal (a solution is known to exist: the shipped values)."""
    names = ("input bearing radial", "housing wall stiffness scale", "mount radial stiffness")
    params = tuple(p for p in DEFAULT_PARAMETERS if p.name in names)
    v0 = calibration.parameter_values(model, params)
    bad = calibration.apply_parameters(model, params, v0 * np.array([2.0, 0.6, 2.5]))
    before = calibration.elastic_frequencies(bad, k_mesh, n=20)
    targets = np.array(model.calibration.target_frequencies) / (2 * math.pi)
    tol = calibration.tolerances(model, 20)
    assert not np.all(np.abs(before / targets - 1) <= tol)  # the perturbation breaks the goal
    res = calibration.calibrate(bad, params, n_global=0, max_nfev=30, k_mesh=k_mesh)
    assert res.meets_goal, res.errors
    assert res.cost < 0.5 * np.sum(((before / targets - 1) / tol) ** 2)
    np.testing.assert_allclose(res.frequencies_hz,
                               calibration.elastic_frequencies(
                                   calibration.apply_parameters(bad, params, res.values), k_mesh, n=20))


def test_calibrate_cli_round_trip(tmp_path, capsys, monkeypatch):
    """`reducer calibrate --out` writes a file that loads and reproduces the printed frequencies;
    lines of non-calibrated keys are unchanged. (The bearing parameters only: the shipped study
    model's mount axial stiffness sits at its bound, and a result at a bound is not written.)"""
    monkeypatch.setattr(calibration, "default_parameters", lambda model: calibration.BEARING_PARAMETERS)
    out = tmp_path / "cal.toml"
    rc = main(["calibrate", str(STUDY_MODEL), "--out", str(out), "--global-points", "0",
               "--local-runs", "0", "--max-nfev", "2", "--quiet"])
    assert rc == 0
    printed = capsys.readouterr().out
    rows = re.findall(r"^\s*(\d+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([-+][\d.]+)", printed, flags=re.M)
    assert len(rows) == 20
    f_printed = np.array([float(r[3]) for r in rows])
    back = load_model(out)
    f = calibration.elastic_frequencies(back, assembly.mean_mesh_stiffness(back), n=20)
    np.testing.assert_allclose(f, f_printed, atol=0.006)  # printed with 2 decimals
    old, new = STUDY_MODEL.read_text().splitlines(), out.read_text().splitlines()
    assert len(old) == len(new)
    changed = [(a, b) for a, b in zip(old, new) if a != b]
    assert all(CALIBRATED_MARK in b for _, b in changed)
    assert all(a.split("=")[0] == b.split("=")[0] for a, b in changed)


@pytest.mark.slow
def test_full_calibration_from_scattered_start_meets_the_goal(model, k_mesh, tmp_path):
    """All 13 parameters scattered by up to 3x around the shipped values, then the default
    global + local search (about 1500 solves, 30 CPU-s: calibrate runs BLAS on one thread)."""
    rng = np.random.default_rng(7)
    v0 = calibration.parameter_values(model, DEFAULT_PARAMETERS)
    lo = np.array([p.lower for p in DEFAULT_PARAMETERS])
    hi = np.array([p.upper for p in DEFAULT_PARAMETERS])
    start = np.clip(v0 * 3.0 ** rng.uniform(-1, 1, v0.size), lo, hi)
    bad = calibration.apply_parameters(model, DEFAULT_PARAMETERS, start)
    res = calibration.calibrate(bad, n_global=64, n_local=3, max_nfev=60, k_mesh=k_mesh)
    print("\n".join(calibration.report_lines(res)))
    assert res.meets_goal, res.errors
