"""Where independent jobs run (the Monte Carlo's chunks, :mod:`odinc.flight.montecarlo`; the
shooting fit's flights, :mod:`odinc.compiler.shooting`): in this process, in local worker
processes, or on an existing Dask cluster.

Every executor gives each job's result in the order of the jobs, so a caller that reduces
them in that order gets the same bits whichever executor ran them (each job is computed
alone, by the same code, from inputs that do not depend on the executor).

The Dask one needs the optional extra ``odinc[dask]`` (``dask.distributed``); it is
imported only when asked for.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from odinc.errors import EnvironmentFailure, WorkerError

#: The scheme of a Dask scheduler address: ``dask://HOST:PORT``.
DASK_SCHEME = "dask://"
#: How long a command waits for the Dask scheduler of ``--executor`` to answer, s (more than
#: distributed's own 30 s connection timeout, whose message is the more telling).
DASK_CONNECT_WAIT_S = 45.0
#: How long a command waits for the Dask scheduler of ``--executor`` to have a worker, s:
#: at the start, and whenever the cluster has lost them all while jobs are out.
DASK_WORKER_WAIT_S = 30.0
#: How often a command waiting for a Dask job asks whether the cluster still has workers, s.
DASK_POLL_S = 1.0
#: How much lower than the command's process a :class:`JobPool`'s local workers run
#: (``os.nice``). The shooting fit's solves leg by leg stay in the command's process, in
#: order, while the workers fly the tracking of the legs solved before: with as many
#: workers as cores, three processes shared two cores and the solves, the fit's critical
#: path, got two thirds of one (the full survey's first solves took 2.08 s for 1.59 s of
#: CPU). Lower, the workers take what the solves leave.
WORKER_NICENESS = 10


def parse_executor(text: str | None) -> str | None:
    """``None`` (local) or the ``tcp://HOST:PORT`` address of ``dask://HOST:PORT``.

    Raises
    ------
    ValueError
        With what is allowed, for any other text.
    """
    if text is None or text in ("", "local"):
        return None
    if not text.startswith(DASK_SCHEME):
        raise ValueError(f"expected 'local' or {DASK_SCHEME}HOST:PORT, got {text!r}")
    host, sep, port = text[len(DASK_SCHEME):].rpartition(":")
    if (not sep or not _is_host(host) or not (port.isascii() and port.isdigit())
            or not 0 < int(port) < 65536):
        raise ValueError(f"expected {DASK_SCHEME}HOST:PORT with a host name, an IPv4 address or "
                         f"[an IPv6 one] and a port in 1..65535, got {text!r}")
    return f"tcp://{host}:{port}"


def _is_host(host: str) -> bool:
    """Whether ``host`` is a DNS name (ASCII letters, digits, ``_``, ``-`` and ``.``), an IPv4
    address or a bracketed IPv6 one: what distributed can connect to, so that a slip such as
    ``dask://tcp://h:1`` is a bad option at once, not an internal error after a minute."""
    import ipaddress
    import re

    if host.startswith("[") and host.endswith("]"):
        try:
            return isinstance(ipaddress.ip_address(host[1:-1]), ipaddress.IPv6Address)
        except ValueError:
            return False
    # Underscores too (docker-compose service names resolve with them), and a final dot.
    return re.fullmatch(r"[A-Za-z0-9_](?:[A-Za-z0-9_.-]{0,252}[A-Za-z0-9_.])?", host) is not None


def run_jobs(fn: Callable[[Any], Any], jobs: Sequence[Any], *, workers: int = 1,
             dask_address: str | None = None) -> Iterator[Any]:
    """``fn(job)`` for every job, yielded in the order of ``jobs``.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled to go to another process).
    workers : int
        1: in this process, one job at a time. More: a pool of that many local processes,
        at most ``2 * workers`` jobs in flight (so memory does not grow with the jobs).
    dask_address : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler (:func:`parse_executor`): the jobs go to
        its workers, ``workers`` is then ignored.

    Raises
    ------
    WorkerError
        When a job cannot be pickled for another process.
    ImportError
        With the extra to install, when Dask is asked for and not installed.
    """
    if dask_address is None and workers <= 1:
        for job in jobs:
            yield fn(job)
        return
    if jobs:
        _check_picklable(jobs[0])
    if dask_address is not None:
        yield from _dask_jobs(fn, jobs, dask_address)
    else:
        yield from _process_jobs(fn, jobs, workers)


def _check_picklable(job: Any) -> None:
    """WorkerError, exit 2, when ``job`` cannot go to another process."""
    try:
        pickle.dumps(job)
    except Exception as exc:  # pickle raises several types; all mean the same here
        raise WorkerError(f"workers: the job must be picklable to go to another process: {exc}") from exc


def _process_jobs(fn, jobs, workers: int) -> Iterator[Any]:
    from collections import deque
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    pool = ProcessPoolExecutor(max_workers=min(workers, max(1, len(jobs))),
                               initializer=_ignore_interrupts)
    pending: deque = deque()
    try:
        for job in jobs:
            pending.append(pool.submit(fn, job))
            if len(pending) >= 2 * workers:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
    except BrokenProcessPool:  # a RuntimeError: it must not read as a failed flight
        _end_workers(pool)
        raise _died() from None
    except BaseException:  # an interrupt, a signal, an error, or the consumer closed us
        _end_workers(pool)
        raise
    pool.shutdown(wait=True)


class MissingExtraError(ImportError):
    """``--executor dask://`` without the optional extra ``odinc[dask]`` (exit 2); any other
    ImportError on the way (a library that cannot be mapped under ``ulimit -v``) is not this."""


def _client_class():
    """distributed's ``Client``, except that an instance whose constructor raised (a peer
    that is no scheduler: its reply unreadable) is not closed when it is collected:
    ``Client.__del__`` would wait 60 s on a loop that never connected and print a traceback
    ("Exception ignored in: Client.__del__") after odinc's own one-line error."""
    try:
        from distributed import Client
    except ImportError as exc:
        if exc.name not in ("distributed", "dask"):  # installed, but it could not be loaded
            raise
        raise MissingExtraError("--executor dask://: needs the optional extra: pip install "
                                "'odinc[dask]'") from exc

    class _Client(Client):
        def __del__(self) -> None:
            if getattr(self, "status", None) == "running":  # made, and not closed yet
                super().__del__()

    return _Client


def _client(address: str):
    client = _connected(_client_class(), address)
    try:
        # A scheduler with no workers takes the jobs and never runs them: a hang, not a fit.
        client.wait_for_workers(1, timeout=DASK_WORKER_WAIT_S)
    except (TimeoutError, OSError) as exc:
        client.close()
        raise OSError(f"it has no workers (none came in {DASK_WORKER_WAIT_S:g} s)") from exc
    return client


def _connected(client_class, address: str):
    """``client_class(address)``, in a thread of its own that is given up after
    :data:`DASK_CONNECT_WAIT_S`: distributed's own timeout bounds the connection, not the
    handshake, and a peer that accepts and never answers (a silent port, an HTTP server
    such as the dashboard's) kept the command waiting for ever. A peer whose reply cannot
    be read as a scheduler's (a frame length read from other bytes, a MemoryError) is no
    Dask scheduler either: OSError, exit 2, like an unreachable one."""
    import threading

    box: dict = {}

    def connect() -> None:
        try:
            box["client"] = client_class(address, set_as_default=False)
        except MemoryError:
            box["error"] = OSError("its reply is not a Dask scheduler's")
        except BaseException as exc:  # noqa: BLE001 -- raised again in the caller's thread
            box["error"] = exc

    thread = threading.Thread(target=connect, name="odinc-dask-connect", daemon=True)
    thread.start()
    thread.join(DASK_CONNECT_WAIT_S)
    if thread.is_alive():  # abandoned: a daemon thread does not keep the process alive
        raise OSError(f"no answer from a Dask scheduler in {DASK_CONNECT_WAIT_S:g} s")
    if "error" in box:
        raise box["error"]
    return box["client"]


def _dask_jobs(fn, jobs, address: str) -> Iterator[Any]:
    from collections import deque

    with _client(address) as client:
        window = max(2, 2 * sum(client.nthreads().values()))
        pending: deque = deque()
        for job in jobs:
            pending.append(client.submit(fn, job, pure=False))
            if len(pending) >= window:
                yield _dask_result(client, pending.popleft())
        while pending:
            yield _dask_result(client, pending.popleft())


_LOST_SCHEDULER = ("odinc: the environment failed: the connection to the Dask scheduler was "
                   "lost with jobs out")


def _dask_result(client: Any, future: Any) -> Any:
    """A Dask job's result, waited for while the cluster has workers: a cluster that lost
    them all (killed, out of memory) keeps the job and never runs it, and the command
    waited for ever (found by an attack). Without a worker for :data:`DASK_WORKER_WAIT_S`,
    when the job killed the workers that took it (distributed's ``KilledWorker``), or when
    the scheduler is lost (the job cancelled, the connection closed: it was an internal
    error with distributed's traceback, found by a review), the environment failed (exit 4).
    An exception of the job's own (one that is a ``TimeoutError`` too) is raised as it is."""
    import asyncio
    from concurrent.futures import CancelledError

    from distributed import KilledWorker

    alone_s = 0.0
    while True:
        try:
            return future.result(timeout=DASK_POLL_S)
        except KilledWorker:
            raise EnvironmentFailure("odinc: the environment failed: the Dask workers that "
                                     "took a job died (killed, or out of memory)") from None
        except (TimeoutError, asyncio.TimeoutError, CancelledError, OSError):
            if future.status in ("error", "finished"):  # done: the job's exception raised
                return future.result()
            if future.status == "cancelled" or client.status != "running":
                raise EnvironmentFailure(_LOST_SCHEDULER) from None
        try:
            workers = client.nthreads()
        except (OSError, CancelledError, TimeoutError, asyncio.TimeoutError):
            raise EnvironmentFailure(_LOST_SCHEDULER) from None
        if workers:
            alone_s = 0.0
            continue
        alone_s += DASK_POLL_S
        if alone_s >= DASK_WORKER_WAIT_S:
            raise EnvironmentFailure(
                "odinc: the environment failed: the Dask cluster lost its workers (none "
                f"for {DASK_WORKER_WAIT_S:g} s) with jobs out") from None


def checked_workers(workers: Any) -> int:
    """``workers`` as a number of processes, or ValueError: a whole number ≥ 1 (not a bool,
    a fraction or a string), for every computation that takes one (the pool, the fit's
    ``compile_mission``, the Monte Carlo; the command line refuses it first, exit 2)."""
    import numbers

    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
        raise ValueError(f"workers: expected a whole number of processes ≥ 1, got {workers!r}")
    return int(workers)


class JobPool:
    """A place for the independent jobs of one computation, kept open while it runs (its
    worker processes or its Dask client are started once, on the first :meth:`map` that
    has two jobs or more). A context manager: leaving it shuts the processes down.

    ``map(fn, jobs)`` gives ``[fn(job) for job in jobs]``, in the order of the jobs, whoever
    computed them: a caller whose jobs do not depend on the pool gets the same bits from
    every pool (the shooting fit's ``--workers N`` and ``--executor``).

    Parameters
    ----------
    workers : int
        1: every job in this process. More: that many local worker processes, at
        :data:`WORKER_NICENESS` below this process's priority.
    dask_address : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler (:func:`parse_executor`); ``workers`` is
        then ignored.
    """

    def __init__(self, workers: int = 1, dask_address: str | None = None) -> None:
        self.workers, self.dask_address = checked_workers(workers), dask_address
        self._pool: Any = None
        self._client: Any = None
        self._queue: _Queue | None = None
        self._checked: set = set()

    @property
    def parallel(self) -> bool:
        """Whether jobs leave this process."""
        return self.dask_address is not None or self.workers > 1

    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> list:
        """``[fn(job) for job in jobs]``; ``fn`` a module-level function (it is pickled).

        Raises
        ------
        WorkerError
            When a job cannot be pickled (exit 2).
        EnvironmentFailure
            When a worker process died (killed, out of memory: exit 4).
        """
        jobs = list(jobs)
        if not self.parallel or len(jobs) < 2:
            return [fn(job) for job in jobs]
        _check_picklable(jobs[0])
        if self.dask_address is not None:
            client = self._dask()
            return [_dask_result(client, f) for f in client.map(fn, jobs, pure=False)]
        from concurrent.futures.process import BrokenProcessPool

        try:
            return list(self._processes().map(fn, jobs))
        except BrokenProcessPool:  # killed (out of memory, a signal): the environment's doing
            raise _died() from None

    def submit(self, fn: Callable[[Any], Any], job: Any) -> Any:
        """``fn(job)`` as a future: its ``done()`` says whether it is computed, and
        :meth:`result` gives it. When nothing is parallel it is computed now, here.

        Local workers take the submitted jobs in order, one each at a time; a job that none
        has taken yet when :meth:`result` asks for it is computed in this process instead
        (it would otherwise wait while this process waits for it)."""
        if not self.parallel:
            return _Done(fn(job))
        if self.dask_address is not None:
            return self._dask().submit(fn, job, pure=False)
        if fn not in self._checked:  # as map does: a job that cannot leave fails at once,
            _check_picklable(job)    # not only when a worker, and not this process, takes it
            self._checked.add(fn)
        if self._queue is None:
            self._queue = _Queue(self._processes(), self.workers)
        return self._queue.put(fn, job)

    def result(self, future: Any) -> Any:
        """The result of a :meth:`submit`, waited for (computed here if no worker has
        taken it yet).

        Raises
        ------
        EnvironmentFailure
            When the worker process died (killed, out of memory: exit 4).
        """
        from concurrent.futures.process import BrokenProcessPool

        try:
            if isinstance(future, _Queued):
                return future.wait()
            if self._client is not None:
                return _dask_result(self._client, future)
            return future.result()
        except BrokenProcessPool:
            raise _died() from None

    def _dask(self) -> Any:
        """The Dask client, connected on first use (only for a pool with ``dask_address``)."""
        if self._client is None:
            if self.dask_address is None:
                raise RuntimeError("JobPool: no Dask scheduler address")
            self._client = _client(self.dask_address)
        return self._client

    def _processes(self) -> Any:
        if self._pool is None:
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(max_workers=self.workers,
                                             initializer=_yield_to_caller)
            # Its processes start on its first job: with fork, from this thread, before the
            # feeder thread of submit() exists (forking a process with threads can deadlock
            # the children, CPython issue 90622; Python 3.12 warns). The job is nothing.
            self._pool.submit(int)
        return self._pool

    def close(self, interrupted: bool = False) -> None:
        """Shut the worker processes or the Dask client down (jobs not taken are dropped);
        ``interrupted`` (the computation ends on an exception, Ctrl-C or a signal among
        them): the local workers are ended at once, not waited for."""
        if self._queue is not None:
            self._queue.close()
            self._queue = None
        if self._pool is not None:
            pool, self._pool = self._pool, None
            if interrupted:
                _end_workers(pool)
            else:
                pool.shutdown(wait=True, cancel_futures=True)
        if self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self) -> JobPool:  # noqa: PYI034 -- typing.Self is 3.11+, odinc runs on 3.10
        return self

    def __exit__(self, kind: object, *exc: object) -> None:
        self.close(interrupted=kind is not None)


class _Queued:
    """A job of :meth:`JobPool.submit` with local workers: waiting in the :class:`_Queue`
    until a worker is free (``future`` None), then the worker's future; or taken from the
    queue by :meth:`wait` and computed in the caller's process (``future`` then holds the
    outcome)."""

    __slots__ = ("fn", "future", "job", "owner")

    def __init__(self, owner: _Queue, fn: Callable[[Any], Any], job: Any) -> None:
        self.owner, self.job = owner, job
        self.fn: Callable[[Any], Any] | None = fn
        self.future: Any = None

    def done(self) -> bool:
        """Whether it is computed (a job still waiting is not)."""
        with self.owner.lock:
            return self.future is not None and self.future.done()

    def wait(self) -> Any:
        """Its result: the worker's, or computed here if no worker has taken it (it would
        otherwise wait for a worker while the caller waits for it)."""
        if self.owner.take(self) and self.fn is not None:
            from concurrent.futures import Future

            here: Future = Future()
            try:
                here.set_result(self.fn(self.job))
            except BaseException as exc:  # noqa: BLE001 -- kept, as a worker's future keeps it
                here.set_exception(exc)
            self.fn = self.job = None
            with self.owner.lock:
                self.future = here
        return self.future.result()


class _Queue:
    """The submitted jobs of a :class:`JobPool`'s local processes, in order: a feeder
    thread hands each to the processes when one of them is free (so at most ``workers``
    are in their hands at once, and the others can still be computed by the caller)."""

    def __init__(self, executor: Any, workers: int) -> None:
        import threading
        from collections import deque

        self.executor, self.workers = executor, workers
        self.lock = threading.Condition(threading.RLock())
        self.waiting: deque[_Queued] = deque()
        self.running = 0
        self.closing = False
        self.thread = threading.Thread(target=self._feed, name="odinc-jobs", daemon=True)
        self.thread.start()

    def put(self, fn: Callable[[Any], Any], job: Any) -> _Queued:
        queued = _Queued(self, fn, job)
        with self.lock:
            self.waiting.append(queued)
            self.lock.notify_all()
        return queued

    def take(self, queued: _Queued) -> bool:
        """Take a job that no worker has yet, for the caller to compute (True); or wait until
        a worker has it (False: its ``future`` is set). Only the job waited for is taken:
        computing another while a worker computes this one delayed the fit's solves (the
        full survey's tracking of its last chunk, 0.86 s) and gained nothing."""
        with self.lock:
            while queued.future is None:
                if queued in self.waiting:
                    self.waiting.remove(queued)
                    return True
                self.lock.wait()  # the feeder is handing it over
            return False

    def _feed(self) -> None:
        from concurrent.futures import Future

        while True:
            with self.lock:
                while not self.closing and not (self.waiting and self.running < self.workers):
                    self.lock.wait()
                if self.closing:
                    return
                queued = self.waiting.popleft()  # being handed over: take() waits for it
                self.running += 1
            # Outside the lock: the executor's own thread calls _finished, which takes it.
            try:
                future = self.executor.submit(queued.fn, queued.job)
            except BaseException as exc:  # noqa: BLE001 -- the job's: its result() raises it
                future = Future()         # (BrokenProcessPool: exit 4), the feeder goes on
                future.set_exception(exc)
            with self.lock:
                queued.future = future
                queued.fn = queued.job = None  # the worker has its copy
                self.lock.notify_all()
            future.add_done_callback(self._finished)

    def _finished(self, _future: Any) -> None:
        with self.lock:
            self.running -= 1
            self.lock.notify_all()

    def close(self) -> None:
        """Stop the feeder; the jobs still waiting are cancelled (their result() raises
        CancelledError instead of waiting for ever)."""
        from concurrent.futures import Future

        with self.lock:
            self.closing = True
            for queued in self.waiting:
                queued.future = Future()
                queued.future.cancel()
            self.waiting.clear()
            self.lock.notify_all()
        self.thread.join()


class _Done:
    """A future computed already (:meth:`JobPool.submit` without parallelism)."""

    __slots__ = ("value",)

    def __init__(self, value: Any) -> None:
        self.value = value

    def done(self) -> bool:
        return True

    def result(self) -> Any:
        return self.value


def _ignore_interrupts() -> None:
    """A worker's initializer: SIGINT ignored.

    A terminal's Ctrl-C reaches the whole foreground process group: a worker that took it
    raised KeyboardInterrupt from its job (its traceback printed by multiprocessing) while
    the command's process, interrupted too, waited at exit for that worker's pool, and a
    second Ctrl-C left it waiting for ever (found by an attack). The command's process
    alone answers it, and ends the workers (:func:`_end_workers`)."""
    import contextlib
    import signal

    with contextlib.suppress(ValueError, OSError):
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _yield_to_caller() -> None:
    """A fit's worker's initializer: SIGINT ignored (:func:`_ignore_interrupts`), and
    :data:`WORKER_NICENESS` below the command's priority."""
    import contextlib
    import os

    _ignore_interrupts()
    # POSIX only; where it is missing or refused (a sandbox), the workers keep the
    # command's priority.
    if hasattr(os, "nice"):
        with contextlib.suppress(OSError):
            os.nice(WORKER_NICENESS)


def _end_workers(pool: Any) -> None:
    """The worker processes of a ProcessPoolExecutor ended at once (SIGKILL: a worker holds
    nothing to clean up, its results go to this process), then the pool shut down: what an
    interrupted or terminated command does (its jobs' results are no longer wanted; waiting
    for a running job, or for a worker that an interrupt left without its pool, held the
    command's exit, at worst for ever). The shutdown waits for the pool's manager thread,
    which ends as soon as it sees its workers gone: left running, it raced the
    interpreter's exit, which printed an OSError of its closed pipe."""
    import contextlib

    for process in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(OSError, AttributeError):
            process.kill()
    pool.shutdown(wait=True, cancel_futures=True)


def _died() -> EnvironmentFailure:
    return EnvironmentFailure("odinc: the environment failed: a worker process died (killed, or "
                              "out of memory); try fewer --workers")


#: The pool of a computation asked for no parallelism: every job in this process.
IN_PROCESS = JobPool()
