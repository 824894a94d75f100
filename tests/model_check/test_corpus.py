"""The mutant corpus in the CI profile: each entry is caught as recorded, replays, and the spec passes."""

import pytest

from adversaries.mutants import MUTANTS
from adversaries.scenario import Schedule
from model_check.corpus import CORPUS, NOT_CAUGHT
from model_check.replaying import replay_schedule

CI_ENTRIES = sorted(name for name, entry in CORPUS.items() if entry.in_ci and entry.caught_by is not None)
SLOW_ENTRIES = sorted(name for name, entry in CORPUS.items() if not entry.in_ci and entry.caught_by is not None)


def test_ci_entries_have_the_spec_checked_on_the_same_bounds():
    assert all(CORPUS[name].spec_exhausted for name in CI_ENTRIES)


def test_every_mutant_is_either_caught_or_explained():
    assert set(CORPUS) | set(NOT_CAUGHT) == set(MUTANTS) and not set(CORPUS) & set(NOT_CAUGHT)


@pytest.mark.parametrize("name", CI_ENTRIES + [pytest.param(n, marks=pytest.mark.slow) for n in SLOW_ENTRIES])
def test_mutant_is_caught_with_a_replayable_shortest_counterexample(name, tmp_path):
    entry = CORPUS[name]
    report = entry.check()
    assert not report.ok
    assert report.violation.property.name == entry.caught_by
    assert len(report.violation.trace) == entry.trace_length
    path = report.schedule.save(tmp_path / f"{name}.json")
    verdict = replay_schedule(Schedule.load(path))
    assert verdict.property == entry.caught_by and verdict.matches_expectation


@pytest.mark.parametrize("name", CI_ENTRIES + [pytest.param(n, marks=pytest.mark.slow) for n in SLOW_ENTRIES
                                                if CORPUS[n].spec_exhausted])
def test_unmutated_spec_passes_the_same_bounds(name):
    report = CORPUS[name].check(rules=CORPUS[name].base)  # the protocol the mutant changes
    assert report.verdict == "ok" and report.result.complete
