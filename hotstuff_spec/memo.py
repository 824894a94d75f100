"""Validation memos, the one opt-in layer: the replica's checks, remembering what they found valid.

A replica checks delivered values through its `Config.validation`: `validation.PLAIN` checks each
value in full, every time. Drivers that deliver the same values over and over (the model checker,
Twins, the fuzzers and the swarm, through `adversaries.scenario.Scenario.config`) opt into
`MEMOISED` instead: one broadcast proposal reaches every replica, and the votes and NEW-VIEWs after
it carry the same block and QC objects, so each is checked in full once, and each ancestry is
walked once, not once per message. The answers and the errors raised are exactly the plain
checks' (tests/hotstuff_spec/test_memo.py holds the two to it).

- Structural validity of an ancestry is a fact about block content, so well-formed blocks are
  remembered by block id.
- A block or QC object found valid is remembered by identity (`id()`), with the replicas and
  quorum it was checked against; holding the value keeps its id from being reused while the entry
  exists. Identity here is a key of the memo only: a miss just checks the value in full.

Memos are bounded (cleared wholesale when full, which only costs rechecking) and never leave the
process: `MEMOISED` pickles by name, so a worker process uses its own.
"""

from __future__ import annotations

from .safety_rules import Rules
from .types import Block
from .validation import Validation, check_ancestry, check_block_shape, check_qc


class MemoisedValidation(Validation):
    """The plain checks, skipping what this memo has seen pass."""

    __slots__ = ("limit", "_well_formed", "_valid")

    def __init__(self, limit: int = 1 << 16) -> None:
        self.limit = limit
        self._well_formed: dict[str, None] = {}  # ids of blocks whose ancestry is well-formed
        self._valid: dict[int, tuple[object, tuple, int | None]] = {}  # id(value) -> (value, replicas, quorum)

    def __reduce__(self) -> str:
        return "MEMOISED"  # pickled by name: a memo keyed by id() means nothing in another process

    def ancestry(self, block: Block) -> None:
        well_formed = self._well_formed
        visited = check_ancestry(block, well_formed)
        if len(well_formed) > self.limit:
            well_formed.clear()
        well_formed.update(dict.fromkeys(visited))

    def block_shape(self, config, block: object) -> None:
        replicas = config.replicas
        entry = self._valid.get(id(block))
        if entry is None or entry[0] is not block or entry[2] is not None or not (entry[1] is replicas or entry[1] == replicas):
            check_block_shape(config, block, self)
            self._remember_valid(block, replicas, None)

    def qc(self, config, rules: Rules, qc: object) -> None:
        quorum = rules.quorum_size(config.n, config.f)
        replicas = config.replicas
        entry = self._valid.get(id(qc))
        if entry is None or entry[0] is not qc or entry[2] != quorum or not (entry[1] is replicas or entry[1] == replicas):
            check_qc(config, rules, qc, self)
            self._remember_valid(qc, replicas, quorum)

    def _remember_valid(self, value: object, replicas: tuple, quorum: int | None) -> None:
        if len(self._valid) > self.limit:
            self._valid.clear()
        self._valid[id(value)] = (value, replicas, quorum)


MEMOISED = MemoisedValidation()
