"""The MAVLink flags of every command that flies swarms, kept apart from mavlink.py so that adding
them costs no pymavlink import: `add_mavlink_arguments(parser)` adds them, `wants_mavlink(args)`
says whether any asks for output (then mavlink.emit_flights writes or sends it)."""

from __future__ import annotations

import argparse

from swarm.mavlink.sinks import GROUND_STATION_PORT


def wants_mavlink(args: argparse.Namespace) -> bool:
    return any(getattr(args, dest, None) is not None for dest in ("mavlink", "mavlink_plan", "mavlink_ulog"))


def add_mavlink_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("MAVLink output (PX4-style, MAVLink 2 common dialect)")
    group.add_argument(
        "--mavlink", metavar="SPEC", dest="mavlink",
        help="DIR (one .tlog per flight), tlog:PATH, or udp:HOST[:PORT] (vehicle i -> PORT+i, default 14540+i)")
    group.add_argument("--realtime", dest="mavlink_realtime", action="store_true",
                       help="pace udp: output in real time (default: as fast as possible)")
    group.add_argument("--speedup", dest="mavlink_speedup", type=float, default=None, metavar="X",
                       help="pace udp: output at X times real time (implies pacing)")
    group.add_argument("--gcs-port", dest="mavlink_gcs_port", type=int, default=GROUND_STATION_PORT, metavar="PORT",
                       help=f"udp: also send every vehicle to this ground station port (default {GROUND_STATION_PORT}; 0 = none)")
    group.add_argument("--allow-remote", dest="mavlink_allow_remote", action="store_true",
                       help="allow udp: to a host other than loopback")
    group.add_argument("--plan", dest="mavlink_plan", metavar="DIR", help="write a QGroundControl .plan per vehicle into DIR")
    group.add_argument("--ulog", dest="mavlink_ulog", metavar="DIR",
                       help="write a PX4 ULog (.ulg) per vehicle into DIR (pyulog, Flight Review)")
    group.add_argument("--round-seconds", dest="mavlink_round_seconds", type=float, default=None, metavar="S",
                       help="simulated duration of one round (default: 1 s per metre of cell)")
    group.add_argument("--altitude", dest="mavlink_altitude", type=float, default=10.0, metavar="M",
                       help="flight altitude above the start in metres (default 10)")
    group.add_argument("--home", dest="mavlink_home", default=None, metavar="LAT,LON[,ALT]",
                       help="global position of the start cell (telemetry, .plan and .ulg; default PX4 SITL's home "
                            "47.397742,8.545594,488)")
    group.add_argument("--cell-size", dest="mavlink_cell_size", type=float, default=None, metavar="M",
                       help="grid cell size in metres (default: the flight's, 1 m)")
