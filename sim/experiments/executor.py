"""Run one function over many independent specs: on local processes or on a Dask cluster.

The contract (what a sweep, e.g. the robustness ``sweep`` or ``exam-sweep``, provides and gets):

- ``fn``: a module-level function (picklable by reference: workers import it by name) that takes
  one spec and returns a picklable value (a dict of metrics, say). It must depend on nothing but
  its spec (seed included) and the project's files, so that every executor gives the same value.
  It may raise: the run is then reported as failed; the others go on.
- ``specs``: a sequence of picklable specs (frozen dataclasses, typically); the spec identifies
  the run in every report.
- ``cost`` (optional): a spec's relative cost. The costliest runs are submitted first (no
  straggler at the end) and the time left on the progress bar is weighted by it.
- ``worker_setup`` (optional): a module-level function without arguments, run once per worker
  process before that worker's first run (the sweeps pass :func:`sim.warmup.warm_up`, which
  compiles the numba kernels or loads them from numba's on-disk cache, so no run's wall time
  includes compilation). If it raises, that worker's runs fail with its error.
- Returned: :func:`run_all` returns one :class:`Outcome` per spec, **in the order of** ``specs``,
  whatever order the runs finished in; an outcome carries the spec, the value or a
  :class:`RunFailure` (error type, message, the worker's traceback), the run's wall time and
  the worker it ran on; :meth:`Outcome.row` makes it a results-table row. Progress (runs done,
  elapsed, time left) and one line per failed run (with its spec) go to ``stream``
  (``sys.stderr`` at call time by default).

Executors (:class:`ExecutorKind`): ``local`` runs on ``workers`` spawned processes of this
machine (``workers=1``: in the calling process, handy for a debugger); ``dask`` runs on Dask
distributed, either on the running scheduler at ``address`` (``tcp://host:8786``) or, without
one, on a ``LocalCluster`` started for the call: ``workers`` processes of one thread each, the
scheduler and workers listening on 127.0.0.1 only, no dashboard.

Threads: every worker process runs one run at a time on one thread. The processes this module
starts get ``NUMBA_NUM_THREADS``, ``OMP_NUM_THREADS``, ``MKL_NUM_THREADS`` and
``OPENBLAS_NUM_THREADS`` = 1 in their environment before they import anything (the variables
are set in this process while it spawns them, then restored). Workers started by someone else
(``--address``) are limited at run time as well (``numba.set_num_threads(1)`` and threadpoolctl's
BLAS/OpenMP limit), but should be started with ``--nthreads 1`` and those variables (Dask's own
nanny sets the last three). Every worker must import this project (same code and parameter
files, e.g. the same checkout on ``PYTHONPATH``): before it submits to a cluster,
:func:`run_all` has every worker present import ``fn`` and hash the ``*.py`` files of the
package that defines it (:func:`code_fingerprint`), and raises :class:`ExecutorError` if a
worker cannot import it or runs other code (say, another checkout installed in its
environment). numba caches compiled kernels next
to their sources (``__pycache__``); on a read-only checkout point ``NUMBA_CACHE_DIR`` somewhere
writable.

The command-line pieces (:func:`add_executor_arguments`, :func:`executor_config`) give every
sweep the same ``--executor``, ``--address``, ``--workers`` and ``--connect-timeout-s`` options.
A new sweep needs no executor code of its own::

    add_executor_arguments(parser)
    args = parser.parse_args(argv)
    config = executor_config(args, parser)  # a bad combination exits with the usage message
    try:
        outcomes = run_all(run_exam, specs, config, cost=cost_of, worker_setup=warm_up)
    except ExecutorError as exc:  # no scheduler, workers without this code
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    rows = [o.row(METRIC_COLUMNS) for o in outcomes]  # spec fields, metrics or NaN, error

A worker process that dies during a run (a crash, not an exception) is handled by each
executor's own means: Dask reschedules the run on another worker and reports it failed
(``KilledWorker``) once it has killed ``distributed.scheduler.allowed-failures`` + 1 workers (a
run queued on a dying worker counts that death too); a
local pool cannot tell which run killed it, so every run not yet finished in it is reported
failed ("worker process lost"), the finished ones kept.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import hashlib
import math
import multiprocessing
import os
import pickle
import socket
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any, Generic, TextIO, TypeVar

from sim.errors import InvalidInputError, MagcapError, OutOfRangeError
from sim.experiments.progress import ProgressBar

S = TypeVar("S")

#: Set in the environment of every worker process this module starts (before its imports).
WORKER_ENV = {
    "NUMBA_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
}
#: Largest number of local worker processes (or LocalCluster workers) accepted.
MAX_WORKERS = 512


class ExecutorKind(StrEnum):
    """Where the runs execute."""

    LOCAL = "local"
    DASK = "dask"


class ExecutorError(MagcapError, RuntimeError):
    """The executor itself cannot run (no scheduler at the address, workers lacking the project).

    Runs that fail are not this error: they are reported in their :class:`Outcome`.

    Attributes:
        executor: The executor kind.
        address: The scheduler address, or None for a cluster started here.
        problem: What went wrong.
    """

    def __init__(self, executor: ExecutorKind, address: str | None, problem: str) -> None:
        self.executor, self.address, self.problem = executor, address, problem
        where = f" at {address}" if address else ""
        super().__init__(f"--executor {executor}{where}: {problem}")


@dataclass(frozen=True)
class ExecutorConfig:
    """Which executor, how many local workers, and the scheduler address (Dask only).

    Attributes:
        kind: Local processes or Dask.
        workers: Local processes, or the LocalCluster's workers when ``address`` is None.
        address: A running Dask scheduler (``tcp://host:8786``), or None.
        connect_timeout_s: How long to wait for the scheduler at ``address`` [s].
    """

    kind: ExecutorKind = ExecutorKind.LOCAL
    workers: int = 2
    address: str | None = None
    connect_timeout_s: float = 20.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", ExecutorKind(self.kind))
        if not 1 <= self.workers <= MAX_WORKERS:
            raise OutOfRangeError("workers", self.workers, f"an integer in [1, {MAX_WORKERS}]")
        if self.address is not None and self.kind is not ExecutorKind.DASK:
            raise OutOfRangeError("address", self.address, "no address with --executor local")
        if self.address is not None:
            _check_address(self.address)
        if not self.connect_timeout_s > 0:
            raise OutOfRangeError("connect_timeout_s", self.connect_timeout_s, "> 0 s")


def _check_address(address: str) -> None:
    """A scheduler address Dask can parse: ``[scheme://]host:port`` with a known scheme."""
    from distributed.comm import get_address_host_port, parse_address
    from distributed.comm.registry import get_backend

    try:
        get_backend(parse_address(address)[0])
        get_address_host_port(address)
    except ValueError as exc:
        raise OutOfRangeError("address", address, f"a scheduler address ({exc})") from exc


@dataclass(frozen=True)
class RunFailure:
    """Why a run failed: the exception's type name and message, and the worker's traceback."""

    error_type: str
    message: str
    traceback: str

    def __str__(self) -> str:
        return f"{self.error_type}: {self.message}"


@dataclass(frozen=True)
class Outcome(Generic[S]):
    """One spec's result.

    Attributes:
        index: The spec's position in the list given to :func:`run_all`.
        spec: The spec.
        value: What ``fn(spec)`` returned, or None if the run failed.
        failure: Why the run failed, or None.
        wall_s: Wall time of ``fn(spec)`` on its worker [s] (NaN if the worker died).
        worker: ``host:pid`` of the worker process ("" if unknown).
        setup_s: Wall time of the worker's setup if this run paid it [s], else 0.
    """

    index: int
    spec: S
    value: Any
    failure: RunFailure | None
    wall_s: float
    worker: str
    setup_s: float = 0.0

    @property
    def ok(self) -> bool:
        return self.failure is None

    def row(self, columns: Sequence[str]) -> dict[str, Any]:
        """A results-table row: the spec's fields, ``columns`` of the value, error and worker.

        The spec must be a dataclass and the value a mapping holding ``columns``; a failed run
        gets NaN in every column, its error (``"Type: message"``) and its traceback.
        """
        row: dict[str, Any] = dataclasses.asdict(self.spec)
        if self.failure is None:
            row.update({c: self.value[c] for c in columns})
            row["error"] = ""
        else:
            row.update({c: math.nan for c in columns})
            row["error"] = str(self.failure)
            row["traceback"] = self.failure.traceback
        row["worker"] = self.worker
        return row


# ---------------------------------------------------------------------------------------------
# What runs on a worker


@dataclass(frozen=True)
class _Returned:
    value: Any
    failure: RunFailure | None
    wall_s: float
    worker: str
    setup_s: float


_setup_done: dict[str, float] = {}  # per process: setup function's qualified name -> seconds
_setup_lock = threading.Lock()
_threads_limited = threading.local()
_blas_limit = None  # threadpoolctl's limiter, kept alive for the process's lifetime


def _limit_threads() -> None:
    """One thread for numba (per calling thread) and for BLAS/OpenMP (process-wide)."""
    global _blas_limit
    if getattr(_threads_limited, "done", False):
        return
    import numba
    from threadpoolctl import threadpool_limits

    numba.set_num_threads(1)
    if _blas_limit is None:
        _blas_limit = threadpool_limits(limits=1)
    _threads_limited.done = True


def _setup_once(setup: Callable[[], object] | None) -> float:
    """Run ``setup`` the first time this process sees it; its seconds then, else 0."""
    if setup is None:
        return 0.0
    key = f"{setup.__module__}.{setup.__qualname__}"
    with _setup_lock:
        if key in _setup_done:
            return 0.0
        start = time.perf_counter()
        setup()
        _setup_done[key] = time.perf_counter() - start
        return _setup_done[key]


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _call(
    fn: Callable[[S], Any], spec: S, setup: Callable[[], object] | None, limit_threads=True
) -> _Returned:
    """Run ``fn(spec)`` on a worker; an exception becomes a :class:`RunFailure`."""
    setup_s, start = 0.0, time.perf_counter()
    try:
        if limit_threads:
            _limit_threads()
        setup_s = _setup_once(setup)
        start = time.perf_counter()
        value = fn(spec)
    except Exception as exc:  # reported with its spec by the caller; the others go on
        failure = RunFailure(type(exc).__name__, str(exc), traceback.format_exc(limit=8))
        return _Returned(None, failure, time.perf_counter() - start, _worker_name(), setup_s)
    return _Returned(value, None, time.perf_counter() - start, _worker_name(), setup_s)


def code_fingerprint(fn: Callable) -> str:
    """SHA-256 of the ``*.py`` files of the top-level package that defines ``fn``.

    Paths (relative to the package) and contents enter the hash, so two checkouts of the same
    code agree wherever they live.
    """
    top = sys.modules[fn.__module__.partition(".")[0]]
    roots = [Path(p) for p in getattr(top, "__path__", [])] or [Path(top.__file__)]
    digest = hashlib.sha256()
    for root in roots:
        files = sorted(root.rglob("*.py")) if root.is_dir() else [root]
        for path in files:
            digest.update(path.relative_to(root.parent).as_posix().encode() + b"\0")
            digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()


def _worker_code(fn: Callable) -> str:
    """Run on every cluster worker first: unpickling ``fn`` imports its module there."""
    return code_fingerprint(fn)


# ---------------------------------------------------------------------------------------------
# The executors


@contextlib.contextmanager
def _worker_environment() -> Iterator[None]:
    """:data:`WORKER_ENV` in this process's environment while it spawns workers, then restored."""
    saved = {k: os.environ.get(k) for k in WORKER_ENV}
    os.environ.update(WORKER_ENV)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _lost(index: int, spec, problem: str, exc: BaseException) -> Outcome:
    failure = RunFailure(type(exc).__name__, f"{problem}: {exc}", "")
    return Outcome(index, spec, None, failure, math.nan, "")


def _run_inline(fn, specs, order, setup, report) -> None:
    for i in order:
        report(i, _call(fn, specs[i], setup, limit_threads=False))  # the caller's threads


def _run_local(fn, specs, order, setup, workers: int, report) -> None:
    context = multiprocessing.get_context("spawn")
    with _worker_environment(), ProcessPoolExecutor(workers, mp_context=context) as pool:
        futures = {pool.submit(_call, fn, specs[i], setup): i for i in order}
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                report(i, fut.result())
            except BrokenProcessPool as exc:  # a worker process died: the pool is gone
                report(i, _lost(i, specs[i], "worker process lost", exc))
            except Exception as exc:  # the spec or the returned value could not be pickled
                report(i, _lost(i, specs[i], "could not pass to or from the worker", exc))


def _run_dask(fn, specs, order, setup, config: ExecutorConfig, report) -> None:
    from dask.distributed import Client, LocalCluster
    from dask.distributed import as_completed as dask_completed

    with contextlib.ExitStack() as stack:
        if config.address is None:
            stack.enter_context(_worker_environment())
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=config.workers,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    scheduler_port=0,
                    dashboard_address=None,  # no dashboard; its health/metrics routes:
                    scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},  # loopback, free port
                    worker_dashboard_address=None,
                )
            )
            target: Any = cluster
        else:
            target = config.address
        try:
            client = stack.enter_context(
                Client(target, timeout=config.connect_timeout_s, set_as_default=False)
            )
        except (OSError, TimeoutError) as exc:  # refused, timed out
            raise ExecutorError(config.kind, config.address, f"no scheduler: {exc}") from exc
        _check_workers(client, config, fn)
        futures = {
            client.submit(_call, fn, specs[i], setup, pure=False, priority=len(order) - rank): i
            for rank, i in enumerate(order)
        }
        for fut in dask_completed(list(futures), loop=client.loop):
            i = futures[fut]
            try:
                report(i, fut.result())
            except Exception as exc:  # e.g. KilledWorker: the run took down its workers
                report(i, _lost(i, specs[i], "lost on the cluster", exc))


def _check_workers(client, config: ExecutorConfig, fn: Callable) -> None:
    """Fail fast unless the cluster's workers import ``fn`` from the same code as this process."""
    try:
        client.wait_for_workers(1, timeout=config.connect_timeout_s)
    except TimeoutError as exc:
        raise ExecutorError(config.kind, config.address, "no worker joined the cluster") from exc
    try:
        theirs = client.run(_worker_code, fn)
    except Exception as exc:
        raise ExecutorError(
            config.kind,
            config.address,
            f"a worker cannot import {fn.__module__} ({type(exc).__name__}: {exc}); every "
            "worker needs the same checkout importable (PYTHONPATH or an installed package)",
        ) from exc
    ours = code_fingerprint(fn)
    other = sorted(worker for worker, code in theirs.items() if code != ours)
    if other:
        raise ExecutorError(
            config.kind,
            config.address,
            f"workers {other} run other code than this process (the {fn.__module__} package's "
            "files differ): results would mix versions; start them from this checkout",
        )


def _check_picklable(name: str, fn: Callable) -> None:
    """Workers find ``fn`` by its module and name: a lambda or a local function cannot go."""
    try:
        pickle.dumps(fn)
    except (pickle.PicklingError, AttributeError, TypeError) as exc:
        raise InvalidInputError(name, fn, "a module-level function (picklable by name)") from exc


def run_all(
    fn: Callable[[S], Any],
    specs: Sequence[S],
    config: ExecutorConfig | None = None,
    *,
    cost: Callable[[S], float] | None = None,
    worker_setup: Callable[[], object] | None = None,
    stream: TextIO | None = None,
    unit: str = "runs",
) -> list[Outcome[S]]:
    """Run ``fn`` on every spec with the executor of ``config``; outcomes in the order of ``specs``.

    See the module's docstring for the contract. Raises :class:`ExecutorError` when the
    executor cannot run at all; a run that fails is reported in its outcome (and on ``stream``
    with its spec), never raised.
    """
    config = config or ExecutorConfig()
    specs = list(specs)
    _check_picklable("fn", fn)
    if worker_setup is not None:
        _check_picklable("worker_setup", worker_setup)
    if not specs:
        return []
    costs = [float(cost(s)) if cost else 1.0 for s in specs]
    order = sorted(range(len(specs)), key=lambda i: -costs[i])  # stable: ties keep their order
    outcomes: list[Outcome | None] = [None] * len(specs)
    bar = ProgressBar(len(specs), sum(costs), stream or sys.stderr, unit=unit)
    bar.draw()

    def report(i: int, done: _Returned | Outcome) -> None:
        if isinstance(done, _Returned):
            r = done
            done = Outcome(i, specs[i], r.value, r.failure, r.wall_s, r.worker, r.setup_s)
        outcomes[i] = done
        if done.failure is not None:
            bar.note(f"run {i} failed: {specs[i]!r}: {done.failure}")
        bar.advance(costs[i])

    if config.kind is ExecutorKind.DASK:
        _run_dask(fn, specs, order, worker_setup, config, report)
    elif config.workers == 1:
        _run_inline(fn, specs, order, worker_setup, report)
    else:
        _run_local(fn, specs, order, worker_setup, config.workers, report)
    return [o for o in outcomes if o is not None]


# ---------------------------------------------------------------------------------------------
# Command line


def add_executor_arguments(parser: argparse.ArgumentParser, default_workers: int = 2) -> None:
    """``--executor local|dask``, ``--address``, ``--workers`` (shared by every sweep)."""
    parser.add_argument(
        "--executor", choices=[k.value for k in ExecutorKind], default=ExecutorKind.LOCAL.value
    )
    parser.add_argument(
        "--address",
        default=None,
        help="a running Dask scheduler (tcp://host:8786); without it --executor dask starts a "
        "local cluster of --workers processes on 127.0.0.1",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=default_workers,
        help=f"local processes or local-cluster workers (default {default_workers})",
    )
    parser.add_argument(
        "--connect-timeout-s",
        type=float,
        default=ExecutorConfig.connect_timeout_s,
        help="how long to wait for the scheduler at --address and its first worker [s]",
    )


def executor_config(args: argparse.Namespace, parser: argparse.ArgumentParser) -> ExecutorConfig:
    """The :class:`ExecutorConfig` of parsed arguments; a bad combination exits via ``parser``."""
    try:
        return ExecutorConfig(
            ExecutorKind(args.executor), args.workers, args.address, args.connect_timeout_s
        )
    except OutOfRangeError as exc:
        flag = "--" + exc.argument.replace("_", "-")
        parser.error(f"{flag}: expected {exc.expected}, got {exc.value!r}")
        raise  # not reached: parser.error exits
