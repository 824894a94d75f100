"""A signal becomes a Stopped exception carrying what the loop had done; executors end their workers
at once on a stop, and their workers leave SIGINT to the parent."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

import cloudpickle
import psutil
import pytest

from infrastructure.executors import DaskExecutor, ProcessExecutor, SerialExecutor
from infrastructure.json_files import write_json
from infrastructure.stopping import Stopped, as_stopped, handing_back, on_stop, requested, stop_on_signals

LONG_TASK_SECONDS = 60.0  # what a task would take if a stop waited for it

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # Dask workers cannot import this file


def _signal_soon(signum: int, after: float = 0.3, before=None) -> threading.Timer:
    def send() -> None:
        if before is not None:
            before()
        os.kill(os.getpid(), signum)

    timer = threading.Timer(after, send)
    timer.start()
    return timer


def _sleep_long(x: int) -> int:
    time.sleep(LONG_TASK_SECONDS)
    return x


def _stop_dispositions(_: int) -> tuple[bool, bool]:
    return signal.getsignal(signal.SIGINT) == signal.SIG_IGN, signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


def _square(x: int) -> int:
    return x * x


def test_a_stop_names_its_signal_and_the_shells_exit_code():
    interrupt, termination = Stopped(signal.SIGINT), Stopped(signal.SIGTERM)
    assert (interrupt.exit_code, termination.exit_code) == (130, 143)
    assert (str(interrupt), termination.name) == ("stopped by SIGINT", "SIGTERM")
    assert isinstance(termination, KeyboardInterrupt)  # code written for Ctrl-C handles SIGTERM alike
    assert not isinstance(termination, Exception)  # and `except Exception` lets it through


def test_a_bare_keyboard_interrupt_is_a_sigint_and_keeps_what_was_handed_back():
    interrupt = KeyboardInterrupt()
    interrupt.partial = [1, 2]
    stop = as_stopped(interrupt)
    assert (stop.signum, stop.partial) == (signal.SIGINT, [1, 2])
    assert as_stopped(stop) is stop


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_inside_raises_stopped_in_the_main_thread_and_the_handlers_come_back(signum):
    before = signal.getsignal(signum)
    with pytest.raises(Stopped) as raised, stop_on_signals():
        _signal_soon(signum, after=0.0)
        time.sleep(LONG_TASK_SECONDS)
    assert raised.value.signum == signum
    assert signal.getsignal(signum) is before
    assert requested() is None


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
@pytest.mark.parametrize("executor", [SerialExecutor(), ProcessExecutor(2)], ids=["serial", "pool"])
def test_a_stop_python_ignored_in_a_finalizer_is_raised_by_the_next_map(executor):
    """A consumer that drops an unfinished map (zip over it, a break) leaves its close to the
    collector, and Python ignores what a finalizer raises: the run would go on after the signal."""
    def unfinished():
        try:
            yield 1
        finally:
            time.sleep(LONG_TASK_SECONDS)  # a pool's shutdown, where the signal lands

    started = time.monotonic()
    with pytest.raises(Stopped) as raised, stop_on_signals():
        dropped = unfinished()
        next(dropped)
        _signal_soon(signal.SIGTERM, after=0.2)
        del dropped  # the stop is raised in the finalizer, and ignored there
        list(executor.map(_square, [1, 2, 3]))
    assert raised.value.signum == signal.SIGTERM
    assert time.monotonic() - started < LONG_TASK_SECONDS


def test_a_loop_hands_back_what_it_had_done_and_the_stop_goes_on():
    done: list[int] = []
    reported: list[Stopped] = []
    with pytest.raises(Stopped), stop_on_signals(), on_stop(reported.append), handing_back(lambda: list(done)):
        for step in range(1000):
            done.append(step)
            if step == 3:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(LONG_TASK_SECONDS)
    assert [stop.partial for stop in reported] == [[0, 1, 2, 3]]


def test_a_stop_while_a_pool_works_ends_its_workers_at_once():
    workers: list[psutil.Process] = []
    earlier = set(psutil.Process().children())  # a resource tracker, say, started by an earlier test

    def record_workers() -> None:
        workers.extend(set(psutil.Process().children()) - earlier)

    started = time.monotonic()
    with pytest.raises(Stopped), stop_on_signals():
        _signal_soon(signal.SIGTERM, after=1.0, before=record_workers)
        list(ProcessExecutor(2).map(_sleep_long, range(8)))
    assert time.monotonic() - started < LONG_TASK_SECONDS / 2
    assert len(workers) == 2
    assert not [w for w in workers if w.is_running() and w.status() != psutil.STATUS_ZOMBIE]


def test_pool_workers_ignore_sigint_and_end_on_sigterm():
    assert list(ProcessExecutor(2).map(_stop_dispositions, range(4))) == [(True, True)] * 4


def test_an_iterator_is_streamed_a_few_tasks_ahead_not_listed_whole():
    taken = []

    def tasks():
        for x in range(100):
            taken.append(x)
            yield x

    results = ProcessExecutor(2).map(_square, tasks())
    assert next(results) == 0
    assert len(taken) <= 2 * 4 + 1
    assert list(results) == [x * x for x in range(1, 100)]


def test_a_stop_mid_write_leaves_neither_the_file_nor_a_temporary(tmp_path, monkeypatch):
    def stopped(*_):
        raise Stopped(signal.SIGTERM)

    monkeypatch.setattr("pathlib.Path.replace", stopped)
    with pytest.raises(Stopped):
        write_json(tmp_path / "report.json", {"a": 1}, "report", OSError)
    assert list(tmp_path.iterdir()) == []


def test_a_stop_ends_a_local_dask_cluster_at_once():
    started = time.monotonic()
    with pytest.raises(Stopped), stop_on_signals(), DaskExecutor.local(2) as executor:
        workers = [psutil.Process(nanny.pid) for nanny in executor.cluster.workers.values()]
        _signal_soon(signal.SIGTERM, after=1.0)
        list(executor.map(_sleep_long, range(8)))
    assert time.monotonic() - started < LONG_TASK_SECONDS / 2
    assert len(workers) == 2
    assert not [w for w in workers if w.is_running() and w.status() != psutil.STATUS_ZOMBIE]
