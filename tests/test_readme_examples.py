"""Every `hotswarm` command in README.md's code blocks is listed here with its documented exit code and output; the fast ones run.

The slow ones run in `benchmarks/readme_examples.py`, which reuses this table. An example added to the README
without a row here fails `test_every_readme_command_is_in_the_table_and_every_row_is_in_the_readme`, so none goes
unchecked.
"""

from __future__ import annotations

import contextlib
import os
import re
import resource
import shlex
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

# A code-block comment states the example's cost ("~3 s", "~2 min") and may state its exit code ("exit 1").
WALL_TIME = re.compile(r"~\s*\d[\d.,]*\s*(s|min|h)\b")
DOCUMENTED_EXIT = re.compile(r"\bexit (\d+)\b")


@dataclass(frozen=True)
class Example:
    """One run of a README example: the command as run, the exit code and an output snippet the README documents."""

    command: str  # the README line with its placeholders (`...`, V, SCHEDULER) resolved as the README means them
    exit_code: int
    output: str | tuple[str, ...]  # stdout and stderr together must contain it (each of them)
    fast: bool  # a few seconds on 2 cores: runs in this test; otherwise in benchmarks/readme_examples.py
    setup: tuple[str, ...] = ()  # run first in the same folder (an example that reads another one's output)
    xfail: str = ""  # the code disagrees with the README today: what is wrong (strict, so the fix must drop it)
    serves: str = ""  # a server (`hotswarm serve`): this path must answer 200 once it listens; then Ctrl-C ends it
    in_repository: bool = False  # runs from the repository root, as the README says (it reads corpus/ or examples/, writes nothing)


@dataclass(frozen=True)
class Synopsis:
    """A usage synopsis (`hotswarm CMD [--flag ...]`): every flag it names must be one `hotswarm CMD --help` lists."""

    subcommand: tuple[str, ...]


CLUSTER = "SCHEDULER:8786"  # the README's placeholder for a Dask scheduler's address; run_example starts one

TRIAL_3 = "--seed 0 --env obstacles --situation B --trial 3"  # the trial the README's `explore ...` means
MAVLINK_UDP = "sent to 127.0.0.1 ports 14540..14543 and ground station 14550"


def verbatim(command: str, exit_code: int, output: str | tuple[str, ...], **options) -> tuple[str, tuple[Example, ...]]:
    """A row for a README line that runs as written."""
    return command, (Example(command, exit_code, output, **options),)


def resolved(line: str, *examples: Example) -> tuple[str, tuple[Example, ...]]:
    """A row for a README line with placeholders, run as the examples that resolve them."""
    return line, examples


def synopsis(line: str, *subcommand: str) -> tuple[str, Synopsis]:
    return line, Synopsis(subcommand)


EXAMPLES: dict[str, tuple[Example, ...] | Synopsis] = dict([
    verbatim("hotswarm demo", 0, "first commit: block of view 1 in view 4", fast=True),
    verbatim("hotswarm spec --n 3 --f 1", 2, "n must be at least 3f+1 = 4 to tolerate f=1 Byzantine replicas", fast=True),
    synopsis("hotswarm audit [--profile quick|ci|deep] [--rules hotstuff|MUTANT|package.module:ATTRIBUTE]", "audit"),
    verbatim("hotswarm audit --profile quick --out out/audit", 0, " passed, 0 failed", fast=False),
    synopsis("hotswarm mutation [--profile quick|ci] [--rules NAME] [--modules PATH ...] [--sample N --seed S] [--jobs J] [--out DIR] "
             "[--timeout SECONDS] [--skip-listed-equivalents]", "mutation"),
    resolved("hotswarm trials ... --mavlink out/tlogs",
             Example("hotswarm trials --trials 1 --envs open --mavlink out/tlogs --out out/trials", 0, "MAVLink", fast=False)),
    resolved("hotswarm explore ... --mavlink tlog:out/run.tlog --plan out/plans",
             Example(f"hotswarm explore {TRIAL_3} --mavlink tlog:out/run.tlog --plan out/plans", 0, "out/run.tlog", fast=False)),
    resolved("hotswarm explore ... --mavlink udp:127.0.0.1 --realtime",
             Example(f"hotswarm explore {TRIAL_3} --mavlink udp:127.0.0.1 --realtime", 0, MAVLINK_UDP, fast=False)),
    resolved("hotswarm explore ... --mavlink udp:127.0.0.1 --speedup 20",
             Example(f"hotswarm explore {TRIAL_3} --mavlink udp:127.0.0.1 --speedup 20", 0, MAVLINK_UDP, fast=False)),
    verbatim("hotswarm mavlink demo --out out/demo", 0, "-> out/demo/demo.tlog; 3 .plan files in out/demo/plans", fast=True),
    verbatim("hotswarm mavlink inspect out/demo/demo.tlog", 0, "system 1 component 1: 867 msgs over 22.0 s, seq continuous",
             fast=True, setup=("hotswarm mavlink demo --out out/demo",)),
    synopsis("hotswarm check [--n 4 --f 1 --views 2 --byzantine STRATEGY --byzantine-replica R --twins R --leaders 0,1,2",
             "check"),
    verbatim("hotswarm check --byzantine silent --views 4 --liveness", 3, "liveness inconclusive", fast=True),
    verbatim("hotswarm check --byzantine silent --views 5 --liveness", 0, "all checked properties hold (safety and liveness)",
             fast=True),
    synopsis("hotswarm fuzz [--seed S] [--budget SECONDS | --runs N] [--rules REF] [--strategy NAME ...]", "fuzz"),
    verbatim("hotswarm fuzz --seed 1 --runs 50 --mutant quorum-2f --campaign walk", 1, "schedule of 57 events shrunk to 4",
             fast=True),
    resolved("hotswarm twins --n 4 --twins 1 --partitions 2 --views V --count", *(
        Example(f"hotswarm twins --n 4 --twins 1 --partitions 2 --views {views} --count", 0, classes, fast=True)
        for views, classes in ((1, "15"), (2, "510"), (4, "1502936")))),
    resolved("hotswarm twins --views V --count --no-symmetry",
             Example("hotswarm twins --views 2 --count --no-symmetry", 0, str(64**2), fast=True)),
    verbatim("hotswarm twins --views 4 --shard 0/8", 0, "unsafe 0, not live 0", fast=False),
    verbatim("hotswarm twins --views 3 --shard 0/8", 0, "scenarios 3250", fast=False),
    # The shrunk lengths of the Twins examples depend on the shrinker's wall-clock budget: the scenario counts do not.
    verbatim("hotswarm twins --views 7 --restrict forks --mutant commit-no-consecutive-check", 1, "scenarios 3101", fast=False),
    verbatim("hotswarm twins --views 8 --sample 10000 --seed 7 --mutant twin-votes-per-node --jobs 2", 1,
             ("scenarios 6 ", "VIOLATION QuorumIntegrity"), fast=False),
    verbatim("hotswarm twins --views 8 --sample 2000 --sampler forks --seed 0 --mutant commit-no-consecutive-check", 1,
             ("scenarios 157 ", "VIOLATION Agreement"), fast=False),
    # The means of open C, obstacles B and obstacles C in the README's table of the replication.
    verbatim("hotswarm trials", 0, ("240 trials in", " 760.3 ", " 213.3 ", " 614.3 "), fast=False),
    verbatim("hotswarm trials --trials 3 --out out/small", 0, "24 trials in", fast=False),
    verbatim("hotswarm trials --n 7 --byzantine 2 --grid 40x40 --exploration frontier --out out/n7", 0, "240 trials in",
             fast=False),
    verbatim("hotswarm trials --n 7 --byzantine 2 --grid 20x20 --trials 2 --exploration frontier --out out/n7-small", 0,
             "16 trials in", fast=False),
    verbatim(f"hotswarm explore {TRIAL_3} --out map.png", 0, "done in 22 rounds", fast=True),
    verbatim("hotswarm explore --seed 0 --env open --situation C --grid 10x10 --trial 0 --out failed.png", 1,
             "FAILED in 200 rounds", fast=True),
    verbatim(f"hotswarm trials --dask tcp://{CLUSTER} --seed 0", 0, ("240 trials in", " 760.3 "), fast=False),
    verbatim("hotswarm model-check examples.byzantine_voting:ByzantineVoting --fingerprint 64", 0,
             ("184,329 distinct", "collision probability"), fast=False, in_repository=True),
    verbatim("hotswarm model-check examples.byzantine_voting:broken", 1, "VIOLATED", fast=True, in_repository=True),
    verbatim("hotswarm model-check examples.two_phase_commit:TwoPhaseCommit --no-deadlock", 0, "288 distinct", fast=True,
             in_repository=True),
    verbatim("hotswarm serve corpus/model_check/commit-no-consecutive-check-Agreement.json", 130,
             ("1 source(s)", "GET /api/source/s0: 200", "stopped by SIGINT"), fast=True, serves="/api/source/s0", in_repository=True),
    verbatim("hotswarm serve --model examples.two_phase_commit:TwoPhaseCommit", 130,
             ("0 source(s)", "GET /api/explore?path=0: 200"), fast=True, serves="/api/explore?path=0", in_repository=True),
])


# --- the README, read ---------------------------------------------------------------------------------------------

def code_blocks(text: str) -> list[list[str]]:
    """The lines of every fenced code block."""
    blocks, current = [], None
    for line in text.splitlines():
        if line.startswith("```"):
            if current is None:
                current = []
            else:
                blocks.append(current)
                current = None
        elif current is not None:
            current.append(line)
    return blocks


def strip_comment(line: str) -> tuple[str, str]:
    """A shell line split into its command (whitespace normalised) and its trailing `# comment`."""
    marker = re.search(r"\s#", line)
    command, comment = (line[:marker.start()], line[marker.end():]) if marker else (line, "")
    return " ".join(command.split()), comment.strip()


def readme_command_lines(text: str) -> list[tuple[str, str, list[str]]]:
    """(command, comment, block) for every `hotswarm` command in a code block.

    In a block holding a transcript (`$ ` lines), only the `$ ` lines are commands, the rest is their output.
    A `&&` chain counts each `hotswarm` command in it.
    """
    found = []
    for block in code_blocks(text):
        transcript = any(line.startswith("$ ") for line in block)
        for line in block:
            if transcript:
                if not line.startswith("$ "):
                    continue
                line = line[2:]
            command, comment = strip_comment(line)
            for segment in command.split("&&"):
                segment = segment.strip()
                if segment == "hotswarm" or segment.startswith("hotswarm "):
                    found.append((segment, comment, block))
    return found


def synopsis_text(line: str, block: list[str]) -> str:
    """A synopsis line with the indented lines that continue it."""
    start = next(i for i, candidate in enumerate(block) if " ".join(candidate.split()).startswith(line))
    lines = [block[start]]
    for candidate in block[start + 1:]:
        if not candidate.startswith(" "):
            break
        lines.append(candidate)
    return "\n".join(lines)


def transcript_output(text: str, command: str) -> list[str]:
    """The output lines a README transcript shows after `$ COMMAND`."""
    for block in code_blocks(text):
        for i, line in enumerate(block):
            if line.startswith("$ ") and strip_comment(line[2:])[0] == command:
                rest = block[i + 1:]
                end = next((j for j, later in enumerate(rest) if later.startswith("$ ")), len(rest))
                return rest[:end]
    return []


def output_line_pattern(line: str) -> re.Pattern[str]:
    """A transcript line as a pattern: `...` elides anything, and decimal figures (timings) may differ."""
    pattern = re.escape(line.strip())
    pattern = pattern.replace(re.escape("..."), ".*")
    pattern = re.sub(r"\d+\\\.\d+", r"\\d+\\.\\d+", pattern)
    return re.compile(pattern)


# --- running an example -------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Run:
    exit_code: int | None  # None: killed at the timeout
    output: str
    seconds: float  # wall
    cpu_seconds: float | None  # user + system of the command, its workers and a Dask cluster started for it


def argv(command: str) -> list[str]:
    """The command's argument vector, `hotswarm` being this interpreter's installed CLI."""
    words = shlex.split(command)
    if words[0] == "hotswarm":
        return [sys.executable, "-m", "hotswarm.cli", *words[1:]]
    return [str(Path(sys.executable).with_name(words[0])), *words[1:]]


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextlib.contextmanager
def dask_cluster(workdir: Path) -> Iterator[str]:
    """A scheduler and workers started as the README says, on a free local port; yields HOST:PORT."""
    address = f"127.0.0.1:{free_port()}"
    port = address.rsplit(":", 1)[1]
    logs = (workdir / "dask.log").open("w")
    processes = [subprocess.Popen(argv(f"dask scheduler --host 127.0.0.1 --port {port} --no-dashboard"),
                                  cwd=workdir, stdout=logs, stderr=logs, start_new_session=True)]
    try:
        deadline = time.monotonic() + 60
        while True:
            with socket.socket() as probe:
                if probe.connect_ex(("127.0.0.1", int(port))) == 0:
                    break
            if time.monotonic() > deadline:
                raise RuntimeError(f"the Dask scheduler did not listen on {address}: see {workdir / 'dask.log'}")
            time.sleep(0.2)
        processes.append(subprocess.Popen(argv(f"dask worker tcp://{address} --nworkers auto --nthreads 1 --no-dashboard"),
                                          cwd=workdir, stdout=logs, stderr=logs, start_new_session=True))
        yield address
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in reversed(processes):
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        logs.close()


def run_example(example: Example, workdir: Path, timeout: float | None = None) -> Run:
    """Run the example's setup, then the example, in workdir: its exit code, output (stdout and stderr interleaved)
    and seconds. Raises subprocess.TimeoutExpired after `timeout` seconds, the example's processes ended."""
    environment = {**os.environ, "COLUMNS": "120"}
    for command in example.setup:
        subprocess.run(argv(command), cwd=workdir, env=environment, capture_output=True, check=True, timeout=timeout)
    cpu_before = children_cpu_seconds()
    with contextlib.ExitStack() as stack:
        command = example.command
        if CLUSTER in command:
            command = command.replace(CLUSTER, stack.enter_context(dask_cluster(workdir)))
        if example.serves:
            command = command.replace(" --port 0", "") + " --port 0"  # a free port: examples never clash
        started = time.perf_counter()
        # Its own process group, so a timeout ends its pool workers too, not only the main process.
        process = subprocess.Popen(argv(command), cwd=ROOT if example.in_repository else workdir, env=environment,
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
        try:
            if example.serves:
                return serve_and_stop(process, example.serves, started, cpu_before, timeout)
            output, _ = process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
            raise
        seconds = time.perf_counter() - started
    return Run(process.returncode, output, seconds, children_cpu_seconds() - cpu_before)


def serve_and_stop(process: subprocess.Popen, path: str, started: float, cpu_before: float, timeout: float | None) -> Run:
    """A server example: read its output until it prints where it listens, GET `path` there (it must answer
    200), then send Ctrl-C; the run's exit code is the server's (130) and its output all it printed."""
    import urllib.request

    lines = []
    deadline = time.monotonic() + (timeout or 120)
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        lines.append(line)
        found = re.search(r"open (http://[^/\s]+)/", line)
        if found:
            with urllib.request.urlopen(found.group(1) + path, timeout=60) as response:
                lines.append(f"GET {path}: {response.status}\n")
            break
    os.killpg(process.pid, signal.SIGINT)
    rest, _ = process.communicate(timeout=30)
    return Run(process.returncode, "".join(lines) + rest, time.perf_counter() - started, children_cpu_seconds() - cpu_before)


def children_cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def snippets(example: Example) -> tuple[str, ...]:
    return (example.output,) if isinstance(example.output, str) else example.output


def shows_output(example: Example, output: str) -> bool:
    """Whether the output contains what the README documents."""
    return all(snippet in output for snippet in snippets(example))


def all_examples() -> list[tuple[str, Example]]:
    return [(line, example) for line, entry in EXAMPLES.items() if isinstance(entry, tuple) for example in entry]


def param(line: str, example: Example):
    marks = [pytest.mark.xfail(strict=True, reason=example.xfail)] if example.xfail else []
    return pytest.param(line, example, id=example.command, marks=marks)


# --- the tests ----------------------------------------------------------------------------------------------------

README_TEXT = README.read_text(encoding="utf-8")


def test_every_readme_command_is_in_the_table_and_every_row_is_in_the_readme():
    in_readme = [command for command, _, _ in readme_command_lines(README_TEXT)]
    missing = [command for command in in_readme if command not in EXAMPLES]
    assert not missing, f"README examples with no row in EXAMPLES (add command, exit code, output, fast): {missing}"
    stale = [line for line in EXAMPLES if line not in in_readme]
    assert not stale, f"rows whose example is no longer in the README: {stale}"


def test_every_readme_example_states_its_wall_time_and_the_documented_exit_code():
    for command, comment, _ in readme_command_lines(README_TEXT):
        entry = EXAMPLES.get(command)
        if isinstance(entry, Synopsis) or entry is None:
            continue
        assert WALL_TIME.search(comment), f"README example without its wall time (`# ~N s`): {command}"
        documented = DOCUMENTED_EXIT.search(comment)
        if documented:
            assert {example.exit_code for example in entry} == {int(documented.group(1))}, command


@pytest.mark.parametrize("line", [line for line, entry in EXAMPLES.items() if isinstance(entry, Synopsis)])
def test_a_synopsis_names_only_flags_its_command_has(line, capsys):
    from hotswarm.cli import main

    entry = EXAMPLES[line]
    block = next(block for command, _, block in readme_command_lines(README_TEXT) if command == line)
    flags = set(re.findall(r"--[a-z][a-z0-9-]*", synopsis_text(line, block)))
    with pytest.raises(SystemExit) as stop:
        main([*entry.subcommand, "--help"])
    assert stop.value.code == 0
    usage = capsys.readouterr().out
    unknown = sorted(flag for flag in flags if not re.search(re.escape(flag) + r"\b", usage))
    assert not unknown, f"`hotswarm {' '.join(entry.subcommand)}` has no {unknown}"


@pytest.mark.parametrize(("line", "example"), [param(line, example) for line, example in all_examples() if example.fast])
def test_a_fast_readme_example_ends_as_documented(line, example, tmp_path):
    corpus_before = sorted(ROOT.joinpath("corpus").rglob("*"))
    run = run_example(example, tmp_path, timeout=300)
    assert sorted(ROOT.joinpath("corpus").rglob("*")) == corpus_before, "the example wrote into the repository's corpus/"
    assert run.exit_code == example.exit_code, run.output[-3000:]
    assert shows_output(example, run.output), run.output[-3000:]
    for shown in transcript_output(README_TEXT, line):
        assert any(output_line_pattern(shown).search(actual) for actual in run.output.splitlines()), (
            f"the README shows {shown!r}; the run printed:\n{run.output[-3000:]}")



def test_no_example_documents_a_violation_by_the_correct_protocol():
    """A check of the unmutated rules ends in 0, or in 3 saying "inconclusive"; never in 1 (issue 14)."""
    checks = ("check", "fuzz", "twins", "audit", "replay")
    for _, example in all_examples():
        words = shlex.split(example.command)
        if words[0] != "hotswarm" or words[1] not in checks or {"--mutant", "--rules"} & set(words):
            continue
        assert example.exit_code in (0, 3), example.command
        assert example.exit_code == 0 or any("inconclusive" in snippet for snippet in snippets(example)), example.command
