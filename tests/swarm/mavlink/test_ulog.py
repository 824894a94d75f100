"""ULog files read back by pyulog: PX4 topics that agree with the .tlog, events as logged messages, parameters."""

import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from pyulog import ULog

from swarm.mavlink.geo import Home
from swarm.mavlink.sinks import write_tlog
from swarm.mavlink.streams import StreamSettings, flight_packets
from swarm.mavlink.ulog import TOPICS, write_ulogs
from swarm.mavlink.vehicle import vehicle_parameters

HOME = Home(46.5, 7.25, 1200.0)
SETTINGS = StreamSettings(home=HOME)


@pytest.fixture(scope="module")
def written(tmp_path_factory, helpers):
    flight = helpers.make_flight()
    directory = tmp_path_factory.mktemp("ulog")
    paths = write_ulogs(directory, flight, "flight", SETTINGS, lambda system: vehicle_parameters(system, SETTINGS))
    write_tlog(directory / "flight.tlog", flight_packets(flight, SETTINGS), SETTINGS.epoch_us)
    return flight, directory, paths


def _installed(tool: str) -> str | None:
    """The console script `tool` of this interpreter's environment (an unactivated venv too), or on PATH."""
    beside = Path(sys.executable).parent / tool
    return str(beside) if beside.is_file() else shutil.which(tool)


def test_one_file_per_vehicle_with_the_px4_topics(written):
    flight, directory, paths = written
    assert [p.rsplit("/", 1)[-1] for p in paths] == ["flight-vehicle1.ulg", "flight-vehicle2.ulg", "flight-vehicle3.ulg"]
    for path in paths:
        log = ULog(path)
        assert not log.file_corruption
        names = {data.name for data in log.data_list}
        assert {"vehicle_local_position", "vehicle_global_position", "vehicle_status", "vehicle_attitude"} <= names
        assert names == {topic.name for topic in TOPICS}
        assert log.msg_info_dict["sys_name"] == "PX4"


def test_topics_are_logged_at_their_rates_from_boot_to_touchdown(written, helpers):
    flight, _, paths = written
    timeline = helpers.timelines(flight, SETTINGS)[1]
    log = ULog(paths[0])
    for topic in TOPICS:
        timestamps = log.get_dataset(topic.name).data["timestamp"]
        assert timestamps[0] == 0 and timestamps[-1] <= timeline.end_us
        assert len(timestamps) == math.floor(timeline.end_us / 1e6 * topic.rate_hz + 1e-9) + 1


def test_positions_agree_with_the_tlog(written, helpers):
    flight, directory, paths = written
    tlog = helpers.by_source(helpers.read_with_mavutil(str(directory / "flight.tlog")))
    for system, path in enumerate(paths, start=1):
        log = ULog(path)
        local = log.get_dataset("vehicle_local_position").data
        by_ms = {m.time_boot_ms: m for m in tlog[(system, 1)] if m.get_type() == "LOCAL_POSITION_NED"}
        for i in range(0, len(local["timestamp"]), 7):
            ned = by_ms[int(local["timestamp"][i]) // 1000]
            assert (local["x"][i], local["y"][i], local["z"][i]) == pytest.approx((ned.x, ned.y, ned.z), abs=1e-5)
        assert set(local["ref_lat"]) == {HOME.latitude} and set(local["ref_lon"]) == {HOME.longitude}
        globals_ = log.get_dataset("vehicle_global_position").data
        by_ms = {m.time_boot_ms: m for m in tlog[(system, 1)] if m.get_type() == "GLOBAL_POSITION_INT"}
        for i in range(len(globals_["timestamp"])):
            position = by_ms[int(globals_["timestamp"][i]) // 1000]
            assert round(globals_["lat"][i] * 1e7) == position.lat and round(globals_["lon"][i] * 1e7) == position.lon
            assert globals_["alt"][i] == pytest.approx(position.alt / 1000, abs=1e-3)


def test_status_follows_the_mission_and_attitude_is_a_unit_quaternion(written):
    _, _, paths = written
    log = ULog(paths[1])
    status = log.get_dataset("vehicle_status").data
    navigation = [int(n) for i, n in enumerate(status["nav_state"]) if i == 0 or status["nav_state"][i - 1] != n]
    arming = [int(a) for i, a in enumerate(status["arming_state"]) if i == 0 or status["arming_state"][i - 1] != a]
    assert navigation == [17, 14, 18] and arming == [1, 2, 1]  # AUTO_TAKEOFF, OFFBOARD, AUTO_LAND; disarmed, armed, disarmed
    assert set(status["system_id"]) == {2}
    attitude = log.get_dataset("vehicle_attitude").data
    for i in range(len(attitude["timestamp"])):
        assert sum(attitude[f"q[{k}]"][i] ** 2 for k in range(4)) == pytest.approx(1.0, abs=1e-6)


def test_consensus_events_are_logged_messages_with_their_levels(written, helpers):
    flight, _, paths = written
    timelines = helpers.timelines(flight, SETTINGS)
    for system, path in enumerate(paths, start=1):
        logged = [(m.timestamp, m.log_level_str(), m.message) for m in ULog(path).logged_messages]
        expected = [(timelines[system].round_end_us(e.round), e.text) for e in flight.events if e.vehicle in (None, system - 1)]
        assert [(t, text) for t, _, text in logged] == expected
    levels = {text: level for _, level, text in (
        (m.timestamp, m.log_level_str(), m.message) for m in ULog(paths[2]).logged_messages)}
    assert levels[helpers.events[2].text] == "WARNING" and levels[helpers.events[3].text] == "NOTICE"


def test_parameters_are_the_link_parameters(written):
    _, _, paths = written
    assert ULog(paths[2]).initial_parameters == {p.name: p.value for p in vehicle_parameters(3, SETTINGS)}


@pytest.mark.parametrize("tool", ["ulog_info", "ulog_messages", "ulog_params"])
def test_pyulog_tools_read_every_file_cleanly(written, tool):
    _, _, paths = written
    executable = _installed(tool) or pytest.fail(f"{tool} is not installed (pyulog)")
    for path in paths:
        result = subprocess.run([executable, path], capture_output=True, text=True, timeout=60)
        assert result.returncode == 0 and result.stderr == "" and result.stdout


def test_mavlogdump_reads_the_tlog_cleanly(written):
    _, directory, _ = written
    executable = _installed("mavlogdump.py") or pytest.fail("mavlogdump.py is not installed (pymavlink)")
    result = subprocess.run([sys.executable, executable, "--show-types", str(directory / "flight.tlog")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and "BAD_DATA" not in result.stdout + result.stderr
    assert {"GLOBAL_POSITION_INT", "GPS_RAW_INT", "HOME_POSITION", "ATTITUDE", "SYS_STATUS", "BATTERY_STATUS",
            "EXTENDED_SYS_STATE"} <= set(result.stdout.split())
