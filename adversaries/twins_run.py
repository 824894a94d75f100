"""Twins execution: the one driver step both executors take, and the reference run of one scenario from scratch.

Execution: views 1..V run with the scenario's leaders and partitions; then the network heals and
views V+1.. run synchronously for `sync_views` views, led in rotation by the untwinned replicas
(docs/liveness.md's premise: after GST, honest leaders for enough consecutive views). Judged: safety (every `always`
property of the spec; Agreement among honest = non-twinned replicas) and liveness (every honest
replica commits a block of a view after V). `execute` runs one scenario from scratch (the
reference); `TwinsExecutor.run` (twins_shared) returns exactly the same result while sharing work
between scenarios. Both drive their run with `drive`, one `step` at a time, and differ only in
their `Driver`: how the next event is found and how it is applied.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Protocol

from hotstuff_spec import SAFETY, Deliver, FireTimeout
from hotstuff_spec.system import message_key
from infrastructure.gc_pause import cyclic_gc_paused

from .fastcheck import Judge
from .network import message_view
from .twins_space import TwinsSpace


def delivery_key(envelope, view: int) -> tuple:
    """The Twins driver's order of deliveries: lowest view first, then the deterministic event
    order (unique among messages in flight: a node sends one message of a kind per view and block)."""
    return (view, envelope.dst, envelope.src, envelope.seq, message_key(envelope.message))


def next_timeout(behaviours, nodes):
    """The Twins driver's choice when nothing is deliverable: the timeout of the node in the lowest
    view (ties by node id), or None when no timer is set."""
    timer = None
    for node, behaviour in enumerate(behaviours):
        view = behaviour.timer_view(nodes[node])
        if view is not None and (timer is None or (view, node) < timer):
            timer = (view, node)
    return FireTimeout(timer[1]) if timer is not None else None


def step_budget(space: TwinsSpace, views: int, sync_views: int) -> int:
    """How many steps a run of `views` scenario views may take before it is cut short."""
    return 40 * (views + sync_views) * space.node_count + 200


@dataclass
class TwinsResult:
    scenario: tuple[int, ...]
    safety: str | None  # violated property name
    reason: str | None
    live: bool
    steps: int
    events: list = field(default_factory=list, repr=False)

    def to_json(self) -> dict:
        return {"scenario": list(self.scenario), "safety": self.safety, "reason": self.reason, "live": self.live, "steps": self.steps}


class Progress:
    """A run under way: where it stands (system state, judge, steps taken, horizon: None until the
    first honest view past the scenario's, as in fuzz.execute_plan) and the violation that ended it."""

    __slots__ = ("honest", "views", "sync_views", "state", "judge", "steps", "horizon", "violation")

    def __init__(self, honest, views: int, sync_views: int, state, judge: Judge, steps: int = 0,
                 horizon: int | None = None) -> None:
        self.honest, self.views, self.sync_views = honest, views, sync_views
        self.state, self.judge, self.steps, self.horizon = state, judge, steps, horizon
        self.violation = None

    def over(self) -> bool:
        """Whether the run is over, setting the horizon first (sync_views views after the first
        honest view past the scenario's): once every honest replica has passed the horizon (not
        live) or has committed a block of a view after the scenario's (live)."""
        nodes, honest, views = self.state.nodes, self.honest, self.views
        horizon = self.horizon
        if horizon is None:
            top = max((nodes[i].view for i in honest), default=0)
            if top > views:
                horizon = self.horizon = top + self.sync_views
        if horizon is not None and min(nodes[i].view for i in honest) > horizon:
            return True
        for i in honest:
            committed = nodes[i].committed
            if not committed or committed[-1].view <= views:
                return False
        return True

    def result(self, scenario: tuple[int, ...], events: list | None = None) -> TwinsResult:
        nodes, views, violation = self.state.nodes, self.views, self.violation
        live = all(nodes[i].committed and nodes[i].committed[-1].view > views for i in self.honest)
        return TwinsResult(scenario, violation and violation[0], violation and violation[1], live, self.steps,
                           [] if events is None else events)


class Driver(Protocol):
    """How a run finds and applies its events; the rest of a step is `step`'s."""

    def next_event(self, progress: Progress):
        """The next event under the scenario's schedule, or None when there is none."""

    def apply(self, state, event):
        """(successor, outcome) of `event` in `state`, as `SystemModel.apply`."""

    def applied(self, state, event, after) -> None:
        """Told of each event that changed the state, before the judge sees it."""


def step(progress: Progress, driver: Driver) -> bool:
    """One iteration of a Twins run: stop if it is over, else pick the next event, apply it and
    judge it. Whether the run goes on. The driver applies the event and is told of it while
    `progress` still stands at the iteration's start (the shared driver keeps positions from it)."""
    if progress.over():
        return False
    state = progress.state
    event = driver.next_event(progress)
    if event is None:
        return False
    after, outcome = driver.apply(state, event)
    if not outcome.changed:
        return False  # stuck: the driver would choose this no-op forever
    driver.applied(state, event, after)
    progress.steps += 1
    progress.violation = violation = progress.judge.step(state, after, outcome)
    progress.state = after
    return violation is None


def drive(progress: Progress, driver: Driver, budget: int) -> None:
    """Step the run until it is over or has taken `budget` steps."""
    while progress.steps < budget and step(progress, driver):
        pass


class _ScanningDriver:
    """`execute`'s driver: the next event computed straight from the in-flight set (the same choice
    as filtering `enabled_events` through the partition adversary, minus the pointless drops): the
    admitted delivery of the lowest view, ties by the deterministic event order; when nothing is
    deliverable, `next_timeout`. Cut messages simply stay in flight. `memo` caches, per envelope,
    its sort key (or None when cut)."""

    __slots__ = ("behaviours", "network", "memo", "apply", "applied", "events")

    def __init__(self, engine, network, keep_events: bool) -> None:
        self.behaviours = engine.behaviours
        self.network = network
        self.memo: dict = {}
        self.apply = engine.apply
        self.events: list | None = [] if keep_events else None
        self.applied = self._keep if keep_events else _ignore

    def next_event(self, progress: Progress):
        state = progress.state
        memo, cuts = self.memo, self.network.cuts
        best = None
        best_key = None
        for envelope in state.in_flight:
            entry = memo.get(id(envelope))  # by identity: hashing an envelope hashes its whole message
            if entry is not None and entry[0] is envelope:
                key = entry[1]
            else:
                view = message_view(envelope.message)
                key = None if cuts(view, envelope.src, envelope.dst) else delivery_key(envelope, view)
                memo[id(envelope)] = (envelope, key)
            if key is not None and (best_key is None or key < best_key):
                best, best_key = envelope, key
        if best is not None:
            return Deliver(best)
        return next_timeout(self.behaviours, state.nodes)

    def _keep(self, state, event, after) -> None:
        self.events.append(event)


def _ignore(state, event, after) -> None:
    pass


@cyclic_gc_paused
def execute(space: TwinsSpace, scenario: tuple[int, ...], rules: str = "hotstuff", sync_views: int = 10,
            max_steps: int | None = None, keep_events: bool = False, properties=SAFETY) -> TwinsResult:
    """Run one Twins scenario on the spec and judge it. The run stops at a safety violation, once
    every honest replica has committed a block of a view after the scenario's views (live), or when
    every honest replica has passed view V + sync_views (not live)."""
    views = len(scenario)
    model = space.scenario(scenario, rules, sync_views).model()
    engine = replace(model, adversary=None)  # the driver applies the partitions itself
    driver = _ScanningDriver(engine, model.adversary, keep_events)
    progress = Progress(engine.honest_nodes, views, sync_views, engine.initial_state(), Judge(engine, properties))
    drive(progress, driver, max_steps if max_steps is not None else step_budget(space, views, sync_views))
    return progress.result(scenario, driver.events)
