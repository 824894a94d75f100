"""Long commands stop within seconds of Ctrl-C (SIGINT to the process group) or SIGTERM (to the main
process alone): they print what they had done, write nothing, leave no process behind and exit 130 or 143.

Each test starts the real CLI in its own session, with arguments that would run for minutes,
waits until it is at work (it has printed something and, with --jobs 2, its two workers exist),
signals it, and times the exit.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest

STOP_WITHIN_SECONDS = 5.0  # the aim is 2 s; the margin is for a loaded test machine
START_WITHIN_SECONDS = 60.0
GROUP_GONE_WITHIN_SECONDS = 3.0
VOTING = Path(__file__).resolve().parents[2] / "examples" / "byzantine_voting.py"

# command line, workers to wait for, partial summary expected on stdout ({signal} is SIGINT or SIGTERM)
LONG_RUNS = {
    "trials": (["trials", "--jobs", "2", "--n", "7", "--grid", "40x40", "--trials", "30", "--out", "out"], 2,
               r"STOPPED by {signal} after \d+ of 240 trials in [\d.]+ s; nothing written to out"),
    "check": (["check", "--views", "6"], 0,
              r"STOPPED by {signal} after [\d,]+ distinct states, [\d,]+ transitions, [\d,]+ at the bound, depth \d+"),
    "fuzz": (["fuzz", "--runs", "1000000", "--seed", "1"], 0,
             r"STOPPED by {signal} after \d+ runs \(\d+ steps\) in [\d.]+ s.*\nno violation in the runs done"),
    "model-check": (["model-check", f"{VOTING}:ByzantineVoting", "--workers", "2"], 2,
                    r"STOPPED by {signal}; no violation in the states explored, and no verdict\n.*stopped after [\d.]+ s: "
                    r"[\d,]+ transitions, [\d,]+ generated, [\d,]+ distinct, [\d,]+ left on queue, depth \d+"),
    "twins": (["twins", "--jobs", "2"], 2,
              r"STOPPED by {signal} after \d+ scenarios \(classes of 1502936, shard 0/1\) in [\d.]+ s.*unsafe 0, not live 0"),
}
SIGNALS = {"SIGINT to the group": signal.SIGINT, "SIGTERM to the main process": signal.SIGTERM}


class Output:
    """Everything a pipe delivers, read by a thread (progress lines end in \\r, not \\n)."""

    def __init__(self, pipe):
        self.chunks: list[bytes] = []
        self.thread = threading.Thread(target=self._read, args=(pipe,), daemon=True)
        self.thread.start()

    def _read(self, pipe) -> None:
        for chunk in iter(lambda: os.read(pipe.fileno(), 4096), b""):
            self.chunks.append(chunk)

    def text(self) -> str:
        self.thread.join(timeout=5)
        return b"".join(self.chunks).decode(errors="replace")


def group_members(group: int) -> list[int]:
    members = []
    for pid in psutil.pids():
        try:
            if os.getpgid(pid) == group:
                members.append(pid)
        except OSError:  # gone meanwhile
            pass
    return members


def wait_until(condition, seconds: float, what: str) -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"not within {seconds:g} s: {what}")
        time.sleep(0.05)


def stop_mid_run(arguments: list[str], workers: int, signal_it, cwd) -> tuple[subprocess.Popen, float, str, str]:
    """Start `hotswarm ARGUMENTS` in a session of its own, wait until it is at work, call
    signal_it(pid), and wait for the whole group to end: (process, seconds to exit, stdout, stderr)."""
    process = subprocess.Popen([sys.executable, "-m", "hotswarm.cli", *arguments], cwd=cwd, start_new_session=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    stdout, stderr = Output(process.stdout), Output(process.stderr)
    try:
        main = psutil.Process(process.pid)
        wait_until(lambda: stdout.chunks or stderr.chunks or process.poll() is not None, START_WITHIN_SECONDS, "any output")
        wait_until(lambda: process.poll() is not None or len(main.children()) >= workers, START_WITHIN_SECONDS,
                   f"{workers} worker processes")
        time.sleep(0.5)  # into the work
        assert process.poll() is None, f"ended before the signal: {stdout.text()} {stderr.text()}"
        sent = time.monotonic()
        signal_it(process.pid)
        process.wait(timeout=30)
        took = time.monotonic() - sent
        wait_until(lambda: not group_members(process.pid), GROUP_GONE_WITHIN_SECONDS, "the whole process group ended")
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    return process, took, stdout.text(), stderr.text()


def ctrl_c(pid: int) -> None:
    os.killpg(pid, signal.SIGINT)  # what Ctrl-C does: the workers get it too


@pytest.mark.parametrize("how", list(SIGNALS))
@pytest.mark.parametrize("command", list(LONG_RUNS))
def test_a_long_run_stops_promptly_with_a_partial_summary(command, how, tmp_path):
    arguments, workers, summary = LONG_RUNS[command]
    signum = SIGNALS[how]
    signal_it = ctrl_c if signum == signal.SIGINT else lambda pid: os.kill(pid, signum)
    process, took, out, err = stop_mid_run(arguments, workers, signal_it, tmp_path)
    name = signal.Signals(signum).name
    assert process.returncode == 128 + signum, (out, err)
    assert took < STOP_WITHIN_SECONDS, f"{command} took {took:.1f} s to stop"
    assert re.search(summary.format(signal=name), out), out
    assert f"hotswarm {command}: stopped by {name}" in err
    assert "Traceback" not in err, err
    assert [p.name for p in tmp_path.iterdir()] == [], "a stopped run writes nothing"


def test_a_second_ctrl_c_while_the_first_is_handled_still_ends_everything(tmp_path):
    def twice(pid: int) -> None:
        ctrl_c(pid)
        time.sleep(0.05)
        ctrl_c(pid)

    process, took, _, err = stop_mid_run(LONG_RUNS["twins"][0], 2, twice, tmp_path)
    assert process.returncode == 130, err
    assert took < STOP_WITHIN_SECONDS
    assert "Traceback" not in err, err
