"""Run-up through the FMU with order tracking and the resonance report (the main job).

``reducer runup [MODEL | --fmu PATH] --out DIR`` drives the reducer FMU with fmpy
through a speed ramp at constant input torque (default: the study's 600 -> 6000 rpm at
50 N.m, docs/method.md section 8), tracks every order the model excites
(:func:`harness.orders.model_orders.tracked_orders`: mesh orders, waviness orders and their
sidebands, plus ``--orders``), computes the steady-state reference of each order from
the modal model (:mod:`reducer_fmu.dynamics.steady_state`) and writes:

* ``runup.npz`` (the raw result), ``runup.csv`` with ``--csv``, ``runup.mf4`` (ASAM MDF4)
  with ``--mdf``;
* ``resonances.json`` and the printed resonance table of the mesh order;
* ``order_cuts.uff`` and ``spectra.uff`` (universal file type 58, :mod:`harness.output.nvh_files`);
* an order-cut PNG per tracked order, the order map, the Campbell diagram and
  ``report.html`` (:mod:`harness.runup.report`).

Excitation channels (:mod:`harness.runup.channel_shares`, docs/excitation.md): the report shows
each channel's share of the seat response (transmission error, + load centre, + friction;
``channel_cuts.npz``, ``channel_cuts_<O>.png``, ``excitation_channels`` in
``resonances.json``), from the steady-state response of each channel by default, or with
``--channel-shares time`` from the run-up's own inputs through the FMU's dynamic model in
a second process alongside the FMU run; speeds outside the linear model's validity are shaded.

Processing settings (docs/method.md section 8): order cuts from Hann blocks of
:data:`CUT_REVS` revolutions every :data:`CUT_HOP_REVS` revolution, the order map from
blocks of :data:`MAP_REVS` revolutions (finer order resolution), the Campbell diagram and
spectra at 10 Hz resolution. All of them are written into resonances.json and the report.
"""
from __future__ import annotations

import io
import json
import math
import multiprocessing
import sys
import time
import zipfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reducer_fmu.model.schema import DEFAULT_MODEL, RPM, load_model, parse_model

from harness.orders import model_orders, peaks as order_peaks, spectra as order_spectra
from harness.orders.campbell_diagram import campbell
from harness.output.progress import Progress
from .ramp import CHANNELS, OptionError, check_duration, check_options, default_duration, format_resonance_table, \
    input_signal, model_channels, resonance_table, sensor_band

CACHE_DIR = Path("build") / "fmu-cache"
# 2.5 x the FMU's default 20 kHz modal cut-off (Nyquist 25 kHz: no integrated mode aliases;
# at 20 kHz the response above 10 kHz folded into descending lines on the Campbell diagram)
# and a step of exactly 20 000 ns, so integer-nanosecond hosts (libcosim) run the same
# steps as fmpy; 51.2 kHz would be 19 531.25 ns (docs/fmu.md). The DOE samples at it too.
DEFAULT_SAMPLE_RATE = 50000.0
FMU_KINDS = ("python", "native")
# order cuts: 2-revolution blocks resolve orders 1 apart (Hann: 2 bins, its first zero)
# and smear the speed 4x less than 8-revolution ones; hop half a revolution
CUT_REVS = 2.0
CUT_HOP_REVS = 0.5
MAP_REVS = 8.0  # the order map: 1/8-order resolution, a picture rather than numbers
MAP_HOP_REVS = 1.0
SPECTRUM_RESOLUTION_HZ = 10.0
DEFAULT_MAP_CHANNEL = "housing.output_right.ay"  # the study's accelerometer, near the output-side seat
STEADY_RPM_STEP = 1.0
SCALAR_CHANNELS = ("dte", "mesh_force", "output_speed", "output_torque", "mesh_power_loss")
OUTPUTS = ("motor_speed", *CHANNELS, *SCALAR_CHANNELS)  # of a model without sensors: see fmu_outputs
UNITS = {"time": "s", "motor_speed": "rad/s", "dte": "m", "mesh_force": "N", "output_speed": "rad/s",
         "output_torque": "N.m", "mesh_power_loss": "W"}


def fmu_outputs(channels=CHANNELS) -> tuple:
    """The FMU variables a run-up records: the speed, the housing ``channels`` (a model's seats
    and sensors, :func:`harness.runup.ramp.model_channels`) and the scalar outputs."""
    return ("motor_speed", *channels, *SCALAR_CHANNELS)


def unit_of(name: str) -> str:
    return "m/s2" if name.startswith("housing.") else UNITS.get(name, "")


def add_arguments(p) -> None:
    add_model_options(p, "results/runup")
    p.add_argument("--rpm-from", type=float, default=600.0, help="start speed of the pinion, rpm (default 600)")
    p.add_argument("--rpm-to", type=float, default=6000.0, help="end speed of the pinion, rpm (default 6000)")
    p.add_argument("--torque", type=float, default=50.0, help="input torque, N.m (default 50)")
    p.add_argument("--duration", type=float, default=None,
                   help="ramp duration, s (default: the shortest that reads every resonance of the mesh order at "
                        "its steady-state height, harness.runup.ramp.default_duration)")
    p.add_argument("--sample-rate", type=float, default=DEFAULT_SAMPLE_RATE,
                   help=f"FMU communication and output rate, Hz (default {DEFAULT_SAMPLE_RATE:g}: 2.5 x the FMU's 20 kHz "
                        "modal cut-off, so no modal response aliases, and a whole-nanosecond step)")
    p.add_argument("--orders", default="",
                   help="orders to track besides those derived from the model (mesh, waviness, sidebands), "
                        "comma separated, e.g. 11.5,35")
    p.add_argument("--max-order", type=float, default=None,
                   help="highest derived order (default: 3 mesh harmonics and every waviness order with its "
                        "first sideband)")
    p.add_argument("--scaling", choices=("rms", "peak"), default="rms", help="order amplitude: RMS (default) or peak")
    p.add_argument("--sensor-band", action="store_true",
                   help="apply the study's accelerometer band (2 - 15000 Hz, Table 6) to the accelerations")
    p.add_argument("--map-channel", default=DEFAULT_MAP_CHANNEL,
                   help="channel of the order map and Campbell diagram: a bearing seat or a sensor of the model, "
                        f"e.g. output_right.y or housing.input_left.az (default {DEFAULT_MAP_CHANNEL})")
    p.add_argument("--db-range", default=None, metavar="LOW:HIGH",
                   help="fixed colour scale of the order map and Campbell diagram, dB re 1 m/s2, e.g. -40:40 "
                        "(default: the data maximum rounded up to 5 dB, 60 dB range)")
    p.add_argument("--cut-scale", choices=("own", "shared"), default="own",
                   help="y-scale of the order-cut panels: each its own (default) or one for all channels of an order")
    p.add_argument("--csv", action="store_true", help="also write runup.csv (fmpy's CSV format; large)")
    p.add_argument("--mdf", action="store_true", help="also write runup.mf4 (ASAM MDF4 of the time channels)")
    p.add_argument("--no-uff", action="store_true", help="do not write the UFF 58 files")
    p.add_argument("--channel-shares", choices=("steady", "time"), default="steady",
                   help="each excitation channel's share: from the steady-state response of each channel (default, "
                        "seconds) or from the run-up's inputs channel by channel (exact for the run, a second core "
                        "for the length of the run)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def parse_channel(text: str, channels=CHANNELS) -> str:
    """The channel named by ``text``: a full name, ``location.axis`` (``output_right.y``) or
    ``location axis``, among ``channels`` (a model's seats and sensors)."""
    t = text.strip().replace(" ", ".").lower()
    for c in channels:
        _, seat, ax = c.split(".")
        if t in (c.lower(), f"{seat}.{ax}", f"{seat}.{ax[-1]}"):
            return c
    raise OptionError(f"--map-channel {text!r}: not a channel; use one of "
                      f"{', '.join(c.split('.', 1)[1] for c in channels)}")


def parse_db_range(text):
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in text.split(":"))
    except ValueError:
        raise OptionError(f"--db-range must be LOW:HIGH in dB, got {text!r}") from None
    if not hi > lo:
        raise OptionError(f"--db-range: HIGH must be above LOW, got {text!r}")
    return lo, hi


# ---------------------------------------------------------------------------- FMU
def model_from_fmu(fmu_path) -> tuple:
    """The model file bundled in an FMU (resources/*.toml): (Model, text).

    The FMU's model folder (the model file and the housing files it refers to, e.g. the
    housing superelement) is extracted to a temporary folder removed at exit, so the
    model's relative paths resolve as they do inside the FMU.
    """
    import atexit
    import shutil
    import tempfile

    with zipfile.ZipFile(fmu_path) as z:
        names = [n for n in z.namelist() if n.startswith("resources/") and n.endswith(".toml")]
        if not names:
            raise OptionError(f"{fmu_path}: no model file in the FMU's resources (not a reducer FMU?)")
        text = z.read(names[0]).decode("utf-8")
        folder = Path(tempfile.mkdtemp(prefix="reducer_fmu_model_"))
        atexit.register(shutil.rmtree, folder, True)
        prefix = names[0].rsplit("/", 1)[0] + "/"
        for n in z.namelist():
            if n.startswith(prefix) and not n.endswith("/"):
                target = folder / n[len(prefix):]
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(z.read(n))
    import tomllib

    return parse_model(tomllib.loads(text), str(folder / names[0][len(prefix):])), text


def model_and_fmu(model_path, fmu_path=None):
    """``(model, fmu)`` for a job given MODEL or ``--fmu PATH``: with an FMU, the model bundled in it;
    without, the model file and ``fmu = None`` (the caller builds or takes it from the cache)."""
    if fmu_path:
        fmu = Path(fmu_path)
        if not fmu.exists():
            raise OptionError(f"--fmu {fmu}: no such file")
        return model_from_fmu(fmu)[0], fmu
    return load_model(model_path), None


def add_model_options(p, out_default: str) -> None:
    """The options every FMU job shares: MODEL, ``--fmu``, ``--fmu-kind`` and ``--out``."""
    p.add_argument("model", nargs="?", default=DEFAULT_MODEL, help=f"model file (default {DEFAULT_MODEL})")
    p.add_argument("--fmu", help="use this FMU instead of building one from MODEL")
    p.add_argument("--fmu-kind", choices=FMU_KINDS, default="python",
                   help="FMU built from MODEL: python (pythonfmu, default) or native (step in C, no Python in the "
                        "host; a DOE rewrites its resource file per run; reducer orders runs no FMU)")
    p.add_argument("--out", default=out_default, help=f"output directory (default {out_default})")


def cached_fmu(model_path, cache_dir: Path = CACHE_DIR, quiet: bool = False, kind: str = "python") -> Path:
    """Build the FMU of ``kind`` (:data:`FMU_KINDS`) for ``model_path`` once per model content and code.

    Cache key: the kind, the model hash, the package layout (:data:`reducer_fmu.LAYOUT_VERSION`)
    and the digest of the ``reducer_fmu`` sources, so a code change rebuilds instead of serving a
    stale FMU.
    """
    from reducer_fmu import LAYOUT_VERSION
    from reducer_fmu.fmu.build import PACKAGE_DIR, build_fmu
    from reducer_fmu.fmu.bundle import package_digest
    from reducer_fmu.fmu.native_build import build_native_fmu

    if kind not in FMU_KINDS:
        raise OptionError(f"--fmu-kind must be one of {FMU_KINDS}, got {kind!r}")
    model = load_model(model_path)
    suffix = "" if kind == "python" else f"-{kind}"
    target = Path(cache_dir) / f"{model.hash}-L{LAYOUT_VERSION}-{package_digest(PACKAGE_DIR)}{suffix}"
    fmu = next(target.glob("*.fmu"), None) if target.exists() else None
    if fmu is not None:
        return fmu
    if not quiet:
        print(f"building the {kind} FMU for {model_path} (model hash {model.hash}) ...", file=sys.stderr)
    return Path((build_native_fmu if kind == "native" else build_fmu)(model_path, target))


def fmu_dynamic_model(fmu_path, model):
    """The FMU's modal model, built in-process from the tables and parameter defaults it carries.

    Used for the steady-state reference and the mode table, so both describe exactly what
    the FMU integrates. A native FMU carries its tables only inside its binary resource
    file: they are recomputed from its bundled model by the preprocessor that wrote it.
    """
    import fmpy

    from reducer_fmu.dynamics import forced_response as dynamics
    from reducer_fmu.excitation import tables as excitation
    from reducer_fmu.fmu.build import TABLES_FILE

    with zipfile.ZipFile(fmu_path) as z:
        name = next((n for n in z.namelist() if n.endswith("/" + TABLES_FILE)), None)
        if name is None:
            tables = excitation.build_tables(model)
        else:
            with np.load(io.BytesIO(z.read(name)), allow_pickle=False) as data:
                tables = {k: data[k] for k in data.files}
    if str(tables.get("format", "")) != excitation.TABLE_FORMAT:
        raise OptionError(f"{fmu_path}: {name} is not a reducer-fmu excitation table file")
    start = {v.name: v.start for v in fmpy.read_model_description(str(fmu_path)).modelVariables}
    cutoff = float(start.get("cutoff_frequency") or dynamics.DEFAULT_CUTOFF_HZ)
    gain = float(start.get("excitation_gain") or 1.0)
    return dynamics.build_dynamic_model(model, tables, cutoff_hz=cutoff, excitation_gain=gain), tables


def _simulate_worker(fmu_path: str, signal: np.ndarray, stop_time: float, output_interval: float,
                     show_progress: bool, outputs=OUTPUTS):
    """Run fmpy in a fresh process: a pythonfmu FMU must not share the module cache of a builder."""
    import fmpy

    bar = Progress("run-up", "s simulated", enabled=show_progress, fmt=".2f")
    last = [-math.inf]

    def step_finished(t, recorder):
        if show_progress and t - last[0] >= stop_time / 200:
            last[0] = t
            bar(min(t, stop_time), stop_time)
        return True

    res = fmpy.simulate_fmu(fmu_path, start_time=0.0, stop_time=stop_time, output_interval=output_interval,
                            input=signal, output=list(outputs), step_finished=step_finished,
                            fmi_type="CoSimulation")
    if show_progress:
        bar(float(res["time"][-1]), stop_time)
    return res


def simulate(fmu_path, signal: np.ndarray, output_interval: float, show_progress: bool = True,
             outputs=OUTPUTS, alongside=None):
    """fmpy.simulate_fmu of ``fmu_path`` with ``signal`` in a worker process, recording ``outputs``
    (:func:`fmu_outputs`); checks it ran to the end.

    ``alongside``: ``(function, args)`` run in a second worker process at the same time;
    then ``(result, its result)`` is returned.
    """
    stop = float(signal["time"][-1])
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=2 if alongside else 1, mp_context=ctx) as pool:
        other = pool.submit(alongside[0], *alongside[1]) if alongside else None
        res = pool.submit(_simulate_worker, str(fmu_path), signal, stop, output_interval, show_progress,
                          tuple(outputs)).result()
        extra = other.result() if other else None
    if res["time"][-1] < stop - 0.5 * output_interval:
        raise RuntimeError(f"the FMU stopped at t = {res['time'][-1]:.6g} s of {stop:.6g} s "
                           f"(fmi2Discard: see the FMU log; an input left the model's range?)")
    return (res, extra) if alongside else res


# ----------------------------------------------------------------------- analysis
@dataclass
class RunupAnalysis:
    """Everything the files and plots of a run-up are made from (one estimator for all of them).

    ``cut``: :class:`harness.orders.spectra.OrderCut` of every tracked order and channel;
    ``peaks`` / ``maxima``: per order, :func:`harness.orders.peaks.resonance_peaks` and
    :func:`harness.orders.peaks.cut_maximum` of its cut; ``steady``: the steady-state
    reference (:class:`reducer_fmu.dynamics.steady_state.SteadyState`, or None) and
    ``steady_peaks`` its peaks per order; ``map`` / ``campbell``: (axis, rpm, amplitude)
    of the map channel; ``spectra``: (frequency, rpm, amplitude (n_f, n_seg, n_channels)).
    """

    tracked: list
    channels: tuple
    map_channel: str
    cut: object
    peaks: list
    maxima: list
    steady: object
    steady_peaks: list
    map: tuple
    campbell: tuple
    spectra: tuple
    band_hz: float
    sample_rate: float


def analysis_band_hz(tracked, rpm_to: float, sample_rate: float, cutoff_hz: float) -> float:
    """Top of the frequency band the run-up is read in: 10 % above the highest tracked order at
    the top speed, within the modal cut-off and the Nyquist frequency."""
    top = 1.1 * max(t.order for t in tracked) * rpm_to / 60.0
    return float(min(top, cutoff_hz, 0.5 * sample_rate))


def analyse(res: np.ndarray, tracked, scaling: str, sample_rate: float, with_sensor: bool,
            map_channel: str = DEFAULT_MAP_CHANNEL, dm=None, torque: float | None = None,
            band_hz: float | None = None, channels=None) -> RunupAnalysis:
    """Order cuts, peaks, steady state, map, Campbell and spectra of a run-up result (structured array).

    ``channels``: the housing channels to analyse (default: every ``housing.*`` field of ``res``,
    in its order: the seats, then the sensors)."""
    if channels is None:
        channels = tuple(n for n in res.dtype.names if n.startswith("housing."))
    t = res["time"]
    speed = res["motor_speed"]
    acc = np.column_stack([res[c] for c in channels])
    keep = speed > 0
    t, speed, acc = t[keep], speed[keep], acc[keep]
    if with_sensor:
        acc = sensor_band(acc, sample_rate)
    orders = np.array([o.order for o in tracked])
    max_order = 1.1 * orders.max()
    cut = order_spectra.track_orders(t, acc, speed, orders, revs_per_block=CUT_REVS, hop_revs=CUT_HOP_REVS,
                                     scaling=scaling, max_order=max_order)
    peaks = [order_peaks.resonance_peaks(cut.rpm, cut.amplitude[:, k, :], o) for k, o in enumerate(orders)]
    maxima = [order_peaks.cut_maximum(cut.rpm, cut.amplitude[:, k, :]) for k in range(orders.size)]
    steady, steady_peaks = None, [None] * orders.size
    if dm is not None:
        from reducer_fmu.dynamics.steady_state import steady_state_orders

        lo, hi = cut.record_rpm
        grid = np.arange(max(lo, STEADY_RPM_STEP), hi + 0.5 * STEADY_RPM_STEP, STEADY_RPM_STEP)
        steady = steady_state_orders(dm, orders, grid * RPM, torque, scaling=scaling, step_size=1.0 / sample_rate,
                                     outputs=channels)
        steady_peaks = [order_peaks.resonance_peaks(steady.rpm, steady.amplitude[:, k, :], o)
                        for k, o in enumerate(orders)]
    m = channels.index(map_channel)
    o_axis, m_rpm, omap = order_spectra.order_map(t, acc[:, m], speed, max_order=max_order, revs_per_block=MAP_REVS,
                                                  hop_revs=MAP_HOP_REVS, scaling=scaling)
    nseg = int(round(sample_rate / SPECTRUM_RESOLUTION_HZ))
    band = band_hz if band_hz is not None else 0.5 * sample_rate
    camp = campbell(t, acc[:, m], speed, nperseg=nseg, scaling=scaling, max_frequency_hz=band)
    spectra = campbell(t, acc, speed, nperseg=nseg, overlap=0.0, scaling=scaling, max_frequency_hz=band)
    return RunupAnalysis(list(tracked), tuple(channels), map_channel, cut, peaks, maxima, steady, steady_peaks,
                         (o_axis, m_rpm, omap), camp, spectra, float(band), float(sample_rate))


#: a reading below this fraction of the strongest tracked order in the same block and channel is
#: at the floor: the run-up's accelerations carry content locked to no order at 1e-5 to 1e-4 of
#: the strongest order (wandering between orders 0.3 and 3.5 with speed in the default run-up,
#: absent at constant speed; docs/method.md section 8), and the tracker itself reaches -100 dB
FLOOR_FRACTION = 1e-3
#: a tracked order within this distance and this many times stronger leaks into the reading
LEAK_DISTANCE, LEAK_RATIO = 1.5, 10.0


#: a peak this many times above the steady state of its order at that speed is not the order's
#: own response (a swept resonance reads a few per cent either side of it, never this much)
ABOVE_STEADY_RATIO = 3.0


def reading_limit(cut_amplitude, orders, k: int, c: int, block: int, steady=None):
    """Why a peak of order ``orders[k]`` in channel ``c`` at ``block`` may not be the order's own
    amplitude, or None: the floor, leakage from a much stronger order next to it (2-revolution
    blocks separate orders one apart only while the neighbour changes slowly), or a reading far
    above ``steady``, the order's steady-state amplitude at that speed (when known)."""
    a = cut_amplitude[block, :, c]
    if a[k] < FLOOR_FRACTION * a.max():
        return "analysis floor"
    near = [j for j in range(len(orders)) if j != k and abs(orders[j] - orders[k]) <= LEAK_DISTANCE]
    if near:
        j = max(near, key=lambda i: a[i])
        if a[j] > LEAK_RATIO * a[k]:
            return f"leakage from order {orders[j]:g} ({a[j] / a[k]:.0f}x stronger)"
    if steady is not None and a[k] > ABOVE_STEADY_RATIO * steady:
        return (f"{a[k] / steady:.0f}x the steady state: not this order's own response (content locked to "
                f"no order, or leakage)") if steady > 0 else "no steady-state response: not this order's own"
    return None


def order_sections(ana: RunupAnalysis, natural_hz, descriptions) -> list[dict]:
    """resonances.json's per-order sections: order, label, kind, the channel rows and the
    comparison with the steady state (peaks whose reading is limited are flagged and left out
    of the comparison)."""
    out = []
    smear = (ana.cut.rpm, ana.cut.speed_smear_rpm)
    orders = [t.order for t in ana.tracked]
    for k, tr in enumerate(ana.tracked):
        pk = ana.peaks[k]
        rows = resonance_table(tr.order, ana.maxima[k][0], ana.maxima[k][1], pk, natural_hz, descriptions,
                               ana.channels, smear=smear, steady_peaks=ana.steady_peaks[k])
        for c, r in enumerate(rows):
            def limit(block):
                ss = None if ana.steady is None else float(np.interp(ana.cut.rpm[block], ana.steady.rpm,
                                                                     ana.steady.amplitude[:, k, c]))
                return reading_limit(ana.cut.amplitude, orders, k, c, block, ss)

            for p, block in zip(r["peaks"], pk.index[pk.channel == c]):
                p["reading_limit"] = limit(int(block))
            r["max_reading_limit"] = limit(int(np.argmin(np.abs(ana.cut.rpm - r["rpm_at_max"]))))
        ratios = [p["steady_state"]["ratio"] for r in rows for p in r["peaks"]
                  if p.get("steady_state") and p["steady_state"]["ratio"] is not None and not p["reading_limit"]]
        section = {"order": tr.order, "label": tr.label, "kind": tr.kind, "channels": rows}
        if ana.steady is not None:
            section["steady_state_comparison"] = {
                "n_peaks_matched": len(ratios),
                "n_peaks_limited": sum(bool(p["reading_limit"]) for r in rows for p in r["peaks"]),
                "worst_ratio": max(ratios, key=lambda r: abs(r - 1.0)) if ratios else None,
                "within_5_percent": bool(ratios) and all(abs(r - 1.0) <= 0.05 for r in ratios)}
        out.append(section)
    return out


def processing_settings(ana: RunupAnalysis) -> dict:
    """The processing settings of a run-up, as resonances.json and the report state them."""
    c = ana.cut
    pk_rpm = np.concatenate([p.rpm for p in ana.peaks]) if ana.peaks else np.zeros(0)
    return {
        "order_cut": {**c.settings.as_dict(), "estimator": "single-frequency DFT at the exact order per block "
                      "(harness.orders.spectra.order_amplitudes), window-corrected",
                      "speed_smear_rpm": {"min": float(c.speed_smear_rpm.min()), "max": float(c.speed_smear_rpm.max()),
                                          "definition": "speed change from the first to the last sample of a block"},
                      "covered_rpm": [float(c.rpm[0]), float(c.rpm[-1])], "record_rpm": list(c.record_rpm)},
        "order_map": {"revs_per_block": MAP_REVS, "hop_revs": MAP_HOP_REVS, "window": "hann",
                      "order_resolution": 1.0 / MAP_REVS, "channel": ana.map_channel},
        "campbell": {"resolution_hz": SPECTRUM_RESOLUTION_HZ, "segment_s": 1.0 / SPECTRUM_RESOLUTION_HZ,
                     "overlap": 0.5, "window": "hann", "band_hz": [0.0, ana.band_hz], "channel": ana.map_channel},
        "spectra_uff": {"resolution_hz": SPECTRUM_RESOLUTION_HZ, "overlap": 0.0, "band_hz": [0.0, ana.band_hz]},
        "peak_estimator": order_peaks.PEAK_ESTIMATOR,
        "peak_selection": "scipy.signal.find_peaks: height >= 20 % and prominence >= 10 % of the channel maximum",
        "n_peaks": int(pk_rpm.size),
    }


# -------------------------------------------------------------------------- job
def _parse_orders(text: str) -> list[float]:
    try:
        return [float(o) for o in text.split(",") if o.strip()]
    except ValueError:
        raise OptionError(f"--orders must be numbers separated by commas, got {text!r}") from None


def run(args) -> int:
    from harness.output import nvh_files
    from . import report as runup_report

    try:
        extra = _parse_orders(args.orders)
        if any(o <= 0 for o in extra):
            raise OptionError(f"--orders must be positive, got {args.orders!r}")
        db_range = parse_db_range(args.db_range)
        model, fmu = model_and_fmu(args.model, args.fmu)
        channels = model_channels(model)
        map_channel = parse_channel(args.map_channel, channels)
        tracked = model_orders.tracked_orders(model, args.max_order, extra)
        if not tracked:
            raise OptionError(f"no order to track below --max-order {args.max_order:g}")
        # the options first (cheap), then the modes the default duration needs
        check_options(args.rpm_from, args.rpm_to, args.torque, args.duration, args.sample_rate,
                      [t.order for t in tracked], model.pair.z1, table_rpm_max=model.tables.speed[-1] / RPM,
                      table_torque=(model.tables.torque[0], model.tables.torque[-1]),
                      min_revolutions=MAP_REVS + MAP_HOP_REVS)
        duration = args.duration
        if duration is None:
            nat_hz, _, zeta = modal_table(model)
            duration = default_duration(nat_hz, zeta, model.pair.z1, args.rpm_from, args.rpm_to,
                                        revs_per_block=CUT_REVS)
            check_duration(duration, args.rpm_from, args.rpm_to, MAP_REVS + MAP_HOP_REVS)
    except OptionError as exc:
        print(f"reducer runup: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if fmu is None:
        fmu = cached_fmu(args.model, quiet=args.quiet, kind=args.fmu_kind)
    t_build = time.perf_counter() - t0
    dm, tables = fmu_dynamic_model(fmu, model)
    signal = input_signal(args.rpm_from, args.rpm_to, duration, args.torque, args.sample_rate)
    if not args.quiet:
        print(f"run-up {args.rpm_from:g} -> {args.rpm_to:g} rpm in {duration:.2f} s at {args.torque:g} N.m, "
              f"{args.sample_rate:g} Hz, {len(tracked)} orders ({', '.join(f'{t.order:g}' for t in tracked)}), "
              f"FMU {fmu}", file=sys.stderr)
    t1 = time.perf_counter()
    from . import channel_shares

    if args.channel_shares == "time":
        cut_settings = {"revs_per_block": CUT_REVS, "hop_revs": CUT_HOP_REVS,
                        "max_order": 1.1 * max(t.order for t in tracked)}  # as analyse(): the same blocks
        res, chan = simulate(fmu, signal, 1.0 / args.sample_rate, show_progress=not args.quiet,
                             outputs=fmu_outputs(channels), alongside=(channel_shares.analyse_channels,
                                        (str(fmu), signal, [t.order for t in tracked], args.scaling,
                                         args.sensor_band, args.sample_rate, cut_settings)))
    else:
        res, chan = simulate(fmu, signal, 1.0 / args.sample_rate, show_progress=not args.quiet,
                             outputs=fmu_outputs(channels)), None
    t_sim = time.perf_counter() - t1

    t2 = time.perf_counter()
    band = analysis_band_hz(tracked, args.rpm_to, args.sample_rate, dm.cutoff_hz)
    ana = analyse(res, tracked, args.scaling, args.sample_rate, args.sensor_band, map_channel, dm, args.torque, band,
                  channels)
    modes = runup_report.mode_rows(dm, model.pair.z1, args.rpm_from, args.rpm_to)
    integrated = [m for m in modes if m["integrated"]]
    nat_int = np.array([m["frequency_hz"] for m in integrated])
    desc_int = [m["description"] for m in integrated]
    sections = order_sections(ana, nat_int, desc_int)
    mesh = next((s for s in sections if s["order"] == model.pair.z1), sections[0])
    k_mesh = [t.order for t in tracked].index(mesh["order"])
    if chan is None:  # steady-state channel shares on the run-up's steady-state grid
        chan = channel_shares.steady_channels(dm, [t.order for t in tracked], ana.steady.rpm, args.torque,
                                              args.scaling, 1.0 / args.sample_rate)
    t_ana = time.perf_counter() - t2
    written = write_result_files(out, res, args, model, nvh_files)
    summary = {
        "order": mesh["order"], "order_label": mesh["label"], "channels": mesh["channels"],
        "orders_tracked": [t.order for t in tracked], "orders": sections,
        "scaling": args.scaling, "amplitude_unit": "m/s2",
        "sensor_band_hz": [2.0, 15000.0] if args.sensor_band else None,
        "rpm_from": args.rpm_from, "rpm_to": args.rpm_to, "torque_Nm": args.torque, "duration_s": duration,
        "duration_rule": None if args.duration is not None else (
            f"harness.runup.ramp.default_duration: every resonance of order {model.pair.z1} crossed in >= 5 decay times "
            f"and within half its half-power band of block speed smear ({CUT_REVS:g}-revolution blocks)"),
        "sample_rate_hz": args.sample_rate, "fmu": str(fmu), "model_hash": model.hash,
        "processing": processing_settings(ana),
        "steady_state": {"method": "reducer_fmu.dynamics.steady_state (docs/method.md section 10): modal frequency response "
                                   "at order x speed times the order's Fourier coefficient of the excitation tables",
                         "rpm_step": STEADY_RPM_STEP, "step_size_s": 1.0 / args.sample_rate},
        "modes": modes, "natural_frequencies_hz": [m["frequency_hz"] for m in integrated],
        "validity": runup_report.validity_flags(tables, args.torque, args.rpm_from, args.rpm_to),
        # the channel shares are of the 12 seat channels (the first of ana's)
        "excitation_channels": channel_shares.summary(chan, [r for r in mesh["channels"] if r["channel"] in CHANNELS],
                                                      k_mesh, res, None if ana.steady is None
                                                      else ana.steady.amplitude[:, :, :len(CHANNELS)]),
        "fmu_build_seconds": t_build, "simulation_seconds": t_sim, "analysis_seconds": t_ana,
    }
    files = runup_report.write_plots(out, ana, summary, db_range, shared_y=args.cut_scale == "shared")
    files.append((channel_shares.plot_cumulative_cuts(out / f"channel_cuts_{mesh['order']:g}.png", chan, mesh["order"],
                                                      k_mesh, [runup_report.channel_label(c) for c in CHANNELS],
                                                      args.scaling),
                  f"order {mesh['order']:g} by excitation channel"))
    written.append(channel_shares.save(out / "channel_cuts.npz", chan, [t.order for t in tracked]))
    if not args.no_uff:
        written += runup_report.write_uff(out, ana, model, nvh_files)
    summary["files"] = {p.name: p.stat().st_size for p in [*written, *(f for f, _ in files)]}
    report = runup_report.write_report(out, model, summary, files, fmu)
    summary["files"][report.name] = report.stat().st_size
    (out / "resonances.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(format_resonance_table(mesh["channels"], mesh["order"], args.scaling, mesh["label"]))
    print(runup_report.steady_state_line(sections, model.pair.z1))
    if chan["flagged"].any():
        print(f"  WARNING: {int(chan['flagged'].sum())} of {len(chan['flagged'])} order-tracking blocks are outside "
              f"the linear model's validity (shaded in the channel plot): {chan['flag_messages'][0]}")
    for p in [*written, out / "resonances.json", *(f for f, _ in files), report]:
        print(f"  wrote {p} ({p.stat().st_size / 1e6:.2f} MB)")
    print(f"  FMU build {t_build:.1f} s, simulation {t_sim:.1f} s, analysis {t_ana:.1f} s, "
          f"total {time.perf_counter() - t0:.1f} s")
    return 0


def write_result_files(out: Path, res, args, model, nvh_files) -> list[Path]:
    """runup.npz (always), runup.csv (--csv) and runup.mf4 (--mdf): the time channels."""
    names = res.dtype.names
    # time and speed in double precision (the shaft angle integrates the speed); the
    # responses in float32 (7 significant digits, below any measurement's resolution)
    arrays = {n: (res[n] if n in ("time", "motor_speed") else res[n].astype(np.float32)) for n in names}
    np.savez_compressed(out / "runup.npz", **arrays, units=np.str_(json.dumps({n: unit_of(n) for n in names})))
    files = [out / "runup.npz"]
    if args.csv:
        import fmpy.util

        fmpy.util.write_csv(out / "runup.csv", res)
        files.append(out / "runup.csv")
    if args.mdf:
        chans = {n: (res[n], unit_of(n).replace("m/s2", "m/s^2"), n) for n in names if n != "time"}
        files.append(nvh_files.write_mdf(out / "runup.mf4", res["time"], chans,
                                         comment=f"reducer-fmu run-up {args.rpm_from:g} -> {args.rpm_to:g} rpm at "
                                                 f"{args.torque:g} N.m, model {model.meta.name} ({model.hash})"))
    return files


def modal_table(model):
    """Natural frequencies (Hz), descriptions and modal damping ratios of the model's structure."""
    from reducer_fmu.dynamics.forced_response import modal_damping_ratios
    from reducer_fmu.structure.assembly import build_structure
    from reducer_fmu.structure.modal import modal_analysis

    st = build_structure(model)
    res = modal_analysis(st)
    return res.frequencies_hz, res.descriptions, modal_damping_ratios(st, res)
