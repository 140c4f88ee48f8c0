"""Run records of a DOE study: runs.csv, study.json and the resumable study loop.

:func:`run_study` sends the runs that ``runs.csv`` does not hold yet to a backend
(:mod:`harness.doe.backends`) and appends each finished run to the file as soon as it
comes back, so a killed study loses at most the runs in flight and the same call
resumes it.

runs.csv
--------
A header line, then one line per finished run: ``run_id``, the record columns (design
inputs in the units in their names, operating point), the metric columns
(:func:`harness.doe.metrics.metric_columns`), ``status``, ``error``, ``wall_time_s`` (the
whole task on the worker), ``fmu_init_s`` (reset, parameters, initialisation: the FMU
builds its excitation tables there when a surface parameter changed), ``fmu_steps_s``
(the ``doStep`` loop) and ``worker`` (host:pid). Each line is written by one ``write``
on an ``O_APPEND`` descriptor and ``fsync``-ed; on reading, a last line without its
newline (a kill during the write) is dropped and the file rewritten without it
(temporary file + rename) before anything is appended.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from .design import StudyError
from .worker import STATUS_FAILED, STATUS_OK, FmuSource, RunSpec, simulate_run

TIMING_COLUMNS = ("wall_time_s", "fmu_init_s", "fmu_steps_s", "worker")
_TEXT_COLUMNS = frozenset({"run_id", "status", "error", "worker"})


def csv_columns(record_names, metric_names) -> list[str]:
    """Header of runs.csv: run_id, record, metrics, status, error, timings, worker."""
    return ["run_id", *record_names, *metric_names, "status", "error", *TIMING_COLUMNS]


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        return "" if not math.isfinite(v) else repr(float(v))
    return str(v).replace("\r", " ").replace("\n", " | ")


def format_row(columns, row: Mapping) -> str:
    """One CSV line (with its newline) of ``row`` in the order of ``columns``; floats at full
    precision (repr), NaN/None as empty, newlines in text replaced."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_cell(row.get(c)) for c in columns])
    return buf.getvalue()


def _parse(column: str, text: str):
    if column in _TEXT_COLUMNS:
        return text
    return float(text) if text != "" else math.nan


@dataclass(frozen=True)
class RunsFile:
    """Content of runs.csv: ``rows`` (dicts, floats parsed, NaN for empty), ``partial`` (a
    last line without newline was found) and ``bad_lines`` (lines that did not parse)."""

    rows: list
    partial: bool
    bad_lines: list


def read_runs(path, columns) -> RunsFile:
    """Read runs.csv; a missing file is empty. Raises StudyError if the header differs."""
    path = Path(path)
    if not path.exists():
        return RunsFile([], False, [])
    text = path.read_bytes().decode("utf-8", errors="replace")
    lines = text.split("\n")
    partial = lines[-1] != ""
    lines = lines[:-1]  # complete lines only (the last piece lacks its newline or is empty)
    if not lines:
        return RunsFile([], partial, [])
    header = next(csv.reader([lines[0]]))
    if header != list(columns):
        raise StudyError(f"{path}: its columns differ from this study's (another study's file?): "
                         f"remove it or use another --out")
    rows, bad = [], []
    for line in lines[1:]:
        try:
            cells = next(csv.reader([line]))
            if len(cells) != len(columns) or cells[columns.index("status")] not in (STATUS_OK, STATUS_FAILED):
                raise ValueError("wrong number of fields or status")
            rows.append({c: _parse(c, v) for c, v in zip(columns, cells)})
        except (ValueError, StopIteration, csv.Error):
            bad.append(line)
    return RunsFile(rows, partial, bad)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_runs(path, columns, rows) -> None:
    """Write runs.csv with ``rows`` atomically (temporary file, fsync, rename)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as fh:
        fh.write(format_row(columns, {c: c for c in columns}))
        for r in rows:
            fh.write(format_row(columns, r))
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def append_line(path, line: str) -> None:
    """Append one complete line with a single write, then fsync (a kill leaves at most a
    partial last line, which :func:`read_runs` detects)."""
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        data = line.encode("utf-8")
        written = os.write(fd, data)
        while written < len(data):  # a regular file takes it at once; be safe anyway
            written += os.write(fd, data[written:])
        os.fsync(fd)
    finally:
        os.close(fd)


def result_row(spec: RunSpec, result, metric_names) -> dict:
    """runs.csv row of a finished run: ``result`` is :func:`simulate_run`'s dict or the
    exception the backend raised for the task (e.g. a dead worker)."""
    row = {"run_id": spec.run_id, **dict(spec.record)}
    if isinstance(result, BaseException):
        row.update(status=STATUS_FAILED, error=f"{type(result).__name__}: {result}")
        return row
    row.update(status=result["status"], error=result.get("error", ""),
               **{k: result.get(k) for k in TIMING_COLUMNS})
    if result["status"] == STATUS_OK:
        values = result["metrics"]
        if len(values) != len(metric_names):
            raise ValueError(f"{len(values)} metric values for {len(metric_names)} columns")
        row.update(zip(metric_names, values))
    return row


# ------------------------------------------------------------------ study.json
def check_study_file(path, identity: dict) -> None:
    """Refuse to resume into a folder whose study.json describes another study.

    ``identity``: JSON-able settings that decide the runs' results (FMU, operating point,
    factors, design, sampling). Writes nothing; raises :class:`StudyError` naming the
    differing keys.
    """
    path = Path(path)
    if not path.exists():
        return
    try:
        old = json.loads(path.read_text(encoding="utf-8")).get("identity")
    except (OSError, ValueError) as exc:
        raise StudyError(f"{path}: unreadable ({exc}); remove the folder or use another --out") from None
    new = json.loads(json.dumps(identity))
    if old != new:
        keys = sorted(k for k in set(old or {}) | set(new) if (old or {}).get(k) != new.get(k))
        raise StudyError(f"{path.parent} holds another study (different {', '.join(keys)}): "
                         f"use another --out, or remove the folder to start again")


def write_json(path, obj) -> Path:
    """Write JSON atomically (temporary file + rename)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if hasattr(o, "__dataclass_fields__"):
        return asdict(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


# ------------------------------------------------------------------ the study loop
@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_study` did.

    total : runs in the design; skipped : already in runs.csv before this call;
    ran : finished in this call; failed : of those, status "failed"; pending : left
    (``max_runs``); elapsed_s : wall time of this call's runs (backend start included);
    backend_start_s : time to start the backend; dropped_lines : partial or
    unparsable lines removed from runs.csv; package_reports : distinct reports of which
    ``reducer_fmu`` the FMU ran; backend : description.
    """

    total: int
    skipped: int
    ran: int
    failed: int
    pending: int
    elapsed_s: float
    backend_start_s: float
    dropped_lines: int
    package_reports: tuple
    backend: str


def run_study(specs: list[RunSpec], fmu: FmuSource, csv_path, columns, metric_names, backend,
              *, retry_failed: bool = False, max_runs: int | None = None,
              progress: Callable[[int, int], None] | None = None,
              run_fn: Callable = simulate_run, design_ids=None) -> StudyRun:
    """Run the specs that ``csv_path`` does not hold yet; append each as it finishes.

    Parameters
    ----------
    specs : the runs of this call (:func:`harness.doe.worker.build_specs`); run ids must be unique.
    fmu : the FMU.
    csv_path : runs.csv; created with ``columns`` (:func:`csv_columns`) if missing.
    metric_names : :func:`harness.doe.metrics.metric_columns` of the specs.
    backend : a backend, or a zero-argument callable making one (started only if a run
        is pending, closed at the end).
    retry_failed : False (default): a failed run counts as finished (a deterministic
        simulation fails again); True: failed rows are removed and the runs re-run.
    max_runs : run at most this many pending runs in this call (then stop; resume later).
    progress : ``progress(done, total)`` at the start, once the backend is up (a
        :class:`harness.output.progress.Progress` starts its rate there) and after each run.
    run_fn : the task, ``run_fn(fmu, spec) -> dict`` (default :func:`simulate_run`).
    design_ids : run ids that may be in ``csv_path`` (default: those of ``specs``): the
        whole nested design when ``specs`` is one batch of it; rows outside ``specs`` are
        kept and not counted.
    """
    ids = [s.run_id for s in specs]
    if len(set(ids)) != len(ids):
        raise StudyError("the design has duplicate run ids (repeated design points)")
    csv_path = Path(csv_path)
    existing = read_runs(csv_path, columns)
    known = set(ids) if design_ids is None else set(design_ids) | set(ids)
    strangers = [r["run_id"] for r in existing.rows if r["run_id"] not in known]
    if strangers:
        raise StudyError(f"{csv_path} holds runs that are not in this design ({strangers[:3]}...): "
                         f"another study's file? use another --out")
    kept, seen = [], set()
    for r in existing.rows:
        if r["run_id"] in seen or (retry_failed and r["status"] == STATUS_FAILED):
            continue
        seen.add(r["run_id"])
        kept.append(r)
    dropped = len(existing.bad_lines) + int(existing.partial)
    if not csv_path.exists() or dropped or len(kept) != len(existing.rows):
        write_runs(csv_path, columns, kept)
    pending = [s for s in specs if s.run_id not in seen]
    if max_runs is not None:
        pending = pending[:max(0, int(max_runs))]
    seen_here = seen & set(ids)
    total, done = len(specs), len(seen_here)
    if progress:
        progress(done, total)
    ran = failed = 0
    reports: set[str] = set()
    t0 = time.perf_counter()
    t_start = 0.0
    description = getattr(backend, "description", "")
    if pending:
        owned = isinstance(backend, type) or not hasattr(backend, "results")  # a factory
        be = backend() if owned else backend
        t_start = time.perf_counter() - t0
        description = be.description
        if progress:
            progress(done, total)  # the backend is up: the rate starts here
        try:
            for spec, res in be.results(run_fn, fmu, pending):
                row = result_row(spec, res, metric_names)
                append_line(csv_path, format_row(columns, row))
                ran += 1
                failed += row["status"] == STATUS_FAILED
                if isinstance(res, dict) and res.get("package_report"):
                    reports.add(res["package_report"])
                if progress:
                    progress(done + ran, total)
        finally:
            if owned:
                be.close()
    return StudyRun(total=total, skipped=done, ran=ran, failed=failed,
                    pending=total - done - ran, elapsed_s=time.perf_counter() - t0,
                    backend_start_s=t_start, dropped_lines=dropped, package_reports=tuple(sorted(reports)),
                    backend=description)
