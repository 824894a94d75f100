"""A Flight's rounds as time-ordered PX4-style MAVLink 2 packets per vehicle, encoded by pymavlink."""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from infrastructure.errors import InputError

from .flight import EVENT_KINDS, Cell, Flight, SwarmEvent, VehicleTrack
from .geo import Home, HomeError, local_to_global

VEHICLE_COMPONENT = mavlink.MAV_COMP_ID_AUTOPILOT1  # 1: the flight controller
ONBOARD_COMPONENT = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191: the companion computer running our framework

# PX4 custom mode = (main_mode << 16) | (sub_mode << 24), from PX4's px4_custom_mode.h (and pymavlink's px4_map).
PX4_MAIN_MODE_AUTO, PX4_MAIN_MODE_OFFBOARD = 4, 6
PX4_SUB_MODE_AUTO_TAKEOFF, PX4_SUB_MODE_AUTO_LAND = 2, 6
PX4_MODE_AUTO_TAKEOFF = (PX4_MAIN_MODE_AUTO << 16) | (PX4_SUB_MODE_AUTO_TAKEOFF << 24)
PX4_MODE_OFFBOARD = PX4_MAIN_MODE_OFFBOARD << 16
PX4_MODE_AUTO_LAND = (PX4_MAIN_MODE_AUTO << 16) | (PX4_SUB_MODE_AUTO_LAND << 24)
PX4_MODE_NAMES = {PX4_MODE_AUTO_TAKEOFF: "AUTO.TAKEOFF", PX4_MODE_OFFBOARD: "OFFBOARD", PX4_MODE_AUTO_LAND: "AUTO.LAND"}

# Position only: ignore velocity, acceleration, yaw and yaw rate (0x0DF8); the force flag stays clear.
POSITION_ONLY_TYPE_MASK = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)

EVENT_SEVERITY = {
    "target_sighted": mavlink.MAV_SEVERITY_INFO,
    "target_confirmed": mavlink.MAV_SEVERITY_NOTICE,
    "byzantine_claim_rejected": mavlink.MAV_SEVERITY_WARNING,
    "task_complete": mavlink.MAV_SEVERITY_NOTICE,
}
STATUSTEXT_BYTES = 50  # STATUSTEXT.text is char[50]; longer texts go out as chunks sharing an id

# PX4's default rates (Hz) on a "normal" (ground station) link, src/modules/mavlink/mavlink_main.cpp,
# streams_mode_normal; docs/mavlink.md cites them. HEARTBEAT is 1 Hz on every link.
PX4_NORMAL_RATES_HZ = {
    "GLOBAL_POSITION_INT": 5.0,
    "GPS_RAW_INT": 5.0,
    "ATTITUDE": 15.0,
    "SYS_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "BATTERY_STATUS": 0.5,
    "HOME_POSITION": 0.5,
}
# Every sensor and controller PX4 SITL reports on a multicopter, present, enabled and healthy.
SENSORS_HEALTHY = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)
GPS_SATELLITES, GPS_HDOP_CENTI, GPS_VDOP_CENTI = 10, 70, 100  # a good 3D fix, as PX4 SITL's simulated receiver gives
GPS_H_ACC_MM, GPS_V_ACC_MM, GPS_VEL_ACC_MM_S = 500, 800, 250
UNKNOWN_U16, UNKNOWN_I16 = 0xFFFF, 0x7FFF  # MAVLink's "not known" for unsigned and signed 16-bit fields


@dataclass(frozen=True)
class Battery:
    """A 4S LiPo drained at a constant current on the ground and another in the air; voltage falls with use and sags with load."""

    cells: int = 4
    capacity_mah: float = 5000.0
    ground_current_a: float = 0.5  # avionics only
    flying_current_a: float = 15.0  # a 1.5 kg quadrotor hovering
    full_cell_v: float = 4.2
    empty_cell_v: float = 3.5
    resistance_ohm: float = 0.02  # internal: the sag under load

    def validate(self) -> Battery:
        if not (self.cells >= 1 and self.capacity_mah > 0 and self.ground_current_a >= 0 and self.flying_current_a >= 0
                and self.full_cell_v > self.empty_cell_v > 0 and self.resistance_ohm >= 0):
            raise StreamError(f"battery model out of range: {self}")
        return self


@dataclass(frozen=True)
class BatteryState:
    voltage_v: float
    current_a: float
    consumed_mah: float
    remaining: float  # 0..1

    @property
    def remaining_percent(self) -> int:
        return max(0, min(100, round(self.remaining * 100)))


DEFAULT_EPOCH_US = 1_767_225_600_000_000  # 2026-01-01T00:00:00Z: a fixed epoch keeps .tlog files byte-identical
MICROS = 1_000_000


class StreamError(InputError):
    """A Flight or a setting that cannot be turned into MAVLink streams."""


@dataclass(frozen=True)
class StreamSettings:
    """How a Flight becomes a flight in time: durations, altitude, rates, component ids."""

    round_seconds: float | None = None  # None: 1 s per metre of cell (a 1 m/s cruise)
    altitude_m: float = 10.0  # flight altitude above the start; NED z = -altitude_m
    climb_speed_m_s: float = 2.0  # takeoff and landing take altitude_m / climb_speed_m_s each
    preflight_seconds: float = 1.0  # on the ground, disarmed, AUTO.TAKEOFF selected
    position_rate_hz: float = 10.0
    setpoint_rate_hz: float = 10.0
    heartbeat_rate_hz: float = 1.0
    onboard_component: int = ONBOARD_COMPONENT
    epoch_us: int = DEFAULT_EPOCH_US
    home: Home = Home()  # the start cell's centre, the local NED origin of every vehicle
    battery: Battery = Battery()
    telemetry_rates_hz: tuple[tuple[str, float], ...] = tuple(PX4_NORMAL_RATES_HZ.items())

    def validate(self) -> StreamSettings:
        try:
            self.home.validate()
        except HomeError as error:
            raise StreamError(str(error)) from None
        self.battery.validate()
        for name, rate in self.telemetry_rates_hz:
            if name not in PX4_NORMAL_RATES_HZ or not rate > 0:
                raise StreamError(f"telemetry rate {name}={rate}: expected a positive rate for one of {sorted(PX4_NORMAL_RATES_HZ)}")
        for name in ("altitude_m", "climb_speed_m_s", "position_rate_hz", "setpoint_rate_hz", "heartbeat_rate_hz"):
            if not getattr(self, name) > 0:
                raise StreamError(f"{name} must be positive, got {getattr(self, name)}")
        if self.round_seconds is not None and not self.round_seconds > 0:
            raise StreamError(f"round_seconds must be positive, got {self.round_seconds}")
        if self.preflight_seconds < 0:
            raise StreamError(f"preflight_seconds must not be negative, got {self.preflight_seconds}")
        if not 0 < self.onboard_component < 256 or self.onboard_component == VEHICLE_COMPONENT:
            raise StreamError(f"onboard_component must be in 2..255, got {self.onboard_component}")
        if self.epoch_us < 0:
            raise StreamError(f"epoch_us must not be negative, got {self.epoch_us}")
        return self

    def round_us(self, flight: Flight) -> int:
        seconds = flight.cell_size_m / 1.0 if self.round_seconds is None else self.round_seconds
        return max(1, round(seconds * MICROS))


@dataclass(frozen=True)
class Packet:
    """One encoded MAVLink 2 frame; time_us counts from the link's start (add epoch_us for wall time)."""

    time_us: int
    system: int
    component: int
    name: str
    data: bytes


def system_id(vehicle_index: int) -> int:
    return vehicle_index + 1


def cell_to_ned(cell: Cell, flight: Flight) -> tuple[float, float]:
    """(north, east) metres of a cell's centre from the start cell's centre."""
    return ((cell[0] - flight.start_cell[0]) * flight.cell_size_m, (cell[1] - flight.start_cell[1]) * flight.cell_size_m)


@dataclass(frozen=True)
class Phase:
    """One stretch of the mission, [start_us, end_us) from the vehicle's boot."""

    name: str  # preflight | takeoff | explore | land | landed
    start_us: int
    end_us: int
    px4_mode: int
    armed: bool


@dataclass(frozen=True)
class VehicleTimeline:
    """Where one vehicle is, and which mode it flies, at each microsecond of its flight."""

    track: VehicleTrack
    flight: Flight
    settings: StreamSettings
    preflight_us: int
    climb_us: int
    round_us: int

    @classmethod
    def of(cls, track: VehicleTrack, flight: Flight, settings: StreamSettings) -> VehicleTimeline:
        climb_us = max(1, round(settings.altitude_m / settings.climb_speed_m_s * MICROS))
        return cls(track, flight, settings, round(settings.preflight_seconds * MICROS), climb_us, settings.round_us(flight))

    @cached_property
    def rounds(self) -> int:
        return len(self.track.cells) - 1

    @cached_property
    def explore_start_us(self) -> int:
        return self.preflight_us + self.climb_us

    @cached_property
    def land_start_us(self) -> int:
        return self.explore_start_us + self.rounds * self.round_us

    @cached_property
    def end_us(self) -> int:
        """The instant of touchdown: the last heartbeat (disarmed) and the last position are sent then."""
        return self.land_start_us + self.climb_us

    @property
    def setpoint_start_us(self) -> int:
        # PX4 rejects OFFBOARD unless setpoints already stream: start them with the takeoff.
        return self.preflight_us

    def phases(self) -> tuple[Phase, ...]:
        return self._phases

    @cached_property
    def _phases(self) -> tuple[Phase, ...]:
        return (
            Phase("preflight", 0, self.preflight_us, PX4_MODE_AUTO_TAKEOFF, False),
            Phase("takeoff", self.preflight_us, self.explore_start_us, PX4_MODE_AUTO_TAKEOFF, True),
            Phase("explore", self.explore_start_us, self.land_start_us, PX4_MODE_OFFBOARD, True),
            Phase("land", self.land_start_us, self.end_us, PX4_MODE_AUTO_LAND, True),
            Phase("landed", self.end_us, self.end_us + 1, PX4_MODE_AUTO_LAND, False),
        )

    def phase_at(self, time_us: int) -> Phase:
        for phase in self._phases:
            if phase.start_us <= time_us < phase.end_us:
                return phase
        return self._phases[-1]

    def round_end_us(self, round_: int) -> int:
        """When the vehicle reaches cells[round_] (round 0: the start of exploration)."""
        return self.explore_start_us + min(max(round_, 0), self.rounds) * self.round_us

    def position_at(self, time_us: int) -> tuple[float, float, float, float, float, float]:
        """(x, y, z, vx, vy, vz) in local NED metres and m/s: linear between cells, vertical climb and descent."""
        cells = self.track.cells
        altitude = self.settings.altitude_m
        climb_speed = altitude / (self.climb_us / MICROS)
        if time_us < self.explore_start_us:
            north, east = cell_to_ned(cells[0], self.flight)
            if time_us < self.preflight_us:
                return north, east, 0.0, 0.0, 0.0, 0.0
            fraction = (time_us - self.preflight_us) / self.climb_us
            return north, east, -altitude * fraction, 0.0, 0.0, -climb_speed
        if time_us >= self.land_start_us:
            north, east = cell_to_ned(cells[-1], self.flight)
            if time_us >= self.end_us:
                return north, east, 0.0, 0.0, 0.0, 0.0
            fraction = (time_us - self.land_start_us) / self.climb_us
            return north, east, -altitude * (1.0 - fraction), 0.0, 0.0, climb_speed
        elapsed = time_us - self.explore_start_us
        round_, within = divmod(elapsed, self.round_us)
        (n0, e0), (n1, e1) = cell_to_ned(cells[round_], self.flight), cell_to_ned(cells[round_ + 1], self.flight)
        fraction = within / self.round_us
        seconds = self.round_us / MICROS
        return n0 + (n1 - n0) * fraction, e0 + (e1 - e0) * fraction, -altitude, (n1 - n0) / seconds, (e1 - e0) / seconds, 0.0

    @cached_property
    def _headings(self) -> tuple[float, ...]:
        # Yaw while flying round r: towards the next cell; a vehicle that waits keeps the heading it had (north at first).
        headings, heading = [], 0.0
        for (n0, e0), (n1, e1) in zip(self.track.cells, self.track.cells[1:]):
            if (n0, e0) != (n1, e1):
                heading = math.atan2(e1 - e0, n1 - n0)
            headings.append(heading)
        return tuple(headings) or (0.0,)

    def heading_at(self, time_us: int) -> float:
        """Yaw in radians (0 north, pi/2 east), in -pi..pi."""
        if time_us < self.explore_start_us:
            return self._headings[0] if self.rounds else 0.0
        round_ = min(self.rounds - 1, (time_us - self.explore_start_us) // self.round_us) if self.rounds else 0
        return self._headings[max(0, round_)]

    def global_position_at(self, time_us: int) -> tuple[float, float, float, float]:
        """(latitude, longitude, altitude AMSL m, altitude above home m) of the vehicle."""
        north, east, down, *_ = self.position_at(time_us)
        home = self.settings.home
        latitude, longitude = local_to_global(north, east, home)
        return latitude, longitude, home.altitude_amsl_m - down, -down

    def landed_state_at(self, time_us: int) -> int:
        name = self.phase_at(time_us).name
        return {"takeoff": mavlink.MAV_LANDED_STATE_TAKEOFF, "explore": mavlink.MAV_LANDED_STATE_IN_AIR,
                "land": mavlink.MAV_LANDED_STATE_LANDING}.get(name, mavlink.MAV_LANDED_STATE_ON_GROUND)

    def battery_at(self, time_us: int) -> BatteryState:
        """The discharge model: ground current until takeoff and after touchdown, flying current between."""
        battery = self.settings.battery
        flying_us = max(0, min(time_us, self.end_us) - self.preflight_us)
        ground_us = max(0, time_us) - flying_us
        consumed_mah = (battery.ground_current_a * ground_us + battery.flying_current_a * flying_us) / MICROS / 3.6
        remaining = max(0.0, 1.0 - consumed_mah / battery.capacity_mah)
        current = battery.flying_current_a if self.preflight_us <= time_us < self.end_us else battery.ground_current_a
        cell_v = battery.empty_cell_v + (battery.full_cell_v - battery.empty_cell_v) * remaining
        return BatteryState(max(0.0, battery.cells * cell_v - current * battery.resistance_ohm), current, consumed_mah, remaining)

    def setpoint_at(self, time_us: int) -> tuple[float, float, float]:
        """The cell the vehicle is heading for: the start cell until exploring, then the current round's target."""
        cells = self.track.cells
        if time_us < self.explore_start_us:
            cell = cells[0]
        else:
            cell = cells[min(self.rounds, (time_us - self.explore_start_us) // self.round_us + 1)]
        north, east = cell_to_ned(cell, self.flight)
        return north, east, -self.settings.altitude_m


def flight_duration_us(flight: Flight, settings: StreamSettings = StreamSettings()) -> int:
    """Time from the first boot heartbeat to the last touchdown, equal for every vehicle."""
    if not flight.tracks:
        return 0
    return VehicleTimeline.of(flight.tracks[0], flight, settings.validate()).end_us


def validate_flight(flight: Flight) -> Flight:
    if not flight.tracks:
        raise StreamError("a Flight needs at least one vehicle track")
    lengths = {len(track.cells) for track in flight.tracks}
    if len(lengths) != 1 or min(lengths) < 1:
        raise StreamError(f"vehicle tracks must have equal, non-zero lengths, got {sorted(lengths)}")
    indices = [track.index for track in flight.tracks]
    if len(set(indices)) != len(indices) or not all(0 <= index < 255 for index in indices):
        raise StreamError(f"vehicle indices must be distinct and in 0..254 (system ids 1..255), got {indices}")
    unknown = sorted({event.vehicle for event in flight.events if event.vehicle is not None and event.vehicle not in indices})
    if unknown:
        raise StreamError(f"events name vehicles {unknown} that have no track")
    kinds = sorted({event.kind for event in flight.events if event.kind not in EVENT_KINDS})
    if kinds:
        raise StreamError(f"unknown event kinds {kinds}; expected one of {list(EVENT_KINDS)}")
    if not flight.cell_size_m > 0:
        raise StreamError(f"cell_size_m must be positive, got {flight.cell_size_m}")
    return flight


class Encoders:
    """One pymavlink encoder per (system, component), kept for a whole link so sequence numbers never reset."""

    def __init__(self) -> None:
        self._by_source: dict[tuple[int, int], Any] = {}

    def encoder(self, system: int, component: int):
        key = (system, component)
        if key not in self._by_source:
            self._by_source[key] = mavlink.MAVLink(_FrameCapture(), srcSystem=system, srcComponent=component)
        return self._by_source[key]

    def encode(self, system: int, component: int, message) -> bytes:
        encoder = self.encoder(system, component)
        encoder.send(message)  # send() stamps the sequence number and advances it
        return encoder.file.last

    def sources(self) -> list[tuple[int, int]]:
        return sorted(self._by_source)


class _FrameCapture:
    """The 'file' a pymavlink encoder writes to: keeps the frame just encoded."""

    last = b""

    def write(self, data: bytes) -> None:
        self.last = bytes(data)


def _ticks(start_us: int, end_us: int, rate_hz: float, inclusive: bool = False) -> Iterator[int]:
    period = MICROS / rate_hz
    k = 0
    while True:
        time_us = start_us + round(k * period)
        if time_us > end_us or (time_us == end_us and not inclusive):
            return
        yield time_us
        k += 1


def _heartbeat_times(timeline: VehicleTimeline, rate_hz: float) -> list[int]:
    # Periodic within each phase, restarting at every mode or arming change so a change is reported at once.
    times: list[int] = []
    for phase in timeline.phases()[:-1]:
        times.extend(_ticks(phase.start_us, phase.end_us, rate_hz))
    times.append(timeline.end_us)
    return sorted(set(times))


def _statustext_chunks(text: str) -> list[bytes]:
    data = text.encode("utf-8", "replace")
    if len(data) <= STATUSTEXT_BYTES:
        return [data]
    return [data[i:i + STATUSTEXT_BYTES] for i in range(0, len(data), STATUSTEXT_BYTES)]


def _events_for(track: VehicleTrack, events: Iterable[SwarmEvent]) -> list[SwarmEvent]:
    # A swarm-wide event (vehicle None) is committed by every replica, so every onboard computer reports it.
    return [event for event in events if event.vehicle is None or event.vehicle == track.index]


# Messages within one instant go out in this order: state first, then commands, then text.
_ORDER_HEARTBEAT, _ORDER_POSITION, _ORDER_SETPOINT, _ORDER_TEXT = 0, 1, 2, 3
# Telemetry at one instant: after LOCAL_POSITION_NED (n = 0), in this order.
_TELEMETRY_ORDER = {name: n for n, name in enumerate(PX4_NORMAL_RATES_HZ, start=1)}


def _vehicle_schedule(timeline: VehicleTimeline, events: Iterable[SwarmEvent], text_ids: Iterator[int]) -> list[tuple]:
    """(time_us, component, order, n, message builder args) for one vehicle, sorted."""
    settings = timeline.settings
    onboard = settings.onboard_component
    schedule: list[tuple] = []
    for time_us in _heartbeat_times(timeline, settings.heartbeat_rate_hz):
        schedule.append((time_us, VEHICLE_COMPONENT, _ORDER_HEARTBEAT, 0, ("vehicle_heartbeat",)))
        schedule.append((time_us, onboard, _ORDER_HEARTBEAT, 0, ("onboard_heartbeat",)))
    for time_us in _ticks(0, timeline.end_us, settings.position_rate_hz, inclusive=True):
        schedule.append((time_us, VEHICLE_COMPONENT, _ORDER_POSITION, 0, ("position",)))
    for name, rate in settings.telemetry_rates_hz:
        for time_us in _ticks(0, timeline.end_us, rate, inclusive=True):
            schedule.append((time_us, VEHICLE_COMPONENT, _ORDER_POSITION, _TELEMETRY_ORDER[name], (name,)))
    for time_us in _ticks(timeline.setpoint_start_us, timeline.land_start_us, settings.setpoint_rate_hz):
        schedule.append((time_us, onboard, _ORDER_SETPOINT, 0, ("setpoint",)))
    for n, event in enumerate(_events_for(timeline.track, events)):
        severity = EVENT_SEVERITY.get(event.kind, mavlink.MAV_SEVERITY_INFO)
        chunks = _statustext_chunks(event.text)
        text_id = next(text_ids) if len(chunks) > 1 else 0
        time_us = timeline.round_end_us(event.round)
        for chunk_seq, chunk in enumerate(chunks):
            schedule.append((time_us, onboard, _ORDER_TEXT, n * 256 + chunk_seq, ("text", severity, chunk, text_id, chunk_seq)))
    schedule.sort(key=lambda entry: entry[:4])
    return schedule


def _build(timeline: VehicleTimeline, time_us: int, time_boot_us: int, spec: tuple):
    kind = spec[0]
    time_boot_ms = (time_boot_us // 1000) & 0xFFFFFFFF
    if kind == "vehicle_heartbeat":
        phase = timeline.phase_at(time_us)
        base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if phase.armed else 0)
        status = mavlink.MAV_STATE_ACTIVE if phase.armed else mavlink.MAV_STATE_STANDBY
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base_mode, phase.px4_mode, status, 3)
    if kind == "onboard_heartbeat":
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3)
    if kind == "position":
        return mavlink.MAVLink_local_position_ned_message(time_boot_ms, *timeline.position_at(time_us))
    if kind == "setpoint":
        x, y, z = timeline.setpoint_at(time_us)
        return mavlink.MAVLink_set_position_target_local_ned_message(
            time_boot_ms, system_id(timeline.track.index), VEHICLE_COMPONENT, mavlink.MAV_FRAME_LOCAL_NED,
            POSITION_ONLY_TYPE_MASK, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0)
    if kind in _TELEMETRY_ORDER:
        return telemetry_message(kind, timeline, time_us, time_boot_us)
    _, severity, chunk, text_id, chunk_seq = spec
    return mavlink.MAVLink_statustext_message(severity, chunk, text_id, chunk_seq)


def _degrees_e7(degrees: float) -> int:
    return round(degrees * 1e7)


def home_position_message(home: Home, time_boot_us: int):
    """HOME_POSITION: the start cell, which is also the local NED origin (x = y = z = 0), level."""
    return mavlink.MAVLink_home_position_message(
        _degrees_e7(home.latitude), _degrees_e7(home.longitude), round(home.altitude_amsl_m * 1000), 0.0, 0.0, 0.0,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, time_boot_us)


def telemetry_message(kind: str, timeline: VehicleTimeline, time_us: int, time_boot_us: int):
    """The vehicle's `kind` message (a key of PX4_NORMAL_RATES_HZ) at `time_us` of its flight."""
    time_boot_ms = (time_boot_us // 1000) & 0xFFFFFFFF
    if kind == "HOME_POSITION":
        return home_position_message(timeline.settings.home, time_boot_us)
    if kind == "EXTENDED_SYS_STATE":
        return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, timeline.landed_state_at(time_us))
    if kind in ("SYS_STATUS", "BATTERY_STATUS"):
        battery = timeline.battery_at(time_us)
        millivolts, centiamps = round(battery.voltage_v * 1000), round(battery.current_a * 100)
        if kind == "SYS_STATUS":
            return mavlink.MAVLink_sys_status_message(
                SENSORS_HEALTHY, SENSORS_HEALTHY, SENSORS_HEALTHY, 250, millivolts, centiamps, battery.remaining_percent,
                0, 0, 0, 0, 0, 0)
        cells = timeline.settings.battery.cells
        voltages = [round(millivolts / cells)] * min(cells, 10) + [UNKNOWN_U16] * (10 - min(cells, 10))
        seconds_left = round(battery.remaining * timeline.settings.battery.capacity_mah * 3.6 / battery.current_a) if battery.current_a else 0
        charge = mavlink.MAV_BATTERY_CHARGE_STATE_OK if battery.remaining > 0.15 else mavlink.MAV_BATTERY_CHARGE_STATE_LOW
        return mavlink.MAVLink_battery_status_message(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, UNKNOWN_I16, voltages, centiamps,
            round(battery.consumed_mah), -1, battery.remaining_percent, seconds_left, charge)
    heading = timeline.heading_at(time_us)
    if kind == "ATTITUDE":
        return mavlink.MAVLink_attitude_message(time_boot_ms, 0.0, 0.0, heading, 0.0, 0.0, 0.0)
    _, _, _, vn, ve, vd = timeline.position_at(time_us)
    latitude, longitude, altitude_amsl, altitude_relative = timeline.global_position_at(time_us)
    heading_cdeg = round(math.degrees(heading) * 100) % 36000
    if kind == "GLOBAL_POSITION_INT":
        return mavlink.MAVLink_global_position_int_message(
            time_boot_ms, _degrees_e7(latitude), _degrees_e7(longitude), round(altitude_amsl * 1000),
            round(altitude_relative * 1000), round(vn * 100), round(ve * 100), round(vd * 100), heading_cdeg)
    ground_speed = math.hypot(vn, ve)
    course = round(math.degrees(math.atan2(ve, vn)) * 100) % 36000 if ground_speed > 0 else UNKNOWN_U16
    return mavlink.MAVLink_gps_raw_int_message(
        time_boot_us, mavlink.GPS_FIX_TYPE_3D_FIX, _degrees_e7(latitude), _degrees_e7(longitude), round(altitude_amsl * 1000),
        GPS_HDOP_CENTI, GPS_VDOP_CENTI, round(ground_speed * 100), course, GPS_SATELLITES,
        round(altitude_amsl * 1000), GPS_H_ACC_MM, GPS_V_ACC_MM, GPS_VEL_ACC_MM_S, 0, 0)


def flight_packets(
    flight: Flight,
    settings: StreamSettings = StreamSettings(),
    encoders: Encoders | None = None,
    start_us: int = 0,
) -> Iterator[Packet]:
    """Every vehicle's packets, merged in time order (ties: by system, component, message order).

    Pass the same `encoders` and a later `start_us` to continue a link with a further flight:
    sequence numbers and boot times then carry on instead of restarting.
    """
    validate_flight(flight)
    settings.validate()
    encoders = encoders or Encoders()
    text_ids = iter(range(1, 1 << 16))  # STATUSTEXT chunk ids, unique within this flight
    per_vehicle = []
    for track in sorted(flight.tracks, key=lambda track: track.index):
        timeline = VehicleTimeline.of(track, flight, settings)
        system = system_id(track.index)
        schedule = _vehicle_schedule(timeline, flight.events, text_ids)
        per_vehicle.append([(time_us, system, component, order, n, timeline, spec)
                            for time_us, component, order, n, spec in schedule])
    for time_us, system, component, _order, _n, timeline, spec in heapq.merge(*per_vehicle, key=lambda entry: entry[:5]):
        message = _build(timeline, time_us, start_us + time_us, spec)
        yield Packet(start_us + time_us, system, component, message.get_type(), encoders.encode(system, component, message))
