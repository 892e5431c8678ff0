"""The executor: order, failures, thread settings and set-up per worker, on real processes.

Local process pools and real Dask clusters (a ``LocalCluster`` the executor starts, and one the
test starts and passes by address), all on 127.0.0.1.
"""

from __future__ import annotations

import io
import math
import os
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from sim.errors import InvalidInputError, OutOfRangeError
from sim.experiments.executor import ExecutorConfig, ExecutorError, ExecutorKind, run_all
from tests.dask_harness import loopback_cluster, worker_pids


@dataclass(frozen=True)
class Job:
    n: int


def square(job: Job) -> int:
    """Job 3 fails; the others sleep a little so that the runs overlap."""
    if job.n == 3:
        raise ValueError(f"bad job {job.n}")
    time.sleep(0.05)
    return job.n * job.n


def crash_or_square(job: Job) -> int:
    """Job 99 ends its worker process outright (as a segfault would): no exception to catch."""
    if job.n == 99:
        os._exit(3)
    time.sleep(0.3)
    return job.n * job.n


_setups: list[int] = []  # per worker process: the pid once per call of count_setup


def count_setup() -> None:
    _setups.append(os.getpid())
    time.sleep(0.2)


def probe(job: Job) -> dict:
    """What a run sees of its worker: process, set-ups so far, thread settings."""
    import numba
    from threadpoolctl import threadpool_info

    time.sleep(0.2)
    return {
        "pid": os.getpid(),
        "setups": len(_setups),
        "numba_env": os.environ.get("NUMBA_NUM_THREADS"),
        "openblas_env": os.environ.get("OPENBLAS_NUM_THREADS"),
        "numba_config": numba.config.NUMBA_NUM_THREADS,
        "numba_threads": numba.get_num_threads(),
        "blas_threads": sorted({lib["num_threads"] for lib in threadpool_info()}),
        "listening_on": _listening_hosts(),
    }


def _listening_hosts() -> set[str]:
    """The local addresses this process listens on (TCP)."""
    import psutil

    conns = psutil.Process().net_connections(kind="inet")
    return {c.laddr.ip for c in conns if c.status == psutil.CONN_LISTEN}


class ListenRecorder(io.StringIO):
    """A progress stream that also records where this process listens at each update."""

    def __init__(self) -> None:
        super().__init__()
        self.hosts: set[str] = set()
        self.updates = 0

    def write(self, text: str) -> int:
        self.hosts |= _listening_hosts()
        self.updates += 1
        return super().write(text)


@pytest.fixture(scope="module")
def cluster():
    with loopback_cluster(2) as c:
        yield c


def _config(kind: str, cluster) -> ExecutorConfig:
    if kind == "local":
        return ExecutorConfig(ExecutorKind.LOCAL, workers=2)
    if kind == "dask-own":
        return ExecutorConfig(ExecutorKind.DASK, workers=2)
    return ExecutorConfig(ExecutorKind.DASK, address=cluster.scheduler_address)


def test_outcomes_follow_the_specs_not_the_finish_order() -> None:
    jobs = [Job(n) for n in (0, 1, 2, 4, 5, 6)]
    stream = io.StringIO()
    # The costliest go first: job 6 is submitted first and job 0 last.
    outcomes = run_all(square, jobs, ExecutorConfig(workers=2), cost=lambda j: j.n, stream=stream)
    assert [o.index for o in outcomes] == list(range(len(jobs)))
    assert [o.spec for o in outcomes] == jobs
    assert [o.value for o in outcomes] == [j.n * j.n for j in jobs]
    assert len({o.worker for o in outcomes}) == 2  # two processes, neither this one
    assert f"{socket.gethostname()}:{os.getpid()}" not in {o.worker for o in outcomes}
    assert "6/6 runs" in stream.getvalue().splitlines()[-1]


@pytest.mark.parametrize("kind", ["local", "dask-address"])
def test_a_failing_run_is_reported_with_its_spec(kind: str, cluster) -> None:
    jobs = [Job(n) for n in range(6)]
    stream = io.StringIO()
    outcomes = run_all(square, jobs, _config(kind, cluster), stream=stream)
    failed = [o for o in outcomes if not o.ok]
    assert [o.spec for o in failed] == [Job(3)]
    assert failed[0].value is None
    assert failed[0].failure.error_type == "ValueError"
    assert failed[0].failure.message == "bad job 3"
    assert "in square" in failed[0].failure.traceback  # the worker's traceback
    assert "run 3 failed: Job(n=3): ValueError: bad job 3" in stream.getvalue()
    assert [o.value for o in outcomes if o.ok] == [0, 1, 4, 16, 25]  # the others kept


@pytest.mark.parametrize("kind", ["local", "dask-own", "dask-address"])
def test_workers_run_one_thread_and_set_up_once(kind: str, cluster) -> None:
    jobs = [Job(n) for n in range(6)]
    before = {k: os.environ.get(k) for k in ("NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    outcomes = run_all(probe, jobs, _config(kind, cluster), worker_setup=count_setup)
    seen = [o.value for o in outcomes]
    assert all(o.ok for o in outcomes), [str(o.failure) for o in outcomes]
    pids = {v["pid"] for v in seen}
    assert os.getpid() not in pids
    assert all(v["setups"] == 1 for v in seen)  # once per process, before its first run
    assert sum(o.setup_s > 0 for o in outcomes) == len(pids)  # paid by one run per worker
    assert all(v["numba_threads"] == 1 and v["blas_threads"] == [1] for v in seen)
    if kind == "dask-address":
        assert pids <= worker_pids(cluster)  # ran on the test's own cluster
    else:  # processes the executor spawned: the variables were there before any import
        assert all(v["numba_env"] == "1" and v["numba_config"] == 1 for v in seen)
        assert all(v["openblas_env"] == "1" for v in seen)
    assert {k: os.environ.get(k) for k in before} == before  # this process's own left as it was


def test_a_run_that_kills_its_dask_worker_is_reported_with_its_spec() -> None:
    import dask

    # Fail a run at its first dead worker (default: after 4 deaths). A run the scheduler had
    # already queued on that worker counts the death too, so it may fail alongside.
    jobs = [Job(0), Job(99), Job(1), Job(2), Job(4)]
    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 0}),
        loopback_cluster(2) as c,
    ):
        config = ExecutorConfig(ExecutorKind.DASK, address=c.scheduler_address)
        outcomes = run_all(crash_or_square, jobs, config, stream=io.StringIO())
    assert [o.spec for o in outcomes] == jobs
    assert not outcomes[1].ok and math.isnan(outcomes[1].wall_s)
    assert {o.failure.error_type for o in outcomes if not o.ok} == {"KilledWorker"}
    assert sum(o.ok for o in outcomes) >= 2  # the surviving worker's runs
    assert all(o.value == o.spec.n**2 for o in outcomes if o.ok)


def test_a_run_that_kills_its_local_worker_loses_only_unfinished_runs() -> None:
    jobs = [Job(0), Job(1), Job(99), Job(2)]
    stream = io.StringIO()
    outcomes = run_all(crash_or_square, jobs, ExecutorConfig(workers=2), stream=stream)
    assert [o.spec for o in outcomes] == jobs  # every run has its outcome, none raised
    assert not outcomes[2].ok and "worker process lost" in outcomes[2].failure.message
    assert all(o.value == o.spec.n**2 for o in outcomes if o.ok)
    assert "run 2 failed: Job(n=99)" in stream.getvalue()


def test_own_cluster_listens_on_loopback_only() -> None:
    stream = ListenRecorder()  # this process hosts the scheduler and the nannies
    outcomes = run_all(probe, [Job(0), Job(1)], _config("dask-own", None), stream=stream)
    assert stream.updates >= 3 and stream.hosts == {"127.0.0.1"}
    assert all(o.value["listening_on"] == {"127.0.0.1"} for o in outcomes)  # the workers


def test_no_scheduler_at_the_address_is_a_typed_error() -> None:
    with socket.socket() as s:  # a free port that nothing listens on
        s.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    config = ExecutorConfig(ExecutorKind.DASK, address=address, connect_timeout_s=2.0)
    with pytest.raises(ExecutorError) as err:
        run_all(square, [Job(0)], config, stream=io.StringIO())
    assert err.value.address == address and "no scheduler" in str(err.value)


@pytest.mark.parametrize(
    ("kwargs", "argument"),
    [
        ({"workers": 0}, "workers"),
        ({"workers": 513}, "workers"),
        ({"address": "tcp://127.0.0.1:8786"}, "address"),  # an address needs dask
        ({"kind": "dask", "connect_timeout_s": 0.0}, "connect_timeout_s"),
        ({"kind": "dask", "address": "127.0.0.1"}, "address"),  # no port
        ({"kind": "dask", "address": "tcp://127.0.0.1:port"}, "address"),
        ({"kind": "dask", "address": "ray://127.0.0.1:10001"}, "address"),  # not Dask's
    ],
)
def test_config_refuses_bad_values(kwargs: dict, argument: str) -> None:
    with pytest.raises(OutOfRangeError) as err:
        ExecutorConfig(**kwargs)
    assert err.value.argument == argument


def test_a_function_workers_cannot_find_by_name_is_refused() -> None:
    with pytest.raises(InvalidInputError) as err:
        run_all(lambda job: job.n, [Job(0)], ExecutorConfig(workers=2), stream=io.StringIO())
    assert err.value.argument == "fn"
    with pytest.raises(InvalidInputError) as err:
        run_all(square, [Job(0)], worker_setup=lambda: None, stream=io.StringIO())
    assert err.value.argument == "worker_setup"


def _write_package(root: Path, answer: int) -> None:
    (root / "sweepjob").mkdir(parents=True)
    (root / "sweepjob" / "__init__.py").write_text(
        f"def answer(spec):\n    return {answer}\n", encoding="utf-8"
    )


def test_workers_without_the_code_or_with_other_code_are_refused(tmp_path: Path) -> None:
    theirs, ours = tmp_path / "theirs", tmp_path / "ours"
    _write_package(theirs, 1)
    _write_package(ours, 2)
    sys.path.insert(0, str(theirs))  # the workers spawn with this path: their copy
    try:
        with loopback_cluster(1) as other:
            sys.path.remove(str(theirs))
            config = ExecutorConfig(ExecutorKind.DASK, address=other.scheduler_address)
            with pytest.raises(ExecutorError, match="cannot import"):  # no such module there
                run_all(function_only_here(tmp_path), [Job(0)], config, stream=io.StringIO())
            sys.path.insert(0, str(ours))  # this process: our copy, same name, other code
            import sweepjob

            with pytest.raises(ExecutorError, match="run other code") as err:
                run_all(sweepjob.answer, [Job(0)], config, stream=io.StringIO())
            assert err.value.address == other.scheduler_address
    finally:
        for p in (str(theirs), str(ours)):
            while p in sys.path:
                sys.path.remove(p)
        sys.modules.pop("sweepjob", None)
        sys.modules.pop("onlyhere", None)


def function_only_here(root: Path):
    """A run function from a module only this process can import."""
    (root / "here").mkdir()
    (root / "here" / "onlyhere.py").write_text("def run(spec):\n    return 0\n", encoding="utf-8")
    sys.path.insert(0, str(root / "here"))
    import onlyhere

    sys.path.remove(str(root / "here"))
    return onlyhere.run
