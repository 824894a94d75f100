"""The swarm's consensus engine is hotstuff_spec's model and step, unchanged, with live monitors."""

import hotstuff_spec
import hotstuff_spec.system
from adversaries.scenario import Schedule, replay
from hotstuff_spec.properties import Property
from hotstuff_spec.replica import ReplicaState
from swarm.consensus import ConsensusEngine, swarm_scenario, wire_bytes
from swarm.trial import Trial, TrialSpec, run_trial


def test_the_engine_is_the_spec_model_and_its_step(monkeypatch):
    calls = {"step": 0, "apply": 0}
    real_step, real_apply = hotstuff_spec.system.step, hotstuff_spec.SystemModel.apply

    def counting_step(*args):
        calls["step"] += 1
        return real_step(*args)

    def counting_apply(self, *args):
        calls["apply"] += 1
        return real_apply(self, *args)

    monkeypatch.setattr(hotstuff_spec.system, "step", counting_step)  # what HonestReplica.receive calls
    monkeypatch.setattr(hotstuff_spec.SystemModel, "apply", counting_apply)
    spec = TrialSpec(situation="B", width=8, height=8, world_seed=1, agent_seed=1)
    trial = Trial(spec, spec.world())
    engine = trial.engine
    assert type(engine.model) is hotstuff_spec.SystemModel
    assert engine.model.rules is hotstuff_spec.HOTSTUFF
    honest = [b for b in engine.model.behaviours if b.honest]
    assert len(honest) == 3 and all(type(b) is hotstuff_spec.HonestReplica for b in honest)
    result = trial.run()
    assert result.success and calls["apply"] == result.consensus_steps > 0 and calls["step"] > result.consensus_steps


def test_commands_commit_in_submission_order_on_every_replica():
    engine = ConsensusEngine(swarm_scenario(4, 1, {}))
    submitted = []
    for round_ in range(1, 9):
        for agent in range(4):
            command = f"{round_}|{agent}|0,0|0|0|"
            submitted.append(command)
            engine.submit(command)
        engine.run_round([0, 0, 0, 0])
    logs = [engine.new_commands(node) for node in range(4)]
    assert logs[0] == submitted[: len(logs[0])] and len(logs[0]) >= 16
    assert all(log == logs[0][: len(log)] for log in logs)
    assert engine.violation is None
    assert all(isinstance(s, ReplicaState) for s in engine.state.nodes)


def test_a_partitioned_round_delivers_nothing_across_components():
    engine = ConsensusEngine(swarm_scenario(4, 1, {}))
    engine.submit("1|0|0,0|0|0|")
    before = engine.steps
    engine.run_round([0, 0, 2, 3])  # nodes 2 and 3 are out of range: no quorum of 3 this round
    views = [s.view for s in engine.state.nodes]
    assert engine.steps > before and engine.violation is None
    assert all(e.src == e.dst or {e.src, e.dst} & {2, 3} for e in engine.state.in_flight)
    assert views == [2, 2, 2, 2]  # every timer fired once; nothing more could happen


def test_a_mutant_is_caught_live_and_its_schedule_replays(tmp_path):
    spec = TrialSpec(situation="B", width=8, height=8, world_seed=0, agent_seed=0, rules="quorum-2f",
                     strategy="equivocating-leader", schedule_dir=str(tmp_path))
    result = run_trial(spec)
    assert (result.violation, result.success, result.rounds) == ("QuorumIntegrity", False, 1)
    schedule = Schedule.load(tmp_path / result.schedule)
    assert schedule.expect == {"property": "QuorumIntegrity", "step": 8}  # 1-based since issue 16
    assert replay(schedule).violated == "QuorumIntegrity"


def nothing_is_ever_committed(model, state):
    """A deliberately false invariant: the monitors must stop the trial at the first commit."""
    committed = [node for node in model.honest_nodes if state.nodes[node].committed]
    return f"nodes {committed} committed" if committed else None


def test_any_violated_monitor_stops_the_trial_with_a_replayable_schedule(tmp_path):
    witness = Property("NothingCommitted", "always", nothing_is_ever_committed, "false on purpose")
    spec = TrialSpec(situation="A", width=8, height=8, world_seed=2, agent_seed=2, schedule_dir=str(tmp_path))
    result = Trial(spec, spec.world(), live_properties=(witness,)).run()
    assert result.violation == "NothingCommitted" and not result.success
    assert result.rounds == 3  # the three-chain: the first block commits in round 3
    assert replay(Schedule.load(tmp_path / result.schedule), properties=(witness,)).violated == "NothingCommitted"


def test_wire_sizes_count_payload_and_signatures():
    engine = ConsensusEngine(swarm_scenario(4, 1, {}))
    proposal = next(iter(engine.state.in_flight)).message
    assert wire_bytes(proposal) == 8 + 32 + 4 + 0 + (8 + 32) + 64
    assert engine.messages == [3, 0, 0, 0] and engine.bytes == [3 * 148, 0, 0, 0]


def test_the_remembered_delivery_order_is_lowest_view_first(monkeypatch):
    """DeliveryOrder only remembers each envelope's key: at every step of whole trials (a Byzantine
    leader's timeouts, a partitioned radio) it picks what the spec's policy picks."""
    from hotstuff_spec import Deliver
    from hotstuff_spec.runner import lowest_view_first
    from swarm.consensus import DeliveryOrder

    picks = {"checked": 0}
    remembered = DeliveryOrder.first

    def compared(self, state, component, connected=False):
        chosen = remembered(self, state, component, connected)
        plain = [Deliver(e) for e in state.in_flight if component[e.src] == component[e.dst]]
        assert chosen == (lowest_view_first(self.model, state, plain).envelope if plain else None)
        picks["checked"] += 1
        return chosen

    monkeypatch.setattr(DeliveryOrder, "first", compared)
    monkeypatch.setattr(DeliveryOrder, "LIMIT", 64)  # the memo starts afresh many times, too
    byzantine = run_trial(TrialSpec(situation="B", width=10, height=10, world_seed=3, agent_seed=3))
    partitioned = run_trial(TrialSpec(situation="A", width=10, height=10, world_seed=4, agent_seed=4, radio_range=3.0))
    assert byzantine.violation is None and partitioned.violation is None and partitioned.disconnected_rounds > 0
    assert picks["checked"] > 500
