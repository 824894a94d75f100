"""Twins scenarios on packed stepping: `adversaries.twins.execute`'s results, with node steps remembered across scenarios.

`PackedTwinsRunner.run(scenario)` returns exactly what `execute(space, scenario, rules,
sync_views)` returns (verdict, reason, liveness, step count), by the packing of
`model_check.packed`: a run's state is the number of each node's state (an `Interner`), the set of
envelope numbers in flight and the signature ledger. A delivery or a timeout changes one node and
adds what it sent, a function of that node's state and the event alone, so it is computed once by
the spec's own `SystemModel.apply` on a one-message state and remembered as (node number after,
envelopes sent, signatures carried). Twins scenarios of one space and rules differ in their
config only by the leader schedule, so a remembered step also keeps the (view, leader) pairs it
read and is reused only where the current scenario names the same leaders.

Three more exact shortcuts:

- Event choice, liveness and the horizon read per-number tables (a node state's view, timer and
  last committed view) and a heap of the admitted deliveries, never a whole system state.
- Judging: the spec's `Judge` checks are told each step (the node states before and after, the
  signatures added). A run any check finds suspect is rerun by `execute`, whose result is the
  official one; so is every run whose rules or properties this runner does not cover.
- Prefixes. A run is a function of the answers to the questions it asks about its scenario: who
  leads a scenario view, whether a view's partition cuts a link (asked as each message is sent).
  Up to the first iteration that asks about a view past k, a run depends on the scenario's first k
  views only; `run_sorted` keeps that position when the next scenario shares those k views, and
  the next run resumes there. A run that never asked about a view past k gives its result to the
  next scenario sharing its first k views. (The question trie of `adversaries.twins_shared`
  shares more, at a higher price per step.)
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, replace
from heapq import heapify, heappop, heappush

from adversaries.fastcheck import Judge
from adversaries.network import message_view
from adversaries.twins import TwinsBatch, TwinsResult, TwinsSpace, execute
from adversaries.twins_run import delivery_key, step_budget
from hotstuff_spec import HONEST, SAFETY, Deliver, FireTimeout, SystemState
from infrastructure.gc_pause import cyclic_gc_paused
from infrastructure.interning import Interner


class _RecordingSchedule:
    """`ExplicitSchedule(leaders)` that notes each view it is asked about while `asked` is a list."""

    __slots__ = ("leaders", "asked")

    def __init__(self, leaders: tuple[int, ...]) -> None:
        self.leaders = leaders
        self.asked: list | None = None

    def leader(self, replicas, view):
        if self.asked is not None:
            self.asked.append(view)
        if 1 <= view <= len(self.leaders):
            return self.leaders[view - 1]
        return replicas[(view - 1) % len(replicas)]  # RoundRobin, as ExplicitSchedule falls back to

    def named_leaders(self) -> tuple[int, ...]:
        return self.leaders


class _After:
    """What a judge's check may read of the state after a step, decoded on use."""

    __slots__ = ("objects", "numbers", "ledger", "submitted")

    def __init__(self, objects: list, numbers: list, ledger: set, submitted: frozenset) -> None:
        self.objects, self.numbers, self.ledger, self.submitted = objects, numbers, ledger, submitted

    @property
    def nodes(self) -> tuple:
        return tuple([self.objects[n] for n in self.numbers])

    @property
    def signatures(self) -> frozenset:
        return frozenset(self.ledger)


@dataclass(frozen=True)
class _Position:
    """Where a run stood at the start of an iteration: enough to resume it."""

    numbers: tuple
    flight: frozenset
    ledger: frozenset
    heap: tuple
    judge: Judge
    steps: int
    horizon: int | None
    top: int  # the highest scenario view asked about so far


@dataclass
class _Base:
    """What every scenario of one length shares: the engine (its config's leaders replaced per
    scenario), a judge in the initial position, the honest nodes, the step budget."""

    engine: object
    judge: Judge
    honest: tuple
    budget: int
    submitted: frozenset
    filler: tuple  # the other nodes of a one-message state (never read)
    initials: list  # (leaders read, node numbers, envelope numbers, signatures, top) of initial states seen


def unsupported(space: TwinsSpace, rules: str = "hotstuff", sync_views: int = 10) -> str | None:
    """Why `PackedTwinsRunner` does not cover these rules and scenarios, or None when it does."""
    model = space.scenario((0,), rules, sync_views).model()
    if model.network.ordered or model.network.duplicating:
        return "the network is ordered or duplicating"
    if not all(b == HONEST for b in model.behaviours):
        return "some node is not an honest replica"
    if Judge(replace(model, adversary=None), SAFETY).full:
        return "a safety property has no incremental check"
    return None


class PackedTwinsRunner:
    """Runs scenarios of one (space, rules, sync_views) on packed stepping (see the module
    docstring); `run(scenario)` equals `execute(space, scenario, rules, sync_views)` in every field.
    Remembered steps are bounded: past `limit` of them, every table is dropped (only costing
    recomputation)."""

    def __init__(self, space: TwinsSpace, rules: str = "hotstuff", sync_views: int = 10, limit: int = 400_000) -> None:
        reason = unsupported(space, rules, sync_views)
        if reason is not None:
            raise ValueError(f"packed Twins stepping does not cover this: {reason}")
        self.space, self.rules, self.sync_views, self.limit = space, rules, sync_views, limit
        # Figures, not results.
        self.misses = self.resumed_steps = self.executed_steps = 0  # steps computed by the spec, resumed, taken
        self.reused_results = self.rerun = 0
        self._reset()

    def _reset(self) -> None:
        self.nodes = Interner()
        self.envelopes = Interner()
        self._view: list[int] = []  # node number -> its view
        self._committed: list[int] = []  # node number -> view of its last committed block, -1 for none
        self._timer: list = []  # node number -> its timer's view, or None
        self._envelope_info: list[tuple] = []  # envelope number -> (view, src, dst, delivery key)
        self._steps: dict = {}  # (node number, envelope number or -1 - node) -> [(read, number, sent, signatures, top)]
        self._bases: dict[int, _Base] = {}
        self._forget()

    def _forget(self) -> None:
        """Drop the previous scenario's positions and result."""
        self._previous: tuple = ()
        self._positions: list = []
        self._previous_result: TwinsResult | None = None
        self._previous_top = 0

    # -- numbering

    def _node(self, state) -> int:
        table = self.nodes
        before = len(table)
        number = table.number(state)
        if number == before:
            self._view.append(state.view)
            self._committed.append(state.committed[-1].view if state.committed else -1)
            self._timer.append(HONEST.timer_view(state))
        return number

    def _envelope(self, envelope) -> int:
        table = self.envelopes
        before = len(table)
        number = table.number(envelope)
        if number == before:
            view = message_view(envelope.message)
            self._envelope_info.append((view, envelope.src, envelope.dst, delivery_key(envelope, view)))
        return number

    def _top(self, read: tuple, sent) -> int:
        """The highest view a step asks about: the leaders it read, the links its messages take."""
        info = self._envelope_info
        top = max((view for view, _ in read), default=0)
        for e in sent:
            view, src, dst, _ = info[e]
            if src != dst and view > top:
                top = view
        return top

    def _base(self, views: int) -> _Base:
        base = self._bases.get(views)
        if base is None:
            model = self.space.scenario((0,) * views, self.rules, self.sync_views).model()
            engine = replace(model, adversary=None)  # the runner applies the partitions itself
            initial = engine.initial_state()
            base = self._bases[views] = _Base(engine, Judge(engine, SAFETY), tuple(engine.honest_nodes),
                                              step_budget(self.space, views, self.sync_views), initial.submitted,
                                              initial.nodes, [])
        return base

    # -- running

    def run(self, scenario: tuple[int, ...]) -> TwinsResult:
        """`execute(space, scenario, rules, sync_views)`, computed on packed stepping."""
        return self._run(scenario, 0)

    @cyclic_gc_paused
    def run_sorted(self, scenarios) -> list[TwinsResult]:
        """The results of `scenarios`, in their order, computed in lexicographic order so that each
        run may resume where the one before it left the views they share."""
        scenarios = list(scenarios)
        order = sorted(range(len(scenarios)), key=scenarios.__getitem__)
        results: list = [None] * len(order)
        for position, i in enumerate(order):
            upcoming = scenarios[order[position + 1]] if position + 1 < len(order) else ()
            results[i] = self._run(scenarios[i], _shared(scenarios[i], upcoming))
        return results

    @cyclic_gc_paused
    def _run(self, scenario: tuple[int, ...], keep: int) -> TwinsResult:
        """One run; positions are kept for the next scenario's first `keep` views."""
        if len(self._steps) > self.limit:
            self._reset()
        views = len(scenario)
        base = self._base(views)
        space, sync_views = self.space, self.sync_views
        previous = self._previous if len(self._previous) == views else ()
        shared = _shared(previous, scenario)
        if self._previous_result is not None and previous and shared >= self._previous_top:
            # The previous run asked nothing about the views where this scenario differs.
            result = self._previous_result
            self.reused_results += 1
            self.resumed_steps += result.steps
            self._previous = scenario
            return TwinsResult(scenario, result.safety, result.reason, result.live, result.steps)
        positions = self._positions[: shared + 1] if previous else []
        positions += [None] * (views + 1 - len(positions))
        self._previous, self._positions, self._previous_result = scenario, positions, None

        leaders = space.scenario_leaders(scenario, sync_views)
        parts = tuple(space.elements[x][1] for x in scenario)
        objects, envelope_info, view_of, committed_of, timer_of = (
            self.nodes.objects, self._envelope_info, self._view, self._committed, self._timer)
        steps_memo, honest, budget = self._steps, base.honest, base.budget
        node_count = len(base.filler)
        engine_of_run: list = []  # the engine with this scenario's leaders, built on the first miss

        def engine():
            if not engine_of_run:
                schedule = _RecordingSchedule(leaders)
                config = replace(base.engine.config, leader_schedule=schedule)
                engine_of_run.append((replace(base.engine, config=config), schedule))
            return engine_of_run[0]

        replicas = base.engine.config.replicas
        named = len(leaders)

        def lead_of(view: int) -> int:
            return leaders[view - 1] if 1 <= view <= named else replicas[(view - 1) % len(replicas)]

        def leads(read: tuple) -> bool:
            """Whether this scenario names the leaders a remembered step read."""
            for view, leader in read:
                if lead_of(view) != leader:
                    return False
            return True

        def admitted(e: int) -> bool:
            view, src, dst, _ = envelope_info[e]
            if 1 <= view <= views and src != dst:
                labels = parts[view - 1]
                return labels[src] == labels[dst]
            return True

        resume = None
        for k in range(min(shared, views), 0, -1):
            if positions[k] is not None:
                resume = positions[k]
                break
        if resume is None:
            numbers, flight, ledger, top = self._initial(base, leaders, engine, leads)
            numbers, flight, ledger = list(numbers), set(flight), set(ledger)
            heap = [(envelope_info[e][3], e) for e in flight if admitted(e)]
            heapify(heap)
            judge, steps, horizon = base.judge.copy(), 0, None
        else:
            numbers, flight, ledger = list(resume.numbers), set(resume.flight), set(resume.ledger)
            heap, judge, steps, horizon, top = list(resume.heap), resume.judge.copy(), resume.steps, resume.horizon, resume.top
            self.resumed_steps += steps
        first = steps
        after = _After(objects, numbers, ledger, base.submitted)
        node_hooks, signature_hooks = judge.node_hooks, judge.signature_hooks
        top = min(top, views)

        honest_set = judge.honest
        recheck = True  # whether the run may be over: asked again after each step of an honest node
        while steps < budget:
            if recheck:  # -- over? (as Progress.over)
                if horizon is None:
                    highest = max([view_of[numbers[i]] for i in honest])
                    if highest > views:
                        horizon = highest + sync_views
                if horizon is not None and min([view_of[numbers[i]] for i in honest]) > horizon:
                    break
                for i in honest:
                    if committed_of[numbers[i]] <= views:
                        break
                else:
                    break
            # -- the next event: the admitted delivery first in delivery order, else the timeout
            # of the node in the lowest view (ties by node)
            if heap:
                e = heap[0][1]
                node = envelope_info[e][2]
                key = (numbers[node], e)
            else:
                node = lowest = None
                for candidate in range(node_count):
                    view = timer_of[numbers[candidate]]
                    if view is not None and (lowest is None or view < lowest):
                        node, lowest = candidate, view
                if node is None:
                    break
                e = -1
                key = (numbers[node], -1 - node)
            # -- its step, remembered with the leaders it read
            entry = None
            found = steps_memo.get(key)
            if found is not None:
                for candidate in found:
                    for view, leader in candidate[0]:
                        if lead_of(view) != leader:
                            break
                    else:
                        entry = candidate
                        break
            if entry is None:
                entry = self._compute(base, engine, numbers[node], node, e)
                if found is None:
                    steps_memo[key] = [entry]
                elif len(found) < 8:
                    found.append(entry)
                self.misses += 1
            _, number, sent, signatures, asks = entry
            if asks > top:
                asks = min(asks, views)
                if asks > top:  # a first question about views past top: positions for prefixes top..asks-1
                    for k in range(max(top, 1), min(asks, keep + 1)):
                        if positions[k] is None:
                            positions[k] = _Position(tuple(numbers), frozenset(flight), frozenset(ledger), tuple(heap),
                                                     judge.copy(), steps, horizon, top)
                    top = asks
            # -- apply it
            old = numbers[node]
            if e >= 0:
                heappop(heap)
                flight.discard(e)
                flight_changed = e not in sent
            else:
                flight_changed = False
            for s in sent:
                if s not in flight:
                    flight.add(s)
                    if s != e:
                        flight_changed = True
                    view, src, dst, order = envelope_info[s]
                    if not (1 <= view <= views and src != dst) or parts[view - 1][src] == parts[view - 1][dst]:
                        heappush(heap, (order, s))  # admitted: the view's partition does not cut it
            added = signatures - ledger if signatures else None
            if number == old:
                if not (flight_changed or added):
                    break  # stuck: the driver would choose this no-op forever
                recheck = False
            else:
                recheck = node in honest_set
            steps += 1
            numbers[node] = number
            # -- judge it
            suspect = False
            if recheck:
                before, now = objects[old], objects[number]
                for hook in node_hooks:
                    if hook(node, before, now, after):
                        suspect = True
            if added:
                ledger |= added
                for hook in signature_hooks:
                    if hook(added, after):
                        suspect = True
            if suspect:
                # The official verdict (and a run that may go on after a false alarm) is execute's.
                self.rerun += 1
                self.executed_steps += steps - first
                self._previous_top = views + 1
                return execute(space, scenario, self.rules, sync_views)
        self.executed_steps += steps - first
        live = all(committed_of[numbers[i]] > views for i in honest)
        result = TwinsResult(scenario, None, None, live, steps)
        self._previous_result, self._previous_top = result, top
        return result

    def _initial(self, base: _Base, leaders: tuple, engine, leads) -> tuple:
        """(node numbers, envelope numbers, signatures, top) of this scenario's initial state."""
        for read, numbers, flight, ledger, top in base.initials:
            if leads(read):
                return numbers, flight, ledger, top
        model, schedule = engine()
        schedule.asked = asked = []
        try:
            state = model.initial_state()
        finally:
            schedule.asked = None
        read = tuple((view, schedule.leader(model.config.replicas, view)) for view in dict.fromkeys(asked))
        numbers = tuple(self._node(node) for node in state.nodes)
        flight = tuple(sorted(self._envelope(e) for e in state.in_flight))
        entry = (read, numbers, flight, state.signatures, self._top(read, flight))
        base.initials.append(entry)
        return entry[1:]

    def _compute(self, base: _Base, engine, number: int, node: int, e: int) -> tuple:
        """A node's step by the spec's `apply` on a state holding only that node's state (and the
        delivered envelope): (leaders read, node number after, envelopes sent, signatures carried
        or None, the highest view it asks about)."""
        model, schedule = engine()
        nodes = base.filler[:node] + (self.nodes.objects[number],) + base.filler[node + 1 :]
        if e >= 0:
            envelope = self.envelopes.objects[e]
            alone = SystemState(nodes, frozenset((envelope,)), frozenset(), base.submitted)
            event = Deliver(envelope)
        else:
            alone = SystemState(nodes, frozenset(), frozenset(), base.submitted)
            event = FireTimeout(node)
        schedule.asked = asked = []
        try:
            state, outcome = model.apply(alone, event)
        finally:
            schedule.asked = None
        read = tuple((view, schedule.leader(model.config.replicas, view)) for view in dict.fromkeys(asked))
        if not outcome.changed:
            return read, number, (), None, self._top(read, ())
        sent = tuple(sorted(self._envelope(x) for x in state.in_flight))
        after = self._node(state.nodes[node]) if node in outcome.changed_nodes else number
        return read, after, sent, state.signatures or None, self._top(read, sent)


def _shared(a: tuple, b: tuple) -> int:
    """The length of the longest common prefix of a and b."""
    k = 0
    for x, y in zip(a, b):
        if x != y:
            break
        k += 1
    return k


_RUNNERS: OrderedDict = OrderedDict()


def packed_runner(space: TwinsSpace, rules: str, sync_views: int) -> PackedTwinsRunner:
    """This process's runner for (space, rules, sync_views), so that consecutive batches in a
    worker keep their remembered steps; a few are kept, least recently used dropped."""
    key = (space, rules, sync_views)
    runner = _RUNNERS.get(key)
    if runner is None:
        runner = _RUNNERS[key] = PackedTwinsRunner(space, rules, sync_views)
        while len(_RUNNERS) > 4:
            _RUNNERS.popitem(last=False)
    _RUNNERS.move_to_end(key)
    return runner


def run_packed_batch(batch: TwinsBatch) -> list[TwinsResult]:
    """The batch's results in its order, as `adversaries.twins.run_batch` gives them, computed on
    packed stepping by this process's runner."""
    return packed_runner(batch.space, batch.rules, batch.sync_views).run_sorted(batch.scenarios)
