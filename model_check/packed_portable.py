"""Packed HotStuff states that mean the same in every process: the one-process numbering, shared level by level.

`PackedHotStuffModel` numbers node states, envelopes, signature sets, submitted commands and the
adversary's states in discovery order, in per-process tables; which number a part gets decides
the order of a state's deliveries (and so which dead delivery the partial-order reduction picks,
hence the states explored), so a packed state cannot leave its process as it is. Here every
process numbers the parts exactly as the one-process search would, so a packed state is the
same tuple of ints everywhere, and the partitioned search of model_check/parallel.py runs on it
unchanged: same states, fingerprints, counts, keys and traces as `engine.check`.

How. The one-process search numbers a part when it first meets it: at the first step, in the
search's order (level, then the key: parent's rank and action index), whose outcome holds it, and
within a step in the order the spec builds it. A partition expands its parents in that order and
remembers steps only from its own, so a part new to the world is met first, in that process, at
the same step and in the same order within it. So, per level:

- each worker keeps its own tables (and every memo of `PackedHotStuffModel` over them), hands out
  local numbers as it expands, and records, for each part it numbered, the key of the step;
- the coordinator takes, of each part new to the world, its earliest (key, order within the
  step) over the workers, numbers the level's new parts in that order after those of the levels
  before (the one-process numbering), and tells every worker the shared number of each part it
  numbered, and the new parts the others found (every worker then knows every part);
- a worker translates its successors to shared numbers (deliveries sorted by them) before they
  are bucketed and fingerprinted, and the states it keeps to expand back to its own numbers, with
  the deliveries listed in the shared order: its `actions` and the reduction, which follow the
  order of the deliveries in flight, list them as the one-process search does.

A state travels as its shared-number tuple (about 60 bytes pickled: benchmarks/parallel.py); the
parts themselves travel once, at the level they appear (a few hundred node states in #249's 3.75
million states). Traces are rebuilt by the coordinator as TLC does (parent links, then the
actions re-executed, with its own tables kept in the shared order).

Not covered: the symmetry reduction (its representative compares node numbers, and a twin swap
numbers envelopes while canonicalising), liveness (the state graph) and FIFO networks.
"""

from __future__ import annotations

from collections.abc import Sequence

from hotstuff_spec.properties import Property as SpecProperty
from infrastructure.interning import Interner

from .engine import Trace, Violation
from .hotstuff import Bounds
from .packed import PackedHotStuffModel

TABLES = ("node_table", "envelope_table", "signature_table", "submitted_table", "adversary_table")
NODES, ENVELOPES, SIGNATURES, SUBMITTED, ADVERSARY = range(len(TABLES))
AFTER_EVERY_STEP = 1 << 62  # the key of a part numbered outside a step (never, for this model)


class RecordingInterner(Interner):
    """An Interner that records, for each object it numbers while `clock` is set, what the clock
    said (the partition's count of successors so far: the position of the step's key)."""

    __slots__ = ("created_at", "clock")

    def __init__(self) -> None:
        super().__init__()
        self.created_at: list[int] = []
        self.clock = None

    def number(self, obj) -> int:
        found = self.by_id.get(id(obj))
        if found is not None:
            return found
        before = len(self.objects)
        found = Interner.number(self, obj)
        if found == before and self.clock is not None:
            self.created_at.append(self.clock())
        return found

    __call__ = number


class _RecordingPackedModel(PackedHotStuffModel):
    state_table = RecordingInterner


class SharedNumberingModel:
    """The packed model of `scenario` for the partitioned search (see the module docstring).

    The engine's interface over the *local* states a partition expands (`actions`, `next_state`,
    the properties: those of `PackedHotStuffModel` over this process's tables), plus what
    model_check/parallel.py asks of a model that `shares_numbering`: `start_expansion`, `created`,
    `settle` (the coordinator), `adopt`, `shared_states`, `local_states` and `replay`. Initial
    states are numbered alike in every process (the tables are built the same way), so they are
    shared and local at once. `decode`, `decode_action`, `decode_trace` and `decode_violation`
    read the coordinator's traces back into the spec's objects."""

    shares_numbering = True
    portable_states = True

    def __init__(self, scenario, bounds: Bounds | None = None, properties: Sequence[SpecProperty] | None = None,
                 por: bool = False, monotone: bool = False):
        self.local = local = _RecordingPackedModel(scenario, bounds, properties)
        self.system, self.scenario, self.bounds, self.k = local.system, scenario, local.bounds, local.k
        self.spec_properties = local.spec_properties
        self.reduction = None
        if por:
            from .por import dead_delivery_reduction

            self.reduction = dead_delivery_reduction(local, monotone=monotone)
        self.actions, self.next_state, self.successor = local.actions, local.next_state, local.successor
        self.within_bounds, self.properties, self.initial_states = local.within_bounds, local.properties, local.initial_states
        for shortcut in ("all_hold_in", "all_hold_on_step"):
            if hasattr(local, shortcut):
                setattr(self, shortcut, getattr(local, shortcut))
        # what decides a (shared) state's partition: its node states alone; the property verdicts
        # each worker remembers are keyed by them, so they are met in one process, not in every one
        self.owner_part = slice(0, self.k)
        self.tables: list[RecordingInterner] = [getattr(local, name) for name in TABLES]
        # local number -> shared number, and back; alike at construction
        self.to_shared = [list(range(len(table))) for table in self.tables]
        self.to_local = [list(range(len(table))) for table in self.tables]
        self.settled = [len(table) for table in self.tables]  # local numbers below are shared
        # the coordinator's: per table, the shared numbering (objects, and object -> number)
        self.shared = [(list(table.objects), dict(table.by_value)) for table in self.tables]

    def share_memos(self, processes: int) -> None:
        self.local.share_memos(processes)

    # -- a worker, per level

    def start_expansion(self, keys: list) -> None:
        """Record the position in `keys` (the partition's successor keys) of every part numbered
        from now on: the step that met it."""
        for table in self.tables:
            table.clock = keys.__len__

    def created(self, keys) -> list[tuple[list[int], list]]:
        """Per table, the keys of the steps that numbered this level's new parts, and the parts."""
        count = len(keys)
        report = []
        for table, settled in zip(self.tables, self.settled):
            table.clock = None
            report.append(([int(keys[p]) if p < count else AFTER_EVERY_STEP for p in table.created_at], table.objects[settled:]))
        return report

    def adopt(self, answer: list[tuple[list[int], list[tuple[int, object]]]]) -> None:
        """Take the coordinator's answer: per table, the shared numbers of the parts numbered here
        this level (in order) and the (shared number, part) of those found elsewhere."""
        for t, (table, (mine, others)) in enumerate(zip(self.tables, answer)):
            to_shared, to_local = self.to_shared[t], self.to_local[t]
            to_shared.extend(mine)
            # new here (every part known before this level is known everywhere); an envelope's actions too
            number = self.local._envelope if t == ENVELOPES else table.number
            for shared, part in others:
                to_shared.append(shared)
                number(part)
            highest = max(to_shared[self.settled[t]:], default=-1)
            if highest >= len(to_local):
                to_local.extend([-1] * (highest + 1 - len(to_local)))
            for local in range(self.settled[t], len(table)):
                to_local[to_shared[local]] = local
            table.created_at.clear()
            self.settled[t] = len(table)

    def shared_states(self, states: list) -> list:
        """Local states (successors just computed here) in shared numbers, deliveries sorted."""
        k = self.k
        nodes, envelopes, signatures, submitted, adversary = [table.__getitem__ for table in self.to_shared]
        return [(*map(nodes, state[:k]), tuple(sorted(map(envelopes, state[k]))), signatures(state[k + 1]),
                 submitted(state[k + 2]), adversary(state[k + 3])) for state in states]

    def local_states(self, states: list) -> list:
        """Shared states in this process's numbers, the deliveries in the shared order (what
        `actions` and the reduction list them by); each node's timer view noted."""
        k, note = self.k, self.local._note
        nodes, envelopes, signatures, submitted, adversary = self.to_local
        positions = range(k)
        return [(*[note(i, nodes[state[i]]) for i in positions], tuple([envelopes[e] for e in state[k]]),
                 signatures[state[k + 1]], submitted[state[k + 2]], adversary[state[k + 3]]) for state in states]

    # -- the coordinator

    def settle(self, reports: list[list[tuple[list[int], list]]]) -> list[list]:
        """Number the level's new parts as the one-process search would (by the earliest key
        that met each, then its order within the step); per worker, the answer `adopt` takes."""
        answers: list[list] = [[] for _ in reports]
        for t, (objects, numbers) in enumerate(self.shared):
            first: dict = {}  # part -> (key, order within the worker's record)
            for report in reports:
                keys, parts = report[t]
                for order, (key, part) in enumerate(zip(keys, parts)):
                    if part in numbers:
                        continue
                    found = first.get(part)
                    if found is None or (key, order) < found:
                        first[part] = (key, order)
            start = len(objects)
            for part, _ in sorted(first.items(), key=lambda item: item[1]):
                numbers[part] = len(objects)
                objects.append(part)
            for answer, report in zip(answers, reports):
                mine = [numbers[part] for part in report[t][1]]
                known = set(mine)
                answer.append((mine, [(n, objects[n]) for n in range(start, len(objects)) if n not in known]))
        return answers

    def replay(self, root: tuple, indices: list[int]) -> Trace:
        """The trace from `root` (an initial state) taking the `indices`-th enabled action at each
        step, in the coordinator's own numbers (what `decode_trace` reads), each state's
        deliveries put in the shared order first, so that the indices mean what they meant."""
        local, reduction = self.local, self.reduction
        envelope_objects = local.envelope_table.objects
        shared_number = self.shared[ENVELOPES][1]
        flight_at = self.k

        def in_shared_order(state: tuple) -> tuple:
            flight = sorted(state[flight_at], key=lambda e: shared_number.get(envelope_objects[e], AFTER_EVERY_STEP))
            return (*state[:flight_at], tuple(flight), *state[flight_at + 1:])

        state, states, actions = root, [root], []
        for index in indices:
            state = in_shared_order(state)
            enabled = list(local.actions(state))
            action = (enabled if reduction is None else reduction(state, enabled))[index]
            state = local.next_state(state, action)
            states.append(state)
            actions.append(action)
        return Trace(states, actions)

    # -- reading the coordinator's traces

    def decode(self, packed: tuple):
        return self.local.decode(packed)

    def decode_action(self, action: int):
        return self.local.decode_action(action)

    def decode_trace(self, trace: Trace) -> Trace:
        return self.local.decode_trace(trace)

    def decode_violation(self, violation: Violation) -> Violation:
        return self.local.decode_violation(violation)


def shared_numbering_model(scenario, bounds, properties, por: bool, monotone: bool) -> SharedNumberingModel:
    """What every worker builds (model_check/parallel.py calls it with the spec's arguments)."""
    return SharedNumberingModel(scenario, bounds, properties, por, monotone)


REFERENCE = f"{__name__}:shared_numbering_model"
