"""Progress on stderr for long commands: a percentage and an ETA where the total is known, a rate elsewhere."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable

QUIET_HELP = "no progress on stderr"
PROGRESS_HELP = "progress on stderr even when it is not a terminal (by default it is shown on a terminal only)"


def add_progress_arguments(parser: argparse.ArgumentParser, quiet_help: str = QUIET_HELP) -> None:
    """--quiet and --progress, the same on every command that reports progress."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--quiet", action="store_true", help=quiet_help)
    group.add_argument("--progress", action="store_true", help=PROGRESS_HELP)


def progress_wanted(args: argparse.Namespace, stream=None) -> bool:
    """Progress is shown on a terminal, or anywhere with --progress; never with --quiet."""
    if getattr(args, "quiet", False):
        return False
    stream = sys.stderr if stream is None else stream
    return bool(getattr(args, "progress", False)) or stream.isatty()


def duration(seconds: float) -> str:
    """'45s', '3m05s', '2h01m': short enough for a progress line."""
    seconds = max(0, round(seconds))
    if seconds < 60:
        return f"{seconds}s"
    minutes, seconds = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes}m{seconds:02d}s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m"


class Meter:
    """Periodic progress lines on stderr: the first update, then at most one per `every` seconds.

    With a `total` (or a `fraction` passed to update, e.g. the share of a time budget spent):
    " 37.0% 1,234/3,336 scenarios, 12.0/s, ETA 2m55s" (the ETA once `every` seconds have passed);
    without one: "  1,234 runs, 12.0/s".
    """

    def __init__(self, enabled: bool, unit: str, total: int | None = None, every: float = 2.0,
                 stream=None, clock: Callable[[], float] = time.monotonic):
        self.enabled, self.unit, self.total, self.every = enabled, unit, total, every
        self.stream = sys.stderr if stream is None else stream
        self.clock = clock
        self.start = clock()
        self.last = float("-inf")  # the first update is shown at once

    def update(self, done: int, fraction: float | None = None, extra: str = "") -> None:
        if not self.enabled:
            return
        now = self.clock()
        if now - self.last < self.every:
            return
        self.last = now
        self.stream.write(self.line(done, now - self.start, fraction, extra) + "\n")
        self.stream.flush()

    def line(self, done: int, elapsed: float, fraction: float | None = None, extra: str = "") -> str:
        rate = f"{done / elapsed:,.1f}/s" if elapsed > 0 else "-/s"
        if fraction is None and self.total:
            fraction = done / self.total
        count = f"{done:,}/{self.total:,}" if self.total else f"{done:,}"
        if fraction is None:
            text = f"  {count} {self.unit}, {rate}"
        else:
            fraction = min(max(fraction, 0.0), 1.0)
            text = f"  {fraction:>5.1%} {count} {self.unit}, {rate}"
            if fraction > 0 and elapsed >= self.every:  # sooner, start-up costs would dominate the estimate
                text += f", ETA {duration(elapsed * (1 - fraction) / fraction)}"
        return text + (f", {extra}" if extra else "")
