"""Modal analysis (eq. 39): normalisation, energy bookkeeping, descriptions, the calibrated default model, CLI."""
import json
import math

import numpy as np
import pytest

from harness.cli import main
from reducer_fmu.structure import assembly
from reducer_fmu.structure.modal import GROUPS, describe, modal_analysis

from conftest import STUDY_MODEL


@pytest.fixture(scope="session")
def model(study_model):
    """These tests are of the study's 180-DOF form (models/ev_reducer_study.toml)."""
    return study_model

# The study's first 20 natural frequencies, Hz (method.md section 7). Kept here, not read
# from the model file, so that editing the model's [calibration] table cannot move the goal.
STUDY_HZ = np.array([713.14, 785.24, 1018.40, 1257.43, 1694.24, 1796.95, 2207.31, 2225.33, 2580.78,
                     2814.37, 3351.69, 3485.63, 3748.29, 3815.07, 4026.50, 4361.34, 4813.60, 5168.45,
                     5562.34, 6475.35])


@pytest.fixture(scope="module")
def structure(model):
    return assembly.build_structure(model)


@pytest.fixture(scope="module")
def modes(structure):
    return modal_analysis(structure)


def test_modes_are_mass_normalised_and_diagonalise_K(structure, modes):
    P = modes.Phi
    np.testing.assert_allclose(P.T @ structure.M @ P, np.eye(P.shape[1]), atol=1e-9)
    KK = P.T @ structure.K @ P
    np.testing.assert_allclose(np.diag(KK), modes.omega2, rtol=1e-8)
    off = KK - np.diag(np.diag(KK))
    assert np.abs(off).max() < 1e-8 * modes.omega2.max()
    np.testing.assert_allclose(modes.frequencies_hz, np.sqrt(modes.omega2) / (2 * math.pi))
    assert np.all(np.diff(modes.frequencies_hz) >= 0)


def test_energy_fractions_partition_each_mode(modes):
    np.testing.assert_allclose(modes.energy.sum(axis=1), 1.0, atol=1e-9)
    assert np.all((modes.mesh_energy >= -1e-12) & (modes.mesh_energy <= 1 + 1e-12))


def test_descriptions_non_empty_and_consistent(modes):
    assert len(modes.descriptions) == modes.Phi.shape[1]
    assert all(isinstance(d, str) and d for d in modes.descriptions)
    labels = [g[0] for g in GROUPS]
    for i in range(20):
        # the description starts with the group of largest kinetic energy (or the torsion label)
        first = labels[int(np.argmax(modes.energy[i]))]
        d = modes.descriptions[i]
        assert d.startswith(first) or ("torsion" in first and "torsion" in d)
    # the mode that strains the mesh most is named a mesh mode
    i = int(np.argmax(modes.mesh_energy))
    assert "mesh" in modes.descriptions[i]


def test_describe_rules():
    e = np.zeros(len(GROUPS))
    e[1], e[8] = 0.7, 0.3
    assert describe(e, 0.0) == "input shaft bending Y + housing"
    e = np.zeros(len(GROUPS))
    e[3], e[7] = 0.5, 0.4
    assert describe(e, 0.8) == "gear torsion/mesh"
    assert describe(e, 0.01) == "drivetrain torsion"
    assert describe(e, 0.0, rigid=True) == "rigid drivetrain rotation"


def test_calibrated_default_model_meets_the_goal(modes, model):
    """The shipped (calibrated) model: first 8 modes within 3 %, first 20 within 10 % of the study."""
    f = modes.frequencies_hz[:20]
    err = f / STUDY_HZ - 1.0
    print("per-mode error %:", np.round(err * 100, 2))
    assert np.all(np.abs(err[:8]) <= 0.03), err[:8]
    assert np.all(np.abs(err) <= 0.10), err
    # and the model file's own [calibration] table holds the study's values
    np.testing.assert_allclose(np.array(model.calibration.target_frequencies) / (2 * math.pi), STUDY_HZ)


def test_mesh_stiffness_moves_the_mesh_mode(model, structure, modes):
    """Doubling k_mesh raises the mode with the largest mesh strain energy (eq. 39 uses the mean km)."""
    i = int(np.argmax(modes.mesh_energy))
    stiff = modal_analysis(assembly.build_structure(model, k_mesh=2 * structure.k_mesh_transverse))
    j = int(np.argmax(stiff.mesh_energy))
    assert stiff.frequencies_hz[j] > 1.05 * modes.frequencies_hz[i]


def test_modes_cli_text_json_and_plot(tmp_path, capsys):
    assert main(["modes", str(STUDY_MODEL), "--json", "-n", "5", "--plot", "3", "--out", str(tmp_path)]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["order"] for r in rows] == [1, 2, 3, 4, 5]
    assert all(set(r) == {"order", "frequency_hz", "description"} for r in rows)
    assert rows[0]["frequency_hz"] == pytest.approx(STUDY_HZ[0], rel=0.03)
    png = tmp_path / "mode_3.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["modes", str(STUDY_MODEL), "-n", "3"]) == 0
    text = capsys.readouterr().out
    assert "180 DOF" in text and len(text.strip().splitlines()) == 5
