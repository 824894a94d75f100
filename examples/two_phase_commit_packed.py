"""Two-phase commit on packed int states: the same state graph as examples/two_phase_commit.py, faster to explore.

A state is one int. For N resource managers, from the lowest bit up:

- 2 bits per resource manager: 0 working, 1 prepared, 2 committed, 3 aborted;
- 2 bits for the coordinator: 0 init, 1 committed, 2 aborted;
- N bits `prepared` (the RMs whose Prepared message the coordinator received);
- N bits, one per Prepared message sent.

The plain model's Commit and Abort messages are not stored: each is sent exactly when the
coordinator decides, so "Commit sent" is "coordinator committed" (the encoding stays a bijection
with the plain states; `decode` gives them back). Every action sets or clears fixed bits, so an
action carries its masks and `next_state` is `(state & keep) | put`; `actions` reads the enabled
ones from tables built once, per resource manager, indexed by the few bits that guard them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from model_check.engine import Property

WORKING, PREPARED, COMMITTED, ABORTED = range(4)
RM_NAMES = ("working", "prepared", "committed", "aborted")
TM_INIT, TM_COMMITTED, TM_ABORTED = range(3)
TM_NAMES = ("init", "committed", "aborted")


@dataclass(frozen=True)
class PackedAction:
    """What the plain model calls the action (name, and rm for a resource manager's), plus the
    masks that perform it. Equality and hashing see only the name and rm."""

    name: str
    rm: int | None
    keep: int = field(compare=False, repr=False)
    put: int = field(compare=False, repr=False)

    def plain(self) -> tuple:
        """The plain model's action tuple."""
        return (self.name,) if self.rm is None else (self.name, self.rm)


@dataclass(frozen=True)
class PackedTwoPhaseCommit:
    resource_managers: int = 3
    commit_on_first_prepared: bool = False  # the plain model's deliberately broken coordinator

    def __post_init__(self):
        n = self.resource_managers
        tm_shift, prepared_shift, sent_shift = 2 * n, 2 * n + 2, 3 * n + 2
        everything = (1 << (4 * n + 2)) - 1

        def action(name, rm, clear, put):
            return PackedAction(name, rm, everything & ~clear, put)

        tm_commit = action("TMCommit", None, 3 << tm_shift, TM_COMMITTED << tm_shift)
        tm_abort = action("TMAbort", None, 3 << tm_shift, TM_ABORTED << tm_shift)
        # per rm, its enabled actions keyed by (coordinator, rm state, Prepared sent, received): 48 keys
        per_rm = []
        for rm in range(n):
            rm_bits = 3 << (2 * rm)
            receive = action("TMRcvPrepared", rm, 0, 1 << (prepared_shift + rm))
            prepare = action("RMPrepare", rm, rm_bits, (PREPARED << (2 * rm)) | (1 << (sent_shift + rm)))
            choose_abort = action("RMChooseToAbort", rm, rm_bits, ABORTED << (2 * rm))
            commit = action("RMRcvCommit", rm, rm_bits, COMMITTED << (2 * rm))
            abort = action("RMRcvAbort", rm, rm_bits, ABORTED << (2 * rm))
            table = {}
            for tm in range(3):
                for rm_state in range(4):
                    for sent in (0, 1):
                        for received in (0, 1):
                            enabled = []  # in the plain model's order, so traces match it
                            if tm == TM_INIT and sent and not received:
                                enabled.append(receive)
                            if rm_state == WORKING:
                                enabled += [prepare, choose_abort]
                            if tm == TM_COMMITTED and rm_state != COMMITTED:
                                enabled.append(commit)
                            if tm == TM_ABORTED and rm_state != ABORTED:
                                enabled.append(abort)
                            table[_guard_key(tm, rm_state, sent, received)] = tuple(enabled)
            per_rm.append(table)
        all_prepared = (1 << n) - 1
        # The tables, bound once: frozen dataclasses take them through object.__setattr__.
        for name, value in (("_tm_shift", tm_shift), ("_prepared_shift", prepared_shift), ("_sent_shift", sent_shift),
                            ("_tm_commit", tm_commit), ("_tm_abort", tm_abort), ("_per_rm", tuple(per_rm)),
                            ("_all_prepared", all_prepared), ("_odd_bits", _every_other_bit(n))):
            object.__setattr__(self, name, value)

    def initial_states(self):
        return [0]

    def actions(self, state):
        n, tm_shift = self.resource_managers, self._tm_shift
        tm = (state >> tm_shift) & 3
        prepared = (state >> self._prepared_shift) & self._all_prepared
        sent = state >> self._sent_shift
        enabled = []
        if tm == TM_INIT:
            if prepared == self._all_prepared or (self.commit_on_first_prepared and prepared):
                enabled.append(self._tm_commit)
            enabled.append(self._tm_abort)
        tm_key = tm << 4
        for rm, table in zip(range(n), self._per_rm):
            enabled += table[tm_key | (((state >> (2 * rm)) & 3) << 2) | (((sent >> rm) & 1) << 1) | ((prepared >> rm) & 1)]
        return enabled

    def next_state(self, state, action):
        return (state & action.keep) | action.put

    def properties(self):
        return [
            Property.always("Consistent", self.consistent, lambda s: f"resource managers disagree: {self.decode(s)[0]}"),
            Property.sometimes("SomeoneCommits", self.someone_commits),
            Property.eventually("AllDecided", self.all_decided),
        ]

    def consistent(self, state) -> bool:
        """No resource manager commits while another aborts (committed is 0b10, aborted 0b11)."""
        high = (state >> 1) & self._odd_bits
        low = state & self._odd_bits
        return not (high & ~low and high & low)

    def someone_commits(self, state) -> bool:
        return bool((state >> 1) & ~state & self._odd_bits)

    def all_decided(self, state) -> bool:
        return (state >> 1) & self._odd_bits == self._odd_bits

    def decode(self, state: int) -> tuple:
        """The plain model's (rm_states, tm_state, prepared, messages) for a packed state."""
        n = self.resource_managers
        rms = tuple(RM_NAMES[(state >> (2 * rm)) & 3] for rm in range(n))
        tm = TM_NAMES[(state >> self._tm_shift) & 3]
        prepared = frozenset(rm for rm in range(n) if state >> (self._prepared_shift + rm) & 1)
        messages = {("Prepared", rm) for rm in range(n) if state >> (self._sent_shift + rm) & 1}
        if tm == "committed":
            messages.add(("Commit",))
        if tm == "aborted":
            messages.add(("Abort",))
        return rms, tm, prepared, frozenset(messages)


def _guard_key(tm: int, rm_state: int, sent: int, received: int) -> int:
    return (tm << 4) | (rm_state << 2) | (sent << 1) | received


def _every_other_bit(resource_managers: int) -> int:
    """0b0101...01: the low bit of each resource manager's two."""
    return int("01" * resource_managers, 2) if resource_managers else 0


if __name__ == "__main__":
    from model_check.engine import check

    for model in (PackedTwoPhaseCommit(3), PackedTwoPhaseCommit(3, commit_on_first_prepared=True)):
        result = check(model)
        verdict = "ok" if result.ok else f"violates {result.violations[0].property.name} in {len(result.violations[0].trace)} steps"
        print(f"{model}: {result.distinct_states} states, {result.transitions} transitions, {verdict}")
