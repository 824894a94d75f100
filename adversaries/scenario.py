"""Scenarios and schedules as data: JSON files that rebuild the system model and replay a run.

A scenario names everything that varies (n, f, rules or mutant, each node's identity and strategy,
leaders, network semantics, network adversary, workload). A schedule is a scenario plus the list
of events applied, each identified by its deterministic event key (block ids are content hashes,
so keys are stable across processes). Replaying re-executes the spec and re-checks the properties.

`expect` is {"property": NAME, "step": STEP} for a safety violation, STEP counted from 1 (the event
after which the property fails, as `hotswarm replay` prints it). Bounded-liveness counterexamples
from the fuzzers and Twins add {"liveness": {"after_view": A, "sync_views": S, "progress": bool}}: the
events end once every honest replica has passed S views after GST (the first honest view > A) or the
run is stuck, and some honest replica (with "progress": every honest replica) has committed no block
of a view after A. `adversaries.fuzz.shows_violation(schedule)` checks either kind.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hotstuff_spec import ALL_PROPERTIES, Config, ExplicitSchedule, NetworkSemantics, SystemModel
from hotstuff_spec.memo import MEMOISED
from hotstuff_spec.properties import Property
from hotstuff_spec.runner import Trace, run
from hotstuff_spec.system import SystemEvent, SystemState, event_key
from hotstuff_spec.types import message_view
from infrastructure.errors import InputError
from infrastructure.json_files import read_json, write_json

from .mutants import resolve_rules
from .registry import make_behaviour, make_network_adversary

SCHEDULE_FORMAT = "hotswarm-schedule/1"


class ScenarioError(InputError):
    """A scenario or schedule file that cannot be built, read or written; the message names the field or file."""


class ReplayError(RuntimeError):
    """A schedule's event is not enabled where the schedule says it happens (the spec changed, or
    the file does not belong to this scenario)."""


@dataclass(frozen=True)
class NodeSpec:
    identity: int
    strategy: str = "honest"
    params: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    n: int = 4
    f: int = 1
    rules: str = "hotstuff"
    nodes: tuple[NodeSpec, ...] = ()  # empty: one honest node per replica
    leaders: tuple[int, ...] = ()  # explicit leaders of views 1..len, then round-robin
    network: dict = field(default_factory=dict)  # NetworkSemantics fields
    adversary: dict | None = None  # {"name": ..., "params": {...}}
    workload: tuple = ()
    view_window: int = 100
    batch_size: int = 1

    @staticmethod
    def make(n: int = 4, f: int | None = None, rules: str = "hotstuff", byzantine: dict[int, str | tuple[str, dict]] | None = None,
             twins: tuple[int, ...] = (), **fields: Any) -> Scenario:
        """One node per replica (strategy from `byzantine`, else honest), plus a second honest
        node for each identity in `twins`."""
        f = (n - 1) // 3 if f is None else f
        nodes = []
        for identity in range(n):
            spec = (byzantine or {}).get(identity, "honest")
            name, params = (spec, {}) if isinstance(spec, str) else spec
            nodes.append(NodeSpec(identity, name, dict(params)))
        nodes.extend(NodeSpec(identity) for identity in twins)
        return Scenario(n=n, f=f, rules=rules, nodes=tuple(nodes), **fields)

    def config(self) -> Config:
        schedule = ExplicitSchedule(tuple(self.leaders)) if self.leaders else None
        extra = {"leader_schedule": schedule} if schedule else {}
        # Every driver that builds its model from a scenario opts into the validation memos.
        return Config(n=self.n, f=self.f, view_window=self.view_window, batch_size=self.batch_size, validation=MEMOISED, **extra)

    def model(self) -> SystemModel:
        """Build the system model; ScenarioError names the offending part."""
        try:
            config = self.config()
            rules = resolve_rules(self.rules)
            nodes = self.nodes or tuple(NodeSpec(r) for r in config.replicas)
            behaviours = tuple(make_behaviour(node.strategy, node.params) for node in nodes)
            network = NetworkSemantics(**self.network)
            adversary = make_network_adversary(self.adversary["name"], self.adversary.get("params")) if self.adversary else None
            return SystemModel(config, rules, behaviours, tuple(node.identity for node in nodes), network, adversary, tuple(self.workload))
        except (KeyError, ValueError, TypeError) as error:
            message = error.args[0] if isinstance(error, KeyError) and error.args else str(error)
            raise ScenarioError(f"invalid scenario: {message}") from None

    def to_json(self) -> dict:
        return {
            "n": self.n, "f": self.f, "rules": self.rules,
            "nodes": [{"identity": s.identity, "strategy": s.strategy, "params": s.params} for s in self.nodes],
            "leaders": list(self.leaders), "network": dict(self.network), "adversary": self.adversary,
            "workload": list(self.workload), "view_window": self.view_window, "batch_size": self.batch_size,
        }

    @staticmethod
    def from_json(data: dict) -> Scenario:
        if not isinstance(data, dict):
            raise ScenarioError("scenario must be a JSON object")
        known = set(Scenario.__dataclass_fields__)
        unknown = sorted(set(data) - known)
        if unknown:
            raise ScenarioError(f"unknown scenario fields {unknown}; known: {sorted(known)}")
        try:
            nodes = tuple(NodeSpec(int(d["identity"]), d.get("strategy", "honest"), dict(d.get("params", {}))) for d in data.get("nodes", ()))
        except (KeyError, TypeError, ValueError) as error:
            raise ScenarioError(f"invalid scenario nodes: {error}") from None
        fields_ = {k: v for k, v in data.items() if k != "nodes"}
        for name in ("leaders", "workload"):
            if name in fields_:
                fields_[name] = tuple(fields_[name])
        return Scenario(nodes=nodes, **fields_)


def jsonable(value: Any) -> Any:
    """Tuples become lists, recursively (what a JSON round trip does)."""
    if isinstance(value, (tuple, list)):
        return [jsonable(v) for v in value]
    return value


def describe_event(event: SystemEvent, name: Callable[[int], object] = str) -> str:
    """One line for people: 'deliver Proposal v3 from node 2 to node 0', 'timeout at node 1', ...;
    `name` turns a node index into the name people know it by (a twin as 0', say)."""
    kind = type(event).__name__
    envelope = getattr(event, "envelope", None)
    if envelope is not None:
        message = envelope.message
        view = message_view(message)
        view = "?" if view is None else view
        verb = "deliver" if kind == "Deliver" else "drop"
        return f"{verb} {type(message).__name__} v{view} from node {name(envelope.src)} to node {name(envelope.dst)}"
    if kind == "FireTimeout":
        return f"timeout at node {name(event.node)}"
    if kind == "ClientSubmit":
        return f"client submits {event.command!r}"
    if kind == "Act":
        return f"node {name(event.node)} acts: {event.choice!r}"
    return kind


@dataclass
class Schedule:
    """A replayable run: scenario, event keys, and the violation it is expected to show.

    lasso_start: for a liveness counterexample, the index at which the repeating cycle begins
    (the events from there on lead back to the state reached before them).
    """

    scenario: Scenario
    events: list[list]  # jsonable event keys
    expect: dict | None = None  # {"property": NAME, "step": STEP}, STEP 1-based
    lasso_start: int | None = None
    origin: dict = field(default_factory=dict)  # who found it: {"tool": ..., "seed": ...}
    notes: list[str] = field(default_factory=list)  # describe_event lines, for people

    @staticmethod
    def from_trace(scenario: Scenario, events: list[SystemEvent], expect: dict | None = None, **extra: Any) -> Schedule:
        return Schedule(scenario, [jsonable(event_key(e)) for e in events], expect,
                        notes=[describe_event(e) for e in events], **extra)

    def to_json(self) -> dict:
        return {"format": SCHEDULE_FORMAT, "scenario": self.scenario.to_json(), "expect": self.expect,
                "lasso_start": self.lasso_start, "origin": self.origin, "events": self.events, "notes": self.notes}

    def save(self, path: str | Path) -> Path:
        """Write the schedule, whole or not at all; ScenarioError when `path` cannot be written."""
        return write_json(path, self.to_json(), "schedule", ScenarioError, indent=1)

    @staticmethod
    def load(path: str | Path) -> Schedule:
        data = read_json(path, "schedule", ScenarioError)
        if not isinstance(data, dict) or data.get("format") != SCHEDULE_FORMAT:
            raise ScenarioError(f"schedule {path} is not a {SCHEDULE_FORMAT} file")
        if not isinstance(data.get("events"), list):
            raise ScenarioError(f"schedule {path} has no event list")
        return Schedule(Scenario.from_json(data.get("scenario")), data["events"], data.get("expect"),
                        data.get("lasso_start"), data.get("origin", {}), data.get("notes", []))


@dataclass
class Replay:
    trace: Trace
    model: SystemModel
    lasso_closed: bool | None = None  # for lassos: does the cycle return to its start state?

    @property
    def violated(self) -> str | None:
        return None if self.trace.violation is None else self.trace.violation[0].name


def replay(schedule: Schedule, properties: tuple[Property, ...] = ALL_PROPERTIES) -> Replay:
    """Re-execute the schedule on the spec, checking `always` properties after every step."""
    model = schedule.scenario.model()
    keys = list(schedule.events)
    position = 0

    def scripted(model_: SystemModel, state: SystemState, events) -> SystemEvent:
        nonlocal position
        wanted = keys[position]
        for event in events:
            if jsonable(event_key(event)) == wanted:
                position += 1
                return event
        note = schedule.notes[position] if position < len(schedule.notes) else wanted
        raise ReplayError(f"step {position + 1}: scheduled event is not enabled: {note}")

    trace = run(model, scripted, max_steps=len(keys), properties=properties, record_states=schedule.lasso_start is not None)
    if position < len(keys) and trace.violation is None:
        raise ReplayError(f"schedule stopped after {position} of {len(keys)} events: no event was enabled")
    closed = None
    if schedule.lasso_start is not None and trace.states:
        start = trace.initial if schedule.lasso_start == 0 else trace.states[schedule.lasso_start - 1]
        closed = trace.final == start
    return Replay(trace, model, closed)
