"""One-shot Byzantine voting over packed int states: a model for `hotswarm model-check` and benchmarks/engine.py.

n nodes, the last f of them Byzantine, vote once for 0 or 1. An honest node broadcasts its vote;
a Byzantine node may send either value to each honest node (equivocation). An honest node that
has received a quorum (more than (n + f) / 2: 2f + 1 when n = 3f + 1) of votes for one value
decides it. Agreement: no two honest nodes decide differently (two quorums share more than f
nodes, so an honest one, who votes once). A smaller `quorum` breaks it.

A state is one int: per honest node 2 bits of vote (0 none, 1 + value), per (honest receiver,
sender) 2 bits of what was received, per honest node 2 bits of decision. An action is an int
too: kind * 4096 + a * 64 + b * 2 + value. `decode` shows a state by field (what
`hotswarm model-check` prints in a trace).

    hotswarm model-check examples.byzantine_voting:ByzantineVoting
    hotswarm model-check examples.byzantine_voting:broken --fingerprint 64
"""

from __future__ import annotations

from dataclasses import dataclass, field

from model_check.engine import Property

VOTE, DELIVER, EQUIVOCATE, DECIDE = range(4)
NAMES = {VOTE: "Vote", DELIVER: "Deliver", EQUIVOCATE: "Equivocate", DECIDE: "Decide"}


@dataclass(frozen=True)
class ByzantineVoting:
    n: int = 4
    f: int = 1
    quorum: int | None = None  # default (n + f) // 2 + 1
    offsets: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        honest = self.n - self.f
        votes = {i: 2 * i for i in range(honest)}
        received = {(j, i): 2 * (honest + j * self.n + i) for j in range(honest) for i in range(self.n)}
        decided = {j: 2 * (honest + honest * self.n + j) for j in range(honest)}
        object.__setattr__(self, "offsets", {"vote": votes, "received": received, "decided": decided})

    @property
    def honest(self) -> range:
        return range(self.n - self.f)

    @property
    def needed(self) -> int:
        return (self.n + self.f) // 2 + 1 if self.quorum is None else self.quorum

    def field(self, state: int, kind: str, key) -> int:
        return (state >> self.offsets[kind][key]) & 3

    def initial_states(self):
        return [0]

    def actions(self, state: int) -> list[int]:
        actions = []
        vote_at, received_at, decided_at = self.offsets["vote"], self.offsets["received"], self.offsets["decided"]
        votes = [(state >> vote_at[i]) & 3 for i in self.honest]
        for i in self.honest:
            if not votes[i]:
                actions += [VOTE * 4096 + i * 64, VOTE * 4096 + i * 64 + 1]
        for j in self.honest:
            got = [(state >> received_at[j, i]) & 3 for i in range(self.n)]
            for i in self.honest:
                if votes[i] and not got[i]:
                    actions.append(DELIVER * 4096 + i * 64 + j * 2)
            for b in range(self.n - self.f, self.n):
                if not got[b]:
                    actions += [EQUIVOCATE * 4096 + b * 64 + j * 2, EQUIVOCATE * 4096 + b * 64 + j * 2 + 1]
            if not (state >> decided_at[j]) & 3:
                for value in (0, 1):
                    if got.count(value + 1) >= self.needed:
                        actions.append(DECIDE * 4096 + j * 64 + value)
        return actions

    def next_state(self, state: int, action: int) -> int:
        kind, a, b, value = action >> 12, (action >> 6) & 63, (action >> 1) & 31, action & 1
        offsets = self.offsets
        if kind == VOTE:
            return state | (value + 1) << offsets["vote"][a]
        if kind == DELIVER:
            return state | ((state >> offsets["vote"][a]) & 3) << offsets["received"][b, a]
        if kind == EQUIVOCATE:
            return state | (value + 1) << offsets["received"][b, a]
        return state | (value + 1) << offsets["decided"][a]

    def is_terminal(self, state: int) -> bool:
        """Every run ends: when nothing is left to send, an undecided node has no quorum and never will."""
        return True

    def decisions(self, state: int) -> list[int]:
        return [d - 1 for j in self.honest if (d := self.field(state, "decided", j))]

    def properties(self):
        return [
            Property.always("Agreement", lambda s: len(set(self.decisions(s))) <= 1,
                            lambda s: f"honest nodes decided differently: {self.decisions(s)}"),
            Property.sometimes("SomeoneDecides", lambda s: bool(self.decisions(s))),
        ]

    def decode(self, state: int) -> dict:
        show = {0: "-", 1: "0", 2: "1"}
        shown = {f"vote[{i}]": show[self.field(state, "vote", i)] for i in self.honest}
        for j in self.honest:
            shown[f"received[{j}]"] = "".join(show[self.field(state, "received", (j, i))] for i in range(self.n))
        shown.update({f"decided[{j}]": show[self.field(state, "decided", j)] for j in self.honest})
        return shown

    def decode_action(self, action: int) -> str:
        kind, a, b, value = action >> 12, (action >> 6) & 63, (action >> 1) & 31, action & 1
        if kind in (VOTE, DECIDE):
            return f"{NAMES[kind]}(node {a}, {value})"
        return f"{NAMES[kind]}(from {a} to {b}" + (f", {value})" if kind == EQUIVOCATE else ")")


def broken() -> ByzantineVoting:
    """n = 4, f = 1 with a quorum of 2 instead of 3: two honest nodes can decide differently."""
    return ByzantineVoting(4, 1, quorum=2)
