"""Incremental checking of the spec's safety properties for long randomized runs.

`hotstuff_spec.properties.violations` re-checks every property over every honest node after every
step (Agreement over all pairs, the signature ledger per view), which dominates the cost of long
runs. `Judge` is built from the properties themselves: each `always` property with an incremental
check (`Property.incremental`, see `hotstuff_spec.properties.IncrementalCheck`) is told only what a
step changed (the honest node that acted, the signatures added); a property without one is checked
in full on every step. Whenever anything is suspect it defers to `violations()` for the official
verdict (property and sentence), so its reports are exactly those of checking `violations()` after
every step.
"""

from __future__ import annotations

from hotstuff_spec import SAFETY, SystemModel, SystemState, violations
from hotstuff_spec.properties import IncrementalCheck
from hotstuff_spec.system import Outcome


class Judge:
    def __init__(self, model: SystemModel, properties=SAFETY) -> None:
        self.model = model
        self.properties = tuple(properties)
        always = [p for p in self.properties if p.expectation == "always"]
        self.full = tuple(p for p in always if p.incremental is None)  # checked in full on every step
        self.honest, self.honest_in_order = frozenset(model.honest_nodes), tuple(model.honest_nodes)
        self._use([p.incremental(model) for p in always if p.incremental is not None])

    def _use(self, checks: list[IncrementalCheck]) -> None:
        self.checks = checks
        # Only the hooks a check overrides are called (most checks read nodes or signatures, not both).
        self.node_checks = [c for c in checks if type(c).node_changed is not IncrementalCheck.node_changed]
        self.signature_checks = [c for c in checks if type(c).signatures_added is not IncrementalCheck.signatures_added]

    def copy(self) -> Judge:
        """An independent judge in the same position (what it has seen so far), so that a run can
        be resumed from a remembered state more than once (Twins shared execution)."""
        twin = Judge.__new__(Judge)
        twin.__dict__.update(self.__dict__)
        twin._use([check.copy() for check in self.checks])
        return twin

    def step(self, before: SystemState, after: SystemState, outcome: Outcome) -> tuple[str, str] | None:
        """The first violated property (name, reason) after this step, or None."""
        suspect = False
        if self.node_checks and before.nodes is not after.nodes:
            node = outcome.node
            # A step changes its acting node; a client submission (no acting node) every node's mempool.
            changed = self.honest_in_order if node is None else (node,) if node in self.honest else ()
            for node in changed:
                old, new = before.nodes[node], after.nodes[node]
                if old is not new:
                    for check in self.node_checks:
                        suspect = check.node_changed(node, old, new, after) or suspect
        if self.signature_checks and after.signatures is not before.signatures and len(after.signatures) != len(before.signatures):
            added = after.signatures - before.signatures
            for check in self.signature_checks:
                suspect = check.signatures_added(added, after) or suspect
        if suspect or any(self._fails(prop, before, after) for prop in self.full):
            return self._official(before, after)
        return None

    def final(self, state: SystemState) -> tuple[str, str] | None:
        return None

    def _fails(self, prop, before, after) -> bool:
        if prop.over == "state":
            return prop.check(self.model, after) is not None
        return prop.check(self.model, before, after) is not None

    def _official(self, before, after):
        found = violations(self.model, after, before, self.properties)
        if found:
            return found[0][0].name, found[0][1]
        return None
