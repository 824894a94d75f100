"""Stopping a long run on Ctrl-C or SIGTERM: the signal becomes a `Stopped` exception, workers leave it to their parent.

The CLI runs every command inside `stop_on_signals()`: the first SIGINT or SIGTERM raises `Stopped`
in the main thread, wherever it is. A loop that can say what it had done (states explored, runs,
trials, scenarios) wraps itself in `handing_back(...)`, which attaches that to the stop as
`stop.partial` and lets it propagate, so that a caller that does not look (an audit running many
checks) still stops. Executors start their workers with SIGINT ignored (Ctrl-C signals the whole
process group; the parent decides) and end them on a stop; `end_descendants` is the last sweep.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable, Iterator

import psutil  # imported now: a second signal may land while a lazy import of it is half done

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
END_GRACE_SECONDS = 1.0  # how long a terminated worker may take before it is killed


class Stopped(KeyboardInterrupt):
    """A stop asked from outside by SIGINT or SIGTERM. A KeyboardInterrupt, so that code written
    for Ctrl-C treats SIGTERM alike and `except Exception` lets both through. `partial` is what the
    interrupted loop handed back (see `handing_back`), or None."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum
        self.partial = None

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        """130 for SIGINT, 143 for SIGTERM: the shell's convention, 128 + the signal number."""
        return 128 + self.signum

    def __str__(self) -> str:
        return f"stopped by {self.name}"


_received: Stopped | None = None


def requested() -> Stopped | None:
    """The stop received inside `stop_on_signals()` so far, or None: what a cleanup consults to
    end workers at once rather than wait for their tasks."""
    return _received


def raise_if_stopped() -> None:
    """Raise the stop received so far, if any. Called before new work is handed out: a stop that
    landed in a finalizer (a generator closed by the collector), where Python ignores exceptions,
    is raised here instead of being lost while the run goes on."""
    if _received is not None:
        raise _received


def as_stopped(interrupt: KeyboardInterrupt) -> Stopped:
    """`interrupt` as a Stopped: a bare KeyboardInterrupt (raised without our handler) is a SIGINT."""
    if isinstance(interrupt, Stopped):
        return interrupt
    stop = Stopped(signal.SIGINT)
    stop.partial = getattr(interrupt, "partial", None)
    return stop


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Inside, SIGINT and SIGTERM raise `Stopped` in the main thread. A second signal while the
    first is being handled ends the process at once (its workers killed): a cleanup that hangs
    can still be stopped. Outside the main thread (where handlers cannot be set) nothing changes."""
    global _received
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handle(signum, frame) -> None:
        global _received
        if _received is None:
            _received = Stopped(signum)
            raise _received
        try:
            os.write(2, f"\n{signal.Signals(signum).name} again: ending now\n".encode())
            end_descendants(grace=0.0)
        finally:
            os._exit(128 + signum)

    previous = {signum: signal.signal(signum, handle) for signum in STOP_SIGNALS}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _received = None


@contextlib.contextmanager
def handing_back(partial: Callable[[], object]) -> Iterator[None]:
    """Around a loop: on a stop inside, attach `partial()` (what the loop had done) to the stop as
    `.partial` and let it propagate. An outer loop's hand-back replaces an inner one's."""
    try:
        yield
    except KeyboardInterrupt as stop:
        stop.partial = partial()
        raise


@contextlib.contextmanager
def on_stop(report: Callable[[Stopped], None]) -> Iterator[None]:
    """Around a command's work: on a stop inside, call `report(stop)` (print the partial summary,
    from `stop.partial` or the command's own counters), then let the stop propagate. Put it first
    in a `with` line, so that what comes after (an output directory, an executor) is undone first."""
    try:
        yield
    except KeyboardInterrupt as interrupt:
        report(as_stopped(interrupt))
        raise


# ----------------------------------------------------------------------------- worker processes


@contextlib.contextmanager
def signals_blocked(signals: tuple[int, ...] = STOP_SIGNALS) -> Iterator[None]:
    """Hold `signals` back in this thread while workers are started: processes (and threads)
    started inside inherit the block, so that a Ctrl-C cannot reach a worker before it ignores
    SIGINT. This process still sees a signal sent meanwhile, through another thread or on leaving."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    before = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)


def ignore_stop_signals_in_worker() -> None:
    """Initializer of a worker process: SIGINT, which Ctrl-C sends to the whole process group, is
    ignored (the parent decides what a stop means); SIGTERM ends the worker, as by default, even
    when it was forked from a parent whose handler raises `Stopped`."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "pthread_sigmask"):  # started inside signals_blocked: a SIGINT held back is discarded now
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


def end_processes(processes: list, grace: float = END_GRACE_SECONDS) -> None:
    """Terminate `processes` (multiprocessing.Process or psutil.Process), then kill those still
    alive after `grace` seconds."""
    for process in processes:
        with contextlib.suppress(Exception):  # already gone
            process.terminate()
    _kill_survivors(processes, grace)


def _kill_survivors(processes: list, grace: float) -> None:
    handles = []
    for process in processes:
        with contextlib.suppress(psutil.Error, ValueError, AttributeError):
            handles.append(process if isinstance(process, psutil.Process) else psutil.Process(process.pid))
    _, alive = psutil.wait_procs(handles, timeout=grace)
    for process in alive:
        with contextlib.suppress(psutil.Error):
            process.kill()
    psutil.wait_procs(alive, timeout=END_GRACE_SECONDS)
    for process in processes:  # reap multiprocessing's own handles, so that its exit hook finds them done
        join = getattr(process, "join", None)
        if join is not None and not isinstance(process, psutil.Process):
            with contextlib.suppress(Exception):
                join(timeout=0)


def end_descendants(grace: float = END_GRACE_SECONDS) -> None:
    """The last sweep of a stop: terminate every process this one started (and theirs), kill those
    left after `grace` seconds. multiprocessing's resource tracker is spared: it exits with this
    process, after releasing what workers left behind."""
    spared = {_resource_tracker_pid()}
    try:
        descendants = [p for p in psutil.Process().children(recursive=True) if p.pid not in spared]
    except psutil.Error:
        return
    if grace <= 0:
        for process in descendants:
            with contextlib.suppress(psutil.Error):
                process.kill()
        return
    end_processes(descendants, grace)


def _resource_tracker_pid() -> int | None:
    try:
        from multiprocessing import resource_tracker

        return resource_tracker._resource_tracker._pid  # no public accessor
    except (ImportError, AttributeError):
        return None
