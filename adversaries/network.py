"""Network adversaries: per-view partitions, drops, delays and premature timeouts before GST;
reliable delivery after GST. Each is a `NetworkAdversary` value; `registry.py` names them.

The system model gives the adversary one power: filtering which events are enabled. So the
network these adversaries run on must offer everything they may want to allow; `semantics()`
returns it: lossy (Drop events exist) and timeouts "always" (a timer may fire at any moment). The
adversary then admits
- a Deliver only when the message is not cut (partition), doomed (drop) or still held (delay);
- a Drop only for a message that is cut or doomed (after GST, never);
- a FireTimeout early only before GST when `early_timeouts`; otherwise only when no admitted
  delivery to that node is pending (timely delivery: a timer expires only when the node idles).

A message belongs to a view: a proposal or vote to its block's view, a NEW-VIEW to the view it
enters. GST is a view: messages of views >= `gst` are delivered reliably, and once an honest node
has reached view `gst` no timer fires early. Everything is derived from the system state, so the
adversary state is None (nothing added to the model checker's state space), and all decisions are
deterministic: per-message coin flips use random.Random(f"{seed}:{src}:{dst}:{message key}").
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from hotstuff_spec import NetworkSemantics, NewView, Proposal, Vote
from hotstuff_spec.system import Deliver, Drop, FireTimeout, message_key

ADVERSARIAL_NETWORK = NetworkSemantics(lossy=True, duplicating=False, ordered=False, timeouts="always")


def semantics() -> dict:
    """The NetworkSemantics fields (scenario `network` dict) these adversaries need."""
    return {"lossy": True, "timeouts": "always"}


def message_view(message: object) -> int:
    if isinstance(message, (Proposal, Vote)):
        return message.block.view
    if isinstance(message, NewView):
        return message.view
    return 0


@lru_cache(maxsize=1 << 16)
def _coin(seed: int, src: int, dst: int, key: tuple) -> float:
    import random

    return random.Random(f"{seed}:{src}:{dst}:{key!r}").random()


def _blocks_of(partition) -> tuple[int, ...]:
    """A partition given as blocks [[0, 1, 4], [2, 3]] -> block label of each node."""
    labels: dict[int, int] = {}
    for label, block in enumerate(partition):
        for node in block:
            labels[int(node)] = label
    return tuple(labels[i] for i in range(len(labels)))


def _normalise_partitions(partitions) -> tuple[tuple[int, ...] | None, ...]:
    """Accept, per view, either None (fully connected), blocks [[...], [...]] or labels [0, 0, 1, ...]."""
    out = []
    for entry in partitions or ():
        if entry is None:
            out.append(None)
        elif all(isinstance(x, int) for x in entry):
            out.append(tuple(int(x) for x in entry))
        else:
            out.append(_blocks_of(entry))
    return tuple(out)


@dataclass(frozen=True)
class FaultyNetwork:
    """The general adversary; the named ones below are presets of it.

    partitions[v-1]: the partition of view v as node labels (nodes with different labels cannot
    reach each other), or None; views past the list are fully connected.
    drop_rate: before GST, each message is doomed (only droppable) with this probability.
    delay_rate: before GST, each message is held until its receiver has left the message's view
    (it arrives late, after a timeout: reordering across views).
    gst: first view of reliable delivery (default: right after the partitioned views).
    early_timeouts: before GST a timer may fire while messages are still deliverable.
    timers: before GST, only these (node, view) timers may fire (a directed scenario's view
    changes, e.g. the ones a Twins run took); None lets every timer fire.
    """

    partitions: tuple = ()
    drop_rate: float = 0.0
    delay_rate: float = 0.0
    seed: int = 0
    gst: int | None = None
    early_timeouts: bool = False
    timers: tuple | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "partitions", _normalise_partitions(self.partitions))
        if self.timers is not None:
            object.__setattr__(self, "timers", frozenset((int(node), int(view)) for node, view in self.timers))
        if self.gst is None:
            object.__setattr__(self, "gst", len(self.partitions) + 1)
        for name in ("drop_rate", "delay_rate"):
            value = getattr(self, name)
            if not 0.0 <= float(value) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")

    # -- NetworkAdversary

    def initial(self, model) -> None:
        return None

    def advance(self, model, state, event, after) -> None:
        return None

    def admits(self, model, state, event) -> bool:
        if isinstance(event, Deliver):
            return self._deliverable(model, state, event.envelope)
        if isinstance(event, Drop):
            return self._droppable(event.envelope)
        if isinstance(event, FireTimeout):
            node = event.node
            if self.timers is not None and not self._after_gst(model, state):
                view = model.behaviours[node].timer_view(state.nodes[node])
                if (node, view) not in self.timers:
                    return False
            if self.early_timeouts and not self._after_gst(model, state):
                return True
            return not any(e.dst == node and self._deliverable(model, state, e) for e in state.in_flight)
        return True

    # -- decisions

    def _after_gst(self, model, state) -> bool:
        for node in model.honest_nodes:
            view = model.behaviours[node].timer_view(state.nodes[node])
            if view is not None and view >= self.gst:
                return True
        return False

    def cuts(self, view: int, src: int, dst: int) -> bool:
        """Whether the partition of `view` keeps node `src` from reaching node `dst` (a view past
        the list, or without a partition, cuts nothing)."""
        if 1 <= view <= len(self.partitions):
            labels = self.partitions[view - 1]
            if labels is not None and labels[src] != labels[dst]:
                return True
        return False

    def _doomed(self, envelope, view: int) -> bool:
        return self.drop_rate > 0 and _coin(self.seed, envelope.src, envelope.dst, message_key(envelope.message)) < self.drop_rate

    def _held(self, envelope, view: int) -> bool:
        return self.delay_rate > 0 and _coin(self.seed + 1, envelope.src, envelope.dst, message_key(envelope.message)) < self.delay_rate

    def _droppable(self, envelope) -> bool:
        view = message_view(envelope.message)
        if view >= self.gst:
            return False
        return self.cuts(view, envelope.src, envelope.dst) or self._doomed(envelope, view)

    def _deliverable(self, model, state, envelope) -> bool:
        view = message_view(envelope.message)
        if view >= self.gst:
            return True
        if self.cuts(view, envelope.src, envelope.dst) or self._doomed(envelope, view):
            return False
        if self._held(envelope, view):
            receiver_view = model.behaviours[envelope.dst].timer_view(state.nodes[envelope.dst])
            return receiver_view is None or receiver_view > view
        return True


def partitioned(partitions=(), gst: int | None = None) -> FaultyNetwork:
    """Per-view partitions (Twins), reliable and synchronous otherwise."""
    return FaultyNetwork(partitions=partitions, gst=gst)


def lossy_before_gst(seed: int = 0, drop_rate: float = 0.3, gst: int = 6, early_timeouts: bool = True) -> FaultyNetwork:
    """Random drops and premature timeouts before GST."""
    return FaultyNetwork(drop_rate=drop_rate, seed=seed, gst=gst, early_timeouts=early_timeouts)


def delaying_before_gst(seed: int = 0, delay_rate: float = 0.3, gst: int = 6) -> FaultyNetwork:
    """Random delays (late, reordered arrival across views) before GST."""
    return FaultyNetwork(delay_rate=delay_rate, seed=seed, gst=gst)
