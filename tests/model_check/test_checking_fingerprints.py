"""check_hotstuff in fingerprint mode is exact mode's search: counts, verdicts, replayable counterexamples."""

import pytest

from adversaries.scenario import Scenario, Schedule
from model_check.checking import CheckOptionsError, check_hotstuff
from model_check.corpus import CORPUS
from model_check.hotstuff import Bounds
from model_check.replaying import replay_schedule

SAFETY_ENTRIES = sorted(name for name, entry in CORPUS.items() if entry.in_ci and not entry.liveness)
SPEC_CASES = {  # (scenario, bounds, por), pinned in exact mode elsewhere (README, tests/model_check/test_por.py)
    "silent-v3-por": (Scenario.make(4, byzantine={3: "silent"}), Bounds(max_view=3), True),
    "equivocating-v2-por": (Scenario.make(4, byzantine={3: "equivocating-leader"}), Bounds(max_view=2), True),
    "twins-schedule-v3-por": (CORPUS["commit-no-consecutive-check"].scenario, Bounds(max_view=3), True),
    "twin-v1": (Scenario.make(4, twins=(3,)), Bounds(max_view=1), False),
}


def counts(report) -> tuple:
    result = report.result
    return (report.verdict, result.distinct_states, result.transitions, result.boundary_states, result.max_depth,
            result.complete, result.stopped, dict(result.pruned), {k: None if t is None else len(t) for k, t in result.witnesses.items()})


@pytest.mark.parametrize("name", sorted(SPEC_CASES))
def test_the_spec_is_explored_alike_in_both_modes(name):
    scenario, bounds, por = SPEC_CASES[name]
    exact, hashed = (check_hotstuff(scenario, bounds, por=por, fingerprint=mode) for mode in ("exact", "64"))
    assert counts(hashed) == counts(exact)
    assert exact.result.collision_probability is None and hashed.result.collision_probability["optimistic"] < 1e-6
    assert hashed.to_json()["fingerprint"] == "64"


@pytest.mark.parametrize("name", SAFETY_ENTRIES)
def test_a_mutant_counterexample_is_rebuilt_and_replays_in_fingerprint_mode(name, tmp_path):
    """The trace is rebuilt from parent numbers and re-executed actions, and is exact mode's trace."""
    entry = CORPUS[name]
    exact, hashed = entry.check(), entry.check(fingerprint="64")
    assert counts(hashed) == counts(exact)
    assert hashed.violation.property.name == entry.caught_by and len(hashed.violation.trace) == entry.trace_length
    assert hashed.violation.trace.actions == exact.violation.trace.actions
    assert hashed.violation.trace.states == exact.violation.trace.states
    verdict = replay_schedule(Schedule.load(hashed.schedule.save(tmp_path / f"{name}.json")))
    assert verdict.property == entry.caught_by and verdict.matches_expectation


def test_fingerprint_mode_checks_safety_only():
    with pytest.raises(CheckOptionsError, match="fingerprint mode"):
        check_hotstuff(Scenario.make(4, byzantine={3: "silent"}), Bounds(max_view=2), liveness=True, fingerprint="64")


def test_the_queue_spilled_to_disk_changes_nothing(tmp_path, monkeypatch):
    from model_check import frontier

    monkeypatch.setattr(frontier, "SPILL_CHUNK", 256)  # files of 256 states: this small search spills too
    scenario, bounds, por = SPEC_CASES["twins-schedule-v3-por"]
    in_memory = check_hotstuff(scenario, bounds, por=por, fingerprint="64")
    spilled = check_hotstuff(scenario, bounds, por=por, fingerprint="64", spill_mb=0, spill_dir=str(tmp_path))
    assert spilled.result.spilled_states > 0 and counts(spilled) == counts(in_memory)
    assert not list(tmp_path.iterdir())  # the spill folder is removed
