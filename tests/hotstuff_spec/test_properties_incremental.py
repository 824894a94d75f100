"""Every incremental judge of the safety properties agrees with their full check, step by step.

Judged: each property's own incremental check (alone in a Judge), the Judge of all of SAFETY (what
fuzz, Twins and the swarm run), and the model checker's verdicts remembered per part read (object
and packed models), against `violations()` after every step, on seeded random walks over the
unmutated rules and mutants, and on every schedule in corpus/.
"""

from __future__ import annotations

import random
from pathlib import Path

import pytest

import model_check.hotstuff  # noqa: F401  (registers the `gst` network adversary corpus/model_check names)
from adversaries.fastcheck import Judge
from adversaries.scenario import Scenario, Schedule, jsonable, replay
from hotstuff_spec.properties import SAFETY, violations
from hotstuff_spec.system import event_key
from model_check.hotstuff import Bounds, HotStuffModel
from model_check.packed import PackedHotStuffModel

ROOT = Path(__file__).resolve().parents[2]
CORPUS = sorted((ROOT / "corpus").rglob("*.json"))
ANYTHING_GOES = {"lossy": True, "timeouts": "always"}


class Referee:
    """Runs every incremental judge beside `violations()` along one run of `scenario`'s model."""

    def __init__(self, scenario):
        self.scenario = scenario
        self.model = scenario.model()
        self.alone = {prop.name: Judge(self.model, (prop,)) for prop in SAFETY}  # until its property fails
        self.all = Judge(self.model, SAFETY)
        self.objects = HotStuffModel(scenario, Bounds(max_view=99), SAFETY)
        self.packed = PackedHotStuffModel(scenario, Bounds(max_view=99), SAFETY) if not scenario.network.get("ordered") else None
        self.first: tuple[str, str] | None = None  # the run's first violation (name, reason)
        self.steps = 0
        self._remembered(None, self.model.initial_state())

    def step(self, before, event):
        after, outcome = self.model.apply(before, event)
        self.steps += 1
        for name, judge in list(self.alone.items()):
            found = violations(self.model, after, before, [p for p in SAFETY if p.name == name])
            assert judge.step(before, after, outcome) == (found and (name, found[0][1]) or None), (name, self.steps)
            if found:
                del self.alone[name]  # a judge is held to its contract only while its property held
        if self.first is None:
            found = violations(self.model, after, before, SAFETY)
            expected = (found[0][0].name, found[0][1]) if found else None
            assert self.all.step(before, after, outcome) == expected, self.steps
            self.first = expected
        self._remembered(before, after)
        return after

    def _remembered(self, before, after):
        """The model checker's remembered verdicts (object and packed states) against the full check."""
        full = {p.name: p for p in SAFETY}
        pairs = [(self.objects, lambda s: s)] + ([] if self.packed is None else [(self.packed, self.packed.pack)])
        for model, encode in pairs:
            for prop in model.properties():
                spec = full[prop.name]
                if prop.over == "state":
                    assert prop.condition(encode(after)) == (spec.check(self.model, after) is None), prop.name
                elif before is not None:
                    expected = spec.check(self.model, before, after) is None
                    assert prop.condition(encode(before), encode(after)) == expected, prop.name


def walk(scenario, seed: int, steps: int) -> Referee:
    referee = Referee(scenario)
    rng = random.Random(f"incremental:{seed}")
    state = referee.model.initial_state()
    for _ in range(steps):
        events = referee.model.enabled_events(state)
        if not events:
            break
        state = referee.step(state, events[rng.randrange(len(events))])
    return referee


EQUIVOCATING = "equivocating-leader"
# (rules, Byzantine nodes, twins, network, a violation some walk must reach: the judges are tested
# on failing runs too; None: the unmutated rules, on which no walk may find one)
WALKS = [
    ("hotstuff", {}, (), ANYTHING_GOES, None),
    ("hotstuff", {0: (EQUIVOCATING, {"split": [1]})}, (), {"timeouts": "always"}, None),
    ("hotstuff", {}, (0,), {}, None),
    ("no-lock-check", {3: EQUIVOCATING}, (), {}, "Agreement"),
    ("commit-two-chain", {2: EQUIVOCATING}, (), {"timeouts": "never"}, "CommitMonotone"),
    ("quorum-2f", {}, (), ANYTHING_GOES, "QuorumIntegrity"),
    ("vote-twice", {}, (0,), {}, "VoteOncePerView"),
    ("twin-votes-per-node", {}, (0,), {"timeouts": "always"}, "QuorumIntegrity"),
    ("commit-no-consecutive-check", {}, (1,), ANYTHING_GOES, None),
]


@pytest.mark.parametrize("rules, byzantine, twins, network, reached", WALKS, ids=[f"{w[0]}-{i}" for i, w in enumerate(WALKS)])
def test_incremental_judges_agree_with_the_full_check_on_random_walks(rules, byzantine, twins, network, reached):
    scenario = Scenario.make(4, rules=rules, byzantine=byzantine, twins=twins, network=network, workload=("a", "b", "c"))
    found = {referee.first[0] for seed in range(8) if (referee := walk(scenario, seed, 400)).first is not None}
    if rules == "hotstuff":
        assert found == set()
    elif reached is not None:
        assert reached in found


@pytest.mark.parametrize("path", CORPUS, ids=[p.relative_to(ROOT / "corpus").as_posix() for p in CORPUS])
def test_incremental_judges_agree_with_the_full_check_on_every_corpus_schedule(path):
    schedule = Schedule.load(path)
    referee = Referee(schedule.scenario)
    state = referee.model.initial_state()
    for wanted in schedule.events:
        event = next(e for e in referee.model.enabled_events(state) if jsonable(event_key(e)) == wanted)
        state = referee.step(state, event)
        if referee.first is not None:
            break
    official = replay(schedule, SAFETY).trace.violation
    assert (referee.first and referee.first[0]) == (official and official[0].name)
