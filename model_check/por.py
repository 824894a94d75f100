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
The monotonicity of qc_high and of the lock depends on the Rules: it holds for the functions in
`adversaries.gst.MONOTONE_QC_HIGH` and `MONOTONE_LOCK` (tested for it); with any other function only the first
part of the vote rule and silent receivers are used.
"""

from __future__ import annotations

from adversaries.gst import GlobalStabilisation, dead_at
from adversaries.network import FaultyNetwork
from hotstuff_spec.system import HonestReplica, Silent

from .packed import PackedHotStuffModel


def dead_delivery_reduction(model: PackedHotStuffModel):
    """reduction(state, actions) -> actions for the engine, or None where it does not apply."""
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
            verdict = dead[key] = dead_at(config, rules, nodes[number], identities[sent.src], sent.src, sent.message)
        return verdict

    def reduction(state: tuple, actions: list) -> list:
        if gst and adversaries[state[adversary_at]] < gst:
            return actions
        for envelope in sorted(state[flight_at]):
            if is_dead(state, envelope):
                deliver = deliver_of[envelope]
                if deliver not in actions:
                    continue
                drop = drop_of[envelope]
                return [deliver, drop] if drop in actions else [deliver]
        return actions

    return reduction
