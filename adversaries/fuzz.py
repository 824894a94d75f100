"""Randomized schedules: seeded random walks, ByzzFuzz-style campaigns and Twins samples, judged for
safety and liveness, with counterexamples shrunk and saved as replayable Schedule JSON.

A *run* is fully determined by (campaign, rules, strategies, seed, index): its random choices come
from random.Random(f"{campaign}:{seed}:{index}") only, so `hotswarm fuzz --seed S --runs N`
reproduces byte for byte, and any single run can be re-executed from its origin record.

Campaigns
- walk:     a random scenario (one Byzantine strategy, a twin, or none; random drops, delays,
            partitions and premature timeouts before GST), explored by a random walk over the
            enabled events until GST, then synchronously (lowest view first) for `sync_views` views.
- byzzfuzz: Winter et al. (OOPSLA 2023): r views, d of them network-fault views (a random
            partition), c of them process-fault views of one replica (small-scope mutations of
            its messages); delivery is synchronous otherwise.
- twins:    a Twins scenario (n=4, one twin, two partitions) sampled from the raw space, half the
            time biased toward views where the twin leads split (see TwinsSpace.sample_forks).
- rotation: a Byzantine leader that stays in the rotation after GST and hides its proposals, votes
            and QCs; judged differentially (no honest progress where the unmutated spec progresses).

Verdicts: the first violated `always` property of the spec (checked after every step), else a
liveness failure "EveryHonestCommits" when some honest replica commits no block of a view after
the adversarial phase before every honest replica has passed `sync_views` more views (or the run
deadlocks), else "ok" (or "undecided" when the step budget ran out first).
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace

from hotstuff_spec import SAFETY, Act, ClientSubmit, Deliver, Drop, FireTimeout, SystemModel, SystemState
from hotstuff_spec.system import event_key
from infrastructure.stopping import handing_back

from .fastcheck import Judge
from .mutants import resolve_rules
from .network import message_view, semantics
from .scenario import Scenario, ScenarioError, Schedule, replay
from .shrinking import (
    Candidate,
    replaces_twin_pair,
    roles_of,
    shorter_leader_schedules,
    shortest_schedule,
    simpler_scenarios,
    transplanted,
)
from .strategies import STRATEGIES
from .twins import TwinsSpace, execute

CAMPAIGNS = ("walk", "byzzfuzz", "twins", "rotation")
LIVENESS = "EveryHonestCommits"
DEFAULT_STRATEGIES = ("none", "twin", "silent", *STRATEGIES)


# ----------------------------------------------------------------------------- policies


def _message_view(event) -> int:
    return message_view(event.envelope.message)


def sync_policy(model: SystemModel, state: SystemState, events: Sequence) -> object:
    """Synchronous, deterministic: drops (of messages the adversary cut) first, then client
    submissions, then the delivery of the lowest view, then the timeout of the lowest view;
    spontaneous Byzantine actions are not taken."""
    best, best_key = None, None
    for event in events:
        if isinstance(event, Drop):
            rank = (0, 0)
        elif isinstance(event, ClientSubmit):
            rank = (1, 0)
        elif isinstance(event, Deliver):
            rank = (2, _message_view(event))
        elif isinstance(event, FireTimeout):
            rank = (3, model.behaviours[event.node].timer_view(state.nodes[event.node]) or 0)
        else:
            continue
        key = (rank, event_key(event))
        if best_key is None or key < best_key:
            best, best_key = event, key
    return best


WEIGHTS = {Deliver: 12.0, Drop: 1.5, FireTimeout: 1.0, ClientSubmit: 6.0, Act: 2.0}


def random_choice(rng: random.Random, events: Sequence) -> object:
    """A weighted random enabled event (events come in the model's deterministic order)."""
    weights = [WEIGHTS[type(e)] for e in events]
    pick = rng.random() * sum(weights)
    for event, weight in zip(events, weights):
        pick -= weight
        if pick < 0:
            return event
    return events[-1]


# ----------------------------------------------------------------------------- plans


@dataclass
class Plan:
    """What one run executes: a scenario, the view where the adversarial phase ends, and how the
    pre-GST phase is driven ("random" walk or "sync")."""

    scenario: Scenario
    adversarial_views: int
    driver: str = "random"
    sync_views: int = 10
    label: str = ""
    max_steps: int = 0
    progress: bool = False  # liveness = *some* honest replica commits (not every one)

    def __post_init__(self) -> None:
        if not self.max_steps:
            nodes = len(self.scenario.nodes) or self.scenario.n
            self.max_steps = 40 * (self.adversarial_views + self.sync_views) * nodes + 200


def _random_partition(rng: random.Random, nodes: int) -> list[int]:
    labels = [rng.randrange(2) for _ in range(nodes)]
    return labels


def _strategy_params(rng: random.Random, name: str, n: int, me: int) -> dict:
    if name == "equivocating-leader":
        others = [r for r in range(n) if r != me]
        k = rng.randrange(1, len(others))
        withhold = rng.random() < 0.3
        return {"split": sorted(rng.sample(others, k)), "depth": rng.randrange(1, 4), "vote_both": rng.random() < 0.7,
                "withhold": withhold, "abstain": withhold and rng.random() < 0.5, "stale_new_view": withhold and rng.random() < 0.5}
    if name == "stale-qc-forker":
        return {"depth": rng.randrange(1, 4), "pick": rng.choice(("chain", "choice", "conflict")), "keep": rng.randrange(4, 9)}
    if name == "amnesia":
        return {"auto": rng.random() < 0.5}
    if name == "view-jumper":
        return {"distance": rng.randrange(2, 5)}
    if name == "mutator":
        return {"seed": rng.randrange(1 << 30), "rate": rng.choice((0.3, 0.6, 1.0))}
    return {}


WORKLOAD = ("tx1", "tx2", "tx3", "tx4")


def leader_schedule(n: int, faulty: Sequence[int], adversarial: Sequence[int], sync_views: int) -> tuple[int, ...]:
    """Leaders of every view a run can reach: `adversarial` (the adversarial phase), then the
    honest replicas in rotation for sync_views + a margin: docs/liveness.md's premise "after
    GST, with an honest leader for enough consecutive views". (With a Byzantine replica in the
    rotation, n=4 never has more than three honest leaders in a row, and a leader that hides its
    QCs and reports stale NEW-VIEWs stalls the spec forever: see tests/adversaries/test_fuzz.py.)"""
    honest = [r for r in range(n) if r not in set(faulty)] or list(range(n))
    tail = tuple(honest[i % len(honest)] for i in range(sync_views + 2 * n + 100))  # 100: the view window
    return tuple(adversarial) + tail


def round_robin(n: int, views: int) -> tuple[int, ...]:
    return tuple((v - 1) % n for v in range(1, views + 1))


def plan_walk(rules: str, rng: random.Random, strategies: Sequence[str], n: int = 4) -> Plan:
    choice = rng.choice(list(strategies))
    me = rng.randrange(n)
    byzantine, twins = {}, ()
    if choice == "twin":
        twins = (me,)
    elif choice != "none":
        byzantine = {me: (choice, _strategy_params(rng, choice, n, me))}
    gst = rng.randrange(3, 9)
    nodes = n + len(twins)
    partitions = [(_random_partition(rng, nodes) if rng.random() < 0.35 else None) for _ in range(gst - 1)]
    adversary = {
        "partitions": partitions,
        "drop_rate": rng.choice((0.0, 0.0, 0.1, 0.3)),
        "delay_rate": rng.choice((0.0, 0.0, 0.2, 0.4)),
        "seed": rng.randrange(1 << 30),
        "gst": gst,
        "early_timeouts": rng.random() < 0.5,
    }
    leaders = leader_schedule(n, [me] if (byzantine or twins) else [], round_robin(n, gst - 1), 10)
    scenario = Scenario.make(n, rules=rules, byzantine=byzantine, twins=twins, network=semantics(),
                             adversary={"name": "faulty", "params": adversary}, workload=WORKLOAD, leaders=leaders)
    return Plan(scenario, gst - 1, "random", label=f"walk {choice}")


def plan_byzzfuzz(rules: str, rng: random.Random, strategies: Sequence[str], n: int = 4,
                  views: int = 8, network_faults: int = 2, process_faults: int = 2) -> Plan:
    """ByzzFuzz: of `views` views, `network_faults` random ones get a random two-block partition;
    one random replica mutates its messages in `process_faults` random views."""
    me = rng.randrange(n)
    twin = "twin" in strategies and rng.random() < 0.25
    nodes = n + (1 if twin else 0)
    fault_views = sorted(rng.sample(range(1, views + 1), min(network_faults, views)))
    partitions = [(_random_partition(rng, nodes) if v in fault_views else None) for v in range(1, views + 1)]
    byzantine = {}
    if not twin:
        process_views = sorted(rng.sample(range(1, views + 1), min(process_faults, views)))
        byzantine = {me: ("mutator", {"seed": rng.randrange(1 << 30), "views": process_views, "rate": 1.0})}
    scenario = Scenario.make(n, rules=rules, byzantine=byzantine, twins=(me,) if twin else (), network=semantics(),
                             adversary={"name": "faulty", "params": {"partitions": partitions, "gst": views + 1}},
                             workload=WORKLOAD, leaders=leader_schedule(n, [me], round_robin(n, views), 10))
    return Plan(scenario, views, "sync", label="byzzfuzz twin" if twin else "byzzfuzz mutator")


def plan_twins(rules: str, rng: random.Random, strategies: Sequence[str], n: int = 4) -> Plan:
    space = TwinsSpace(n, 1, 2)
    views = rng.randrange(3, 11)
    forks = rng.random() < 0.5  # half the draws favour forking twins (TwinsSpace.sample_forks: #249 needs them)
    raw = space.draw_forks(rng, views) if forks else tuple(rng.randrange(len(space.elements)) for _ in range(views))
    return Plan(space.scenario(space.canonical(raw), rules), views, "sync",
                label=f"twins V={views}" + (" forks" if forks else ""))


def plan_rotation(rules: str, rng: random.Random, strategies: Sequence[str], n: int = 4) -> Plan:
    """The Byzantine replica stays in the round-robin rotation after GST and hides what it can (its
    proposals from some replicas, its votes, its highest QC in NEW-VIEWs). The spec itself cannot
    guarantee that every honest replica commits then, so the verdict is differential: a liveness
    violation is a run in which *no* honest replica commits while the unmutated spec, on the same
    scenario, does (see `run_batch`)."""
    me = rng.randrange(n)
    others = [r for r in range(n) if r != me]
    split = sorted(rng.sample(others, rng.randrange(0, len(others))))
    params = {"split": split, "withhold": True, "abstain": rng.random() < 0.5, "stale_new_view": rng.random() < 0.5,
              "vote_both": False}
    gst = rng.randrange(1, 4)
    scenario = Scenario.make(n, rules=rules, byzantine={me: ("equivocating-leader", params)}, network=semantics(),
                             adversary={"name": "faulty", "params": {"gst": gst, "drop_rate": rng.choice((0.0, 0.2))}},
                             workload=WORKLOAD)
    return Plan(scenario, gst - 1, "sync", sync_views=12, label=f"rotation byzantine={me} split={split}", progress=True)


PLANNERS: dict[str, Callable[..., Plan]] = {"walk": plan_walk, "byzzfuzz": plan_byzzfuzz, "twins": plan_twins,
                                            "rotation": plan_rotation}


# ----------------------------------------------------------------------------- executing a plan


@dataclass
class RunResult:
    verdict: str  # "ok", "undecided", or the violated property's name
    reason: str | None
    events: list  # SystemEvent objects applied
    steps: int
    scripted: int = 0  # how many of `events` (the first ones) came from the script

    @property
    def prefix(self) -> list:
        """The scripted events: for a liveness verdict, what the synchronous continuation starts from."""
        return self.events[:self.scripted]

    @property
    def violated(self) -> bool:
        return self.verdict not in ("ok", "undecided")


def _live(model: SystemModel, state: SystemState, after_view: int, progress: bool = False) -> bool:
    if progress:
        return any(state.nodes[i].committed and state.nodes[i].committed[-1].view > after_view for i in model.honest_nodes)
    return all(state.nodes[i].committed and state.nodes[i].committed[-1].view > after_view for i in model.honest_nodes)


def _past(model: SystemModel, state: SystemState, view: int) -> bool:
    return all(state.nodes[i].view > view for i in model.honest_nodes)


def execute_plan(plan: Plan, rng: random.Random | None = None, script: Sequence | None = None,
                 model: SystemModel | None = None) -> RunResult:
    """Drive the plan's model: by `script` (event keys, skipping any not enabled) while it lasts,
    else by the plan's driver ("random" until GST, then synchronous; or synchronous throughout).

    GST is the moment an honest node first reaches the view after the adversarial ones; liveness is
    judged `sync_views` views later, counted from the highest honest view at GST (the same rule
    for a run and for its replay). A step that changes nothing means the run is stuck when every
    enabled event is such a no-op (random phase) or when the synchronous driver picks one (it
    would pick it forever)."""
    model = model or plan.scenario.model()
    judge = Judge(model, SAFETY)
    state = model.initial_state()
    events_applied: list = []
    after_view = plan.adversarial_views
    horizon = None
    pending = [tupled(k) for k in script] if script is not None else None
    position = 0
    scripted_applied = 0
    stuck = False
    while len(events_applied) < plan.max_steps:
        if _live(model, state, after_view, plan.progress):
            return RunResult("ok", None, events_applied, len(events_applied), scripted_applied)
        if horizon is None and _gst_reached(model, state, after_view + 1):
            horizon = max(state.nodes[i].view for i in model.honest_nodes) + plan.sync_views
        if horizon is not None and _past(model, state, horizon):
            break
        events = model.enabled_events(state)
        if not events:
            break
        scripted = pending is not None and position < len(pending)
        synchronous = not scripted and (plan.driver != "random" or pending is not None or horizon is not None)
        event = None
        if scripted:
            by_key = {event_key(e): e for e in events}
            while position < len(pending) and event is None:
                event = by_key.get(pending[position])
                position += 1
            if event is None:
                continue
        elif not synchronous:
            event = random_choice(rng, events)
        else:
            event = sync_policy(model, state, events)
            if event is None:
                break
        after, outcome = model.apply(state, event)
        if not outcome.changed:
            if synchronous or (not scripted and all(not model.apply(state, e)[1].changed for e in events)):
                stuck = True
                break
            continue  # a no-op is not part of the schedule
        events_applied.append(event)
        scripted_applied += scripted
        found = judge.step(state, after, outcome)
        state = after
        if found is not None:
            return RunResult(found[0], found[1], events_applied, len(events_applied), scripted_applied)
    if _live(model, state, after_view, plan.progress):
        return RunResult("ok", None, events_applied, len(events_applied), scripted_applied)
    if len(events_applied) >= plan.max_steps:
        return RunResult("undecided", "step budget exhausted", events_applied, len(events_applied), scripted_applied)
    lagging = [i for i in model.honest_nodes if not (state.nodes[i].committed and state.nodes[i].committed[-1].view > after_view)]
    how = "the run is stuck" if stuck or horizon is None else f"within {plan.sync_views} synchronous views after GST"
    return RunResult(LIVENESS, f"honest nodes {lagging} committed no block of a view after {after_view}: {how}",
                     events_applied, len(events_applied), scripted_applied)


def tupled(key):
    """A JSON event key (lists) back as the tuple `event_key` returns."""
    return tuple(tupled(k) for k in key) if isinstance(key, (list, tuple)) else key


def _gst_reached(model: SystemModel, state: SystemState, gst: int) -> bool:
    for node in model.honest_nodes:
        view = model.behaviours[node].timer_view(state.nodes[node])
        if view is not None and view >= gst:
            return True
    return False


# ----------------------------------------------------------------------------- shrinking


@dataclass
class Shrunk:
    """A shrunk counterexample: `events` run on `plan` (the simplified plan: save them with
    `schedule_of(shrunk.plan, ...)`). For a liveness verdict `events` is the prefix the synchronous
    continuation starts from (the replay regenerates the rest); `delta_debugged` is the size
    (`replayed`) before the breadth-first search, `simplified` the scenario simplifications made."""

    events: list
    raw_length: int
    evaluations: int
    seconds: float
    plan: Plan | None = None
    delta_debugged: int = 0
    simplified: tuple[str, ...] = ()
    replayed: int = 0  # the events the replay executes: `events`, and for liveness the continuation
    verdict: str = ""  # the property `events` violate: the run's, or with `any_safety` another safety property


def simpler_plans(plan: Plan, window: bool = False) -> Iterator[tuple[str, Plan]]:
    """`shrinking.simpler_scenarios` of the plan's scenario, then one adversarial view fewer; with
    `window` also one synchronous view fewer in the liveness window (only for a verdict that the
    unmutated spec's commit on the same plan guards, else a short window "stalls" every spec)."""
    for description, scenario in simpler_scenarios(plan.scenario):
        yield description, replace(plan, scenario=scenario)
    if plan.adversarial_views > 0:
        yield f"adversarial views {plan.adversarial_views - 1}", replace(plan, adversarial_views=plan.adversarial_views - 1)
    if window and plan.sync_views > 1:
        yield f"sync views {plan.sync_views - 1}", replace(plan, sync_views=plan.sync_views - 1)


def shrink(plan: Plan, events: list, verdict: str, budget_seconds: float = 20.0, max_evaluations: int = 4000,
           max_states: int = 5000, max_judgements: int = 100, simplify: bool = True, beam_width: int = 3, patience: int = 3,
           any_safety: bool = True) -> Shrunk:
    """Shrink a counterexample in three steps, each candidate judged by re-executing it
    (`execute_plan` with the candidate as script: events no longer enabled are skipped, and a
    liveness verdict is decided by the synchronous continuation):

    0. a quick result: the first of `simpler_plans` under which the schedule keeps its verdict
       and does not grow, until none does, then delta debugging (step 2); kept if steps 1 and 2,
       which start afresh from the raw schedule, do not beat it (a wall-clock budget may stop
       them early; first fit alone can take a dead end, as "node 2 honest" where a silent
       leader of view 1 leads to the shortest schedule);
    1. scenario: a beam search over `simpler_plans` (`beam_width` plans a level, ended by
       `patience` levels without a smaller schedule), each simpler plan judged with the schedule
       carried over to it (its keys, or its events' roles on the new model, or its own
       synchronous run), the simplest plan of the smallest schedule kept; a twin pair become one
       equivocating leader, which no script carries, is looked ahead: its leader schedule cut short
       (`looked_ahead`), each cut judged by its own synchronous run;
    2. events: delta debugging, removing chunks (halving their size down to single events);
       steps 1 and 2 repeat until a round of both finds nothing smaller;
    3. if a simplification was made: delta debugging on the original scenario too, the smaller
       schedule kept (a greedy simplification can lead delta debugging astray);
    4. a breadth-first search over every enabled event of the simplified scenario's model
       (`shrinking.shortest_schedule`, at most `max_states` states and `max_judgements` liveness
       judgements) for a shorter schedule, the delta-debugged one as fallback.

    A schedule's size is what its replay executes: a liveness schedule is its scripted prefix,
    the stem, and the synchronous continuation the replay regenerates from it, the loop; both
    count (`Shrunk.replayed`), the prefix breaking ties. A liveness verdict keeps only
    simplifications under which the unmutated spec still commits (and only then may the window
    shrink). A safety verdict accepts a schedule that violates any safety property the run checks
    (`any_safety`; `Shrunk.verdict` says which): the shortest evidence of a safety bug. Every step
    counts its re-executions against `max_evaluations` (4,000 by default;
    the beam spends most of them). Deterministic: no clock decides which candidate wins, the
    budget only stops the search early."""
    keys = [event_key(e) for e in events]
    start = time.monotonic()
    evaluations = 0
    liveness = verdict == LIVENESS
    # The shortest evidence of a safety bug, whichever safety property it shows first (the saved
    # file records which); a liveness verdict stays itself.
    accepted = {verdict} if liveness or not any_safety else {prop.name for prop in SAFETY}
    # A liveness verdict is the mutant's only where the unmutated spec, given the same prefix,
    # commits: without this guard an empty workload or an idle network "stalls" every spec.
    guarded = liveness and execute_plan(_reference(plan), script=keys).verdict != LIVENESS

    def fails(plan: Plan, models: tuple[SystemModel, SystemModel], candidate: list) -> Candidate | None:
        nonlocal evaluations
        evaluations += 1
        result = execute_plan(plan, script=candidate, model=models[0])
        if result.verdict not in accepted:
            return None
        found = [event_key(e) for e in (result.prefix if liveness else result.events)]
        if guarded and execute_plan(_reference(plan), script=found, model=models[1]).verdict == LIVENESS:
            return None
        return Candidate(found, len(result.events), result.verdict)

    def models_of(plan: Plan) -> tuple[SystemModel, SystemModel]:
        return plan.scenario.model(), _reference(plan).scenario.model()

    def judged_on(plan: Plan, models: tuple[SystemModel, SystemModel]) -> Callable[[list], Candidate | None]:
        return lambda candidate: fails(plan, models, candidate)

    def spent() -> bool:
        return evaluations >= max_evaluations or time.monotonic() - start > budget_seconds

    simplified: list[str] = []
    best = fails(plan, models_of(plan), keys) or Candidate(keys, len(keys), verdict)
    original, raw = plan, best

    def carried_over(before: Plan, before_model: SystemModel, events: list, after: Plan,
                     models: tuple[SystemModel, SystemModel], candidate: Candidate) -> Candidate | None:
        """The candidate judged on a simpler plan, the better of two scripts: its keys as they
        are; its events' roles (`shrinking.role_key`) played on the new model, views shifted when
        the plan lost its first views and a removed twin's events given to its replica (a new
        leader schedule or workload renames every block, so the keys alone mostly no longer
        apply); failing both, no script at all: the new plan's own synchronous run. `events`:
        the candidate's scripted events on `before`."""
        shift = len(before.scenario.leaders) - len(after.scenario.leaders)
        roles = transplanted(models[0], roles_of(before_model, events, max(shift, 0), _renaming(before, after)))
        found = None
        for script in _distinct([candidate.keys, roles]):
            moved = fails(after, models, script)
            if moved is not None and (found is None or moved.rank < found.rank):
                found = moved
        return found if found is not None or not candidate.keys else fails(after, models, [])

    def first_fit() -> None:
        """Greedily take the first of `simpler_plans` under which the schedule, as it is, keeps
        its verdict and does not grow, until none does: cheap, so a wall-clock budget that stops
        the beam search early still leaves a simplified scenario."""
        nonlocal plan, best, simplified
        rejected: set[str] = set()
        progress = True
        while progress and simplify:
            progress = False
            for description, candidate in simpler_plans(plan, window=guarded or plan.progress):
                if description in rejected:
                    continue
                if spent():
                    return
                try:
                    models = models_of(candidate)
                except ScenarioError:
                    rejected.add(description)
                    continue
                found = fails(candidate, models, best.keys)
                if found is not None and found.rank <= best.rank and not (plan.progress and not guarded and _reference_stalls(candidate)):
                    plan, best, progress = candidate, found, True
                    simplified.append(description)
                    rejected.clear()  # a simpler plan may admit what the previous one did not
                    break
                rejected.add(description)

    def first_visit(candidate: Plan, seen: set[str]) -> tuple[SystemModel, SystemModel] | None:
        """The plan's models, the first time the beam meets it (`seen`: the plans visited, which
        gains this one); None when it was seen before or its scenario does not build."""
        fingerprint = _fingerprint(candidate)
        if fingerprint in seen:
            return None
        seen.add(fingerprint)
        try:
            return models_of(candidate)
        except ScenarioError:
            return None

    def looked_ahead(child: Plan, views: int, seen: set[str]) -> tuple[Candidate, Plan, tuple[SystemModel, SystemModel], str] | None:
        """A twin pair become one Byzantine node carries no script over (its messages are the
        strategy's), and its own run may keep the verdict only once it leads fewer views: the
        smallest own synchronous run among the child's leader schedules cut short
        (`shrinking.shorter_leader_schedules`, within the `views` the parent's schedule reaches),
        with the cut that made it; None if none keeps the verdict. One re-execution per cut; `seen`:
        the beam's visited plans."""
        found = None
        for further, scenario in shorter_leader_schedules(child.scenario, views):
            if spent():
                break
            grandchild = replace(child, scenario=scenario)
            models = first_visit(grandchild, seen)
            if models is None:
                continue
            own = fails(grandchild, models, [])
            if own is not None and (found is None or own.rank < found[0].rank):
                found = (own, grandchild, models, further)
        return found

    def simplify_scenario() -> None:
        """A beam search over `simpler_plans`: each level keeps the `beam_width` plans whose
        carried-over schedule ranks first (the simpler on a tie), each plan visited once, and
        the search ends after `patience` levels without a better schedule. The simplest plan of
        the best schedule seen at any level becomes the plan. Ranking every simplification of a
        level, not taking the first that does not grow the schedule, is what finds a silent
        leader of view 1 for no-timeout-view-change (first fit took "node 2 honest"); the beam
        keeps the runners-up, since a simpler plan may pass through a larger schedule. Per level, the smallest schedule that grew is delta-debugged before it is
        ranked (a scenario that keeps the verdict by another route, say its own synchronous run,
        starts long)."""
        nonlocal plan, best, simplified
        beam = [(best, plan, models_of(plan), ())]
        seen = {_fingerprint(plan)}
        found_best, idle = beam[0], 0
        while beam and simplify and idle < patience and not spent():
            children, grown = [], []
            for candidate, parent, parent_models, made in beam:
                events = _events_of(parent, parent_models[0], candidate.keys, liveness)
                for description, child in simpler_plans(parent, window=guarded or plan.progress):
                    if spent():
                        break
                    models = first_visit(child, seen)
                    if models is None:
                        continue
                    found = carried_over(parent, parent_models[0], events, child, models, candidate)
                    steps = (description,)
                    if found is None and replaces_twin_pair(parent.scenario, child.scenario):
                        ahead = looked_ahead(child, max(_views_reached(parent_models[0], events), parent.adversarial_views + 1), seen)
                        if ahead is not None:
                            found, child, models, further = ahead
                            steps += (further,)
                    if found is None or (plan.progress and not guarded and _reference_stalls(child)):
                        continue
                    entry = [found, len(children), child, models, made + steps]
                    children.append(entry)
                    if found.rank > candidate.rank:
                        grown.append(entry)
            if grown and not spent():
                entry = min(grown, key=lambda entry: (entry[0].rank, entry[1]))
                entry[0] = _delta_debug(entry[0], judged_on(entry[2], entry[3]), spent)
            children.sort(key=lambda entry: (entry[0].rank, entry[1]))
            beam = [(found, child, models, made) for found, _, child, models, made in children[:beam_width]]
            idle += 1
            if beam and beam[0][0].rank <= found_best[0].rank:
                idle = 0 if beam[0][0].rank < found_best[0].rank else idle
                found_best = beam[0]
        best, plan = found_best[0], found_best[1]
        simplified = simplified + list(found_best[3])

    first_fit()
    best = _delta_debug(best, judged_on(plan, models_of(plan)), spent)
    quick = plan, best, simplified
    plan, best, simplified = original, raw, []  # the beam starts afresh: first fit may have taken a dead end
    rank = None
    while best.rank != rank and not spent():  # until a round of both steps finds nothing smaller
        rank = best.rank
        simplify_scenario()
        best = _delta_debug(best, judged_on(plan, models_of(plan)), spent)
    if quick[1].rank < best.rank:
        plan, best, simplified = quick
    if simplified and not spent():
        # a greedy simplification can lead delta debugging astray: keep the original scenario's
        # delta-debugged schedule when it is smaller
        unsimplified = _delta_debug(raw, judged_on(original, models_of(original)), spent)
        if unsimplified.rank < best.rank:
            plan, best, simplified = original, unsimplified, []
    models = models_of(plan)
    delta_debugged = best.size
    model = models[0]
    if max_states and not spent():
        search = shortest_schedule(
            model, _events_of(plan, model, best.keys, liveness), accepted, judged_on(plan, models),
            lambda state: _live(model, state, plan.adversarial_views, plan.progress), liveness=liveness,
            size=best.size, max_states=max_states, max_judgements=max_judgements, deadline=start + budget_seconds,
            any_event=True)
        if search.schedule is not None:
            best = search.schedule
    return Shrunk(_events_of(plan, model, best.keys, liveness), len(keys), evaluations, time.monotonic() - start,
                  plan, delta_debugged, tuple(simplified), best.size, best.verdict)


def _views_reached(model: SystemModel, events: list) -> int:
    """The highest view an honest node is in after `events`."""
    state = model.initial_state()
    for event in events:
        state, _ = model.apply(state, event)
    return max(state.nodes[i].view for i in model.honest_nodes)


def _renaming(before: Plan, after: Plan) -> Callable[[int], int]:
    """Node indices of `before` as `after` names them: a removed node (a twin) becomes the first
    node of its identity, the nodes after it move down one."""
    old, new = before.scenario.nodes, after.scenario.nodes
    if len(old) == len(new) or not old:
        return lambda index: index
    removed = next((i for i in range(len(new)) if old[i].identity != new[i].identity), len(new))
    first = next(i for i, spec in enumerate(new) if spec.identity == old[removed].identity) if any(
        spec.identity == old[removed].identity for spec in new) else removed
    return lambda index: first if index == removed else index - (index > removed)


def _distinct(scripts: list[list]) -> list[list]:
    """The scripts without repeats, in order."""
    return [script for i, script in enumerate(scripts) if script not in scripts[:i]]


def _fingerprint(plan: Plan) -> str:
    """A plan's identity for the beam's visited set (scenarios hold dicts, so they do not hash)."""
    return json.dumps([plan.scenario.to_json(), plan.adversarial_views, plan.sync_views], sort_keys=True)


def _delta_debug(best: Candidate, fails: Callable[[list], Candidate | None], spent: Callable[[], bool]) -> Candidate:
    """Remove chunks of `best.keys` (halving their size down to single events) while `fails`
    confirms a smaller schedule."""
    chunk = max(1, len(best.keys) // 2)
    while chunk >= 1:
        i = 0
        while i < len(best.keys):
            if spent():
                return best
            found = fails(best.keys[:i] + best.keys[i + chunk:])
            if found is not None and found.rank < best.rank:
                best = found
            else:
                i += chunk
        chunk //= 2
    return best


def _events_of(plan: Plan, model: SystemModel, keys: list, prefix: bool = False) -> list:
    result = execute_plan(plan, script=keys, model=model)
    return result.prefix if prefix else result.events


# ----------------------------------------------------------------------------- campaigns


@dataclass(frozen=True)
class FuzzTask:
    """One batch of runs, for the executors (module-level, picklable, JSON-able result)."""

    campaign: str
    rules: str
    seed: int
    first: int
    count: int
    strategies: tuple[str, ...] = DEFAULT_STRATEGIES


def run_seed(campaign: str, seed: int, index: int) -> random.Random:
    return random.Random(f"{campaign}:{seed}:{index}")


def make_plan(campaign: str, rules: str, seed: int, index: int, strategies: Sequence[str]) -> tuple[Plan, random.Random]:
    rng = run_seed(campaign, seed, index)
    return PLANNERS[campaign](rules, rng, strategies), rng


def run_one(campaign: str, rules: str, seed: int, index: int, strategies: Sequence[str] = DEFAULT_STRATEGIES) -> tuple[Plan, RunResult]:
    plan, rng = make_plan(campaign, rules, seed, index, strategies)
    return plan, execute_plan(plan, rng)


def _reference(plan: Plan) -> Plan:
    """The same plan under the unmutated spec."""
    return replace(plan, scenario=replace(plan.scenario, rules="hotstuff"))


def _reference_stalls(plan: Plan) -> bool:
    """Does the unmutated spec also fail to make progress on the plan's scenario?"""
    return execute_plan(_reference(plan)).verdict == LIVENESS


def run_batch(task: FuzzTask) -> dict:
    """Runs task.first .. task.first+count-1; stops at the first violation. JSON-able summary."""
    runs = steps = undecided = 0
    for index in range(task.first, task.first + task.count):
        plan, result = run_one(task.campaign, task.rules, task.seed, index, task.strategies)
        runs += 1
        steps += result.steps
        undecided += result.verdict == "undecided"
        if result.violated and result.verdict == LIVENESS and plan.progress:
            if _reference_stalls(plan):
                continue  # the unmutated spec stalls on this scenario too: a limitation, not this mutant's bug
        if result.violated:
            reason = result.reason
            if result.verdict == LIVENESS and plan.progress:
                reason = reason.replace("honest nodes", "all honest nodes") + "; the unmutated spec commits on this scenario"
            return {"runs": runs, "steps": steps, "undecided": undecided,
                    "violation": {"index": index, "property": result.verdict, "reason": reason,
                                  "length": result.steps, "label": plan.label}}
    return {"runs": runs, "steps": steps, "undecided": undecided, "violation": None}


def schedule_of(plan: Plan, events: list, verdict: str, origin: dict) -> Schedule:
    expect = {"property": verdict, "step": len(events)}  # 1-based, as replay prints it: the last event violates
    if verdict == LIVENESS:
        expect["liveness"] = {"after_view": plan.adversarial_views, "sync_views": plan.sync_views, "progress": plan.progress}
    return Schedule.from_trace(plan.scenario, events, expect, origin=origin)


@dataclass
class CampaignReport:
    seed: int
    campaign: str
    rules: str
    runs: int = 0
    steps: int = 0
    undecided: int = 0
    seconds: float = 0.0
    violation: dict | None = None
    batches: list = field(default_factory=list)

    @property
    def runs_per_second(self) -> float:
        return self.runs / self.seconds if self.seconds > 0 else 0.0


def campaign(campaigns: Sequence[str], rules: str, seed: int, runs: int | None = None, budget: float | None = None,
             strategies: Sequence[str] = DEFAULT_STRATEGIES, executor=None, batch: int = 16,
             progress: Callable[[CampaignReport], None] | None = None) -> CampaignReport:
    """Run batches round-robin over the campaign kinds until `runs` runs or `budget` seconds; stop
    at the first batch (in batch order) that holds a violation. Results are independent of the
    executor: batch i always covers the same runs. A stop (Ctrl-C, SIGTERM) propagates with the
    report of the runs done as its `partial`."""
    from infrastructure.executors import SerialExecutor

    executor = executor or SerialExecutor()
    resolve_rules(rules)  # UnknownRules (or RulesReferenceError) early, in this process
    report = CampaignReport(seed, ",".join(campaigns), rules)
    start = time.monotonic()
    jobs = getattr(executor, "jobs", 1)
    next_batch = 0
    counts = {c: 0 for c in campaigns}
    with handing_back(lambda: replace(report, seconds=time.monotonic() - start)):  # a stop carries the runs done
        while True:
            if runs is not None and report.runs >= runs:
                break
            if budget is not None and time.monotonic() - start >= budget:
                break
            tasks = []
            for _ in range(max(1, jobs * 2)):
                kind = campaigns[next_batch % len(campaigns)]
                size = batch if runs is None else max(0, min(batch, runs - report.runs - sum(t.count for t in tasks)))
                if size == 0:
                    break
                tasks.append(FuzzTask(kind, rules, seed, counts[kind], size, tuple(strategies)))
                counts[kind] += size
                next_batch += 1
            if not tasks:
                break
            # closed here, not by the collector: zip leaves the map unfinished, and a stop landing in
            # a finalizer's pool shutdown would be ignored rather than raised
            with contextlib.closing(executor.map(run_batch, tasks)) as results:
                for task, result in zip(tasks, results):
                    report.runs += result["runs"]
                    report.steps += result["steps"]
                    report.undecided += result["undecided"]
                    if result["violation"] is not None:
                        report.violation = dict(result["violation"], campaign=task.campaign)
                        break
            report.seconds = time.monotonic() - start
            if progress is not None:
                progress(report)
            if report.violation is not None:
                break
    report.seconds = time.monotonic() - start
    return report


def reproduce(violation: dict, rules: str, seed: int, strategies: Sequence[str] = DEFAULT_STRATEGIES) -> tuple[Plan, RunResult]:
    return run_one(violation["campaign"], rules, seed, violation["index"], strategies)


def save_campaign_counterexample(violation: dict, rules: str, seed: int, path: str, tool: str,
                                 strategies: Sequence[str] = DEFAULT_STRATEGIES, shrink_budget: float = 20.0):
    """Re-execute a campaign's violating run, shrink its events and save them as a Schedule at `path`.
    Returns the saved path and the Shrunk events (`shrunk.verdict`: the property the saved file
    shows, which for a safety violation may be another, shorter one than the run's)."""
    plan, result = reproduce(violation, rules, seed, strategies)
    shrunk = shrink(plan, result.events, result.verdict, budget_seconds=shrink_budget)
    origin = {"tool": tool, "seed": seed, "campaign": violation["campaign"], "run": violation["index"],
              "label": violation["label"], "raw_length": shrunk.raw_length, "raw_property": result.verdict}
    return schedule_of(shrunk.plan, shrunk.events, shrunk.verdict, origin).save(path), shrunk


# ----------------------------------------------------------------------------- Twins counterexamples


def save_counterexample(space: TwinsSpace, scenario: tuple[int, ...], rules: str, sync_views: int, out_dir: str,
                        shrink_budget: float = 20.0, name: str | None = None):
    """Re-execute the Twins scenario keeping its events, shrink them, and save a Schedule to `out_dir`
    (as `name`, by default one naming the rules, property and scenario).
    Returns (path, raw length, shrunk length, the property the saved file shows: the run's or
    another, shorter safety violation), or None if the generic replay does not confirm it."""
    result = execute(space, scenario, rules, sync_views, keep_events=True)
    plan = Plan(space.scenario(scenario, rules, sync_views), len(scenario), "sync", sync_views)
    confirmed = execute_plan(plan, script=[event_key(e) for e in result.events])
    if not confirmed.violated:
        return None
    shrunk = shrink(plan, confirmed.events, confirmed.verdict, budget_seconds=shrink_budget)
    origin = {"tool": "hotswarm twins", "n": space.n, "twins": space.twins, "partitions": space.partitions, "restrict": space.restrict,
              "scenario": list(scenario), "views": space.describe(scenario), "raw_length": len(confirmed.events),
              "raw_property": confirmed.verdict}
    schedule = schedule_of(shrunk.plan, shrunk.events, shrunk.verdict, origin)
    name = name or f"{rules}-{confirmed.verdict}-twins-n{space.n}t{space.twins}p{space.partitions}-{'.'.join(map(str, scenario))}.json"
    return schedule.save(os.path.join(out_dir, name)), len(confirmed.events), len(shrunk.events), shrunk.verdict


# ----------------------------------------------------------------------------- checking a saved schedule


def liveness_run(schedule: Schedule, model: SystemModel) -> RunResult:
    """The run a fuzzer's liveness schedule stands for: its recorded events, then the synchronous
    continuation the replay regenerates, judged against its `liveness` record."""
    bounds = schedule.expect["liveness"]
    plan = Plan(schedule.scenario, int(bounds["after_view"]), "sync", int(bounds["sync_views"]), progress=bool(bounds.get("progress")))
    return execute_plan(plan, script=schedule.events, model=model)


def shows_violation(schedule: Schedule) -> tuple[bool, str]:
    """Does the schedule still show its recorded violation? Safety: replaying it strictly ends in
    that property's violation at the recorded step. Liveness ("EveryHonestCommits" with a
    `liveness` record): after the replay, every honest node has passed `after_view + sync_views`
    (or no event is enabled) and some honest node committed no block of a view after `after_view`."""
    expect = schedule.expect or {}
    wanted = expect.get("property")
    if wanted != LIVENESS or "liveness" not in expect:
        result = replay(schedule)
        got = result.violated
        step = result.trace.violation[2] + 1 if result.trace.violation else None  # 1-based, as saved
        ok = got == wanted and (expect.get("step") is None or step == expect["step"])
        return ok, f"replay shows {got} at step {step}, expected {wanted} at step {expect.get('step')}"
    return liveness_shown(schedule, liveness_run(schedule, schedule.scenario.model()))


def liveness_shown(schedule: Schedule, result: RunResult) -> tuple[bool, str]:
    """shows_violation's verdict on a liveness schedule, from its `liveness_run`."""
    ok = result.verdict == LIVENESS and result.scripted == len(schedule.events)
    return ok, (f"replay ends in {result.verdict} after {result.scripted} of {len(schedule.events)} recorded events "
                f"and {len(result.events) - result.scripted} of the synchronous continuation")
