"""`hotswarm mavlink`: fly an example swarm to MAVLink (demo) and check a .tlog read back with pymavlink (inspect).

Also what the MAVLink flags of every command that flies swarms ask for: `emit_flights(args, flights)`
writes or sends it (the flags themselves are in _mavlink_flags.py, light to import).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import re
import tempfile

from swarm.mavlink.example import example_flight
from swarm.mavlink.flight import Flight
from swarm.mavlink.geo import Home, HomeError
from swarm.mavlink.plans import write_plans
from swarm.mavlink.sinks import GROUND_STATION_PORT, OFFBOARD_BASE_PORT, SinkError, Tally, UdpTarget, send_udp, write_tlog
from swarm.mavlink.streams import Encoders, StreamError, StreamSettings, flight_duration_us, flight_packets, system_id
from swarm.mavlink.ulog import write_ulogs
from swarm.mavlink.vehicle import LinkStats, LiveVehicles, vehicle_parameters

from ..exits import EXIT_OK, EXIT_VIOLATION, UsageError
from ._mavlink_flags import add_mavlink_arguments, wants_mavlink
from .common import positive

_FLIGHT_GAP_US = 1_000_000  # between consecutive flights on one live link
_SCHEME = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]+):")  # two letters at least, so C:\ stays a path


def register(subparsers) -> None:
    parser = subparsers.add_parser("mavlink", help="PX4-style MAVLink output: demo flight, .tlog inspection")
    actions = parser.add_subparsers(dest="mavlink_command", metavar="ACTION", required=True)

    demo = actions.add_parser("demo", help="fly an example swarm (one Byzantine UAV) to a .tlog, UDP and/or .plan files")
    demo.add_argument("--out", metavar="DIR", help="write DIR/demo.tlog, DIR/plans/*.plan and DIR/ulog/*.ulg (unless --mavlink/--plan/--ulog say otherwise)")
    demo.add_argument("--vehicles", type=int, default=3, help="number of UAVs (default 3)")
    demo.add_argument("--rounds", type=int, default=None, help="rounds to fly (default: one sweep of each strip)")
    add_mavlink_arguments(demo)
    demo.set_defaults(handler=handle_demo)

    inspect = actions.add_parser("inspect", help="per-source message counts, rates, sequence continuity and PX4 modes of a .tlog")
    inspect.add_argument("tlog", metavar="FILE.tlog")
    inspect.add_argument("--json", action="store_true", help="print the report as JSON")
    inspect.set_defaults(handler=handle_inspect)


def handle_demo(args: argparse.Namespace) -> int:
    vehicles = positive("--vehicles", args.vehicles)
    if vehicles > 254:
        raise UsageError(f"--vehicles must be at most 254 (MAVLink system ids), got {vehicles}")
    rounds = None if args.rounds is None else positive("--rounds", args.rounds)
    if args.out is not None:
        if args.mavlink is None:
            args.mavlink = "tlog:" + os.path.join(args.out, "demo.tlog")
        if args.mavlink_plan is None:
            args.mavlink_plan = os.path.join(args.out, "plans")
        if args.mavlink_ulog is None:
            args.mavlink_ulog = os.path.join(args.out, "ulog")
    if args.mavlink is None and args.mavlink_plan is None and args.mavlink_ulog is None:
        raise UsageError("nothing to do: give --out DIR, --mavlink SPEC, --plan DIR or --ulog DIR")
    flight = example_flight(vehicles=vehicles, rounds=rounds, byzantine=2 if vehicles > 2 else None)
    summary = emit_flights(args, [flight], ["demo"])
    print(f"example flight: {vehicles} UAVs, {flight.rounds} rounds, {len(flight.events)} swarm events")
    print(summary)
    return EXIT_OK


def handle_inspect(args: argparse.Namespace) -> int:
    from swarm.mavlink.report import read_tlog  # imports pymavlink.mavutil: only when inspecting

    if not os.path.isfile(args.tlog):
        raise UsageError(f"no such file: {args.tlog}")
    report = read_tlog(args.tlog)
    if not report.sources:
        raise UsageError(f"{args.tlog}: no MAVLink packets found")
    broken = report.bad_data > 0 or any(source.sequence_breaks for source in report.sources.values())
    if args.json:
        print(json.dumps(report.summary(), indent=2))
        return EXIT_VIOLATION if broken else EXIT_OK
    print(f"{args.tlog}: {sum(s.total for s in report.sources.values())} messages from {len(report.sources)} sources"
          + (f", {report.bad_data} unparsable" if report.bad_data else ""))
    for (system, component), source in sorted(report.sources.items()):
        rates = ", ".join(f"{kind} {source.counts[kind]} ({source.rate_hz(kind):.2f} Hz)" for kind in sorted(source.counts))
        sequence = "continuous" if source.sequence_breaks == 0 else f"{source.sequence_breaks} break{'s' * (source.sequence_breaks != 1)}"
        print(f"  system {system} component {component}: {source.total} msgs over {source.duration_s:.1f} s, seq {sequence}")
        print(f"    {rates}")
        if source.modes:
            armed = " ".join(f"{'armed' if on else 'disarmed'}@{t - source.first_s:.1f}s" for t, on in source.armed_changes)
            print(f"    modes: {' -> '.join(source.modes)}; {armed}")
    return EXIT_VIOLATION if broken else EXIT_OK

# ----------------------------------------------------------------------------- what the MAVLink flags of any command ask for


def _parse_home(text: str | None) -> Home:
    if text is None:
        return Home()
    parts = text.split(",")
    try:
        values = [float(part) for part in parts]
    except ValueError:
        raise UsageError(f"--home expects LAT,LON[,ALT] in degrees and metres, got {text!r}") from None
    if len(values) not in (2, 3):
        raise UsageError(f"--home expects LAT,LON[,ALT], got {text!r}")
    try:
        return Home(*values).validate()
    except HomeError as error:
        raise UsageError(f"--home: {error}") from None


def _settings(args: argparse.Namespace) -> StreamSettings:
    home = _parse_home(getattr(args, "mavlink_home", None))
    try:
        return StreamSettings(round_seconds=getattr(args, "mavlink_round_seconds", None),
                              altitude_m=getattr(args, "mavlink_altitude", 10.0), home=home).validate()
    except StreamError as error:
        raise UsageError(f"MAVLink settings: {error}") from None


def _with_cell_size(args: argparse.Namespace, flights: list[Flight]) -> list[Flight]:
    cell_size = getattr(args, "mavlink_cell_size", None)
    if cell_size is None:
        return flights
    if not (math.isfinite(cell_size) and cell_size > 0):
        raise UsageError(f"--cell-size must be a positive number of metres, got {cell_size}")
    return [dataclasses.replace(flight, cell_size_m=cell_size) for flight in flights]


def parse_udp_spec(rest: str, allow_remote: bool, gcs_port: int) -> UdpTarget:
    """HOST, HOST:PORT, [IPv6], [IPv6]:PORT."""
    match = re.fullmatch(r"\[([^\]]+)\](?::(\d+))?|([^:\[\]]+)(?::(\d+))?", rest)
    if not match:
        raise UsageError(f"--mavlink udp: expects udp:HOST[:PORT], got udp:{rest}")
    host = match.group(1) or match.group(3)
    port = match.group(2) or match.group(4)
    target = UdpTarget(host, int(port) if port else OFFBOARD_BASE_PORT, gcs_port, allow_remote)
    if not 0 <= gcs_port < 65536:
        raise UsageError(f"--gcs-port must be in 0..65535, got {gcs_port}")
    return target


def _default_names(flights: list[Flight]) -> list[str]:
    return ["flight"] if len(flights) == 1 else [f"trial-{i:03d}" for i in range(len(flights))]


def _check_names(names: list[str], flights: list[Flight]) -> list[str]:
    if len(names) != len(flights):
        raise UsageError(f"{len(names)} names for {len(flights)} flights")
    for name in names:
        if not name or os.sep in name or name in (".", "..") or (os.altsep and os.altsep in name):
            raise UsageError(f"flight name {name!r} cannot be used in a file name")
    if len(set(names)) != len(names):
        raise UsageError("flight names must be unique")
    return names


def _tlog_paths(spec_path: str, names: list[str]) -> list[str]:
    if len(names) == 1:
        return [spec_path]
    stem, extension = os.path.splitext(spec_path)
    return [f"{stem}-{name}{extension or '.tlog'}" for name in names]


def _describe(tally: Tally, flights: int, vehicles: int) -> str:
    return (f"{flights} flight{'s' * (flights != 1)}, {vehicles} vehicle{'s' * (vehicles != 1)}, "
            f"{tally.total_packets} packets, {tally.total_bytes} bytes")


def emit_flights(args: argparse.Namespace, flights: list[Flight], names: list[str] | None = None) -> str:
    """Write or send what the MAVLink flags ask for; returns a one-line summary ('' when no flag asked for output).

    Every flag is checked before anything is written or sent: bad input writes nothing.
    """
    if not wants_mavlink(args):
        return ""
    spec = getattr(args, "mavlink", None)
    plan_directory = getattr(args, "mavlink_plan", None)
    ulog_directory = getattr(args, "mavlink_ulog", None)
    flights = list(flights)
    if not flights:
        raise UsageError("no flights to write as MAVLink")
    names = _check_names(list(names) if names is not None else _default_names(flights), flights)
    settings = _settings(args)
    flights = _with_cell_size(args, flights)
    if spec is not None and (_SCHEME.match(spec) or [""])[0].lower() == "udp:":
        _udp_target(args, spec[len("udp:"):], flights)
    for flag, directory in (("--plan", plan_directory), ("--ulog", ulog_directory)):
        if directory is not None:
            _check_writable_directory(flag, directory)
    parts: list[str] = []
    try:
        if spec is not None:
            parts.append(_emit_stream(args, spec, flights, names, settings))
        if plan_directory is not None:
            count = sum(len(write_plans(plan_directory, flight, name, settings.home, settings.altitude_m))
                        for flight, name in zip(flights, names))
            parts.append(f"{count} .plan files in {plan_directory}")
        if ulog_directory is not None:
            paths = [path for flight, name in zip(flights, names)
                     for path in write_ulogs(ulog_directory, flight, name, settings, lambda system: vehicle_parameters(system, settings))]
            parts.append(f"{len(paths)} .ulg files ({sum(os.path.getsize(path) for path in paths)} bytes) in {ulog_directory}")
    except (StreamError, SinkError) as error:
        raise UsageError(f"MAVLink: {error}") from None
    except OSError as error:
        raise UsageError(f"MAVLink output: {error.strerror or error} ({error.filename or spec})") from None
    return "MAVLink: " + "; ".join(parts)


def _check_writable_directory(flag: str, directory: str) -> None:
    """DIR exists as a folder we can write, or can be made in one; probed with a file created and removed at once."""
    path = os.path.abspath(directory)
    existing = path
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise UsageError(f"{flag} {directory}: {existing} is not a folder")
    try:
        handle, probe = tempfile.mkstemp(dir=existing, prefix=".hotswarm-write-probe-")
        os.close(handle)
        os.unlink(probe)
    except OSError as error:
        raise UsageError(f"{flag} {directory}: folder {existing} is not writable ({error.strerror or error})") from None


def _emit_stream(args: argparse.Namespace, spec: str, flights: list[Flight], names: list[str], settings: StreamSettings) -> str:
    scheme = _SCHEME.match(spec)
    kind = scheme.group(1).lower() if scheme else None
    if kind == "udp":
        return _emit_udp(args, spec[len("udp:"):], flights, settings)
    if kind == "tlog":
        path = spec[len("tlog:"):]
        if not path:
            raise UsageError("--mavlink tlog: needs a path, e.g. tlog:out/flight.tlog")
        paths = _tlog_paths(path, names)
    elif kind is not None:
        raise UsageError(f"--mavlink: unknown scheme {kind!r} in {spec!r}; use DIR, tlog:PATH or udp:HOST[:PORT]")
    else:
        if os.path.isfile(spec):
            raise UsageError(f"--mavlink {spec}: is a file; give a directory, or tlog:{spec} to write a .tlog")
        paths = [os.path.join(spec, f"{name}.tlog") for name in names]
    total = Tally()
    for flight, path in zip(flights, paths):
        total.merge(write_tlog(path, flight_packets(flight, settings), settings.epoch_us))
    where = paths[0] if len(paths) == 1 else f"{len(paths)} .tlog files ({paths[0]} ...)"
    return f"{_describe(total, len(flights), max(len(f.tracks) for f in flights))} -> {where}"


def _udp_target(args: argparse.Namespace, rest: str, flights: list[Flight]) -> UdpTarget:
    target = parse_udp_spec(rest, getattr(args, "mavlink_allow_remote", False),
                            getattr(args, "mavlink_gcs_port", GROUND_STATION_PORT))
    systems = sorted({system_id(track.index) for flight in flights for track in flight.tracks})
    try:
        return target.check(systems)
    except SinkError as error:
        raise UsageError(f"--mavlink: {error}") from None


def _emit_udp(args: argparse.Namespace, rest: str, flights: list[Flight], settings: StreamSettings) -> str:
    target = _udp_target(args, rest, flights)
    systems = sorted({system_id(track.index) for flight in flights for track in flight.tracks})
    speed = getattr(args, "mavlink_speedup", None)
    if speed is None and getattr(args, "mavlink_realtime", False):
        speed = 1.0
    if speed is not None and not speed > 0:
        raise UsageError(f"--speedup must be positive, got {speed}")
    encoders = Encoders()  # shared by every flight and the answers: one link, so sequence numbers continue
    vehicles = LiveVehicles(encoders, settings)

    def packets():
        start_us = 0
        for flight in flights:
            vehicles.fly(flight)  # the mission a ground station downloads is this flight's
            yield from flight_packets(flight, settings, encoders, start_us)
            start_us += flight_duration_us(flight, settings) + _FLIGHT_GAP_US

    tally = send_udp(packets(), target, speed, vehicles=vehicles)
    ports = f"{target.vehicle_port(systems[0])}..{target.vehicle_port(systems[-1])}"
    gcs = f" and ground station {target.ground_station_port}" if target.ground_station_port else ""
    return f"{_describe(tally, len(flights), len(systems))} sent to {target.host} ports {ports}{gcs}{_describe_answers(vehicles.stats())}"


def _describe_answers(stats: LinkStats) -> str:
    if not (stats.received or stats.malformed or stats.foreign):
        return ""
    answered = ", ".join(f"{kind} {count}" for kind, count in sorted(stats.answered.items())) or "nothing"
    return (f"; received {sum(stats.received.values())} requests, answered {answered}; "
            f"ignored {stats.malformed} malformed and {stats.foreign} foreign packets")
