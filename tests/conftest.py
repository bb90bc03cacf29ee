"""Shared test helpers: physical units for tolerances and mission builders."""

from __future__ import annotations

import functools
import gc
import os
import sys
from pathlib import Path

import pytest


def _numpy_with_one_blas_thread() -> None:
    """Import numpy for this process with one OpenBLAS thread (unless OPENBLAS_NUM_THREADS is
    set already), then give the environment back as it was, so that the subprocesses the
    tests start see the user's environment (odinc chooses its own thread count under
    ``ulimit -v``, and tests/system/test_reliability.py tests that).

    The suite's matrices are small: on a 2-core machine shared with other work, OpenBLAS's
    threads spin waiting for each other, and the full survey's shooting fit took about 3
    times the CPU (and wall) time it takes on one thread. One thread is also what the odinc
    command asks for (odinc/cli/__init__.py), so the in-process tests compute the command's
    figures to the last digit."""
    if "numpy" in sys.modules or "OPENBLAS_NUM_THREADS" in os.environ:
        return
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    try:
        import numpy  # noqa: F401 -- OpenBLAS reads the variable when it is loaded
    finally:
        del os.environ["OPENBLAS_NUM_THREADS"]


_numpy_with_one_blas_thread()

import numpy as np

from odinc.mission.load import load_mission  # after numpy, imported above
from odinc.mission.schema import Mission

# Physical units for tolerances (SI inside odinc).
M = 1.0
MM = 1e-3
NEWTON = 1.0
SECOND = 1.0
DEG = 1.0  # tolerances on angles are written in degrees and compared in degrees

ROOT = Path(__file__).resolve().parent.parent

#: Values where text formats go wrong: signed zeros, ties, tiny, large, 9-digit rounding
#: (test_numtext.py, test_tables.py, test_json_output.py).
AWKWARD = np.array([0.0, -0.0, 1e-300, -1e-7, 2.5e-5, 0.1 + 0.2, 1 / 3, -2 / 3, 123456.789012345,
                    9.99999999951, 1e9 + 0.5, 1e17, -0.0000005, 5e-7, 2.0, -40.0, 0.5,
                    1.0000000005])
PAPER = ROOT / "missions" / "paper"


#: A 10 s surge of ODIN with thrusters failed, for the command line's tests of failed
#: thrusters: ``FAILED_SURGE.format(failed="H1", extra="")``.
FAILED_SURGE = ("odinc: 1\nvehicle: odin\nthrusters: {{preset: odin8, failed: [{failed}]}}\n{extra}"
                "discretise: {{method: impulse}}\n"
                "legs:\n  - {{kind: translate, name: surge, delta_m: [1, 0, 0], duration_s: 10}}\n")


def invoke_app(args):
    """``odinc ARGS`` through the Typer app, in this process: no exception escapes but
    SystemExit, and no traceback is printed."""
    from typer.testing import CliRunner

    from odinc.cli.app import app

    result = CliRunner().invoke(app, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output
    return result


@functools.cache
def _leg_adapter():
    from pydantic import TypeAdapter

    from odinc.mission.legs import Leg

    return TypeAdapter(Leg)


def leg_errors(data) -> list[dict]:
    """pydantic's errors (without URLs) of one leg's data, which must be invalid."""
    from pydantic import ValidationError

    with pytest.raises(ValidationError) as info:
        _leg_adapter().validate_python(data)
    return info.value.errors(include_url=False)


def mission(legs, **top) -> Mission:
    """A validated Mission from plain data, ODIN by default.

    The schedule is the Eq. 18 one (``discretise.method: impulse``) unless ``discretise``
    says otherwise: most tests check that stage's numbers; the shooting tests ask for
    ``shooting`` (the file format's default) themselves.
    """
    data = {"odinc": 1, "vehicle": "odin", "legs": legs}
    data.update(top)
    data["discretise"] = {"method": "impulse", **data.get("discretise", {})}
    return Mission.model_validate(data)


#: A twist and then a sway-and-surge from 3 m down, fitted with plateaus of 4 s at most: the
#: tracking pass moves both legs' values (their path deviations fall from 24 and 17 mm to
#: 13 and 11 mm). Small enough for the tests of the fit's order and tracking rules.
TWO_LEGS = [{"kind": "twist", "linear_m": [1.8, -0.2, 0.9], "angular_deg": [0, 0, -60],
             "duration_s": 12},
            {"kind": "translate", "delta_m": [1, 0.5, 0], "duration_s": 8}]


@functools.cache
def two_legs_compiled():
    """:data:`TWO_LEGS` compiled with its Eq. 18 schedule (no coverage, no allocation), once
    per session: what refine_schedule starts from."""
    from odinc.compiler.pipeline import compile_mission

    return compile_mission(mission(TWO_LEGS, start={"position_m": [0, 0, 3]}), coverage=False,
                           allocate=False)


@functools.cache
def _compiled_file(path: str, method: str):
    from odinc.compiler.pipeline import compile_mission

    found = lane_fit(("compiled", path, method))
    if found is not None:
        return found
    return compile_mission(load_mission(ROOT / path).mission.with_discretise(method=method))


def compiled_shipped(path, method: str | None = None):
    """A shipped mission (a path under the repository root) compiled with coverage, as its
    file says or with ``method`` (``--method``); cached for the whole session, since the
    full survey's shooting fit takes a while and several test modules fly it."""
    rel = str(Path(path).resolve().relative_to(ROOT))
    return _compiled_file(rel, method or load_mission(ROOT / rel).mission.discretise.method)


@pytest.fixture
def paper():
    """Load a paper mission by stem: ``paper("example1-surge")``."""

    def load(stem: str):
        return load_mission(PAPER / f"{stem}.yaml")

    return load


#: Plans that the oracle tests fly with their continuous control (and the simulator tests
#: reuse): every leg kind, parallel and sequence members, body and earth frames.
LEGS = {
    "translate-body": [{"kind": "translate", "delta_m": [2, -1, 0.5], "duration_s": 20}],
    "translate-earth-pitched": [{"kind": "translate", "delta_m": [-3, 1, 0.5], "frame": "earth",
                                 "duration_s": 20}],
    "rotate-pitch": [{"kind": "rotate", "axis": "pitch", "angle_deg": 30, "duration_s": 10}],
    "rotate-axis-quintic": [{"kind": "rotate", "axis": [1, 1, 0.5], "angle_deg": -60,
                             "duration_s": 12, "profile": "quintic"}],
    "twist-screw": [{"kind": "twist", "linear_m": [3, 0, 0.5], "angular_deg": [0, 0, 90],
                     "duration_s": 25}],
    "hold": [{"kind": "hold", "duration_s": 8}],
    "parallel-translations": [{"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [0, 0, 2.5], "duration_s": 5.3},
        {"kind": "sequence", "legs": [
            {"kind": "translate", "delta_m": [-0.5, 0, 0], "duration_s": 2.65},
            {"kind": "translate", "delta_m": [0.5, 0, 0], "duration_s": 2.65}]}]}],
    "parallel-yaw-and-earth-line": [{"kind": "parallel", "legs": [
        {"kind": "rotate", "axis": "yaw", "angle_deg": 90, "duration_s": 15},
        {"kind": "translate", "delta_m": [2, 1, 0], "frame": "earth", "duration_s": 20}]}],
    "parallel-roll-and-surge": [{"kind": "parallel", "legs": [
        {"kind": "rotate", "axis": "roll", "angle_deg": 25, "duration_s": 8, "profile": "quintic"},
        {"kind": "translate", "delta_m": [1.5, 0, 0], "duration_s": 12}]}],
    "sequence-mixed": [{"kind": "sequence", "legs": [
        {"kind": "rotate", "axis": "yaw", "angle_deg": 45, "duration_s": 6},
        {"kind": "hold", "duration_s": 2},
        {"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 8}]}],
}


#: Mutants per fuzz test in the default run (CI), tests/fuzz: a few hundred in all.
FUZZ_EXAMPLES = 80


def independent_rhs(model):
    """The right-hand side that the independent oracle integrates with scipy's solve_ivp,
    written out here rather than taken from odinc.integrate: y = (p, q, ν) (13,), ṗ = R ν,
    q̇ = ½ q ⊗ (0, Ω), ν̇ = forward_dynamics (Eqs. 10-13), under the wrench linear from
    ``wa`` at ``a`` to ``wb`` at ``b`` (one ramp or plateau of the upload schedule)."""
    import numpy as np

    from odinc.model.dynamics import forward_dynamics
    from odinc.model.kinematics import quaternion_to_rotation

    def rhs(t, y, a, b, wa, wb):
        sigma = wa + (wb - wa) * ((t - a) / (b - a))
        q = y[3:7] / np.linalg.norm(y[3:7])
        w, x, yq, z = q
        v = y[7:]
        p, qq, r = v[3:]
        qdot = 0.5 * np.array([-x * p - yq * qq - z * r, w * p + yq * r - z * qq,
                               w * qq + z * p - x * r, w * r + x * qq - yq * p])
        rot = quaternion_to_rotation(q)
        vdot = forward_dynamics(model, rot[:, :, None], v[:, None], sigma[:, None])[:, 0]
        return np.concatenate([rot @ v[:3], qdot, vdot])
    return rhs


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--fuzz-examples", type=int, default=FUZZ_EXAMPLES, metavar="N",
                     help=f"mutants per fuzz test in tests/fuzz (default {FUZZ_EXAMPLES}); "
                     "benchmarks/fuzz_campaign.py runs >= 10 000 with figures")
    _add_docs_option(parser)


def pytest_sessionstart(session: pytest.Session) -> None:
    """With PYTHONDONTWRITEBYTECODE set (some CI sandboxes set it), no process writes
    odinc's bytecode, so every ``python -m odinc`` the tests start (some 300) would compile
    its hundred modules again: they are compiled once here, into ``__pycache__`` as any
    import would, and read by every later process. Without the variable Python does this
    itself on the first import."""
    if sys.flags.dont_write_bytecode:
        import compileall

        compileall.compile_dir(os.fspath(ROOT / "odinc"), quiet=1)


def _waits_for_the_lane(item: pytest.Item) -> bool:
    """Whether the test reads a result of the lane: mypy's (:func:`mypy_run`) or its own
    subprocess case's (``@pytest.mark.beside``)."""
    return ("mypy_run" in getattr(item, "fixturenames", ())
            or item.get_closest_marker("beside") is not None)


def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config,
                                  items: list[pytest.Item]) -> None:
    """The tests that read a result of the lane run last, in their collected order: the
    lane (one process at a time on the other core) has the whole run to compute them, so
    that no test waits for it and no third process competes with this one. The shooting
    fits the lane computes first are read from tests/paper on, well after they are done."""
    items[:] = ([item for item in items if not _waits_for_the_lane(item)]
                + [item for item in items if _waits_for_the_lane(item)])


def pytest_collection_finish(session: pytest.Session) -> None:
    """Move everything collection left alive (odinc, scipy, matplotlib, hypothesis, the test
    modules and their parameters: some 350 000 objects) out of the cyclic garbage
    collector's reach: otherwise every full collection during the tests walks them all
    again, and the tests that make many small objects (the YAML of the fuzz tests' mutants)
    spent about half their time there. Then the lane starts (:func:`_beside_job`, one job
    at a time) with what the collected tests ask for, in the order they read it: the full
    survey's fits (:func:`lane_fit`), mypy (:func:`mypy_run`) and, in a run without
    workers, the subprocess cases of ``beside`` (those tests run last:
    :func:`pytest_collection_modifyitems`).

    With pytest-xdist's workers (pyproject.toml's ``-n auto``, the default), every worker
    collects every test, so the lane's shared jobs (the fits, mypy) are started by one of
    them, :data:`LANE_OWNER`, into the run's shared directory (:func:`_shared_lane`), where
    the others read them; a ``beside`` case runs in the worker that runs its test, when
    it does (the other workers keep the other cores busy)."""
    gc.collect()
    gc.freeze()
    if session.config.option.collectonly:
        return
    shared = _shared_lane(session.config)
    wants_fits = any(item.get_closest_marker("shipped_fits") for item in session.items)
    wants_mypy = any("mypy_run" in getattr(item, "fixturenames", ()) for item in session.items)
    if shared is not None:
        owner, directory = shared
        if owner and wants_fits:
            _beside_job(_lane_fits, directory / "fits")
        if owner and wants_mypy:
            _beside_job(_shared_mypy_job, directory / "mypy")
        return
    if wants_fits:
        _beside_job(_lane_fits)
    if wants_mypy:
        _beside_job(_mypy_job)
    for item in session.items:
        for mark in item.iter_markers("beside"):
            _beside_job(mark.kwargs["job"])


#: The pytest-xdist worker that runs the lane's shared jobs for all workers (the first
#: worker is there in every run with workers).
LANE_OWNER = "gw0"
#: The controller's key of the run's shared directory (:func:`pytest_configure_node`).
_LANE_DIR = pytest.StashKey[str]()


def _shared_lane(config: pytest.Config) -> tuple[bool, Path] | None:
    """In a pytest-xdist worker: (whether it is :data:`LANE_OWNER`, the run's shared
    directory, which the controller made and removes when the run ends). None in a run
    without workers."""
    workerinput = getattr(config, "workerinput", None)
    if workerinput is None or "odinc_lane_dir" not in workerinput:
        return None
    return workerinput["workerid"] == LANE_OWNER, Path(workerinput["odinc_lane_dir"])


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node) -> None:
    """(pytest-xdist's controller, for each worker it starts.) The run's shared lane
    directory, made for the first worker, is given to each (:func:`_shared_lane`)."""
    stash = node.config.stash
    if _LANE_DIR not in stash:
        import tempfile

        stash[_LANE_DIR] = tempfile.mkdtemp(prefix="odinc-lane-")
    node.workerinput["odinc_lane_dir"] = stash[_LANE_DIR]


def pytest_unconfigure(config: pytest.Config) -> None:
    """(The controller, after every worker ended.) The shared lane directory is removed."""
    if _LANE_DIR in config.stash:
        import shutil

        shutil.rmtree(config.stash[_LANE_DIR], ignore_errors=True)


def _wait_for_file(target: Path, ended, what: str):
    """``target``'s bytes once a lane job (this process's or the owner's) has written it,
    or None with a warning when ``ended()`` says (a reason) that it ended without it, or
    after :data:`LANE_WAIT_S`."""
    import time
    import warnings

    deadline = time.monotonic() + LANE_WAIT_S
    while not target.exists():
        reason = ended()
        if reason is not None and not target.exists():
            warnings.warn(f"{what}: {reason}", stacklevel=3)
            return None
        if time.monotonic() > deadline:
            warnings.warn(f"{what}: nothing in {LANE_WAIT_S:g} s", stacklevel=3)
            return None
        time.sleep(0.02)
    return target.read_bytes()


#: The mypy process of :func:`_mypy_job`, once started.
_MYPY: list = []


def _mypy_job(directory: Path) -> tuple[int, str] | None:
    """``python -m mypy`` from the repository root with pyproject.toml's [tool.mypy]: (exit
    status, output), or None when mypy is not installed. A job of the lane."""
    import importlib.util
    import subprocess

    if importlib.util.find_spec("mypy") is None:
        return None
    proc = subprocess.Popen(
        [sys.executable, "-m", "mypy", "--config-file", os.fspath(ROOT / "pyproject.toml")],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    _MYPY.append(proc)
    out, _ = proc.communicate(timeout=600)
    return proc.returncode, out


def _shared_mypy_job(directory: Path) -> tuple[int, str] | None:
    """:func:`_mypy_job` for every worker: its result (or the exception that stopped it)
    also written to ``directory``/result.json, whole, for :func:`mypy_run` in the others."""
    import json

    directory.mkdir(parents=True, exist_ok=True)
    try:
        result = _mypy_job(directory)
        record = {"result": result}
    except BaseException as exc:
        record = {"error": f"{type(exc).__name__}: {exc}"}
        raise
    finally:
        part = directory / "result.part"
        part.write_text(json.dumps(record), encoding="utf-8")
        os.replace(part, directory / "result.json")
    return result


@pytest.fixture(scope="session")
def mypy_run(request: pytest.FixtureRequest) -> tuple[int, str]:
    """(exit status, output) of mypy on the package (tests/system/test_layout.py), run in the
    lane from the end of collection when a collected test asks for this fixture: its 8 s
    (20 s without a cache) go on beside the other tests rather than after them (with
    workers, in :data:`LANE_OWNER`'s lane; a worker whose owner gave nothing runs it
    itself). Skips when mypy is not installed."""
    import json

    shared = _shared_lane(request.config)
    if shared is None or shared[0]:
        result = _beside_job(_mypy_job if shared is None else _shared_mypy_job,
                             None if shared is None else shared[1] / "mypy").result()
    else:
        raw = _wait_for_file(shared[1] / "mypy" / "result.json", lambda: None,
                             f"the lane of worker {LANE_OWNER} (mypy)")
        record = {"error": "no result"} if raw is None else json.loads(raw)
        if "error" in record:  # the owner could not: this worker runs it
            result = _mypy_job(shared[1])
        else:
            result = None if record["result"] is None else tuple(record["result"])
    if result is None:
        pytest.skip("mypy is not installed")
    return result


def pytest_configure(config: pytest.Config) -> None:
    _CONFIG[:] = [config]
    config.addinivalue_line(
        "markers", "shipped_fits: the test reads the fits of tests/lane_fits.py (the full "
        "survey's), which are then computed beside the tests from the end of collection "
        "(tests/conftest.py, lane_fit)")
    config.addinivalue_line(
        "markers", "beside(job=JOB): the test's slow subprocess case, job(directory), runs beside "
        "the other tests from the end of collection (with workers: in its test's worker); the "
        "test gets its result from the fixture beside (tests/conftest.py)")


#: The jobs of ``@pytest.mark.beside(job=JOB)``: their futures by job, their directories by
#: job (and whether the lane made it), the lane (one thread).
_BESIDE: dict = {}
_BESIDE_DIRS: dict = {}
_BESIDE_LANE: list = []
#: The session's config, once configured (:func:`lane_fit` is called without one).
_CONFIG: list = []
#: The process of :func:`_lane_fits` and its directory, once started.
_FITS: list = []
#: How long :func:`lane_fit` waits for one fit at most, s (a hung process must not hang the
#: session: the fits take some 12 s of CPU, and a loaded machine five times that).
LANE_WAIT_S = 600.0
#: What :func:`_lane_fits` writes into its directory when its process has ended (exit
#: status and stderr, JSON): :func:`lane_fit` of every worker reads it.
_FITS_ENDED = "ended.json"


def _lane_fits(directory: Path) -> int:
    """The lane's first job when a collected test is marked ``shipped_fits``: the fits of
    tests/lane_fits.py (the full survey's, some 12 s of CPU) computed in a process of their
    own, on the other core, each written to ``directory`` as it is done, and then
    :data:`_FITS_ENDED`; the tests read them with :func:`lane_fit`. Its exit status."""
    import json
    import subprocess

    import odinc

    directory.mkdir(parents=True, exist_ok=True)
    ended = {"returncode": None, "stderr": ""}
    try:
        # The odinc this process imported (a clone's tree before an installed copy), and
        # numpy with the OpenBLAS threads this process has (one unless the user set it).
        here = os.path.dirname(os.path.dirname(os.path.abspath(odinc.__file__)))
        env = dict(os.environ, OPENBLAS_NUM_THREADS=os.environ.get("OPENBLAS_NUM_THREADS", "1"),
                   PYTHONPATH=os.pathsep.join([here, *filter(None, [os.environ.get("PYTHONPATH")])]))
        proc = subprocess.Popen([sys.executable, os.fspath(ROOT / "tests" / "lane_fits.py"),
                                 os.fspath(directory)], cwd=ROOT, env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        _FITS.append((proc, directory))
        _, err = proc.communicate()
        ended = {"returncode": proc.returncode, "stderr": err.decode(errors="replace")}
    except BaseException as exc:
        ended["stderr"] = f"it did not start: {type(exc).__name__}: {exc}"
        raise
    finally:
        part = directory / (_FITS_ENDED + ".part")
        part.write_text(json.dumps(ended), encoding="utf-8")
        os.replace(part, directory / _FITS_ENDED)
    return proc.returncode


def lane_fit(key: tuple):
    """The fit ``key`` of tests/lane_fits.py as its process beside the tests computed it,
    waiting for it (at most :data:`LANE_WAIT_S`); None when that process was not started (no
    collected test is marked ``shipped_fits``), ``key`` is not one of its fits, or it ended
    or hung without it (with a warning that says why; the caller then computes the fit
    itself: the same function, tests/lane_fits.py's ``compute``). With workers the process
    is :data:`LANE_OWNER`'s, and every worker reads its files.

    The tests that read the full survey's fits (test_shooting, test_tracking,
    test_thruster_chain, ...) are marked, so that its 12 s of CPU run on the other core
    while the tests before them run here (issue #23, item 6)."""
    import json
    import pickle

    from lane_fits import LANE_FITS, file_of

    if key not in LANE_FITS:
        return None
    shared = _shared_lane(_CONFIG[0]) if _CONFIG else None
    if shared is not None:
        directory = shared[1] / "fits"
    elif _lane_fits in _BESIDE:
        directory = _BESIDE_DIRS[_lane_fits][0]
    else:
        return None

    def ended() -> str | None:
        status = directory / _FITS_ENDED
        if not status.exists():
            return None
        record = json.loads(status.read_text(encoding="utf-8"))
        return (f"it exited {record['returncode']} without {key}; it is computed in the test "
                f"process:\n{record['stderr']}")

    raw = _wait_for_file(file_of(directory, key), ended, "tests/lane_fits.py")
    if raw is None:
        for proc, _ in _FITS:  # this process's, hung: stopped
            if proc.poll() is None:
                proc.kill()
        return None
    return pickle.loads(raw)


def _beside_job(job, directory: Path | None = None):
    """``job(directory)`` submitted to the lane (once), in ``directory`` or a new temporary
    directory.

    The lane is one thread, so the jobs run one at a time, in the order they were submitted
    (:func:`pytest_collection_finish`: the full survey's fits, mypy, then the ``beside``
    jobs in the order their tests were collected): beside pytest's process there runs one
    job at most, on the two cores the suite is timed on. A job is a subprocess case that needs a process of its own
    (a memory or CPU limit, a peak measured) and takes the better part of a second of CPU
    or more; the thread only starts it and waits."""
    if job not in _BESIDE:
        import tempfile
        from concurrent.futures import ThreadPoolExecutor

        if not _BESIDE_LANE:
            _BESIDE_LANE.append(ThreadPoolExecutor(max_workers=1, thread_name_prefix="beside"))
        made = directory is None
        if made:
            directory = Path(tempfile.mkdtemp(prefix="odinc-beside-"))
        _BESIDE_DIRS[job] = directory, made
        _BESIDE[job] = _BESIDE_LANE[0].submit(job, directory)
    return _BESIDE[job]


@pytest.fixture
def beside(request: pytest.FixtureRequest):
    """What the test's ``@pytest.mark.beside(job=JOB)`` job returned, waiting for it to end.

    Without workers the job was submitted when collection ended: its subprocess ran on the
    other core while the tests before this one ran in this process; with workers it runs
    now, in this worker's lane. A job's exception is raised here. The job writes its files
    into its own temporary directory, removed when the session ends."""
    return _beside_job(request.node.get_closest_marker("beside").kwargs["job"]).result()


def pytest_sessionfinish(session: pytest.Session) -> None:
    """A mypy run and a fits process (:func:`lane_fit`) that no test waited for (a run
    stopped early, or a selection that needed only some fits) end with the session; so do
    the lane's jobs not yet started (a running one ends within its own CPU limit: the
    interpreter waits for it), and the jobs' directories are removed. :data:`LANE_OWNER`
    first waits for its shared jobs (at most :data:`LANE_WAIT_S`): the other workers may
    still read them."""
    shared = _shared_lane(session.config)
    if shared is not None and shared[0]:
        from concurrent.futures import wait

        wait([_BESIDE[job] for job in (_lane_fits, _shared_mypy_job) if job in _BESIDE],
             timeout=LANE_WAIT_S)
    if _BESIDE_LANE:  # first: a job not yet started must not start once the fits end
        _BESIDE_LANE[0].shutdown(wait=False, cancel_futures=True)
    for proc in [*_MYPY, *(entry[0] for entry in _FITS)]:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if _BESIDE_LANE:
        import shutil

        for directory, made in _BESIDE_DIRS.values():
            if made:
                shutil.rmtree(directory, ignore_errors=True)


@pytest.fixture(scope="session")
def fuzz_examples(request: pytest.FixtureRequest) -> int:
    """``--fuzz-examples N``: how many mutants each fuzz test runs."""
    return int(request.config.getoption("--fuzz-examples"))


def unwrapped(text: str, width: int = 100) -> str:
    """Human output with the continuation lines that ``odinc.cli.text.fit`` made joined
    back with one space: what a test compares, whatever the length of the paths in it (the
    clone's, pytest's temporary directories). The widths themselves are checked by
    tests/system/test_docs.py.

    A line continues the one above when it is indented exactly four spaces deeper than the
    message's first line and its first word would not have fitted on the line above within
    ``width`` columns (fit breaks greedily): a table's indented rows are left alone.

    >>> unwrapped("a: " + "b" * 96 + "\\n    c\\n  d\\n")  == "a: " + "b" * 96 + " c\\n  d\\n"
    True
    >>> unwrapped("Time (s)  Thrust\\n       0  (0, 0)\\n")
    'Time (s)  Thrust\\n       0  (0, 0)\\n'
    """
    out: list[str] = []
    base = 0
    previous = ""
    for line in text.split("\n"):
        indent = len(line) - len(line.lstrip(" "))
        words = line.split()
        if (out and words and indent == base + 4
                and len(previous) + 1 + len(words[0]) > width):
            out[-1] += " " + line.strip()
            previous = line
            continue
        out.append(line)
        base, previous = indent, line
    return "\n".join(out)


def _add_docs_option(parser: pytest.Parser) -> None:
    parser.addoption("--docs-slow", action="store_true", default=False,
                     help="also run the documents' examples marked <!-- slow: ... --> "
                     "(tests/system/test_docs.py)")


class _LogicalResult:
    """A CliRunner result whose ``output``, ``stdout`` and ``stderr`` are :func:`unwrapped`:
    the logical lines odinc printed, one per message, as the tests compare them (each
    file's path in them is as long as the clone's or pytest's directory makes it); every
    other attribute is the result's own. The physical lines, at most 100 columns, are
    checked by tests/system/test_docs.py."""

    def __init__(self, result) -> None:
        self._result = result

    def __getattr__(self, name):
        return getattr(self._result, name)

    @property
    def output(self) -> str:
        return unwrapped(self._result.output)

    @property
    def stdout(self) -> str:
        return unwrapped(self._result.stdout)

    @property
    def stderr(self) -> str:
        return unwrapped(self._result.stderr)

    @property
    def physical(self):
        """The result as printed (the lines as fitted to 100 columns)."""
        return self._result


def _cli_runner_class():
    from typer.testing import CliRunner

    class OdincRunner(CliRunner):
        """Typer's CliRunner, its results in logical lines (:class:`_LogicalResult`)."""

        def invoke(self, *args, **kwargs):  # type: ignore[override]
            return _LogicalResult(super().invoke(*args, **kwargs))

    return OdincRunner


#: The runner of the command-line tests: ``from conftest import OdincRunner as CliRunner``.
OdincRunner = _cli_runner_class()


@pytest.fixture(autouse=True)
def _no_debug_environment(monkeypatch):
    """Every test sees odinc's contract, whatever the shell exported: ODINC_DEBUG turns the
    one-line internal error into a traceback by design, so it is removed (COLUMNS is left
    as it is: odinc's output must not depend on it, and .ci/run is run with 60 and 250)."""
    monkeypatch.delenv("ODINC_DEBUG", raising=False)
