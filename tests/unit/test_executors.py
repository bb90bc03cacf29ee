"""odinc/integrate/executors.py: where independent jobs run, and the shooting fit's
``--workers`` / ``--executor`` (issue #23, item 3): the same results, bit for bit, from every
pool, because the fit's batches are made before they are sent (the pool only says where they
are flown)."""

from __future__ import annotations

import os
import pickle

import pytest
from conftest import ROOT
from conftest import OdincRunner as CliRunner

from odinc.cli.app import app
from odinc.compiler.pipeline import compile_mission
from odinc.errors import EnvironmentFailure, WorkerError
from odinc.integrate.executors import IN_PROCESS, JobPool, run_jobs
from odinc.mission.load import load_mission

#: Several legs, tracked ones among them; a fit of under a second.
MISSION = ROOT / "missions" / "bulb" / "strategy3-concatenated.yaml"


def _square(x: int) -> int:
    return x * x


def _pid(_: int) -> int:
    return os.getpid()


def _die(_: int) -> int:
    os._exit(3)


def _niceness(_: int) -> int:
    return os.nice(0)


def test_a_pool_maps_in_the_order_of_the_jobs():
    assert IN_PROCESS.map(_square, range(5)) == [0, 1, 4, 9, 16]
    with JobPool(2) as pool:
        assert pool.map(_square, range(40)) == [x * x for x in range(40)]
        assert os.getpid() not in pool.map(_pid, range(4))  # the jobs did leave this process
        assert pool.map(_square, [7]) == [49]  # one job: no process needed


@pytest.mark.skipif(not hasattr(os, "nice"), reason="os.nice is POSIX")
def test_the_workers_yield_to_the_command_process():
    """The workers run WORKER_NICENESS below this process (or at the lowest priority there
    is, 19): the fit's solves in order, its critical path, stay in this process."""
    from odinc.integrate.executors import WORKER_NICENESS

    here = os.nice(0)
    with JobPool(2) as pool:
        assert set(pool.map(_niceness, range(4))) == {min(19, here + WORKER_NICENESS)}


def _held(seconds: float) -> int:
    import time

    time.sleep(seconds)
    return os.getpid()


def _fails(_: int) -> int:
    raise RuntimeError("no flight")


def _handed(*futures) -> None:
    """Wait until the pool's feeder has handed the jobs to its workers (else result()
    may compute them here)."""
    import time

    deadline = time.monotonic() + 10.0
    while not all(f.future is not None for f in futures) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert all(f.future is not None for f in futures)


def test_submitted_jobs_go_to_a_free_worker_and_one_none_took_is_computed_here():
    """The workers take the submitted jobs in order, one each at a time: with both asleep for
    0.3 s, the third and fourth are still waiting when their results are asked for, so
    they are computed in this process, not queued behind the sleepers (which this process
    would wait for; a third job in the workers' hands would come back from one of them).
    A job computed here that raises raises at every result, like a worker's."""
    with JobPool(2) as pool:
        sleepers = [pool.submit(_held, 0.3) for _ in range(2)]
        _handed(*sleepers)
        third, fourth = pool.submit(_held, 0.0), pool.submit(_fails, 0)
        assert pool.result(third) == os.getpid()
        for _ in range(2):
            with pytest.raises(RuntimeError, match="no flight"):
                pool.result(fourth)
        assert fourth.done()
        assert os.getpid() not in {pool.result(f) for f in sleepers}
        assert pool.result(pool.submit(_square, 6)) == 36


def test_a_submitted_job_that_cannot_go_out_fails_at_once_and_nothing_waits_for_ever(monkeypatch):
    """A job that does not pickle is refused at submit (whether or not a worker would have
    taken it); one the processes cannot take (a fork that fails) raises that error at its
    result instead of leaving the feeder dead and the caller waiting; a killed worker is
    the environment's failure; the jobs still waiting when the pool closes are
    cancelled."""
    from concurrent.futures import CancelledError

    with JobPool(2) as pool, pytest.raises(WorkerError, match="picklable"):
        pool.submit(_square, lambda: 1)
    with JobPool(2) as pool:
        executor = pool._processes()

        def no_fork(*args, **kwargs):
            raise OSError(12, "Cannot allocate memory")
        monkeypatch.setattr(executor, "submit", no_fork)
        job = pool.submit(_square, 3)
        _handed(job)  # and failed
        with pytest.raises(OSError, match="Cannot allocate memory"):
            pool.result(job)
        monkeypatch.undo()
        assert pool.result(pool.submit(_square, 4)) == 16  # the feeder goes on
    with JobPool(2) as pool, pytest.raises(EnvironmentFailure, match="worker process died"):
        dies = pool.submit(_die, 0)
        _handed(dies)
        pool.result(dies)
    pool = JobPool(2)
    sleepers = [pool.submit(_held, 0.2) for _ in range(2)]
    late = pool.submit(_square, 5)
    _handed(*sleepers)
    pool.close()
    with pytest.raises(CancelledError):
        pool.result(late)


def test_a_job_that_does_not_pickle_and_a_dead_worker_are_named():
    with JobPool(2) as pool, pytest.raises(WorkerError, match="picklable"):
        pool.map(_square, [lambda: 1, lambda: 2])
    with JobPool(2) as pool, pytest.raises(EnvironmentFailure, match="worker process died"):
        pool.map(_die, range(4))
    # run_jobs (the Monte Carlo's chunks) alike: BrokenProcessPool is a RuntimeError, which
    # the Monte Carlo read as a flight that could not be integrated (exit 1, not 4).
    with pytest.raises(EnvironmentFailure, match="worker process died"):
        list(run_jobs(_die, list(range(4)), workers=2))


@pytest.mark.parametrize("raised, code", [
    (ImportError("libscipy_openblas.so: failed to map segment from shared object"), 4),
    (OSError(28, "No space left on device"), 4),
])
def test_a_monte_carlo_whose_environment_fails_is_exit_4_not_a_dask_error(monkeypatch, raised,
                                                                          code):
    """Under ``ulimit -v`` a library loaded by the Monte Carlo cannot be mapped (ImportError):
    that was reported as the missing Dask extra (exit 2), and any OSError as "cannot reach
    the Dask scheduler at None" (exit 2) without any --executor. Both are the environment's
    failure now (exit 4, the command's boundary naming it)."""
    from odinc.flight import montecarlo

    def failing(*args, **kwargs):
        raise raised

    monkeypatch.setattr(montecarlo, "fly_monte_carlo", failing)
    r = CliRunner().invoke(app, ["simulate", str(ROOT / "missions" / "paper" / "example1-surge.yaml"),
                                 "--monte-carlo", "2", "--seed", "1"])
    assert r.exit_code == code, (r.stdout, r.stderr)
    assert "Dask" not in r.stderr and "the environment failed" in r.stderr, r.stderr


def _fit(monkeypatch, limit_m: float | None = None, **where):
    """The fit of MISSION with small batches (many of them, so several go to each worker),
    with ``discretise.max_path_deviation_m`` at ``limit_m`` if given."""
    from odinc.compiler.shooting import flights, tracking

    monkeypatch.setattr(flights, "BATCH_RUNS", 60)
    monkeypatch.setattr(tracking, "BATCH_RUNS", 60)
    mission = load_mission(MISSION).mission
    if limit_m is not None:
        mission = mission.with_discretise(max_path_deviation_m=limit_m)
    return compile_mission(mission, **where)


def _same(a, b) -> None:
    assert pickle.dumps(a.schedule) == pickle.dumps(b.schedule)
    for name in ("plateau_change", "path_deviation_m", "position_error_m", "attitude_error_deg",
                 "iterations", "jacobians"):
        assert pickle.dumps(getattr(a.shooting, name)) == pickle.dumps(getattr(b.shooting, name)), name
    assert a.shooting.batch_runs == b.shooting.batch_runs and a.shooting.flights == b.shooting.flights


def test_the_fit_in_two_worker_processes_is_bit_identical(monkeypatch):
    """With jobs of at most 60 Jacobian columns, the fit sends many jobs to the pool (more
    than the legs), so that several go to each worker; the outputs are the same bits."""
    jobs = []
    submit, map_ = JobPool.submit, JobPool.map

    def counted_submit(self, fn, job):
        jobs.append(fn)
        return submit(self, fn, job)

    def counted_map(self, fn, many):
        many = list(many)
        jobs.extend([fn] * len(many))
        return map_(self, fn, many)

    monkeypatch.setattr(JobPool, "submit", counted_submit)
    monkeypatch.setattr(JobPool, "map", counted_map)
    one = _fit(monkeypatch, workers=1)
    assert one.shooting is not None and len(jobs) > 2 * len(one.plan.legs)
    monkeypatch.setattr(JobPool, "submit", submit)
    monkeypatch.setattr(JobPool, "map", map_)
    _same(one, _fit(monkeypatch, workers=2))


def test_the_repair_pass_in_two_worker_processes_is_bit_identical(monkeypatch):
    """With the limit at 4 mm, two of MISSION's legs (5.4 and 6.6 mm) are over it: the repair
    pass tracks them again (more batch runs than the fit within the 5 cm default, and a
    lower largest deviation), its batches in the pool, and the result is the same bits."""
    one = _fit(monkeypatch, limit_m=0.004)
    unrepaired = _fit(monkeypatch)
    assert one.shooting.batch_runs > unrepaired.shooting.batch_runs
    assert one.shooting.path_deviation_m.max() < unrepaired.shooting.path_deviation_m.max()
    _same(one, _fit(monkeypatch, limit_m=0.004, workers=2))


def test_the_fit_on_a_dask_cluster_is_bit_identical(monkeypatch):
    distributed = pytest.importorskip("distributed")
    one = _fit(monkeypatch)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=":0", protocol="tcp://",
                                  host="127.0.0.1") as cluster:
        _same(one, _fit(monkeypatch, dask_address=cluster.scheduler_address))


def test_a_dask_scheduler_with_no_workers_is_refused_not_waited_on(monkeypatch):
    """A scheduler with no workers takes the jobs and never runs them: the command hung.
    It is refused once none has come in DASK_WORKER_WAIT_S (here 0.5 s), as one that cannot
    be reached (exit 4 on the command line)."""
    distributed = pytest.importorskip("distributed")
    from odinc.integrate import executors

    monkeypatch.setattr(executors, "DASK_WORKER_WAIT_S", 0.5)
    cluster = distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=":0",
                                       protocol="tcp://", host="127.0.0.1")
    with cluster, JobPool(2, cluster.scheduler_address) as pool, pytest.raises(
            OSError, match="it has no workers"):
        pool.map(_square, [1, 2, 3])


def test_a_peer_that_never_answers_is_given_up_not_waited_on(monkeypatch):
    """A port that accepts and never answers (a silent service, or an HTTP server such as
    Dask's dashboard) kept distributed's Client waiting for ever, whatever its timeout:
    the connection is given up after DASK_CONNECT_WAIT_S (here 1 s), an OSError as for a
    scheduler that cannot be reached (exit 4 on the command line: the cluster is the
    environment)."""
    pytest.importorskip("distributed")
    import socket
    import time

    from odinc.integrate import executors

    monkeypatch.setattr(executors, "DASK_CONNECT_WAIT_S", 1.0)
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)  # the kernel accepts the connections; nobody ever answers
    try:
        address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
        start = time.monotonic()
        with JobPool(2, address) as pool, pytest.raises(OSError, match="no answer"):
            pool.map(_square, [1, 2, 3])
        assert time.monotonic() - start < 20
    finally:
        server.close()


def test_a_peer_that_answers_garbage_is_one_line_of_exit_4_and_no_wait_at_exit(tmp_path):
    """A peer whose reply is no Dask scheduler's (an HTTP answer, then bytes that read as a
    huge frame length) is exit 4 in one line (a well-formed address whose cluster fails is
    the environment's failure, not bad input: two attacks expected 4; it was 2). distributed's half-made Client, collected at
    exit, used to wait 60 s on a loop that never connected and then print "Exception
    ignored in: Client.__del__" with a traceback after that line: the command (its own
    process, so that the exit is what is checked) must end within the bound and print the
    one line only."""
    pytest.importorskip("distributed")
    import socket
    import subprocess
    import sys
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held: list = []

    def answer() -> None:
        while True:
            try:
                conn, _ = server.accept()
            except OSError:  # closed: the test is over
                return
            conn.sendall(b"HTTP/1.1 200 OK\r\n\r\n" + b"\xff" * 1000)
            held.append(conn)

    threading.Thread(target=answer, daemon=True).start()
    try:
        address = f"dask://127.0.0.1:{server.getsockname()[1]}"
        done = subprocess.run(
            [sys.executable, "-m", "odinc", "check", str(MISSION), "--method", "shooting",
             "--executor", address], check=False, capture_output=True, text=True, timeout=45,
            cwd=tmp_path)
    finally:
        server.close()
        for conn in held:
            conn.close()
    assert done.returncode == 4, done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr, done.stderr
    assert done.stderr.startswith("odinc: --executor: cannot reach the Dask scheduler at tcp://")
    assert "not a Dask scheduler's" in " ".join(done.stderr.split()), done.stderr


#: A parallel leg whose states have no closed form (an earth-frame move beside a yaw): its
#: plan holds the integrated kinematics, which the jobs carry to the workers.
PARALLEL = """odinc: 1
name: beside
vehicle: odin
legs:
  - kind: parallel
    legs:
      - {kind: translate, delta_m: [1, 0, 0], frame: earth, duration_s: 10}
      - {kind: rotate, axis: yaw, angle_deg: 10, duration_s: 10}
"""


@pytest.mark.parametrize("source", ["strategy3", "parallel"])
def test_compile_with_workers_writes_the_same_bytes(source, tmp_path):
    runner = CliRunner()
    path = MISSION
    if source == "parallel":
        path = tmp_path / "beside.yaml"
        path.write_text(PARALLEL, encoding="utf-8")
    for n in ("1", "2"):
        r = runner.invoke(app, ["compile", str(path), "-o", str(tmp_path / n), "--workers", n])
        assert r.exit_code == 0, r.output
    names = sorted(p.name for p in (tmp_path / "1").iterdir())
    assert len(names) == 5 and names == sorted(p.name for p in (tmp_path / "2").iterdir())
    for name in names:
        assert (tmp_path / "1" / name).read_bytes() == (tmp_path / "2" / name).read_bytes(), name


@pytest.mark.parametrize("command", ["compile", "table", "check", "plan", "simulate"])
def test_bad_workers_and_executor_are_exit_2_before_any_work(command, tmp_path):
    runner = CliRunner()
    extra = ["-o", str(tmp_path / "out")] if command == "compile" else []
    for option, value, message in (("--workers", "0", "--workers: expected a number of processes"),
                                   ("--workers", "65", "in [1, 64]"),
                                   ("--executor", "tcp://h:1", "dask://HOST:PORT")):
        r = runner.invoke(app, [command, str(MISSION), option, value, *extra])
        assert r.exit_code == 2 and message in r.output, r.output
    assert not (tmp_path / "out").exists()


def _sleep_then_square(x):
    import time

    time.sleep(0.5)
    return x * x


def test_a_dask_cluster_that_loses_its_workers_is_given_up_not_waited_on(monkeypatch):
    """The only worker of a cluster retired while a job is out: the scheduler keeps the job
    for a worker that never comes, and the command waited for ever (found by an attack:
    a worker killed mid-fit). Without a worker for DASK_WORKER_WAIT_S (here 1 s, polled every
    0.1 s) the environment failed: EnvironmentFailure, exit 4 on the command line."""
    distributed = pytest.importorskip("distributed")
    import time

    from odinc.integrate import executors

    monkeypatch.setattr(executors, "DASK_WORKER_WAIT_S", 1.0)
    monkeypatch.setattr(executors, "DASK_POLL_S", 0.1)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=":0", protocol="tcp://",
                                  host="127.0.0.1") as cluster, \
            JobPool(2, cluster.scheduler_address) as pool:
        assert pool.map(_square, [1, 2]) == [1, 4]  # connected, one worker
        future = pool.submit(_sleep_then_square, 3)
        cluster.scale(0)
        started = time.monotonic()
        with pytest.raises(EnvironmentFailure, match="lost its workers"):
            _within(30.0, lambda: pool.result(future))
        assert time.monotonic() - started < 30


def _within(seconds: float, call):
    """``call()``'s result or exception, or a failure after ``seconds``: a test of a wait
    that must end fails rather than hangs the suite when it does not."""
    import threading

    box: dict = {}

    def run() -> None:
        try:
            box["result"] = call()
        except BaseException as exc:  # noqa: BLE001 -- raised again below
            box["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"still waiting after {seconds:g} s"
    if "error" in box:
        raise box["error"]
    return box["result"]


def _times_out(x: int) -> int:
    raise TimeoutError(f"the job's own timeout ({x})")


def test_a_dask_jobs_own_timeout_error_is_raised_not_taken_for_the_poll():
    """A job that raises TimeoutError (a socket's timeout, say) was taken for the poll's own
    timeout, and the wait went on for ever while the cluster had workers (found by a
    review): it is the job's exception, raised as it is."""
    distributed = pytest.importorskip("distributed")

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=":0", protocol="tcp://",
                                  host="127.0.0.1") as cluster, \
            JobPool(2, cluster.scheduler_address) as pool:
        future = pool.submit(_times_out, 7)
        with pytest.raises(TimeoutError, match=r"the job's own timeout \(7\)"):
            _within(20.0, lambda: pool.result(future))


def test_a_lost_dask_scheduler_is_an_environment_failure():
    """The scheduler killed while a job is out (found by a review: an internal error, exit
    3, after distributed's 30 lines of traceback): the jobs it held are gone with it, so the
    environment failed (EnvironmentFailure, exit 4), at once. (The command line silences
    distributed's own log lines: tests/unit/test_cli_options.py.)"""
    distributed = pytest.importorskip("distributed")
    import dask

    # The cluster's worker tries to reach its lost scheduler again for distributed's
    # connection timeout (30 s) before the cluster closes: 1 s here.
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}), \
            distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                     dashboard_address=":0", protocol="tcp://",
                                     host="127.0.0.1") as cluster, \
            JobPool(2, cluster.scheduler_address) as pool:
        assert pool.map(_square, [1, 2]) == [1, 4]
        future = pool.submit(_sleep_then_square, 3)
        cluster.sync(cluster.scheduler.close)
        with pytest.raises(EnvironmentFailure, match="connection to the Dask scheduler"):
            _within(20.0, lambda: pool.result(future))


@pytest.mark.parametrize("workers", [0, -1, 1.5, "2", True, 0.9])
def test_no_workers_is_refused_as_the_monte_carlo_refuses_it(workers):
    """``compile_mission(workers=0)`` ran in this process as if 1 were asked, while
    ``fly_monte_carlo(workers=0)`` raised (found by an attack); then an Eq. 18 mission
    still took 0 and a shooting one was refused only when its pool was made, after the
    replanning and the ``auto`` durations, and 1.5, "2" and True were a pool's workers
    (found by a review). Every one of them, the pool, compile_mission (before any work,
    whatever the method) and the Monte Carlo, refuses what is not a whole number ≥ 1
    (ValueError; the command line refuses it first, exit 2)."""
    from conftest import mission

    from odinc.compiler.pipeline import compile_mission
    from odinc.flight.montecarlo import fly_monte_carlo

    legs = [{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 10}]
    message = r"workers: expected a whole number of processes ≥ 1, got "
    with pytest.raises(ValueError, match=message):
        JobPool(workers)
    for method in ("impulse", "shooting"):
        with pytest.raises(ValueError, match=message):
            compile_mission(mission(legs, discretise={"method": method}), workers=workers)
    compiled = compile_mission(mission(legs), coverage=False, allocate=False)
    with pytest.raises(ValueError, match=message):
        fly_monte_carlo(compiled, runs=2, seed=1, workers=workers)
