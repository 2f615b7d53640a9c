import multiprocessing
import os
import signal
import threading
import time
import warnings
from concurrent.futures import InvalidStateError, ThreadPoolExecutor
from types import SimpleNamespace

import numpy as np
import pytest

from lmslam.errors import ConfigError, LmslamError, LmslamWarning
from lmslam.learn.actor_critic import ActorCritic
from lmslam.learn.executors import (
    ClusterExecutor,
    SerialExecutor,
    _Pool,
    _single_threaded_children,
    as_finished,
    dask_executor,
    default_workers,
    episode_seed,
    make_executor,
    slots,
)

from .helpers import small_config, small_runner


def test_episode_seed_is_the_spawned_child():
    children = np.random.SeedSequence(42).spawn(5)
    for i, child in enumerate(children):
        assert episode_seed(42, i) == int(child.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
    assert len({episode_seed(0, i) for i in range(1000)}) == 1000


def test_serial_executor_carries_exceptions():
    future = SerialExecutor().submit(divmod, 1, 0)
    with pytest.raises(ZeroDivisionError):
        future.result()


def learned_bytes(executor, tmp_path, name) -> bytes:
    config = small_config(episodes=400)
    policy = ActorCritic(config, small_runner()).run(executor, batch=24)
    path = tmp_path / name
    policy.save(path)
    return path.read_bytes()


def test_one_worker_two_workers_and_dask_learn_the_same_policy(tmp_path):
    with make_executor(1) as ex:
        assert isinstance(ex, SerialExecutor) and slots(ex) == 1
        serial = learned_bytes(ex, tmp_path, "serial.json")
    with make_executor(2) as ex:
        assert slots(ex) == 2
        assert learned_bytes(ex, tmp_path, "pool.json") == serial
        expected = os.environ.get("OPENBLAS_NUM_THREADS", "1")
        assert ex.submit(os.getenv, "OPENBLAS_NUM_THREADS").result() == expected  # no BLAS thread pools
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        with warnings.catch_warnings():
            warnings.simplefilter("error", LmslamWarning)  # single-threaded workers: nothing to warn of
            with dask_executor(cluster) as ex:
                assert slots(ex) == 2  # the cluster's worker threads, whatever this machine's cores
                assert learned_bytes(ex, tmp_path, "dask.json") == serial


def test_dask_workers_with_several_threads_are_warned_of():
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=3, processes=False, dashboard_address=":0") as cluster:
        with pytest.warns(LmslamWarning, match=r"run 3 threads each.*--nthreads 1"):
            with dask_executor(cluster) as ex:
                assert slots(ex) == 3
    with ThreadPoolExecutor(2) as pool:
        assert slots(pool) == default_workers()  # an executor that does not say: one task per core


class CountingPool(ThreadPoolExecutor):
    """A pool that counts what it was given."""

    submitted = 0

    def submit(self, fn, /, *args, **kwargs):
        self.submitted += 1
        return super().submit(fn, *args, **kwargs)


def test_the_next_batch_is_in_flight_while_one_is_folded_and_a_new_actor_throws_it_away(tmp_path):
    config = small_config(episodes=400)
    with CountingPool(2) as pool:
        learner = ActorCritic(config, small_runner())
        learner.learn_batch(pool, 24)
        assert learner.state.episode == 24 and pool.submitted == 48  # 24 folded, 24 more kept running
        policy = learner.run(pool, batch=24)
    st = learner.state
    assert st.generation >= 2 and st.wasted > 0  # each new actor threw away episodes run by the old one
    assert pool.submitted == st.episode + st.wasted  # every episode folded in or counted as thrown away
    policy.save(tmp_path / "pool.json")
    ActorCritic(config, small_runner()).run(SerialExecutor(), batch=24).save(tmp_path / "serial.json")
    assert (tmp_path / "pool.json").read_bytes() == (tmp_path / "serial.json").read_bytes()


def test_workers_and_scheduler_exclude_each_other():
    with pytest.raises(ConfigError, match="workers"):
        with make_executor(2, "tcp://127.0.0.1:1"):
            pass
    with pytest.raises(ConfigError, match="workers"):
        with make_executor(0):
            pass


def test_far_more_workers_than_cores_are_warned_of(monkeypatch):
    """--workers 1000 started as many processes, each loading gtsam and the environment, without a word."""
    from lmslam.learn import executors

    monkeypatch.setattr(executors, "default_workers", lambda: 2)
    with pytest.warns(LmslamWarning, match="^5 worker processes on 2 cores: they only compete"):
        with make_executor(5):
            pass
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with make_executor(4):  # twice the cores: some do that on purpose
            pass


def test_a_malformed_scheduler_address_is_a_config_error():
    pytest.importorskip("dask.distributed")
    with pytest.raises(ConfigError, match="'scheduler': not a scheduler address"):
        with make_executor(None, "notanaddress"):
            pass


def test_as_finished_runs_a_serial_call_only_when_the_caller_asks_for_it():
    """So a driver with one worker journals each run before the next starts (a kill loses only one)."""
    from lmslam.learn.executors import as_finished

    ran: list[int] = []
    finished = as_finished(SerialExecutor(), [(ran.append, (i,)) for i in range(3)])
    assert ran == []
    assert next(finished)[0] == 0 and ran == [0]
    assert [i for i, _ in finished] == [1, 2] and ran == [0, 1, 2]
    with make_executor(2) as pool:
        got = {i: f.result() for i, f in as_finished(pool, [(pow, (2, i)) for i in range(6)])}
    assert got == {i: 2**i for i in range(6)}



def test_stopping_a_pool_silences_only_the_error_of_failing_a_cancelled_future(monkeypatch):
    """Ctrl-C cancels the calls not started and ends the workers; on Python < 3.12 the pool's manager
    thread may then fail a cancelled future and raise InvalidStateError, a traceback after the one-line
    message (4 of 8 SIGTERMs of a 2-worker `lmslam simulate` printed one). Other thread errors still show."""
    seen = []
    monkeypatch.setattr(threading, "excepthook", lambda args: seen.append(args.exc_type))
    pool = _Pool(2, multiprocessing.get_context("forkserver"))
    pool.submit(time.sleep, 5.0)
    pool.stop_workers()
    quiet = threading.excepthook
    _Pool(2, multiprocessing.get_context("forkserver")).stop_workers()
    assert threading.excepthook is quiet  # a second stop does not wrap the hook again
    for kind in (InvalidStateError, ValueError):
        threading.excepthook(SimpleNamespace(exc_type=kind))
    assert seen == [ValueError]


def test_leaving_as_finished_early_cancels_the_calls_not_started():
    ran: list[int] = []

    def call(i: int) -> int:
        time.sleep(0.1)  # long beside the main thread's two steps, on a loaded machine too
        ran.append(i)
        return i

    with ThreadPoolExecutor(1) as pool:
        finished = as_finished(pool, [(call, (i,)) for i in range(20)])
        next(finished)
        finished.close()
    assert len(ran) <= 3  # the one finished, and the one or two started meanwhile


def test_workers_get_one_blas_thread_unless_the_user_chose_a_number(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    with _single_threaded_children():
        assert os.environ["OMP_NUM_THREADS"] == os.environ["MKL_NUM_THREADS"] == "1"
        assert os.environ["OPENBLAS_NUM_THREADS"] == "3"
    assert "OMP_NUM_THREADS" not in os.environ and "MKL_NUM_THREADS" not in os.environ
    assert os.environ["OPENBLAS_NUM_THREADS"] == "3"


def _warnings_shown(category):
    """How many warnings of ``category`` raised here are shown (in a pool worker: by its filter)."""
    with warnings.catch_warnings(record=True) as shown:
        warnings.warn("about an input", category, stacklevel=1)
    return len(shown)


def test_pool_workers_leave_the_toolkits_warnings_to_the_parent():
    """The parent read the inputs first and warned; a worker reading them again must not repeat it."""
    with make_executor(2) as pool:
        assert isinstance(pool, _Pool)
        assert pool.submit(_warnings_shown, LmslamWarning).result() == 0
        assert pool.submit(_warnings_shown, UserWarning).result() == 1  # another library's: shown


class FakeClient:
    """What `dask_executor` and `ClusterExecutor` ask of a Dask client."""

    def __init__(self, address=None, timeout=None, nthreads=None) -> None:
        self._nthreads = {} if nthreads is None else nthreads
        self.closed = False

    def get_executor(self, pure):
        return SerialExecutor()

    def nthreads(self):
        return self._nthreads

    def close(self) -> None:
        self.closed = True


def test_a_cluster_with_no_worker_yet_has_one_slot():
    assert slots(ClusterExecutor(FakeClient())) == 1  # tasks wait for the workers that join later
    assert slots(ClusterExecutor(FakeClient(nthreads={"a": 1, "b": 2}))) == 3


def test_every_dask_worker_with_more_than_one_thread_is_warned_of_naming_three(monkeypatch):
    distributed = pytest.importorskip("dask.distributed")
    workers = {f"tcp://w{i}": 2 for i in range(5)} | {"tcp://single": 1}
    monkeypatch.setattr(distributed, "Client", lambda address, timeout: FakeClient(nthreads=workers))
    with pytest.warns(LmslamWarning, match=r"worker\(s\) tcp://w0, tcp://w1, tcp://w2, \.\.\. run 2 threads"):
        with dask_executor("tcp://127.0.0.1:1") as ex:
            assert slots(ex) == 11


def test_pool_workers_leave_ctrl_c_to_the_parent_which_then_ends_them_without_waiting(monkeypatch):
    monkeypatch.setattr(threading, "excepthook", threading.excepthook)  # stop_workers wraps it
    start = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        with make_executor(2) as ex:
            assert ex.submit(signal.getsignal, signal.SIGINT).result() == signal.SIG_IGN
            ex.submit(time.sleep, 60.0)
            raise KeyboardInterrupt
    assert time.perf_counter() - start < 30.0  # the sleeping worker was ended, not waited for


class _HoldsALambda:
    def __init__(self) -> None:
        self.rule = lambda step: step % 10 == 0


def test_a_task_that_cannot_be_sent_to_the_workers_is_one_error_at_submission() -> None:
    """Not the pool feeder thread's traceback later: a policy of one's own holding a lambda, say."""
    why = (r"^cannot send a task to the worker processes \(AttributeError: Can't pickle local object "
           r"'_HoldsALambda\.__init__\.<locals>\.<lambda>'\)")
    with make_executor(2) as pool:
        with pytest.raises(LmslamError, match=why):
            pool.submit(repr, _HoldsALambda())
        assert pool.submit(abs, -3).result() == 3  # the pool still works
