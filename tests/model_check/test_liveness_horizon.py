"""Why liveness entries take GST at step 0: pre-GST timeouts shorten the window before an absolute horizon.

With GST after 3 steps the GST adversary remembers the highest honest view at GST (the premise
window is sought from there), so runs that differ only in it are distinct states: 36,787 -> 44,909
states at horizon 8 and 46,447 -> 57,329 at horizon 10 (the spec's runs themselves are unchanged)."""

from adversaries.scenario import Scenario
from model_check.checking import check_hotstuff
from model_check.hotstuff import Bounds, liveness_scenario

ASYNCHRONOUS = Scenario.make(byzantine={3: "silent"}, network={"lossy": True, "timeouts": "always"})


def _check(horizon: int, gst: int):
    return check_hotstuff(liveness_scenario(ASYNCHRONOUS, horizon, gst), Bounds(max_view=horizon + 1), liveness=True)


def test_spec_is_live_at_horizon_8_when_synchronous_from_the_start():
    report = _check(8, 0)
    assert report.verdict == "ok" and report.result.distinct_states == 816


def test_three_pre_gst_steps_leave_horizon_8_no_premise_window_so_no_verdict():
    report = _check(8, 3)
    assert report.verdict == "inconclusive" and report.result.distinct_states == 44_909
    # from the view after GST on, the first 3 honest-led views start at 5 (4 is the silent replica's), due in 9
    assert "starts at view 5 and its commit is due in view 9; raise --views to 9" in report.inconclusive


def test_two_more_views_after_the_same_asynchrony_suffice():
    report = _check(10, 3)
    assert report.verdict == "ok" and report.result.distinct_states == 57_329
