"""The native FMU (issue 13) in the jobs: the DOE's resource rewrite (no recompiling),
``reducer doe`` and ``reducer runup`` on the native kind.
"""
from __future__ import annotations

import json
import shutil
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from reducer_fmu.fmu.native import binding as native_core
from reducer_fmu.dynamics import forced_response as dynamics
from reducer_fmu.excitation import tables as excitation
from reducer_fmu.fmu.native_build import rewrite_resource
from reducer_fmu.model.schema import with_overrides

from conftest import DEFAULT_MODEL, seed_fmu_cache
from doe_helpers import doe_modal_table, seed_modal_table  # noqa: F401 - a fixture
from native_fmu_helpers import _ramp, rel_diff


# ----------------------------------------------------------------- DOE: new resource, no recompiling
def test_rewritten_resource_equals_the_pythonfmu_recomputation(fmus, model, unzipped_native, tmp_path, core_lib):
    """A DOE run on the native kind rewrites resources/evreducer.core for its surface errors:
    its outputs equal the in-process model of the same parameters, and the binary is untouched."""
    d = tmp_path / "run"
    shutil.copytree(unzipped_native, d)
    so = (d / "binaries" / "linux64" / "EVReducer.so").read_bytes()
    m_run = with_overrides(model, **{"surface.ra_um": 1.3, "surface.pinion.waviness_pp_um": 4.0})
    t_run = excitation.build_tables(m_run)
    target = rewrite_resource(d, m_run, t_run)
    assert (d / "binaries" / "linux64" / "EVReducer.so").read_bytes() == so
    core = native_core.Core(core_lib, target.read_bytes())
    n = 200
    speed, torque = _ramp(n)
    _, yc, _ = native_core.simulate(core, speed[:n], torque[:n], 2e-5)
    _, y, _ = dynamics.simulate(dynamics.build_dynamic_model(m_run, t_run), speed[:n], torque[:n], 2e-5)
    assert rel_diff(yc[:, :-1], y) <= 1e-12
    # the build constants the C layer serves are the run's
    text = target.read_bytes()
    assert b"Ra" in text and text[40:104].rstrip(b"\0").decode() == ET.parse(
        d / "modelDescription.xml").getroot().get("guid")


def test_a_native_doe_worker_writes_the_resource_only_for_other_build_constants(fmus, monkeypatch):
    """The extracted native FMU's resource file is the build's (the bundled model's constants): a worker's
    first run with those constants (none among its parameters) runs on it as it is, a run with another Ra
    writes its own, the same Ra again nothing, and the bundled constants after it the bundled model's
    again. (Each write builds the whole-grid tables, ~15 CPU-s: it is recorded here, not done.)"""
    from reducer_fmu.fmu import native_build

    from harness.doe import worker

    written = []
    monkeypatch.setattr(native_build, "rewrite_resource", lambda unzip_dir, model, tables=None: written.append(model))
    fmu = worker.FmuSource.of(fmus["native"])
    inst = worker._Instance(*worker._local_fmu(fmu, None), "resource_key_test")
    spec = worker.RunSpec("a", (), (("mesh_damping_ratio", 0.08),), 460.0, 50.0, 2e-5, 0, 1, ("dte",))
    other = spec.replace(parameters=spec.parameters + (("Ra", 1.3e-6),))
    assert inst._native_constants(spec) == [("mesh_damping_ratio", 0.08)] and written == []
    assert inst._native_constants(other) == [("mesh_damping_ratio", 0.08)]
    assert len(written) == 1 and written[0].surface.ra == pytest.approx(1.3e-6, rel=1e-12)
    inst._native_constants(other)
    assert len(written) == 1
    inst._native_constants(spec)
    assert len(written) == 2 and written[1] is inst._native_base()


@pytest.mark.slow
def test_doe_on_the_native_kind_equals_the_python_kind(tmp_path, fmu_cache, doe_modal_table, monkeypatch):
    """``reducer doe --fmu-kind native`` (resource file rewritten per run, no recompiling) gives the
    metrics of ``--fmu-kind python`` for the same design, to the periodic start's own tolerance: the runs
    start on the nonlinear mesh's periodic steady state, a quasi-Newton iteration stopped at a residual of
    ``RESIDUAL_TOLERANCE`` (1e-9) of the quasi-static start's, and the two kinds' last-bit differences move
    where it stops (4.2e-12 measured on a fresh clone; 1e-12 when the runs settled). A resource file
    mixed up between runs gives differences of order 1 (the last assertions). Run in ``tmp_path``: the FMU cache
    (``build/fmu-cache`` of the working directory) is this test's own, seeded with the session's FMUs of
    both kinds (built through that cache, conftest.fmu_cache): each job takes its kind's entry and builds
    none (a native build with its tables cost this test ~30 CPU-s), and the study's modal table beside
    each FMU, as an earlier study leaves it (doe_helpers.doe_modal_table: 9.5 CPU-s per job before).
    Each job is the command's own entry point (harness.cli.main) in this process, which has imported
    what the job's driver imports (a ``python -m harness.cli`` per job cost ~2 CPU-s more each); the runs
    themselves happen in each job's spawned worker process (``--workers 0``), not here."""
    import csv

    from harness.cli import main

    cache = tmp_path / "build" / "fmu-cache"
    seed_fmu_cache(fmu_cache, cache)
    seed_modal_table(doe_modal_table, cache)
    entries = sorted(e.name for e in cache.iterdir())
    monkeypatch.chdir(tmp_path)
    kinds = ("native", "python")
    for k in kinds:
        assert main(["doe", str(DEFAULT_MODEL), "--fmu-kind", k, "--samples", "11", "--max-runs", "2",
                     "--no-analysis", "--workers", "0", "--out", str(tmp_path / k), "--quiet"]) == 0, k
    assert len(list(cache.glob("*-native/EVReducer_native.fmu"))) == 1
    assert sorted(e.name for e in cache.iterdir()) == entries  # nothing built: each kind's entry served
    rows = {}
    for k in kinds:
        with open(tmp_path / k / "runs.csv", newline="") as f:
            rows[k] = list(csv.DictReader(f))
    assert len(rows["native"]) == len(rows["python"]) == 2
    metrics = [c for c in rows["python"][0] if c.endswith("_m_s2") or c.endswith("_m")]
    assert metrics
    worst = 0.0
    for a, b in zip(rows["native"], rows["python"]):
        assert a["run_id"] == b["run_id"] and a["status"] == b["status"] == "ok", (a["error"], b["error"])
        assert all(a[f] == b[f] for f in ("ra_um", "waviness_pp_um", "waviness_angle_deg")), (a, b)
        for col in metrics:
            worst = max(worst, abs(float(a[col]) - float(b[col])) / abs(float(b[col])))
    print(f"DOE native vs python kind: largest relative difference of a metric {worst:.3g}")
    from reducer_fmu.dynamics.periodic_start import RESIDUAL_TOLERANCE

    assert worst <= RESIDUAL_TOLERANCE
    # the runs' surface errors differ, and so do their metrics: each native run got its own resource file
    assert rows["native"][0]["ra_um"] != rows["native"][1]["ra_um"]
    assert rows["native"][0][metrics[0]] != rows["native"][1][metrics[0]]


@pytest.mark.slow
def test_runup_job_on_the_native_kind(tmp_path, model, default_tables, fmu_cache, monkeypatch, no_figures):
    """``reducer runup --fmu-kind native`` takes the native FMU (its own cache entry; here the cache
    holds the session's native FMU alone: a job that took the python kind would build an entry), runs it through fmpy and writes the run-up:
    its accelerations are the in-process model's (runup.npz keeps float32). The job runs in this
    process in ``tmp_path`` (its FMU cache is ``build/fmu-cache`` of the working directory), its
    figures not drawn (conftest.no_figures: the claim is the FMU kind and the numbers)."""
    from harness.cli import main
    from harness.runup import ramp as runup

    cache = tmp_path / "build" / "fmu-cache"
    seed_fmu_cache(fmu_cache, cache, kinds=("native",))
    entries = sorted(e.name for e in cache.iterdir())
    out = tmp_path / "runup"
    monkeypatch.chdir(tmp_path)
    assert main(["runup", str(DEFAULT_MODEL), "--fmu-kind", "native", "--out", str(out),
                 "--rpm-from", "2400", "--rpm-to", "2600", "--duration", "0.25", "--ramp", "linear", "--no-uff",
                 "--quiet", "--record-rate", "0"]) == 0  # every step, as the in-process run
    assert [f.name for f in cache.glob("*-native/*.fmu")] == ["EVReducer_native.fmu"]
    assert sorted(e.name for e in cache.iterdir()) == entries  # nothing built: the native entry served
    npz = np.load(out / "runup.npz")
    # the run-up runs the linear mesh where the linear model holds (50 N.m here)
    ref = runup.simulate_in_process(dynamics.build_dynamic_model(model, default_tables, mesh_model="linear"),
                                    runup.input_signal(2400.0, 2600.0, 0.25, 50.0, 50000.0))
    n = ref.size
    assert npz["time"].size == n
    for c in runup.CHANNELS:
        scale = np.abs(ref[c]).max()
        assert scale > 0 and np.abs(npz[c] - ref[c]).max() <= 1e-6 * scale, c
    assert json.loads((out / "resonances.json").read_text())["sample_rate_hz"] == 50000.0
