"""The vehicle side of the live link: answers to mission download, commands and parameters; junk counted, never fatal."""

import math
import socket
import struct
import threading

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from swarm.mavlink.plans import vehicle_plan
from swarm.mavlink.sinks import UdpTarget, send_udp
from swarm.mavlink.streams import Encoders, StreamSettings, flight_packets
from swarm.mavlink.vehicle import PROTOCOL_VERSION_ID, LiveVehicles, VehicleResponder, mission_items, vehicle_parameters

GCS = (255, 190)
SYSTEM = 2


def _encode(message, system=GCS[0], component=GCS[1]) -> bytes:
    encoder = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    return message.pack(encoder)


def _decode(packets) -> list:
    parser = mavlink.MAVLink(None)
    return [message for packet in packets for message in parser.parse_buffer(packet.data)]


@pytest.fixture
def responder(flight):
    vehicles = LiveVehicles(Encoders(), StreamSettings())
    vehicles.fly(flight)
    return vehicles.responders[SYSTEM]


def test_mission_download_returns_the_plans_items(responder, flight):
    plan = vehicle_plan(flight.tracks[SYSTEM - 1], flight)
    count, = _decode(responder.handle(_encode(mavlink.MAVLink_mission_request_list_message(SYSTEM, 1)), 0))
    assert (count.get_type(), count.count, count.target_system, count.target_component) == ("MISSION_COUNT", len(plan["mission"]["items"]), *GCS)
    for seq, item in enumerate(plan["mission"]["items"]):
        answer, = _decode(responder.handle(_encode(mavlink.MAVLink_mission_request_int_message(SYSTEM, 1, seq)), 0))
        assert (answer.get_type(), answer.seq, answer.frame, answer.command, answer.autocontinue) == (
            "MISSION_ITEM_INT", seq, item["frame"], item["command"], 1)
        assert (answer.x, answer.y, answer.z) == (round(item["params"][4] * 1e7), round(item["params"][5] * 1e7), item["params"][6])
        assert math.isnan(answer.param4) and answer.param1 == item["params"][0]
    bad, = _decode(responder.handle(_encode(mavlink.MAVLink_mission_request_int_message(SYSTEM, 1, 999)), 0))
    assert (bad.get_type(), bad.type) == ("MISSION_ACK", mavlink.MAV_MISSION_INVALID_SEQUENCE)
    fence, = _decode(responder.handle(_encode(mavlink.MAVLink_mission_request_list_message(SYSTEM, 1, mavlink.MAV_MISSION_TYPE_FENCE)), 0))
    assert fence.count == 0 and fence.mission_type == mavlink.MAV_MISSION_TYPE_FENCE


def _command(responder, command, *params):
    message = mavlink.MAVLink_command_long_message(SYSTEM, 1, command, 0, *(list(params) + [0] * 7)[:7])
    return _decode(responder.handle(_encode(message), 5_000_000))


@pytest.mark.parametrize("message_id, answer", [
    (mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, "AUTOPILOT_VERSION"),
    (mavlink.MAVLINK_MSG_ID_HOME_POSITION, "HOME_POSITION"),
    (PROTOCOL_VERSION_ID, "UNKNOWN_300"),  # pymavlink has no PROTOCOL_VERSION definition to decode it by
])
def test_request_message_is_acked_then_answered(responder, message_id, answer):
    ack, reply = _command(responder, mavlink.MAV_CMD_REQUEST_MESSAGE, message_id)
    assert (ack.get_type(), ack.command, ack.result, ack.target_system, ack.target_component) == (
        "COMMAND_ACK", mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_RESULT_ACCEPTED, *GCS)
    assert reply.get_type() == answer


def test_protocol_version_says_mavlink_2(responder):
    _, reply = _command(responder, mavlink.MAV_CMD_REQUEST_MESSAGE, PROTOCOL_VERSION_ID)
    frame = bytes(reply.data)
    payload = frame[10:10 + frame[1]].ljust(22, b"\0")  # MAVLink 2 drops a payload's trailing zeros
    assert frame[7:10] == (300).to_bytes(3, "little") and struct.unpack("<HHH", payload[:6]) == (200, 200, 200)


def test_autopilot_version_says_px4_with_mission_int_and_bytewise_parameters(responder):
    _, version = _command(responder, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert version.flight_sw_version >> 24 == 1 and version.uid == SYSTEM


@pytest.mark.parametrize("command, params", [
    (mavlink.MAV_CMD_REQUEST_MESSAGE, (9999,)),
    (mavlink.MAV_CMD_REQUEST_MESSAGE, (math.nan,)),
    (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,)),
    (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (33, 1e6)),
])
def test_anything_else_is_unsupported(responder, command, params):
    ack, = _command(responder, command, *params)
    assert (ack.get_type(), ack.command, ack.result) == ("COMMAND_ACK", command, mavlink.MAV_RESULT_UNSUPPORTED)


def test_parameter_list_read_and_set(responder):
    values = _decode(responder.handle(_encode(mavlink.MAVLink_param_request_list_message(SYSTEM, 1)), 0))
    expected = vehicle_parameters(SYSTEM, StreamSettings())
    assert [v.param_id for v in values] == [p.name for p in expected] and {v.param_count for v in values} == {len(expected)}
    by_name = {v.param_id: v for v in values}
    # PX4 sends integers bytewise in the float field
    assert struct.unpack("<i", struct.pack("<f", by_name["MAV_SYS_ID"].param_value))[0] == SYSTEM
    assert by_name["MIS_TAKEOFF_ALT"].param_value == 10.0 and by_name["MIS_TAKEOFF_ALT"].param_type == mavlink.MAV_PARAM_TYPE_REAL32
    read, = _decode(responder.handle(_encode(mavlink.MAVLink_param_request_read_message(SYSTEM, 1, b"MPC_XY_CRUISE", -1)), 0))
    assert (read.param_id, read.param_index) == ("MPC_XY_CRUISE", 4)
    kept, = _decode(responder.handle(_encode(mavlink.MAVLink_param_set_message(SYSTEM, 1, b"MIS_TAKEOFF_ALT", 50.0, 9)), 0))
    assert kept.param_value == 10.0  # read-only: the vehicle keeps and reports its value
    assert _decode(responder.handle(_encode(mavlink.MAVLink_param_request_read_message(SYSTEM, 1, b"NO_SUCH", -1)), 0)) == []


def test_malformed_and_foreign_packets_are_counted_and_ignored(responder):
    good = _encode(mavlink.MAVLink_mission_request_list_message(SYSTEM, 1))
    corrupt = bytearray(good)
    corrupt[-1] ^= 0xFF  # bad CRC
    for junk in (b"", b"\x00" * 7, b"hello, vehicle", bytes(corrupt), good[:-3], bytes(range(256)) * 3):
        assert responder.handle(junk, 0) == []
    assert responder.handle(_encode(mavlink.MAVLink_mission_request_list_message(7, 1)), 0) == []  # for system 7
    assert responder.stats.malformed >= 4 and responder.stats.foreign == 1
    assert len(responder.handle(good + good, 0)) == 2  # two packets in one datagram: both answered
    assert responder.stats.received["MISSION_REQUEST_LIST"] == 2


def test_answers_continue_the_vehicles_sequence_numbers(flight):
    encoders = Encoders()
    settings = StreamSettings()
    stream = [p for p in flight_packets(flight, settings, encoders) if (p.system, p.component) == (SYSTEM, 1)]
    responder = VehicleResponder(SYSTEM, encoders, settings, mission_items(vehicle_plan(flight.tracks[1], flight)))
    answer, = responder.handle(_encode(mavlink.MAVLink_mission_request_list_message(SYSTEM, 1)), stream[-1].time_us)
    assert answer.data[4] == (stream[-1].data[4] + 1) % 256  # MAVLink 2 seq byte


def test_live_link_answers_while_streaming_and_survives_a_flood_of_junk(flight, settings, helpers):
    """A pymavlink ground station on vehicle 2's port downloads the mission while junk pours in; the stream is complete."""
    base = helpers.free_udp_ports(len(flight.tracks))
    link = mavutil.mavlink_connection(f"udpin:127.0.0.1:{base + SYSTEM - 1}", dialect="common", source_system=GCS[0],
                                      source_component=GCS[1])
    link.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    encoders = Encoders()
    vehicles = LiveVehicles(encoders, settings)
    vehicles.fly(flight)
    expected_stream = sum(1 for _ in flight_packets(flight, settings, Encoders()))
    result = {}
    sender = threading.Thread(target=lambda: result.setdefault("tally", send_udp(
        flight_packets(flight, settings, encoders), UdpTarget("127.0.0.1", base, 0), speed=20.0, vehicles=vehicles)))
    sender.start()
    try:
        assert link.wait_heartbeat(timeout=5).get_srcSystem() == SYSTEM
        vehicle_address, = link.clients  # udpin learns where each sender is
        for _ in range(200):
            link.port.sendto(b"\xfd\x30junk" + bytes(40), vehicle_address)
        link.mav.mission_request_list_send(SYSTEM, 1)
        count = link.recv_match(type="MISSION_COUNT", blocking=True, timeout=5)
        items = []
        for seq in range(count.count):
            link.mav.mission_request_int_send(SYSTEM, 1, seq)
            items.append(link.recv_match(type="MISSION_ITEM_INT", blocking=True, timeout=5))
    finally:
        sender.join(timeout=30)
        link.close()
    plan = vehicle_plan(flight.tracks[SYSTEM - 1], flight)
    assert [(i.seq, i.command) for i in items] == [(seq, item["command"]) for seq, item in enumerate(plan["mission"]["items"])]
    stats = vehicles.stats()
    assert stats.malformed >= 200 and stats.answered["MISSION_ITEM_INT"] == len(items)
    answers = sum(stats.answered.values())
    assert result["tally"].total_packets == expected_stream + answers  # every stream packet went out, junk or not
