"""The consensus audit: proofs, bounded checks, mutant corpus, fuzz, Twins and corpus replay, as one run.

Each check returns a CheckOutcome; `observed` records what a behavioural diff compares against a
baseline audit: distinct-state counts, the set of reachable observable outcomes (which views each
honest replica has committed, a signature independent of block encodings), counterexample
lengths, and the figures of the seeded campaigns. A group that finds nothing to run is one failed
check saying so, never a silent pass. `hotswarm audit` parses arguments and prints; this runs.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import counterexample_corpus

import hotstuff_spec
from adversaries.mutants import MUTANTS, resolve_rules
from adversaries.scenario import Scenario, Schedule
from hotstuff_spec import Rules
from hotstuff_spec.replica import ReplicaState
from infrastructure.errors import InputError
from infrastructure.stopping import handing_back

from .audit_reports import CheckOutcome

CORPUS_DIRECTORIES = ("model_check", "fuzz", "twins", "fixed")  # folders of the corpus root whose schedules are replayed
COUNTEREXAMPLES = "counterexamples"  # the folder of the audit's output that holds every saved schedule
SHRINK_SECONDS = 10.0  # per fuzz or Twins counterexample: the budget only stops the deterministic shrinking early


COMMIT, VIEW_CHANGE, QC = "SomeBlockCommitted", "SomeViewChange", "SomeQCFormed"  # witnesses (hotstuff_spec.properties)


@dataclass(frozen=True)
class Exhaustive:
    """One bounded exhaustive check of a profile. `witnesses`: what it must reach, else it passes
    vacuously and fails as such. `no_verdict_expected`: why the check may end without a verdict
    (an incomplete search, inconclusive liveness); without it, no verdict is a failure."""

    label: str
    scenario: dict  # Scenario.make keyword arguments (n=4)
    max_view: int
    horizon: int = 0  # liveness view horizon, or 0: safety only
    por: bool = False  # the partial-order reduction
    witnesses: tuple[str, ...] = (COMMIT, VIEW_CHANGE, QC)
    no_verdict_expected: str = ""


# A commit needs a QC of a block's grandchild two views on (formed as its leader enters the view
# after): with a view bound of 2 or less none is reachable, but a QC and a view change are.
BELOW_COMMIT = (VIEW_CHANGE, QC)


@dataclass(frozen=True)
class Profile:
    """How much each group of checks does."""

    name: str
    exhaustive: tuple[Exhaustive, ...]
    mutants_in_ci_only: bool
    fuzz_runs: int
    twins_views: int
    twins_sample: int
    bounded_proof_sizes: tuple[tuple[int, int, int], ...]  # (n, f, views) for the symbolic safety proof
    # Distinct states an exhaustive check may visit before it stops without a verdict (a failure):
    # a change that makes a small search explode fails there, in seconds, instead of running for
    # ever. Deterministic, unlike a time limit. None: no budget.
    state_budget: int | None = None


PROFILES = {
    "quick": Profile(
        "quick",
        exhaustive=(
            Exhaustive("honest n=4 v<=1", {}, 1, witnesses=BELOW_COMMIT),
            Exhaustive("silent replica n=4 v<=2", {"byzantine": {3: "silent"}}, 2, witnesses=BELOW_COMMIT),
            Exhaustive("equivocating leader n=4 v<=1", {"byzantine": {0: "equivocating-leader"}, "workload": ("a", "b")}, 1,
                       witnesses=BELOW_COMMIT),
            Exhaustive("liveness, crashed leader n=4 horizon 8", {"byzantine": {0: "silent"}}, 9, 8),
            Exhaustive("liveness, crashed leader n=4 horizon 10", {"byzantine": {0: "silent"}}, 11, 10),
            Exhaustive("synchronous honest n=4 v<=4 (por)", {"network": {"timeouts": "never"}}, 4, por=True),
        ),
        mutants_in_ci_only=True, fuzz_runs=40, twins_views=2, twins_sample=24, bounded_proof_sizes=((7, 2, 2),),
        state_budget=250_000,  # 4x the largest clean search (59,268 states)
    ),
    "ci": Profile(
        "ci",
        exhaustive=(
            Exhaustive("honest n=4 v<=1", {}, 1, witnesses=BELOW_COMMIT),
            Exhaustive("silent replica n=4 v<=2", {"byzantine": {3: "silent"}}, 2, witnesses=BELOW_COMMIT),
            Exhaustive("equivocating leader n=4 v<=2", {"byzantine": {0: "equivocating-leader"}, "workload": ("a",)}, 2, witnesses=BELOW_COMMIT),
            Exhaustive("twin n=4 v<=1", {"twins": (3,)}, 1, witnesses=BELOW_COMMIT),
            Exhaustive("liveness, crashed leader n=4 horizon 8", {"byzantine": {0: "silent"}}, 9, 8),
            Exhaustive("liveness, crashed leader n=4 horizon 10", {"byzantine": {0: "silent"}}, 11, 10),
            Exhaustive("synchronous honest n=4 v<=4 (por)", {"network": {"timeouts": "never"}}, 4, por=True),
            Exhaustive("silent replica n=4 v<=5 (por)", {"byzantine": {3: "silent"}}, 5, por=True),
        ),
        mutants_in_ci_only=True, fuzz_runs=300, twins_views=3, twins_sample=200, bounded_proof_sizes=((7, 2, 3), (10, 3, 2)),
        state_budget=1_500_000,  # about 2x the largest clean search (693,116 states, equivocating leader v<=2)
    ),
    "deep": Profile(
        "deep",
        exhaustive=(
            Exhaustive("honest n=4 v<=2", {}, 2, witnesses=BELOW_COMMIT),
            Exhaustive("silent replica n=4 v<=3", {"byzantine": {3: "silent"}}, 3),
            Exhaustive("equivocating leader n=4 v<=2", {"byzantine": {0: "equivocating-leader"}, "workload": ("a", "b")}, 2, witnesses=BELOW_COMMIT),
            Exhaustive("twin n=4 v<=2", {"twins": (3,)}, 2, witnesses=BELOW_COMMIT),
            Exhaustive("liveness, crashed leader n=4 horizon 10", {"byzantine": {0: "silent"}}, 11, 10),
            Exhaustive("synchronous honest n=4 v<=5 (por)", {"network": {"timeouts": "never"}}, 5, por=True),
            Exhaustive("silent replica n=4 v<=5 (por)", {"byzantine": {3: "silent"}}, 5, por=True),
            Exhaustive("honest n=4 v<=3 (por)", {}, 3, por=True),
        ),
        mutants_in_ci_only=False, fuzz_runs=3000, twins_views=4, twins_sample=2000, bounded_proof_sizes=((7, 2, 4), (10, 3, 3)),
    ),
}


class AuditInputError(ValueError):
    """Bad input to the audit (unknown profile or rules, unreadable baseline): exit 2."""


def load_rules(spec: str) -> Rules:
    """A mutant or "hotstuff" by name, or `package.module:ATTRIBUTE` naming a Rules value; scenarios
    carry the same string, and every process resolves it by import."""
    try:
        return resolve_rules(spec)
    except InputError as error:
        raise AuditInputError(str(error)) from None


def spec_digest() -> str:
    """SHA-256 over the specification's source files, in name order."""
    digest = hashlib.sha256()
    for path in sorted(Path(hotstuff_spec.__file__).parent.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def rules_digest(rules: Rules) -> str:
    """SHA-256 over the rules' description and the source of every rule function."""
    digest = hashlib.sha256(json.dumps(rules.describe(), sort_keys=True).encode())
    for name in rules.__dataclass_fields__:
        value = getattr(rules, name)
        if callable(value):
            try:
                digest.update(inspect.getsource(value).encode())
            except (OSError, TypeError):
                digest.update(repr(value).encode())
    return digest.hexdigest()


def committed_views_signature(system, state) -> str:
    """What an observer sees of a state: the committed views of each honest replica."""
    parts = []
    for node in system.honest_nodes:
        replica = state.nodes[node]
        views = [b.view for b in replica.committed] if isinstance(replica, ReplicaState) else []
        parts.append(".".join(map(str, views)) or "-")
    return "|".join(parts)


def _timed(group: str, name: str, body: Callable[[], tuple[bool, str, dict, dict, str | None]]) -> CheckOutcome:
    start = time.perf_counter()
    try:
        passed, message, figures, observed, counterexample = body()
    except Exception as error:  # a crashing check is a failed check, reported, not a crashed audit
        passed, message, figures, observed, counterexample = False, f"check crashed: {type(error).__name__}: {error}", {}, {}, None
    evidence = evidence_of(counterexample) if counterexample and not passed else {}
    return CheckOutcome(group, name, passed, round(time.perf_counter() - start, 3), message, figures, observed, counterexample,
                        evidence)


def evidence_of(path: str) -> dict:
    """What a failure's saved schedule shows, from its replay: property, length, explanation."""
    from . import hotstuff  # noqa: F401  registers the "gst" network adversary that liveness schedules name
    from .explain import explain

    try:
        schedule = Schedule.load(path)
        return {"property": (schedule.expect or {}).get("property"), "length": len(schedule.events),
                "explanation": explain(schedule)}
    except Exception as error:  # the failure stands; only its explanation is missing
        return {"explanation": f"cannot replay {path}: {type(error).__name__}: {error}"}


def _never_empty(group: str, nothing: str):
    """Make a check group yield one failed check when it finds nothing to run: a vanished group must not pass."""

    def decorate(checks: Callable[..., Iterator[CheckOutcome]]) -> Callable[..., Iterator[CheckOutcome]]:
        @functools.wraps(checks)
        def checks_or_failure(*args, **kwargs) -> Iterator[CheckOutcome]:
            ran = False
            for outcome in checks(*args, **kwargs):
                ran = True
                yield outcome
            if not ran:
                yield CheckOutcome(group, "nothing to run", False, 0.0, f"nothing to run: {nothing}")

        return checks_or_failure

    return decorate


# ----------------------------------------------------------------------------- groups


@_never_empty("proofs", "no proof selected")
def proof_checks(profile: Profile, rules: Rules) -> Iterator[CheckOutcome]:
    """Quorum intersection for all n >= 3f+1; the SMT encoding agrees with the audited Rules on
    sampled inputs (else the bounded proofs are not about them); bounded symbolic Agreement."""

    def proof_outcome(result) -> tuple:
        figures = {"seconds": round(result.seconds, 3), "detail": result.detail}
        return result.proven, f"{'proved' if result.proven else 'NOT proved'}: {result.detail}", figures, \
            {"proven": result.proven}, None

    def quorum():
        from . import proofs

        return proof_outcome(proofs.prove_quorum_intersection())

    def differential():
        from . import proofs

        try:
            agreed = proofs.differential_check(samples=1000, seed=0, rules=rules)
        except AssertionError as error:
            reason = str(error) or "a rule returned what the encoding does not (e.g. a quorum other than n-f)"
            return False, f"the SMT encoding does not describe these rules: {reason}", {}, {"agrees": False}, None
        return True, f"SMT encoding agrees with the rules on {sum(agreed.values())} sampled decisions", agreed, {"agrees": True}, None

    yield _timed("proofs", "quorum-intersection", quorum)
    yield _timed("proofs", "smt-encoding-matches-rules", differential)
    for n, f, views in profile.bounded_proof_sizes:
        def bounded(n=n, f=f, views=views):
            from . import proofs

            return proof_outcome(proofs.prove_rules_safety(rules, n, f, views))  # the encoding of the audited rules

        yield _timed("proofs", f"bounded-agreement n={n} f={f} views={views}", bounded)


DECISION_SHIFT = 10**6  # views far past CPython's cache of small ints, so a view compared by identity shows


def decision_checks(rules: Rules, seed: int, samples: int = 200) -> Iterator[CheckOutcome]:
    """The audited rules decide on values, not on objects or view magnitudes: on random valid block
    trees, every decision equals the decision on the same tree rebuilt from distinct but equal
    objects (as a replica receives a chain over a network: a block's parent and its justify's
    block are separate copies) with every non-genesis view shifted by DECISION_SHIFT (the rules
    compare views with each other and with small offsets, so an order-preserving shift keeps
    every decision). Shifted three-chains that reach genesis are skipped: genesis stays at view 0.
    safe_to_vote is asked, of blocks off genesis, without a TC and with one for the block's view
    (its high-QC views taken from the tree, not the random stream, so the trees stay the seed's)."""
    import random

    from hotstuff_spec import GENESIS, GENESIS_QC, QC, TC, Block

    def body():
        rng = random.Random(seed)
        compared = dict.fromkeys(("safe_node", "lock_update", "commit_rule", "is_fresh_vote", "update_qc_high", "safe_to_vote"), 0)

        def shifted(view: int) -> int:
            return view + DECISION_SHIFT if view else view

        copies: dict[tuple[str, str], Block] = {}

        def copy(block: Block, role: str = "parent") -> Block:
            """An equal block, as a fresh object: a block's parent and its justify's block are two
            different copies (`role`), so no two references the rules compare are one object."""
            key = (block.id, role)
            if key not in copies:
                if block == GENESIS:
                    copies[key] = Block(parent=None, view=0, commands=(), justify=None, proposer=None)
                else:
                    justify = QC(shifted(block.justify.view), copy(block.justify.block, "justify"), tuple(block.justify.voters))
                    copies[key] = Block(parent=copy(block.parent), view=shifted(block.view), commands=block.commands,
                                        justify=justify, proposer=block.proposer)
            return copies[key]

        def copy_qc(qc: QC) -> QC:
            return QC(shifted(qc.view), copy(qc.block, "justify"), tuple(qc.voters))

        def same(original, on_copy) -> bool:  # a decision that is a block or QC is compared by its (unique) view
            if isinstance(original, Block | QC) and isinstance(on_copy, Block | QC):
                return type(original) is type(on_copy) and shifted(original.view) == on_copy.view
            return original == on_copy

        for _ in range(samples):
            copies.clear()
            blocks = [GENESIS]
            for view in sorted(rng.sample(range(1, 7), rng.randint(1, 6))):
                parent = blocks[-1] if rng.random() < 0.6 else rng.choice(blocks)  # long chains, so three-chains occur
                justify = GENESIS_QC if parent is GENESIS else QC(parent.view, parent, (0, 1, 2))
                blocks.append(Block(parent=parent, view=view, commands=(), justify=justify, proposer=0))
            block, locked, other = rng.choice(blocks[1:]), rng.choice(blocks), rng.choice(blocks[1:])
            qc, other_qc = QC(block.view, block, (0, 1, 2)), QC(other.view, other, (0, 1, 3))
            decisions = [
                ("safe_node", (block, block.justify, locked), (copy(block), copy_qc(block.justify), copy(locked))),
                ("lock_update", (locked, qc), (copy(locked), copy_qc(qc))),
                ("update_qc_high", (qc, other_qc), (copy_qc(qc), copy_qc(other_qc))),
                ("is_fresh_vote", (block.view, locked.view), (shifted(block.view), shifted(locked.view))),
            ]
            if block.parent is not GENESIS:  # a block on the genesis QC is consecutive at view 1 only, unshifted
                # a TC for the block's view reporting its QC's view and the lock's (if below the block):
                # the QC passes the highest-QC test or not, as the lock lies
                high = (block.justify.view, min(locked.view, block.view - 1))
                tc, tc_copy = TC(block.view, (0, 1), high), TC(shifted(block.view), (0, 1), tuple(map(shifted, high)))
                decisions += [("safe_to_vote", (block, None), (copy(block), None)), ("safe_to_vote", (block, tc), (copy(block), tc_copy))]
            if GENESIS not in (block.parent, block.parent.parent):
                decisions.append(("commit_rule", (qc,), (copy_qc(qc),)))
            for rule, original, on_copy in decisions:
                before, after = getattr(rules, rule)(*original), getattr(rules, rule)(*on_copy)
                if not same(before, after):
                    chain = " <- ".join(f"v{b.view}" for b in block.ancestors())
                    return False, (f"{rule} decides differently on equal copies with views shifted by {DECISION_SHIFT}: "
                                   f"{before!r} on the original, {after!r} on the copy (chain {chain}, lock v{locked.view})"), \
                        {"compared": compared}, {"agrees": False, "rule": rule}, None
                compared[rule] += 1
        return True, f"the same {sum(compared.values())} decisions on equal copies with views shifted by {DECISION_SHIFT}", \
            {"compared": compared, "samples": samples, "seed": seed}, {"agrees": True}, None

    yield _timed("decisions", "same decisions on copies at large views", body)


ELECTION_BASE_VIEW = 10**6  # a root this high puts every view past CPython's small-int cache


def reference_election(election, config, parent, view, memo: dict | None = None):
    """The oracle of election_checks: the leader of `view` on a direct extension of `parent`, as
    docs/leader-reputation.md states it, written apart from leader_election.py. The window is
    parent and its ancestors (at most `window`, stopping at a block without justify); its authors
    are their proposers, its signers the voters of their justify QCs but parent's own. With
    exclude_failed, every block of the window whose justify is older than the view before it
    names two suspects: the leader this oracle elects on the block's parent for the view after
    it, and the one it elects after that on a child of that parent by the first (the child's QC
    unread); a block whose justify is of the view before it but whose proposer is not the leader
    this oracle elects on its parent for its view names that leader. The replicas named most
    often are the suspects.
    The candidates, in order: for k = exclude down to 1, authors less the suspects and the last
    k authors, then authors and signers less the same; the config's leader of `view` unless a
    suspect; authors less the suspects; authors and signers less the suspects (signers alone,
    and without the authors, when not prefer_authors). The first nonempty one gives the replica
    at the index the digest of ("leader-reputation", view) names in its sorted list; none: the
    config's leader of `view`."""
    from hotstuff_spec import QC, Block
    from hotstuff_spec.encoding import digest

    memo = {} if memo is None else memo
    if (parent, view) in memo:
        return memo[parent, view]
    window, cursor = [], parent
    while len(window) < election.window and cursor.justify is not None:
        window.append(cursor)
        cursor = cursor.parent
    authors = {block.proposer for block in window}
    signers = set().union(*(set(block.justify.voters) for block in window[1:]))
    suspects = set()
    if election.exclude_failed:
        named = {}
        for block in window:
            if block.justify.view < block.view - 1:
                before = block.parent
                first = reference_election(election, config, before, before.view + 1, memo)
                child = Block(parent=before, view=before.view + 1, commands=(), justify=QC(before.view, before, ()), proposer=first)
                for replica in {first, reference_election(election, config, child, before.view + 2, memo)}:
                    named[replica] = named.get(replica, 0) + 1
            elif block.proposer != (due := reference_election(election, config, block.parent, block.view, memo)):
                named[due] = named.get(due, 0) + 1
        suspects = {replica for replica, count in named.items() if count == max(named.values())}
    pools = [authors, authors | signers] if election.prefer_authors else [signers]
    leader = config.leader(view)
    tiers = [pool - suspects - {block.proposer for block in window[:k]} for k in range(election.exclude, 0, -1) for pool in pools]
    for candidates in tiers + [{leader} - suspects] + [pool - suspects for pool in pools]:
        if candidates:
            leader = sorted(candidates)[int(digest(("leader-reputation", view), 8), 16) % len(candidates)]
            break
    memo[parent, view] = leader
    return leader


def election_checks(rules: Rules, seed: int, samples: int = 150) -> Iterator[CheckOutcome]:
    """Leader reputation elects as specified, under rules that elect leaders (nothing to check
    under the config's schedule). On seeded random chains (views with gaps, random proposers,
    quorums of n=4 and n=7, from genesis or from a root at view 10^6): the collector of every
    block's votes is reference_election's leader of the view after it; the replicas that may
    propose on its QC in that view (replica.leads) are exactly that one and the schedule's leader,
    and in any later view only the schedule's; the view-change leader is the schedule's; an
    election that declares `static` leaders (which the dead-delivery reduction trusts) elects none
    other than the schedule's. And the election's parameters are refused out of range and accepted
    at their edges. The bounded checks reach few elections within their views, and none past the
    small-int cache."""
    import random

    from hotstuff_spec import GENESIS, GENESIS_QC, QC, Block, Config, leader_election
    from hotstuff_spec.errors import ConfigError
    from hotstuff_spec.replica import leads, vote_collector

    election = rules.leader_election
    if not isinstance(election, leader_election.LeaderReputation):
        return

    def chain(rng, config, base):
        root = GENESIS if not base else Block(parent=None, view=base, commands=(), justify=None, proposer=None)
        justify = GENESIS_QC if not base else QC(base, root, tuple(range(config.n - config.f)))
        view, blocks = base, []
        for _ in range(rng.randint(1, 14)):
            view += 1 if rng.random() < 0.6 else rng.randint(2, 3)
            block = Block(parent=justify.block, view=view, commands=(), justify=justify, proposer=rng.randrange(config.n))
            justify = QC(view, block, tuple(sorted(rng.sample(range(config.n), config.n - config.f))))
            blocks.append(block)
        return blocks

    def body():
        rng = random.Random(seed)
        elections = lookups = 0
        for sample in range(samples):
            config = rng.choice((Config(4, 1), Config(7, 2)))
            base = ELECTION_BASE_VIEW if sample % 3 == 2 else 0
            blocks = chain(rng, config, base)
            where = f"sample {sample} (n={config.n}, views {blocks[0].view}..{blocks[-1].view})"
            memo: dict = {}
            for block in blocks:
                view = block.view + 1
                wanted = reference_election(election, config, block, view, memo)
                got = vote_collector(config, rules, block)
                if got != wanted:
                    return False, f"{where}: the votes for the block of view {block.view} go to replica {got}, the election says {wanted}", \
                        {}, {"elects": False}, None
                elections += 1
                qc = QC(block.view, block, tuple(range(config.n - config.f)))
                for later, allowed in ((view, {wanted, config.leader(view)}), (view + 1, {config.leader(view + 1)})):
                    may = {replica for replica in config.replicas if leads(config, rules, replica, later, qc)}
                    if may != allowed:
                        return False, (f"{where}: in view {later}, on the QC of view {block.view}, replicas {sorted(may)} may "
                                       f"propose, the election says {sorted(allowed)}"), {}, {"elects": False}, None
                    lookups += 1
                if election.leader(config, view) != config.leader(view):
                    return False, f"{where}: the view-change leader of view {view} is not the config's", {}, {"elects": False}, None
                if election.static and wanted != config.leader(view):  # gst.stale_at trusts the declaration
                    return False, (f"{where}: the election declares its leaders static (the schedule's, whatever the history: "
                                   f"reductions rely on it) but elects replica {wanted} for view {view}, which the schedule "
                                   f"gives to {config.leader(view)}"), {}, {"elects": False}, None
        kind = type(election)
        for parameter, refused, accepted in (("window", (0, -1, True, "3"), 1), ("exclude", (-1, True, "2"), 0)):
            for value in refused:
                try:
                    kind(**{parameter: value})
                except ConfigError:
                    continue
                return False, f"leader reputation accepts {parameter}={value!r}", {}, {"elects": False}, None
            try:
                kind(**{parameter: accepted})
            except ConfigError as error:
                return False, f"leader reputation refuses {parameter}={accepted!r}: {error}", {}, {"elects": False}, None
        return True, f"{elections} elections as specified, {lookups} proposer sets checked, parameters checked at their edges", \
            {"elections": elections, "lookups": lookups, "samples": samples, "seed": seed}, {"elects": True}, None

    yield _timed("elections", "leader reputation elects as specified", body)


def hostile_input_checks(rules: Rules) -> Iterator[CheckOutcome]:
    """Malformed messages, one defect each (a view that is not an int, a QC with duplicate, unsorted,
    unknown or too few voters, a justify that is not for the parent, a proposer that is not a
    replica, a timeout certificate below the quorum or of another view), delivered to a replica in view 1: every one must be rejected as InvalidMessage, never
    accepted and never crash the replica; and QCs a faulty sender forges for honest replicas must
    be caught by the system model (check_unforged), one of them behind a genesis QC. The bounded
    checks deliver only what replicas and adversaries send, which is well-formed and unforged, so
    only this reaches the validation of junk."""
    from hotstuff_spec import GENESIS, GENESIS_QC, QC, TC, Block, Config, InvalidMessage, NewView, Proposal, Receive, Vote, step
    from hotstuff_spec.replica import initial_state
    from hotstuff_spec.system import Forgery, check_unforged

    def body():
        config = Config(4, 1)
        state, _ = initial_state(config, rules, 1)
        first = Block(parent=GENESIS, view=1, commands=(), justify=GENESIS_QC, proposer=0)

        def certified(voters) -> QC:
            return QC(1, first, voters)

        def child(**fields) -> Block:
            values = {"parent": first, "view": 2, "commands": (), "justify": certified((0, 1, 2)), "proposer": 1} | fields
            return Block(**values)

        hostile = {
            "block view a string": (0, Proposal(Block(parent=GENESIS, view="1", commands=(), justify=GENESIS_QC, proposer=0))),
            "block view a bool": (0, Proposal(Block(parent=GENESIS, view=True, commands=(), justify=GENESIS_QC, proposer=0))),
            "block view a float": (0, Proposal(Block(parent=GENESIS, view=1.0, commands=(), justify=GENESIS_QC, proposer=0))),
            "NEW-VIEW view a string": (2, NewView("2", GENESIS_QC, 2)),
            "QC with a duplicate voter": (1, Proposal(child(justify=certified((0, 1, 1))))),
            "QC voters unsorted": (1, Proposal(child(justify=certified((2, 1, 0))))),
            "QC with an unknown voter": (1, Proposal(child(justify=certified((0, 1, 9))))),
            "QC below the quorum": (1, Proposal(child(justify=certified((0, 1))))),
            "QC view not its block's": (1, Proposal(child(justify=QC(2, first, (0, 1, 2)), view=3))),
            "justify not for the parent": (1, Proposal(child(parent=GENESIS))),
            "proposer not a replica": (1, Proposal(child(proposer=9))),
            "vote for a block of view 0": (2, Vote(Block(parent=GENESIS, view=0, commands=(), justify=GENESIS_QC, proposer=0), 2)),
            "NEW-VIEW carrying a QC of its own view": (2, NewView(1, certified((0, 1, 2)), 2)),
            # timeout certificates are validated whatever the rules do with them
            "TC below the quorum": (1, Proposal(child(), TC(2, (0, 1), (1, 1)))),
            "TC of another view": (1, Proposal(child(), TC(3, (0, 1, 2), (1, 1, 1)))),
        }
        for defect, (sender, message) in hostile.items():
            try:
                step(config, rules, state, Receive(sender, message))
            except InvalidMessage:
                continue
            except Exception as error:  # a replica crashing on junk is the failure this check exists for
                return False, f"{defect}: the replica crashed ({type(error).__name__}: {error}) instead of rejecting it", \
                    {"rejected_before": defect}, {"rejected": False, "defect": defect}, None
            return False, f"{defect}: accepted, not rejected as InvalidMessage", {}, {"rejected": False, "defect": defect}, None
        # Signatures the faulty replica 3 forges for honest 0, 1, 2 (none ever signed): the system model must refuse to send them.
        forged = child(justify=certified((0, 1, 2)), proposer=3, view=4)
        forgeries = {
            "a proposal on a forged QC": Proposal(forged),
            "a forged QC behind the genesis QC": NewView(5, GENESIS_QC, 3, Vote(forged, 3)),
            "a TC naming timeouts never signed": Proposal(Block(parent=GENESIS, view=4, commands=(), justify=GENESIS_QC, proposer=3),
                                                          TC(4, (0, 1, 3), (0, 0, 0))),
        }
        for defect, message in forgeries.items():
            try:
                check_unforged(message, 3, frozenset(), frozenset({3}))
            except Forgery:
                continue
            return False, f"{defect}: not caught as a forgery", {}, {"rejected": False, "defect": defect}, None
        try:  # a faulty replica's vote for genesis carries no QC: nothing to forge, and nothing to crash on
            check_unforged(Vote(GENESIS, 3), 3, frozenset(), frozenset({3}))
        except Exception as error:
            return False, f"a faulty vote for genesis (no QC): check_unforged raised {type(error).__name__}: {error}", {}, \
                {"rejected": False, "defect": "vote for genesis"}, None
        return True, f"all {len(hostile)} malformed messages rejected as InvalidMessage, {len(forgeries)} forgeries caught", \
            {"messages": len(hostile), "forgeries": len(forgeries)}, {"rejected": True}, None

    yield _timed("hostile-input", "malformed messages are rejected", body)


def _seeded_walks(model, seed: int, walks: int, steps: int, choose=None):
    """(walk, state, enabled events, next state, outcome, event) for each step of `walks` seeded
    random walks of `model`, each from its initial state, at most `steps` long; `choose(rng, events)`
    picks the event (default: uniformly)."""
    import random

    rng = random.Random(seed)
    for walk in range(walks):
        state = model.initial_state()
        for _ in range(steps):
            events = model.enabled_events(state)
            if not events:
                break
            event = choose(rng, events) if choose else rng.choice(events)
            after, outcome = model.apply(state, event)
            yield walk, state, events, after, outcome, event
            state = after


def timer_checks(rules: Rules, seed: int, walks: int = 10, steps: int = 80) -> Iterator[CheckOutcome]:
    """The last SetTimer(v) of a step names the view its replica is in after it, from the initial
    states on, in seeded random walks of the default model (Config(4, 1), one honest node per
    replica). The system model fires timeouts from the replica's own view (timer_view) and never
    reads the effect, so only this check looks at the timer a runtime would arm."""

    from hotstuff_spec import Config, SetTimer, SystemModel
    from hotstuff_spec.replica import initial_state

    def body():
        config = Config(4, 1)
        armed = 0

        def wrong_timer(effects, view) -> str | None:
            """The last timer a step arms is the one left running (a step may pass through views)."""
            nonlocal armed
            timers = [effect.view for effect in effects if isinstance(effect, SetTimer)]
            armed += len(timers)
            if timers and timers[-1] != view:
                return f"SetTimer({timers[-1]}) left running by a replica in view {view}"
            return None

        for identity in config.replicas:
            state, effects = initial_state(config, rules, identity)
            problem = wrong_timer(effects, state.view)
            if problem:
                return False, f"initial state of replica {identity}: {problem}", {}, {"timers_agree": False}, None
        model = SystemModel(config, rules, workload=("a", "b"))
        for walk, _, _, after, outcome, _ in _seeded_walks(model, seed, walks, steps):
            if outcome.node is not None:
                problem = wrong_timer(outcome.effects, after.nodes[outcome.node].view)
                if problem:
                    return False, f"walk {walk}: {problem}", {}, {"timers_agree": False}, None
        return True, f"{armed} timers armed, each for the view its replica is in", {"timers": armed, "walks": walks, "seed": seed}, \
            {"timers_agree": True}, None

    yield _timed("timers", "SetTimer names the replica's view", body)


@dataclass(frozen=True, slots=True)
class _Replayer(hotstuff_spec.HonestReplica):
    """A Byzantine replica that runs the spec and may re-send, any time, NEW-VIEW(view, qc_high) to
    its view's leader: a replay of a message it has every right to sign. Sent twice while the first
    copy is still in flight, the second changes nothing (the network holds a set of envelopes)."""

    honest: bool = False
    name: str = "replayer"

    def choices(self, config, rules, state):
        return (("replay-new-view",),)

    def act(self, config, rules, state, choice):
        message = hotstuff_spec.NewView(state.view, state.qc_high, state.identity)
        return state, (hotstuff_spec.replica.Send(hotstuff_spec.replica.leader(config, rules, state.view), message),)


def replayed_new_view_problem(model, state) -> str | None:
    """From `state` (a walk's last, past 256 signatures), node 3 turned replayer sends the same
    NEW-VIEW twice: the first send must report a change and the second none, by value (an `is`
    where `==` is meant goes wrong only past CPython's small-int cache). None when both agree."""
    from hotstuff_spec import Act

    replaying = replace(model, behaviours=model.behaviours[:3] + (_Replayer(),) + model.behaviours[4:])
    once, first = replaying.apply(state, Act(3, ("replay-new-view",)))
    twice, second = replaying.apply(once, Act(3, ("replay-new-view",)))
    for which, before, after, outcome in (("first", state, once, first), ("second", once, twice, second)):
        if outcome.changed != (after != before):
            return (f"the {which} replay of one NEW-VIEW from replica 3 ({len(before.signatures)} signatures): "
                    f"Outcome.changed is {outcome.changed}, but the successor "
                    f"{'differs' if after != before else 'does not differ'}")
    return None


def step_contract_checks(rules: Rules, seed: int, walks: int = 10, steps: int = 80, long_steps: int = 650) -> Iterator[CheckOutcome]:
    """What `SystemModel.apply` reports is what happened, in seeded walks of the default model
    (Config(4, 1)), one of them long (mostly deliveries: past 256 signatures and views, where
    CPython's small-int cache no longer makes `is` look like `==`): `Outcome.changed` is whether the
    successor differs from the state by value, `changed_nodes` are exactly the nodes whose state
    differs, and the stepped node's new state is what the plain replica step (`replica.step`, no
    memo) gives it, so no update is lost or invented by the system's change detection; no replica's
    view ever goes back, and a replica is always past its qc_high's view (the pacemaker moves
    forward, and observing QC(v) enters view v + 1). And the
    default network drops nothing (no Drop event is ever enabled), and the same network built from
    strings made at run time enables the same events (values decide, not object identity)."""

    from hotstuff_spec import Config, Deliver, Drop, FireTimeout, InvalidMessage, NetworkSemantics, Receive, SystemModel, Timeout
    from hotstuff_spec.replica import ReplicaState

    def body():
        model = SystemModel(Config(4, 1), rules, workload=("a", "b"))
        plain = Config(4, 1)  # plain validation: the reference the stepped node must equal

        def expected(state, event):
            node = event.envelope.dst if isinstance(event, Deliver) else event.node
            behaviour = model.behaviours[node]
            if isinstance(event, Deliver):
                envelope = event.envelope
                stimulus = Receive(sender=model.identities[envelope.src], message=envelope.message, via=envelope.src)
            else:
                stimulus = Timeout(behaviour.timer_view(state.nodes[node]))
            try:
                return node, behaviour.receive(plain, rules, state.nodes[node], stimulus)[0]
            except InvalidMessage:
                return node, state.nodes[node]

        def mostly_deliveries(rng, events):
            deliveries = [e for e in events if isinstance(e, Deliver)]
            return rng.choice(deliveries if deliveries and rng.random() < 0.97 else events)

        walked = [*_seeded_walks(model, seed + 1, walks, steps),
                  *(("long", *step[1:]) for step in _seeded_walks(model, seed, 1 if long_steps else 0, long_steps, mostly_deliveries))]

        # the same network from strings made at run time (as a scenario file gives them), not literals:
        # the model must decide on their values, never on their identity
        runtime = SystemModel(Config(4, 1), rules, workload=("a", "b"),
                              network=NetworkSemantics(timeouts="".join(["when_", "idle"])))
        checked = 0
        most_signatures = 0
        for walk, before, events, after, outcome, event in walked:
            if walk != "long" and runtime.enabled_events(before) != events:
                return False, (f"walk {walk}, step {checked + 1}: the network built from run-time strings enables other "
                               "events than the same network from literals"), {}, {"step_contract": False}, None
            where = f"walk {walk}, step {checked + 1} ({describe(event)})"
            if any(isinstance(e, Drop) for e in events):
                return False, f"{where}: the default network offers a Drop", {}, {"step_contract": False}, None
            if outcome.changed != (after != before):
                return False, (f"{where}: Outcome.changed is {outcome.changed}, but the successor "
                               f"{'differs' if after != before else 'does not differ'}"), {}, {"step_contract": False}, None
            differing = tuple(i for i, (a, b) in enumerate(zip(after.nodes, before.nodes)) if a != b)
            if tuple(outcome.changed_nodes) != differing:
                return False, f"{where}: changed_nodes {tuple(outcome.changed_nodes)}, but nodes {differing} changed", {}, \
                    {"step_contract": False}, None
            for i in differing:
                node_state = after.nodes[i]
                if not isinstance(node_state, ReplicaState):
                    continue
                if node_state.view < before.nodes[i].view:
                    return False, f"{where}: replica {i} went back from view {before.nodes[i].view} to {node_state.view}", \
                        {}, {"step_contract": False}, None
                if node_state.view <= node_state.qc_high.view:  # observing QC(v) enters view v + 1 (Alg. 5)
                    return False, f"{where}: replica {i} holds QC(v{node_state.qc_high.view}) but is in view {node_state.view}", \
                        {}, {"step_contract": False}, None
            if isinstance(event, Deliver | FireTimeout):
                node, reference = expected(before, event)
                if after.nodes[node] != reference:
                    return False, f"{where}: node {node}'s new state is not what the replica step gives it", {}, \
                        {"step_contract": False}, None
            checked += 1
            most_signatures = max(most_signatures, len(after.signatures))
        if long_steps and walked:
            problem = replayed_new_view_problem(model, walked[-1][3])
            if problem:
                return False, problem, {}, {"step_contract": False}, None
        return True, f"{checked} steps report what changed; up to {most_signatures} signatures; no drops by default" + \
            ("; a replayed message changes nothing" if long_steps and walked else ""), \
            {"steps": checked, "signatures": most_signatures, "seed": seed}, {"step_contract": True}, None

    from adversaries.scenario import describe_event as describe

    name = "apply reports what changed" + (" (a long walk past 256 signatures)" if not walks else "")
    yield _timed("step-contract", name, body)


def boundary_checks(rules: Rules) -> Iterator[CheckOutcome]:
    """The protocol's edges, on a replica in view 1 (Config(4, 1), view window W): a proposal of
    view 1 + W is in range and one of 2 + W is not; a proposal or NEW-VIEW carrying QC(v2) may name
    views up to 3 + W (its QC counts toward the replica's view) and not 4 + W; a valid vote delivered to a
    replica that does not lead the next view, and a vote for a block below the leader's qc_high,
    leave the replica unchanged. Hostile senders reach these edges; the bounded checks, whose
    replicas stay within a few views, do not."""
    from hotstuff_spec import GENESIS, GENESIS_QC, QC, Block, Config, InvalidMessage, NewView, Proposal, Receive, Vote, step
    from hotstuff_spec.errors import ViewOutOfRange
    from hotstuff_spec.replica import initial_state, vote_collector

    def body():
        config = Config(4, 1)
        window = config.view_window
        quorum = tuple(range(rules.quorum_size(config.n, config.f)))
        b1 = Block(parent=GENESIS, view=1, commands=(), justify=GENESIS_QC, proposer=config.leader(1))
        qc1 = QC(1, b1, quorum)
        b2 = Block(parent=b1, view=2, commands=(), justify=qc1, proposer=config.leader(2))
        qc2 = QC(2, b2, quorum)

        def fresh(identity):
            return initial_state(config, rules, identity)[0]

        def outcome(identity, sender, message):
            try:
                step(config, rules, fresh(identity), Receive(sender, message))
            except ViewOutOfRange:
                return "out of range"
            except InvalidMessage as error:
                return f"rejected ({type(error).__name__})"
            return "in range"

        def proposal(view):
            leader = config.leader(view)
            return leader, Proposal(Block(parent=GENESIS, view=view, commands=(), justify=GENESIS_QC, proposer=leader))

        def proposal_on_qc2(view):
            leader = config.leader(view)
            return leader, Proposal(Block(parent=b2, view=view, commands=(), justify=qc2, proposer=leader))

        edges = {
            f"proposal of view 1 + W = {1 + window}": (proposal(1 + window), "in range"),
            f"proposal of view 2 + W = {2 + window}": (proposal(2 + window), "out of range"),
            f"proposal on QC(v2) of view 3 + W = {3 + window}": (proposal_on_qc2(3 + window), "in range"),
            f"proposal on QC(v2) of view 4 + W = {4 + window}": (proposal_on_qc2(4 + window), "out of range"),
            f"NEW-VIEW on QC(v2) for view 3 + W = {3 + window}": ((2, NewView(3 + window, qc2, 2)), "in range"),
            f"NEW-VIEW on QC(v2) for view 4 + W = {4 + window}": ((2, NewView(4 + window, qc2, 2)), "out of range"),
        }
        for what, ((sender, message), want) in edges.items():
            for identity in config.replicas:
                if identity == sender:
                    continue
                got = outcome(identity, sender, message)
                if got != want:
                    return False, f"{what} at replica {identity}: {got}, expected {want}", {}, {"boundaries": False}, None
        ignored = 0
        for identity in config.replicas:
            if identity == vote_collector(config, rules, b1):
                continue
            for voter in quorum:
                state = fresh(identity)
                after, effects = step(config, rules, state, Receive(voter, Vote(b1, voter)))
                if after != state or effects:
                    return False, f"a vote of view 1 delivered to replica {identity}, which does not collect it, changed it", {}, \
                        {"boundaries": False}, None
                ignored += 1
        leader = vote_collector(config, rules, b1)
        state = fresh(leader)
        state, _ = step(config, rules, state, Receive(3, NewView(3, qc2, 3)))  # the collector learns QC(v2)
        if state.qc_high.view != 2:
            return False, "a NEW-VIEW carrying QC(v2) did not raise the receiver's qc_high to view 2", {}, {"boundaries": False}, None
        for voter in quorum:
            after, effects = step(config, rules, state, Receive(voter, Vote(b1, voter)))
            if after != state or effects:
                return False, f"a vote for a block of view 1, below qc_high v2, changed leader {leader}", {}, {"boundaries": False}, None
            ignored += 1
        # replica ids past CPython's small-int cache: a vote's voter and its sender are equal ints, not one object
        large = Config(301, 100)
        voter = int("300")
        first = Block(parent=GENESIS, view=1, commands=(), justify=GENESIS_QC, proposer=0)
        leader_of_two = large.leader(2)
        try:
            counted, _ = step(large, rules, initial_state(large, rules, leader_of_two)[0], Receive(300, Vote(first, voter)))
        except InvalidMessage as error:
            return False, f"at n=301, replica 300's vote was rejected: {error}", {}, {"boundaries": False}, None
        if not counted.votes:
            return False, "at n=301, replica 300's vote to the leader of view 2 was not counted", {}, {"boundaries": False}, None
        return True, f"view window edges at W = {window} hold; {ignored} votes that are not the receiver's to count are ignored", \
            {"window": window, "ignored_votes": ignored}, {"boundaries": True}, None

    yield _timed("boundaries", "view window and ignored votes", body)


def memo_checks(rules: Rules) -> Iterator[CheckOutcome]:
    """The opt-in validation memo (hotstuff_spec.memo, what the CLI runs) gives the plain
    validation's verdicts when one process validates the same objects under different quorums and
    replica sets: a QC of three voters is valid at n=4 with the rules' quorum, invalid under a
    quorum of 4; a QC with voter 4 is valid at n=5, f=1 and invalid at n=4, f=0 (one quorum, other
    replicas); a block proposed by replica 5 is valid at n=7 and invalid at n=4."""
    from hotstuff_spec import GENESIS, GENESIS_QC, QC, Block, Config, InvalidMessage
    from hotstuff_spec.memo import MemoisedValidation

    def body():
        memo = MemoisedValidation()
        four, seven = Config(4, 1), Config(7, 2)
        quorum_of_four = replace(rules, quorum_size=_quorum_of_four)
        b1 = Block(parent=GENESIS, view=1, commands=(), justify=GENESIS_QC, proposer=0)
        qc = QC(1, b1, (0, 1, 2))
        far = Block(parent=GENESIS, view=1, commands=(), justify=GENESIS_QC, proposer=5)
        # n=5, f=1 and n=4, f=0 have one quorum (4) but other replicas: voter 4 exists only in the first
        five, four_fault_free = Config(5, 1), Config(4, 0)
        qc_with_4 = QC(1, b1, (0, 1, 2, 4))
        cases = [("QC of 3 voters", lambda v, c, r: v.qc(c, r, qc), [(four, rules), (four, quorum_of_four), (four, rules)]),
                 ("QC with voter 4", lambda v, c, r: v.qc(c, r, qc_with_4), [(five, rules), (four_fault_free, rules)]),
                 ("block by replica 5", lambda v, c, r: v.block_shape(c, far), [(seven, rules), (four, rules), (seven, rules)])]
        compared = 0
        for what, validate, runs in cases:
            for config, audited in runs:
                verdicts = []
                for validation in (memo, config.validation):
                    try:
                        validate(validation, config, audited)
                        verdicts.append("valid")
                    except InvalidMessage as error:
                        verdicts.append(f"invalid ({type(error).__name__})")
                compared += 1
                if verdicts[0] != verdicts[1]:
                    return False, (f"{what} at n={config.n}, quorum {audited.quorum_size(config.n, config.f)}: the memo says "
                                   f"{verdicts[0]}, the plain validation {verdicts[1]}"), {}, {"memo_agrees": False}, None
        return True, f"the memo agrees with the plain validation in {compared} mixed-configuration cases", \
            {"cases": compared}, {"memo_agrees": True}, None

    yield _timed("memo", "memoised validation equals plain", body)


def _quorum_of_four(n: int, f: int) -> int:
    return 4


def fifo_checks(rules: Rules, seed: int, walks: int = 10, steps: int = 80) -> Iterator[CheckOutcome]:
    """On a network with ordered (FIFO) channels, the only envelope deliverable on a channel is its
    oldest in flight, in seeded random walks of the default model (Config(4, 1)). No audit
    scenario orders its channels, so without this walk nothing runs the ordered delivery."""

    from hotstuff_spec import Config, Deliver, NetworkSemantics, SystemModel

    def body():
        model = SystemModel(Config(4, 1), rules, network=NetworkSemantics(ordered=True), workload=("a", "b"))
        deliveries = 0
        for walk, state, events, _, _, _ in _seeded_walks(model, seed, walks, steps):
            oldest: dict[tuple, int] = {}
            for envelope in state.in_flight:
                channel = (envelope.src, envelope.dst)
                oldest[channel] = min(oldest.get(channel, envelope.seq), envelope.seq)
            for event in events:
                if isinstance(event, Deliver):
                    envelope = event.envelope
                    if envelope.seq != oldest[(envelope.src, envelope.dst)]:
                        return False, (f"walk {walk}: message {envelope.seq} of channel {envelope.src}->{envelope.dst} is "
                                       f"deliverable before message {oldest[(envelope.src, envelope.dst)]}"), {}, {"fifo": False}, None
                    deliveries += 1
        return True, f"{deliveries} deliverable envelopes, each its channel's oldest", {"deliverable": deliveries, "walks": walks,
                                                                                       "seed": seed}, {"fifo": True}, None

    yield _timed("fifo", "ordered channels deliver oldest first", body)


@_never_empty("exhaustive", "the profile lists no bounded exhaustive check")
def exhaustive_checks(profile: Profile, rules_spec: str, out: Path) -> Iterator[CheckOutcome]:
    from hotstuff_spec.properties import SAFETY, WITNESSES

    from .checking import check_hotstuff
    from .hotstuff import Bounds, liveness_scenario

    for entry in profile.exhaustive:
        def body(entry=entry):
            scenario = Scenario.make(4, **entry.scenario)
            if entry.horizon:
                scenario = liveness_scenario(scenario, entry.horizon)
            bounds = Bounds(max_view=entry.max_view, max_states=profile.state_budget)
            scenario = replace(scenario, rules=rules_spec)
            system = scenario.model()
            report = check_hotstuff(scenario, bounds, liveness=bool(entry.horizon), por=entry.por, properties=SAFETY + WITNESSES,
                                    observe=lambda state: committed_views_signature(system, state))
            outcomes = report.result.outcomes
            result = report.result
            figures = {"distinct_states": result.distinct_states, "transitions": result.transitions,
                       "states_per_second": round(result.states_per_second), "complete": result.complete,
                       "bounds": bounds.to_json(), "outcomes": len(outcomes), "reduction": "por" if entry.por else "none",
                       "verdict": report.verdict}
            observed = {"distinct_states": result.distinct_states, "transitions": result.transitions,
                        "outcomes": sorted(outcomes)}
            if report.violation is not None:
                path = report.schedule.save(out / COUNTEREXAMPLES / f"exhaustive-{_slug(entry.label)}.json")
                figures["trace_length"] = len(report.violation.trace.actions)
                return False, f"VIOLATED {report.violation.property.name}: {report.violation.reason}", figures, observed, str(path)
            if report.verdict == "inconclusive":
                why = report.inconclusive or f"the search is incomplete ({result.stopped})"
                if entry.no_verdict_expected:
                    return True, f"no verdict, as the profile expects ({entry.no_verdict_expected}): {why}", figures, observed, None
                return False, f"no verdict: {why}", figures, observed, None
            missed = [name for name in entry.witnesses if result.witnesses.get(name) is None]
            if missed:
                return False, f"vacuous: never reached {', '.join(missed)} within the bounds", figures, observed, None
            return True, f"{result.distinct_states} states, {result.transitions} transitions, {len(outcomes)} outcomes", figures, observed, None

        yield _timed("exhaustive", entry.label, body)


@_never_empty("mutants", "no mutant of model_check/corpus.py is selected (caught by a bounded check, in CI if the profile says so)")
def mutant_checks(profile: Profile, out: Path) -> Iterator[CheckOutcome]:
    from .corpus import CORPUS

    for name in MUTANTS:
        entry = CORPUS.get(name)
        if entry is None or entry.caught_by is None or (profile.mutants_in_ci_only and not entry.in_ci):
            continue

        def body(name=name, entry=entry):
            report = entry.check()  # with the entry's reduction, if any
            if report.violation is None:
                return False, f"mutant NOT caught within {entry.summary}: the harness lost its teeth", {}, {"caught": False}, None
            length = len(report.violation.trace.actions)
            path = report.schedule.save(out / COUNTEREXAMPLES / f"mutant-{name}.json")
            figures = {"property": report.violation.property.name, "trace_length": length,
                       "distinct_states": report.result.distinct_states, "scenario": entry.summary}
            return True, f"caught: {report.violation.property.name}, counterexample of {length} steps", figures, \
                {"caught": True, "property": report.violation.property.name, "counterexample_length": length}, str(path)

        yield _timed("mutants", name, body)


@_never_empty("fuzz", "no fuzz campaign selected")
def fuzz_checks(profile: Profile, rules_spec: str, seed: int, out: Path) -> Iterator[CheckOutcome]:
    from adversaries import fuzz

    def body():
        report = fuzz.campaign(["walk", "byzzfuzz"], rules_spec, seed, runs=profile.fuzz_runs)
        figures = {"runs": report.runs, "steps": report.steps, "undecided": report.undecided, "seed": seed,
                   "runs_per_second": round(report.runs_per_second, 1)}
        observed = {"runs": report.runs, "steps": report.steps, "violation": bool(report.violation)}
        if report.violation is not None:
            violation = report.violation
            path, shrunk = fuzz.save_campaign_counterexample(
                violation, rules_spec, seed, out / COUNTEREXAMPLES / f"fuzz-{_slug(rules_spec)}-{violation['property']}.json",
                "hotswarm audit", shrink_budget=SHRINK_SECONDS)
            figures |= {"property": violation["property"], "raw_length": shrunk.raw_length, "trace_length": len(shrunk.events),
                        "shrunk_property": shrunk.verdict}
            shows = "" if shrunk.verdict == violation["property"] else f"; shrunk to a shorter {shrunk.verdict} violation"
            return False, f"VIOLATED {violation['property']} in run {violation['index']}: {violation['reason']}{shows}", \
                figures, observed, str(path)
        return True, f"{report.runs} seeded runs ({report.steps} steps), no violation", figures, observed, None

    yield _timed("fuzz", f"walk+byzzfuzz seed {seed}", body)


@_never_empty("twins", "no Twins sample selected")
def twins_checks(profile: Profile, rules_spec: str, seed: int, out: Path) -> Iterator[CheckOutcome]:
    from adversaries import twins
    from adversaries.fuzz import save_counterexample

    sync_views = 10  # views of synchronous healing after each scenario (twins.execute's default)

    def body():
        space = twins.TwinsSpace(n=4, twins=1, partitions=2)
        verdicts = {"safe and live": 0, "safe, not live": 0}
        steps = 0
        for scenario in space.sample(profile.twins_views, profile.twins_sample, seed):
            result = twins.execute(space, scenario, rules_spec, sync_views)
            steps += result.steps
            if result.safety is not None:
                saved = save_counterexample(space, scenario, rules_spec, sync_views, str(out / COUNTEREXAMPLES), SHRINK_SECONDS,
                                            name=f"twins-{_slug(rules_spec)}-{result.safety}.json")
                figures = {"verdicts": verdicts, "property": result.safety}
                if saved is not None:
                    figures |= {"raw_length": saved[1], "trace_length": saved[2], "shrunk_property": saved[3]}
                unconfirmed = "" if saved else " (the generic replay does not confirm it: no schedule saved)"
                if saved is not None and saved[3] != result.safety:
                    unconfirmed = f"; shrunk to a shorter {saved[3]} violation"
                return False, f"VIOLATED {result.safety} in Twins scenario {list(scenario)}: {result.reason}{unconfirmed}", \
                    figures, {"verdicts": verdicts}, str(saved[0]) if saved else None
            verdicts["safe and live" if result.live else "safe, not live"] += 1
        figures = {"scenarios": sum(verdicts.values()), "views": profile.twins_views, "verdicts": verdicts, "steps": steps, "seed": seed}
        return True, f"{sum(verdicts.values())} Twins scenarios of {profile.twins_views} views: {verdicts}", figures, \
            {"verdicts": verdicts, "steps": steps}, None

    yield _timed("twins", f"n=4 twins=1 partitions=2 views={profile.twins_views} sample", body)


@_never_empty("corpus", "no corpus folder to replay")
def corpus_checks(corpus: Path | None = None) -> Iterator[CheckOutcome]:
    """Replay every schedule of the corpus (by default the installed package's, counterexample_corpus.root());
    a folder without schedules is a failed check, so a corpus missing from an install cannot pass. A
    schedule whose `expect` says what was `fixed` (they are kept in `fixed/`) records a bug found and
    then fixed: it passes when it no longer shows its violation (a regression brings it back)."""
    from adversaries.fuzz import shows_violation

    from . import hotstuff  # noqa: F401  registers the "gst" network adversary that liveness schedules name
    from .replaying import replay_schedule

    root = counterexample_corpus.root() if corpus is None else Path(corpus)
    for directory in CORPUS_DIRECTORIES:
        paths = sorted((root / directory).glob("*.json"))
        if not paths:
            yield CheckOutcome("corpus", f"{directory}/*.json", False, 0.0,
                               f"nothing to replay: no schedule in {root / directory} (is the corpus installed?)")
        for path in paths:
            def body(path=path):
                schedule = Schedule.load(path)
                expected = (schedule.expect or {}).get("property")
                if "liveness" in (schedule.expect or {}):  # a fuzzer's bounded liveness verdict, not a lasso
                    ok, summary = shows_violation(schedule)
                    shown = f"({summary})"
                else:
                    verdict = replay_schedule(schedule)
                    ok = verdict.property is not None and verdict.matches_expectation is not False
                    summary = verdict.summary
                    shown = f"at step {verdict.step}" if verdict.step is not None else "on a lasso"
                fixed = (schedule.expect or {}).get("fixed")
                if fixed:
                    message = f"fixed, and holds: {summary}" if not ok else f"the fixed bug is back: {expected} {shown} ({fixed})"
                    return not ok, message, {}, {"violated": expected if ok else None}, str(path) if ok else None
                # the violation a saved schedule is meant to show is the expected result, not a finding
                message = f"reproduces (expected): {expected} {shown}" if ok else f"no longer shows {expected}: {summary}"
                return ok, message, {}, {"violated": expected if ok else None}, None if ok else str(path)

            yield _timed("corpus", f"{directory}/{path.stem}", body)


# ----------------------------------------------------------------------------- driver


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in text).strip("-").lower()


# Seconds each unit of checks took on the clean spec (`hotswarm audit --profile P --json`, 2 shared
# cores, 2026-12-17; "elections" under --rules reputation, where alone it checks anything). run_audit runs the units cheapest first, so that under --fail-fast a broken
# spec costs only the cheapest check that rejects it. A unit not listed (a new exhaustive label)
# runs after the listed ones; ties and unlisted units keep the profile's order: deterministic.
MEASURED_SECONDS = {
    "quick": {"hostile-input": 0.01, "boundaries": 0.01, "elections": 0.30, "memo": 0.01, "step-contract": 0.10, "step-contract/long walk": 0.35, "twins": 0.12, "fifo": 0.30, "timers": 0.36, "corpus": 0.43, "decisions": 0.53, "fuzz": 0.59, "mutants": 0.75, "proofs": 3.82,
              "exhaustive/honest n=4 v<=1": 0.06, "exhaustive/silent replica n=4 v<=2": 0.44,
              "exhaustive/equivocating leader n=4 v<=1": 0.14, "exhaustive/liveness, crashed leader n=4 horizon 8": 0.23,
              "exhaustive/liveness, crashed leader n=4 horizon 10": 0.22,
              "exhaustive/synchronous honest n=4 v<=4 (por)": 6.70},
    "ci": {"hostile-input": 0.01, "boundaries": 0.01, "elections": 0.30, "memo": 0.01, "step-contract": 0.10, "step-contract/long walk": 0.35, "fifo": 0.30, "timers": 0.36, "decisions": 0.53, "corpus": 0.77, "twins": 1.61, "mutants": 1.73, "proofs": 4.20, "fuzz": 6.35,
           "exhaustive/honest n=4 v<=1": 0.08, "exhaustive/twin n=4 v<=1": 0.12, "exhaustive/silent replica n=4 v<=2": 0.44,
           "exhaustive/liveness, crashed leader n=4 horizon 8": 1.20, "exhaustive/liveness, crashed leader n=4 horizon 10": 0.22,
           "exhaustive/synchronous honest n=4 v<=4 (por)": 11.72,
           "exhaustive/equivocating leader n=4 v<=2": 39.39, "exhaustive/silent replica n=4 v<=5 (por)": 64.07},
}


def check_units(profile: Profile, rules: Rules, rules_spec: str, out: Path, seed: int,
                corpus: Path | None) -> list[tuple[str, Callable[[], Iterator[CheckOutcome]]]]:
    """The audit's checks as (unit, run) pairs in the order run_audit runs them: cheapest first by
    MEASURED_SECONDS. Each exhaustive check is a unit of its own (they range from 0.1 s to minutes)."""
    exhaustive = [(f"exhaustive/{entry.label}", functools.partial(exhaustive_checks, replace(profile, exhaustive=(entry,)), rules_spec, out))
                  for entry in profile.exhaustive] or [("exhaustive", functools.partial(exhaustive_checks, profile, rules_spec, out))]
    units = [
        ("proofs", functools.partial(proof_checks, profile, rules)),
        ("decisions", functools.partial(decision_checks, rules, seed)),
        ("hostile-input", functools.partial(hostile_input_checks, rules)),
        ("elections", functools.partial(election_checks, rules, seed)),  # only under elected leaders
        ("timers", functools.partial(timer_checks, rules, seed)),
        ("fifo", functools.partial(fifo_checks, rules, seed)),
        # two units: the short walks are cheap and catch most (they run before the liveness checks,
        # which a mutant may make explode); the long walk reaches past CPython's small-int cache
        ("step-contract", functools.partial(step_contract_checks, rules, seed, long_steps=0)),
        ("step-contract/long walk", functools.partial(step_contract_checks, rules, seed, walks=0)),
        ("boundaries", functools.partial(boundary_checks, rules)),
        ("memo", functools.partial(memo_checks, rules)),
        *exhaustive,
        ("mutants", functools.partial(mutant_checks, profile, out)),
        ("fuzz", functools.partial(fuzz_checks, profile, rules_spec, seed, out)),
        ("twins", functools.partial(twins_checks, profile, rules_spec, seed, out)),
        ("corpus", functools.partial(corpus_checks, corpus)),
    ]
    measured = MEASURED_SECONDS.get(profile.name, {})
    unmeasured = max(measured.values(), default=0.0) + 1.0
    return sorted(units, key=lambda unit: measured.get(unit[0], unmeasured))  # stable: ties keep the listing order


def run_audit(profile_name: str = "quick", rules_spec: str = "hotstuff", out: Path | None = None, seed: int = 0,
              on_outcome: Callable[[CheckOutcome], None] | None = None,
              corpus: Path | None = None, fail_fast: bool = False) -> tuple[list[CheckOutcome], dict]:
    """Run every check, cheapest first (check_units); return the outcomes and the summary figures of
    the run. `corpus` is the folder whose schedules are replayed (default: the installed corpus,
    counterexample_corpus.root()). `fail_fast` stops at the first failed check (what a mutation run wants)."""
    if profile_name not in PROFILES:
        raise AuditInputError(f"unknown profile {profile_name!r}; known: {', '.join(PROFILES)}")
    profile = PROFILES[profile_name]
    rules = load_rules(rules_spec)
    out = Path(out or "audit-out")
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    outcomes: list[CheckOutcome] = []
    with handing_back(lambda: outcomes):  # a stop (Ctrl-C, SIGTERM) carries the checks finished
        for _unit, run in check_units(profile, rules, rules_spec, out, seed, corpus):
            for outcome in run():
                outcomes.append(outcome)
                if on_outcome is not None:
                    on_outcome(outcome)
                if fail_fast and not outcome.passed:
                    break
            if fail_fast and outcomes and not outcomes[-1].passed:
                break
    summary = {
        "profile": profile_name, "rules": rules.describe(), "rules_spec": rules_spec, "seed": seed, "out": str(out),
        "spec_digest": spec_digest(), "rules_digest": rules_digest(rules),
        "seconds": round(time.perf_counter() - started, 2),
        "passed": all(o.passed for o in outcomes), "checks": len(outcomes),
    }
    if fail_fast:
        summary["fail_fast"] = True
    return outcomes, summary
