"""Checking a HotStuff scenario end to end: the object or packed model, reductions, one process or a Dask cluster.

`check_hotstuff` sits above every way of exploring a scenario (model_check/hotstuff.py's object
model, packed states, the partial-order and symmetry reductions, the distributed BFS) and picks
among them; its report carries the replayable schedule of a failure.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, replace

from adversaries.gst import (
    COMMITS_IN_WINDOW,
    NO_PREMISE_WINDOW,
    PREMISE_VIEWS,
    first_window_view,
    premise_window,
    premise_windows,
)
from adversaries.scenario import Scenario, Schedule
from hotstuff_spec.properties import SAFETY, SOME_BLOCK_COMMITTED
from hotstuff_spec.properties import Property as SpecProperty
from hotstuff_spec.system import SystemState
from infrastructure.errors import InputError

from .engine import CheckResult, Violation, check
from .hotstuff import Bounds, HotStuffModel
from .liveness import check_eventually

DEFAULT_BOUNDS = Bounds()


class CheckOptionsError(InputError):
    """Options of `check_hotstuff` that do not go together (e.g. the partial-order reduction and liveness)."""


@dataclass
class HotStuffReport:
    """The outcome of checking one scenario: the engine's result plus the schedule of a failure."""

    scenario: Scenario
    bounds: Bounds
    result: CheckResult
    violation: Violation | None
    liveness: bool
    schedule: Schedule | None = None
    inconclusive: str | None = None  # why there is no verdict on liveness (None: there is one)

    @property
    def ok(self) -> bool:
        return self.violation is None

    @property
    def verdict(self) -> str:
        """"violation", "inconclusive" (no verdict: an incomplete search, or liveness the bounds
        cannot judge) or "ok"."""
        if self.violation is not None:
            return "violation"
        return "inconclusive" if self.inconclusive is not None or not self.result.complete else "ok"

    def to_json(self) -> dict:
        violation = self.violation
        return {
            "result": self.verdict,
            "property": None if violation is None else violation.property.name,
            "reason": self.inconclusive if violation is None else violation.reason,
            "distinct_states": self.result.distinct_states,
            "transitions": self.result.transitions,
            "boundary_states": self.result.boundary_states,
            "max_depth": self.result.max_depth,
            "complete": self.result.complete,
            "stopped": self.result.stopped,
            "seconds": round(self.result.seconds, 3),
            "states_per_second": round(self.result.states_per_second) if self.result.seconds > 0 else None,
            "trace_length": None if violation is None else len(violation.trace),
            "lasso_start": None if violation is None else violation.trace.lasso_start,
            "witnesses": {name: (None if trace is None else len(trace)) for name, trace in self.result.witnesses.items()},
            "pruned": dict(self.result.pruned),
            "fingerprint": self.result.fingerprint,
            "collision_probability": self.result.collision_probability,
            "bounds": self.bounds.to_json(),
            "liveness": self.liveness,
            "scenario": self.scenario.to_json(),
        }


def check_hotstuff(
    scenario: Scenario,
    bounds: Bounds = DEFAULT_BOUNDS,
    liveness: bool = False,
    strategy: str = "bfs",
    quiet: bool = True,
    properties: Sequence[SpecProperty] | None = None,
    symmetry: bool = False,
    observe: Callable[[SystemState], Hashable] | None = None,
    cluster=None,
    packed: bool = True,
    por: bool = False,
    max_memory_mb: float | None = None,
    eventual: SpecProperty = COMMITS_IN_WINDOW,
    assume_monotone: bool | None = None,
    fingerprint: str = "exact",
    spill_mb: float | None = None,
    spill_dir: str | None = None,
    workers: int = 1,
) -> HotStuffReport:
    """Check the safety properties (and, with `liveness`, CommitsInWindow on fair lassos) of
    `scenario` within `bounds`; a failure comes with its replayable schedule. `observe(state)`
    over the visited states is collected in `report.result.outcomes` (what an audit compares); it
    is given a SystemState, or on packed states a read-only stand-in with the same attributes.
    `cluster` (a DaskExecutor or distributed.Client) runs the BFS partitioned across its workers,
    with the same result; liveness, DFS and symmetry reduction need the single-process engine.
    `packed` explores packed states (model_check/packed.py: same states, same verdicts, several
    times faster); the object model is used for FIFO networks, on a cluster, or with packed=False.
    `por` adds the partial-order reduction of model_check/por.py (safety only, packed states).
    `max_memory_mb` stops the search, incomplete, when the process's resident memory passes it.
    `eventual` is the liveness property: CommitsInWindow, or EveryHonestCommits where a corpus
    entry is judged against the absolute horizon (its premise window does not fit in memory).
    `assume_monotone` (with `por`): None decides by the Rules' behaviour whether the reduction may
    assume that locks and qc_highs only grow, and then checks it on every step (model_check/por.py).
    `fingerprint` "64" keeps 64-bit fingerprints of the visited states instead of the states (BFS,
    safety; a trace is re-executed), and `spill_mb` / `spill_dir` put its queue on disk past that
    resident memory (see `engine.check`). `workers` > 1 runs the BFS safety check partitioned
    across that many processes (model_check/packed_portable.py: packed states, the same result)."""
    chosen = tuple(properties) if properties is not None else tuple(SAFETY) + (SOME_BLOCK_COMMITTED,)
    if fingerprint != "exact" and (liveness or cluster is not None):
        raise CheckOptionsError("fingerprint mode checks safety in this process: drop --liveness or --dask, or use --fingerprint exact")
    if liveness:
        scenario = judged_for_liveness(scenario)
    # With GST at step 0 the premise window is the same in every state (the adversary's state stays 0)
    # and is looked at once; after a later GST, runs that reach no window are found as witnesses.
    stabilised_from_start = ((scenario.adversary or {}).get("params") or {}).get("gst", 0) <= 0
    if liveness and eventual not in chosen:
        chosen += (eventual,) if eventual is not COMMITS_IN_WINDOW or stabilised_from_start else (eventual, NO_PREMISE_WINDOW)
    from .packed import PackedHotStuffModel, packable, packed_twin_symmetry

    packed = packed and cluster is None and packable(scenario)
    premise = None
    if por and packed and not liveness:
        from .por import REDUCTION_PREMISE, monotone_rules

        if assume_monotone is None:
            assume_monotone = monotone_rules(scenario.model().rules)
        if assume_monotone:
            premise = REDUCTION_PREMISE
            chosen += (premise,)
    if workers > 1 and (not packed or liveness or strategy != "bfs" or symmetry or observe is not None or spill_mb is not None
                        or cluster is not None):
        raise CheckOptionsError("--workers runs the BFS safety check on packed states: drop --liveness, --strategy dfs, "
                                "--reduce symmetry, --dask, --spill-at and --spill-dir and the FIFO network, or use --workers 1")
    if workers > 1:  # every worker builds the model from these, numbering its parts as this process would
        from .packed_portable import SharedNumberingModel

        arguments = (scenario, bounds, chosen, por, premise is not None)
        model = SharedNumberingModel(*arguments)
    else:
        model = PackedHotStuffModel(scenario, bounds, chosen) if packed else HotStuffModel(scenario, bounds, chosen)
    canonical = None
    if symmetry:
        from .reductions import twin_symmetry

        canonical = packed_twin_symmetry(model) if packed else twin_symmetry(model.system, model.intern, scenario.adversary)
    reduction = None
    if por and workers == 1:
        if liveness:
            raise CheckOptionsError("the partial-order reduction keeps safety verdicts only: drop --liveness or --reduce por")
        if not packed:
            raise CheckOptionsError("the partial-order reduction needs packed states (not FIFO networks, not a Dask cluster)")
        from .por import dead_delivery_reduction

        reduction = dead_delivery_reduction(model, monotone=premise is not None)
    if observe is not None and packed:
        observe_system = observe

        def observe(state):  # the observer reads a lazily decoded view (usually just the nodes)
            return observe_system(model.view(state))
    if cluster is not None:
        if liveness or strategy != "bfs" or symmetry:
            raise CheckOptionsError("a Dask cluster runs the BFS safety check only: drop --liveness, --strategy dfs and --reduce symmetry")
        from .distributed import distributed_check

        result = distributed_check(model, cluster, max_depth=bounds.max_depth, max_states=bounds.max_states, quiet=quiet,
                                   observe=observe)
    elif workers > 1:
        from .packed_portable import REFERENCE
        from .parallel import parallel_check

        result = parallel_check(REFERENCE, workers, model=model, arguments=arguments, max_depth=bounds.max_depth,
                                max_states=bounds.max_states, max_memory_mb=max_memory_mb, fingerprint=fingerprint, quiet=quiet)
    else:
        result = check(model, strategy=strategy, max_depth=bounds.max_depth, max_states=bounds.max_states,
                       record_graph=liveness, quiet=quiet, canonical=canonical, observe=observe, reduction=reduction,
                       max_memory_mb=max_memory_mb, fingerprint=fingerprint, spill_mb=spill_mb, spill_dir=spill_dir)
    violation = result.violations[0] if result.violations else None
    if premise is not None and violation is not None and violation.property.name == premise.name:
        # A lock or qc_high went back: the assumption the reduction made fails; search without it.
        return check_hotstuff(scenario, bounds, liveness, strategy, quiet, properties, symmetry, observe, cluster, packed,
                              por, max_memory_mb, eventual, assume_monotone=False, fingerprint=fingerprint, spill_mb=spill_mb,
                              spill_dir=spill_dir, workers=workers)
    inconclusive = None
    if violation is None and liveness:
        if not result.complete:
            inconclusive = f"the search stopped ({result.stopped or 'a bound was hit'}) before liveness could be judged"
        else:
            violation = check_eventually(model, result, next(p for p in model.properties() if p.name == eventual.name))
            if violation is None and eventual is COMMITS_IN_WINDOW:
                inconclusive = _unjudged_run(model, result, packed, stabilised_from_start)
            if violation is None and inconclusive is None:
                inconclusive = _unexpanded_before_commit(result.graph, eventual.name)
    if packed:  # what the search returned, back in the spec's objects
        result.violations = [model.decode_violation(v) for v in result.violations]
        result.witnesses = {name: None if t is None else model.decode_trace(t) for name, t in result.witnesses.items()}
        violation = None if violation is None else model.decode_violation(violation)
    if violation is not None and violation.property.name == COMMITS_IN_WINDOW.name:
        system = scenario.model()
        if premise_window(system, violation.trace.states[-1].adversary) is None:  # a run ending before GST
            inconclusive, violation = no_window_reason(system, violation.trace.states[-1].adversary), None
    report = HotStuffReport(scenario, bounds, result, violation, liveness, inconclusive=inconclusive)
    if violation is not None:
        if symmetry:  # the reduced trace may jump between twins; re-derive a concrete one
            full = check_hotstuff(scenario, bounds, liveness, strategy, True, properties, symmetry=False, packed=packed,
                                  por=por, eventual=eventual, assume_monotone=assume_monotone, fingerprint=fingerprint,
                                  spill_mb=spill_mb, spill_dir=spill_dir)
            violation = full.violation
            report.violation = violation
        report.schedule = schedule_of(scenario, violation)
    return report


def judged_for_liveness(scenario: Scenario) -> Scenario:
    """The scenario whose GST adversary remembers the view at GST (after step 0 it is part of the
    state), from which the premise window is sought; the report and its schedule carry it."""
    adversary = scenario.adversary or {}
    params = adversary.get("params", {})
    if adversary.get("name") != "gst" or params.get("gst", 0) <= 0 or params.get("remember_gst_view"):
        return scenario
    return replace(scenario, adversary={"name": "gst", "params": params | {"remember_gst_view": True}})


def _unjudged_run(model, result: CheckResult, packed: bool, stabilised_from_start: bool) -> str | None:
    """Why some reachable run after GST has no premise window (so no verdict), or None."""
    system = model.system
    if stabilised_from_start:
        initial = system.adversary.initial(system)
        return None if premise_window(system, initial) is not None else no_window_reason(system, initial)
    unjudged = result.witnesses.get(NO_PREMISE_WINDOW.name)
    if unjudged is None:
        return None
    end = model.decode_trace(unjudged).states[-1] if packed else unjudged.states[-1]
    return no_window_reason(system, end.adversary)


def _unexpanded_before_commit(graph, name: str) -> str | None:
    """Why a liveness pass is no verdict: states past the bounds (view or in-flight), left
    unexpanded before the property held there, might lead anywhere; None if there are none."""
    open_ends = sum(1 for _, data in graph.nodes(data=True) if not data["expanded"] and name not in data["holds"])
    if not open_ends:
        return None
    return (f"{open_ends:,} states past the bounds were left unexpanded before {name} held there; "
            "raise the bounds (--max-in-flight, --views) to judge them")


def no_window_reason(system, adversary_state) -> str:
    """Why the GST adversary's horizon leaves no premise window, and what to change."""
    adversary = system.adversary
    since = first_window_view(adversary, adversary_state)
    if since is None:
        return f"the run ends before GST (step {adversary.gst}); lower --gst or raise --views"
    last = adversary.last_view(adversary_state)
    later = premise_windows(system.config, system.faulty_identities, since, last + 4 * len(system.config.replicas) + 8)
    if not later:
        return (f"the leader schedule has no {PREMISE_VIEWS} consecutive honest-led views from view {since} on; "
                "give --leaders with an honest window")
    # the horizon counts views from the view at GST (GlobalStabilisation.last_view): what it must be raised to
    needed = adversary.horizon + later[0].due - last
    counted = f"v{last}, {adversary.horizon} views from the view at GST," if last != adversary.horizon else f"v{last}"
    return (f"the view horizon {counted} ends before the premise can hold: the first window of {PREMISE_VIEWS} "
            f"honest-led views from view {since} on starts at view {later[0].start} and its commit is due in "
            f"view {later[0].due}; raise --views to {needed}, or give --leaders with an earlier honest window")


def schedule_of(scenario: Scenario, violation: Violation) -> Schedule:
    trace = violation.trace
    lasso = trace.lasso_start
    expect = {"property": violation.property.name, "step": len(trace) if lasso is None else None,  # 1-based
              "reason": violation.reason}
    return Schedule.from_trace(scenario, list(trace.actions), expect, lasso_start=lasso,
                               origin={"tool": "model_check", "search": "bfs"})
