"""A counterexample in a few sentences, computed from its replay: who committed what conflicting blocks, or who stalled."""

from __future__ import annotations

from adversaries.scenario import Schedule
from hotstuff_spec.properties import AGREEMENT, EVERY_HONEST_COMMITS, violations
from hotstuff_spec.replica import ReplicaState

from .render import node_name
from .replaying import ReplayVerdict, replay_schedule


def explain(schedule: Schedule, verdict: ReplayVerdict | None = None) -> str:
    """What the schedule's replay shows, for a reviewer: Agreement names the honest replicas, blocks
    (view, proposer), log position and steps of the conflict; a liveness failure names who stalled
    from which view and their last commit; another safety property gives its reason and step."""
    verdict = verdict or replay_schedule(schedule)
    if verdict.property is None:
        return verdict.summary
    if verdict.property == AGREEMENT.name and verdict.step is not None:
        return _conflict(verdict)
    if verdict.property == EVERY_HONEST_COMMITS.name:
        return _stall(schedule, verdict)
    if verdict.step is not None:
        reason = _property_reason(verdict)
        return f"{verdict.property} fails at step {verdict.step} of {len(verdict.trace.actions)}: {reason}"
    return verdict.summary


def _property_reason(verdict: ReplayVerdict) -> str:
    states = verdict.trace.states
    for prop, reason in violations(verdict.model, states[verdict.step], states[verdict.step - 1]):
        if prop.name == verdict.property:
            return reason
    return verdict.summary


def _block(block) -> str:
    proposer = "no proposer" if block.proposer is None else f"proposed by replica {block.proposer}"
    return f"the block of view {block.view} ({proposer})"


def _logs(verdict: ReplayVerdict, state) -> dict[int, tuple]:
    return {node: state.nodes[node].committed for node in verdict.model.honest_nodes
            if isinstance(state.nodes[node], ReplicaState)}


def _first_step_with(verdict: ReplayVerdict, node: int, position: int, block) -> int:
    """The step after which `node`'s committed log first held `block` at `position`."""
    for step, state in enumerate(verdict.trace.states[: verdict.step + 1]):
        log = state.nodes[node].committed
        if len(log) > position and log[position] == block:
            return step
    return verdict.step


def _conflict(verdict: ReplayVerdict) -> str:
    logs = _logs(verdict, verdict.trace.states[verdict.step])
    nodes = sorted(logs)
    for i, a in enumerate(nodes):
        for b in nodes[i + 1:]:
            for position, (mine, theirs) in enumerate(zip(logs[a], logs[b])):
                if mine != theirs:
                    return (f"Agreement fails at step {verdict.step}: at position {position + 1} of the committed logs, "
                            f"honest replica {node_name(verdict.model, a)} committed {_block(mine)} at step "
                            f"{_first_step_with(verdict, a, position, mine)} "
                            f"and honest replica {node_name(verdict.model, b)} committed {_block(theirs)} at step "
                            f"{_first_step_with(verdict, b, position, theirs)}.")
    return verdict.summary


def _stall(schedule: Schedule, verdict: ReplayVerdict) -> str:
    """Who stalled: the honest replicas the liveness verdict blames, each with the view it was in
    when it last made progress (its last commit, or the lasso's start) and that last commit."""
    states, model = verdict.trace.states, verdict.model
    final = states[-1]
    bounds = (schedule.expect or {}).get("liveness")
    if isinstance(bounds, dict):  # the fuzzer's criterion: no commit of a view after the adversarial phase
        after_view = int(bounds["after_view"])
        lagging = [n for n in model.honest_nodes
                   if not (final.nodes[n].committed and final.nodes[n].committed[-1].view > after_view)]
        opening = f"EveryHonestCommits fails: no commit of a view after {after_view} within {bounds['sync_views']} synchronous views"
    else:
        lagging = [n for n in model.honest_nodes if not final.nodes[n].committed]
        start = schedule.lasso_start if schedule.lasso_start is not None else len(verdict.trace.actions)
        opening = (f"EveryHonestCommits fails: steps {start + 1}..{len(verdict.trace.actions)} repeat forever"
                   if start < len(verdict.trace.actions) else
                   f"EveryHonestCommits fails: after step {start} nothing is enabled")
    parts = [_stalled(verdict, node, schedule.lasso_start) for node in lagging]
    return f"{opening}: " + "; ".join(parts) + "."


def _stalled(verdict: ReplayVerdict, node: int, lasso_start: int | None) -> str:
    states, name = verdict.trace.states, node_name(verdict.model, node)  # a twin is 0', as in the chart
    log = states[-1].nodes[node].committed
    end_view = states[-1].nodes[node].view
    if not log:
        since = lasso_start if lasso_start is not None else 0
        return f"honest replica {name} never committed (stalled from view {states[since].nodes[node].view}, still in view {end_view})"
    last_step = next(step for step, state in enumerate(states) if len(state.nodes[node].committed) == len(log))
    return (f"honest replica {name} stalled from view {states[last_step].nodes[node].view} (still in view {end_view}): "
            f"its last commit was {_block(log[-1])} at position {len(log)}, at step {last_step}")
