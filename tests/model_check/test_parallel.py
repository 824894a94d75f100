"""The partitioned BFS (model_check/parallel.py) gives the serial engine's result: counts, verdicts, traces, witnesses.

Most cases run the partitions in this process (`InProcess`: the same search, buckets still
pickled between partitions); a few run real worker processes, the rest of those behind -m slow.
Every case pins the serial engine's figures too, so that a change in either shows.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from hotswarm.cli import main
from model_check.engine import check
from model_check.parallel import InProcess, LocalProcesses, forking_is_safe, merged_ranks, owners_of, parallel_check
from model_check.user_models import ModelError, load_model

ROOT = Path(__file__).resolve().parents[2]
MODELS = Path(__file__).with_name("parallel_models.py")
CLI_MODELS = ROOT / "tests" / "hotswarm" / "model_check_models.py"

# (reference, options, pinned: distinct states, transitions, left on queue, stopped, first violation and its trace length)
CASES = {
    "voting holds": (f"{MODELS}:small_voting", {"deadlock": True}, (10_639, 49_356, 0, None, None)),
    "voting, max_states": (f"{MODELS}:small_voting", {"max_states": 3000}, (3001, 10_213, 1378, "max_states", None)),
    "voting, max_depth": (f"{MODELS}:small_voting", {"max_depth": 4}, (393, 918, 0, "max_depth", None)),
    "broken voting": (f"{MODELS}:small_broken_voting", {"deadlock": True}, (2201, 5940, 1447, "violation", ("Agreement", 6))),
    "philosophers deadlock": (f"{CLI_MODELS}:Philosophers", {"deadlock": True}, (20, 28, 6, "violation", ("Deadlock", 3))),
    "philosophers, no deadlock check": (f"{CLI_MODELS}:Philosophers", {}, (45, 69, 0, None, None)),
    "mutex, symmetry": (f"{CLI_MODELS}:LockMutex", {"canonical": True}, (5, 9, 0, None, None)),
    "broken mutex": (f"{CLI_MODELS}:broken_mutex", {}, (9, 14, 2, "violation", ("MutualExclusion", 4))),
    "grid, max_states": (f"{CLI_MODELS}:Grid", {"max_states": 1000}, (1000, 1910, 45, "max_states", None)),
    "two-phase commit deadlock": ("examples.two_phase_commit:TwoPhaseCommit", {"deadlock": True},
                                  (131, 337, 49, "violation", ("Deadlock", 4))),
}


def figures(result) -> dict:
    """Everything a search reports, traces included (states and actions)."""
    return {
        "distinct": result.distinct_states, "transitions": result.transitions, "generated": result.generated,
        "boundary": result.boundary_states, "max_depth": result.max_depth, "complete": result.complete,
        "stopped": result.stopped, "queue": result.queue, "pruned": result.pruned, "fingerprint": result.fingerprint,
        "violations": [(v.property.name, v.reason, v.trace.states, v.trace.actions) for v in result.violations],
        "witnesses": {name: None if t is None else (t.states, t.actions) for name, t in result.witnesses.items()},
    }


def serial(reference: str, options: dict, fingerprint: str):
    model = load_model(reference)
    options = dict(options)
    canonical = model.canonical if options.pop("canonical", False) else None
    return model, check(model, fingerprint=fingerprint, canonical=canonical, **options)


def pinned(result) -> tuple:
    first = result.violations[0] if result.violations else None
    return (result.distinct_states, result.transitions, result.queue, result.stopped,
            None if first is None else (first.property.name, len(first.trace)))


@pytest.fixture(autouse=True)
def _from_the_root(monkeypatch):
    monkeypatch.chdir(ROOT)  # examples.* imports from here, in this process and in workers


@pytest.mark.parametrize("partitions", [2, 3])
@pytest.mark.parametrize("fingerprint", ["exact", "64"])
@pytest.mark.parametrize("case", list(CASES))
def test_partitioned_search_gives_the_serial_result(case, fingerprint, partitions):
    reference, options, expected = CASES[case]
    model, alone = serial(reference, options, fingerprint)
    assert pinned(alone) == expected
    together = parallel_check(reference, partitions, model=model, fingerprint=fingerprint,
                              transport=lambda spec: InProcess(spec, model), **options)
    assert figures(together) == figures(alone)
    assert together.collision_probability == alone.collision_probability  # one process: the same hash everywhere


@pytest.mark.parametrize("start", ["fork", "spawn"])
@pytest.mark.parametrize("fingerprint", ["exact", "64"])
def test_two_worker_processes_give_the_serial_result(fingerprint, start):
    reference, options, expected = CASES["broken voting"]
    _, alone = serial(reference, options, fingerprint)
    started = []

    def transport(spec):
        started.append(LocalProcesses(spec, start))
        return started[-1]

    together = parallel_check(reference, 2, fingerprint=fingerprint, transport=transport, **options)
    assert [t.started_by for t in started] == [start]
    assert pinned(together) == expected
    assert figures(together) == figures(alone)
    assert together.collision_probability == alone.collision_probability  # int states hash alike in every process


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2, 3])
@pytest.mark.parametrize("fingerprint", ["exact", "64"])
@pytest.mark.parametrize("case", list(CASES))
def test_worker_processes_give_the_serial_result_on_every_case(case, fingerprint, workers):
    reference, options, expected = CASES[case]
    # the coordinator's model is the serial one: each load of a file reference is a module of its
    # own, whose dataclass states never equal another load's
    model, alone = serial(reference, options, fingerprint)
    together = parallel_check(reference, workers, model=model, fingerprint=fingerprint, **options)
    assert pinned(together) == expected
    assert figures(together) == figures(alone)


def test_workers_are_forked_only_while_no_other_thread_runs():
    assert forking_is_safe() == (threading.active_count() == 1)  # an earlier test may have left a thread
    release = threading.Event()
    other = threading.Thread(target=release.wait)
    other.start()
    try:
        assert not forking_is_safe()
        reference, options, expected = CASES["voting, max_depth"]
        started = []

        def transport(spec):
            started.append(LocalProcesses(spec))
            return started[-1]

        assert pinned(parallel_check(reference, 2, transport=transport, **options)) == expected
        assert [t.started_by for t in started] == ["spawn"]
    finally:
        release.set()
        other.join()


def test_ranks_merge_the_partitions_sorted_keys():
    keys = [np.array([1, 5, 9]), np.array([2, 3, 10]), np.array([], dtype=np.int64)]
    assert [r.tolist() for r in merged_ranks(keys)] == [[0, 3, 4], [1, 2, 5], []]


def test_owners_split_the_fingerprint_range_evenly():
    fingerprints = (np.arange(1, 100_001, dtype=np.uint64) * np.uint64(0x9E3779B97F4A7C15))
    counts = np.bincount(owners_of(fingerprints, 3).astype(np.int64), minlength=3)
    assert counts.sum() == 100_000 and counts.min() > 33_000


@pytest.mark.parametrize(("attribute", "complaint"), [
    ("numbered_counter", "numbers handed out per process (portable_states = False)"),
    ("OpaqueStates", "its states or actions do not pickle"),
])
def test_a_model_that_cannot_run_in_parallel_is_told_why(attribute, complaint):
    with pytest.raises(ModelError, match=complaint.replace("(", r"\(").replace(")", r"\)")):
        parallel_check(f"{MODELS}:{attribute}", 2)


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main(["model-check", *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_the_command_runs_two_workers_with_the_serial_output(capsys):
    reference = f"{MODELS}:small_broken_voting"
    outputs = {}
    for workers in ("1", "2"):
        code, out, _ = run(capsys, reference, "--workers", workers, "--quiet")
        assert code == 1
        outputs[workers] = [line.split("finished in")[-1].split(" s: ")[-1].rsplit(", depth", 1)[0]
                            for line in out.splitlines() if "worker" not in line]
    assert outputs["1"] == outputs["2"]
    assert "2,201 distinct, 1,447 left on queue" in "\n".join(outputs["2"])


@pytest.mark.parametrize(("argv", "complaint"), [
    (["--workers", "0"], "--workers must be at least 1, got 0"),
    (["--workers", "2", "--strategy", "dfs"], "--workers runs the BFS"),
])
def test_bad_worker_options_are_usage_errors(capsys, argv, complaint):
    code, _, err = run(capsys, f"{MODELS}:Counter", *argv)
    assert code == 2 and complaint in err and len(err.strip().splitlines()) == 1


def test_a_model_that_cannot_run_in_parallel_runs_in_one_process_unless_workers_are_asked_for(capsys):
    code, _, err = run(capsys, f"{MODELS}:numbered_counter", "--workers", "2")
    assert code == 2 and "portable_states = False" in err and len(err.strip().splitlines()) == 1
    code, out, _ = run(capsys, f"{MODELS}:numbered_counter", "--quiet")
    assert code == 0 and "1 worker" in out and "note: one process: cannot run" in out and " 6 distinct," in out
