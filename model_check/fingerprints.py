"""64-bit state fingerprints: the hash, a compact numpy store of sorted runs, and TLC's collision estimates.

In fingerprint mode the visited set keeps 8 bytes per distinct state instead of the state: two
distinct states whose fingerprints collide are merged, so the search may miss states (never
report a false violation: every reported trace is re-executed). The probability is printed with
every verdict, as TLC does.

The hash. Python's `hash`, measured fastest by far (0.3 us for a packed HotStuff state, against
9 us for blake2b over a marshal encoding), is deterministic for ints, tuples, frozensets, bools,
None and frozen dataclasses and NamedTuples of them; for str and bytes it depends on
PYTHONHASHSEED (set it for byte-identical tables; the counts differ only if a collision does).
Ints are reduced modulo a 63-bit prime P instead of Python's 2**61 - 1, under which 2**61 and 1
collide: packed bit fields would collide systematically (P has no such small power of two).
Every value is then multiplied by an odd constant modulo 2**64 (a bijection: no new collision)
so that fingerprints spread over the whole range, which TLC's "actual fingerprints" estimate needs.

The store. Sorted runs of uint64 (a log-structured merge): a batch of fingerprints is looked up
with one `searchsorted` per run and the new ones appended as a run; runs merge while the last
is at least a quarter of the one before, so there are at most about log4(N / batch) runs. Chosen
over numpy open addressing for memory: 8 bytes per state between merges, where a doubling table
at load 0.375 to 0.75 holds 11 to 21; lookups cost a few binary searches per state, in C, well
below a state's successor computation in Python (benchmarks/engine.py measures both modes).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable

import numpy as np

# A prime below 2**63, no small power of two near a multiple of it (see the module docstring).
INT_MODULUS = 0x7A3B9C1D5E2F4A3F
SPREAD = np.uint64(0x9E3779B97F4A7C15)  # odd: multiplication modulo 2**64 is a bijection
TWO_64 = 2.0**64
MERGE_RATIO = 4


def hash_function(sample: Hashable) -> Callable[[Hashable], int]:
    """The function that turns a visited-set key into a signed 64-bit int, chosen by the type of a
    sample key (keys of one model have one type): ints modulo INT_MODULUS (`key % INT_MODULUS`, as
    a bound builtin: no Python frame per call), anything else by `hash`."""
    if type(sample) is int:
        return INT_MODULUS.__rmod__
    return hash


def spread(signed: Iterable[int], count: int | None = None) -> np.ndarray:
    """Signed 64-bit hash values (what `hash_function` returns) as spread uint64 fingerprints;
    `count` says how many an iterator gives (default: len(signed))."""
    values = np.fromiter(signed, dtype=np.int64, count=len(signed) if count is None else count).view(np.uint64)
    values *= SPREAD
    return values


def fingerprint_of(key: Hashable, hasher: Callable[[Hashable], int] | None = None) -> int:
    """One key's fingerprint, as a Python int (what the store holds for it)."""
    hasher = hasher or hash_function(key)
    return int(spread([hasher(key)])[0])


MERGE_BLOCK = 1 << 16  # fingerprints merged at a time: the merge's scratch, 2 blocks (1 MB)


def merge_into(merged: np.ndarray, size: int, last: np.ndarray, block: int = MERGE_BLOCK) -> None:
    """Merge the sorted `last` into the sorted merged[:size], making merged (of size + last.size)
    sorted, in place, from the top down a block at a time. Each step takes the `block` largest of
    what is left of both: they fill the top of what is left of `merged`, above every element of
    merged[:size] still unread, so nothing unread is overwritten. The scratch is two blocks, where
    sorting the whole array (timsort merging two runs) would take up to half of it: a merge of the
    last two runs was the search's memory peak in fingerprint mode. Values are unique."""
    unread, left, out = size, last.size, size + last.size
    if left and (not size or merged[size - 1] < last[0]):
        merged[size:] = last  # everything new is above everything stored
        return
    while left:  # once `last` is all placed, merged[:unread] is where it belongs
        take = min(block, out)
        ours, theirs = merged[max(0, unread - take):unread], last[max(0, left - take):left]
        both = np.concatenate((ours, theirs))  # a copy: `ours` may be overwritten below
        both.sort(kind="stable")  # two sorted runs: timsort merges them in linear time
        top = both[-take:]
        from_ours = ours.size - int(np.searchsorted(ours, top[0]))
        merged[out - take:out] = top
        unread -= from_ours
        left -= take - from_ours
        out -= take


class FingerprintSet:
    """A set of uint64 fingerprints in sorted runs (see the module docstring). Batches go in whole:
    `absent` says which of a sorted, duplicate-free batch are new, `add` stores new ones."""

    def __init__(self) -> None:
        self.runs: list[np.ndarray] = []
        self.count = 0

    def __len__(self) -> int:
        return self.count

    @property
    def nbytes(self) -> int:
        return sum(run.nbytes for run in self.runs)

    def absent(self, batch: np.ndarray) -> np.ndarray:
        """A boolean mask over `batch` (sorted, unique uint64): True where not stored."""
        fresh = np.ones(batch.size, dtype=bool)
        for run in self.runs:
            where = np.searchsorted(run, batch)
            np.minimum(where, run.size - 1, out=where)
            fresh &= run[where] != batch
        return fresh

    def add(self, batch: np.ndarray) -> None:
        """Store `batch`: sorted, unique and disjoint from what is stored (`absent` said so)."""
        if not batch.size:
            return
        self.runs.append(np.array(batch, dtype=np.uint64))
        self.count += batch.size
        runs = self.runs
        while len(runs) > 1 and runs[-1].size * MERGE_RATIO >= runs[-2].size:
            self._merge_last_two()

    def compact(self) -> np.ndarray:
        """Merge every run into one (sorted), in place as `add` merges, and return it."""
        while len(self.runs) > 1:
            self._merge_last_two()
        return self.runs[0] if self.runs else np.empty(0, dtype=np.uint64)

    def _merge_last_two(self) -> None:
        runs = self.runs
        last = runs.pop()
        merged = runs.pop()
        size = merged.size
        # Grown in place (realloc: for a large array the pages are remapped, not copied), so a
        # merge holds the larger run once, not twice as a concatenation would.
        merged.resize(size + last.size, refcheck=False)
        merge_into(merged, size, last)
        del last
        runs.append(merged)

    def __contains__(self, fingerprint: int) -> bool:
        return not self.absent(np.array([fingerprint], dtype=np.uint64))[0]


def optimistic_collision_probability(distinct: int, generated: int) -> float:
    """TLC's "calculated (optimistic)" estimate: each of the `generated - distinct` lookups that
    found a stored fingerprint could have been a collision with any of the `distinct` stored ones."""
    return distinct * max(generated - distinct, 0) / TWO_64


def actual_collision_probability(store: FingerprintSet, chunk: int = 1 << 20) -> float | None:
    """TLC's estimate "based on the actual fingerprints": 1 / the smallest gap between two stored
    fingerprints (Broder's rule of thumb); None with fewer than two."""
    fingerprints = store.compact()
    if fingerprints.size < 2:
        return None
    # differences taken `chunk` at a time: np.diff of them all would copy the store
    gap = min(int(np.diff(fingerprints[start:start + chunk + 1]).min())
              for start in range(0, fingerprints.size - 1, chunk))
    return 1.0 / gap if gap else 1.0


def collision_report(distinct: int, generated: int, store: FingerprintSet | None) -> dict:
    """The figures printed with a verdict in fingerprint mode (exact mode: None)."""
    if store is None:
        return {"fingerprint": "exact", "collision_probability": None}
    return {"fingerprint": "64", "collision_probability": {
        "optimistic": optimistic_collision_probability(distinct, generated),
        "actual_fingerprints": actual_collision_probability(store),
    }}


def state_fingerprinter(model_key: Callable[[Hashable], Hashable] | None, sample: Hashable) -> Callable[[Hashable], int]:
    """state -> its 64-bit fingerprint as a Python int, one state at a time (what a dict-backed
    search stores); `model_key` is the model's own `fingerprint` (None: the state itself)."""
    hasher = hash_function(sample if model_key is None else model_key(sample))
    multiplier, mask = int(SPREAD), 2**64 - 1
    if model_key is None:
        return lambda state: (hasher(state) * multiplier) & mask
    return lambda state: (hasher(model_key(state)) * multiplier) & mask


def store_of(fingerprints) -> FingerprintSet:
    """A FingerprintSet holding the given distinct fingerprints (Python ints)."""
    store = FingerprintSet()
    values = np.fromiter(fingerprints, dtype=np.uint64)
    values.sort()
    store.add(values)
    return store


def holds_strings(value: object, depth: int = 4) -> bool:
    """Whether a state holds str or bytes (looked for down to `depth` levels of containers and dataclasses)."""
    if isinstance(value, (str, bytes)):
        return True
    if depth <= 0:
        return False
    if isinstance(value, (tuple, list, frozenset, set)):
        return any(holds_strings(item, depth - 1) for item in value)
    if isinstance(value, dict):
        return any(holds_strings(k, depth - 1) or holds_strings(v, depth - 1) for k, v in value.items())
    fields = getattr(value, "__dataclass_fields__", None)
    if fields is not None:
        return any(holds_strings(getattr(value, name), depth - 1) for name in fields)
    return False


def seed_dependent(model) -> bool:
    """Whether this model's fingerprints vary with PYTHONHASHSEED: hash randomization is on and an
    initial state (or its key from the model's `fingerprint`) holds strings."""
    import sys

    if not sys.flags.hash_randomization:
        return False
    key = getattr(model, "fingerprint", None)
    return any(holds_strings(state if key is None else key(state)) for state in model.initial_states())
