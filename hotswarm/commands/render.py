"""Terminal rendering of runs: the committed chain, per-view figures and violations."""

from __future__ import annotations

import sys

from hotstuff_spec import Broadcast, Commit, Deliver, Proposal, SystemModel
from hotstuff_spec.runner import Trace


def commit_table(model: SystemModel, trace: Trace) -> str:
    """The committed chain of the first honest node, with the view it was in when it committed each
    block (needs a trace run with record_states=True)."""
    node = model.honest_nodes[0]
    committed_in: dict[str, int] = {}
    proposals = 0
    for outcome, after in zip(trace.outcomes, trace.states):
        proposals += sum(isinstance(e, Broadcast) and isinstance(e.message, Proposal) for e in outcome.effects)
        if outcome.node == node:
            for effect in outcome.effects:
                if isinstance(effect, Commit):
                    committed_in.setdefault(effect.block.id, after.nodes[node].view)
    chain = trace.final.nodes[node].committed
    lines = [f"committed chain of node {node} ({len(chain)} blocks):", "  pos  view  block     proposer  committed-in-view  commands"]
    for position, block in enumerate(chain, 1):
        commands = ", ".join(map(str, block.commands)) or "-"
        lines.append(f"  {position:>3}  {block.view:>4}  {block.id[:8]}  {block.proposer:>8}  {committed_in.get(block.id, '?'):>17}  {commands}")
    deliveries = sum(isinstance(e, Deliver) for e in trace.events)
    first = f"block of view {chain[0].view} in view {committed_in.get(chain[0].id, '?')}" if chain else "none"
    lines.append(f"steps {len(trace.events)}, messages delivered {deliveries}, proposals {proposals}, first commit: {first}")
    lines.append("properties: " + ("all safety properties hold" if trace.violation is None else f"VIOLATED {trace.violation[0].name}"))
    return "\n".join(lines)


def print_violation(trace: Trace) -> None:
    prop, reason, index = trace.violation
    print(f"violation of {prop.name} at step {index + 1}: {reason}", file=sys.stderr)


def chart_legend(model: SystemModel) -> str:
    """What the columns and marks of model_check.render's terminal chart mean, for this model's nodes."""
    from model_check.render import node_name

    twins = [node_name(model, node) for node in range(len(model.identities)) if node_name(model, node).endswith("'")]
    columns = "columns: one lifeline per node, headed by its replica id"
    if twins:
        columns += "; " + ", ".join(f"{twin} is the twin of replica {twin[:-1]}" for twin in twins) + " (a second node with its identity)"
    if any(not behaviour.honest for behaviour in model.behaviours):
        columns += "; (NAME) marks a Byzantine node and its strategy"
    return (f"{columns}\n"
            "marks: o sender, > or < receiver, x a dropped message, o->self a message a node sent itself, ~timeout~ a "
            "timer firing, [act] a Byzantine act; --- view v --- where the view changes (with its partition, if any); "
            "[...] after the label: what the step changed (commits, locks); <== P violated marks the violating step")
