"""The CLI hooks (add_mavlink_arguments, emit_flights) and `hotswarm mavlink demo|inspect`."""

import argparse
import json
import math
import os

import pytest

from hotswarm.cli import main
from hotswarm.commands.mavlink import add_mavlink_arguments, emit_flights
from hotswarm.exits import UsageError
from swarm.mavlink.plans import plan_problems


def parse(*argv):
    parser = argparse.ArgumentParser()
    add_mavlink_arguments(parser)
    return parser.parse_args(list(argv))


def test_no_flags_means_no_output(flight, tmp_path):
    assert emit_flights(parse(), [flight]) == ""


def test_directory_spec_writes_one_tlog_per_trial(flight, tmp_path, helpers):
    out = tmp_path / "trials"
    summary = emit_flights(parse("--mavlink", str(out)), [flight, flight], ["trial-000", "trial-001"])
    assert sorted(os.listdir(out)) == ["trial-000.tlog", "trial-001.tlog"]
    assert "2 flights" in summary and "3 vehicles" in summary
    messages = helpers.read_with_mavutil(str(out / "trial-001.tlog"))
    assert {m.get_srcSystem() for m in messages} == {1, 2, 3}


def test_tlog_spec_plan_and_settings(flight, tmp_path, helpers):
    path = tmp_path / "explore" / "run.tlog"
    summary = emit_flights(parse("--mavlink", f"tlog:{path}", "--plan", str(tmp_path / "plans"), "--altitude", "20",
                                 "--round-seconds", "2", "--home", "46.0,7.0,1500"), [flight])
    assert path.exists() and "3 .plan files" in summary
    positions = [m for m in helpers.read_with_mavutil(str(path)) if m.get_type() == "LOCAL_POSITION_NED"]
    assert min(m.z for m in positions) == pytest.approx(-20.0)
    plan = json.loads((tmp_path / "plans" / "flight-vehicle1.plan").read_text())
    assert plan_problems(plan) == [] and plan["mission"]["plannedHomePosition"] == [46.0, 7.0, 1500.0]


def test_tlog_spec_with_several_flights_names_each_file(flight, tmp_path):
    emit_flights(parse("--mavlink", f"tlog:{tmp_path / 'run.tlog'}"), [flight, flight], ["a", "b"])
    assert sorted(os.listdir(tmp_path)) == ["run-a.tlog", "run-b.tlog"]


@pytest.mark.parametrize("argv, complaint", [
    (["--mavlink", "tcp:127.0.0.1:5760"], "unknown scheme"),
    (["--mavlink", "tlog:"], "needs a path"),
    (["--mavlink", "udp:127.0.0.1:port"], "udp:HOST"),
    (["--mavlink", "udp:10.1.2.3"], "non-loopback"),
    (["--mavlink", "udp:127.0.0.1:70000"], "out of range"),
    (["--mavlink", "udp:127.0.0.1", "--speedup", "0"], "positive"),
    (["--mavlink", "udp:127.0.0.1", "--gcs-port", "-1"], "gcs-port"),
    (["--plan", "x", "--home", "north"], "--home"),
    (["--plan", "x", "--home", "95,8"], "latitude"),
    (["--plan", "x", "--altitude", "0"], "altitude"),
    (["--plan", "x", "--round-seconds", "-1"], "round_seconds"),
])
def test_bad_specs_are_usage_errors_on_one_line(flight, argv, complaint):
    with pytest.raises(UsageError) as caught:
        emit_flights(parse(*argv), [flight])
    assert complaint in str(caught.value) and "\n" not in str(caught.value)


def test_bad_flights_and_names_are_usage_errors(flight, tmp_path):
    with pytest.raises(UsageError, match="no flights"):
        emit_flights(parse("--mavlink", str(tmp_path)), [])
    with pytest.raises(UsageError, match="unique"):
        emit_flights(parse("--mavlink", str(tmp_path)), [flight, flight], ["same", "same"])
    with pytest.raises(UsageError, match="file name"):
        emit_flights(parse("--mavlink", str(tmp_path)), [flight], ["../escape"])
    (tmp_path / "file").write_text("")
    with pytest.raises(UsageError, match="is a file"):
        emit_flights(parse("--mavlink", str(tmp_path / "file")), [flight])


def test_hotswarm_mavlink_demo_and_inspect(tmp_path, capsys):
    assert main(["mavlink", "demo", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "demo.tlog").exists() and len(os.listdir(tmp_path / "plans")) == 3
    capsys.readouterr()
    assert main(["mavlink", "inspect", str(tmp_path / "demo.tlog")]) == 0
    out = capsys.readouterr().out
    assert "TAKEOFF -> OFFBOARD -> LAND" in out and "seq continuous" in out and "system 3 component 191" in out
    assert main(["mavlink", "inspect", "--json", str(tmp_path / "demo.tlog")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert len(report["sources"]) == 6 and all(source["sequence_breaks"] == 0 for source in report["sources"])


def test_inspect_reports_a_sequence_break(tmp_path, capsys):
    assert main(["mavlink", "demo", "--out", str(tmp_path), "--vehicles", "1"]) == 0
    data = (tmp_path / "demo.tlog").read_bytes()
    # drop the third record (8-byte timestamp + packet): a MAVLink 2 packet is 12 + payload + 2 bytes, no signature
    offsets, at = [], 0
    while at < len(data):
        offsets.append(at)
        at += 8 + 12 + data[at + 9] + 2
    damaged = data[:offsets[2]] + data[offsets[3]:]
    (tmp_path / "damaged.tlog").write_bytes(damaged)
    capsys.readouterr()
    assert main(["mavlink", "inspect", str(tmp_path / "damaged.tlog")]) == 1
    assert "seq 1 break" in capsys.readouterr().out


def test_cli_usage_errors_exit_2(tmp_path, capsys):
    assert main(["mavlink", "inspect", str(tmp_path / "missing.tlog")]) == 2
    assert main(["mavlink", "demo"]) == 2
    assert main(["mavlink", "demo", "--mavlink", "udp:203.0.113.9"]) == 2
    assert "non-loopback" in capsys.readouterr().err


@pytest.mark.parametrize("extra, complaint", [
    (["--ulog", "{file}/ulog"], "is not a folder"),
    (["--home", "47.4,8.5,12000"], "altitude"),
    (["--home=-91,8.5"], "latitude"),
    (["--home", "47.4,181"], "latitude"),
    (["--mavlink", "udp:192.0.2.7"], "--allow-remote"),
    (["--cell-size", "0"], "--cell-size"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, extra, complaint):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    out = tmp_path / "out"
    argv = ["mavlink", "demo", "--out", str(out), *[arg.format(file=blocker) for arg in extra]]
    assert main(argv) == 2
    error = capsys.readouterr().err
    assert complaint in error and error.count("\n") == 1
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


def test_a_folder_nobody_may_write_is_refused(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        probe = locked / "probe"
        try:
            probe.write_text("")  # root may write anyway: then there is nothing to refuse
            probe.unlink()
            pytest.skip("running as a user who may write a read-only folder")
        except PermissionError:
            pass
        assert main(["mavlink", "demo", "--mavlink", str(tmp_path / "tlogs"), "--ulog", str(locked / "ulog")]) == 2
        assert "not writable" in capsys.readouterr().err and not (tmp_path / "tlogs").exists()
    finally:
        locked.chmod(0o700)


def test_demo_writes_ulogs_that_pyulog_reads_and_home_and_cell_size_reach_every_file(tmp_path, capsys):
    from pyulog import ULog

    assert main(["mavlink", "demo", "--out", str(tmp_path), "--home", "46.5,7.25,1200", "--cell-size", "5"]) == 0
    assert ".ulg files" in capsys.readouterr().out
    ulogs = sorted((tmp_path / "ulog").iterdir())
    assert [p.name for p in ulogs] == ["demo-vehicle1.ulg", "demo-vehicle2.ulg", "demo-vehicle3.ulg"]
    local = ULog(str(ulogs[0])).get_dataset("vehicle_local_position").data
    assert max(local["y"]) == pytest.approx(25.0)  # six columns of 5 m cells
    plan = json.loads((tmp_path / "plans" / "demo-vehicle1.plan").read_text())
    assert plan["mission"]["plannedHomePosition"] == [46.5, 7.25, 1200.0]
    easts = [math.radians(item["params"][5] - 7.25) * 6_378_137.0 * math.cos(math.radians(46.5)) for item in plan["mission"]["items"]]
    assert max(easts) == pytest.approx(25.0, abs=0.01)  # the plan's easternmost waypoint is the log's


def test_explore_and_trials_take_ulog(tmp_path, capsys):
    from pyulog import ULog

    assert main(["explore", "--seed", "1", "--grid", "8x8", "--out", str(tmp_path / "m.png"), "--ulog", str(tmp_path / "ulog")]) == 0
    files = sorted((tmp_path / "ulog").glob("*.ulg"))
    assert len(files) == 4 and all(ULog(str(path)).logged_messages for path in files)
