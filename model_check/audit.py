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
import importlib
import inspect
import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import hotswarm_corpus

import hotstuff_spec
from adversaries.mutants import MUTANTS, register_rules, rules_named
from adversaries.scenario import Scenario, Schedule
from hotstuff_spec import Rules
from hotstuff_spec.replica import ReplicaState

from .audit_reports import CheckOutcome

CORPUS_DIRECTORIES = ("model_check", "fuzz", "twins")  # folders of the corpus root whose schedules are replayed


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
    """A mutant or "hotstuff" by name, or `package.module:ATTRIBUTE` naming a Rules value."""
    if ":" in spec:
        module_name, _, attribute = spec.partition(":")
        try:
            value = getattr(importlib.import_module(module_name), attribute)
        except (ImportError, AttributeError) as error:
            raise AuditInputError(f"cannot load rules {spec!r}: {error}") from None
        if not isinstance(value, Rules):
            raise AuditInputError(f"{spec!r} is a {type(value).__name__}, not a hotstuff_spec.Rules value")
        register_rules(spec, value)  # scenarios name their rules; this name now resolves to the value
        return value
    try:
        return rules_named(spec)
    except KeyError as error:
        raise AuditInputError(error.args[0]) from None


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
    return CheckOutcome(group, name, passed, round(time.perf_counter() - start, 3), message, figures, observed, counterexample)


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

            return proof_outcome(proofs.prove_bounded_safety(n, f, views))

        yield _timed("proofs", f"bounded-agreement n={n} f={f} views={views}", bounded)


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
            bounds = Bounds(max_view=entry.max_view)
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
                path = report.schedule.save(out / f"exhaustive-{_slug(entry.label)}.json")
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
            path = report.schedule.save(out / f"mutant-{name}.json")
            figures = {"property": report.violation.property.name, "trace_length": length,
                       "distinct_states": report.result.distinct_states, "scenario": entry.summary}
            return True, f"caught: {report.violation.property.name}, counterexample of {length} steps", figures, \
                {"caught": True, "property": report.violation.property.name, "counterexample_length": length}, str(path)

        yield _timed("mutants", name, body)


@_never_empty("fuzz", "no fuzz campaign selected")
def fuzz_checks(profile: Profile, rules_spec: str, seed: int) -> Iterator[CheckOutcome]:
    from adversaries import fuzz

    def body():
        report = fuzz.campaign(["walk", "byzzfuzz"], rules_spec, seed, runs=profile.fuzz_runs)
        figures = {"runs": report.runs, "steps": report.steps, "undecided": report.undecided, "seed": seed,
                   "runs_per_second": round(report.runs_per_second, 1)}
        observed = {"runs": report.runs, "steps": report.steps, "violation": bool(report.violation)}
        if report.violation is not None:
            return False, f"VIOLATED {report.violation['property']} in run {report.violation['index']}: {report.violation['reason']}", figures, observed, None
        return True, f"{report.runs} seeded runs ({report.steps} steps), no violation", figures, observed, None

    yield _timed("fuzz", f"walk+byzzfuzz seed {seed}", body)


@_never_empty("twins", "no Twins sample selected")
def twins_checks(profile: Profile, rules_spec: str, seed: int) -> Iterator[CheckOutcome]:
    from adversaries import twins

    def body():
        space = twins.TwinsSpace(n=4, twins=1, partitions=2)
        verdicts = {"safe and live": 0, "safe, not live": 0}
        steps = 0
        for scenario in space.sample(profile.twins_views, profile.twins_sample, seed):
            result = twins.execute(space, scenario, rules_spec)
            steps += result.steps
            if result.safety is not None:
                return False, f"VIOLATED {result.safety} in Twins scenario {list(scenario)}: {result.reason}", \
                    {"verdicts": verdicts}, {"verdicts": verdicts}, None
            verdicts["safe and live" if result.live else "safe, not live"] += 1
        figures = {"scenarios": sum(verdicts.values()), "views": profile.twins_views, "verdicts": verdicts, "steps": steps, "seed": seed}
        return True, f"{sum(verdicts.values())} Twins scenarios of {profile.twins_views} views: {verdicts}", figures, \
            {"verdicts": verdicts, "steps": steps}, None

    yield _timed("twins", f"n=4 twins=1 partitions=2 views={profile.twins_views} sample", body)


@_never_empty("corpus", "no corpus folder to replay")
def corpus_checks(corpus: Path | None = None) -> Iterator[CheckOutcome]:
    """Replay every schedule of the corpus (by default the installed package's, hotswarm_corpus.root());
    a folder without schedules is a failed check, so a corpus missing from an install cannot pass."""
    from adversaries.fuzz import shows_violation

    from . import hotstuff  # noqa: F401  registers the "gst" network adversary that liveness schedules name
    from .replaying import replay_schedule

    root = hotswarm_corpus.root() if corpus is None else Path(corpus)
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
                else:
                    verdict = replay_schedule(schedule)
                    ok = verdict.property is not None and verdict.matches_expectation is not False
                    summary = verdict.summary
                return ok, summary if ok else f"no longer shows {expected}: {summary}", {}, \
                    {"violated": expected if ok else None}, None if ok else str(path)

            yield _timed("corpus", f"{directory}/{path.stem}", body)


# ----------------------------------------------------------------------------- driver


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in text).strip("-").lower()


def run_audit(profile_name: str = "quick", rules_spec: str = "hotstuff", out: Path | None = None, seed: int = 0,
              on_outcome: Callable[[CheckOutcome], None] | None = None,
              corpus: Path | None = None) -> tuple[list[CheckOutcome], dict]:
    """Run every group in order; return the outcomes and the summary figures of the run. `corpus` is the
    folder whose schedules are replayed (default: the installed corpus, hotswarm_corpus.root())."""
    if profile_name not in PROFILES:
        raise AuditInputError(f"unknown profile {profile_name!r}; known: {', '.join(PROFILES)}")
    profile = PROFILES[profile_name]
    rules = load_rules(rules_spec)
    out = Path(out or "audit-out")
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    outcomes: list[CheckOutcome] = []
    groups = (
        proof_checks(profile, rules),
        exhaustive_checks(profile, rules_spec, out),
        mutant_checks(profile, out),
        fuzz_checks(profile, rules_spec, seed),
        twins_checks(profile, rules_spec, seed),
        corpus_checks(corpus),
    )
    for group in groups:
        for outcome in group:
            outcomes.append(outcome)
            if on_outcome is not None:
                on_outcome(outcome)
    summary = {
        "profile": profile_name, "rules": rules.describe(), "rules_spec": rules_spec, "seed": seed,
        "spec_digest": spec_digest(), "rules_digest": rules_digest(rules),
        "seconds": round(time.perf_counter() - started, 2),
        "passed": all(o.passed for o in outcomes), "checks": len(outcomes),
    }
    return outcomes, summary
