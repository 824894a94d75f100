"""Partial-order reduction for packed HotStuff states: deliver dead messages first, alone.

Deliveries to different nodes commute, but a replica accepts any message at any time, so a
delivery to node a is dependent on every future delivery to a; an ample set of "a's deliveries"
would miss the orders in which a message sent later overtakes one pending now. What does commute
with everything is a delivery that is a no-op at its receiver now and in every state the
receiver can still reach (a *dead* message): it only removes the envelope. If a state has one,
its ample set is that delivery (and its Drop, which leads to the same state), and the other
enabled events wait: every run that delivers them first has a permutation that delivers the dead
message first and passes through the same node states (the conditions of Peled's ample sets):

- C0/C1 (persistence): the only events dependent on delivering a dead envelope e are Drop(e),
  which is in the ample set, and a timer of e's receiver, which e blocks while it is in flight
  ("when_idle" timeouts; under the GST adversary, any timer). Nothing can disable the delivery:
  only deliveries to frozen nodes are refused, so the reduction is off when the GST adversary
  has a view horizon and the receiver has a view (a silent receiver never freezes).
- C2 (invisibility): no node and no signature changes, so no property and no observed outcome
  can see the step; the view bound is untouched and max_in_flight only loosens.
- C3 (no ignoring): an ample step strictly shrinks the set of messages in flight and changes
  nothing else, so every cycle of the reduced graph contains a fully expanded state.
- Pre-GST steps are counted by the GST adversary (every step is dependent on every other through
  the count), so the reduction waits until GST. The partitions/drops/delays adversary
  (`FaultyNetwork`) keeps no state, and what it lets through stays let through (cuts and doomed
  messages are fixed per message, a held message is released once its receiver has left the
  message's view, for good), so the reduction applies under it unchanged. Other network
  adversaries, duplicating networks and liveness checks are not reduced.

Dead, for sure: anything delivered to a `Silent` node; at an honest replica (`adversaries.gst.dead_at`,
which the GST adversary's dead-first pruning shares), a message that is accepted and a no-op now and whose staleness is monotone in the replica's state (views, proposed view, qc_high,
lock and committed log never go back):
- a proposal of a view below the replica's view (it will never vote for it, and observing its
  QC is a no-op now, so it stays one as qc_high and the lock only grow);
- a vote not addressed to this replica's next view, or for a block at or below its qc_high;
- a NEW-VIEW it will never lead on (not its view, a view it left, or one it proposed in).
The monotonicity of qc_high and of the lock depends on the Rules, and is decided by behaviour, never
by which function a Rules value names (an equivalent rewrite of a rule must explore exactly the same
states). `monotone_rules` accepts the registered functions at once and tests any other pair on a
tree of blocks and QCs with forks: f(current, x) never has a lower view than current, and when it
returns current (a no-op) it returns any higher current too. Then the search itself checks the
premise on every transition it takes (`REDUCTION_PREMISE`: no honest replica's lock or qc_high view
goes back); `check_hotstuff` repeats the search without the assumption if it ever fails. That check
suffices: every run is a monotone prefix up to its first step that moves a lock or qc_high back,
and along monotone prefixes the reduction is exact, so the reduced search reaches such a step if
the full one does. Without the assumption only the first part of the vote rule and silent
receivers are used.
"""

from __future__ import annotations

from functools import lru_cache
from itertools import product

from adversaries.gst import GlobalStabilisation, dead_at, registered_monotone
from adversaries.network import FaultyNetwork
from hotstuff_spec.properties import EACH_HONEST_NODE, Property
from hotstuff_spec.system import HonestReplica, Silent, SystemModel, SystemState
from hotstuff_spec.types import GENESIS, GENESIS_QC, QC, Block

from .packed import PackedHotStuffModel

# The parent's view of the block of each view 1..8: a tree with forks at several heights.
_PARENT_VIEWS = (0, 1, 0, 2, 3, 4, 2, 6)


def _forked_tree() -> tuple[list[QC], list[Block]]:
    """Blocks of views 1..8, one per view (at most one block per view can be certified), forking
    at several heights, and a QC for each."""
    blocks, qcs = [GENESIS], [GENESIS_QC]
    for view, parent_view in enumerate(_PARENT_VIEWS, start=1):
        block = Block(parent=blocks[parent_view], view=view, commands=(f"c{view}",), justify=qcs[parent_view], proposer=view % 4)
        blocks.append(block)
        qcs.append(QC(view=view, block=block, voters=(0, 1, 2)))
    return qcs, blocks


def _grows_and_stays_a_no_op(update, currents: list, offers: list) -> bool:
    """f(current, x).view >= current.view, and f(current, x) == current implies f(higher, x) ==
    higher for every higher current: what the staleness of a message needs."""
    for current, offer in product(currents, offers):
        after = update(current, offer)
        if after.view < current.view:
            return False
        if after == current and any(update(higher, offer) != higher for higher in currents if higher.view >= current.view):
            return False
    return True


@lru_cache(maxsize=64)
def monotone_rules(rules) -> bool:
    """Whether the reduction may assume that qc_high and the lock only grow, by the functions'
    behaviour on a forked tree of blocks and QCs (registered functions are known to)."""
    if registered_monotone(rules):
        return True
    qcs, blocks = _forked_tree()
    return _grows_and_stays_a_no_op(rules.update_qc_high, qcs, qcs) and _grows_and_stays_a_no_op(rules.lock_update, blocks, qcs)


def locks_and_qcs_only_grow(model: SystemModel, before: SystemState, after: SystemState) -> str | None:
    for node in model.honest_nodes:
        old, new = before.nodes[node], after.nodes[node]
        if new.locked.view < old.locked.view or new.qc_high.view < old.qc_high.view:
            return (f"node {node} moved its lock from v{old.locked.view} to v{new.locked.view} and its qc_high from "
                    f"v{old.qc_high.view} to v{new.qc_high.view}: the reduction's premise fails")
    return None


REDUCTION_PREMISE = Property("ReductionPremise", "always", locks_and_qcs_only_grow,
                             "the reduction's premise: honest locks and qc_highs never go back", over="transition",
                             reads=EACH_HONEST_NODE)


def dead_delivery_reduction(model: PackedHotStuffModel, monotone: bool | None = None):
    """reduction(state, actions) -> actions for the engine, or None where it does not apply.
    `monotone`: assume honest locks and qc_highs only grow; None decides by `monotone_rules`. A
    search that assumes it must check REDUCTION_PREMISE on every transition (check_hotstuff does)."""
    system = model.system
    adversary = system.adversary
    if system.network.duplicating:
        return None
    if adversary is not None and type(adversary) not in (GlobalStabilisation, FaultyNetwork):
        return None
    gst_adversary = type(adversary) is GlobalStabilisation
    horizon = adversary.horizon if gst_adversary else None
    gst = adversary.gst if gst_adversary else 0  # FaultyNetwork keeps no state: nothing counts steps
    rules, config, identities = system.rules, system.config, system.identities
    if monotone is None:
        monotone = monotone_rules(rules)
    kinds = []  # per node: "silent", "honest" or None (never reduced)
    for behaviour in system.behaviours:
        if isinstance(behaviour, Silent):
            kinds.append("silent")
        elif type(behaviour) is HonestReplica and horizon is None:
            kinds.append("honest")
        else:
            kinds.append(None)
    if not any(kinds):
        return None
    flight_at, adversary_at = model._flight, model._adversary
    dst, deliver_of, drop_of = model._dst, model._deliver_of, model._drop_of
    nodes, envelopes, adversaries = model.node_table.objects, model.envelope_table.objects, model.adversary_table.objects
    dead: dict = {}  # (node number, envelope number) -> bool

    def is_dead(state: tuple, envelope: int) -> bool:
        node = dst[envelope]
        kind = kinds[node]
        if kind is None:
            return False
        if kind == "silent":
            return True
        number = state[node]
        key = (number, envelope)
        verdict = dead.get(key)
        if verdict is None:
            sent = envelopes[envelope]
            verdict = dead[key] = dead_at(config, rules, nodes[number], identities[sent.src], sent.src, sent.message, monotone)
        return verdict

    def reduction(state: tuple, actions: list) -> list:
        if gst and adversaries[state[adversary_at]] < gst:
            return actions
        for envelope in state[flight_at]:  # sorted (a partitioned search's are in the shared order)
            if is_dead(state, envelope):
                deliver = deliver_of[envelope]
                if deliver not in actions:
                    continue
                drop = drop_of[envelope]
                return [deliver, drop] if drop in actions else [deliver]
        return actions

    return reduction
