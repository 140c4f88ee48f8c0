"""The jobs' FMI host loop (harness.runup.host_loop): the calls fmpy.simulate_fmu makes, a refusal
stops it where it happened, and a short main job gives the same results through both FMU kinds."""
import json

import numpy as np
import pytest

from harness.cli import main
from harness.runup import ramp as runup
from harness.runup.host_loop import is_pythonfmu, run_fmu
from harness.runup.simulation import fmu_outputs, simulate

from conftest import DEFAULT_MODEL


def _no_excitation_figures(*args, **kwargs):
    """The job's excitation-figure piece, none drawn (module level: the job's workers get it pickled)."""
    return []


@pytest.fixture(params=["C", "Python"])
def loop(request, monkeypatch):
    """Both loops: the compiled one (host_loop.c) and the Python one it falls back to without a compiler."""
    from harness.runup import host_loop

    if request.param == "C":
        assert host_loop.c_loop() is not None  # the test machine has the native FMU's compiler
    else:
        monkeypatch.setattr(host_loop, "_C_LOOP", [None, None])
    return request.param


def test_the_loop_records_what_simulate_fmu_records(fmus, model, loop):
    """Same inputs, same FMI calls: every output after every step (and motor_speed, the input the step
    held) equals fmpy.simulate_fmu's to 1e-10 of its largest value (fmpy interpolates the inputs at its
    own float times, k h, which differ from the ramp's k / rate in the last bits; an input one step late
    moves them by ~1e-2)."""
    from fmpy import simulate_fmu

    sig = runup.input_signal(2400.0, 2500.0, 0.004, 50.0, 50000.0)  # 200 steps
    outs = list(fmu_outputs(runup.model_channels(model)))
    ref = simulate_fmu(str(fmus["native"]), stop_time=float(sig["time"][-1]), output_interval=2e-5, input=sig,
                       output=outs)
    got, reached = run_fmu(fmus["native"], sig["motor_speed"], sig["motor_torque"], 2e-5, outs)
    assert reached == pytest.approx(sig["time"][-1], rel=1e-12) and got.shape == (sig.size, len(outs))
    assert ref.size == sig.size
    for j, n in enumerate(outs):
        assert np.abs(got[:, j] - ref[n]).max() <= 1e-10 * np.abs(ref[n]).max(), n
    assert outs[0] == "motor_speed" and np.abs(got[:, 1]).max() > 0
    assert not is_pythonfmu(fmus["native"]) and is_pythonfmu(fmus["python"])


def test_a_refused_input_stops_the_run_where_it_was_refused(fmus, model, loop):
    """A speed above the tables' top is refused (fmi2Discard): the loop stops at that step, and the
    run-up's simulate says where, instead of returning a record with a silent gap."""
    sig = runup.input_signal(2400.0, 2500.0, 0.002, 50.0, 50000.0)
    sig["motor_speed"][60:] = 1e5  # rad/s, far above the tables
    got, reached = run_fmu(fmus["native"], sig["motor_speed"], sig["motor_torque"], 2e-5, ["dte"])
    assert reached == pytest.approx(60 * 2e-5, rel=1e-12)
    assert np.isfinite(got[:61]).all() and np.isnan(got[61:]).all()
    with pytest.raises(RuntimeError, match="the FMU stopped at t = 0.0012 s"):
        simulate(fmus["native"], sig, 2e-5, show_progress=False, outputs=("motor_speed", "dte"))


def test_at_fmpys_points_the_cycle_records_what_simulate_fmu_records_bit_for_bit(fmus, model, loop):
    """The cycle's run (harness.cycle.job._simulate_worker: the host loop at fmpy_points with
    fmpy_inputs) against fmpy.simulate_fmu with the cycle's arguments, on a trace's grid that starts at
    0.123 s, is sampled off fmpy's points and ends off them (fmpy cuts its last step to the stop time),
    with a Boolean start value:
    the same record, byte for byte (time, every output, fmpy's column order); and a refused step (the
    native FMU answers fmi2Error, on which fmpy raises) stops both at the same time with the same FMU
    message."""
    from fmpy import simulate_fmu
    from fmpy.fmi1 import FMICallException

    from harness.cycle import job as cycle_job
    from harness.cycle.trace import RPM

    n, rate = 150, 48000.0
    sig = np.zeros(n, dtype=[("time", float), ("motor_speed", float), ("motor_torque", float)])
    # samples off fmpy's points (k times the first interval: its inputs interpolated), the last one off the grid
    sig["time"] = 0.1234567 + np.arange(n) / rate
    sig["time"][2:-1] += 0.3 / rate * np.sin(np.arange(2, n - 1))
    sig["time"][-1] = sig["time"][-2] + 0.7 / rate
    sig["motor_speed"] = np.linspace(2400.0, 2450.0, n) * RPM
    sig["motor_torque"] = np.linspace(50.0, 80.0, n)
    outs = ("housing.output_left.ay", "motor_torque", "dte", "motor_speed")  # not in the FMU's order
    start = {"nonlinear_mesh": False}
    for refuse in (False, True):
        if refuse:
            sig["motor_speed"][60:] = 2000.0  # rad/s, above the tables' top speed
        messages, last = [], [None]

        def logger(env, instance, status, category, message):
            if status >= cycle_job.FMI_DISCARD:
                messages.append(message.decode())

        def step_finished(t, recorder):
            last[0] = t
            return True

        try:
            ref = simulate_fmu(str(fmus["native"]), start_time=float(sig["time"][0]),
                               stop_time=float(sig["time"][-1]), output_interval=float(sig["time"][1] - sig["time"][0]),
                               input=sig, output=list(outs), start_values=start, fmi_type="CoSimulation",
                               debug_logging=True, logger=logger, step_finished=step_finished)
        except FMICallException:
            ref = None
        got, got_messages, reached = cycle_job._simulate_worker(str(fmus["native"]), sig, outs, start, False)
        assert got_messages == messages
        if refuse:
            assert ref is None and reached == last[0] == pytest.approx(0.1234567 + 60 * (sig["time"][1] - sig["time"][0]),
                                                                       rel=1e-12)
            assert len(messages) == 1 and "above the excitation tables' top speed" in messages[0]
            assert got.size == 61 and got["time"][-1] == reached
        else:
            assert got.dtype == ref.dtype and got.size == n and got.tobytes() == ref.tobytes()
            assert reached == float(sig["time"][-1]) == float(ref["time"][-1]) and not messages


@pytest.mark.slow
def test_a_short_main_job_gives_the_same_results_through_both_fmu_kinds(fmus, tmp_path, no_figures, monkeypatch):
    """``reducer runup --fmu`` with the native and the pythonfmu FMU of the default model, through the
    same host loop: every order cut's maxima and peaks agree to 1e-12 and the files hold the same samples
    (float32: to its rounding). The figures are not drawn (conftest.no_figures): the claim is the numbers.
    Nor are the excitation figures computed (their contact analyses: ~1.6 CPU-s a job): they are the
    model's, read from neither FMU's run."""
    from harness.runup import report

    monkeypatch.setattr(report, "excitation_figures", _no_excitation_figures)
    summaries, npz = {}, {}
    for kind in ("native", "python"):
        out = tmp_path / kind
        assert main(["runup", "--fmu", str(fmus[kind]), "--out", str(out), "--rpm-from", "2400", "--rpm-to", "2500",
                     "--duration", "0.25", "--no-uff", "--quiet"]) == 0
        summaries[kind] = json.loads((out / "resonances.json").read_text())
        npz[kind] = np.load(out / "runup.npz")
    a, b = summaries["native"], summaries["python"]
    assert a["duration_s"] == b["duration_s"] == 0.25 and a["ramp"] == "adaptive"
    checked = 0
    for sa, sb in zip(a["orders"], b["orders"]):
        for ra, rb in zip(sa["channels"], sb["channels"]):
            assert ra["max_amplitude_m_per_s2"] == pytest.approx(rb["max_amplitude_m_per_s2"], rel=1e-12, abs=0)
            assert ra["rpm_at_max"] == pytest.approx(rb["rpm_at_max"], rel=1e-12)
            assert [p["amplitude_m_per_s2"] for p in ra["peaks"]] == pytest.approx(
                [p["amplitude_m_per_s2"] for p in rb["peaks"]], rel=1e-12, abs=0)
            checked += 1
    assert checked == 10 * 18
    for n in npz["native"].files:  # float32: values 1e-12 apart may round to neighbouring floats
        x, y = npz["native"][n], npz["python"][n]
        if x.dtype.kind == "f":
            assert np.abs(x.astype(float) - y).max() <= 1e-6 * np.abs(y).max(), n
        else:
            assert x == y, n
