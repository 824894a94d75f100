"""GST, the network adversary of bounded liveness checks, and the dead deliveries it may admit first.

`GlobalStabilisation` makes delivery reliable and timely from a given step on, and freezes replicas
past a view horizon so that every bounded run ends in a quiet state. A delivery is *dead* when it is
a no-op at its receiver now and in every state the receiver can still reach (`dead_at`); the GST
adversary may admit such deliveries first and alone, as the partial-order reduction of
model_check/por.py does.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass, field
from functools import lru_cache

from hotstuff_spec.errors import InvalidMessage
from hotstuff_spec.properties import HONEST_NODES_AND_ADVERSARY, Property
from hotstuff_spec.replica import Receive, ReplicaState
from hotstuff_spec.replica import step as replica_step
from hotstuff_spec.safety_rules import keep_higher_qc, lock_on_two_chain
from hotstuff_spec.system import Deliver, Drop, FireTimeout, HonestReplica, Silent, SystemModel, SystemState, event_key
from hotstuff_spec.two_chain import lock_on_one_chain
from hotstuff_spec.types import NewView, Proposal, Vote

from .mutants import keep_genesis_qc, lock_one_chain

# Rules functions whose result never goes back: f(current, qc) is current, or something built
# from qc with a higher view, and it is current exactly when the latter's view is not higher.
MONOTONE_QC_HIGH = frozenset({keep_higher_qc, keep_genesis_qc})
MONOTONE_LOCK = frozenset({lock_on_two_chain, lock_one_chain, lock_on_one_chain})


def stale_at(replica: ReplicaState, message, config, monotone: bool, static_leaders: bool = True) -> bool:
    """Whether `message` can never again change `replica` given that it changes nothing now
    (and is not rejected now: a message rejected as too far ahead may be accepted later).
    Without `static_leaders` (an election from history) a view's leader may change later, so only
    the tests that hold whoever leads are used."""
    if isinstance(message, Vote):
        if static_leaders and config.leader(message.block.view + 1) != replica.identity:
            return True
        return monotone and message.block.view <= replica.qc_high.view
    if not monotone:
        return False
    if isinstance(message, Proposal):
        return message.block.view < replica.view
    if isinstance(message, NewView):
        view = message.view
        return (static_leaders and config.leader(view) != replica.identity) or view < replica.view or replica.proposed_view >= view
    return False


def registered_monotone(rules) -> bool:
    """Whether the Rules' qc_high and lock functions are ones known to never go back."""
    return rules.update_qc_high in MONOTONE_QC_HIGH and rules.lock_update in MONOTONE_LOCK


@lru_cache(maxsize=1 << 18)
def dead_at(config, rules, replica: ReplicaState, sender: int, via: int, message: object, monotone: bool | None = None) -> bool:
    """Whether delivering `message` (from `sender`, via node `via`) to the honest `replica` is a
    no-op now and in every state it can still reach: accepted, changing nothing, and stale.
    `monotone`: whether the replica's qc_high and lock only grow (and a no-op stays one as they
    do); None decides by the registered functions."""
    if monotone is None:
        monotone = registered_monotone(rules)
    if not stale_at(replica, message, config, monotone, rules.leader_election.static):
        return False
    try:
        after, effects = replica_step(config, rules, replica, Receive(sender, message, via))
    except InvalidMessage:
        return False  # rejected now; it might be accepted later
    return after == replica and not effects


@dataclass(frozen=True, slots=True)
class GlobalStabilisation:
    """A network adversary for GST: before step `gst` the scenario's network semantics apply as
    configured (drops, timeouts at any moment); from step `gst` on, nothing is dropped and a timer
    fires only when no message is deliverable (delivery is reliable and faster than timeouts), and
    only at a replica in the lowest view (timers run at one rate, so the laggard's expires first;
    without this, one replica could time out view after view while the others stand still).

    horizon: a replica whose view exceeds it takes no further steps (no deliveries to it, no
    timer), so every run of a bounded model ends in a quiet state; liveness is judged there.
    Its state is the number of steps taken before GST, saturating at `gst`. With
    `remember_gst_view` (set by liveness checks) it becomes `(gst, v)` at GST, v being the highest
    honest view then, from which the premise window is sought (`premise_window`); safety checks
    leave it off, since runs differing only in v would be distinct states. With `gst` = 0 the view
    at GST is the first view.

    In a liveness check (`remember_gst_view`) the horizon is counted from the view at GST
    (`last_view`): a run gets the same number of synchronous views however many timeouts came
    before GST. Safety checks keep it absolute. The liveness corpus takes GST at step 0 and puts
    the asynchrony into a Byzantine leader of an early view (explicit leaders), so the views from
    its last one to the horizon are the honest-leader window the spec is held to.

    dead_first: after GST, a delivery that is dead (a no-op at its receiver now and in every state
    the receiver can still reach: anything sent to a silent node, or at an honest replica what
    model_check/por.py calls stale) is admitted first and alone. This prunes interleavings only,
    like the partial-order reduction of por.py, and is exact for both the safety verdicts and
    the liveness properties: a dead delivery changes nothing but the in-flight set; while pending it
    holds back every timer anyway (after GST a timer waits for all deliverable messages), and
    only its receiver freezing at the horizon disables it, which leaves the node states, hence
    every verdict, as they were. Each such step shrinks the in-flight set, so every cycle still
    passes a fully expanded state. Off for FIFO or duplicating networks (a dead message need not
    be deliverable there, or stays so).
    """

    gst: int = 0
    horizon: int | None = None
    dead_first: bool = False
    remember_gst_view: bool = False
    # (state, model, its first dead envelope) for the state last asked about: admits is asked once
    # per enabled event of one state. Holding the state keeps its id unique.
    _dead_memo: list = field(default_factory=lambda: [None, None, None], init=False, repr=False, compare=False)
    # adversary state -> its premise window, for the model last asked about (`premise_window`)
    _window_memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def initial(self, model: SystemModel) -> Hashable:
        return min(0, self.gst)

    def last_view(self, adversary_state: Hashable) -> int | None:
        """The last view a replica may be in and still take steps (None: no freezing). In a
        liveness check with GST after step 0 the horizon is counted from GST: `horizon` views
        starting at the view at GST, so timeouts before GST never eat into the synchronous views
        the premise needs (and before GST nothing freezes: the `gst` steps bound the run). Else it
        is absolute: views 1..horizon (the same as counted from GST at step 0, in view 1)."""
        if self.horizon is None:
            return None
        if not self.remember_gst_view or self.gst <= 0:
            return self.horizon
        view = self.view_at_gst(adversary_state)
        return None if view is None else view + self.horizon - FIRST_VIEW

    def _frozen(self, model: SystemModel, state: SystemState, node: int, last: int | None) -> bool:
        """Whether `node` is past `last`, the state's last view (`last_view(state.adversary)`, worked out once per question)."""
        if last is None:
            return False
        view = model.behaviours[node].timer_view(state.nodes[node])
        return view is not None and view > last

    def admits(self, model: SystemModel, state: SystemState, event: object) -> bool:
        last = self.last_view(state.adversary)
        if isinstance(event, (Deliver, Drop)) and self._frozen(model, state, event.envelope.dst, last):
            return False
        if isinstance(event, FireTimeout) and self._frozen(model, state, event.node, last):
            return False
        steps = state.adversary
        if steps.__class__ is int and steps < self.gst:  # before GST (`stabilised`, inlined: asked per event)
            return True
        if isinstance(event, Drop):
            return False
        if self.dead_first:
            dead = self._first_dead(model, state)
            if dead is not None:
                return isinstance(event, Deliver) and event.envelope == dead
        if isinstance(event, FireTimeout):
            if any(not self._frozen(model, state, e.dst, last) for e in state.in_flight):
                return False
            views = [model.behaviours[i].timer_view(n) for i, n in enumerate(state.nodes)]
            live = [v for i, v in enumerate(views) if v is not None and not self._frozen(model, state, i, last)]
            return views[event.node] == min(live)
        return True

    def _first_dead(self, model: SystemModel, state: SystemState):
        """The dead envelope delivered first (lowest event key), or None; remembered for the
        state last asked about (see `_dead_memo`)."""
        memo = self._dead_memo
        if memo[0] is state and memo[1] is model:
            return memo[2]
        found = None
        if not (model.network.ordered or model.network.duplicating):
            best = None
            last = self.last_view(state.adversary)
            for envelope in state.in_flight:
                if self._frozen(model, state, envelope.dst, last):
                    continue
                behaviour = getattr(model.behaviours[envelope.dst], "inner", model.behaviours[envelope.dst])
                if isinstance(behaviour, Silent):
                    dead = True
                elif type(behaviour) is HonestReplica:
                    dead = dead_at(model.config, model.rules, state.nodes[envelope.dst], model.identities[envelope.src],
                                   envelope.src, envelope.message)
                else:
                    dead = False  # a Byzantine strategy may react to anything
                if dead:
                    key = event_key(Deliver(envelope))
                    if best is None or key < best:
                        best, found = key, envelope
        memo[:] = [state, model, found]
        return found

    def stabilised(self, adversary_state: Hashable) -> bool:
        """Whether GST has been reached, given the adversary's state."""
        return not isinstance(adversary_state, int) or adversary_state >= self.gst

    def advance(self, model: SystemModel, state: SystemState, event: object, after: SystemState) -> Hashable:
        steps = state.adversary
        if not isinstance(steps, int) or steps >= self.gst:
            return steps
        if steps + 1 < self.gst or not self.remember_gst_view:
            return steps + 1
        return (self.gst, highest_honest_view(model, after))  # GST now: remember where the window is sought from

    def view_at_gst(self, adversary_state: Hashable) -> int | None:
        """The highest honest view at GST, or None before GST (or when not remembered)."""
        if self.gst <= 0:
            return FIRST_VIEW
        return adversary_state[1] if isinstance(adversary_state, tuple) else None


FIRST_VIEW = 1  # every replica starts in view 1 (hotstuff_spec.replica.ReplicaState)

# The premise window (docs/liveness.md): K consecutive views led by honest replicas. A commit needs
# QCs of three consecutive views (no dummy blocks), the votes of view v being collected by the
# leader of v + 1 (directly, or re-sent in NEW-VIEWs past a faulty leader), so K = 3.
PREMISE_VIEWS = 3


def highest_honest_view(model: SystemModel, state: SystemState) -> int:
    views = [model.behaviours[i].timer_view(state.nodes[i]) for i in model.honest_nodes]
    return max((v for v in views if v is not None), default=FIRST_VIEW)


@dataclass(frozen=True)
class PremiseWindow:
    """Views `start` .. `start` + K - 1 are led by honest replicas; `due` is the view in which the
    correct protocol's commit of a block of view >= `start` - 1 reaches every honest replica: the
    last view of the window when the next leader is honest (its proposal, sent from the view
    after, is received in `due`), else the next honest-led view (its leader forms the missed QC
    from re-sent votes there)."""

    start: int
    due: int

    @property
    def oldest_new_block(self) -> int:
        # A block of view start - 1 (a faulty leader's, extended by the window) may be what commits;
        # it needs QCs of views start and start + 1, so no honest replica commits it before the window.
        return self.start - 1


def premise_windows(config, faulty, since: int, until: int) -> list[PremiseWindow]:
    """The premise windows starting at views `since`.. whose commit is due by view `until`."""
    honest = [None] + [config.leader(v) not in faulty for v in range(1, until + PREMISE_VIEWS + 2)]
    windows = []
    for start in range(max(since, 1), until + 1):
        last = start + PREMISE_VIEWS - 1
        if not all(honest[start:last + 1]):
            continue
        due = last if honest[last + 1] else next((v for v in range(last + 2, len(honest)) if honest[v]), None)
        if due is not None and due <= until:
            windows.append(PremiseWindow(start, due))
    return windows


def premise_window(model: SystemModel, adversary_state: Hashable) -> PremiseWindow | None:
    """The window a bounded run is held to: the latest premise window starting at or after
    `first_window_view` whose commit is due by the GST adversary's last view (`last_view`); None if there is none (before
    GST, no horizon, or a leader schedule or horizon that leaves no room: no verdict)."""
    adversary = model.adversary
    if getattr(adversary, "horizon", None) is None:
        return None
    memo = adversary._window_memo  # asked in every state: remembered per adversary state
    if memo.get("model") is not model:
        memo.clear()
        memo["model"] = model
    if adversary_state in memo:
        return memo[adversary_state]
    since = first_window_view(adversary, adversary_state)
    found = () if since is None else _windows(model.config, model.faulty_identities, since,
                                              adversary.last_view(adversary_state))
    window = memo[adversary_state] = found[-1] if found else None
    return window


def first_window_view(adversary: GlobalStabilisation, adversary_state: Hashable) -> int | None:
    """The first view a premise window may start at: the view at GST, or the one after it when
    GST comes after step 0 (the leader of the view at GST may have proposed before GST, into a
    lossy network); None before GST."""
    view = adversary.view_at_gst(adversary_state)
    if view is None:
        return None
    return view + 1 if adversary.gst > 0 else view


@lru_cache(maxsize=1024)
def _windows(config, faulty, since: int, until: int) -> tuple[PremiseWindow, ...]:
    return tuple(premise_windows(config, faulty, since, until))


def commits_in_window(model: SystemModel, state: SystemState) -> str | None:
    """Bounded response: every honest replica has committed a block of a view >= the premise
    window's start - 1 (a commit made after GST, within the window; see `PremiseWindow`). A run
    after GST with no window is not judged (it holds; `NO_PREMISE_WINDOW` reports such runs)."""
    window = premise_window(model, state.adversary)
    if window is None:
        return None if model.adversary.stabilised(state.adversary) else "before GST"
    oldest = window.oldest_new_block
    lagging = [i for i in model.honest_nodes
               if not state.nodes[i].committed or state.nodes[i].committed[-1].view < oldest]
    if lagging:
        return (f"honest nodes {lagging} have committed no block of a view >= {oldest} (the premise window "
                f"starts at view {window.start}; the commit is due in view {window.due})")
    return None


def no_premise_window(model: SystemModel, state: SystemState) -> str | None:
    """Holds in a state after GST where the horizon leaves no premise window: reached, the
    liveness check has no verdict on that run."""
    if model.adversary.stabilised(state.adversary) and premise_window(model, state.adversary) is None:
        return None
    return "a premise window fits (or GST is still ahead)"


COMMITS_IN_WINDOW = Property("CommitsInWindow", "eventually", commits_in_window,
                             "liveness: after GST, every honest replica commits a new block within the premise window",
                             reads=HONEST_NODES_AND_ADVERSARY)
NO_PREMISE_WINDOW = Property("NoPremiseWindow", "sometimes", no_premise_window,
                             "a run after GST whose horizon leaves no premise window (liveness is not judged there)",
                             reads=HONEST_NODES_AND_ADVERSARY)
