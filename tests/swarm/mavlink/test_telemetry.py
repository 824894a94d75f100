"""Position and state telemetry in the .tlog: PX4's rates, coordinates that agree with LOCAL_POSITION_NED and the .plan."""

import json
import math

import pytest

from swarm.mavlink.geo import Home, local_to_global
from swarm.mavlink.plans import path_cells, write_plans
from swarm.mavlink.sinks import write_tlog
from swarm.mavlink.streams import PX4_NORMAL_RATES_HZ, StreamSettings, flight_packets

HOME = Home(-33.86, 151.21, 40.0)  # away from the default, southern and eastern hemispheres
VEHICLE = 1


@pytest.fixture(scope="module")
def flown(tmp_path_factory, helpers):
    """The shared flight at 2 m cells around HOME: its messages by source and its plans."""
    flight = helpers.make_flight(cell_size_m=2.0)
    settings = StreamSettings(home=HOME)
    directory = tmp_path_factory.mktemp("telemetry")
    write_tlog(directory / "flight.tlog", flight_packets(flight, settings), settings.epoch_us)
    write_plans(directory, flight, "flight", HOME, settings.altitude_m)
    messages = helpers.by_source(helpers.read_with_mavutil(str(directory / "flight.tlog")))
    return flight, settings, messages, directory


def _of(messages, system, kind):
    return [m for m in messages[(system, VEHICLE)] if m.get_type() == kind]


def test_each_message_streams_at_px4s_normal_link_rate(flown, helpers):
    flight, settings, messages, _ = flown
    for system, timeline in helpers.timelines(flight, settings).items():
        seconds = timeline.end_us / 1e6
        for kind, rate in PX4_NORMAL_RATES_HZ.items():
            count = len(_of(messages, system, kind))
            assert count == math.floor(seconds * rate + 1e-9) + 1, kind  # from boot to touchdown, both included


def test_global_position_is_the_local_position_around_home(flown):
    _, settings, messages, _ = flown
    for system in (1, 2, 3):
        local = {m.time_boot_ms: m for m in _of(messages, system, "LOCAL_POSITION_NED")}
        gps = {m.time_usec // 1000: m for m in _of(messages, system, "GPS_RAW_INT")}
        for position in _of(messages, system, "GLOBAL_POSITION_INT"):
            ned = local[position.time_boot_ms]
            latitude, longitude = local_to_global(ned.x, ned.y, HOME)
            assert (position.lat, position.lon) == (round(latitude * 1e7), round(longitude * 1e7))
            assert position.relative_alt == round(-ned.z * 1000) and position.alt == round((HOME.altitude_amsl_m - ned.z) * 1000)
            assert (position.vx, position.vy, position.vz) == (round(ned.vx * 100), round(ned.vy * 100), round(ned.vz * 100))
            fix = gps[position.time_boot_ms]
            assert (fix.fix_type, fix.lat, fix.lon, fix.alt) == (3, position.lat, position.lon, position.alt)
            assert fix.satellites_visible >= 6 and fix.vel == round(math.hypot(ned.vx, ned.vy) * 100)


def test_home_position_is_the_plans_home(flown):
    _, _, messages, directory = flown
    plan = json.loads((directory / "flight-vehicle1.plan").read_text())
    latitude, longitude, altitude = plan["mission"]["plannedHomePosition"]
    for system in (1, 2, 3):
        homes = _of(messages, system, "HOME_POSITION")
        assert {(h.latitude, h.longitude, h.altitude, h.x, h.y, h.z) for h in homes} == {
            (round(latitude * 1e7), round(longitude * 1e7), round(altitude * 1000), 0.0, 0.0, 0.0)}


def test_the_tlog_passes_over_every_plan_waypoint(flown, helpers):
    flight, settings, messages, directory = flown
    for system, timeline in helpers.timelines(flight, settings).items():
        items = json.loads((directory / f"flight-vehicle{system}.plan").read_text())["mission"]["items"]
        points = [(round(item["params"][4] * 1e7), round(item["params"][5] * 1e7)) for item in items]
        positions = {m.time_boot_ms: m for m in _of(messages, system, "GLOBAL_POSITION_INT")}
        at_round_ends = [positions[timeline.round_end_us(r) // 1000] for r in range(flight.rounds + 1)]
        visited = []
        for position in at_round_ends:
            if not visited or visited[-1] != (position.lat, position.lon):
                visited.append((position.lat, position.lon))
        assert len(visited) == len(path_cells(timeline.track)) == len(points) - 1  # takeoff, waypoints, land
        # TAKEOFF over the first cell, a WAYPOINT per later cell, LAND on the last (plans keep 8 decimals, MAVLink 7).
        for (lat, lon), (plan_lat, plan_lon) in zip([visited[0], *visited[1:], visited[-1]], points):
            assert abs(lat - plan_lat) <= 1 and abs(lon - plan_lon) <= 1


def test_landed_state_follows_the_mission(flown):
    _, _, messages, _ = flown
    states = [m.landed_state for m in _of(messages, 1, "EXTENDED_SYS_STATE")]
    collapsed = [s for i, s in enumerate(states) if i == 0 or states[i - 1] != s]
    assert collapsed == [1, 3, 2, 4, 1]  # ON_GROUND, TAKEOFF, IN_AIR, LANDING, ON_GROUND


def test_battery_drains_as_the_model_says(flown, helpers):
    flight, settings, messages, _ = flown
    timeline = helpers.timelines(flight, settings)[1]
    batteries, statuses = _of(messages, 1, "BATTERY_STATUS"), _of(messages, 1, "SYS_STATUS")
    remaining = [b.battery_remaining for b in batteries]
    assert remaining == sorted(remaining, reverse=True) and remaining[0] == 100
    last_s = (len(batteries) - 1) / PX4_NORMAL_RATES_HZ["BATTERY_STATUS"]  # the last report, before touchdown
    flying_s = last_s - timeline.preflight_us / 1e6
    expected_mah = (settings.battery.ground_current_a * timeline.preflight_us / 1e6 + settings.battery.flying_current_a * flying_s) / 3.6
    assert last_s * 1e6 < timeline.end_us and batteries[-1].current_consumed == round(expected_mah)
    assert all(s.voltage_battery > 14_000 and s.onboard_control_sensors_health == s.onboard_control_sensors_present for s in statuses)
    in_air = [s for s in statuses if s.current_battery == round(settings.battery.flying_current_a * 100)]
    voltages = [s.voltage_battery for s in in_air]
    assert len(in_air) > 10 and voltages == sorted(voltages, reverse=True) and voltages[0] > voltages[-1]  # drains while flying
    assert all(sum(b.voltages[:4]) == pytest.approx(b.voltages[0] * 4) and b.voltages[4] == 0xFFFF for b in batteries)


def test_attitude_points_along_the_motion(flown):
    _, _, messages, _ = flown
    local = {m.time_boot_ms: m for m in _of(messages, 2, "LOCAL_POSITION_NED")}
    checked = 0
    for attitude in _of(messages, 2, "ATTITUDE"):
        ned = local.get(attitude.time_boot_ms)
        if ned is not None and math.hypot(ned.vx, ned.vy) > 0:
            assert attitude.yaw == pytest.approx(math.atan2(ned.vy, ned.vx))
            assert attitude.roll == attitude.pitch == 0.0
            checked += 1
    assert checked > 10
