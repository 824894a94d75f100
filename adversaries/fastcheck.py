"""Incremental checking of the spec's safety properties for long randomized runs.

`hotstuff_spec.properties.violations` re-checks every property over every honest node after every
step (Agreement over all pairs, the signature ledger per view), which dominates the cost of long
runs. `Judge` checks only what a step can have changed: the acting honest node (its commits
against one ledger of committed positions, its QC, its lock and log against the previous state)
and the signatures added in the step. Whenever it sees a failure it defers to `violations()` for
the official verdict (property and sentence), so its reports are exactly those of `run()`; it is
complete because every SAFETY property can only become false through such a change (submitted
commands and signatures only grow; other nodes' states are untouched by the step). With a property
list other than SAFETY it simply calls `violations()` every step.
"""

from __future__ import annotations

from hotstuff_spec import SAFETY, SystemModel, SystemState, violations
from hotstuff_spec.safety_rules import byzantine_quorum
from hotstuff_spec.system import Outcome


class Judge:
    def __init__(self, model: SystemModel, properties=SAFETY) -> None:
        self.model = model
        self.properties = tuple(properties)
        self.fast = self.properties == tuple(SAFETY)
        self.honest = frozenset(model.honest_nodes)
        self.faulty = model.faulty_identities
        self.quorum = byzantine_quorum(model.config.n, model.config.f)
        self.ledger: list = []  # committed block at each position, over all honest nodes
        self.by_view: dict[int, dict[str, set[int]]] = {}  # view -> block id -> signers
        self.seen_signatures = frozenset()

    def copy(self) -> Judge:
        """An independent judge in the same position (what it has seen so far), so that a run can
        be resumed from a remembered state more than once (Twins shared execution)."""
        twin = Judge.__new__(Judge)
        twin.__dict__.update(self.__dict__)
        twin.ledger = list(self.ledger)
        twin.by_view = {view: {block: set(signers) for block, signers in blocks.items()} for view, blocks in self.by_view.items()}
        return twin

    def step(self, before: SystemState, after: SystemState, outcome: Outcome) -> tuple[str, str] | None:
        """The first violated property (name, reason) after this step, or None."""
        if not self.fast:
            return self._official(before, after)
        if self._suspect(before, after, outcome):
            return self._official(before, after)
        return None

    def final(self, state: SystemState) -> tuple[str, str] | None:
        return None

    def _official(self, before, after):
        found = violations(self.model, after, before, self.properties)
        if found:
            return found[0][0].name, found[0][1]
        return None

    def _suspect(self, before: SystemState, after: SystemState, outcome: Outcome) -> bool:
        bad = False
        node = outcome.node
        if node is not None and node in self.honest and after.nodes[node] is not before.nodes[node]:
            old, new = before.nodes[node], after.nodes[node]
            if new.locked.view < old.locked.view:
                bad = True
            qc = new.qc_high
            if qc is not old.qc_high and qc.view > 0 and len(set(qc.voters)) < self.quorum:
                bad = True
            if new.committed is not old.committed:
                bad |= self._commits(old.committed, new.committed, after)
        if after.signatures is not before.signatures and len(after.signatures) != len(before.signatures):
            bad |= self._signatures(after.signatures - before.signatures)
        return bad

    def _commits(self, old: tuple, new: tuple, state: SystemState) -> bool:
        if len(new) < len(old) or new[: len(old)] != old:
            return True
        ledger = self.ledger
        commands = {c for block in old for c in block.commands}
        for i in range(len(old), len(new)):
            block = new[i]
            if i > 0 and block.parent != new[i - 1]:
                return True
            if i < len(ledger):
                if ledger[i] != block:
                    return True
            else:
                ledger.append(block)
            for command in block.commands:
                if command in commands or command not in state.submitted:
                    return True
                commands.add(command)
        return False

    def _signatures(self, added) -> bool:
        bad = False
        faulty = self.faulty
        for voter, view, block_id in sorted(added):
            blocks = self.by_view.setdefault(view, {})
            blocks.setdefault(block_id, set()).add(voter)
            if voter not in faulty and sum(1 for b, signers in blocks.items() if voter in signers) > 1:
                bad = True
            certifiable = sum(1 for signers in blocks.values() if len(signers - faulty) + len(faulty) >= self.quorum)
            if certifiable > 1:
                bad = True
        return bad
