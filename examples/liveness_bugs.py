"""A liveness bug of our own, as a consensus change: it commits once and then never again.

Audited or checked as `--rules examples.liveness_bugs:COMMIT_ONCE`. The old liveness property
(every honest replica commits once within the horizon) passes it; bounded-response liveness
(CommitsInWindow, docs/liveness.md) catches it.
"""

from __future__ import annotations

from dataclasses import replace

from hotstuff_spec import HOTSTUFF
from hotstuff_spec.safety_rules import commit_on_consecutive_three_chain


def commit_first_chain_only(qc):
    """The three-chain test asks, wrongly, that the chain start on genesis."""
    block = commit_on_consecutive_three_chain(qc)
    if block is None or block.justify is None or block.justify.block.view != 0:
        return None
    return block


COMMIT_ONCE = replace(HOTSTUFF, name="commit-once", commit_rule=commit_first_chain_only)
