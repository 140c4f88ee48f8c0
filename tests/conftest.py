"""Shared fixtures: the default model file, loaded model and its gear-pair geometry, and, built
once per session (per xdist worker) for the FMU test modules, the default model's excitation
tables and its pythonfmu FMU."""
from pathlib import Path

import pytest

from reducer_fmu.geometry import pair_geometry
from reducer_fmu.model import load_model

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_MODEL = ROOT / "models" / "ev_reducer.toml"


@pytest.fixture(scope="session")
def model():
    return load_model(DEFAULT_MODEL)


@pytest.fixture(scope="session")
def geometry(model):
    return pair_geometry(model.pair)


@pytest.fixture(scope="session")
def default_tables(model):
    """The excitation tables of the default model (as the FMU bundles them)."""
    from reducer_fmu import excitation

    return excitation.build_tables(model)


@pytest.fixture(scope="session")
def pythonfmu_fmu(tmp_path_factory, default_tables):
    """The pythonfmu FMU of the default model (tests copy or extract it, never change it)."""
    from reducer_fmu.fmu_build import build_fmu

    return build_fmu(DEFAULT_MODEL, tmp_path_factory.mktemp("pythonfmu"), tables=default_tables)


@pytest.fixture(scope="session")
def default_dm(model, default_tables):
    """The FMU's modal model of the default model (default cut-off and gain)."""
    from reducer_fmu import dynamics

    return dynamics.build_dynamic_model(model, default_tables)
