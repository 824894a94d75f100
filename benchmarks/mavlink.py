"""MAVLink and ULog output cost as JSON lines: messages and bytes per vehicle-minute by type, ULog bytes per vehicle-minute,
seconds to write the .tlog and .ulg files of one trial (the baseline) and of the whole replication."""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from collections import Counter

import pymavlink

# benchmarks/swarm.py would shadow the swarm package: drop this file's directory from the import path.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

from swarm.mavlink.example import example_flight  # noqa: E402
from swarm.mavlink.sinks import write_tlog  # noqa: E402
from swarm.mavlink.streams import ONBOARD_COMPONENT, StreamSettings, flight_duration_us, flight_packets  # noqa: E402
from swarm.mavlink.ulog import vehicle_ulog, write_ulogs  # noqa: E402
from swarm.mavlink.vehicle import vehicle_parameters  # noqa: E402


def trial_flight(vehicles: int, rounds: int, seed: int = 0):
    # The paper's setting: 20 m x 20 m at 1 m cells, one strip per UAV; `seed` varies the length a little, as trials do.
    return example_flight(vehicles=vehicles, width=20, strip_rows=max(1, 20 // vehicles), rounds=rounds + seed % 7 - 3,
                          byzantine=None)


def rates(vehicles: int, rounds: int) -> dict:
    flight = trial_flight(vehicles, rounds, seed=3)  # seed 3: exactly `rounds` rounds
    settings = StreamSettings()
    minutes = flight_duration_us(flight, settings) / 60e6
    counts: Counter = Counter()
    sizes: Counter = Counter()
    for packet in flight_packets(flight, settings):
        component = "vehicle" if packet.component == 1 else "onboard" if packet.component == ONBOARD_COMPONENT else "other"
        counts[(component, packet.name)] += 1
        sizes[(component, packet.name)] += len(packet.data)
    per_vehicle_minute = {f"{component}.{name}": round(count / vehicles / minutes, 1)
                          for (component, name), count in sorted(counts.items())}
    bytes_by_type = {f"{component}.{name}": round(size / vehicles / minutes, 1) for (component, name), size in sorted(sizes.items())}
    ulog_bytes = sum(len(vehicle_ulog(track, flight, settings, vehicle_parameters(track.index + 1, settings))) for track in flight.tracks)
    return {
        "figure": "per_vehicle_per_minute", "vehicles": vehicles, "rounds": flight.rounds,
        "flight_minutes": round(minutes, 3),
        "messages": round(sum(counts.values()) / vehicles / minutes, 1),
        "bytes": round(sum(sizes.values()) / vehicles / minutes, 1),
        "tlog_bytes_with_timestamps": round((sum(sizes.values()) + 8 * sum(counts.values())) / vehicles / minutes, 1),
        "messages_by_type": per_vehicle_minute,
        "bytes_by_type": bytes_by_type,
        "ulog_bytes_per_vehicle_minute": round(ulog_bytes / vehicles / minutes, 1),
    }


def write_time(trials: int, vehicles: int, rounds: int) -> dict:
    """Seconds to write every trial's .tlog, then every trial's .ulg files, as `trials --mavlink DIR --ulog DIR` does."""
    settings = StreamSettings()
    flights = [trial_flight(vehicles, rounds, seed) for seed in range(trials)]
    directory = tempfile.mkdtemp(prefix="mavlink-bench-")
    try:
        started, cpu_started = time.perf_counter(), time.process_time()
        packets = tlog_bytes = 0
        for i, flight in enumerate(flights):
            tally = write_tlog(os.path.join(directory, f"trial-{i:03d}.tlog"), flight_packets(flight, settings), settings.epoch_us)
            packets += tally.total_packets
            tlog_bytes += tally.total_bytes + 8 * tally.total_packets
        tlog_seconds, tlog_cpu = time.perf_counter() - started, time.process_time() - cpu_started
        started, cpu_started = time.perf_counter(), time.process_time()
        ulog_files = ulog_bytes = 0
        for i, flight in enumerate(flights):
            paths = write_ulogs(os.path.join(directory, "ulog"), flight, f"trial-{i:03d}", settings,
                                lambda system: vehicle_parameters(system, settings))
            ulog_files += len(paths)
            ulog_bytes += sum(os.path.getsize(path) for path in paths)
        ulog_seconds, ulog_cpu = time.perf_counter() - started, time.process_time() - cpu_started
    finally:
        shutil.rmtree(directory)
    return {"figure": "write_seconds", "trials": trials, "vehicles": vehicles, "rounds": rounds,
            "tlog_seconds": round(tlog_seconds, 3), "tlog_cpu_seconds": round(tlog_cpu, 3), "packets": packets, "tlog_bytes": tlog_bytes,
            "microseconds_per_packet": round(tlog_seconds / packets * 1e6, 2),
            "ulog_seconds": round(ulog_seconds, 3), "ulog_cpu_seconds": round(ulog_cpu, 3), "ulog_files": ulog_files,
            "ulog_bytes": ulog_bytes}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--vehicles", type=int, default=4, help="UAVs per trial (default 4, the paper's n)")
    parser.add_argument("--rounds", type=int, default=300, help="rounds per trial (default 300)")
    parser.add_argument("--trials", type=int, default=180, help="trials of the replication (default 180 = 3 situations x 2 environments x 30)")
    args = parser.parse_args()
    print(json.dumps({"figure": "environment", "python": platform.python_version(), "pymavlink": getattr(pymavlink, "__version__", "?"),
                      "machine": platform.machine()}))
    print(json.dumps(rates(args.vehicles, args.rounds)))
    print(json.dumps(write_time(1, args.vehicles, args.rounds)))
    print(json.dumps(write_time(args.trials, args.vehicles, args.rounds)))


if __name__ == "__main__":
    main()
