"""Two-phase commit on packed int states: the same state graph as examples/two_phase_commit.py, faster to explore.

A state is one int: four bits per resource manager r, at bit 4r up,

- 2 bits its state: 0 working, 1 prepared, 2 committed, 3 aborted;
- 1 bit: its Prepared message was sent;
- 1 bit: the coordinator received it (r is in `prepared`);

then 2 bits for the coordinator: 0 init, 1 committed, 2 aborted. The plain model's Commit and
Abort messages are not stored: each is sent exactly when the coordinator decides, so "Commit
sent" is "coordinator committed" (the encoding stays a bijection with the plain states; `decode`
gives them back). Every action sets or clears fixed bits, so an action carries its masks and
`next_state` is `(state & keep) | put`. A resource manager's enabled actions depend only on its
four bits and the coordinator's, so `actions` reads them from tables built once, one per group
of three resource managers (12 bits) and coordinator state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from model_check.engine import Property

WORKING, PREPARED, COMMITTED, ABORTED = range(4)
RM_NAMES = ("working", "prepared", "committed", "aborted")
TM_INIT, TM_COMMITTED, TM_ABORTED = range(3)
TM_NAMES = ("init", "committed", "aborted")
BITS_PER_RM, SENT, RECEIVED = 4, 4, 8  # SENT and RECEIVED: the bits within a resource manager's four
RMS_PER_TABLE = 3


@dataclass(frozen=True, slots=True)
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
        tm_shift = BITS_PER_RM * n
        everything = (1 << (tm_shift + 2)) - 1

        def action(name, rm, clear, put):
            return PackedAction(name, rm, everything & ~clear, put)

        tm_commit = action("TMCommit", None, 3 << tm_shift, TM_COMMITTED << tm_shift)
        tm_abort = action("TMAbort", None, 3 << tm_shift, TM_ABORTED << tm_shift)
        # per rm and coordinator state: its enabled actions, indexed by its four bits
        per_rm = []
        for rm in range(n):
            at = BITS_PER_RM * rm
            receive = action("TMRcvPrepared", rm, 0, RECEIVED << at)
            prepare = action("RMPrepare", rm, 3 << at, (PREPARED | SENT) << at)
            choose_abort = action("RMChooseToAbort", rm, 3 << at, ABORTED << at)
            commit = action("RMRcvCommit", rm, 3 << at, COMMITTED << at)
            abort = action("RMRcvAbort", rm, 3 << at, ABORTED << at)
            by_tm = []
            for tm in range(3):
                table = []
                for bits in range(16):
                    rm_state, sent, received = bits & 3, bits & SENT, bits & RECEIVED
                    enabled = []  # in the plain model's order, so traces match it
                    if tm == TM_INIT and sent and not received:
                        enabled.append(receive)
                    if rm_state == WORKING:
                        enabled += [prepare, choose_abort]
                    if tm == TM_COMMITTED and rm_state != COMMITTED:
                        enabled.append(commit)
                    if tm == TM_ABORTED and rm_state != ABORTED:
                        enabled.append(abort)
                    table.append(tuple(enabled))
                by_tm.append(table)
            per_rm.append(by_tm)
        # groups of RMS_PER_TABLE resource managers: (shift, mask, table per coordinator state)
        groups = []
        for first in range(0, n, RMS_PER_TABLE):
            members = range(first, min(first + RMS_PER_TABLE, n))
            width = BITS_PER_RM * len(members)
            tables = []
            for tm in range(3):
                table = []
                for bits in range(1 << width):
                    table.append(sum((per_rm[rm][tm][(bits >> (BITS_PER_RM * (rm - first))) & 15] for rm in members), ()))
                tables.append(tuple(table))
            groups.append((BITS_PER_RM * first, (1 << width) - 1, tables))
        state_low_bits = sum(1 << (BITS_PER_RM * rm) for rm in range(n))
        # Bound once: frozen dataclasses take them through object.__setattr__.
        for name, value in (("_tm_shift", tm_shift), ("_tm_commit", tm_commit), ("_tm_abort", tm_abort),
                            ("_groups_by_tm", tuple(tuple((shift, mask, tables[tm]) for shift, mask, tables in groups)
                                                    for tm in range(3))),
                            ("_received", state_low_bits * RECEIVED), ("_state_low_bits", state_low_bits)):
            object.__setattr__(self, name, value)

    def initial_states(self):
        return [0]

    def actions(self, state):
        tm = state >> self._tm_shift
        if tm == TM_INIT:
            received = state & self._received
            if received == self._received or (self.commit_on_first_prepared and received):
                enabled = [self._tm_commit, self._tm_abort]
            else:
                enabled = [self._tm_abort]
        else:
            enabled = []
        for shift, mask, table in self._groups_by_tm[tm]:
            enabled += table[(state >> shift) & mask]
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
        high = (state >> 1) & self._state_low_bits
        low = state & self._state_low_bits
        return not (high & ~low and high & low)

    def someone_commits(self, state) -> bool:
        return bool((state >> 1) & ~state & self._state_low_bits)

    def all_decided(self, state) -> bool:
        return (state >> 1) & self._state_low_bits == self._state_low_bits

    def decode(self, state: int) -> tuple:
        """The plain model's (rm_states, tm_state, prepared, messages) for a packed state."""
        n = self.resource_managers
        nibbles = [(state >> (BITS_PER_RM * rm)) & 15 for rm in range(n)]
        rms = tuple(RM_NAMES[bits & 3] for bits in nibbles)
        tm = TM_NAMES[state >> self._tm_shift]
        prepared = frozenset(rm for rm, bits in enumerate(nibbles) if bits & RECEIVED)
        messages = {("Prepared", rm) for rm, bits in enumerate(nibbles) if bits & SENT}
        if tm == "committed":
            messages.add(("Commit",))
        if tm == "aborted":
            messages.add(("Abort",))
        return rms, tm, prepared, frozenset(messages)


if __name__ == "__main__":
    from model_check.engine import check

    for model in (PackedTwoPhaseCommit(3), PackedTwoPhaseCommit(3, commit_on_first_prepared=True)):
        result = check(model)
        verdict = "ok" if result.ok else f"violates {result.violations[0].property.name} in {len(result.violations[0].trace)} steps"
        print(f"{model}: {result.distinct_states} states, {result.transitions} transitions, {verdict}")
