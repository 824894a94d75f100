"""The vehicle side of a live link: answers a ground station's mission download, commands and parameter requests as PX4 does."""

from __future__ import annotations

import math
import struct
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from .flight import Flight
from .geo import Home
from .plans import vehicle_plan
from .streams import VEHICLE_COMPONENT, Encoders, Packet, StreamSettings, home_position_message, system_id

# PROTOCOL_VERSION (id 300) is not in pymavlink's generated dialects: declared here as the generator would
# (fields and CRC extra from the MAVLink definition), so pymavlink still frames and signs it.
PROTOCOL_VERSION_ID, PROTOCOL_VERSION_CRC_EXTRA = 300, 217
MAVLINK_VERSION = 200  # MAVLink 2 only: version = min_version = max_version = 200


class ProtocolVersionMessage(mavlink.MAVLink_message):
    """PROTOCOL_VERSION: which MAVLink versions the vehicle speaks."""

    id = PROTOCOL_VERSION_ID
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
    ordered_fieldnames = fieldnames
    crc_extra = PROTOCOL_VERSION_CRC_EXTRA
    unpacker = struct.Struct("<HHH8s8s")
    instance_field = None
    instance_offset = -1

    def __init__(self, version: int, min_version: int, max_version: int, spec_hash: bytes = bytes(8), library_hash: bytes = bytes(8)):
        mavlink.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field, self._instance_offset = None, -1
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash, self.library_version_hash = spec_hash, library_hash

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(self.version, self.min_version, self.max_version, self.spec_version_hash,
                                     self.library_version_hash)
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


# PX4 v1.15.0 release: major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE_OFFICIAL.
PX4_FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL
CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
)
REQUESTABLE_MESSAGES = {
    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: "AUTOPILOT_VERSION",
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: "HOME_POSITION",
    PROTOCOL_VERSION_ID: "PROTOCOL_VERSION",
}
# Older ways of asking for the same two messages, which ground stations still send.
_LEGACY_REQUESTS = {
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION: PROTOCOL_VERSION_ID,
}


@dataclass(frozen=True)
class Parameter:
    name: str
    value: float
    type: int  # MAV_PARAM_TYPE
    meaning: str


def vehicle_parameters(system: int, settings: StreamSettings, cruise_speed_m_s: float = 1.0) -> tuple[Parameter, ...]:
    """The small parameter set a ground station downloads on connecting (PX4 names; docs/mavlink.md lists them)."""
    int32, real32 = mavlink.MAV_PARAM_TYPE_INT32, mavlink.MAV_PARAM_TYPE_REAL32
    return (
        Parameter("MAV_SYS_ID", system, int32, "MAVLink system id (vehicle index + 1)"),
        Parameter("MAV_TYPE", mavlink.MAV_TYPE_QUADROTOR, int32, "vehicle type: quadrotor"),
        Parameter("SYS_AUTOSTART", 10016, int32, "airframe: PX4 SITL's generic quadrotor"),
        Parameter("MIS_TAKEOFF_ALT", settings.altitude_m, real32, "takeoff altitude above home, m"),
        Parameter("MPC_XY_CRUISE", cruise_speed_m_s, real32, "horizontal cruise speed, m/s"),
        Parameter("BAT1_N_CELLS", settings.battery.cells, int32, "battery cells in series"),
        Parameter("BAT1_CAPACITY", settings.battery.capacity_mah, real32, "battery capacity, mAh"),
    )


def _wire_value(parameter: Parameter) -> float:
    # PX4 encodes integers bytewise: the int32's bytes travel in the float field (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE).
    if parameter.type == mavlink.MAV_PARAM_TYPE_INT32:
        return struct.unpack("<f", struct.pack("<i", int(parameter.value)))[0]
    return float(parameter.value)


def mission_items(plan: dict) -> list[tuple]:
    """(seq, frame, command, current, autocontinue, param1..4, x, y, z) of each .plan item, as MISSION_ITEM_INT carries them."""
    items = []
    for seq, item in enumerate(plan["mission"]["items"]):
        params = [math.nan if value is None else float(value) for value in item["params"]]
        items.append((seq, item["frame"], item["command"], int(seq == 0), int(item["autoContinue"]), *params[:4],
                      round(params[4] * 1e7), round(params[5] * 1e7), params[6]))
    return items


@dataclass
class LinkStats:
    """What one vehicle's link received and answered."""

    received: Counter = field(default_factory=Counter)  # message type -> count, of packets for this vehicle
    answered: Counter = field(default_factory=Counter)  # message type sent in answer -> count
    malformed: int = 0  # bytes that are no valid MAVLink 2 packet (bad CRC, truncated, garbage)
    foreign: int = 0  # valid packets addressed to another system

    def merge(self, other: LinkStats) -> None:
        self.received.update(other.received)
        self.answered.update(other.answered)
        self.malformed += other.malformed
        self.foreign += other.foreign


class VehicleResponder:
    """One vehicle's answers: `handle(datagram, now_us)` returns the packets to send back to the asker."""

    def __init__(self, system: int, encoders: Encoders, settings: StreamSettings, mission: list[tuple] = ()):
        self.system = system
        self.encoders = encoders
        self.settings = settings
        self.mission = list(mission)
        self.parameters = vehicle_parameters(system, settings)
        self.stats = LinkStats()

    def handle(self, datagram: bytes, now_us: int) -> list[Packet]:
        parser = mavlink.MAVLink(None)  # one per datagram: a truncated packet never swallows the next datagram's start
        parser.robust_parsing = True
        try:
            messages = parser.parse_buffer(datagram) or []
        except Exception:  # noqa: BLE001 - anything pymavlink cannot decode is malformed input, never a crash
            self.stats.malformed += 1
            return []
        if parser.buf_len() > 0:
            self.stats.malformed += 1  # a packet cut short
        answers: list[Packet] = []
        for message in messages:
            if message.get_type() in ("BAD_DATA", "UNKNOWN"):
                self.stats.malformed += 1
                continue
            target = getattr(message, "target_system", 0)
            if target not in (0, self.system):
                self.stats.foreign += 1
                continue
            self.stats.received[message.get_type()] += 1
            for answer in self._answer(message, now_us):
                self.stats.answered[answer.get_type()] += 1
                data = self.encoders.encode(self.system, VEHICLE_COMPONENT, answer)
                answers.append(Packet(now_us, self.system, VEHICLE_COMPONENT, answer.get_type(), data))
        return answers

    def _answer(self, message, now_us: int) -> list:
        kind = message.get_type()
        asker = (message.get_srcSystem(), message.get_srcComponent())
        if kind == "MISSION_REQUEST_LIST":
            count = len(self.mission) if message.mission_type == mavlink.MAV_MISSION_TYPE_MISSION else 0
            return [mavlink.MAVLink_mission_count_message(*asker, count, message.mission_type)]
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if message.mission_type != mavlink.MAV_MISSION_TYPE_MISSION or not 0 <= message.seq < len(self.mission):
                return [mavlink.MAVLink_mission_ack_message(*asker, mavlink.MAV_MISSION_INVALID_SEQUENCE, message.mission_type)]
            return [mavlink.MAVLink_mission_item_int_message(*asker, *self.mission[message.seq], message.mission_type)]
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            return self._command(message, asker, now_us)
        if kind == "PARAM_REQUEST_LIST":
            return [self._param_value(index) for index in range(len(self.parameters))]
        if kind == "PARAM_REQUEST_READ":
            index = message.param_index
            if index < 0:
                index = self._parameter_index(message.param_id)
            return [self._param_value(index)] if 0 <= index < len(self.parameters) else []
        if kind == "PARAM_SET":  # read-only set: PX4 answers with the value it keeps
            index = self._parameter_index(message.param_id)
            return [self._param_value(index)] if index >= 0 else []
        return []  # HEARTBEAT, TIMESYNC, acks and the like: nothing to answer

    def _command(self, message, asker: tuple[int, int], now_us: int) -> list:
        command = message.command
        requested = _LEGACY_REQUESTS.get(command)
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            requested = int(message.param1) if math.isfinite(message.param1) else -1
        if requested in REQUESTABLE_MESSAGES:
            ack = mavlink.MAVLink_command_ack_message(command, mavlink.MAV_RESULT_ACCEPTED, 0, 0, *asker)
            return [ack, self._requested(requested, now_us)]
        return [mavlink.MAVLink_command_ack_message(command, mavlink.MAV_RESULT_UNSUPPORTED, 0, 0, *asker)]

    def _requested(self, message_id: int, now_us: int):
        if message_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            return home_position_message(self.settings.home, now_us)
        if message_id == PROTOCOL_VERSION_ID:
            return ProtocolVersionMessage(MAVLINK_VERSION, MAVLINK_VERSION, MAVLINK_VERSION)
        return mavlink.MAVLink_autopilot_version_message(
            CAPABILITIES, PX4_FLIGHT_SW_VERSION, PX4_FLIGHT_SW_VERSION, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.system)

    def _parameter_index(self, param_id: str | bytes) -> int:
        name = param_id.decode("ascii", "replace") if isinstance(param_id, bytes) else param_id
        name = name.rstrip("\0")
        return next((i for i, parameter in enumerate(self.parameters) if parameter.name == name), -1)

    def _param_value(self, index: int):
        parameter = self.parameters[index]
        return mavlink.MAVLink_param_value_message(parameter.name.encode("ascii"), _wire_value(parameter), parameter.type,
                                                   len(self.parameters), index)


class LiveVehicles:
    """The responders of every vehicle on one live link; `fly(flight)` loads each vehicle's mission as a flight starts."""

    def __init__(self, encoders: Encoders, settings: StreamSettings, home: Home | None = None):
        self.encoders = encoders
        self.settings = settings
        self.home = home or settings.home
        self.responders: dict[int, VehicleResponder] = {}

    def fly(self, flight: Flight) -> None:
        for track in flight.tracks:
            system = system_id(track.index)
            plan = vehicle_plan(track, flight, self.home, self.settings.altitude_m)
            responder = self.responders.get(system)
            if responder is None:
                self.responders[system] = VehicleResponder(system, self.encoders, self.settings, mission_items(plan))
            else:
                responder.mission = mission_items(plan)

    def systems(self) -> Iterable[int]:
        return sorted(self.responders)

    def stats(self) -> LinkStats:
        total = LinkStats()
        for responder in self.responders.values():
            total.merge(responder.stats)
        return total
