"""Shrinking to near-minimal: scenario simplification, liveness prefixes, and the breadth-first search."""

from __future__ import annotations

from dataclasses import replace

from adversaries import fuzz, shrinking
from adversaries.fuzz import LIVENESS, execute_plan, run_one, schedule_of, shows_violation, shrink
from adversaries.fuzz import _live as live_at
from adversaries.scenario import Scenario, Schedule
from adversaries.shrinking import Candidate, content_key, roles_of, shortest_schedule, simpler_scenarios, transplanted
from hotstuff_spec.safety_rules import Rules
from hotstuff_spec.system import event_key
from hotstuff_spec.types import extends
from hotswarm.cli import main
from hotswarm.exits import EXIT_VIOLATION

# The wall-clock budget only stops a shrink early; the pinned figures are the evaluation-bounded
# result, so a loaded machine must not stop it first.
UNHURRIED = 1000.0


def _search(plan, schedule, verdict, **budgets):
    model = plan.scenario.model()

    def judge(keys):
        result = execute_plan(plan, script=keys, model=model)
        return Candidate([event_key(e) for e in result.events], len(result.events)) if result.verdict == verdict else None

    found = shortest_schedule(model, schedule, verdict, judge, lambda state: live_at(model, state, plan.adversarial_views),
                              liveness=verdict == LIVENESS, **budgets).schedule
    return model, (None if found is None else execute_plan(plan, script=found.keys, model=model).events)


def _content_keys(model, events):
    state, keys = model.initial_state(), set()
    for event in events:
        keys.add(content_key(model, state, event))
        state, _ = model.apply(state, event)
    return keys


def test_search_over_a_raw_schedule_is_as_short_as_delta_debugging_and_uses_only_its_events():
    plan, result = run_one("walk", "twin-votes-per-node", 1, 2)
    delta_debugged = shrink(plan, result.events, result.verdict, budget_seconds=UNHURRIED, max_states=0, max_judgements=0)
    model, found = _search(plan, result.events, result.verdict)
    assert (len(result.events), len(delta_debugged.events), len(found)) == (16, 6, 6)
    assert _content_keys(model, found) <= _content_keys(model, result.events)
    assert shows_violation(schedule_of(plan, found, result.verdict, {"tool": "test"})) == \
        (True, "replay shows QuorumIntegrity at step 6, expected QuorumIntegrity at step 6")  # 1-based: its 6th, last event


def test_search_is_deterministic():
    plan, result = run_one("walk", "twin-votes-per-node", 1, 2)
    assert _search(plan, result.events, result.verdict)[1] == _search(plan, result.events, result.verdict)[1]


def test_search_returns_nothing_when_its_state_budget_is_spent_first():
    plan, result = run_one("walk", "twin-votes-per-node", 1, 2)
    assert _search(plan, result.events, result.verdict, max_states=5)[1] is None


def test_liveness_is_judged_by_the_synchronous_continuation():
    plan, result = run_one("walk", "no-timeout-view-change", 1, 0)
    assert result.verdict == LIVENESS
    small = shrink(plan, result.events, result.verdict, budget_seconds=UNHURRIED)
    assert len(small.events) <= len(result.events)
    assert shows_violation(schedule_of(small.plan, small.events, result.verdict, {"tool": "test"}))[0]


def test_a_timeout_is_its_node_and_view_and_a_delivery_its_message_and_channel():
    plan, result = run_one("walk", "quorum-2f", 1, 0)
    model = plan.scenario.model()
    state = model.initial_state()
    kinds = set()
    for event in result.events:
        key = content_key(model, state, event)
        kinds.add(key[0])
        if key[0] == "timeout":
            assert key == ("timeout", event.node, model.behaviours[event.node].timer_view(state.nodes[event.node]))
        state, _ = model.apply(state, event)
    assert {"timeout", "Deliver"} <= kinds


def test_simpler_scenarios_heal_faults_calm_byzantine_nodes_and_trim_the_workload():
    plan, _ = run_one("walk", "commit-two-chain", 1, 170)
    descriptions = [description for description, _ in simpler_scenarios(plan.scenario)]
    assert descriptions[0] == "no network adversary"
    assert {"node 2 honest", "node 2 silent", "node 2 default depth", "workload of 3"} <= set(descriptions)
    for _, scenario in simpler_scenarios(plan.scenario):
        scenario.model()  # every candidate builds


def test_the_shrunk_safety_counterexample_runs_on_the_simplified_scenario_and_is_bfs_short():
    plan, result = run_one("walk", "quorum-2f", 1, 0)
    small = shrink(plan, result.events, result.verdict, budget_seconds=UNHURRIED)
    # delta debugging on the beam's simplified scenario already reaches the BFS-shortest (before the beam: 12)
    assert (len(result.events), small.delta_debugged, len(small.events)) == (57, 4, 4)
    assert small.plan.scenario.adversary is None and "no network adversary" in small.simplified
    assert shows_violation(schedule_of(small.plan, small.events, result.verdict, {"tool": "test"}))[0]


def test_a_liveness_schedule_is_the_prefix_and_the_replay_regenerates_the_continuation():
    plan, result = run_one("walk", "no-timeout-view-change", 1, 0)
    small = shrink(plan, result.events, result.verdict, budget_seconds=UNHURRIED)
    # no prefix and no continuation: node 2 silent and two views dropped make it the leader of view 1,
    # and the mutant's timeouts change nothing, so the run is stuck at once (the model checker's 3
    # are those timeouts). The first-fit shrinker took the first simplification that did not grow
    # the schedule, "node 2 honest", and stopped at 7 (14 before the window shrank).
    assert (len(small.events), small.replayed) == (0, 0)
    assert "node 2 silent" in small.simplified and small.plan.scenario.leaders[0] == 2
    ok, how = shows_violation(schedule_of(small.plan, small.events, result.verdict, {"tool": "test"}))
    assert ok and how == "replay ends in EveryHonestCommits after 0 of 0 recorded events and 0 of the synchronous continuation"
    # the unmutated spec commits on the simplified plan: the verdict is the mutant's, not the scenario's
    assert execute_plan(fuzz._reference(small.plan), script=[]).verdict == "ok"


def test_the_liveness_window_shrinks_only_while_the_unmutated_spec_still_commits_in_it():
    plan, result = run_one("rotation", "lock-one-chain", 1, 19)
    small = shrink(plan, result.events, result.verdict, budget_seconds=UNHURRIED)
    keys = [event_key(e) for e in small.events]
    assert small.plan.sync_views < plan.sync_views and f"sync views {small.plan.sync_views}" in small.simplified
    assert small.replayed == len(execute_plan(small.plan, script=keys).events) < len(result.events)
    # a differential (rotation) verdict: the unmutated spec's own run on the plan commits in the window
    assert execute_plan(fuzz._reference(small.plan)).verdict == "ok"
    assert execute_plan(fuzz._reference(replace(small.plan, sync_views=small.plan.sync_views - 1))).verdict == LIVENESS


def test_a_view_dropped_shifts_the_leaders_partitions_timers_and_gst():
    scenario = Scenario.make(4, twins=(0,), leaders=(1, 0, 2), adversary={"name": "faulty", "params": {
        "partitions": [[0, 0, 1, 1, 1], None, [0, 1, 0, 1, 1]], "timers": [[0, 1], [2, 2], [3, 3]], "gst": 4}})
    earlier = dict(simpler_scenarios(scenario))["view 1 dropped"]
    assert earlier.leaders == (0, 2)
    assert earlier.adversary["params"] == {"partitions": [None, [0, 1, 0, 1, 1]], "timers": [[2, 1], [3, 2]], "gst": 3}
    assert "view 1 dropped" not in dict(simpler_scenarios(Scenario.make(4)))  # round-robin: nothing to drop


def test_a_schedule_carried_over_a_dropped_view_plays_the_same_roles_one_view_earlier():
    plan, result = run_one("walk", "vote-twice", 1, 27)
    small = shrink(plan, result.events, result.verdict, budget_seconds=UNHURRIED, simplify=False, max_states=0)
    earlier = dict(simpler_scenarios(plan.scenario))["view 1 dropped"]
    before, after = plan.scenario.model(), earlier.model()
    keys = transplanted(after, roles_of(before, small.events, shift=1))
    # view 1's six events are gone; every other event is replayed one view earlier
    assert len(small.events) == 19 and len(keys) == 19 - 6
    moved = execute_plan(replace(plan, scenario=earlier), script=keys, model=after)
    assert moved.verdict == "VoteOncePerView" and moved.scripted == len(keys)
    assert roles_of(after, moved.events) == roles_of(before, small.events, shift=1)


def test_a_twin_pair_can_become_one_equivocating_leader():
    scenario = Scenario.make(4, twins=(0,), leaders=(0, 0, 1))
    single = dict(simpler_scenarios(scenario))["twin of 0 as an equivocating leader"]
    assert [(node.identity, node.strategy) for node in single.nodes] == [
        (0, "equivocating-leader"), (1, "honest"), (2, "honest"), (3, "honest")]
    assert single.model().node_count == 4


def test_a_leader_schedule_is_cut_short_only_where_the_cut_changes_a_leader_the_schedule_reaches():
    scenario = Scenario.make(4, leaders=(0, 0, 0, 0, 1, 2, 3, 1))
    cuts = [(description, cut.leaders) for description, cut in shrinking.shorter_leader_schedules(scenario, 4)]
    # views 1-5 matter to a schedule that reaches view 4, the longest cut first
    assert cuts == [("leaders of views 1-4 only", (0, 0, 0, 0)), ("leaders of views 1-3 only", (0, 0, 0)),
                    ("leaders of views 1-2 only", (0, 0)), ("leaders of view 1 only", (0,)), ("round-robin leaders", ())]
    # round-robin already names the leaders of views 3 and 4: those cuts change nothing the schedule reaches
    cuts = [cut.leaders for _, cut in shrinking.shorter_leader_schedules(Scenario.make(4, leaders=(0, 0, 2, 3, 1)), 3)]
    assert cuts == [(0,), ()]


def test_only_a_twin_pair_become_one_byzantine_node_needs_a_look_ahead():
    twins = Scenario.make(4, twins=(0,), leaders=(0, 0, 1))
    single = dict(simpler_scenarios(twins))
    assert shrinking.replaces_twin_pair(twins, single["twin of 0 as an equivocating leader"])
    assert not shrinking.replaces_twin_pair(twins, single["no twin of 0"])
    assert not shrinking.replaces_twin_pair(twins, single["view 1 dropped"])


def test_a_twins_counterexample_shrinks_to_an_equivocating_leader_of_fewer_views():
    """commit-two-chain, fuzz twins run 58 (the benchmark's row): within the Twins family the
    shortest Agreement violation the shrinker found was 44 (43 accepting any safety property)."""
    plan, result = run_one("twins", "commit-two-chain", 1, 58)
    assert (result.verdict, len(result.events)) == ("Agreement", 126)
    small = shrink(plan, result.events, result.verdict, budget_seconds=UNHURRIED)
    assert (small.verdict, small.replayed) == ("Agreement", 34)  # 1.42x the corpus's BFS-shortest (24, CommitMonotone)
    assert {"twin of 0 as an equivocating leader", "leaders of views 1-3 only"} <= set(small.simplified)
    assert [(node.identity, node.strategy) for node in small.plan.scenario.nodes] == [
        (0, "equivocating-leader"), (1, "honest"), (2, "honest"), (3, "honest")]
    assert small.plan.scenario.leaders == (0, 0, 0)
    assert shows_violation(schedule_of(small.plan, small.events, small.verdict, {"tool": "test"})) == \
        (True, "replay shows Agreement at step 34, expected Agreement at step 34")


def test_a_lossy_network_without_an_adversary_can_become_reliable():
    lossy = Scenario.make(4, network={"lossy": True, "timeouts": "always"})
    assert dict(simpler_scenarios(lossy))["reliable network"].network == {"lossy": False, "timeouts": "always"}
    adversary = replace(lossy, adversary={"name": "faulty", "params": {"gst": 2}})
    assert "reliable network" not in dict(simpler_scenarios(adversary))  # the adversary decides the drops


def test_a_saved_shrunk_liveness_schedule_reproduces_under_hotswarm_replay(tmp_path, capsys):
    plan, result = run_one("walk", "never-update-qc-high", 1, 0)
    small = shrink(plan, result.events, result.verdict, budget_seconds=UNHURRIED)
    path = schedule_of(small.plan, small.events, result.verdict, {"tool": "test"}).save(tmp_path / "s.json")
    assert main(["replay", str(path)]) == EXIT_VIOLATION
    assert "EveryHonestCommits" in capsys.readouterr().out


def lock_loose_by_one_view(block, qc, locked):
    """A Rules rewrite not in the corpus: vote past the lock for a QC one view older than it."""
    return extends(block, locked) or qc.view >= locked.view - 1


LOOSE_LOCK = Rules(safe_node=lock_loose_by_one_view)


def test_the_shrinker_generalises_to_a_mutant_outside_the_corpus(tmp_path, capsys):
    """benchmarks/shrinking.py --rules tests.adversaries.test_shrinking:LOOSE_LOCK: walk run 284."""
    rules = "tests.adversaries.test_shrinking:LOOSE_LOCK"
    plan, result = run_one("walk", rules, 1, 284)
    assert (result.verdict, len(result.events)) == ("Agreement", 86)
    violation = {"campaign": "walk", "index": 284, "label": plan.label}
    path, small = fuzz.save_campaign_counterexample(violation, rules, 1, str(tmp_path / "s.json"), "test", shrink_budget=UNHURRIED)
    # the shortest evidence of a safety bug, whichever property it shows: a replica commits a
    # conflicting block over its own earlier commit before a second one commits it (kept to
    # Agreement, the beam saved 50; greedy simplification 58; the CLI's shrinker before issue 14, 61)
    assert (small.verdict, small.replayed, len(small.events)) == ("CommitMonotone", 38, 38)
    saved = Schedule.load(path)
    assert saved.expect["property"] == "CommitMonotone" and saved.origin["raw_property"] == "Agreement"
    assert main(["replay", str(path)]) == EXIT_VIOLATION
    assert "VIOLATED CommitMonotone at step 38" in capsys.readouterr().out
