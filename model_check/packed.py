"""Packed HotStuff states for the engine: a state is a tuple of small ints; local steps are remembered.

The same `SystemModel` the spec defines, explored faster. A packed state is

    (node_0, ..., node_{k-1}, in_flight, signatures, submitted, adversary)

where node_i numbers node i's state object, in_flight is a sorted tuple of envelope numbers, and
the last three number the signature ledger, the submitted commands and the network adversary's
state. Numbers are handed out in discovery order, so a run numbers identically every time
(ints hash to themselves: nothing depends on PYTHONHASHSEED).

No protocol logic lives here. A delivery, timeout or Byzantine action changes one node and adds
envelopes and signatures; what it does is a function of that node's state and the event alone
(the system model's contract for behaviours), so it is computed once by the spec's own
`SystemModel.apply` on a one-message state and remembered as (new node, envelopes added,
signatures added). The global successor is the union of that delta with the rest of the state,
exactly what `apply` computes. (A Byzantine node's forgery check runs on the step's first
occurrence: a strategy may send only signatures it has seen, and what it has seen is in its
state, so the check's outcome is the same wherever the step recurs.) A network adversary is asked through a lazily decoded view of the
state, so any adversary works unchanged. Properties are evaluated on fully decoded states and
their verdicts remembered per the part of the state they read (`Property.reads`; the whole packed
state for a property that does not say).

Not packed: FIFO networks (`ordered`), whose envelopes carry sequence numbers; `check_hotstuff`
uses the object model for those, and tests compare both models on state counts, verdicts and
outcomes.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import replace
from operator import itemgetter

from adversaries.network import FaultyNetwork
from hotstuff_spec.properties import (
    EACH_HONEST_NODE,
    HONEST_NODES,
    HONEST_NODES_AND_ADVERSARY,
    HONEST_NODES_AND_SUBMITTED,
    SAFETY,
    SIGNATURES,
    SOME_BLOCK_COMMITTED,
)
from hotstuff_spec.properties import Property as SpecProperty
from hotstuff_spec.system import (
    Act,
    ClientSubmit,
    Deliver,
    Drop,
    Envelope,
    FireTimeout,
    Silent,
    SystemEvent,
    SystemModel,
    SystemState,
)
from infrastructure.interning import Interner

from .engine import Property, Trace, Violation
from .hotstuff import Bounds, BoundsError, engine_property, quiet_end_kind

DELIVER, DROP, TIMEOUT, SUBMIT, ACT = range(5)
_UNKNOWN = object()
ADMISSION_MEMO = 1 << 20  # remembered network-adversary verdicts, at most (about 100 MB)


class _LazyState:
    """What a network adversary (or an observer) sees: a read-only stand-in for the SystemState,
    whose parts are decoded on first use."""

    __slots__ = ("_model", "_packed", "_nodes", "_in_flight")

    def __init__(self, model: PackedHotStuffModel, packed: tuple):
        self._model, self._packed = model, packed
        self._nodes = self._in_flight = None

    @property
    def nodes(self) -> tuple:
        if self._nodes is None:
            objects = self._model.node_table.objects
            self._nodes = tuple([objects[n] for n in self._packed[: self._model.k]])
        return self._nodes

    @property
    def in_flight(self) -> frozenset:
        if self._in_flight is None:
            objects = self._model.envelope_table.objects
            self._in_flight = frozenset([objects[e] for e in self._packed[self._model.k]])
        return self._in_flight

    @property
    def signatures(self) -> frozenset:
        return self._model.signature_table.objects[self._packed[self._model.k + 1]]

    @property
    def submitted(self) -> frozenset:
        return self._model.submitted_table.objects[self._packed[self._model.k + 2]]

    @property
    def adversary(self) -> Hashable:
        return self._model.adversary_table.objects[self._packed[self._model.k + 3]]

    sent = 0


class PackedHotStuffModel:
    """The engine's model of `scenario.model()` over packed states (see the module docstring).
    Same interface as `HotStuffModel`; `decode`, `decode_action` and `decode_trace` turn what the
    engine returns back into the spec's SystemState and SystemEvent objects."""

    portable_states = False  # numbers handed out in this process: model_check/parallel.py runs it in one process
    state_table = Interner  # the tables of a state's parts (packed_portable.py records what each step adds)
    admission_memo = ADMISSION_MEMO  # this process's share of the network verdicts remembered (`share_memos`)

    def __init__(self, scenario, bounds: Bounds | None = None, properties: Sequence[SpecProperty] | None = None):
        self.scenario = scenario
        self.bounds = bounds = Bounds() if bounds is None else bounds
        self.system: SystemModel = scenario.model()
        if self.system.network.ordered:
            raise ValueError("packed states do not cover FIFO networks (ordered=True); use HotStuffModel")
        budget = scenario.f if bounds.byzantine_budget is None else bounds.byzantine_budget
        faulty = len(self.system.faulty_identities)
        if faulty > budget:
            raise BoundsError(f"scenario has {faulty} faulty identities, over the Byzantine budget of {budget}")
        self._local = replace(self.system, adversary=None)  # one node's step, without the adversary's bookkeeping
        self.k = k = self.system.node_count
        self._flight, self._signatures, self._submitted, self._adversary = k, k + 1, k + 2, k + 3
        table = self.state_table
        self.node_table, self.envelope_table = table(), table()
        self.signature_table, self.submitted_table, self.adversary_table = table(), table(), table()
        self._event_table = Interner()
        self._kind: list[int] = []
        self._arg: list = []
        self._deliver_of: list[int] = []  # envelope number -> action number
        self._drop_of: list[int] = []
        self._dst: list[int] = []  # envelope number -> destination node
        # (node number, action number) -> (node number, envelopes added: sorted tuple and frozenset, signatures added)
        self._steps: dict = {}
        self._unions: dict = {}  # (signatures number, added) -> signatures number
        self._views: list[list] = [[] for _ in range(k)]  # per node: node number -> timer view
        network = self.system.network
        self._lossy, self._timeouts, self._duplicating = network.lossy, network.timeouts, network.duplicating
        self._workload = bool(self.system.workload)
        self._choices = [dict() for _ in range(k)]  # per node: node number -> its Act action numbers
        self._timeout_of = [self._action(FireTimeout(i)) for i in range(k)]
        self._timers = [b.timer_view for b in self.system.behaviours]
        self._spontaneous = [i for i, b in enumerate(self.system.behaviours) if not b.honest]
        self._checked_signers = frozenset(self._spontaneous)  # nodes whose sends the spec checks against the ledger
        # Nodes that may run a timer (a silent node never does): the only ones whose view bounds the search.
        self._timed = [i for i, b in enumerate(self.system.behaviours) if not isinstance(b, Silent)]
        initial = self.system.initial_state()
        self._filler = initial.nodes  # the other nodes of a one-message state (never read)
        self._initial = self.pack(initial)
        self.actions, self.next_state = self._make_actions(), self._make_next_state(with_change=False)
        self.successor = self._make_next_state(with_change=True)
        self.within_bounds = self._make_within_bounds()
        chosen = tuple(SAFETY) + (SOME_BLOCK_COMMITTED,) if properties is None else tuple(properties)
        self.spec_properties = chosen
        self._properties = [self._engine_property(p) for p in chosen]
        self._shortcuts()

    # -- numbering

    def _action(self, event: SystemEvent) -> int:
        table = self._event_table
        before = len(table)
        number = table.number(event)
        if number == before:
            if isinstance(event, (Deliver, Drop)):
                self._kind.append(DELIVER if isinstance(event, Deliver) else DROP)
                self._arg.append(self._envelope(event.envelope))
            elif isinstance(event, FireTimeout):
                self._kind.append(TIMEOUT)
                self._arg.append(event.node)
            elif isinstance(event, Act):
                self._kind.append(ACT)
                self._arg.append(event.node)
            else:
                self._kind.append(SUBMIT)
                self._arg.append(None)
        return number

    def _envelope(self, envelope: Envelope) -> int:
        table = self.envelope_table
        before = len(table)
        number = table.number(envelope)
        if number == before:
            self._dst.append(envelope.dst)
            self._deliver_of.append(-1)
            self._drop_of.append(-1)
            self._deliver_of[number] = self._action(Deliver(envelope))
            self._drop_of[number] = self._action(Drop(envelope))
        return number

    def pack(self, state: SystemState) -> tuple:
        nodes = [self._note(i, self.node_table.number(node)) for i, node in enumerate(state.nodes)]
        flight = tuple(sorted([self._envelope(e) for e in state.in_flight]))
        return (*nodes, flight, self.signature_table.number(state.signatures), self.submitted_table.number(state.submitted),
                self.adversary_table.number(state.adversary))

    def decode(self, packed: tuple) -> SystemState:
        k = self.k
        nodes = self.node_table.objects
        envelopes = self.envelope_table.objects
        return SystemState(tuple([nodes[n] for n in packed[:k]]), frozenset([envelopes[e] for e in packed[k]]),
                           self.signature_table.objects[packed[k + 1]], self.submitted_table.objects[packed[k + 2]], 0,
                           self.adversary_table.objects[packed[k + 3]])

    def view(self, packed: tuple) -> _LazyState:
        """A read-only stand-in for decode(packed) with SystemState's attributes, decoded on use."""
        return _LazyState(self, packed)

    def decode_action(self, action: int) -> SystemEvent:
        return self._event_table.objects[action]

    def decode_trace(self, trace: Trace) -> Trace:
        return Trace([self.decode(s) for s in trace.states], [self.decode_action(a) for a in trace.actions], trace.lasso_start)

    def decode_violation(self, violation: Violation) -> Violation:
        return Violation(violation.property, violation.reason, self.decode_trace(violation.trace))

    # -- the engine's interface

    def initial_states(self):
        return [self._initial]

    def _note(self, node: int, number: int) -> int:
        """Record node `node`'s timer view in its state numbered `number` (None: no timer). Every
        number at position i of a packed state comes through here for i, so lookups never miss."""
        views = self._views[node]
        if number >= len(views):
            views.extend([_UNKNOWN] * (number + 1 - len(views)))
        if views[number] is _UNKNOWN:
            views[number] = self._timers[node](self.node_table.objects[number])
        return number

    def _make_actions(self):
        """actions(state), as a closure over the tables (locals are faster than attributes)."""
        flight_at, deliver_of, drop_of, dst = self._flight, self._deliver_of, self._drop_of, self._dst
        lossy, timeouts = self._lossy, self._timeouts
        timed = [(node, self._views[node], self._timeout_of[node]) for node in self._timed]
        spontaneous, choices_of, system = self._spontaneous, self._choices, self.system
        workload, submitted_at, next_submit = self._workload, self._submitted, {}

        def actions(state: tuple) -> list[int]:
            flight = state[flight_at]  # sorted
            found = [deliver_of[e] for e in flight]
            if lossy:
                found += [drop_of[e] for e in flight]
            if timeouts != "never":
                busy = {dst[e] for e in flight} if timeouts == "when_idle" else ()
                for node, views, timeout in timed:
                    if node not in busy and views[state[node]] is not None:
                        found.append(timeout)
            if workload:
                submit = next_submit.get(state[submitted_at], _UNKNOWN)
                if submit is _UNKNOWN:  # the next command depends on the submitted ones alone
                    command = system.next_command(self.decode(state))
                    submit = next_submit[state[submitted_at]] = None if command is None else self._action(ClientSubmit(command))
                if submit is not None:
                    found.append(submit)
            for node in spontaneous:
                choices = choices_of[node]
                number = state[node]
                acts = choices.get(number)
                if acts is None:
                    options = system.behaviours[node].choices(system.config, system.rules, self.node_table.objects[number])
                    acts = choices[number] = [self._action(Act(node, c)) for c in options]
                found += acts
            if admitted is not None:
                found = admitted(state, found)
            return found

        admitted = self._make_admission()
        return actions

    def share_memos(self, processes: int) -> None:
        """This model is one of `processes` searching one space together (a partition of
        model_check/parallel.py): its bounded memos get their share of the one-process bounds, so
        the search's memory for them stays what one process's is. Each partition meets about its
        share of the timer-view combinations, and a bound of a quarter of ADMISSION_MEMO per
        worker measured no slower on relab #249 (docs/model-check.md)."""
        self.admission_memo = max(1, ADMISSION_MEMO // processes)

    def _make_admission(self):
        """admitted(state, actions) -> the actions the network adversary admits, or None without one.

        A `FaultyNetwork` decides a Deliver or Drop from the message and the nodes' timer views
        alone (adversaries/network.py: partitions and coins per message, a held message by its
        receiver's view), and a FireTimeout from the views and the messages in flight to that
        node, so its verdicts are remembered per timer views, then per action (and, for a timeout,
        the messages to its node): the memo grows with the envelopes and view combinations met,
        not with the states. Other events, and other adversaries, are asked on the state itself.
        tests/model_check/test_packed.py compares the remembered verdicts with direct evaluation."""
        system, events = self.system, self._event_table.objects
        adversary = system.adversary
        if adversary is None:
            return None
        if type(adversary) is not FaultyNetwork:
            def admitted(state: tuple, found: list) -> list:
                seen = _LazyState(self, state)
                return [a for a in found if adversary.admits(system, seen, events[a])]

            return admitted
        kinds, args, dst, views_of, memo = self._kind, self._arg, self._dst, self._views, {}
        nodes, flight_at, remembered = range(self.k), self._flight, [0]

        def admitted(state: tuple, found: list) -> list:
            views = tuple([views_of[i][state[i]] for i in nodes])
            verdicts = memo.get(views)
            if verdicts is None:
                verdicts = memo[views] = {}
            to_node, kept = None, []
            for action in found:
                kind = kinds[action]
                if kind == DELIVER or kind == DROP:
                    key = action
                elif kind == TIMEOUT:
                    if to_node is None:
                        to_node = [[] for _ in nodes]
                        for envelope in state[flight_at]:
                            to_node[dst[envelope]].append(envelope)
                    key = (action, tuple(to_node[args[action]]))
                else:
                    if adversary.admits(system, _LazyState(self, state), events[action]):
                        kept.append(action)
                    continue
                verdict = verdicts.get(key)
                if verdict is None:
                    verdict = verdicts[key] = adversary.admits(system, _LazyState(self, state), events[action])
                    remembered[0] += 1
                    if remembered[0] > self.admission_memo:  # a bound on the memo: forgetting is exact
                        memo.clear()
                        verdicts, remembered[0] = memo.setdefault(views, {}), 0
                if verdict:
                    kept.append(action)
            return kept
        return admitted

    def _local_step(self, node: int, number: int, action: int, signatures: int):
        """(node number after, envelopes added, signatures added or None): the spec's `apply` on a
        state holding only this node (and the delivered message), remembered."""
        event = self._event_table.objects[action]
        envelope = event.envelope if isinstance(event, Deliver) else None
        nodes = list(self._filler)
        nodes[node] = self.node_table.objects[number]
        # What the step signs, whatever the ledger: the ledger of the state that first takes a step
        # may already hold a signature it makes (a twin's, made by its other half), and another
        # state taking the step may not. An honest node's step never reads the ledger; a Byzantine
        # node's forgery check does, so it is given the state's.
        ledger = self.signature_table.objects[signatures] if node in self._checked_signers else frozenset()
        alone = SystemState(tuple(nodes), frozenset() if envelope is None else frozenset([envelope]), ledger)
        after, _ = self._local.apply(alone, event)
        added = frozenset([self._envelope(e) for e in after.in_flight])
        new_signatures = after.signatures - ledger
        return (self._note(node, self.node_table.number(after.nodes[node])), tuple(sorted(added)), added,
                new_signatures or None)

    def _make_next_state(self, with_change: bool):
        """next_state(state, action), as a closure over the tables; `with_change`: successor(state,
        action) -> (next state, the node the step changed: -1 for none, None for maybe several),
        what the engine hands to all_hold_on_step."""
        kinds, args, dst, steps, unions = self._kind, self._arg, self._dst, self._steps, self._unions
        flight_at, signatures_at, adversary_at = self._flight, self._signatures, self._adversary
        k, submitted_at, submissions = self.k, self._submitted, {}
        duplicating, signature_table = self._duplicating, self.signature_table
        system, events, local_step = self.system, self._event_table.objects, self._local_step
        adversary = system.adversary
        # A FaultyNetwork keeps no state (its `advance` is always None): nothing to ask per step.
        advancing = adversary is not None and type(adversary) is not FaultyNetwork

        def next_state(state: tuple, action: int) -> tuple:
            kind = kinds[action]
            after = list(state)
            if kind == DELIVER or kind == TIMEOUT or kind == ACT:
                if kind == DELIVER:
                    envelope = args[action]
                    node = dst[envelope]
                    if not duplicating:
                        flight = state[flight_at]
                        at = flight.index(envelope)
                        after[flight_at] = flight[:at] + flight[at + 1:]
                else:
                    node = args[action]
                changed = node
                key = (state[node], action)
                step = steps.get(key)
                if step is None:
                    step = steps[key] = local_step(node, state[node], action, state[signatures_at])
                number, added, added_set, signatures = step
                after[node] = number
                if added:
                    flight = after[flight_at]
                    if added_set.isdisjoint(flight):
                        after[flight_at] = tuple(sorted(flight + added))
                    else:  # a set of envelopes: one already in flight is not added twice
                        after[flight_at] = tuple(sorted(added_set.union(flight)))
                if signatures is not None:
                    key = (state[signatures_at], signatures)
                    union = unions.get(key)
                    if union is None:
                        whole = signature_table.objects[state[signatures_at]] | signatures
                        union = unions[key] = signature_table.number(whole)
                    after[signatures_at] = union
            elif kind == DROP:
                flight = state[flight_at]
                at = flight.index(args[action])
                after[flight_at] = flight[:at] + flight[at + 1:]
                changed = -1  # no node
            else:  # a client submission queues the command at every node: remembered per node states
                key = (state[:k], state[submitted_at], action)
                submitted = submissions.get(key)
                if submitted is None:
                    local, _ = self._local.apply(self.decode(state), events[action])
                    packed = self.pack(local)
                    submitted = submissions[key] = (packed[:k], packed[submitted_at])
                after[:k] = submitted[0]
                after[submitted_at] = submitted[1]
                changed = None
            if advancing:
                moved = adversary.advance(system, _LazyState(self, state), events[action], _LazyState(self, tuple(after)))
                after[adversary_at] = self.adversary_table.number(moved)
            return (tuple(after), changed) if with_change else tuple(after)

        return next_state

    def properties(self):
        return self._properties

    def _make_within_bounds(self):
        max_view, limit, flight_at = self.bounds.max_view, self.bounds.max_in_flight, self._flight
        timed = [(node, self._views[node]) for node in self._timed]

        def within_bounds(state: tuple) -> bool:
            for node, views in timed:
                view = views[state[node]]
                if view is not None and view > max_view:
                    return False
            return limit is None or len(state[flight_at]) <= limit

        return within_bounds

    def end_kind(self, state: tuple) -> str:
        return quiet_end_kind(self.system, self.decode(state))

    # -- properties

    def _shortcuts(self) -> None:
        """`all_hold_in` / `all_hold_on_step` (see the engine): one remembered verdict for all the
        `always` properties, keyed by everything they read, instead of one lookup per property;
        offered only when every one of them says what it reads."""
        state_always = [p for p in self._properties if p.expectation == "always" and p.over == "state"]
        parts = [self._positions(p.reads) for p in self.spec_properties if p.expectation == "always" and p.over == "state"]
        if state_always and None not in parts:
            positions = sorted({position for positions in parts for position in positions})
            key_of = itemgetter(*positions) if positions else (lambda state: ())
            verdicts: dict = {}

            def all_hold_in(state) -> bool:
                key = key_of(state)
                verdict = verdicts.get(key)
                if verdict is None:
                    verdict = verdicts[key] = all(p.condition(state) for p in state_always)
                return verdict

            self.all_hold_in = all_hold_in
        transition_always = [p for p in self._properties if p.expectation == "always" and p.over == "transition"]
        if transition_always and all(p.reads == EACH_HONEST_NODE for p in self.spec_properties
                                     if p.expectation == "always" and p.over == "transition"):
            honest = frozenset(self.system.honest_nodes)
            pairs: dict = {}

            def all_hold_on_step(before, after, node) -> bool:
                """`node`: what `successor` said the step changed (a node, -1 for none, None: maybe several)."""
                if node is None:
                    return False  # let the engine ask each property
                if node not in honest or before[node] == after[node]:
                    return True
                key = (before[node], after[node])
                verdict = pairs.get(key)
                if verdict is None:
                    verdict = pairs[key] = all(p.condition(before, after) for p in transition_always)
                return verdict

            self.all_hold_on_step = all_hold_on_step

    def _positions(self, reads: str | None) -> list[int] | None:
        """The positions of a packed state a property `reads`, or None when it does not say."""
        honest = list(self.system.honest_nodes)
        if reads == SIGNATURES:
            return [self._signatures]
        if reads in (HONEST_NODES, EACH_HONEST_NODE):
            return honest
        if reads == HONEST_NODES_AND_SUBMITTED:
            return honest + [self._submitted]
        if reads == HONEST_NODES_AND_ADVERSARY:
            return honest + [self._adversary]
        return None

    def _engine_property(self, prop: SpecProperty) -> Property:
        system, decode = self.system, self.decode
        parts = self._positions(prop.reads)
        if parts is None:
            project = lambda state: state  # noqa: E731  (the verdict is remembered per whole packed state)
        elif not parts:
            project = lambda state: ()  # noqa: E731
        else:
            getter = itemgetter(*parts)
            project = getter if len(parts) > 1 else (lambda state: (getter(state),))
        if prop.over == "transition":
            # The common case (a step that changed one honest node) is answered by all_hold_on_step.
            check = lambda before, after: prop.check(system, decode(before), decode(after))  # noqa: E731
        else:
            check = lambda state: prop.check(system, decode(state))  # noqa: E731
        return engine_property(prop, check, project)


def packable(scenario) -> bool:
    """Whether `PackedHotStuffModel` covers the scenario's network (everything but FIFO channels)."""
    return not scenario.network.get("ordered", False)


def packed_twin_symmetry(model: PackedHotStuffModel):
    """`reductions.twin_symmetry` over packed states: canonical(state) -> representative, or None.

    Swapping the two nodes of a twin pair swaps their entries and the src/dst of every envelope.
    Of a state and its swap, the one with the smaller (node numbers, sorted envelope numbers) is
    kept; the choice depends on the state alone, so both members of a class map to one state.
    """
    from .reductions import twin_pairs

    pairs = twin_pairs(model.system, model.scenario.adversary)
    if not pairs:
        return None
    envelopes, flight_at = model.envelope_table, model._flight
    swapped_of: list[dict[int, int]] = [dict() for _ in pairs]

    def swap_envelopes(flight: tuple, which: int, a: int, b: int) -> tuple:
        mapping = swapped_of[which]
        out = []
        for number in flight:
            other = mapping.get(number)
            if other is None:
                e = envelopes.objects[number]
                src = b if e.src == a else a if e.src == b else e.src
                dst = b if e.dst == a else a if e.dst == b else e.dst
                other = mapping[number] = model._envelope(Envelope(src, dst, e.seq, e.message))
            out.append(other)
        return tuple(sorted(out))

    def canonical(state: tuple) -> tuple:
        for which, (a, b) in enumerate(pairs):
            if state[a] < state[b]:
                continue
            flight = swap_envelopes(state[flight_at], which, a, b)
            if state[a] == state[b] and flight >= state[flight_at]:
                continue
            swapped = list(state)
            swapped[a], swapped[b], swapped[flight_at] = state[b], state[a], flight
            for node in (a, b):  # the twins' timer views, read at their new positions
                model._note(node, swapped[node])
            state = tuple(swapped)
        return state

    return canonical
