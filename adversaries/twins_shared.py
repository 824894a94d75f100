"""Twins shared execution: the question trie, remembered transitions and `TwinsExecutor`, exactly `execute`'s results.

`execute` runs one scenario from scratch; `TwinsExecutor.run` gives exactly the same result
(verdict, reason, liveness, step count) while sharing work between the scenarios of one space,
rules and sync_views, in two exact ways:

- A trie of the questions a run asks. A run is a deterministic function of the answers to the
  questions it asks about its scenario: the leader of a scenario view (asked by the spec through
  the config's schedule) and whether the partition of a scenario view cuts a link (asked by the
  driver as each message is sent); views after V are the same for every scenario of V views.
  Every run of V views follows, from one root, a path of the first-time questions it asks,
  branching on their answers; the run's result is kept at the path's end, and resumable
  positions (system state, judge, step count, admitted deliveries) at some points along it. A
  new scenario walks the trie answering each question itself: if it reaches a result, that is
  its result (it asked nothing any earlier run did not, and answered alike); otherwise it resumes
  from the last position on its path and runs on, extending the trie. Positions are kept at the
  start of the iteration that asks a question when a second answer to it turns up (a branch), or
  that first asks about a higher view on a path walked before (a view boundary, as prefix
  sharing would); a path no earlier run took gets none (for uniform samples, most paths).
  This subsumes sharing by scenario prefix: scenarios that differ only in what no message ever
  asked (a leader never consulted, a link never used) share the whole run.
- Remembered transitions. A delivery to an honest node, or its timeout, changes only that node's
  state and adds what it sent: a pure function of (config, rules, node state, message). Within
  one space and rules the config differs between scenarios only in its leaders, so a transition
  is remembered with the leaders it asked for and reused when the current scenario names the same
  leaders for those views (model_check's packed states do the same for one model). Positions and
transitions wrap around the one driver step of twins_run (`drive`), as the driver `_Run`.
"""

from __future__ import annotations

import heapq
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass, replace
from functools import partial

from hotstuff_spec import HONEST, SAFETY, Deliver, ExplicitSchedule, SystemModel, SystemState
from infrastructure.gc_pause import cyclic_gc_paused
from infrastructure.interning import Interner

from .fastcheck import Judge
from .network import message_view
from .twins_run import Progress, TwinsResult, delivery_key, drive, next_timeout, step_budget
from .twins_space import TwinsSpace


class _LeaderLog:
    """A scenario's leader schedule (ExplicitSchedule's semantics) that reports each question about
    a scenario view's leader to the current run, and, while `asked` is a list, notes every view
    asked (for remembered transitions)."""

    __slots__ = ("inner", "leaders", "views", "run", "asked", "questions")

    def __init__(self, leaders: tuple[int, ...], views: int) -> None:
        self.inner = ExplicitSchedule(leaders)
        self.leaders = leaders
        self.views = views  # views past the scenario's are led alike in every scenario of its length
        self.run: _Run | None = None
        self.asked: list | None = None
        self.questions = tuple((view, -1, -1) for view in range(views + 1))  # "who leads view v?"

    def leader(self, replicas, view):
        if self.asked is not None:
            self.asked.append(view)
        if 1 <= view <= len(self.leaders):  # ExplicitSchedule.leader, inlined (a test compares them)
            if view <= self.views and self.run is not None:
                question = self.questions[view]
                if question not in self.run.answered:
                    self.run.ask(question)
            return self.leaders[view - 1]
        return replicas[(view - 1) % len(replicas)]

    def named_leaders(self) -> tuple[int, ...]:
        return self.inner.named_leaders()


class _RememberedTransitions:
    """Transitions of honest nodes (a delivery to a node, a node's timeout), each computed once by
    the spec's own `SystemModel.apply` on a state holding only that message in flight and no
    signatures, and remembered by (node state, envelope) together with the leaders the step asked
    for; reused when the current scenario names the same leaders for those views. The system
    successor is then rebuilt from what the step did: the node's new state, the envelopes it sent
    (added to those in flight, less the one delivered) and the signatures they carry (added to the
    ledger). That is exactly `apply` on the whole state, because a node's step reads only its own
    state and the message, and (unordered, non-duplicating network, no adversary: the Twins
    driver's) the system adds only what the step sent. Rejections and no-op timeouts are
    remembered alike.

    Node states are numbered by an `Interner` (by value, identity first: sibling scenarios reach
    equal states along different paths, so identity alone would miss most repeats). Cleared
    wholesale when full, which only costs recomputation."""

    __slots__ = ("limit", "hits", "_steps", "_number")

    def __init__(self, limit: int = 300_000) -> None:
        self.limit = limit
        self.hits = 0
        self._steps: dict = {}
        self._number = Interner()

    def apply(self, engine: SystemModel, schedule: _LeaderLog, state, event):
        """`engine.apply(state, event)`, for a Deliver or FireTimeout of an honest node."""
        delivery = event.__class__ is Deliver
        node = event.envelope.dst if delivery else event.node
        key = (self._number(state.nodes[node]), event.envelope if delivery else node)  # twins' states may be equal
        hit = self._steps.get(key)
        if hit is not None:
            for view, leader in hit[0]:
                if engine.config.leader(view) != leader:  # also asks the trie, as the step did
                    hit = None
                    break
        if hit is None:
            if len(self._steps) > self.limit:
                self._steps.clear()
                self._number.clear()
                key = (self._number(state.nodes[node]), key[1])
            alone = SystemState(state.nodes, frozenset((event.envelope,)) if delivery else frozenset(), frozenset(),
                                state.submitted, state.sent, state.adversary)
            schedule.asked = asked = []
            try:
                after, outcome = engine.apply(alone, event)
            finally:
                schedule.asked = None
            read = tuple((view, schedule.inner.leader(engine.config.replicas, view)) for view in dict.fromkeys(asked))
            if outcome.rejected is not None:
                outcome.rejected.with_traceback(None)  # kept for good: let it not hold the frames alive
            if not outcome.changed:
                hit = (read, None, None, None, outcome)  # a no-op timeout
            else:
                changed = node in outcome.changed_nodes
                hit = (read, after.nodes[node] if changed else None, after.in_flight, after.signatures, outcome)
            self._steps[key] = hit
        else:
            self.hits += 1
        read, node_state, sent, signed, outcome = hit
        if sent is None:
            return state, outcome  # the remembered outcome says nothing changed
        nodes = state.nodes
        if node_state is not None:
            nodes = nodes[:node] + (node_state,) + nodes[node + 1 :]
        in_flight = state.in_flight - {event.envelope} if delivery else state.in_flight
        if sent:
            in_flight = in_flight | sent
        signatures = state.signatures | signed if signed else state.signatures
        return SystemState(nodes, in_flight, signatures, state.submitted, state.sent, state.adversary), outcome


class _Node:
    """A point of the question trie: the first-time question asked next (None until known, and
    at a run's end), the points after each answer, a position to resume from here (a run standing
    at the start of the iteration that asks `question` first), and the result of a run ending here."""

    __slots__ = ("question", "children", "position", "result")

    def __init__(self) -> None:
        self.question: tuple | None = None
        self.children: dict = {}
        self.position: _Position | None = None
        self.result: tuple | None = None


@dataclass(frozen=True)
class _Position:
    """Where a run stood at the start of a driver iteration: enough to resume it."""

    state: object
    judge: Judge
    steps: int
    horizon: int | None
    queue: tuple  # the admitted deliveries in flight, as a heap of (sort key, envelope)


class _Trie:
    """The question trie of scenarios of one length, with its size; `TwinsExecutor` starts a new
    one when it outgrows its limits (which costs only sharing)."""

    __slots__ = ("root", "nodes", "positions")

    def __init__(self) -> None:
        self.root = _Node()
        self.nodes = 1
        self.positions = 0


def _answer(scenario_parts: tuple, leaders: tuple, question: tuple):
    view, a, b = question
    if a < 0:
        return leaders[view - 1]
    labels = scenario_parts[view - 1]
    return labels[a] != labels[b]


class _Run:
    """One scenario's run on the trie, as the `Driver` of `TwinsExecutor.run`: answers its
    questions, follows (and grows) the trie with them, and keeps a position where the trie asks for
    one. It chooses events from a heap of the admitted deliveries in flight by `delivery_key`,
    updated from the difference between consecutive in-flight sets, so that its least entry is
    exactly `execute`'s choice without rescanning every message; and applies them through the
    remembered transitions, when kept.

    Questions are asked only while `step` applies an event and tells of it (`applied`), before it
    touches the progress; and `applied` asks before it changes the heap. So a position kept then is
    the progress and heap as they stood at the start of the iteration that asked."""

    __slots__ = ("trie", "parts", "leaders", "views", "answered", "cursor", "top", "start_node",
                 "progress", "heap", "behaviours", "apply")

    def __init__(self, trie: _Trie, parts: tuple, leaders: tuple, views: int, node: _Node, answered: dict,
                 engine: SystemModel, apply) -> None:
        self.trie = trie
        self.parts = parts
        self.leaders = leaders
        self.views = views
        self.answered = answered
        self.cursor = node
        self.top = max((q[0] for q in answered), default=0)  # the highest view asked about so far
        self.start_node: _Node | None = None  # None while initialising: the root resumes from scratch
        self.progress: Progress | None = None
        self.heap: list = []
        self.behaviours = engine.behaviours
        self.apply = apply

    # -- Driver

    def next_event(self, progress: Progress):
        self.start_node = self.cursor  # where this iteration starts, on the trie
        heap = self.heap
        if heap:
            return Deliver(heap[0][1])
        return next_timeout(self.behaviours, progress.state.nodes)

    def applied(self, state, event, after) -> None:
        before, now = state.in_flight, after.in_flight
        sent = now - before
        delivered = event.__class__ is Deliver
        if len(now) != len(before) + len(sent) - delivered:
            # Not "the chosen message delivered, some sent" (say, one re-sent equal to the
            # message just delivered): rebuild the heap from the in-flight set.
            heap = self.admitted(now)
            heapq.heapify(heap)
            self.heap = heap
        else:
            heap = self.heap
            entries = self.admitted(sent)  # asks before the heap changes
            if delivered:
                heapq.heappop(heap)
            for entry in entries:
                heapq.heappush(heap, entry)

    # -- the trie

    def admitted(self, envelopes) -> list:
        """The heap entries (sort key, envelope) of the `envelopes` their view's partition does not
        cut (a cut message stays in flight and is never delivered). Every question about a cut is
        asked first, in a canonical order: a set's iteration order must not shape the trie."""
        answered = self.answered
        views = self.views
        entries = []
        new = []
        for envelope in envelopes:
            view = message_view(envelope.message)
            src, dst = envelope.src, envelope.dst
            question = None
            if 1 <= view <= views and src != dst:
                question = (view, src, dst) if src < dst else (view, dst, src)
                if question not in answered:
                    new.append(question)
            entries.append((question, delivery_key(envelope, view), envelope))
        if new:
            for question in sorted(set(new)):
                self.ask(question)
        return [(key, envelope) for question, key, envelope in entries if question is None or not answered[question]]

    def ask(self, question: tuple):
        answered = self.answered
        if question in answered:
            return answered[question]
        answer = answered[question] = _answer(self.parts, self.leaders, question)
        node = self.cursor
        if node.question is None:
            node.question = question
        elif node.question != question:
            raise RuntimeError(f"Twins trie: a run asked {question} where an earlier one asked {node.question} (a nondeterministic run)")
        children = node.children
        child = children.get(answer)
        if child is None:
            if children:  # a second answer: a branch, which later scenarios may take too
                self._keep_position()
            child = children[answer] = _Node()
            self.trie.nodes += 1
        elif question[0] > self.top >= 1:  # a new view's first question, on a path walked before
            self._keep_position()
        if question[0] > self.top:
            self.top = question[0]
        self.cursor = child
        return answer

    def _keep_position(self) -> None:
        node = self.start_node
        if node is not None and node.position is None:
            progress = self.progress  # as at the iteration's start (see above)
            node.position = _Position(progress.state, progress.judge.copy(), progress.steps, progress.horizon,
                                      tuple(self.heap))
            self.trie.positions += 1


class TwinsExecutor:
    """Runs scenarios of one (space, rules, sync_views), sharing work between them (see above).
    `run(scenario)` equals `execute(space, scenario, rules, sync_views)` in every field.

    A trie grown past `max_nodes` points or `max_positions` kept positions is dropped and regrown
    (memory is bounded; only sharing is lost)."""

    def __init__(self, space: TwinsSpace, rules: str = "hotstuff", sync_views: int = 10, max_nodes: int = 400_000,
                 max_positions: int = 20_000, remember_steps: bool = True) -> None:
        self.space = space
        self.rules = rules
        self.sync_views = sync_views
        self.max_nodes = max_nodes
        self.max_positions = max_positions
        self.transitions = _RememberedTransitions() if remember_steps else None
        self._bases: dict[int, SystemModel] = {}  # views -> model of a scenario with that many views
        self._tries: dict[int, _Trie] = {}  # views -> the question trie of scenarios of that length
        # Figures, not results: steps not re-executed thanks to the trie, steps executed, and
        # scenarios whose whole run was found in the trie.
        self.resumed_steps = 0
        self.executed_steps = 0
        self.reused_results = 0

    def _engine(self, scenario: tuple[int, ...]) -> tuple[SystemModel, _LeaderLog]:
        views = len(scenario)
        base = self._bases.get(views)
        if base is None:
            model = self.space.scenario(scenario, self.rules, self.sync_views).model()
            if model.network.ordered or model.network.duplicating or not all(b == HONEST for b in model.behaviours):
                raise ValueError("the Twins executor runs honest nodes on an unordered, non-duplicating network")
            base = self._bases[views] = replace(model, adversary=None)
        schedule = _LeaderLog(self.space.scenario_leaders(scenario, self.sync_views), views)
        return replace(base, config=replace(base.config, leader_schedule=schedule)), schedule

    def _trie(self, views: int) -> _Trie:
        trie = self._tries.get(views)
        if trie is None or trie.nodes > self.max_nodes or trie.positions > self.max_positions:
            trie = self._tries[views] = _Trie()
        return trie

    @cyclic_gc_paused
    def run(self, scenario: tuple[int, ...]) -> TwinsResult:
        views = len(scenario)
        trie = self._trie(views)
        engine, schedule = self._engine(scenario)
        leaders, parts = schedule.leaders, tuple(self.space.elements[x][1] for x in scenario)

        # Walk the trie as far as this scenario's answers lead; resume from the last position on
        # the way (the root resumes from scratch), or take the result of a run that ended there.
        node, resume, path, resume_at = trie.root, trie.root, [], 0
        while node is not None:
            if node.result is not None:
                safety, reason, live, steps = node.result
                self.reused_results += 1
                self.resumed_steps += steps
                return TwinsResult(scenario, safety, reason, live, steps)
            if node.position is not None:
                resume, resume_at = node, len(path)
            if node.question is None:
                break
            answer = _answer(parts, leaders, node.question)
            path.append((node.question, answer))
            node = node.children.get(answer)
        transitions = self.transitions
        apply = engine.apply if transitions is None else partial(transitions.apply, engine, schedule)
        run = schedule.run = _Run(trie, parts, leaders, views, resume, dict(path[:resume_at]), engine, apply)

        if resume.position is None:
            judge = Judge(engine, SAFETY)
            state = engine.initial_state()
            heap = run.admitted(state.in_flight)
            heapq.heapify(heap)
            progress = Progress(engine.honest_nodes, views, self.sync_views, state, judge)
        else:
            position = resume.position
            progress = Progress(engine.honest_nodes, views, self.sync_views, position.state, position.judge.copy(),
                                position.steps, position.horizon)
            heap = list(position.queue)
            self.resumed_steps += position.steps
        run.progress, run.heap = progress, heap
        first = progress.steps
        drive(progress, run, step_budget(self.space, views, self.sync_views))
        self.executed_steps += progress.steps - first
        result = progress.result(scenario)
        run.cursor.result = (result.safety, result.reason, result.live, result.steps)
        return result


_EXECUTORS: OrderedDict = OrderedDict()


def shared_executor(space: TwinsSpace, rules: str, sync_views: int, remember_steps: bool = True) -> TwinsExecutor:
    """This process's executor for (space, rules, sync_views), so that consecutive batches in a
    worker keep sharing work; a few are kept, least recently used dropped."""
    key = (space, rules, sync_views, remember_steps)
    executor = _EXECUTORS.get(key)
    if executor is None:
        executor = _EXECUTORS[key] = TwinsExecutor(space, rules, sync_views, remember_steps=remember_steps)
        while len(_EXECUTORS) > 4:
            _EXECUTORS.popitem(last=False)
    _EXECUTORS.move_to_end(key)
    return executor


@dataclass(frozen=True)
class TwinsBatch:
    """Scenarios of one space to execute together: the unit of work an executor ships."""

    space: TwinsSpace
    rules: str
    sync_views: int
    scenarios: tuple[tuple[int, ...], ...]
    # Remember node steps across scenarios: worth it when they share histories (enumeration in
    # order), a net cost for uniform samples (about one step in eight recurs). Speed only.
    remember_steps: bool = True


@cyclic_gc_paused
def run_batch(batch: TwinsBatch) -> list[TwinsResult]:
    """The batch's results in its order, computed by this process's shared executor in
    lexicographic order (neighbours share the longest prefixes); each result is exactly
    `execute`'s."""
    executor = shared_executor(batch.space, batch.rules, batch.sync_views, batch.remember_steps)
    order = sorted(range(len(batch.scenarios)), key=batch.scenarios.__getitem__)
    results: list = [None] * len(order)
    for i in order:
        results[i] = executor.run(batch.scenarios[i])
    return results


def batches(space: TwinsSpace, scenarios, rules: str, sync_views: int, size: int = 64,
            remember_steps: bool = True) -> Iterator[TwinsBatch]:
    chunk: list[tuple[int, ...]] = []
    for scenario in scenarios:
        chunk.append(scenario)
        if len(chunk) == size:
            yield TwinsBatch(space, rules, sync_views, tuple(chunk), remember_steps)
            chunk = []
    if chunk:
        yield TwinsBatch(space, rules, sync_views, tuple(chunk), remember_steps)

