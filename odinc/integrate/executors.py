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
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"expected {DASK_SCHEME}HOST:PORT with a port in 1..65535, got {text!r}")
    return f"tcp://{host}:{port}"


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

    with ProcessPoolExecutor(max_workers=min(workers, max(1, len(jobs)))) as pool:
        pending: deque = deque()
        for job in jobs:
            pending.append(pool.submit(fn, job))
            if len(pending) >= 2 * workers:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()


def _client(address: str):
    try:
        from distributed import Client
    except ImportError as exc:
        raise ImportError("--executor dask://: needs the optional extra: pip install 'odinc[dask]'") from exc
    return Client(address, set_as_default=False)


def _dask_jobs(fn, jobs, address: str) -> Iterator[Any]:
    from collections import deque

    with _client(address) as client:
        window = max(2, 2 * sum(client.nthreads().values()))
        pending: deque = deque()
        for job in jobs:
            pending.append(client.submit(fn, job, pure=False))
            if len(pending) >= window:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()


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
        self.workers, self.dask_address = int(workers), dask_address
        self._pool: Any = None
        self._client: Any = None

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
            return client.gather(client.map(fn, jobs, pure=False))
        from concurrent.futures.process import BrokenProcessPool

        try:
            return list(self._processes().map(fn, jobs))
        except BrokenProcessPool:  # killed (out of memory, a signal): the environment's doing
            raise _died() from None

    def submit(self, fn: Callable[[Any], Any], job: Any) -> Any:
        """``fn(job)`` as a future: its ``done()`` says whether it is computed, and
        :meth:`result` gives it. When nothing is parallel it is computed now, here."""
        if not self.parallel:
            return _Done(fn(job))
        if self.dask_address is not None:
            return self._dask().submit(fn, job, pure=False)
        return self._processes().submit(fn, job)

    def result(self, future: Any) -> Any:
        """The result of a :meth:`submit`, waited for.

        Raises
        ------
        EnvironmentFailure
            When the worker process died (killed, out of memory: exit 4).
        """
        from concurrent.futures.process import BrokenProcessPool

        try:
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
        return self._pool

    def close(self) -> None:
        """Shut the worker processes or the Dask client down."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self) -> JobPool:  # noqa: PYI034 -- typing.Self is 3.11+, odinc runs on 3.10
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Done:
    """A future computed already (:meth:`JobPool.submit` without parallelism)."""

    __slots__ = ("value",)

    def __init__(self, value: Any) -> None:
        self.value = value

    def done(self) -> bool:
        return True

    def result(self) -> Any:
        return self.value


def _yield_to_caller() -> None:
    """A worker's initializer: :data:`WORKER_NICENESS` below the command's priority."""
    import contextlib
    import os

    # POSIX only; where it is missing or refused (a sandbox), the workers keep the
    # command's priority.
    if hasattr(os, "nice"):
        with contextlib.suppress(OSError):
            os.nice(WORKER_NICENESS)


def _died() -> EnvironmentFailure:
    return EnvironmentFailure("odinc: the environment failed: a worker process died (killed, or "
                              "out of memory); try fewer --workers")


#: The pool of a computation asked for no parallelism: every job in this process.
IN_PROCESS = JobPool()
