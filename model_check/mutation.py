"""Mutation score of the audit: Cosmic Ray mutates the spec, an audit profile is the kill command.

Cosmic Ray edits source files in place, so nothing here ever mutates the checkout it was started
from: every worker gets a disposable copy of the repository (a temp folder), and the audit it runs
imports the copy's `hotstuff_spec` (PYTHONPATH). Cosmic Ray's HTTP distributor feeds the workers.
A mutant is killed when `hotswarm audit --rules R --profile P --fail-fast` exits non-zero; a
survivor listed in docs/mutation-equivalent.toml, with its argument, is equivalent and leaves the
score. Under a protocol variant (`rules`), code of a rules module that the variant never runs (the
rule functions of another protocol) is out of scope, as annotations and docstrings are.
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import tomllib
from collections import Counter
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from infrastructure.errors import InputError

REPOSITORY = Path(__file__).resolve().parents[1]
SPEC_MODULES = ("hotstuff_spec/safety_rules.py", "hotstuff_spec/replica.py", "hotstuff_spec/validation.py",
                "hotstuff_spec/system.py")
DEFAULT_RULES = "hotstuff"
# What a run mutates by default under each registered protocol: hotstuff's rules (safety_rules.py,
# as before variants), and for a variant its own module plus the shared code it runs (the Rules
# functions it keeps, the replica, the validation of messages and TCs).
_SHARED_BY_VARIANTS = ("hotstuff_spec/safety_rules.py", "hotstuff_spec/replica.py", "hotstuff_spec/validation.py")
DEFAULT_MODULES = {
    "hotstuff": ("hotstuff_spec/safety_rules.py",),
    "two-chain": ("hotstuff_spec/two_chain.py", *_SHARED_BY_VARIANTS),
    "reputation": ("hotstuff_spec/leader_election.py", *_SHARED_BY_VARIANTS),
    "two-chain-reputation": ("hotstuff_spec/two_chain.py", "hotstuff_spec/leader_election.py", *_SHARED_BY_VARIANTS),
}
# Modules whose top-level definitions are alternative values of Rules fields: a definition there
# that the audited rules never reach is another protocol's code, not in scope.
RULES_MODULES = ("hotstuff_spec/safety_rules.py", "hotstuff_spec/two_chain.py", "hotstuff_spec/leader_election.py")
EQUIVALENTS_FILE = Path("docs/mutation-equivalent.toml")
# Code that is not behaviour: reports and descriptions. Type annotations and docstrings are excluded
# by position (with `from __future__ import annotations` no annotation is ever evaluated).
NOT_BEHAVIOUR_DEFINITIONS = ("describe", "__repr__")
# What a worker's copy leaves out: environments, caches, build and run outputs.
NOT_COPIED = (".git", ".venv", ".ci-venv", ".ci-audit", "__pycache__", "*.egg-info", ".pytest_cache", ".hypothesis",
              ".ruff_cache", "audit-out", "swarm-trials", "out", "build", "dist", "mutation-out")


class MutationInputError(InputError):
    """Bad input to a mutation run (unknown profile or module, unreadable equivalents list): exit 2."""


class MutationRunError(RuntimeError):
    """The run cannot measure anything: the clean audit fails in the copy, or Cosmic Ray failed."""


@dataclass(frozen=True)
class Mutant:
    """One first-order mutant as Cosmic Ray generated it, with the source line it changes."""

    job_id: str
    module: str
    operator: str
    occurrence: int
    line_number: int
    column: int
    line: str
    next_line: str = ""  # the source line after it (stripped): tells decorators of one text apart

    @property
    def name(self) -> str:
        return f"{self.module}:{self.line_number}:{self.column} {self.operator} #{self.occurrence}"


@dataclass
class MutationReport:
    """Counts of one mutation run, per outcome, and every survivor with its verdict."""

    profile: str
    modules: list[str]
    commit: str
    sample: int | None
    seed: int
    rules: str = DEFAULT_RULES  # the protocol the audit ran under (`--rules`)
    generated: int = 0
    killed: int = 0
    survived: int = 0
    timed_out: int = 0
    equivalent: int = 0
    equivalent_not_run: int = 0  # listed equivalents left out of the run (--skip-listed-equivalents)
    errors: int = 0
    excluded: dict[str, int] = field(default_factory=dict)
    not_sampled: int = 0
    seconds: float = 0.0
    baseline_seconds: float = 0.0
    jobs: int = 1
    survivors: list[dict] = field(default_factory=list)
    timed_out_jobs: list[str] = field(default_factory=list)
    modules_digest: str = ""  # of the mutated files' text: a rerun needs the same positions
    equivalent_but_killed: list[dict] = field(default_factory=list)
    per_module: dict[str, dict[str, int]] = field(default_factory=dict)

    @property
    def score(self) -> float:
        """killed / (generated - equivalent); a timed-out mutant is not counted as killed."""
        scored = self.generated - self.equivalent
        return self.killed / scored if scored else 1.0

    @property
    def seconds_per_mutant(self) -> float:
        run = self.generated - self.equivalent_not_run
        return self.seconds / run if run else 0.0

    def to_json(self) -> dict:
        return asdict(self) | {"score": round(self.score, 4), "seconds_per_mutant": round(self.seconds_per_mutant, 2)}

    def table(self) -> str:
        rows = [("rules", self.rules), ("profile", self.profile), ("modules", ", ".join(self.modules)), ("commit", self.commit),
                ("sample", f"{self.sample} (seed {self.seed})" if self.sample else "all"),
                ("generated", self.generated), ("killed", self.killed), ("survived", self.survived),
                ("timed out", self.timed_out), ("equivalent", f"{self.equivalent}" + (f" ({self.equivalent_not_run} listed, not run)" if self.equivalent_not_run else "")),
                ("errors", self.errors),
                ("score", f"{self.score:.1%} = {self.killed} / ({self.generated} - {self.equivalent})"),
                ("seconds per mutant", f"{self.seconds_per_mutant:.2f} ({self.seconds:.0f} s on {self.jobs} workers)"),
                ("clean audit", f"{self.baseline_seconds:.1f} s"),
                ("excluded (not behaviour)", ", ".join(f"{k}: {v}" for k, v in sorted(self.excluded.items())) or "none"),
                ("not sampled", self.not_sampled)]
        width = max(len(label) for label, _ in rows)
        lines = [f"mutation score of hotswarm audit --rules {self.rules} --profile {self.profile}",
                 *(f"{label:<{width}}  {value}" for label, value in rows)]
        for survivor in self.survivors:
            lines.append(f"survivor: {survivor['name']}: {survivor['line']}" + (f"  [equivalent: {survivor['why']}]" if survivor.get("why") else ""))
        for entry in self.equivalent_but_killed:
            lines.append(f"listed equivalent but killed (fix docs/mutation-equivalent.toml): {entry['name']}")
        return "\n".join(lines)


# ----------------------------------------------------------------------------- exclusions and sampling


def _not_behaviour_spans(source: str) -> list[tuple[str, tuple[int, int], tuple[int, int]]]:
    """(reason, start, end) of every annotation, docstring and NOT_BEHAVIOUR_DEFINITIONS body."""
    spans = []

    def span(reason: str, node: ast.AST) -> None:
        spans.append((reason, (node.lineno, node.col_offset), (node.end_lineno, node.end_col_offset)))

    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.name in NOT_BEHAVIOUR_DEFINITIONS:
            span(f"{node.name}()", node)
        if isinstance(node, ast.arg) and node.annotation is not None:
            span("annotation", node.annotation)
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.returns is not None:
            span("annotation", node.returns)
        elif isinstance(node, ast.AnnAssign):
            span("annotation", node.annotation)
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                span("docstring", first)
    return spans


def _names_used(node: ast.AST) -> set[str]:
    """The names a definition's code reads, leaving out its annotations (never evaluated)."""
    used: set[str] = set()
    stack = [node]
    while stack:
        current = stack.pop()
        if isinstance(current, ast.Name):
            used.add(current.id)
        for name, value in ast.iter_fields(current):
            if name in ("annotation", "returns"):
                continue
            for child in value if isinstance(value, list) else [value]:
                if isinstance(child, ast.AST):
                    stack.append(child)
    return used


def rules_roots(rules_name: str) -> dict[str, set[str]]:
    """Per spec module, the top-level names a registered protocol's Rules value holds: its rule
    functions and its leader election's class, and the Rules class itself."""
    from hotstuff_spec.variants import VARIANTS

    rules = VARIANTS[rules_name]
    roots: dict[str, set[str]] = {"hotstuff_spec/safety_rules.py": {type(rules).__name__}}
    for name in rules.__dataclass_fields__:
        value = getattr(rules, name)
        held = value if callable(value) and hasattr(value, "__qualname__") else type(value)
        module = getattr(held, "__module__", "") or ""
        if module.startswith("hotstuff_spec."):
            roots.setdefault(module.replace(".", "/") + ".py", set()).add(held.__qualname__.split(".")[0])
    return roots


def _not_run_spans(source: str, roots: set[str], reason: str) -> list[tuple[str, tuple[int, int], tuple[int, int]]]:
    """(reason, start, end) of every top-level function or class of a rules module that the audited
    rules never reach: not among `roots`, nor read by a reached definition (transitively). The
    Rules class is reached, but not through its field defaults: which of them run is what the
    value's fields say. Top-level statements (imports, the protocol values) are always in scope."""
    tree = ast.parse(source)
    definitions = {node.name: node for node in tree.body if isinstance(node, ast.FunctionDef | ast.ClassDef)}
    reached, pending = set(), [name for name in roots if name in definitions]
    while pending:
        name = pending.pop()
        if name in reached:
            continue
        reached.add(name)
        if name != "Rules":
            pending.extend(used for used in _names_used(definitions[name]) if used in definitions)
    spans = []
    for name, node in definitions.items():
        if name not in reached:
            first = min([node.lineno, *(decorator.lineno for decorator in node.decorator_list)])
            spans.append((reason, (first, 0), (node.end_lineno, node.end_col_offset)))
    return spans


def out_of_scope_spans(module: str, source: str, rules_name: str = DEFAULT_RULES) -> list[tuple[str, tuple[int, int], tuple[int, int]]]:
    """Every span of `module` whose mutants are not behaviour of the audited rules: annotations,
    docstrings, descriptions, and in a rules module the definitions the rules never run."""
    spans = _not_behaviour_spans(source)
    if module in RULES_MODULES:
        spans += _not_run_spans(source, rules_roots(rules_name).get(module, set()), f"not run under {rules_name}")
    return spans


def exclusion_reason(spans, start: tuple[int, int], end: tuple[int, int]) -> str | None:
    for reason, span_start, span_end in spans:
        if span_start <= start and end <= span_end:
            return reason
    return None


def choose_sample(mutants: list[Mutant], size: int | None, seed: int) -> set[str]:
    """The job ids of a seeded sample, drawn over a stable order (module, operator, occurrence), so
    the same seed names the same mutants in every session (Cosmic Ray's job ids are random)."""
    ordered = sorted(mutants, key=lambda m: (m.module, m.operator, m.occurrence))
    if size is None or size >= len(ordered):
        return {m.job_id for m in ordered}
    return {m.job_id for m in random.Random(seed).sample(ordered, size)}


# ----------------------------------------------------------------------------- equivalents


@dataclass(frozen=True)
class Equivalent:
    """A reviewed equivalent mutant, matched by module, operator and the exact source line and column,
    and by the line after it when `context` is given (a decorator's text repeats on many classes)."""

    module: str
    operator: str
    line: str
    column: int
    why: str
    context: str | None = None
    rules: tuple[str, ...] | None = None  # the protocols the argument holds under; None: every one


def load_equivalents(path: Path) -> list[Equivalent]:
    try:
        document = tomllib.loads(path.read_text())
    except FileNotFoundError:
        return []
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise MutationInputError(f"cannot read the equivalent mutants in {path}: {error}") from None
    try:
        return [Equivalent(e["module"], e["operator"], e["line"], int(e["column"]), e["why"], e.get("context"),
                           tuple(e["rules"]) if "rules" in e else None)
                for e in document.get("equivalent", [])]
    except (KeyError, TypeError, ValueError) as error:
        raise MutationInputError(f"{path}: every [[equivalent]] needs module, operator, line, column and why ({error})") from None


def equivalent_for(mutant: Mutant, equivalents: Iterable[Equivalent], rules: str = DEFAULT_RULES) -> Equivalent | None:
    """The entry that lists `mutant` as equivalent under the audited `rules`, if any."""
    for entry in equivalents:
        if (entry.module, entry.operator, entry.line, entry.column) == (mutant.module, mutant.operator, mutant.line, mutant.column) \
                and entry.context in (None, mutant.next_line) and (entry.rules is None or rules in entry.rules):
            return entry
    return None


# ----------------------------------------------------------------------------- running


def copy_repository(source: Path, destination: Path) -> Path:
    shutil.copytree(source, destination, ignore=shutil.ignore_patterns(*NOT_COPIED), symlinks=True)
    return destination


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _commit(repository: Path) -> str:
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=repository, capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "hotstuff_spec"], cwd=repository, capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+uncommitted hotstuff_spec changes" if dirty else "")


def audit_command(profile: str, rules: str = DEFAULT_RULES) -> str:
    """The kill command, run by a worker inside its copy (relative --out stays in the copy); the
    audited rules are named only when they are not the default, so hotstuff's command is unchanged."""
    named = "" if rules == DEFAULT_RULES else f" --rules {rules}"
    return f"{sys.executable} -m hotswarm.cli audit{named} --profile {profile} --fail-fast --quiet --out audit-out"


def _config(modules: list[str], profile: str, timeout: float, worker_urls: list[str], rules: str = DEFAULT_RULES) -> str:
    urls = ", ".join(json.dumps(url) for url in worker_urls)
    modules_toml = ", ".join(json.dumps(module) for module in modules)
    return (f"[cosmic-ray]\nmodule-path = [{modules_toml}]\ntimeout = {timeout}\nexcluded-modules = []\n"
            f"test-command = {json.dumps(audit_command(profile, rules))}\n\n"
            f"[cosmic-ray.distributor]\nname = \"http\"\n\n[cosmic-ray.distributor.http]\nworker-urls = [{urls}]\n")


def _mutants(session: Path, copy: Path) -> list[Mutant]:
    from cosmic_ray.work_db import WorkDB, use_db

    found = []
    lines_of: dict[str, list[str]] = {}
    with use_db(str(session), WorkDB.Mode.open) as database:
        for item in database.work_items:
            [mutation] = item.mutations
            module = str(mutation.module_path)
            lines = lines_of.setdefault(module, (copy / module).read_text().splitlines())
            line_number, column = mutation.start_pos
            found.append(Mutant(item.job_id, module, mutation.operator_name, mutation.occurrence, line_number, column,
                                lines[line_number - 1].strip(), lines[line_number].strip() if line_number < len(lines) else ""))
    return found


def _skip(session: Path, reasons: dict[str, str]) -> None:
    """Mark mutants as skipped in the session, the way Cosmic Ray's own filters do."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    with use_db(str(session), WorkDB.Mode.open) as database:
        for job_id, reason in reasons.items():
            database.set_result(job_id, WorkResult(worker_outcome=WorkerOutcome.SKIPPED, output=reason))


def _run(command: list[str], cwd: Path, env: dict, log: Path) -> None:
    with log.open("a") as output:
        completed = subprocess.run(command, cwd=cwd, env=env, stdout=output, stderr=subprocess.STDOUT)
    if completed.returncode != 0:
        raise MutationRunError(f"{' '.join(command)} failed with exit {completed.returncode}; see {log}")


def run_mutation(profile: str = "quick", modules: Iterable[str] | None = None, sample: int | None = None,
                 seed: int = 0, jobs: int = 2, out: Path | None = None, timeout: float | None = None,
                 repository: Path = REPOSITORY, progress=None, check_clean: bool = True,
                 run_listed_equivalents: bool = True, rules: str = DEFAULT_RULES) -> MutationReport:
    """Generate every first-order mutant of `modules` (default: DEFAULT_MODULES of `rules`), drop
    what is not behaviour of `rules`, keep a seeded `sample` if asked, and run the audit `profile`
    under `rules` (a registered protocol) against each in `jobs` disposable copies.
    `check_clean` first runs the kill command on the unmutated copy: it must pass, or every mutant
    would count as killed (tests that already know it passes skip it). Without
    `run_listed_equivalents`, a sampled mutant that docs/mutation-equivalent.toml lists is counted as
    equivalent without running: each would survive a full audit (minutes under the ci profile), and
    only a run that does execute them can find a listing that is wrong."""
    from model_check.audit import PROFILES

    if profile not in PROFILES:
        raise MutationInputError(f"unknown profile {profile!r}; known: {', '.join(PROFILES)}")
    check_rules(rules)
    if not (repository / "pyproject.toml").is_file():  # an installed package: nothing to copy and mutate
        raise MutationInputError(f"{repository} is not a source checkout of hotswarm (no pyproject.toml); run from a clone")
    modules = list(DEFAULT_MODULES[rules] if modules is None else modules)
    for module in modules:
        if not (repository / module).is_file():
            raise MutationInputError(f"no module {module} in {repository}")
    if jobs < 1 or (sample is not None and sample < 1):
        raise MutationInputError("--jobs and --sample must be at least 1")
    equivalents = load_equivalents(repository / EQUIVALENTS_FILE)
    say = progress or (lambda message: None)
    out = Path(out or "mutation-out").resolve()
    out.mkdir(parents=True, exist_ok=True)
    session, log = out / "session.sqlite", out / "cosmic-ray.log"
    session.unlink(missing_ok=True)
    log.write_text("")
    report = MutationReport(profile, modules, _commit(repository), sample, seed, rules, jobs=jobs,
                            modules_digest=modules_digest(repository, modules))

    with tempfile.TemporaryDirectory(prefix="hotswarm-mutation-") as scratch:
        copies = [copy_repository(repository, Path(scratch) / f"worker-{index}") for index in range(jobs)]
        environments = [dict(os.environ, PYTHONPATH=str(copy), PYTHONDONTWRITEBYTECODE="1") for copy in copies]

        # The kill command must pass on the unmutated copy, or every mutant would count as killed.
        if check_clean:
            started = time.perf_counter()
            clean = subprocess.run(audit_command(profile, rules).split(), cwd=copies[0], env=environments[0], capture_output=True, text=True)
            report.baseline_seconds = round(time.perf_counter() - started, 2)
            if clean.returncode != 0:
                raise MutationRunError(f"the clean audit fails in the worker copy (exit {clean.returncode}):\n{clean.stdout[-2000:]}{clean.stderr[-2000:]}")
            say(f"clean audit passes in {report.baseline_seconds:.1f} s")
        if timeout is None:
            timeout = default_timeout(report.baseline_seconds)

        ports = [_free_port() for _ in copies]
        config = out / "cosmic-ray.toml"
        config.write_text(_config(modules, profile, timeout, [f"http://127.0.0.1:{port}" for port in ports], rules))
        mutants, chosen = plan_mutants(config, session, copies[0], environments[0], log, sample, seed, report,
                                       None if run_listed_equivalents else equivalents)
        say(f"{len(mutants)} mutants generated, {sum(report.excluded.values())} excluded, {len(chosen) - report.equivalent_not_run} to run"
            + (f" ({report.equivalent_not_run} listed equivalents counted without running)" if report.equivalent_not_run else ""))

        report.seconds = _execute(config, session, copies, environments, ports, log)
    _tally(report, session, {m.job_id: m for m in mutants if m.job_id in chosen}, equivalents)
    (out / "report.json").write_text(json.dumps(report.to_json(), indent=1) + "\n")
    return report


def check_rules(rules: str) -> None:
    """A mutation run audits a registered protocol: its name fixes the default modules and the
    scope (a mutant or a module:ATTR reference has no code of its own to mutate)."""
    if rules not in DEFAULT_MODULES:
        raise MutationInputError(f"unknown rules {rules!r} for a mutation run; known: {', '.join(DEFAULT_MODULES)}")


def default_timeout(clean_audit_seconds: float) -> float:
    """Seconds a mutant may take before it counts as timed out: generous, since the machine may be shared."""
    return max(60.0, 4 * clean_audit_seconds)


def modules_digest(repository: Path, modules: Iterable[str]) -> str:
    """A digest of the mutated files' text, in order (a mutant is a position in them)."""
    digest = hashlib.sha256()
    for module in modules:
        digest.update(module.encode() + b"\0" + (repository / module).read_bytes() + b"\0")
    return digest.hexdigest()


def _execute(config: Path, session: Path, copies: list[Path], environments: list[dict], ports: list[int], log: Path) -> float:
    """`cosmic-ray exec` of the session's pending mutants on one HTTP worker per copy; its wall seconds."""
    # Each worker leads its own process group, so that stopping it also stops the audit it is running
    # (terminating the worker alone would leave that audit running, orphaned).
    workers = [subprocess.Popen([sys.executable, "-m", "cosmic_ray.cli", "http-worker", "--port", str(port)], cwd=copy,
                                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
               for copy, env, port in zip(copies, environments, ports)]
    try:
        _wait_for_ports(ports)
        started = time.perf_counter()
        _run([sys.executable, "-m", "cosmic_ray.cli", "exec", str(config), str(session)], copies[0], environments[0], log)
        return round(time.perf_counter() - started, 1)
    finally:
        for worker in workers:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(worker.pid, signal.SIGTERM)
        for worker in workers:
            worker.wait(timeout=30)


def rerun_survivors(out: Path, jobs: int = 2, timeout: float | None = None, repository: Path = REPOSITORY,
                    progress=None) -> MutationReport:
    """Run the survivors (and timed-out mutants) of the finished run in `out` again, against the
    audit as it is now (after a check was added for them), and recount. The spec files must be
    those the run mutated (a mutant is a position in them); the other results are kept."""
    import sqlite3

    out = Path(out).resolve()
    previous = retally(out, repository)
    session = out / "session.sqlite"
    say = progress or (lambda message: None)
    if previous.modules_digest != modules_digest(repository, previous.modules):
        raise MutationInputError(f"the spec files are not those the run in {out} mutated (or it predates --rerun-survivors): "
                                 "mutant positions would not match; run it anew")
    again = [s["job_id"] for s in previous.survivors if not s.get("why")] + previous.timed_out_jobs
    if not again:
        say("no survivor to run again")
        return previous
    with sqlite3.connect(session) as database:  # pending again: cosmic-ray exec runs what has no result
        database.executemany("DELETE FROM work_results WHERE job_id = ?", [(job_id,) for job_id in again])
    say(f"running {len(again)} survivors again")
    with tempfile.TemporaryDirectory(prefix="hotswarm-mutation-") as scratch:
        copies = [copy_repository(repository, Path(scratch) / f"worker-{index}") for index in range(jobs)]
        environments = [dict(os.environ, PYTHONPATH=str(copy), PYTHONDONTWRITEBYTECODE="1") for copy in copies]
        ports = [_free_port() for _ in copies]
        config = out / "cosmic-ray.toml"
        budget = timeout or default_timeout(previous.baseline_seconds)
        config.write_text(_config(previous.modules, previous.profile, budget, [f"http://127.0.0.1:{port}" for port in ports],
                                  previous.rules))
        seconds = _execute(config, session, copies, environments, ports, out / "cosmic-ray.log")
    report = retally(out, repository)
    report.seconds = round((previous.seconds or 0) + seconds, 1)
    report.commit = _commit(repository)
    (out / "report.json").write_text(json.dumps(report.to_json(), indent=1) + "\n")
    return report


LISTED_EQUIVALENT = "listed equivalent, not run"  # the skip reason that still counts the mutant, as equivalent


def plan_mutants(config: Path, session: Path, copy: Path, env: dict, log: Path, sample: int | None, seed: int,
                 report: MutationReport, equivalents_not_to_run: list[Equivalent] | None = None) -> tuple[list[Mutant], set[str]]:
    """`cosmic-ray init` in `copy`, then mark as skipped what is not behaviour and what is not in the
    seeded sample (and, given `equivalents_not_to_run`, the sampled mutants they list); returns every
    generated mutant and the sampled job ids (the listed equivalents among them)."""
    _run([sys.executable, "-m", "cosmic_ray.cli", "init", str(config), str(session)], copy, env, log)
    mutants = _mutants(session, copy)
    positions = _positions(session)
    spans = {module: out_of_scope_spans(module, (copy / module).read_text(), report.rules) for module in {m.module for m in mutants}}
    skipped: dict[str, str] = {}
    in_scope = []
    for mutant in mutants:
        reason = exclusion_reason(spans[mutant.module], *positions[mutant.job_id])
        if reason is None:
            in_scope.append(mutant)
        else:
            skipped[mutant.job_id] = f"excluded: {reason}"
            report.excluded[reason] = report.excluded.get(reason, 0) + 1
    chosen = choose_sample(in_scope, sample, seed)
    for mutant in in_scope:
        if mutant.job_id not in chosen:
            skipped[mutant.job_id] = "not in the sample"
            report.not_sampled += 1
        elif equivalents_not_to_run and equivalent_for(mutant, equivalents_not_to_run, report.rules):
            skipped[mutant.job_id] = LISTED_EQUIVALENT
            report.equivalent_not_run += 1
    _skip(session, skipped)
    report.generated = len(chosen)
    return mutants, chosen


def retally(out: Path, repository: Path = REPOSITORY) -> MutationReport:
    """The report of a finished run in `out`, recounted with the current equivalents list (a
    survivor reviewed after the run); the figures of the run itself are kept from its report.json."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome

    out = Path(out)
    try:
        saved = json.loads((out / "report.json").read_text())
    except (OSError, ValueError) as error:
        raise MutationInputError(f"no finished mutation run in {out}: {error}") from None
    report = MutationReport(**{key: saved[key] for key in ("profile", "modules", "commit", "sample", "seed", "excluded",
                                                           "not_sampled", "seconds", "baseline_seconds", "jobs")},
                            modules_digest=saved.get("modules_digest", ""), equivalent_not_run=saved.get("equivalent_not_run", 0),
                            rules=saved.get("rules", DEFAULT_RULES))  # runs before --rules audited hotstuff
    session = out / "session.sqlite"
    with use_db(str(session), WorkDB.Mode.open) as database:
        skipped = {job_id for job_id, result in database.results
                   if result.worker_outcome == WorkerOutcome.SKIPPED and result.output != LISTED_EQUIVALENT}
    run = {m.job_id: m for m in _mutants(session, repository) if m.job_id not in skipped}
    report.generated = len(run)
    _tally(report, session, run, load_equivalents(repository / EQUIVALENTS_FILE))
    return report


def _positions(session: Path) -> dict[str, tuple[tuple[int, int], tuple[int, int]]]:
    from cosmic_ray.work_db import WorkDB, use_db

    with use_db(str(session), WorkDB.Mode.open) as database:
        return {item.job_id: (tuple(item.mutations[0].start_pos), tuple(item.mutations[0].end_pos)) for item in database.work_items}


def _wait_for_ports(ports: list[int], seconds: float = 60.0) -> None:
    deadline = time.monotonic() + seconds
    for port in ports:
        while True:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=1):
                    break
            except OSError:
                if time.monotonic() > deadline:
                    raise MutationRunError(f"no Cosmic Ray worker answers on port {port}") from None
                time.sleep(0.2)


def _tally(report: MutationReport, session: Path, run: dict[str, Mutant], equivalents: list[Equivalent]) -> None:
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome

    per_module: dict[str, Counter] = {}
    with use_db(str(session), WorkDB.Mode.open) as database:
        results = dict(database.results)
    for job_id, mutant in sorted(run.items(), key=lambda item: (item[1].module, item[1].line_number, item[1].column, item[1].operator)):
        result = results.get(job_id)
        listed = equivalent_for(mutant, equivalents, report.rules)
        entry = {"job_id": job_id, "name": mutant.name, "module": mutant.module, "operator": mutant.operator, "line": mutant.line,
                 "column": mutant.column, "diff": (result.diff if result else None)}
        if result is not None and result.worker_outcome == WorkerOutcome.SKIPPED and result.output == LISTED_EQUIVALENT and listed:
            verdict = "equivalent"
            report.survivors.append(entry | {"why": listed.why, "not_run": True})
        elif result is None or result.worker_outcome != WorkerOutcome.NORMAL or result.test_outcome == TestOutcome.INCOMPETENT:
            verdict = "errors"
        elif result.test_outcome == TestOutcome.SURVIVED:
            verdict = "equivalent" if listed else "survived"
            report.survivors.append(entry | ({"why": listed.why} if listed else {}))
        elif (result.output or "").strip() == "timeout":
            verdict = "timed_out"
            report.timed_out_jobs.append(job_id)
        else:
            verdict = "killed"
            if listed:
                report.equivalent_but_killed.append(entry)
        setattr(report, verdict, getattr(report, verdict) + 1)
        per_module.setdefault(mutant.module, Counter())[verdict] += 1
    report.per_module = {module: dict(counts) for module, counts in per_module.items()}
