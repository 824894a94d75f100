"""QGroundControl .plan files: written per vehicle, valid against the documented structure, waypoints where the cells are."""

import copy
import json
import math

import pytest

from swarm.mavlink.geo import EARTH_RADIUS_M
from swarm.mavlink.plans import Home, local_to_global, path_cells, plan_problems, vehicle_plan, write_plans


@pytest.fixture()
def plans(tmp_path, flight):
    paths = write_plans(tmp_path / "plans", flight, "trial-007")
    return {path.rsplit("-", 1)[-1]: json.loads(open(path).read()) for path in paths}


def test_one_valid_plan_per_vehicle(plans, flight):
    assert sorted(plans) == [f"vehicle{track.index + 1}.plan" for track in flight.tracks]
    for plan in plans.values():
        assert plan_problems(plan) == []
        assert plan["fileType"] == "Plan" and plan["version"] == 1 and plan["groundStation"] == "QGroundControl"
        mission = plan["mission"]
        assert (mission["version"], mission["firmwareType"], mission["vehicleType"]) == (2, 12, 2)
        assert mission["plannedHomePosition"] == [47.397742, 8.545594, 488.0]  # PX4 SITL's default home
        assert plan["geoFence"]["version"] == 2 and plan["rallyPoints"]["version"] == 2


def test_items_take_off_sweep_and_land_in_a_global_relative_frame(plans, flight):
    for track in flight.tracks:
        items = plans[f"vehicle{track.index + 1}.plan"]["mission"]["items"]
        commands = [item["command"] for item in items]
        assert commands == [22] + [16] * (len(path_cells(track)) - 1) + [21]  # TAKEOFF, WAYPOINT..., LAND
        assert [item["doJumpId"] for item in items] == list(range(1, len(items) + 1))
        assert all(item["frame"] == 3 and item["type"] == "SimpleItem" and item["autoContinue"] for item in items)
        assert all(item["params"][6] == 10.0 for item in items[:-1]) and items[-1]["params"][6] == 0


def test_waypoints_are_the_cells_around_home(plans, flight):
    home = Home()
    track = flight.tracks[0]
    items = plans["vehicle1.plan"]["mission"]["items"]
    for item, cell in zip(items, path_cells(track)):
        north = (cell[0] - flight.start_cell[0]) * flight.cell_size_m
        east = (cell[1] - flight.start_cell[1]) * flight.cell_size_m
        latitude, longitude = item["params"][4], item["params"][5]
        assert math.radians(latitude - home.latitude) * EARTH_RADIUS_M == pytest.approx(north, abs=0.01)
        assert math.radians(longitude - home.longitude) * EARTH_RADIUS_M * math.cos(math.radians(home.latitude)) == pytest.approx(
            east, abs=0.01)


def test_home_is_configurable_and_one_metre_north_is_about_nine_microdegrees():
    home = Home(-33.9, 151.2, 30.0)
    latitude, longitude = local_to_global(1.0, 0.0, home)
    assert latitude - home.latitude == pytest.approx(8.983e-6, rel=1e-3) and longitude == home.longitude


def test_plans_contain_no_nan_and_repeats_collapse(flight):
    plan = vehicle_plan(flight.tracks[0], flight)
    json.dumps(plan, allow_nan=False)
    assert len(path_cells(flight.tracks[0])) == len(flight.tracks[0].cells) - 1  # it waits one round on (4, 4)


@pytest.mark.parametrize("breakage, complaint", [
    (lambda p: p.pop("fileType"), "missing 'fileType'"),
    (lambda p: p.update(version=2), "plan.version"),
    (lambda p: p["mission"].pop("plannedHomePosition"), "plannedHomePosition"),
    (lambda p: p["mission"].update(items=[]), "non-empty list"),
    (lambda p: p["mission"]["items"][1].update(frame=1), "global frames only"),
    (lambda p: p["mission"]["items"][1]["params"].__setitem__(4, 123.0), "out of range"),
    (lambda p: p["mission"]["items"][1]["params"].pop(), "7 numbers"),
    (lambda p: p["mission"]["items"][1].update(doJumpId=1), "not unique"),
    (lambda p: p["mission"]["items"][0].update(type="Waypoint"), '"SimpleItem"'),
    (lambda p: p["mission"].update(cruiseSpeed=float("nan")), "cruiseSpeed"),
    (lambda p: p.update(rallyPoints=[]), "rallyPoints"),
])
def test_validator_names_what_is_wrong(flight, breakage, complaint):
    plan = copy.deepcopy(vehicle_plan(flight.tracks[0], flight))
    breakage(plan)
    problems = plan_problems(plan)
    assert problems and any(complaint in problem for problem in problems), problems


def test_validator_accepts_the_documented_example():
    # the example mission of QGroundControl's "Plan File Format" page (dev guide), reduced to its required parts
    documented = {
        "fileType": "Plan", "geoFence": {"circles": [], "polygons": [], "version": 2}, "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": 15, "firmwareType": 12, "globalPlanAltitudeMode": 1, "hoverSpeed": 5,
            "items": [{"AMSLAltAboveTerrain": None, "Altitude": 50, "AltitudeMode": 0, "autoContinue": True, "command": 22,
                       "doJumpId": 1, "frame": 3, "params": [15, 0, 0, None, 47.3985099, 8.5451002, 50], "type": "SimpleItem"}],
            "plannedHomePosition": [47.3977419, 8.545594, 487.989], "vehicleType": 2, "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2}, "version": 1,
    }
    assert plan_problems(documented) == []
    assert plan_problems([]) != [] and plan_problems({}) != []
