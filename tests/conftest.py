"""Shared fixtures: the default model file, loaded model and its gear-pair geometry; the study-form
model; a coarse-mesh reducer-form model for the housing tests; and, built once per session (per
xdist worker) for the FMU test modules, the default model's excitation tables, its pythonfmu FMU,
its modal model, the compiled core and its native FMU.

Built housings and compiled libraries go to a per-run cache folder (REDUCER_FMU_CACHE), never to the user's. BLAS
runs on one thread (below), in the tests and in the hosts they start.

The expensive session objects (the default tables, ~30 CPU-s; each FMU build, ~15 CPU-s with the
tables given; the compiled core) are built once per run, not once per xdist worker: the first
worker builds them under a file lock in the run's shared temporary folder, the other loads them
(:func:`shared`). The FMUs are built through the jobs' own cache (``harness.runup.fmu_cache``)
so that tests running a job on the model file find them there (:func:`seed_fmu_cache`).
"""
import fcntl
import os
import pickle
import shutil
import tempfile
from pathlib import Path

import pytest

# One folder per test run, shared by its xdist workers (their PYTEST_XDIST_TESTRUNUID): a housing or a
# compiled library (reducer_fmu.fmu.native.binding.compile_library) one worker made, the other
# reuses; both caches write a file under a temporary name, then rename it.
_RUN = os.environ.get("PYTEST_XDIST_TESTRUNUID")
if _RUN:
    os.environ["REDUCER_FMU_CACHE"] = os.path.join(tempfile.gettempdir(), f"reducer_fmu_test_cache_{_RUN}")
    os.makedirs(os.environ["REDUCER_FMU_CACHE"], exist_ok=True)
else:
    os.environ["REDUCER_FMU_CACHE"] = tempfile.mkdtemp(prefix="reducer_fmu_test_cache_")
# One BLAS thread in the tests and the hosts they start (set before numpy loads; a value the
# caller set wins). The suite's matrices are small (180-DOF study model, reduced housings, a
# few thousand FE DOF): a second OpenBLAS thread only hands off and spin-waits, which on this
# loaded 2-core machine cost 9x the CPU (superelement round trips: 24.8 -> 2.8 CPU-s, same
# results). Tests of thread independence set their own counts.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
try:  # numpy already imported by a plugin: limit the loaded BLAS too
    from threadpoolctl import threadpool_limits as _limits

    _BLAS_LIMIT = _limits(limits=int(os.environ["OPENBLAS_NUM_THREADS"]), user_api="blas")
except Exception:  # pragma: no cover - threadpoolctl missing or a non-integer setting
    pass

# Bytecode is written in the tests and the processes they start even where the environment
# says not to (PYTHONDONTWRITEBYTECODE, set on the project's 2-core machine): else every xdist
# worker and every job, docs or FMU subprocess compiles the project's ~2.5 MB of Python again
# and pytest rewrites the 115 test modules again (collect-only of the quick tier 7.2 -> 3.4
# CPU-s per process once cached). The caches are __pycache__ folders beside the sources (git
# ignores them; the FMU builds and the bundle hash skip them). REDUCER_FMU_TEST_NO_BYTECODE=1 keeps
# the environment's choice.
if os.environ.get("PYTHONDONTWRITEBYTECODE") and not os.environ.get("REDUCER_FMU_TEST_NO_BYTECODE"):
    import sys

    del os.environ["PYTHONDONTWRITEBYTECODE"]
    sys.dont_write_bytecode = False

from reducer_fmu.excitation.geometry import pair_geometry
from reducer_fmu.model.schema import load_model

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_MODEL = ROOT / "models" / "ev_reducer.toml"
STUDY_MODEL = ROOT / "models" / "ev_reducer_study.toml"
COARSE = {"housing.solid.element_size_mm": 30.0, "housing.mode_cutoff_hz": 9000.0,
          "housing.superelement_file": ""}  # a fast housing: ~18k FE DOF, modes to 9 kHz


@pytest.fixture(scope="session")
def model():
    return load_model(DEFAULT_MODEL)


@pytest.fixture(scope="session")
def geometry(model):
    return pair_geometry(model.pair)


@pytest.fixture(scope="session")
def study_model():
    return load_model(STUDY_MODEL)


@pytest.fixture(scope="session")
def coarse_model(model):
    """The default model with a coarse housing mesh (built once per session, ~20 s)."""
    from reducer_fmu.model.schema import with_overrides

    return with_overrides(model, **COARSE)


def _run_root(tmp_path_factory):
    """The run's temporary root, which the xdist workers share (``pytest-N/``)."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def shared(tmp_path_factory, name, make, wait=True):
    """``make(folder)`` run once per test run, whatever the number of xdist workers; returns ``folder``.

    The folder sits in the run's temporary root, which the workers share (``pytest-N/``, beside
    each worker's ``popen-gwK/``); the first worker to get the lock builds, the others wait and
    reuse. ``make`` must leave complete files only (a ``.done`` mark follows it). With
    ``wait=False`` a lock another worker holds returns None at once (see :func:`fmu_cache`)."""
    root = _run_root(tmp_path_factory)
    folder = root / f"shared-{name}"
    with open(root / f"shared-{name}.lock", "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            return None
        try:
            if not (folder / ".done").exists():
                shutil.rmtree(folder, ignore_errors=True)
                folder.mkdir()
                make(folder)
                (folder / ".done").touch()
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return folder


@pytest.fixture(scope="session")
def default_tables(model, tmp_path_factory):
    """The excitation tables of the default model (as the FMU bundles them: at its static misalignment)."""
    def make(folder):
        from reducer_fmu.structure import loaded_tables

        (folder / "tables.pickle").write_bytes(pickle.dumps(loaded_tables.build_tables(model)))

    folder = shared(tmp_path_factory, "default-tables", make)
    return pickle.loads((folder / "tables.pickle").read_bytes())  # bit for bit the built arrays


@pytest.fixture(scope="session")
def housing_60mm(tmp_path_factory):
    """``(model, geometry, fe, system, material)``: the default model on a 60 mm housing mesh (33k FE
    DOF: the mesh stays finer at the seats and bolts; at 90 mm the bolt patches no longer hold every
    rigid-body motion), its full FE housing with the couplings
    (:func:`reducer_fmu.structure.solid.housing_build.coupled_housing`) and each tet's material,
    built once per run (~6 CPU-s) for the tests of the FE housing's own properties."""
    from reducer_fmu.model.schema import with_overrides
    from reducer_fmu.structure.solid import housing_solid
    from reducer_fmu.structure.solid.housing_build import coupled_housing
    from reducer_fmu.structure.solid.superelement_lookup import solid_geometry

    # the model file's, not the fixture ``model`` (which a test module may override)
    m = with_overrides(load_model(DEFAULT_MODEL), **{"housing.solid.element_size_mm": 60.0})

    def make(folder):
        h = m.housing
        meshed = []

        def mesh_housing(geometry):
            meshed.append(real(geometry))
            return meshed[-1]

        real = housing_solid.mesh_housing
        with pytest.MonkeyPatch.context() as mp:  # the build's own mesh, for its tets' materials
            mp.setattr(housing_solid, "mesh_housing", mesh_housing)
            fe, system, _, _ = coupled_housing(solid_geometry(m), h.E, h.nu, h.rho, h.seat_coupling,
                                               [(s.name, s.position, s.patch_diameter) for s in m.sensors],
                                               (h.solid.ring_E, h.solid.ring_nu, h.solid.ring_rho))
        (folder / "housing.pickle").write_bytes(pickle.dumps((fe, system, meshed[0][2])))

    fe, system, material = pickle.loads((shared(tmp_path_factory, "housing-60mm", make) / "housing.pickle").read_bytes())
    return m, solid_geometry(m), fe, system, material


def _cache_fmu(cache, kind, tables, modes):
    """``harness.runup.fmu_cache.cached_fmu`` of the default model into ``cache``, built with ``tables``
    and the structure and modes ``modes`` (:func:`default_modes`)."""
    from functools import partial

    from harness.runup.fmu_cache import cached_fmu
    from reducer_fmu.fmu import build, native_build
    from reducer_fmu.structure import loaded_tables

    given = {"tables": tables, "structure": (modes["structure"], modes["modes"])}
    with pytest.MonkeyPatch.context() as mp:  # the build the cache calls, given the session's tables
        mp.setattr(build, "build_fmu", partial(build.build_fmu, **given))
        mp.setattr(native_build, "build_native_fmu", partial(native_build.build_native_fmu, **given))
        # a native build with no python FMU beside it computes the tables itself (cached_fmu)
        mp.setattr(loaded_tables, "build_tables", lambda m: tables)
        return cached_fmu(DEFAULT_MODEL, cache_dir=cache, quiet=True, kind=kind)


def _kind_cache(request, kind, tables, wait=True):
    """The run's job FMU cache (``build/fmu-cache`` layout) holding the default model's FMU of
    ``kind`` only, built once per run (:func:`shared`), on the worker's :func:`default_modes` (asked
    for only when it builds: the worker's later modal models share them); None if another worker
    is building it and ``wait`` is false."""
    return shared(request.getfixturevalue("tmp_path_factory"), f"fmu-{kind}", lambda folder: _cache_fmu(
        folder, kind, tables, request.getfixturevalue("default_modes")), wait=wait)


@pytest.fixture(scope="session")
def python_fmu_cache(request, default_tables):
    """A job FMU cache holding the default model's pythonfmu FMU only (tests of that FMU alone need
    not wait for the native build)."""
    return _kind_cache(request, "python", default_tables)


@pytest.fixture(scope="session")
def fmu_cache(request, tmp_path_factory, default_tables):
    """A job FMU cache (``build/fmu-cache`` layout) holding the default model's FMUs of both kinds.

    Each kind is built once per run under its own lock; a worker that finds one kind's lock
    taken builds the other first instead of waiting (the two builds, ~4 and ~5 CPU-s, then run
    side by side on two workers). The folder links the two kinds' entries."""
    folders, pending = {}, ["python", "native"]
    for kind in list(pending):  # the kinds nobody is building now
        folders[kind] = _kind_cache(request, kind, default_tables, wait=False)
        if folders[kind] is not None:
            pending.remove(kind)
    for kind in pending:  # then wait for the others
        folders[kind] = _kind_cache(request, kind, default_tables)
    cache = tmp_path_factory.mktemp("fmu-cache")
    for folder in folders.values():
        for entry in folder.iterdir():
            if entry.is_dir():
                (cache / entry.name).symlink_to(entry, target_is_directory=True)
    return cache


def seed_fmu_cache(fmu_cache, cache_dir, kinds=("python", "native")):
    """Copy the session's FMUs of ``kinds`` into the job FMU cache ``cache_dir`` (entries already
    there are kept): a job run on the default model file then builds none of them."""
    from harness.runup.fmu_cache import FMU_KINDS

    assert set(kinds) <= set(FMU_KINDS)
    for entry in Path(fmu_cache).iterdir():
        kind = "native" if entry.name.endswith("-native") else "python"
        if entry.is_dir() and kind in kinds and not (Path(cache_dir) / entry.name).exists():
            shutil.copytree(entry, Path(cache_dir) / entry.name)


@pytest.fixture(scope="session")
def repo_fmu_cache(fmu_cache, tmp_path_factory):
    """The jobs' cache of the repository (``build/fmu-cache``, where in-process jobs and jobs run
    with ``cwd=ROOT`` look) seeded with the session's FMUs, under the shared lock (no two workers
    build or copy the same entry)."""
    from harness.runup.fmu_cache import CACHE_DIR

    cache = ROOT / CACHE_DIR
    cache.mkdir(parents=True, exist_ok=True)
    with open(_run_root(tmp_path_factory) / "repo-fmu-cache.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            seed_fmu_cache(fmu_cache, cache)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return cache


def without_coast_table(model):
    """``model`` without its own ``[surface.coast]`` table: the coast flank then carries the drive
    flank's errors (a coast table copies the drive's waviness when the file is parsed)."""
    import copy

    from reducer_fmu.model.schema import parse_model

    raw = copy.deepcopy(model.raw)
    raw["surface"].pop("coast", None)
    return parse_model(raw, model.source)


def aligned_flanks(model):
    """``model`` with the pinion's lead-slope correction taken off: the mesh as it is in the reducer at
    its operating torque, where the static gear tilt (reducer_fmu.structure.loaded_tables) cancels the
    correction it was sized for. Contact-level tests that build no structure take this model; on the
    default model alone the correction would act as an uncorrected misalignment."""
    from reducer_fmu.model.schema import with_overrides

    return with_overrides(model, **{"surface.pinion.modification.lead_slope_um": 0.0})


def _kind_fmu(fmu_cache, kind):
    entries = [e for e in Path(fmu_cache).iterdir() if e.is_dir() and e.name.endswith("-native") == (kind == "native")]
    assert len(entries) == 1, entries
    return next(entries[0].glob("*.fmu"))


@pytest.fixture(scope="session")
def pythonfmu_fmu(python_fmu_cache):
    """The pythonfmu FMU of the default model (tests copy or extract it, never change it)."""
    return _kind_fmu(python_fmu_cache, "python")


@pytest.fixture(scope="session")
def default_modes(model):
    """The default model's structure and its modes, built once: ``build_dynamic_model(model, tables,
    **default_modes, ...)`` computes what it would compute from ``model`` itself."""
    from reducer_fmu.dynamics.modal_model import structure_modes
    from reducer_fmu.structure.assembly import build_structure

    st = build_structure(model)
    return {"structure": st, "modes": structure_modes(st)}


@pytest.fixture(scope="session")
def default_dm(model, default_tables, default_modes):
    """The FMU's modal model of the default model (default cut-off and gain) with the linear mesh: the
    model the linear-model tests are about (the default model file runs the nonlinear mesh, issue 21)."""
    from reducer_fmu.dynamics import forced_response as dynamics

    return dynamics.build_dynamic_model(model, default_tables, mesh_model="linear", **default_modes)


# ----------------------------------------------------------------- the FMU tests (tests/test_fmu_*.py)
@pytest.fixture(scope="session")
def default_model():
    return load_model(DEFAULT_MODEL)


@pytest.fixture(scope="session")
def built(pythonfmu_fmu, default_tables):
    return {"path": pythonfmu_fmu, "tables": default_tables}


@pytest.fixture(scope="session")
def fmu_path(built):
    return built["path"]


@pytest.fixture(scope="session")
def dm(default_dm):
    """``default_dm`` under the name the FMU and native-FMU tests give it."""
    return default_dm


# ----------------------------------------------------------------- the native FMU tests (tests/test_native_*.py)
@pytest.fixture(scope="session")
def core_lib(tmp_path_factory):
    """The compiled core (the native FMU's step, reducer_fmu/fmu/native) as a shared library."""
    from reducer_fmu.fmu.native import binding as native_core

    folder = shared(tmp_path_factory, "core", lambda d: native_core.compile_library(d / native_core.LIBRARY_NAME))
    return folder / native_core.LIBRARY_NAME


@pytest.fixture(scope="session")
def fmus(tmp_path_factory, fmu_cache, pythonfmu_fmu):
    """The default model's FMUs: ``native``, ``python`` (pythonfmu) and ``numpy`` (pythonfmu without its core)."""
    import zipfile

    d = tmp_path_factory.mktemp("fmus")
    native = _kind_fmu(fmu_cache, "native")
    # the pythonfmu FMU without its compiled core: the slave's numpy path
    numpy_fmu = d / "numpy" / "EVReducer.fmu"
    numpy_fmu.parent.mkdir()
    with zipfile.ZipFile(pythonfmu_fmu) as zin, zipfile.ZipFile(numpy_fmu, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename != "resources/libevr_core.so":
                zout.writestr(item, zin.read(item.filename))
    return {"native": native, "python": pythonfmu_fmu, "numpy": numpy_fmu}


@pytest.fixture(scope="session")
def unzipped_native(fmus, tmp_path_factory):
    """The native FMU extracted to a folder (tests copy it, never change it)."""
    import zipfile

    d = tmp_path_factory.mktemp("native_unzipped")
    with zipfile.ZipFile(fmus["native"]) as z:
        z.extractall(d)
    return d


@pytest.fixture
def no_figures(monkeypatch):
    """Jobs run in this process (and the workers they fork) close their figures instead of drawing them:
    each PNG is an empty file. For tests of a job's numbers, not its figures (a short run-up's PNGs cost
    ~60 % of its CPU)."""
    import matplotlib.pyplot as plt

    import harness.cycle.plots
    import harness.orders.plots
    import harness.output.plots

    def closed(fig, path, *args, **kwargs):
        plt.close(fig)
        Path(path).write_bytes(b"")
        return Path(path)

    for module in (harness.output.plots, harness.orders.plots, harness.cycle.plots):
        monkeypatch.setattr(module, "_save", closed)
