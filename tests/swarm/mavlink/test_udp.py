"""Live UDP over loopback: every vehicle's stream received with mavutil `udpin:` on its own port and the ground station's."""

import argparse
import socket
import threading

import pytest
from pymavlink import mavutil

from hotswarm.commands.mavlink import add_mavlink_arguments, emit_flights
from hotswarm.exits import UsageError
from swarm.mavlink.sinks import SinkError, UdpTarget, is_loopback, send_udp
from swarm.mavlink.streams import Encoders, StreamSettings, cell_to_ned, flight_duration_us, flight_packets

VEHICLE, ONBOARD = 1, 191


def _listen(port: int):
    link = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="common")
    link.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)  # the sender runs faster than real time
    return link


def _check_vehicle_stream(messages, system, timeline, flight, settings):
    assert {m.get_srcSystem() for m in messages} == {system}
    for component in (VEHICLE, ONBOARD):
        sequence = [m.get_seq() for m in messages if m.get_srcComponent() == component]
        assert sequence[0] == 0 and all(b == (a + 1) % 256 for a, b in zip(sequence, sequence[1:]))
    seconds = timeline.end_us / 1e6
    vehicle = [m for m in messages if m.get_srcComponent() == VEHICLE]
    heartbeats = [m for m in vehicle if m.get_type() == "HEARTBEAT"]
    assert 0.9 <= (len(heartbeats) - 1) / seconds <= 1.2
    setpoints = [m for m in messages if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    assert (len(setpoints) - 1) / ((setpoints[-1].time_boot_ms - setpoints[0].time_boot_ms) / 1000) >= 2.0
    # A heartbeat's simulated time lies between the positions sent just before and just after it (same instant:
    # heartbeat first); when both lie inside exploration, the heartbeat must say OFFBOARD.
    position_ms = [m.time_boot_ms if m.get_type() == "LOCAL_POSITION_NED" else None for m in vehicle]
    modes, offboard_checked = [], 0
    for i, message in enumerate(vehicle):
        if message.get_type() != "HEARTBEAT":
            continue
        mode = mavutil.mode_string_v10(message)
        before = next((t for t in reversed(position_ms[:i]) if t is not None), 0)
        after = next((t for t in position_ms[i + 1:] if t is not None), None)
        if after is not None and timeline.explore_start_us // 1000 <= before and after < timeline.land_start_us // 1000:
            assert mode == "OFFBOARD"
            offboard_checked += 1
        if not modes or modes[-1] != mode:
            modes.append(mode)
    assert offboard_checked >= flight.rounds - 1
    assert modes == ["TAKEOFF", "OFFBOARD", "LAND"]
    positions = {m.time_boot_ms: m for m in vehicle if m.get_type() == "LOCAL_POSITION_NED"}
    for round_, cell in enumerate(timeline.track.cells):
        position = positions[timeline.round_end_us(round_) // 1000]
        assert (position.x, position.y, position.z) == pytest.approx((*cell_to_ned(cell, flight), -settings.altitude_m), abs=1e-5)


def test_every_vehicle_stream_arrives_on_its_port_and_at_the_ground_station(flight, settings, helpers):
    systems = sorted(track.index + 1 for track in flight.tracks)
    base = helpers.free_udp_ports(len(systems) + 1)
    target = UdpTarget("127.0.0.1", base, base + len(systems))
    links = {system: _listen(target.vehicle_port(system)) for system in systems}
    links["gcs"] = _listen(target.ground_station_port)
    packets = list(flight_packets(flight, settings))
    expected = {system: sum(p.system == system for p in packets) for system in systems}
    expected["gcs"] = len(packets)
    # 40x real time: the ~19 s flight takes half a second, paced so no socket buffer overflows
    sender = threading.Thread(target=send_udp, args=(packets, target, 40.0), daemon=True)
    try:
        sender.start()
        received = helpers.receive_all(links, expected, timeout_s=20)
        sender.join(timeout=20)
    finally:
        for link in links.values():
            link.close()
    assert {name: len(messages) for name, messages in received.items()} == expected
    timeline_of = helpers.timelines(flight, settings)
    for system in systems:
        _check_vehicle_stream(received[system], system, timeline_of[system], flight, settings)
        at_ground_station = [m for m in received["gcs"] if m.get_srcSystem() == system]
        assert [m.get_msgbuf() for m in at_ground_station] == [m.get_msgbuf() for m in received[system]]


def test_consecutive_flights_on_one_link_continue_sequences_and_boot_time(flight, settings):
    encoders = Encoders()
    first = list(flight_packets(flight, settings, encoders))
    gap_start = flight_duration_us(flight, settings) + 1_000_000
    second = list(flight_packets(flight, settings, encoders, gap_start))
    last_seq = {}
    for packet in first:
        last_seq[(packet.system, packet.component)] = packet.data[4]
    firsts = {}
    for packet in second:
        firsts.setdefault((packet.system, packet.component), packet.data[4])
    assert all(firsts[source] == (last_seq[source] + 1) % 256 for source in firsts)
    assert second[0].time_us == gap_start


def test_loopback_names_and_addresses():
    assert is_loopback("127.0.0.1") and is_loopback("127.5.6.7") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("10.0.0.1") and not is_loopback("192.168.1.10") and not is_loopback("example.org")


def test_remote_addresses_are_refused_before_any_socket_is_opened(flight, monkeypatch):
    def no_socket(*args, **kwargs):
        raise AssertionError("a socket was opened")

    monkeypatch.setattr(socket, "socket", no_socket)
    with pytest.raises(SinkError, match="non-loopback"):
        send_udp(flight_packets(flight), UdpTarget("192.0.2.7"))
    parser = argparse.ArgumentParser()
    add_mavlink_arguments(parser)
    for spec in ("udp:192.0.2.7", "udp:192.0.2.7:14540", "udp:example.org:14540", "udp:[2001:db8::1]:14540"):
        with pytest.raises(UsageError, match="non-loopback"):
            emit_flights(parser.parse_args(["--mavlink", spec]), [flight])


def test_ground_station_port_must_not_collide_with_a_vehicle_port(flight):
    parser = argparse.ArgumentParser()
    add_mavlink_arguments(parser)
    with pytest.raises(UsageError, match="collides"):
        emit_flights(parser.parse_args(["--mavlink", "udp:127.0.0.1:14549"]), [flight])  # vehicle 2 -> 14550


def test_realtime_pacing_follows_simulated_time(flight):
    clock = [0.0]
    sleeps = []

    def sleep(seconds):
        sleeps.append(seconds)
        clock[0] += seconds

    settings = StreamSettings()
    tally = send_udp(flight_packets(flight, settings), UdpTarget("127.0.0.1", 45000, 0), speed=1.0,
                     clock=lambda: clock[0], sleep=sleep)
    assert clock[0] == pytest.approx(flight_duration_us(flight, settings) / 1e6)
    assert tally.total_packets > 0 and all(s > 0 for s in sleeps)
