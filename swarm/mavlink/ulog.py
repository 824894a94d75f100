"""PX4 ULog files of swarm flights, one per vehicle, written from the ULog file format specification.

No maintained library writes a new ULog: pyulog's write_ulog() re-serialises a log it has parsed (its
private tables), so this module encodes the format's definitions and data sections itself and the tests
read every file back with pyulog. Layout (PX4 dev guide, "ULog File Format"): a 16-byte header, the flag
bits, formats, info and parameters, then subscriptions, data and logged messages, each message framed
as uint16 size, uint8 type. The topics and field names are PX4's (msg/*.msg), a subset of their fields.
"""

from __future__ import annotations

import heapq
import math
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from .flight import Flight, VehicleTrack
from .streams import (
    EVENT_SEVERITY,
    PX4_MODE_AUTO_LAND,
    PX4_MODE_AUTO_TAKEOFF,
    PX4_MODE_OFFBOARD,
    StreamSettings,
    VehicleTimeline,
    system_id,
    validate_flight,
)

ULOG_MAGIC = b"ULog\x01\x12\x35"
ULOG_VERSION = 1
_HEADER = struct.Struct("<HB")  # every message: payload size, type

# PX4's vehicle_status nav_state and arming_state values (msg/VehicleStatus.msg).
NAV_STATE = {PX4_MODE_AUTO_TAKEOFF: 17, PX4_MODE_OFFBOARD: 14, PX4_MODE_AUTO_LAND: 18}
ARMING_STATE_DISARMED, ARMING_STATE_ARMED = 1, 2
VEHICLE_TYPE_ROTARY_WING = 1
# ULog logging levels are the Linux kernel's, as ASCII digits: '4' warning, '5' notice, '6' info.
LOG_LEVEL_BY_MAV_SEVERITY = {severity: ord("0") + severity for severity in range(8)}


@dataclass(frozen=True)
class Topic:
    """A logged uORB topic: its fields after the timestamp, their struct codes, and how often it is logged."""

    name: str
    fields: tuple[tuple[str, str], ...]  # (ULog type, field name)
    rate_hz: float

    @property
    def format_text(self) -> str:
        return f"{self.name}:uint64_t timestamp;" + "".join(f"{kind} {name};" for kind, name in self.fields)

    @property
    def packer(self) -> struct.Struct:
        codes = {"float": "f", "double": "d", "uint8_t": "B", "bool": "?", "int32_t": "i", "uint32_t": "I"}
        body = "".join(f"{kind[kind.index('[') + 1:-1]}{codes[kind[:kind.index('[')]]}" if "[" in kind else codes[kind]
                       for kind, _ in self.fields)
        return struct.Struct("<HQ" + body)  # msg_id, timestamp, fields


# Rates: PX4's logger default profile (src/modules/logger/logged_topics.cpp: local position every 100 ms, global
# position, status and battery every 200 ms, attitude every 50 ms); fields in PX4's names and units.
TOPICS = (
    Topic("vehicle_local_position", (
        ("bool", "xy_valid"), ("bool", "z_valid"), ("float", "x"), ("float", "y"), ("float", "z"),
        ("float", "vx"), ("float", "vy"), ("float", "vz"), ("float", "heading"),
        ("double", "ref_lat"), ("double", "ref_lon"), ("float", "ref_alt"),
    ), 10.0),
    Topic("vehicle_global_position", (
        ("double", "lat"), ("double", "lon"), ("float", "alt"), ("float", "eph"), ("float", "epv"),
    ), 5.0),
    Topic("vehicle_attitude", (("float[4]", "q"),), 20.0),
    Topic("vehicle_status", (
        ("uint8_t", "nav_state"), ("uint8_t", "arming_state"), ("uint8_t", "vehicle_type"),
        ("uint8_t", "system_id"), ("uint8_t", "component_id"),
    ), 5.0),
    Topic("battery_status", (
        ("float", "voltage_v"), ("float", "current_a"), ("float", "discharged_mah"), ("float", "remaining"),
    ), 5.0),
)
MICROS = 1_000_000


def _message(kind: bytes, payload: bytes) -> bytes:
    return _HEADER.pack(len(payload), kind[0]) + payload


def _key_value(key: str, value: bytes) -> bytes:
    key_bytes = key.encode("ascii")
    return bytes([len(key_bytes)]) + key_bytes + value


def _info(name: str, value: str | int) -> bytes:
    if isinstance(value, int):
        return _message(b"I", _key_value(f"uint32_t {name}", struct.pack("<I", value)))
    data = value.encode("utf-8")
    return _message(b"I", _key_value(f"char[{len(data)}] {name}", data))


def _parameter(name: str, value: float, is_integer: bool) -> bytes:
    if is_integer:
        return _message(b"P", _key_value(f"int32_t {name}", struct.pack("<i", int(value))))
    return _message(b"P", _key_value(f"float {name}", struct.pack("<f", value)))


def _quaternion(yaw: float) -> tuple[float, float, float, float]:
    return math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)  # level, turned by yaw about down


def _sample(topic: Topic, timeline: VehicleTimeline, time_us: int) -> tuple:
    settings = timeline.settings
    if topic.name == "vehicle_local_position":
        x, y, z, vx, vy, vz = timeline.position_at(time_us)
        home = settings.home
        return (True, True, x, y, z, vx, vy, vz, timeline.heading_at(time_us), home.latitude, home.longitude, home.altitude_amsl_m)
    if topic.name == "vehicle_global_position":
        latitude, longitude, altitude, _ = timeline.global_position_at(time_us)
        return latitude, longitude, altitude, 0.5, 0.8
    if topic.name == "vehicle_attitude":
        return _quaternion(timeline.heading_at(time_us))
    if topic.name == "vehicle_status":
        phase = timeline.phase_at(time_us)
        return (NAV_STATE[phase.px4_mode], ARMING_STATE_ARMED if phase.armed else ARMING_STATE_DISARMED,
                VEHICLE_TYPE_ROTARY_WING, system_id(timeline.track.index), 1)
    battery = timeline.battery_at(time_us)
    return battery.voltage_v, battery.current_a, battery.consumed_mah, battery.remaining


def _ticks(end_us: int, rate_hz: float, msg_id: int) -> Iterator[tuple[int, int]]:
    period = MICROS / rate_hz
    k = 0
    while (time_us := round(k * period)) <= end_us:
        yield time_us, msg_id
        k += 1


def vehicle_ulog(track: VehicleTrack, flight: Flight, settings: StreamSettings, parameters=()) -> bytes:
    """One vehicle's flight as a ULog file's bytes: the topics above from boot to touchdown, events as logged messages."""
    validate_flight(flight)
    settings.validate()
    timeline = VehicleTimeline.of(track, flight, settings)
    chunks = [ULOG_MAGIC, bytes([ULOG_VERSION]), struct.pack("<Q", 0)]
    chunks.append(_message(b"B", bytes(16) + bytes(24)))  # no compat or incompat flags, nothing appended
    chunks += [_message(b"F", topic.format_text.encode("ascii")) for topic in TOPICS]
    chunks += [_info("sys_name", "PX4"), _info("ver_hw", "SITL"), _info("sys_toolchain", "hotswarm"),
               _info("ver_sw", "hotswarm swarm.mavlink"), _info("sys_uuid", f"hotswarm-vehicle{system_id(track.index)}"),
               _message(b"I", _key_value("int32_t time_ref_utc", struct.pack("<i", 0)))]
    chunks += [_parameter(parameter.name, parameter.value, parameter.type == mavlink.MAV_PARAM_TYPE_INT32) for parameter in parameters]
    chunks += [_message(b"A", struct.pack("<BH", 0, msg_id) + topic.name.encode("ascii")) for msg_id, topic in enumerate(TOPICS)]
    packers = [topic.packer for topic in TOPICS]
    # Data and logged messages in time order; at one instant, topics in TOPICS order and events after them.
    data = heapq.merge(*[_ticks(timeline.end_us, topic.rate_hz, msg_id) for msg_id, topic in enumerate(TOPICS)])
    events = sorted(((timeline.round_end_us(event.round), len(TOPICS) + n, event)
                     for n, event in enumerate(flight.events) if event.vehicle is None or event.vehicle == track.index),
                    key=lambda entry: entry[:2])
    for entry in heapq.merge(data, events, key=lambda entry: entry[:2]):
        time_us, msg_id = entry[0], entry[1]
        if msg_id < len(TOPICS):
            flat = []
            for value in _sample(TOPICS[msg_id], timeline, time_us):
                flat.extend(value) if isinstance(value, tuple) else flat.append(value)
            payload = packers[msg_id].pack(msg_id, time_us, *flat)
            chunks.append(_HEADER.pack(len(payload), ord("D")) + payload)
        else:
            event = entry[2]
            level = LOG_LEVEL_BY_MAV_SEVERITY[EVENT_SEVERITY[event.kind]]
            chunks.append(_message(b"L", struct.pack("<BQ", level, time_us) + event.text.encode("utf-8")))
    return b"".join(chunks)


def ulog_path(directory: str | os.PathLike, name: str, track: VehicleTrack) -> str:
    return os.path.join(os.fspath(directory), f"{name}-vehicle{system_id(track.index)}.ulg")


def write_ulogs(directory: str | os.PathLike, flight: Flight, name: str, settings: StreamSettings, parameters_of=None) -> list[str]:
    """One `<name>-vehicle<system id>.ulg` per vehicle; `parameters_of(system)` gives each file's parameters."""
    validate_flight(flight)
    os.makedirs(directory, exist_ok=True)
    paths = []
    for track in sorted(flight.tracks, key=lambda track: track.index):
        parameters = parameters_of(system_id(track.index)) if parameters_of else ()
        path = ulog_path(directory, name, track)
        with open(path, "wb") as handle:
            handle.write(vehicle_ulog(track, flight, settings, parameters))
        paths.append(path)
    return paths
