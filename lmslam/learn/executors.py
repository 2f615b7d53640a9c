"""Where episodes run: in this process, in a local process pool, or on a Dask distributed cluster.

All three are ``concurrent.futures.Executor``s; the learner only calls ``submit`` and reads results in
submission order, and every episode's seed is fixed by its index (``episode_seed``), so the learned policy
does not depend on which executor ran it or on how many workers it had.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
import threading
import time
import warnings
from collections.abc import Callable, Generator, Iterable, Iterator
from concurrent.futures import Executor, Future, InvalidStateError, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from typing import Any

import numpy as np

from lmslam.errors import ConfigError, LmslamError, LmslamWarning


def episode_seed(root: int, index: int) -> int:
    """Seed of episode ``index`` of a run with root seed ``root``: the ``index``-th child of
    ``SeedSequence(root)`` (same as ``SeedSequence(root).spawn(index + 1)[index]``), as a 63-bit int."""
    child = np.random.SeedSequence(root, spawn_key=(index,))
    return int(child.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


class SerialExecutor(Executor):
    """Runs each task at submission, in this process (one worker; easiest to debug and profile)."""

    slots = 1

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as err:  # the future carries it, as a pool's would
            future.set_exception(err)
        return future


def as_finished(executor: Executor, calls: Iterable[tuple[Callable[..., Any], tuple[Any, ...]]]
                ) -> Generator[tuple[int, Future], None, None]:
    """Submit ``fn(*args)`` for each of ``calls`` and yield (its index, its future) as each finishes.

    A pool gets every call at once (every worker has work); a `SerialExecutor` runs a call only when the
    caller asks for the next, so a caller that journals each result before asking loses nothing to a kill
    (submitting all first would run them all before the first is journalled). Leaving the loop early
    cancels the calls not yet started."""
    if isinstance(executor, SerialExecutor):
        for i, (fn, args) in enumerate(calls):
            yield i, executor.submit(fn, *args)
        return
    futures = {executor.submit(fn, *args): i for i, (fn, args) in enumerate(calls)}
    try:
        for future in as_completed(futures):
            yield futures[future], future
    finally:
        for future in futures:
            future.cancel()


def default_workers() -> int:
    """Worker processes for a local pool: the cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextmanager
def make_executor(
    workers: int | None = None, scheduler: str | None = None, key: str = "workers"
) -> Iterator[Executor]:
    """An executor for ``workers`` local processes (default: one per core; 1 = in this process), or for
    the Dask scheduler at ``scheduler`` (``tcp://HOST:PORT``; needs the ``cluster`` extra). A bad count is a
    ConfigError naming ``key`` (a command line's ``--workers``)."""
    if scheduler is not None:
        if workers is not None:
            raise ConfigError(key, "give either a worker count or a scheduler address, not both")
        with dask_executor(scheduler) as ex:
            yield ex
        return
    n = default_workers() if workers is None else workers
    if n < 1:
        raise ConfigError(key, f"must be >= 1, got {n}")
    cores = default_workers()
    if n > 2 * cores:  # e.g. --workers 1000: as many processes, each loading gtsam and the environment
        warnings.warn(f"{n} worker processes on {cores} cores: they only compete for them, each holding its "
                      "own copy of the environment (the numbers do not depend on the count)",
                      LmslamWarning, stacklevel=3)  # fmt: skip
    if n == 1:
        yield SerialExecutor()
        return
    # forkserver: workers start from a clean interpreter, not from a copy of a parent that may hold
    # threads (tqdm, Dask) or a gtsam state; environments load once per worker (the world's cache).
    ctx = multiprocessing.get_context("forkserver")
    with _single_threaded_children(), _Pool(n, ctx) as ex:
        try:
            yield ex
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: stop the episodes running now, do not wait for them
            ex.stop_workers()
            raise


#: Thread pools of numerical libraries that worker processes should not start (one process per core).
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def _single_threaded_children() -> Iterator[None]:
    """Start worker processes with one BLAS/OpenMP thread each, as Dask's nanny and loky do: with one
    worker per core, library thread pools only compete (an episode runs ~10 % faster without them).
    Variables the user has set are left alone; this process's own libraries are already loaded."""
    added = [v for v in _THREAD_VARS if v not in os.environ]
    os.environ.update(dict.fromkeys(added, "1"))
    try:
        yield
    finally:
        for v in added:
            os.environ.pop(v, None)


class ClusterExecutor(Executor):
    """Tasks on a Dask cluster (its client's executor), which also says how many run at once."""

    def __init__(self, client: Any) -> None:
        self._client = client
        self._executor = client.get_executor(pure=False)

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        return self._executor.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._executor.shutdown(wait=wait)

    @property
    def slots(self) -> int:
        """Worker threads connected now (at least 1: tasks wait for workers that join later)."""
        return max(1, sum(self._client.nthreads().values()))


class _Pool(ProcessPoolExecutor):
    """A process pool that says how many tasks it runs at once."""

    def __init__(self, workers: int, context: Any) -> None:
        super().__init__(max_workers=workers, mp_context=context, initializer=_worker_start,
                         initargs=(os.getpid(),))  # fmt: skip
        self.slots = workers

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        """Refuses a task that cannot be sent to a worker in one line, here: the pool's feeder thread would
        fail it later with a traceback (an attribute of user code holding a lambda, say)."""
        try:
            pickle.dumps((fn, args, kwargs))
        except Exception as err:  # pickling runs user code (__reduce__), which may raise anything
            raise LmslamError(
                f"cannot send a task to the worker processes ({type(err).__name__}: {err}): a policy or "
                "association method of one's own must pickle, so keep lambdas, open files and locks out "
                "of its attributes (or run in this process, with 1 worker)"
            ) from None
        return super().submit(fn, *args, **kwargs)

    def stop_workers(self) -> None:
        """End the workers now, with what they are running (the caller journals only finished runs)."""
        if not getattr(threading.excepthook, "quiets_broken_pools", False):  # once per process, not per stop
            threading.excepthook = _quiet_broken_pool(threading.excepthook)
        for process in list(getattr(self, "_processes", {}).values()):  # the pool's own, by CPython's name
            process.terminate()
        self.shutdown(wait=False, cancel_futures=True)


def _quiet_broken_pool(hook: Callable[[Any], object]) -> Callable[[Any], object]:
    """``hook`` without the error that the pool's manager thread raises on Python < 3.12 when it fails a
    future already cancelled (CPython gh-107219, fixed upstream by ignoring it): the workers are gone on
    purpose, so it would print a traceback after the one-line message of an interrupted run."""

    def quiet(args: Any) -> object:
        if issubclass(args.exc_type, InvalidStateError):
            return None
        return hook(args)

    quiet.quiets_broken_pools = True  # type: ignore[attr-defined]
    return quiet


def _worker_start(parent: int) -> None:
    """A pool worker leaves Ctrl-C to its parent, which reaches the whole process group: the parent shuts
    the pool down, instead of every worker printing a traceback. And it ends itself once ``parent`` is
    gone: a parent killed outright (SIGKILL, which no handler sees) would otherwise leave it idling. The
    toolkit's warnings are about its inputs (a map, a config), which the parent read and warned about
    already: a worker that reads them again stays quiet, instead of repeating each in Python's format."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    warnings.simplefilter("ignore", LmslamWarning)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:  # a process of another user has the pid: ours is gone
                os._exit(1)

    threading.Thread(target=watch, name="lmslam-parent-watch", daemon=True).start()


def slots(executor: Executor) -> int:
    """How many tasks ``executor`` runs at once, what a batch has to keep busy (the cores, for an executor
    that does not say)."""
    return int(getattr(executor, "slots", default_workers()))


#: Threads of one Dask worker take turns: an episode holds Python's GIL nearly throughout
#: (`bench/bench_learn.py` measures it: 2 threads in one worker are slower than 1).
_THREADED_WORKERS = (
    "Dask worker(s) {workers} run {threads} threads each, but an episode holds Python's GIL, so the threads "
    "of one worker take turns, slower than one thread alone; start one single-threaded process per core: "
    "dask worker ADDRESS --nworkers N --nthreads 1"
)


@contextmanager
def dask_executor(address: Any) -> Iterator[Executor]:
    """An executor on a Dask cluster: ``address`` is a scheduler address or a ``LocalCluster``. Warns
    (`LmslamWarning`) when connected workers run several threads, which slows episodes down."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise LmslamError(
            "running on a Dask cluster needs dask.distributed: pip install 'lmslam[cluster]'"
        ) from None
    try:
        client = Client(address, timeout="10s")
    except OSError as err:
        raise LmslamError(f"cannot reach the Dask scheduler at {address}: {err}") from None
    except ValueError as err:  # dask's parse of a malformed address
        raise ConfigError("scheduler", f"not a scheduler address, tcp://HOST:PORT ({err})") from None
    try:
        threaded = {w: n for w, n in client.nthreads().items() if n > 1}
        if threaded:
            counts = "/".join(str(n) for n in sorted(set(threaded.values())))
            names = ", ".join(sorted(threaded)[:3]) + (", ..." if len(threaded) > 3 else "")
            message = _THREADED_WORKERS.format(workers=names, threads=counts)
            warnings.warn(message, LmslamWarning, stacklevel=3)
        yield ClusterExecutor(client)
    finally:
        client.close()
