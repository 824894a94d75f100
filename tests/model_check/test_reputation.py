"""The `reputation` variant through the harness: exhaustive safety at the audit's quick bounds, Twins, a fuzz campaign."""

from dataclasses import replace

import pytest

from adversaries import fuzz, twins
from adversaries.mutants import resolve_rules
from adversaries.scenario import Scenario
from hotstuff_spec.properties import SAFETY, WITNESSES
from hotstuff_spec.variants import REPUTATION
from model_check.audit import PROFILES
from model_check.checking import check_hotstuff
from model_check.hotstuff import Bounds, liveness_scenario

QUICK = {entry.label: entry for entry in PROFILES["quick"].exhaustive}

# distinct states of each quick-profile exhaustive check under `reputation` (hotswarm audit --rules
# reputation --profile quick); the two slow ones run with -m slow. More than hotstuff's where views
# change after the first few: there both the schedule's leader (on NEW-VIEWs) and the replica the
# chain elects (on the QC of the view before) may propose.
PINNED = {
    "honest n=4 v<=1": 222,
    "silent replica n=4 v<=2": 11050,
    "equivocating leader n=4 v<=1": 666,
    "liveness, crashed leader n=4 horizon 8": 8159,
}
SLOW = {"liveness, crashed leader n=4 horizon 10": 32735, "synchronous honest n=4 v<=4 (por)": 59371}


def test_reputation_is_registered_under_its_name():
    assert resolve_rules("reputation") is REPUTATION


@pytest.mark.parametrize("label", list(PINNED) + [pytest.param(label, marks=pytest.mark.slow) for label in SLOW])
def test_exhaustive_check_at_the_quick_bounds_passes(label):
    entry = QUICK[label]
    scenario = replace(Scenario.make(4, **entry.scenario), rules="reputation")
    if entry.horizon:
        scenario = liveness_scenario(scenario, entry.horizon)
    report = check_hotstuff(scenario, Bounds(max_view=entry.max_view), liveness=bool(entry.horizon), por=entry.por,
                            properties=SAFETY + WITNESSES)
    assert report.verdict == "ok" and report.result.complete
    assert report.result.distinct_states == (PINNED | SLOW)[label]


def test_twins_at_two_views_finds_no_violation():
    space = twins.TwinsSpace(n=4, twins=1, partitions=2)
    verdicts = {"safe and live": 0, "safe, not live": 0}
    for scenario in space.sample(2, 24, 0):
        result = twins.execute(space, scenario, "reputation", 10)
        assert result.safety is None, result.reason
        verdicts["safe and live" if result.live else "safe, not live"] += 1
    assert verdicts == {"safe and live": 24, "safe, not live": 0}


def test_fuzz_campaign_finds_no_violation():
    report = fuzz.campaign(["walk", "byzzfuzz"], "reputation", 0, runs=60)
    assert report.violation is None
    assert (report.runs, report.steps, report.undecided) == (60, 5761, 0)


def test_rotation_campaign_finds_no_stall_where_round_robin_commits():
    """The Byzantine replica stays in the rotation and hides what it can; a violation would be a run
    where no honest replica commits under reputation while hotstuff does. Under the first election,
    a per-replica map of leaders elected from observed QCs, run 5 was one (the leader elected for
    view 4 discarded the votes that reached it before the proposal telling it so), and seed 1 run
    166 and 219 split the map; the collector of a block's votes is now read off that block."""
    report = fuzz.campaign(["rotation"], "reputation", 0, runs=200)
    assert report.violation is None
    assert (report.runs, report.steps, report.undecided) == (200, 8157, 0)
