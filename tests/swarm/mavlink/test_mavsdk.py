"""A real ground station, MAVSDK (native binding), against vehicle 2's live stream on loopback, in real time (about 17 s)."""

import json
import math
import threading

import pytest
from mavsdk import Autopilot, ComponentType, Configuration, Mavsdk, Vehicle, log_subscribe
from mavsdk.plugins.mavlink_direct import MavlinkDirect, MavlinkMessage
from mavsdk.plugins.mission_raw import MissionRaw
from mavsdk.plugins.telemetry import FlightMode, Telemetry

from hotswarm.cli import main
from swarm.mavlink.example import example_flight
from swarm.mavlink.geo import Home, global_to_local
from swarm.mavlink.streams import StreamSettings, VehicleTimeline

SYSTEM = 2  # vehicle index 1
ROUNDS = 6
HOME = Home(46.5, 7.25, 1200.0)


def _command_long(command: int, *params: float) -> MavlinkMessage:
    fields = {"target_system": SYSTEM, "target_component": 1, "command": command, "confirmation": 0}
    fields.update({f"param{i + 1}": value for i, value in enumerate((*params, 0, 0, 0, 0, 0, 0, 0)[:7])})
    return MavlinkMessage("COMMAND_LONG", 0, 0, SYSTEM, 1, json.dumps(fields))


@pytest.fixture(scope="module")
def session(tmp_path_factory, helpers):
    """Fly the demo swarm in real time to loopback; MAVSDK listens on vehicle 2's port and records what it sees."""
    log_subscribe(lambda *_: True)  # MAVSDK's own log lines stay out of the test output
    base = helpers.free_udp_ports(3)
    plans = tmp_path_factory.mktemp("plans")
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    assert int(sdk.add_any_connection(f"udpin://127.0.0.1:{base + SYSTEM - 1}")) == 0  # ConnectionResult.SUCCESS
    exit_codes = []
    argv = ["mavlink", "demo", "--vehicles", "3", "--rounds", str(ROUNDS), "--mavlink", f"udp:127.0.0.1:{base}",
            "--gcs-port", "0", "--realtime", "--plan", str(plans), "--home", f"{HOME.latitude},{HOME.longitude},{HOME.altitude_amsl_m}"]
    flying = threading.Thread(target=lambda: exit_codes.append(main(argv)), daemon=True)
    flying.start()
    record = {"modes": [], "positions": [], "local": [], "plans": plans}
    try:
        system = sdk.first_autopilot(8.0)
        assert system is not None, "MAVSDK found no autopilot"
        record["autopilot"], record["vehicle"], record["system_id"] = system.autopilot_type(), system.vehicle_type(), system.get_system_id()
        telemetry = Telemetry(system)
        telemetry.subscribe_flight_mode(lambda mode, *_: record["modes"].append(mode))
        telemetry.subscribe_position(lambda position, *_: record["positions"].append(position))
        telemetry.subscribe_position_velocity_ned(lambda ned, *_: record["local"].append(ned))
        record["mission"] = MissionRaw(system).download_mission()
        direct = MavlinkDirect(system)
        record["home_ack"] = json.loads(direct.send_command(_command_long(512, 242)).fields_json)  # MAV_CMD_REQUEST_MESSAGE
        record["unsupported_ack"] = json.loads(direct.send_command(_command_long(512, 9999)).fields_json)
        flying.join(timeout=60)
        record["exit_codes"] = exit_codes
        yield record
    finally:
        flying.join(timeout=60)
        sdk.destroy()


def test_mavsdk_discovers_a_px4_multicopter(session):
    assert session["exit_codes"] == [0]
    assert (session["autopilot"], session["vehicle"], session["system_id"]) == (Autopilot.PX4, Vehicle.MULTICOPTER, SYSTEM)


def test_mavsdk_follows_the_flight_modes(session):
    modes = [mode for i, mode in enumerate(session["modes"]) if i == 0 or session["modes"][i - 1] != mode]
    assert modes == [FlightMode.TAKEOFF, FlightMode.OFFBOARD, FlightMode.LAND]


def _path(flight, settings):
    timeline = VehicleTimeline.of(flight.tracks[SYSTEM - 1], flight, settings)
    return [timeline.position_at(t)[:3] for t in range(0, timeline.end_us + 1, 10_000)]


def test_mavsdk_positions_lie_within_a_metre_of_the_simulated_path(session):
    flight = example_flight(vehicles=3, rounds=ROUNDS, byzantine=2)
    path = _path(flight, StreamSettings(home=HOME))

    def distance(north, east, down):
        return min(math.dist((north, east, down), point) for point in path)

    positions, local = session["positions"], session["local"]
    assert len(positions) > 20 and len(local) > 20
    for position in positions[::5]:
        north, east = global_to_local(position.latitude_deg, position.longitude_deg, HOME)
        assert distance(north, east, -position.relative_altitude_m) < 1.0
        assert position.absolute_altitude_m - position.relative_altitude_m == pytest.approx(HOME.altitude_amsl_m, abs=0.01)
    for ned in local[::5]:
        assert distance(ned.position.north_m, ned.position.east_m, ned.position.down_m) < 1.0
    # After touchdown both say the vehicle's last cell, and agree with each other.
    last_global, last_local = positions[-1], local[-1].position
    north, east = global_to_local(last_global.latitude_deg, last_global.longitude_deg, HOME)
    assert math.dist((north, east), path[-1][:2]) < 1.0 and math.dist((last_local.north_m, last_local.east_m), path[-1][:2]) < 1.0


def test_mavsdk_mission_download_equals_the_plan(session):
    plan = json.loads((session["plans"] / f"demo-vehicle{SYSTEM}.plan").read_text())
    expected = [(seq, item["frame"], item["command"], int(item["autoContinue"]), *item["params"][:3],
                 round(item["params"][4] * 1e7), round(item["params"][5] * 1e7), item["params"][6])
                for seq, item in enumerate(plan["mission"]["items"])]
    downloaded = [(item.seq, item.frame, item.command, item.autocontinue, item.param1, item.param2, item.param3,
                   item.x, item.y, item.z) for item in session["mission"]]
    assert downloaded == expected and all(math.isnan(item.param4) for item in session["mission"])
    assert all(item["params"][3] is None for item in plan["mission"]["items"])  # QGroundControl: NaN yaw


def test_mavsdk_request_message_is_acked_and_unsupported_is_said(session):
    assert (session["home_ack"]["command"], session["home_ack"]["result"]) == (512, 0)  # MAV_RESULT_ACCEPTED
    assert (session["unsupported_ack"]["command"], session["unsupported_ack"]["result"]) == (512, 3)  # MAV_RESULT_UNSUPPORTED

