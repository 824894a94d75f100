"""Why liveness entries take GST at step 0: pre-GST timeouts shorten the window before an absolute horizon."""

from adversaries.scenario import Scenario
from model_check.checking import check_hotstuff
from model_check.hotstuff import Bounds, liveness_scenario

ASYNCHRONOUS = Scenario.make(byzantine={3: "silent"}, network={"lossy": True, "timeouts": "always"})


def _check(horizon: int, gst: int):
    return check_hotstuff(liveness_scenario(ASYNCHRONOUS, horizon, gst), Bounds(max_view=horizon + 1), liveness=True)


def test_spec_is_live_at_horizon_8_when_synchronous_from_the_start():
    report = _check(8, 0)
    assert report.ok and report.result.distinct_states == 816


def test_three_pre_gst_steps_make_horizon_8_too_short_for_the_spec():
    report = _check(8, 3)
    assert not report.ok and report.result.distinct_states == 36_787
    trace = report.violation.trace
    assert len(trace) == 60 and "quiet end at the view horizon v8" in report.violation.reason
    assert max(node.view for node in trace.states[3].nodes if node is not None) == 3  # a timeout raced ahead before GST


def test_two_more_views_after_the_same_asynchrony_suffice():
    report = _check(10, 3)
    assert report.ok and report.result.distinct_states == 46_447
