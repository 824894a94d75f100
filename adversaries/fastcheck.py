"""Incremental checking of the spec's safety properties for long randomized runs.

`hotstuff_spec.properties.violations` re-checks every property over every honest node after every
step (Agreement over all pairs, the signature ledger per view), which dominates the cost of long
runs. `Judge` is built from the properties themselves: each `always` property with an incremental
check (`Property.incremental`, see `hotstuff_spec.properties.IncrementalCheck`) is told only what a
step changed (the honest nodes its `Outcome.changed_nodes` names, the signatures added); a property
without one is checked in full on every step. Whenever anything is suspect it defers to `violations()` for the official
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
        self.honest = frozenset(model.honest_nodes)
        self._use([p.incremental(model) for p in always if p.incremental is not None])

    def _use(self, checks: list[IncrementalCheck]) -> None:
        self.checks = checks
        # Only the hooks a check overrides are called (most checks read nodes or signatures, not both).
        self.node_hooks = [c.node_changed for c in checks if type(c).node_changed is not IncrementalCheck.node_changed]
        self.signature_hooks = [c.signatures_added for c in checks
                                if type(c).signatures_added is not IncrementalCheck.signatures_added]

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
        if self.node_hooks:
            for node in outcome.changed_nodes:  # several only for a client submission (every mempool)
                if node in self.honest:
                    old, new = before.nodes[node], after.nodes[node]
                    for hook in self.node_hooks:
                        if hook(node, old, new, after):
                            suspect = True  # the other hooks still see the step: they keep their own records
        if self.signature_hooks and len(after.signatures) != len(before.signatures):  # the ledger only grows
            added = after.signatures - before.signatures
            for hook in self.signature_hooks:
                if hook(added, after):
                    suspect = True
        if suspect or self.full and any(self._fails(prop, before, after) for prop in self.full):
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
