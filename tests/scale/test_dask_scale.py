"""Scale-out on Dask: a 2-worker LocalCluster gives the serial results for trials, fuzz, Twins shards and model checking."""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
from pathlib import Path

import cloudpickle
import pytest

from infrastructure.executors import (
    DaskExecutor,
    ProcessExecutor,
    SerialExecutor,
    add_executor_arguments,
    executor_from_args,
    make_executor,
    parse_dask_address,
)

ROOT = Path(__file__).resolve().parents[2]

# Helpers of this file travel to the workers by value (importlib mode: workers cannot import it).
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def _load_example(name: str):
    spec = importlib.util.spec_from_file_location(f"examples_{name}", ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    cloudpickle.register_pickle_by_value(module)
    return module


@pytest.fixture(scope="module")
def dask_executor():
    with DaskExecutor.local(2) as executor:
        yield executor


# ----------------------------------------------------------------------------- the executor itself


def _square(x: int) -> int:
    return x * x


def _slow_first(x: int) -> int:
    """Earlier tasks finish later, so results arrive out of order and must be put back in order."""
    import time

    time.sleep(0.05 if x < 2 else 0.0)
    return x


def _fail_on_three(x: int) -> int:
    if x == 3:
        raise ZeroDivisionError("task three")
    return x


def test_dask_map_yields_in_task_order(dask_executor):
    assert dask_executor.jobs == 2
    assert list(dask_executor.map(_square, range(40))) == [x * x for x in range(40)]
    assert list(dask_executor.map(_slow_first, range(8), chunksize=1)) == list(range(8))
    assert list(dask_executor.map(_square, iter(range(30)), chunksize=1, window=3)) == [x * x for x in range(30)]
    assert list(dask_executor.map(_square, [])) == []


def test_dask_map_reraises_a_task_error_and_lambdas_travel_by_value(dask_executor):
    with pytest.raises(ZeroDivisionError, match="task three"):
        list(dask_executor.map(_fail_on_three, range(6), chunksize=1))
    offset = 7
    assert list(dask_executor.map(lambda x: x + offset, [1, 2])) == [8, 9]


def test_one_progress_bar_on_stderr(dask_executor, capsys):
    for executor in (SerialExecutor(), dask_executor):
        assert list(executor.map(_square, range(5), progress="squares")) == [0, 1, 4, 9, 16]
        assert "squares" in capsys.readouterr().err


def test_local_executors_keep_their_behaviour():
    assert isinstance(make_executor(1), SerialExecutor)
    assert make_executor(3) == ProcessExecutor(3)
    with make_executor(2) as executor:
        assert list(executor.map(_square, range(6))) == [0, 1, 4, 9, 16, 25]
    with pytest.raises(ValueError):
        make_executor(0)


@pytest.mark.parametrize("spec", ["tcp://host", "tcp://host:port", "tcp://:8786", "http://host:8786", "local2", "tcp://h:0",
                                  "tcp://h:70000", "tcp://h:8786/path", ""])
def test_bad_dask_specs_are_value_errors(spec):
    parser = argparse.ArgumentParser()
    add_executor_arguments(parser)
    with pytest.raises(ValueError, match="--dask"):
        executor_from_args(parser.parse_args(["--dask", spec]))


def test_flags():
    parser = argparse.ArgumentParser()
    add_executor_arguments(parser)
    assert parser.parse_args([]).jobs is None and parser.parse_args([]).dask is None
    assert isinstance(executor_from_args(parser.parse_args(["--jobs", "1"])), SerialExecutor)
    assert executor_from_args(parser.parse_args(["--jobs", "2"])) == ProcessExecutor(2)
    with pytest.raises(ValueError, match="--jobs"):
        executor_from_args(parser.parse_args(["--jobs", "0"]))
    with pytest.raises(ValueError, match="--jobs"):
        executor_from_args(parser.parse_args(["--jobs", "2", "--dask", "tcp://127.0.0.1:8786"]))
    assert parse_dask_address("tcp://10.0.0.5:8786") == "tcp://10.0.0.5:8786"
    serial_by_default = argparse.ArgumentParser()
    add_executor_arguments(serial_by_default, jobs=1)
    assert isinstance(executor_from_args(serial_by_default.parse_args([])), SerialExecutor)
    assert executor_from_args(serial_by_default.parse_args(["--jobs", "3"])) == ProcessExecutor(3)


def test_dask_local_flag_starts_and_stops_a_cluster():
    parser = argparse.ArgumentParser()
    add_executor_arguments(parser)
    with executor_from_args(parser.parse_args(["--dask", "local", "--jobs", "1"])) as executor:
        assert isinstance(executor, DaskExecutor) and executor.jobs == 1
        assert list(executor.map(_square, range(5))) == [0, 1, 4, 9, 16]
        cluster = executor.cluster
    assert cluster.status.name == "closed"


def test_unreachable_scheduler_is_a_value_error():
    with pytest.raises(ValueError, match="cannot reach"):
        DaskExecutor.connect("tcp://127.0.0.1:9", timeout=1)


def test_importing_adversaries_or_the_executors_does_not_import_dask():
    code = "import sys, adversaries, infrastructure.executors; print(any(m.split('.')[0] in ('dask', 'distributed') for m in sys.modules))"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "False"


# ----------------------------------------------------------------------------- the campaigns


def test_trials_batch_is_identical(dask_executor):
    from swarm.campaign import trial_specs
    from swarm.trial import TrialSpec, run_trial

    specs = trial_specs(TrialSpec(width=8, height=8), 2, ["open", "obstacles"], ["A", "B"], seed=3)
    serial = [result.row() for result in SerialExecutor().map(run_trial, specs)]
    distributed = [result.row() for result in dask_executor.map(run_trial, specs, chunksize=1)]
    assert distributed == serial


@pytest.mark.parametrize("rules", ["hotstuff", "quorum-2f"])
def test_fuzz_campaign_is_identical(dask_executor, rules):
    from adversaries.fuzz import campaign

    def outcome(report):
        return report.runs, report.steps, report.undecided, report.violation

    kinds = ["walk", "byzzfuzz"]
    serial = campaign(kinds, rules, seed=5, runs=12, batch=2)
    distributed = campaign(kinds, rules, seed=5, runs=12, batch=2, executor=dask_executor)
    assert outcome(distributed) == outcome(serial)
    assert (serial.violation is None) == (rules == "hotstuff")


def _twins_shard(task: tuple) -> list[dict]:
    from adversaries.twins import TwinsSpace, execute

    n, twins, partitions, views, shard = task
    space = TwinsSpace(n, twins, partitions)
    return [execute(space, scenario, "hotstuff", 4).to_json() for scenario in space.scenarios(views, True, shard)]


def test_twins_shard_set_is_identical(dask_executor):
    from adversaries.twins import TwinsSpace

    shards = 4
    tasks = [(4, 1, 2, 2, (i, shards)) for i in range(shards)]
    serial = list(SerialExecutor().map(_twins_shard, tasks))
    distributed = list(dask_executor.map(_twins_shard, tasks, chunksize=1))
    assert distributed == serial
    assert sum(len(shard) for shard in serial) == TwinsSpace(4, 1, 2).count_classes(2)


# ----------------------------------------------------------------------------- distributed model checking


def _outcome(result) -> tuple:
    """Everything a check reports but its timing."""
    return (result.distinct_states, result.transitions, result.boundary_states, result.max_depth, result.complete, result.ok,
            dict(result.pruned), [(v.property.name, v.reason, v.trace.states, v.trace.actions) for v in result.violations],
            {name: None if trace is None else (trace.states, trace.actions) for name, trace in result.witnesses.items()})


@pytest.mark.parametrize("bounds", [{}, {"max_depth": 3}, {"max_states": 50}, {"stop_at_first": False},
                                    {"stop_at_first": False, "max_states": 300}])
@pytest.mark.parametrize("broken", [False, True])
def test_two_phase_commit_same_as_single_process(dask_executor, bounds, broken):
    from model_check.distributed import distributed_check
    from model_check.engine import check

    model = _load_example("two_phase_commit").TwoPhaseCommit(3, commit_on_first_prepared=broken)
    serial = check(model, **bounds)
    assert _outcome(distributed_check(model, dask_executor, **bounds)) == _outcome(serial)
    if broken and not bounds:
        assert not serial.ok and serial.violations[0].property.name == "Consistent"


def test_partition_count_does_not_change_the_result(dask_executor):
    from model_check.distributed import distributed_check
    from model_check.engine import check

    model = _load_example("two_phase_commit").TwoPhaseCommit(3, commit_on_first_prepared=True)
    serial = _outcome(check(model))
    for partitions in (1, 3):
        assert _outcome(distributed_check(model, dask_executor, partitions=partitions)) == serial


def _swap_first_two(state):
    """A symmetry of 2PC: resource managers 0 and 1 exchanged; the smaller of the two is the
    representative (compared by sorted contents: a frozenset's repr depends on the hash seed)."""
    rms, tm, prepared, messages = state
    swap = {0: 1, 1: 0}

    def rename(message):
        return (message[0], swap.get(message[1], message[1])) if len(message) == 2 else message

    swapped = ((rms[1], rms[0]) + rms[2:], tm, frozenset(swap.get(r, r) for r in prepared), frozenset(rename(m) for m in messages))
    return min(state, swapped, key=lambda s: (s[0], s[1], sorted(s[2]), sorted(s[3])))


def _first_three_actions(state, actions):
    return actions[:3]


def test_symmetry_and_reduction_hooks_count_alike(dask_executor):
    from model_check.distributed import distributed_check
    from model_check.engine import check

    model = _load_example("two_phase_commit").TwoPhaseCommit(3)
    hooks = {"canonical": _swap_first_two, "reduction": _first_three_actions}
    assert _outcome(distributed_check(model, dask_executor, **hooks)) == _outcome(check(model, **hooks))


def _resource_managers(state):
    return state[0]


def test_observed_outcomes_alike(dask_executor):
    import inspect

    from model_check.distributed import distributed_check
    from model_check.engine import check

    if "observe" not in inspect.signature(check).parameters:
        pytest.skip("this engine has no observe hook")
    model = _load_example("two_phase_commit").TwoPhaseCommit(3, commit_on_first_prepared=True)
    for bounds in ({}, {"stop_at_first": False, "max_states": 100}):
        serial = check(model, observe=_resource_managers, **bounds)
        distributed = distributed_check(model, dask_executor, observe=_resource_managers, **bounds)
        assert distributed.outcomes == serial.outcomes and _outcome(distributed) == _outcome(serial)


@pytest.mark.parametrize("rules", ["hotstuff", "quorum-2f"])
def test_hotstuff_small_bound_same_as_single_process(dask_executor, rules):
    from adversaries.scenario import Scenario
    from model_check.distributed import distributed_check
    from model_check.engine import check
    from model_check.hotstuff import Bounds, HotStuffModel

    bounds = Bounds(max_view=1) if rules == "hotstuff" else Bounds(max_view=2, max_in_flight=4)

    def model():
        return HotStuffModel(Scenario.make(n=4, rules=rules), bounds)

    # a fresh model first (its fingerprints number node states per process), then a used one
    distributed = [_outcome(distributed_check(model(), dask_executor))]
    used = model()
    serial = check(used)
    distributed.append(_outcome(distributed_check(used, dask_executor)))
    assert distributed == [_outcome(serial)] * 2
    assert serial.ok == (rules == "hotstuff")


@pytest.mark.slow
def test_hotstuff_larger_bound_same_as_single_process(dask_executor):
    from adversaries.scenario import Scenario
    from model_check.distributed import distributed_check
    from model_check.engine import check
    from model_check.hotstuff import Bounds, HotStuffModel

    bounds = Bounds(max_view=2, max_in_flight=4)
    distributed = distributed_check(HotStuffModel(Scenario.make(n=4), bounds), dask_executor)
    serial = check(HotStuffModel(Scenario.make(n=4), bounds))
    assert serial.distinct_states > 5000
    assert _outcome(distributed) == _outcome(serial)


def test_stable_digest_is_process_independent():
    """The partition of a state must not depend on the process: compare with a fresh interpreter
    (another hash seed)."""
    from adversaries.scenario import Scenario
    from model_check.distributed import partition_of
    from model_check.hotstuff import Bounds, HotStuffModel

    model = HotStuffModel(Scenario.make(n=4), Bounds(max_view=1))
    state = model.initial_states()[0]
    state = model.next_state(state, list(model.actions(state))[0])
    here = [partition_of(state, k) for k in (2, 3, 7, 1000)]
    code = ("from adversaries.scenario import Scenario\nfrom model_check.distributed import partition_of\n"
            "from model_check.hotstuff import Bounds, HotStuffModel\n"
            "m = HotStuffModel(Scenario.make(n=4), Bounds(max_view=1))\ns = m.initial_states()[0]\n"
            "s = m.next_state(s, list(m.actions(s))[0])\nprint([partition_of(s, k) for k in (2, 3, 7, 1000)])")
    for seed in ("1", "2"):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                             env={**__import__("os").environ, "PYTHONHASHSEED": seed}).stdout
        assert out.strip() == str(here)


@pytest.mark.parametrize("fingerprint", ["exact", "64"])
def test_the_partitioned_search_on_dask_gives_the_serial_result(dask_executor, fingerprint, monkeypatch):
    """model_check.parallel's search with the Dask transport: the serial engine's result, deadlock and trace included."""
    from model_check.distributed import DaskPartitions
    from model_check.engine import check
    from model_check.parallel import parallel_check
    from model_check.user_models import load_model

    monkeypatch.chdir(ROOT)  # the workers import the model by its reference, as the client does
    reference = "examples.two_phase_commit:TwoPhaseCommit"
    model = load_model(reference)
    serial = check(model, fingerprint=fingerprint, deadlock=True)
    together = parallel_check(reference, 2, model=model, fingerprint=fingerprint, deadlock=True,
                              transport=DaskPartitions.factory(dask_executor))
    assert (serial.distinct_states, serial.transitions, serial.queue) == (131, 337, 49)
    assert serial.violations[0].property.name == "Deadlock" and len(serial.violations[0].trace) == 4
    assert _outcome(together) == _outcome(serial) and together.queue == serial.queue
