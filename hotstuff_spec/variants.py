"""The registered protocol variants: each a `Rules` value of the one spec, by the name `--rules NAME` takes.

hotstuff is the default; two-chain changes the commit, lock and vote rules (two_chain.py,
docs/protocol-variants.md); reputation changes who leads (leader_election.py,
docs/leader-reputation.md); two-chain-reputation is both. Mutants are registered apart, in
adversaries/mutants.py. Kept out of safety_rules.py so that a mutation run of that module counts
only what the HotStuff audit runs.
"""

from __future__ import annotations

from dataclasses import replace

from .leader_election import LeaderReputation
from .safety_rules import HOTSTUFF, Rules
from .two_chain import TWO_CHAIN

# Chained HotStuff's rules with DiemBFT v4 leader reputation (and Aptos' failed-proposer rule).
REPUTATION = replace(HOTSTUFF, name="reputation", leader_election=LeaderReputation())
# Jolteon's two-chain commit with timeout certificates, leaders elected by the same reputation.
TWO_CHAIN_REPUTATION = replace(TWO_CHAIN, name="two-chain-reputation", leader_election=REPUTATION.leader_election)

VARIANTS: dict[str, Rules] = {rules.name: rules for rules in (HOTSTUFF, TWO_CHAIN, REPUTATION, TWO_CHAIN_REPUTATION)}
