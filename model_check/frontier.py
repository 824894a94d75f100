"""The BFS frontier of fingerprint mode: a level's states and numbers in order, in memory or spilled to disk in chunks.

In fingerprint mode the visited set keeps 14 bytes per state, but the frontier keeps the states
themselves (a packed HotStuff state is a tuple of a few hundred bytes), so a wide level can take
more memory than everything visited before it. Once the search's memory passes a threshold
(`spill_mb`, below `--max-memory`), each level being written goes to disk in chunks of
SPILL_CHUNK states (pickled, one file per chunk) instead, and is read back chunk by chunk, in
order, when its turn comes: the search visits the same states in the same order either way. The
files live in a temporary directory created on the first spill and removed when the search ends,
however it ends (the search closes it in a `finally`: a violation, a bound, Ctrl-C, SIGTERM).
"""

from __future__ import annotations

import os
import pickle
import shutil
import tempfile
from array import array
from collections.abc import Iterator
from pathlib import Path

SPILL_CHUNK = 65_536  # states per file once spilling: a few MB of tuples, 512 KiB of int states


class SpillDirectory:
    """Where spilled chunks go: a temporary directory under `parent` (None: the system's), made on
    first use; `close` removes it with whatever is left in it."""

    def __init__(self, parent: str | os.PathLike | None = None):
        self.parent = parent
        self.path: Path | None = None
        self.files = self.states = self.bytes = 0  # written, over the whole search

    def new_file(self) -> Path:
        if self.path is None:
            self.path = Path(tempfile.mkdtemp(prefix="hotswarm-frontier-", dir=self.parent))
        self.files += 1
        return self.path / f"chunk-{self.files:08d}.pickle"

    def close(self) -> None:
        if self.path is not None:
            shutil.rmtree(self.path, ignore_errors=True)
            self.path = None


class Level:
    """One BFS level: appended to (`states`, `ids`: the in-memory tail) while the level before it
    is expanded, then read back in order by `segments`. `spill` moves the tail to a file. Int
    states below 2**64 wait in an array of 8-byte words (a Python int takes 28 to 36 bytes and a
    list slot 8 more); `as_list` switches to a list when one does not fit."""

    def __init__(self, int_states: bool):
        self.states: array | list = array("Q") if int_states else []
        self.ids = array("I")
        self.files: list[Path] = []
        self.spilled = 0

    def __len__(self) -> int:
        return self.spilled + len(self.ids)

    def __bool__(self) -> bool:
        return len(self) > 0

    @property
    def int_states(self) -> bool:
        return isinstance(self.states, array)

    def as_list(self) -> None:
        """States from now on in a list (an int state too big for the array, or not an int)."""
        self.states = list(self.states)

    def spill(self, directory: SpillDirectory) -> None:
        """Write the in-memory tail to a new file of `directory` and start an empty one."""
        if not self.ids:
            return
        path = directory.new_file()
        with open(path, "wb") as file:
            pickle.dump((self.states, self.ids), file, protocol=pickle.HIGHEST_PROTOCOL)
        directory.states += len(self.ids)
        directory.bytes += path.stat().st_size
        self.files.append(path)
        self.spilled += len(self.ids)
        self.states = array("Q") if self.int_states else []
        self.ids = array("I")

    def segments(self) -> Iterator[tuple[array | list, array]]:
        """(states, ids) chunks in the order they were appended: the files (each removed once read),
        then the in-memory tail."""
        while self.files:
            path = self.files.pop(0)
            with open(path, "rb") as file:
                chunk = pickle.load(file)
            path.unlink()
            yield chunk
        yield self.states, self.ids
