"""A dependency-free progress bar for long jobs (stderr, one line, overwritten in place).

The time left is estimated from the work done since the last update that still had the
first update's count, not since the bar was created: work done before (the runs a
resumed study finds finished) and start-up work reported by an update with the same
count (building an FMU, starting a cluster) do not enter the rate. Until the count has
moved it is shown as unknown; below a second, as "<1 s".
"""
from __future__ import annotations

import math
import sys
import time


class Progress:
    """Callable ``progress(done, total)`` drawing ``label [#####.....] done/total unit, t s, ~t s left``.

    ``done`` and ``total`` may be floats (e.g. seconds simulated of the run's duration);
    ``fmt`` is their format spec (default: ``"g"``).
    """

    def __init__(self, label: str, unit: str = "", stream=None, width: int = 30, enabled: bool = True,
                 fmt: str = "g", clock=time.perf_counter):
        self.label, self.unit, self.width, self.enabled, self.fmt = label, unit, width, enabled, fmt
        self.stream = stream or sys.stderr
        self.clock = clock
        self.t0 = clock()
        self._first = None  # (time, done): the rate's origin (module docstring)
        self._last = None  # time (terminal) or tenth (log) of the last line drawn
        self._finished = False

    def time_left(self, done: float, total: float, now: float | None = None) -> float:
        """Seconds left at the rate observed since the rate's origin (nan until it is known)."""
        now = self.clock() if now is None else now
        if self._first is None or done <= self._first[1] or now <= self._first[0]:
            return float("nan")
        rate = (done - self._first[1]) / (now - self._first[0])
        return max(0.0, (total - done) / rate)

    def __call__(self, done: float, total: float) -> None:
        if not self.enabled or total <= 0 or self._finished:
            return
        now = self.clock()
        if self._first is None or done == self._first[1]:
            self._first = (now, done)
        frac = min(1.0, max(0.0, done / total))
        # a terminal is redrawn at most 5 times a second; a log file gets a line per 10 %
        tty = getattr(self.stream, "isatty", lambda: False)()
        mark = now if tty else math.floor(10.0 * frac)
        if done < total and self._last is not None and (now - self._last < 0.2 if tty else mark == self._last):
            return
        self._last = mark
        self._finished = done >= total
        filled = int(self.width * frac)
        left = self.time_left(done, total, now)
        if left != left:
            left_text = "time left unknown"
        elif left < 0.5 and done < total:
            left_text = "<1 s left"
        else:
            left_text = f"~{left:.0f} s left"
        self.stream.write(f"{chr(13) if tty else ''}{self.label} [{'#' * filled}{'.' * (self.width - filled)}] "
                          f"{done:{self.fmt}}/{total:{self.fmt}} {self.unit}, {now - self.t0:.0f} s, "
                          f"{left_text}   ")
        if done >= total or not tty:
            self.stream.write("\n")
        self.stream.flush()
