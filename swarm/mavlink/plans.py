"""QGroundControl .plan files: each vehicle's path as global-frame waypoints around a home, and a validator."""

from __future__ import annotations

import json
import math
import os
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from .flight import Flight, VehicleTrack
from .geo import DEFAULT_HOME, Home, HomeError, local_to_global
from .streams import StreamError, cell_to_ned, system_id, validate_flight


def _simple_item(jump_id: int, command: int, latitude: float, longitude: float, altitude_m: float, param1: float = 0) -> dict:
    # params follow MISSION_ITEM param1..7; yaw (param4) null = keep heading, as QGroundControl writes NaN
    return {
        "AMSLAltAboveTerrain": None,
        "Altitude": altitude_m,
        "AltitudeMode": 1,  # relative to home
        "autoContinue": True,
        "command": command,
        "doJumpId": jump_id,
        "frame": mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        "params": [param1, 0, 0, None, round(latitude, 8), round(longitude, 8), altitude_m],
        "type": "SimpleItem",
    }


def path_cells(track: VehicleTrack) -> list[tuple[int, int]]:
    """The track with consecutive repeats dropped: a vehicle waiting on a cell is one waypoint."""
    cells: list[tuple[int, int]] = []
    for cell in track.cells:
        if not cells or cells[-1] != cell:
            cells.append(tuple(cell))
    return cells


def vehicle_plan(track: VehicleTrack, flight: Flight, home: Home = DEFAULT_HOME, altitude_m: float = 10.0,
                 cruise_speed_m_s: float = 1.0) -> dict[str, Any]:
    """One vehicle's flight as a QGroundControl plan: takeoff over its start, a waypoint per cell, land on its last."""
    try:
        home.validate()
    except HomeError as error:
        raise StreamError(str(error)) from None
    if not altitude_m > 0:
        raise StreamError(f"altitude_m must be positive, got {altitude_m}")
    points = [local_to_global(*cell_to_ned(cell, flight), home) for cell in path_cells(track)]
    items = [_simple_item(1, mavlink.MAV_CMD_NAV_TAKEOFF, *points[0], altitude_m)]
    items += [_simple_item(len(items) + 1 + i, mavlink.MAV_CMD_NAV_WAYPOINT, *point, altitude_m) for i, point in enumerate(points[1:])]
    items.append(_simple_item(len(items) + 1, mavlink.MAV_CMD_NAV_LAND, *points[-1], 0))
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": mavlink.MAV_AUTOPILOT_PX4,
            "vehicleType": mavlink.MAV_TYPE_QUADROTOR,
            "cruiseSpeed": cruise_speed_m_s,
            "hoverSpeed": cruise_speed_m_s,
            "globalPlanAltitudeMode": 1,
            "plannedHomePosition": [home.latitude, home.longitude, home.altitude_amsl_m],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }


def write_plans(directory: str | os.PathLike, flight: Flight, name: str = "flight", home: Home = DEFAULT_HOME,
                altitude_m: float = 10.0, cruise_speed_m_s: float = 1.0) -> list[str]:
    """One `<name>-vehicle<system id>.plan` per vehicle; returns the paths written."""
    validate_flight(flight)
    os.makedirs(directory, exist_ok=True)
    paths = []
    for track in sorted(flight.tracks, key=lambda track: track.index):
        plan = vehicle_plan(track, flight, home, altitude_m, cruise_speed_m_s)
        problems = plan_problems(plan)
        if problems:  # a bug of ours, not of the input: say so loudly
            raise AssertionError(f"generated plan is invalid: {problems}")
        path = os.path.join(os.fspath(directory), f"{name}-vehicle{system_id(track.index)}.plan")
        with open(path, "w") as handle:
            json.dump(plan, handle, indent=2, allow_nan=False)
            handle.write("\n")
        paths.append(path)
    return paths


# --- validation against the structure documented by QGroundControl (dev guide, "Plan File Format") ---

_NUMBER = (int, float)
_GLOBAL_FRAMES = {
    mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}
_NAV_COMMANDS_WITH_POSITION = {mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_LAND}


def _is_number(value: Any) -> bool:
    return isinstance(value, _NUMBER) and not isinstance(value, bool) and math.isfinite(value)


def _require(problems: list[str], where: str, document: Any, key: str, check, expected: str) -> Any:
    if not isinstance(document, dict) or key not in document:
        problems.append(f"{where}: missing {key!r}")
        return None
    value = document[key]
    if not check(value):
        problems.append(f"{where}.{key}: expected {expected}, got {value!r}")
    return value


def _simple_item_problems(item: Any, where: str, problems: list[str]) -> None:
    _require(problems, where, item, "type", lambda v: v == "SimpleItem", '"SimpleItem"')
    _require(problems, where, item, "autoContinue", lambda v: isinstance(v, bool), "a boolean")
    command = _require(problems, where, item, "command", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0,
                       "a MAV_CMD number")
    _require(problems, where, item, "doJumpId", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1,
             "a positive integer")
    frame = _require(problems, where, item, "frame", lambda v: isinstance(v, int) and not isinstance(v, bool), "a MAV_FRAME number")
    params = _require(problems, where, item, "params",
                      lambda v: isinstance(v, list) and len(v) == 7 and all(p is None or _is_number(p) for p in v),
                      "7 numbers or nulls (MISSION_ITEM param1..7)")
    if command in _NAV_COMMANDS_WITH_POSITION and isinstance(params, list) and len(params) == 7:
        if frame not in _GLOBAL_FRAMES:
            problems.append(f"{where}.frame: PX4 missions take global frames only, got {frame!r}")
        latitude, longitude = params[4], params[5]
        if not (_is_number(latitude) and -90 <= latitude <= 90 and _is_number(longitude) and -180 <= longitude <= 180):
            problems.append(f"{where}.params: latitude, longitude ({latitude!r}, {longitude!r}) out of range")
        if not _is_number(params[6]):
            problems.append(f"{where}.params: altitude {params[6]!r} is not a number")


def plan_problems(plan: Any) -> list[str]:
    """Every way `plan` departs from the QGroundControl .plan structure; empty when it is valid."""
    problems: list[str] = []
    if not isinstance(plan, dict):
        return [f"plan: expected a JSON object, got {type(plan).__name__}"]
    _require(problems, "plan", plan, "fileType", lambda v: v == "Plan", '"Plan"')
    _require(problems, "plan", plan, "version", lambda v: v == 1, "1")
    _require(problems, "plan", plan, "groundStation", lambda v: isinstance(v, str) and v != "", "a non-empty string")
    mission = _require(problems, "plan", plan, "mission", lambda v: isinstance(v, dict), "an object")
    if isinstance(mission, dict):
        _require(problems, "mission", mission, "version", lambda v: v == 2, "2")
        _require(problems, "mission", mission, "firmwareType", lambda v: isinstance(v, int) and not isinstance(v, bool),
                 "a MAV_AUTOPILOT number")
        _require(problems, "mission", mission, "vehicleType", lambda v: isinstance(v, int) and not isinstance(v, bool),
                 "a MAV_TYPE number")
        _require(problems, "mission", mission, "cruiseSpeed", lambda v: _is_number(v) and v > 0, "a positive number")
        _require(problems, "mission", mission, "hoverSpeed", lambda v: _is_number(v) and v > 0, "a positive number")
        _require(problems, "mission", mission, "plannedHomePosition",
                 lambda v: isinstance(v, list) and len(v) == 3 and all(_is_number(x) for x in v)
                 and -90 <= v[0] <= 90 and -180 <= v[1] <= 180, "[latitude, longitude, altitude]")
        items = _require(problems, "mission", mission, "items", lambda v: isinstance(v, list) and len(v) >= 1,
                         "a non-empty list")
        if isinstance(items, list):
            jump_ids = []
            for i, item in enumerate(items):
                where = f"mission.items[{i}]"
                if isinstance(item, dict) and item.get("type") == "ComplexItem":
                    continue  # survey patterns etc.: not produced here, accepted as QGroundControl does
                _simple_item_problems(item, where, problems)
                if isinstance(item, dict):
                    jump_ids.append(item.get("doJumpId"))
            if len(set(jump_ids)) != len(jump_ids):
                problems.append("mission.items: doJumpId values are not unique")
    for section, list_key in (("geoFence", "polygons"), ("rallyPoints", "points")):
        if section in plan:  # optional, but when present they carry a version and their lists
            value = plan[section]
            if not isinstance(value, dict):
                problems.append(f"plan.{section}: expected an object, got {value!r}")
                continue
            _require(problems, section, value, "version", lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer")
            _require(problems, section, value, list_key, lambda v: isinstance(v, list), "a list")
    return problems
