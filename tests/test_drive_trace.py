"""The drive-trace reader: every bad input names the file and the exact line; SI conversion;
resampling onto the FMU grid and torque-reversal detection against hand computations."""
import math

import numpy as np
import pytest

from harness.cycle.trace import RPM, TraceError, grid_times, line_at, read_trace, resample, torque_reversals

HEADER = "# a comment line\ntime_s,motor_speed_rpm,motor_torque_nm\n"  # the header is line 2


def write(tmp_path, rows: str, header: str = HEADER, name="trace.csv"):
    p = tmp_path / name
    p.write_text(header + rows)
    return p


GOOD = "0.00,1000,50\n0.01,1100,40\n0.02,1200,30\n0.03,1300,20\n"  # lines 3-6


def assert_error(path, line: int, *words):
    with pytest.raises(TraceError) as exc:
        read_trace(path)
    msg = str(exc.value)
    assert msg.startswith(f"{path}, line {line}:"), msg
    assert exc.value.line == line and exc.value.path == str(path)
    for w in words:
        assert w in msg, (w, msg)
    assert isinstance(exc.value, ValueError)


def test_gap_empty_cell_names_the_file_and_line(tmp_path):
    p = write(tmp_path, "0.00,1000,50\n0.01,1100,40\n0.02,,30\n0.03,1300,20\n")
    assert_error(p, 5, "empty field 'motor_speed_rpm'")


def test_missing_field_names_the_line(tmp_path):
    p = write(tmp_path, "0.00,1000,50\n0.01,1100\n0.02,1200,30\n")
    assert_error(p, 4, "missing field 'motor_torque_nm'")


def test_time_gap_much_larger_than_the_typical_step_names_the_row_after_it(tmp_path):
    # steps of 0.01 s, then one of 0.2 s: 20x the median step (limit 10x)
    rows = "".join(f"{0.01 * k:.2f},1000,50\n" for k in range(6)) + "0.25,1000,50\n0.26,1000,50\n"
    p = write(tmp_path, rows)
    assert_error(p, 9, "time gap of 0.2 s from 0.05 s (line 8)", "20x", "median step 0.01 s")
    # a step 5x the median is kept; gap_factor 0 switches the check off
    rows = "".join(f"{0.01 * k:.2f},1000,50\n" for k in range(6)) + "0.10,1000,50\n0.11,1000,50\n"
    assert read_trace(write(tmp_path, rows, name="ok.csv")).time.size == 8
    assert read_trace(p, gap_factor=0).time.size == 8


@pytest.mark.parametrize("text", ["nan", "NaN", "inf", "-inf"])
def test_nan_or_inf_names_the_line(tmp_path, text):
    p = write(tmp_path, f"0.00,1000,50\n0.01,1100,40\n0.02,1200,{text}\n")
    assert_error(p, 5, "motor_torque_nm is", "finite")


def test_non_number_names_the_line(tmp_path):
    p = write(tmp_path, "0.00,1000,50\n0.01,1.1e3x,40\n")
    assert_error(p, 4, "motor_speed_rpm '1.1e3x' is not a number")


def test_unsorted_time_names_the_line(tmp_path):
    p = write(tmp_path, "0.00,1000,50\n0.02,1100,40\n0.01,1200,30\n0.03,1300,20\n")
    assert_error(p, 5, "time_s 0.01 does not increase", "line 4")


def test_repeated_time_names_the_line(tmp_path):
    p = write(tmp_path, "0.00,1000,50\n0.01,1100,40\n0.01,1200,30\n")
    assert_error(p, 5, "does not increase")


def test_comment_and_blank_lines_count_in_line_numbers(tmp_path):
    p = write(tmp_path, "0.00,1000,50\n\n# segment 2\n   \n0.01,1100,40\n0.02,-5,30\n")
    assert_error(p, 8, "negative")


def test_missing_column_names_the_header_line(tmp_path):
    p = write(tmp_path, GOOD, header="# c\n# c\ntime_s,motor_speed_rad_s,motor_torque_nm\n")
    assert_error(p, 3, "missing column motor_speed_rpm", "'motor_speed_rad_s'")
    p = write(tmp_path, GOOD, header="time_s,motor_speed_rpm,motor_torque_nm,time_s\n", name="twice.csv")
    assert_error(p, 1, "'time_s' appears twice")
    p = write(tmp_path, GOOD.replace(",", ";"), header="time_s;motor_speed_rpm;motor_torque_nm\n", name="semi.csv")
    assert_error(p, 1, "not comma-separated")


def test_fewer_than_two_rows(tmp_path):
    assert_error(write(tmp_path, "0.00,1000,50\n"), 3, "1 data row(s)")
    assert_error(write(tmp_path, "", name="empty_rows.csv"), 2, "0 data row(s)")
    assert_error(write(tmp_path, "", header="# only a comment\n", name="empty.csv"), 1, "no header")


def test_good_trace_in_si_with_extra_columns_and_any_case(tmp_path):
    p = write(tmp_path, "gear,TIME_S, Motor_Torque_Nm ,motor_speed_rpm\r\n3,0.5,-20,3000\r\n3,0.6,10.5,0\r\n", header="")
    tr = read_trace(p)
    assert tr.time.tolist() == [0.5, 0.6]
    assert tr.speed[0] == pytest.approx(100.0 * math.pi, rel=1e-15) and tr.speed[1] == 0.0  # 3000 rpm in rad/s
    assert tr.torque.tolist() == [-20.0, 10.5]
    assert tr.line.tolist() == [2, 3] and tr.path == str(p)


def test_resample_is_linear_interpolation_on_the_communication_grid(tmp_path):
    # rows at 0, 0.1, 0.3 s; 1000 -> 2000 -> 1000 rpm; 10 -> 30 -> -10 N.m; grid at 20 Hz
    tr = read_trace(write(tmp_path, "0.0,1000,10\n0.1,2000,30\n0.3,1000,-10\n"), gap_factor=0)
    sig = resample(tr, 20.0)
    assert sig.dtype.names == ("time", "motor_speed", "motor_torque")
    np.testing.assert_allclose(sig["time"], [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3], atol=1e-15)
    # by hand: halfway up the first ramp 1500 rpm, 20 N.m; a quarter down the second 1750 rpm, 20 N.m; ...
    np.testing.assert_allclose(sig["motor_speed"] / RPM, [1000, 1500, 2000, 1750, 1500, 1250, 1000], rtol=1e-12)
    np.testing.assert_allclose(sig["motor_torque"], [10, 20, 30, 20, 10, 0, -10], rtol=1e-12, atol=1e-12)
    # a trace that ends between grid points stops at the last point before its end
    tr = read_trace(write(tmp_path, "1.0,1000,10\n1.33,2000,30\n", name="b.csv"))
    t = resample(tr, 10.0)["time"]
    assert t[0] == 1.0 and t[-1] == pytest.approx(1.3) and t.size == 4
    assert grid_times(0.0, 0.3, 50000.0).size == 15001  # 0.3 s is a whole number of 20 us steps


def test_torque_reversals_hand_example(tmp_path):
    # t:  0    1    2    3    4     5     6     7    8    (s)
    # T: 10    5   -5  -10  -0.5   0.5   -0.5   8   10   (N.m)
    # tip-out between 1 and 2 (zero at 1.5 s); the dithering around zero (|T| < 1 N.m) is one
    # tip-in, at the last crossing before the torque leaves the band: between 6 and 7 at 6 + 0.5/8.5
    rows = "".join(f"{k},2000,{q}\n" for k, q in enumerate([10, 5, -5, -10, -0.5, 0.5, -0.5, 8, 10]))
    tr = read_trace(write(tmp_path, rows))
    ev = torque_reversals(tr, band_nm=1.0, half_window_s=1.0)
    assert [e.kind for e in ev] == ["tip-out", "tip-in"]
    assert ev[0].time == pytest.approx(1.5, abs=1e-12)
    assert ev[1].time == pytest.approx(6.0 + 0.5 / 8.5, abs=1e-12)
    assert ev[0].window == pytest.approx((0.5, 2.5)) and ev[1].window == pytest.approx((ev[1].time - 1.0, 7.0 + 0.5 / 8.5))
    assert [e.line for e in ev] == [4, 9]  # the rows at t = 1 and t = 6
    # windows are cut halfway to a neighbour
    ev = torque_reversals(tr, band_nm=1.0, half_window_s=10.0)
    mid = 0.5 * (ev[0].time + ev[1].time)
    assert ev[0].window == pytest.approx((0.0, mid)) and ev[1].window == pytest.approx((mid, 8.0))
    # a torque that touches zero and comes back is no reversal; with a 0.1 N.m band the dither counts
    assert torque_reversals(read_trace(write(tmp_path, "0,1,5\n1,1,0\n2,1,5\n", name="touch.csv"))) == []
    assert len(torque_reversals(tr, band_nm=0.1)) == 4
    assert line_at(tr, 4.99) == 7 and line_at(tr, -1.0) == 3 and line_at(tr, 99.0) == 11
