"""The DOE tests' shared constants (the FMU parameters a study's factors map to, the default
model's pinion teeth and mesh angle) and the modal table of the session FMUs' studies."""
from __future__ import annotations

import contextlib
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

FMU_PARAMS = {"Ra": "Real", "waviness_pp": "Real", "waviness_angle": "Real", "waviness_waves_per_rev": "Integer",
              "mesh_damping_ratio": "Real", "cutoff_frequency": "Real"}
Z1 = 23
MESH_ANGLE = 2 * math.pi / Z1


# ------------------------------------------------------------------ the settling bound's modal table, once per run
@pytest.fixture(scope="session")
def doe_modal_table(tmp_path_factory, pythonfmu_fmu):
    """``(model hash, npz file)``: the modal table a study of the session's FMUs computes before its
    first run (:func:`harness.runup.fmu_model.modal_table` of the bundled model: the settling bound, a
    structure build and modal analysis, 9.5 CPU-s), computed once per test run by that function and
    stored as :func:`harness.doe.study.study_modal_table` stores it beside a cached FMU (the same npz
    arrays, read back bit for bit). Every study of the default model in these tests (in-process, or a
    ``reducer doe`` subprocess through a seeded FMU cache) paid it before: 5 or 6 times a run."""
    from conftest import shared

    def make(folder):
        from harness.runup.fmu_model import modal_table, model_and_fmu

        model, _ = model_and_fmu(None, pythonfmu_fmu)
        nat_hz, descriptions, zeta = modal_table(model)
        with open(folder / "modes.npz", "wb") as f:
            np.savez(f, frequencies_hz=nat_hz, descriptions=np.asarray(descriptions, dtype=str), zeta=zeta)
        (folder / "model_hash").write_text(model.hash)

    folder = shared(tmp_path_factory, "doe-modal-table", make)
    return (folder / "model_hash").read_text(), folder / "modes.npz"


def read_modal_table(doe_modal_table):
    """The table of :func:`doe_modal_table` as :func:`harness.doe.study.study_modal_table` returns it."""
    with np.load(doe_modal_table[1], allow_pickle=False) as d:
        return d["frequencies_hz"], [str(t) for t in d["descriptions"]], d["zeta"]


def seed_modal_table(doe_modal_table, cache_dir):
    """Put the table beside every FMU of the job FMU cache ``cache_dir`` (a seeded copy: conftest's
    ``seed_fmu_cache``), where a study of that FMU would have left it."""
    from harness.doe.study import MODES_SIDECAR

    model_hash, npz = doe_modal_table
    for fmu in Path(cache_dir).glob("*/*.fmu"):
        side = fmu.with_name(fmu.name + MODES_SIDECAR.format(model_hash))
        if not side.exists():
            shutil.copyfile(npz, side)


@contextlib.contextmanager
def modal_table_given(doe_modal_table):
    """In-process studies take :func:`doe_modal_table` for its model (as from a sidecar); any other
    model's table is computed."""
    from harness.doe import study

    real = study.modal_table

    def modal_table(model):
        return read_modal_table(doe_modal_table) if model.hash == doe_modal_table[0] else real(model)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(study, "modal_table", modal_table)
        yield
