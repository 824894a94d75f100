"""Twins scenarios on an integer kernel of the HotStuff handlers: `execute`'s results, about ten times faster.

`KernelTwinsRunner.run(scenario)` returns exactly what `twins_run.execute(space, scenario,
"hotstuff", sync_views)` returns (verdict, reason, liveness, step count). It is an opt-in
accelerator outside the spec's text: the spec (`hotstuff_spec.replica`) stays the one definition
of the protocol, and tests/adversaries/test_twins_kernel.py holds this kernel to it scenario by
scenario. Why it exists: two sampled 8-view scenarios share almost no node states (docs/twins.md),
so remembering spec steps cannot pay, and a spec step (value objects, content-hashed blocks,
validation, effects, frozensets) costs several times the whole budget of 1,000 scenarios per
CPU-second.

What it runs, and why that is the spec's run:

- Only what Twins runs: the `HOTSTUFF` rules (the config's leader schedule, no timeout
  certificates, NEW-VIEWs carrying the latest vote), honest replicas and twins, an unordered
  network, no client workload (so every block carries no commands), and the `SAFETY` properties.
  `unsupported` says when anything else is asked; callers then use another runner.
- Blocks and QCs are numbers, interned by content (parent, view, justify, proposer; view, block,
  voters), so equal values get equal numbers as `Block` equality by content hash does. A replica's
  state is a row of plain fields; the handlers are `replica.on_proposal`, `on_vote`,
  `on_new_view`, `on_timeout`, `_observe_qc`, `_collect_vote` and `_propose`, transcribed for
  these rules. Messages honest replicas send are well-formed, so validation reduces to the checks
  that can fail on them (the view window, whose failure is a rejection that leaves the state as it
  was); the ones that cannot fail here (sender, leader, NEW-VIEW shape) are checked anyway, and a
  failure hands the scenario to `execute`.
- The driver's choice is `execute`'s: the admitted delivery first by (view, destination, source,
  kind), then the deterministic message order, which only breaks ties between two different
  messages of one kind, view and sender to one node: honest replicas never send such a pair, and
  a run where one appears is handed to `execute`. When nothing is deliverable, the timeout of the
  node in the lowest view (ties by node). A message its view's partition cuts is dropped at once:
  in the spec it stays in flight, undeliverable, and nothing reads it.
- Judging: the incremental checks of `SAFETY` (`hotstuff_spec.properties`), over the same data.
  A run any of them finds suspect is rerun by `execute`, whose verdict and first violation are the
  ones reported (`rerun` counts them).
- A transcription can drift from the spec it transcribes: the first run and one in every
  `spot_check_every` (500) after it are also run by `execute`, and a difference raises
  `KernelDisagrees` instead of reporting a result (about 2% of the kernel's time).
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
from heapq import heappop, heappush
from pathlib import Path

from hotstuff_spec import HONEST, HOTSTUFF
from hotstuff_spec.safety_rules import byzantine_quorum
from infrastructure.gc_pause import cyclic_gc_paused

from .twins_run import TwinsResult, execute, step_budget
from .twins_space import TwinsSpace

# Message kinds, in message_key's order: a proposal, then a vote, then a NEW-VIEW.
PROPOSAL, VOTE, NEW_VIEW = 0, 1, 2


class KernelDisagrees(RuntimeError):
    """A spot check found a kernel run whose result differs from `execute`'s: a bug, or a spec
    changed without its transcription here."""


class _Unexpected(Exception):
    """Something the kernel does not transcribe happened: the scenario goes to `execute`."""


# The code the kernel transcribes, and its digest when it was last transcribed. A change to any of
# these (a fix, a new rule, a mutation run's mutant on disk) makes `unsupported` refuse the kernel,
# so callers run the spec itself until someone has carried the change over and renewed the digest
# (tests/adversaries/test_twins_kernel.py fails until then, naming this constant).
TRANSCRIBED_MODULES = ("hotstuff_spec.replica", "hotstuff_spec.safety_rules", "hotstuff_spec.system",
                       "hotstuff_spec.properties", "hotstuff_spec.types", "hotstuff_spec.validation",
                       "hotstuff_spec.config", "adversaries.twins_run")
TRANSCRIBED_FROM = "680d98c783e1bbd09e3542d086d9ad37"


@functools.lru_cache(maxsize=1)
def spec_digest() -> str:
    """A digest of the transcribed modules' code as parsed (comments and docstrings left out, so
    only a change of behaviour-bearing text moves it), read from the files on disk."""
    hasher = hashlib.blake2b(digest_size=16)
    for name in TRANSCRIBED_MODULES:
        tree = ast.parse(Path(importlib.util.find_spec(name).origin).read_text())
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body \
                    and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
        hasher.update(name.encode() + b"\0" + ast.dump(tree).encode())
    return hasher.hexdigest()


def unsupported(space: TwinsSpace, rules: str = "hotstuff", sync_views: int = 10) -> str | None:
    """Why `KernelTwinsRunner` does not cover these rules and scenarios, or None when it does."""
    from .mutants import resolve_rules

    if spec_digest() != TRANSCRIBED_FROM:
        return "the spec changed since the kernel was transcribed from it (twins_kernel.TRANSCRIBED_FROM)"
    if resolve_rules(rules) != HOTSTUFF:
        return f"it transcribes the hotstuff rules only, not {rules}"
    model = space.scenario((0,), rules, sync_views).model()
    if model.network.ordered or model.network.duplicating:
        return "the network is ordered or duplicating"
    if not all(b == HONEST for b in model.behaviours):
        return "some node is not an honest replica"
    if model.workload:
        return "a client workload"
    return None


class KernelTwinsRunner:
    """Runs HotStuff scenarios of one (space, sync_views) on the kernel (see the module docstring);
    `run(scenario)` equals `execute(space, scenario, "hotstuff", sync_views)` in every field.
    Blocks and QCs are numbered across runs; past `limit` blocks the tables start afresh between
    runs (only costing renumbering)."""

    def __init__(self, space: TwinsSpace, rules: str = "hotstuff", sync_views: int = 10, limit: int = 200_000,
                 spot_check_every: int = 500) -> None:
        reason = unsupported(space, rules, sync_views)
        if reason is not None:
            raise ValueError(f"the Twins kernel does not cover this: {reason}")
        self.space, self.rules, self.sync_views, self.limit = space, rules, sync_views, limit
        # Every so many runs one is also run by execute and must agree (KernelDisagrees otherwise):
        # the kernel transcribes the spec, and a spec that changed must not go unnoticed. 0: never.
        self.spot_check_every = spot_check_every
        self.runs = 0
        model = space.scenario((0,), rules, sync_views).model()
        self.identities = model.identities
        self.replicas = model.config.replicas
        self.window = model.config.view_window
        self.quorum = HOTSTUFF.quorum_size(model.config.n, model.config.f)
        self.true_quorum = byzantine_quorum(model.config.n, model.config.f)  # the properties' n-f
        self.faulty = model.faulty_identities
        self.honest = tuple(model.honest_nodes)
        self.nodes_of = {r: model.nodes_of(r) for r in self.replicas}
        self.rerun = 0  # runs a safety check found suspect, rerun by execute
        self.unexpected = 0  # runs handed to execute because the kernel does not transcribe them
        self._tables: dict = {}  # views -> the round-robin leader table of runs that long
        self._fresh_tables()

    def _fresh_tables(self) -> None:
        # Block 0 is genesis (no parent, no justify); QC 0 the genesis QC.
        self.block_view, self.block_parent, self.block_justify, self.block_proposer = [0], [-1], [-1], [-1]
        self.block_number: dict = {}
        self.qc_view, self.qc_block, self.qc_voters = [0], [0], [()]
        self.qc_number: dict = {}

    def _leader_table(self, views: int, budget: int) -> list:
        """A fresh copy of the round-robin leader of each view 0 .. past the highest view a run of
        `budget` steps can reach (each view is entered by a step, and a step looks one view ahead)."""
        table = self._tables.get(views)
        if table is None:
            replicas = self.replicas
            table = self._tables[views] = [replicas[(view - 1) % len(replicas)] for view in range(budget + 16)]
        return table.copy()

    def run(self, scenario: tuple[int, ...]) -> TwinsResult:
        """`execute(space, scenario, rules, sync_views)`, computed on the kernel."""
        if len(self.block_view) > self.limit:
            self._fresh_tables()
        try:
            result = self._run(scenario)
        except (_Unexpected, IndexError):  # IndexError: a view past the leader table, which no run reaches
            self.unexpected += 1
            return execute(self.space, scenario, self.rules, self.sync_views)
        if result is None:
            self.rerun += 1
            return execute(self.space, scenario, self.rules, self.sync_views)
        self.runs += 1
        if self.spot_check_every and (self.runs - 1) % self.spot_check_every == 0:
            expected = execute(self.space, scenario, self.rules, self.sync_views)
            if expected.to_json() != result.to_json():
                raise KernelDisagrees(f"the Twins kernel disagrees with the spec on scenario {list(scenario)}: kernel "
                                      f"{result.to_json()}, execute {expected.to_json()}; the spec changed? "
                                      "--stepping packed runs the spec itself")
        return result

    @cyclic_gc_paused
    def run_all(self, scenarios) -> list[TwinsResult]:
        """The results of `scenarios`, in their order. The collector waits for the whole batch,
        not each run: resumed between runs, it rescans every table alive (a run's own values are
        acyclic), which halved the rate beside the other runners' tables."""
        return [self.run(s) for s in scenarios]

    @cyclic_gc_paused
    def _run(self, scenario: tuple[int, ...]) -> TwinsResult | None:
        """The run's result, or None when a safety check found it suspect."""
        space, sync_views = self.space, self.sync_views
        views = len(scenario)
        leaders = space.scenario_leaders(scenario, sync_views)
        parts = [space.elements[x][1] for x in scenario]
        identities, nodes_of = self.identities, self.nodes_of
        node_count, named, window, quorum = len(identities), len(leaders), self.window, self.quorum
        everyone = tuple(range(node_count))
        honest = self.honest
        honest_set = frozenset(honest)
        faulty = self.faulty
        block_view, block_parent, block_justify, block_proposer, block_number = (
            self.block_view, self.block_parent, self.block_justify, self.block_proposer, self.block_number)
        qc_view, qc_block, qc_voters, qc_number = self.qc_view, self.qc_block, self.qc_voters, self.qc_number

        budget = step_budget(space, views, sync_views)
        lead = self._leader_table(views, budget)
        lead[1 : named + 1] = leaders  # ExplicitSchedule: the scenario's leaders, then round-robin
        lead = lead.__getitem__

        # Replica state, one list per field (ReplicaState's), indexed by node.
        current = [1] * node_count  # view
        voted_view = [0] * node_count  # last_voted_view
        last_vote = [-1] * node_count  # block number, -1: None
        locked = [0] * node_count
        qc_high = [0] * node_count
        committed: list[list[int]] = [[] for _ in everyone]
        votes: list[set] = [set() for _ in everyone]  # (block, voter): vote_key is the voter
        new_views: list[set] = [set() for _ in everyone]  # (view, sender)
        proposed = [0] * node_count  # proposed_view

        outbox: list = []  # (destination nodes, message) sent by the current step
        signed: list = []  # (voter, view, block) the current step's messages carry

        block_columns = (block_parent, block_view, block_justify, block_proposer)
        qc_columns = (qc_view, qc_block, qc_voters)

        def block_of(parent: int, view: int, justify: int, proposer: int) -> int:
            return _intern(block_number, block_columns, (parent, view, justify, proposer))

        def qc_of(view: int, block: int, voters: tuple) -> int:
            return _intern(qc_number, qc_columns, (view, block, voters))

        def extends(block: int, ancestor: int) -> bool:  # types.extends
            floor = block_view[ancestor]
            while block >= 0:
                if block_view[block] < floor:
                    return False
                if block == ancestor:
                    return True
                block = block_parent[block]
            return False

        def observe(node: int, qc: int) -> None:  # replica._observe_qc under HOTSTUFF
            one = qc_block[qc]
            justify = block_justify[one]
            if justify >= 0:  # lock_on_two_chain
                two = qc_block[justify]
                if block_view[two] > block_view[locked[node]]:
                    locked[node] = two
                two_justify = block_justify[two]
                if two_justify >= 0:  # commit_on_consecutive_three_chain
                    three = qc_block[two_justify]
                    if (block_parent[one] == two and block_parent[two] == three
                            and block_view[one] == block_view[two] + 1 == block_view[three] + 2):
                        commit(node, three)
            if qc_view[qc] > qc_view[qc_high[node]]:  # keep_higher_qc
                qc_high[node] = qc
            if qc_view[qc] + 1 > current[node]:  # _enter_view
                current[node] = qc_view[qc] + 1

        def commit(node: int, target: int) -> None:  # replica._commit, no commands
            log = committed[node]
            last = block_view[log[-1]] if log else 0
            if block_view[target] <= last:
                return
            newly = []
            while target >= 0 and block_view[target] > last:
                newly.append(target)
                target = block_parent[target]
            newly.reverse()
            log.extend(newly)

        def propose(node: int, view: int, qc: int) -> None:  # replica._propose
            me = identities[node]
            if lead(view) != me or proposed[node] >= view or current[node] > view:
                return
            block = block_of(qc_block[qc], view, qc, me)
            if view > current[node]:
                current[node] = view
            proposed[node] = view
            outbox.append((everyone, (PROPOSAL, block)))

        def collect(node: int, block: int, voter: int) -> bool:  # replica._collect_vote
            view = block_view[block]
            high = qc_view[qc_high[node]]
            if view <= high:
                return False
            entry = (block, voter)
            held = votes[node]
            if entry in held:
                return False
            held = {e for e in held if block_view[e[0]] > high}
            held.add(entry)
            voters = {e[1] for e in held if e[0] == block}
            if len(voters) < quorum:
                votes[node] = held
                return False
            qc = qc_of(view, block, tuple(sorted(voters)))
            votes[node] = {e for e in held if block_view[e[0]] > view}
            observe(node, qc)
            return True

        def out_of_range(node: int, view: int, qc_view_carried: int) -> bool:  # validation.check_view_in_range
            floor = current[node]
            if qc_view_carried >= floor:
                floor = qc_view_carried + 1
            return view > floor + window  # (and below 1, which no view of these messages is)

        def on_proposal(node: int, sender: int, block: int) -> None:
            view, justify = block_view[block], block_justify[block]
            if block_proposer[block] != sender or lead(view) != sender:
                raise _Unexpected
            if out_of_range(node, view, qc_view[justify]):
                return  # rejected: the state stays
            votes_now = (view >= current[node] and view > voted_view[node]
                         and (extends(block, locked[node]) or qc_view[justify] > block_view[locked[node]]))
            observe(node, justify)
            if view > current[node]:
                current[node] = view
            if votes_now:
                voted_view[node] = view
                last_vote[node] = block
                me = identities[node]
                outbox.append((nodes_of[lead(view + 1)], (VOTE, block, me)))
                signed.append((me, view, block))

        def on_vote(node: int, block: int, voter: int) -> None:
            view = block_view[block]
            if out_of_range(node, view, qc_view[block_justify[block]]):
                return
            if lead(view + 1) != identities[node]:
                return
            if collect(node, block, voter):
                propose(node, view + 1, qc_high[node])

        def on_new_view(node: int, sender: int, view: int, qc: int, vote: int) -> None:
            carried = qc_view[qc]
            if carried >= view:
                raise _Unexpected
            if out_of_range(node, view, carried):
                return
            if vote >= 0:
                vote_view = block_view[vote]
                if out_of_range(node, vote_view, qc_view[block_justify[vote]]) or vote_view >= view:
                    return
            observe(node, qc)
            me = identities[node]
            if lead(view) != me or view < current[node] or proposed[node] >= view:
                return
            if vote >= 0:
                collect(node, vote, sender)
            entry = (view, sender)
            held = new_views[node]
            if entry in held:
                return
            floor = current[node]
            held = {e for e in held if e[0] >= floor}
            held.add(entry)
            if sum(1 for e in held if e[0] == view) < quorum:
                new_views[node] = held
                return
            new_views[node] = {e for e in held if e[0] > view}
            propose(node, view, qc_high[node])

        def on_timeout(node: int) -> None:
            view = current[node] + 1
            current[node] = view
            me = identities[node]
            vote = last_vote[node]
            if vote < 0 or voted_view[node] <= qc_view[qc_high[node]]:
                vote = -1
            else:
                signed.append((me, block_view[vote], vote))
            outbox.append((nodes_of[lead(view)], (NEW_VIEW, view, qc_high[node], me, vote)))

        # -- the network: the admitted messages in flight, by heap key (view, destination, source,
        # kind). A message the view's partition cuts stays in flight in the spec and is never
        # delivered, and nothing else reads it: the kernel drops it.
        heap: list = []
        queued: dict = {}

        def send(node: int) -> None:
            """Put the step's outbox in flight."""
            for targets, message in outbox:
                kind = message[0]
                view = message[1] if kind == NEW_VIEW else block_view[message[1]]  # types.message_view
                labels = parts[view - 1] if 1 <= view <= views else None
                for target in targets:
                    if labels is not None and target != node and labels[node] != labels[target]:
                        continue  # cut by the view's partition
                    key = (view, target, node, kind)
                    held = queued.get(key)
                    if held is None:
                        queued[key] = message
                        heappush(heap, key)
                    elif held != message:
                        raise _Unexpected  # two messages execute would order by block id
            outbox.clear()

        for node in everyone:  # SystemModel.initial_state: replica.initial_state's proposal
            propose(node, 1, 0)
            send(node)

        # -- the judge: SAFETY's incremental checks (hotstuff_spec.properties)
        agreed: list = []  # _AgreementSteps' ledger
        ledger: set = set()
        voted_for: dict = {}  # _VoteOnceSteps: (voter, view) -> block
        signers: dict = {}  # _UniqueQCSteps: (view, block) -> honest signers
        certifiable: dict = {}  # view -> certifiable blocks
        needed = self.true_quorum - len(faulty)
        true_quorum = self.true_quorum

        steps = 0
        horizon = None
        moved = grown = False  # whether the last step moved an honest node's view, grew its log
        live_nodes: set = set()  # honest nodes that committed a block of a view after the scenario's
        while steps < budget:
            # Progress.over, asked only when its answer may have changed
            if moved:
                if horizon is None:
                    highest = max([current[i] for i in honest])
                    if highest > views:
                        horizon = highest + sync_views
                if horizon is not None and min([current[i] for i in honest]) > horizon:
                    break
            if grown:
                if block_view[committed[node][-1]] > views:
                    live_nodes.add(node)
                    if len(live_nodes) == len(honest):
                        break
            if heap:
                key = heappop(heap)
                message = queued.pop(key)
                node, source = key[1], key[2]
            else:
                node = message = None
                lowest = 0
                for candidate in everyone:
                    if node is None or current[candidate] < lowest:
                        node, lowest = candidate, current[candidate]
            judged = node in honest_set
            if judged:
                old_view, old_locked, old_high, old_length = current[node], locked[node], qc_high[node], len(committed[node])
            if message is None:
                on_timeout(node)
            else:
                sender = identities[source]
                kind = message[0]
                if kind == PROPOSAL:
                    on_proposal(node, sender, message[1])
                elif kind == VOTE:
                    if message[2] != sender:
                        raise _Unexpected
                    on_vote(node, message[1], message[2])
                else:
                    if message[3] != sender:
                        raise _Unexpected
                    on_new_view(node, sender, message[1], message[2], message[4])
            if outbox:
                if message is not None and source == node and any(m == message for _, m in outbox):
                    raise _Unexpected  # a node re-sending what it was given: execute judges whether that is a no-op
                send(node)
            steps += 1
            suspect = moved = grown = False
            if judged:
                length = len(committed[node])
                moved, grown = current[node] != old_view, length != old_length
                if locked[node] != old_locked and block_view[locked[node]] < block_view[old_locked]:
                    suspect = True  # LockMonotone
                high = qc_high[node]
                if high != old_high and qc_view[high] > 0 and len(set(qc_voters[high])) < true_quorum:
                    suspect = True  # QuorumIntegrity
                log = committed[node]
                for i in range(old_length, length):
                    block = log[i]
                    if i >= 1 and i >= max(old_length, 1) and block_parent[block] != log[i - 1]:
                        suspect = True  # CommitMonotone
                    if i == len(agreed):
                        agreed.append(block)
                    elif agreed[i] != block:
                        suspect = True  # Agreement
            if signed:
                for signature in signed:
                    if signature in ledger:
                        continue
                    ledger.add(signature)
                    voter, view, block = signature
                    if voter not in faulty and voted_for.setdefault((voter, view), block) != block:
                        suspect = True  # VoteOncePerView
                    held = signers.get((view, block))
                    if held is None:
                        held = signers[(view, block)] = set()
                    elif len(held) >= needed:
                        continue
                    if voter not in faulty:
                        held.add(voter)
                    if len(held) >= needed:
                        certifiable[view] = certifiable.get(view, 0) + 1
                        if certifiable[view] > 1:
                            suspect = True  # UniqueQCPerView
                signed.clear()
            if suspect:
                return None
        live = all(committed[i] and block_view[committed[i][-1]] > views for i in honest)
        return TwinsResult(scenario, None, None, live, steps)


def _intern(numbers: dict, columns: tuple, fields: tuple) -> int:
    """The number of the value with these fields, one per column, numbering it if new."""
    number = numbers.get(fields)
    if number is None:
        number = numbers[fields] = len(columns[0])
        for column, field in zip(columns, fields):
            column.append(field)
    return number


def kernel_runner(space: TwinsSpace, rules: str, sync_views: int) -> KernelTwinsRunner:
    """This process's runner for (space, rules, sync_views), kept between batches."""
    key = (space, rules, sync_views)
    runner = _RUNNERS.get(key)
    if runner is None:
        runner = _RUNNERS[key] = KernelTwinsRunner(space, rules, sync_views)
        while len(_RUNNERS) > 4:
            _RUNNERS.pop(next(iter(_RUNNERS)))
    return runner


_RUNNERS: dict = {}


def run_kernel_batch(batch) -> list[TwinsResult]:
    """A `TwinsBatch`'s results in its order, as `twins_shared.run_batch` gives them, on the kernel."""
    return kernel_runner(batch.space, batch.rules, batch.sync_views).run_all(batch.scenarios)
