"""`reducer doe` refuses a design too small for its analysis before anything is built or run."""
import pytest

from harness.doe import job as doe_job, study as doe_study
from harness.cli import main

from conftest import DEFAULT_MODEL


@pytest.fixture
def nothing_runs(monkeypatch):
    def fail(*a, **k):
        raise AssertionError("the FMU was built or the study prepared: the refusal came too late")

    monkeypatch.setattr(doe_study, "cached_fmu", fail)  # where prepare_study builds the FMU
    monkeypatch.setattr(doe_job, "prepare_study", fail)


@pytest.mark.parametrize("factors,need", [([], 11), (["Ra=4e-7:1.6e-6"], 11), (["ra_um=0.5:1.5"], 11),
                                          (["mesh_damping_ratio=0.03:0.1"], 16)])
def test_too_few_samples_are_refused_naming_the_minimum(tmp_path, capsys, nothing_runs, factors, need):
    out = tmp_path / "doe"
    args = ["doe", str(DEFAULT_MODEL), "--samples", str(need - 1), "--out", str(out)]
    for f in factors:
        args += ["--factor", f]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"--samples {need - 1} is too few" in err and f"at least {need} runs" in err
    assert not out.exists()


def test_minimum_is_one_more_than_the_quadratic_terms():
    from harness.doe.surrogates import quadratic_terms

    for k in range(1, 6):
        assert doe_study.minimum_samples(k) == len(quadratic_terms([f"x{i}" for i in range(k)])) + 1
    assert doe_study.minimum_samples(3) == 11
    doe_study.check_sample_count(11, 3)  # enough: no error
