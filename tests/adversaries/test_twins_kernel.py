"""KernelTwinsRunner (the HotStuff handlers on numbers) gives exactly `execute`'s result for every
scenario it covers: verdict, violated property and reason, liveness, steps; it refuses the rest."""

from __future__ import annotations

import itertools

import pytest

from adversaries.twins import TwinsBatch, TwinsSpace, execute
from adversaries.twins_kernel import KernelTwinsRunner, run_kernel_batch, unsupported
from tests.adversaries.test_twins_shared import CASES

SPACE = TwinsSpace(4, 1, 2)

WORKLOADS = [
    (SPACE, 10, [s for rules, scenarios in CASES if rules == "hotstuff" for s in scenarios]),
    (SPACE, 10, list(SPACE.sample(8, 150, seed=11))),
    (SPACE, 10, list(SPACE.sample_forks(8, 150, seed=12))),
    (SPACE, 10, list(itertools.islice(SPACE.enumerate_classes(4, SPACE.canonical((5, 40))), 150))),
    (SPACE, 1, list(SPACE.sample(8, 80, seed=13))),  # a one-view synchronous tail: runs are not live
    (TwinsSpace(4, 1, 3), 10, list(SPACE.sample(5, 60, seed=14))),
    (TwinsSpace(7, 2, 2), 10, list(TwinsSpace(7, 2, 2).sample(5, 40, seed=15))),
    (TwinsSpace(4, 0, 2), 10, list(TwinsSpace(4, 0, 2).sample(6, 40, seed=16))),
]


@pytest.mark.parametrize("space,sync_views,scenarios", WORKLOADS, ids=[f"workload-{i}" for i in range(len(WORKLOADS))])
def test_kernel_runs_equal_execution_from_scratch(space, sync_views, scenarios):
    runner = KernelTwinsRunner(space, sync_views=sync_views)
    expected = [execute(space, s, sync_views=sync_views).to_json() for s in scenarios]
    assert [r.to_json() for r in runner.run_all(scenarios)] == expected
    assert runner.rerun == runner.unexpected == 0  # the protocol is safe here: nothing was handed on


def test_a_one_view_tail_leaves_runs_not_live_and_the_kernel_says_so():
    space, sync_views, scenarios = WORKLOADS[4]
    results = KernelTwinsRunner(space, sync_views=sync_views).run_all(scenarios)
    assert sum(not r.live for r in results) > 0
    assert all(r.live for r in KernelTwinsRunner(space, sync_views=2).run_all(scenarios))


def test_suspect_runs_are_rerun_by_execute_whose_verdict_is_reported():
    space = TwinsSpace(4, 2, 2)  # two twins beyond f = 1: safety breaks
    scenarios = list(space.sample(5, 150, seed=5))
    runner = KernelTwinsRunner(space)
    results = runner.run_all(scenarios)
    expected = [execute(space, s) for s in scenarios]
    assert [r.to_json() for r in results] == [r.to_json() for r in expected]
    unsafe = sum(r.safety is not None for r in expected)
    assert unsafe > 0 and runner.rerun == unsafe and runner.unexpected == 0


def test_a_batch_comes_back_in_its_own_order():
    scenarios = tuple(SPACE.sample(8, 30, seed=2))
    batch = TwinsBatch(SPACE, "hotstuff", 10, scenarios)
    assert [r.scenario for r in run_kernel_batch(batch)] == list(scenarios)
    assert [r.to_json() for r in run_kernel_batch(batch)] == [execute(SPACE, s).to_json() for s in scenarios]


@pytest.mark.parametrize("rules", ["commit-two-chain", "quorum-2f", "two-chain", "reputation"])
def test_other_rules_are_refused_with_the_reason(rules):
    assert "hotstuff rules only" in unsupported(SPACE, rules)
    with pytest.raises(ValueError, match="does not cover"):
        KernelTwinsRunner(SPACE, rules)


def test_the_hotstuff_rules_are_covered():
    assert unsupported(SPACE) is None


def test_spot_checks_run_execute_beside_the_kernel_and_a_disagreement_is_an_error(monkeypatch):
    import adversaries.twins_kernel as kernel

    scenarios = list(SPACE.sample(8, 12, seed=3))
    runner = KernelTwinsRunner(SPACE, spot_check_every=5)
    checked = []
    real = kernel.execute
    monkeypatch.setattr(kernel, "execute", lambda *args: checked.append(args[1]) or real(*args))
    runner.run_all(scenarios)
    assert checked == [scenarios[0], scenarios[5], scenarios[10]]  # the first run, then one in five
    checked.clear()
    KernelTwinsRunner(SPACE, spot_check_every=1).run_all(scenarios[:3])
    assert checked == scenarios[:3]

    def disagreeing(space, scenario, rules, sync_views):
        result = real(space, scenario, rules, sync_views)
        result.steps += 1
        return result

    monkeypatch.setattr(kernel, "execute", disagreeing)
    with pytest.raises(kernel.KernelDisagrees, match="disagrees with the spec on scenario"):
        KernelTwinsRunner(SPACE).run_all(scenarios)


def test_the_kernel_is_pinned_to_the_spec_it_transcribes():
    """A change to the transcribed modules must be carried into the kernel; then renew the pin."""
    import adversaries.twins_kernel as kernel

    assert kernel.spec_digest() == kernel.TRANSCRIBED_FROM, (
        "the spec the Twins kernel transcribes has changed: carry the change into adversaries/twins_kernel.py, "
        f"check that this file's equality tests pass, then set TRANSCRIBED_FROM = {kernel.spec_digest()!r}")


def test_a_changed_spec_turns_the_kernel_away(monkeypatch, tmp_path):
    """A fix, a new rule or a mutation run's mutant on disk: the kernel no longer stands for the spec."""
    import importlib.util
    from pathlib import Path

    import adversaries.twins_kernel as kernel

    replica = Path(importlib.util.find_spec("hotstuff_spec.replica").origin).read_text()
    commented = tmp_path / "replica_commented.py"
    commented.write_text(replica.replace("\ndef step(", "\n# a comment moves nothing\ndef step(", 1))
    changed = tmp_path / "replica_changed.py"
    changed.write_text(replica.replace("block.view >= state.view", "block.view > state.view", 1))
    assert changed.read_text() != replica

    real_find_spec = importlib.util.find_spec

    def digest_with(path):
        class Spec:
            origin = str(path)
        monkeypatch.setattr(importlib.util, "find_spec",
                            lambda name: Spec if name == "hotstuff_spec.replica" else real_find_spec(name))
        kernel.spec_digest.cache_clear()
        try:
            return kernel.spec_digest()
        finally:
            monkeypatch.setattr(importlib.util, "find_spec", real_find_spec)
            kernel.spec_digest.cache_clear()

    assert digest_with(commented) == kernel.TRANSCRIBED_FROM
    assert digest_with(changed) != kernel.TRANSCRIBED_FROM
    monkeypatch.setattr(kernel, "spec_digest", lambda: "another")
    assert "the spec changed since the kernel was transcribed" in unsupported(SPACE)
    with pytest.raises(ValueError, match="does not cover"):
        KernelTwinsRunner(SPACE)
