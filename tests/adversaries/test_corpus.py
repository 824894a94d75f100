"""Every counterexample kept in corpus/fuzz and corpus/twins still shows its recorded violation."""

from __future__ import annotations

import hotswarm_corpus
import pytest

from adversaries.fuzz import shows_violation
from adversaries.mutants import MUTANTS
from adversaries.scenario import Schedule

ROOT = hotswarm_corpus.root()
FILES = sorted((ROOT / "fuzz").glob("*.json")) + sorted((ROOT / "twins").glob("*.json"))


def test_corpus_is_not_empty():
    assert len(FILES) >= 5


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_corpus_file_still_shows_its_violation(path):
    schedule = Schedule.load(path)
    ok, detail = shows_violation(schedule)
    assert ok, detail
    rules = schedule.scenario.rules
    if rules in MUTANTS:
        assert schedule.expect["property"] in (MUTANTS[rules].breaks, "Agreement", "QuorumIntegrity", "VoteOncePerView",
                                               "UniqueQCPerView", "CommitMonotone", "LockMonotone", "Validity",
                                               "EveryHonestCommits")
