"""DOE runs that start on the periodic steady state (FMU parameter periodic_start_step, slow): the
settled runs' metrics within 1e-3, no transient in the window, the same metrics from both FMU kinds.

The default model at the DOE's default point (4400 rpm, 50 N.m), the nonlinear mesh (the DOE's
explicit default), the first runs of the default design. Runs go through the DOE's own worker
(:func:`harness.doe.worker.simulate_run`) in a spawned process, as a study runs them.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from harness.doe import backends, worker
from harness.doe.study import PERIODIC_START_STEP

from doe_helpers import doe_modal_table, modal_table_given  # noqa: F401 - a fixture

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def study(fmus, doe_modal_table):
    """The study of the session's pythonfmu FMU, its modal table the run's one (computed once per run)."""
    from harness.doe.study import prepare_study

    with modal_table_given(doe_modal_table):
        return prepare_study(fmu_path=fmus["python"], samples=2, max_samples=2, seed=0)


def _settled(spec, study, n_time_constants=5.0, fine=False):
    """The same run started quasi-static and settled for ``n_time_constants`` of the slowest mode: in steps
    of one mesh cycle (the DOE before the periodic start), or ``fine`` at the window's step."""
    plan, tau = study.plan, study.info["settling"]["slowest_mode"]["time_constant_s"]
    h = plan.step_s if fine else plan.settle_step_s
    return spec.replace(parameters=tuple(p for p in spec.parameters if p[0] != PERIODIC_START_STEP),
                        n_settle=math.ceil(n_time_constants * tau / h - 1e-9), settle_step_s=h)


@pytest.fixture(scope="module")
def backend():
    """One spawned worker for the module, as a study's: each FMU kind is instantiated (its process
    caches built) once, and reused with fmi2Reset (bit-identical: tests/test_doe_fmu.py)."""
    be = backends.ProcessBackend()
    yield be
    be.close()


def _run(backend, fmu, specs):
    res = [r for _, r in backend.results(worker.simulate_run, fmu, specs)]
    bad = [r if not isinstance(r, dict) else r["error"] for r in res if not isinstance(r, dict) or r["status"] != "ok"]
    assert not bad, bad
    return res


def _per_channel(a, b, study) -> float:
    """max |a - b| over the metrics, each relative to its channel's RMS in ``b``."""
    k = 2 + len(study.orders)
    a, b = np.asarray(a["metrics"]).reshape(-1, k), np.asarray(b["metrics"]).reshape(-1, k)
    return float(np.max(np.abs(a - b) / b[:, 1:2]))


def test_periodic_runs_give_the_settled_metrics(study, backend):
    a = study.specs[0]
    assert (PERIODIC_START_STEP, study.plan.step_s) in a.parameters and a.n_settle == 0
    assert ("nonlinear_mesh", True) in a.parameters and study.info["start"] == "periodic"
    res = _run(backend, study.fmu, [a, _settled(a, study, 5.0), _settled(a, study, 10.0, fine=True)])
    periodic, before, long = res
    # the DOE's settled metrics (5 time constants in mesh-cycle steps): measured 5e-5 of the channel RMS at most
    assert _per_channel(periodic, before, study) < 1e-3
    # settling at the window's own step converges on the periodic start: e^-10 of the start transient left
    # (measured 1.5e-7; 3e-5 after 5 time constants). The mesh-cycle settling stops at ~5e-5 however long
    # (7e-5 after 10): its steps' own periodic state is not the window steps'
    assert _per_channel(periodic, long, study) < 1e-5


def test_a_periodic_run_has_no_transient_in_its_window(study, backend):
    a = study.specs[1]
    half = a.n_window // 2  # the window is 2 revolutions: the first revolution alone
    quasi_static = a.replace(parameters=tuple(p for p in a.parameters if p[0] != PERIODIC_START_STEP))
    res = _run(backend, study.fmu, [a, a.replace(n_window=half), quasi_static, quasi_static.replace(n_window=half)])
    assert _per_channel(res[1], res[0], study) < 1e-6  # measured ~1e-9
    # the check sees a start transient: unsettled from the quasi-static start the revolutions differ
    assert _per_channel(res[3], res[2], study) > 1e-2


def test_both_fmu_kinds_give_the_same_periodic_metrics(study, fmus, backend):
    # the bundled surface (a native FMU rewrites its resource for other surface errors) and two damping values
    base = study.specs[0]
    keep = ("nonlinear_mesh", PERIODIC_START_STEP)
    specs = [base.replace(run_id=f"kinds{i}", parameters=tuple(p for p in base.parameters if p[0] in keep)
                          + extra) for i, extra in enumerate(((), (("mesh_damping_ratio", 0.08),)))]
    python = _run(backend, worker.FmuSource.of(fmus["python"]), specs)
    native = _run(backend, worker.FmuSource.of(fmus["native"]), specs)
    for p, n in zip(python, native):
        assert _per_channel(n, p, study) < 1e-9  # the compiled core in both: measured ~1e-12
    assert _per_channel(python[1], python[0], study) > 1e-3  # the damping moves the metrics
