"""Replaying schedules: re-execute them on the spec and judge safety and lasso liveness again."""

from __future__ import annotations

import functools
from dataclasses import dataclass

from adversaries.gst import COMMITS_IN_WINDOW
from adversaries.scenario import Schedule, describe_event, replay
from hotstuff_spec.properties import ALL_PROPERTIES, EVERY_HONEST_COMMITS, violations
from hotstuff_spec.system import SystemModel

from .engine import Trace
from .render import node_name


@dataclass
class ReplayVerdict:
    property: str | None  # the violated property, or None
    summary: str
    model: SystemModel
    trace: Trace
    lines: list[str]
    matches_expectation: bool | None
    step: int | None = None  # 1-based step of a safety violation (states[step] is the violating state)


def replay_schedule(schedule: Schedule) -> ReplayVerdict:
    """Safety: the first `always` property failing along the run. A lasso (lasso_start set):
    its cycle must lead back to where it began (or, when empty, end where nothing is enabled),
    and its liveness property (CommitsInWindow, the checker's, or EveryHonestCommits, older
    schedules') must fail on every state of it."""
    played = replay(schedule, ALL_PROPERTIES)
    run, model = played.trace, played.model
    states = [run.initial] + list(run.states) if run.states else [run.initial]
    if not run.states:  # the trace recorded no states: recompute them along the events
        state = run.initial
        for event in run.events:
            state = model.apply(state, event)[0]
            states.append(state)
    trace = Trace(states, list(run.events), schedule.lasso_start)
    lines = [describe_event(e, functools.partial(node_name, model)) for e in run.events]
    expected = (schedule.expect or {}).get("property")
    violated = None
    step = None
    summary = "no property is violated by this schedule"
    if run.violation is not None:
        prop, reason, index = run.violation
        names = [p.name for p, _ in violations(model, states[index + 1], states[index])]
        violated = expected if expected in names else prop.name
        step = index + 1
        summary = f"VIOLATED {violated} at step {index + 1}: {reason}"
    elif schedule.lasso_start is None and isinstance((schedule.expect or {}).get("liveness"), dict):
        # a fuzzer's liveness schedule: judged by the fuzzer's own criterion (no progress after a
        # view within the recorded synchronous views), which the adversaries package defines
        from adversaries.fuzz import liveness_run, liveness_shown

        # the verdict is about the recorded events and the continuation: show both, so that the
        # explanation and the chart describe the run that stalled, not its (often empty) prefix
        continued = liveness_run(schedule, model)
        shown, how = liveness_shown(schedule, continued)
        states = [run.initial]
        events = continued.events
        for event in events:
            states.append(model.apply(states[-1], event)[0])
        trace = Trace(states, list(events), None)
        lines = [describe_event(e, functools.partial(node_name, model)) for e in events]
        if shown:
            violated = EVERY_HONEST_COMMITS.name
            summary = f"VIOLATED {violated} (fuzzer's bounded liveness: {how})"
        else:
            summary = f"the liveness schedule does not show its violation ({how})"
    elif schedule.lasso_start is not None:
        final = run.final
        if schedule.lasso_start == len(run.events):
            closed = not model.enabled_events(final)
            shape = "the run ends where nothing is enabled (it stutters forever)"
        else:
            closed = bool(played.lasso_closed)
            shape = f"steps {schedule.lasso_start + 1}..{len(run.events)} lead back to the state after step {schedule.lasso_start}"
        eventual = COMMITS_IN_WINDOW if expected == COMMITS_IN_WINDOW.name else EVERY_HONEST_COMMITS
        never = all(eventual.check(model, s) is not None for s in states)
        if closed and never:
            violated = eventual.name
            summary = f"VIOLATED {violated} on a lasso: {shape}, and it holds in no state of it"
        else:
            summary = f"the lasso does not show a liveness violation (closed={closed}, never committed={never})"
    matches = None if expected is None else expected == violated
    expected_step = (schedule.expect or {}).get("step")
    if matches and step is not None and expected_step is not None and expected_step != step:
        matches = False  # the saved step counts from 1, as `step` does: they must agree
        expected = f"{expected} at step {expected_step}"
    if expected is not None and (schedule.expect or {}).get("fixed"):
        # a bug since fixed: the schedule is kept to show it stays fixed (corpus/fixed/)
        summary += (f" (a fixed bug: {expected} is back)" if matches
                    else f" (a fixed bug, and it stays fixed: {schedule.expect['fixed']})")
    elif expected is not None:
        summary += f" (expected {expected}: {'reproduced' if matches else 'NOT reproduced'})"
    return ReplayVerdict(violated, summary, model, trace, lines, matches, step)
