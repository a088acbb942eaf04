"""The scripts against a fake vehicle (tests/python/fakevehicle.py): their success output and, above
all, their error paths (refusals, no vehicle, lost vehicle, bad input), which the real autopilot
cannot be made to produce on demand. No binaries needed."""

import re
import signal
import subprocess
import sys
import time

import pytest

import marqlink
from conftest import SCRIPTS, one_line_error, run_script
from fakevehicle import FakeVehicle
from marqlink import mavlink

SCRIPT_NAMES = ["goto.py", "set_weight.py", "mission.py", "telemetry_log.py", "plot_tlog.py"]


def url(port: int) -> str:
    return f"udpin:127.0.0.1:{port}"


@pytest.mark.parametrize("name", SCRIPT_NAMES)
def test_every_script_has_help_a_docstring_example_and_a_shebang(name):
    r = run_script(name, "--help", timeout=20)
    assert r.returncode == 0, r.stderr
    assert "Example" in r.stdout
    if name != "plot_tlog.py":
        assert "--connect" in r.stdout and "--timeout" in r.stdout
    text = (SCRIPTS / name).read_text()
    assert text.startswith("#!/usr/bin/env python3\n")
    assert (SCRIPTS / name).stat().st_mode & 0o111, f"{name} is not executable"


def test_goto_arms_sets_guided_and_reports_the_error(port):
    with FakeVehicle(port) as fv:
        r = run_script("goto.py", "--enu", "0.4", "0.2", "1", "--connect", url(port), "--timeout", "5")
        assert r.returncode == 0, r.stderr
        assert fv.armed and fv.mode == 4
        assert fv.goal == pytest.approx([0.2, 0.4, -1.0])  # ENU (0.4, 0.2, 1) → NED
        # Addressed to the vehicle's own component, not the 0 pymavlink's wait_heartbeat leaves.
        assert {c for _, c in fv.commands} == {1}
        # MAVLink 2 from the first frame on (MAVLINK20 set before pymavlink is imported).
        assert fv.received and all(bytes(m.get_msgbuf())[0] == 0xFD for m in fv.received)
    m = re.search(r"goal reached: ENU \(\+0\.400, \+0\.200, \+1\.000\).*error ([\d.]+) cm", r.stdout)
    assert m and float(m.group(1)) < 10, r.stdout


def test_goto_no_prepare_refuses_an_unready_vehicle(port):
    with FakeVehicle(port) as fv:
        r = run_script("goto.py", "0", "0", "-1", "--no-prepare", "--connect", url(port), "--timeout", "5")
        assert not fv.armed and fv.goal is None
    assert "not ready" in one_line_error(r)


def test_goto_reports_a_refused_arm_with_the_vehicle_reason(port):
    with FakeVehicle(port, refuse_commands={mavlink.MAV_CMD_COMPONENT_ARM_DISARM: 2}) as fv:
        r = run_script("goto.py", "0", "0", "-1", "--connect", url(port), "--timeout", "5")
        assert fv.goal is None
        arms = [c for c, _ in fv.commands if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM]
    line = one_line_error(r)
    assert "ARM_DISARM refused: DENIED (command 400 refused by the fake)" in line
    assert len(arms) == 1  # a denial is final: not asked again


def test_temporarily_rejected_is_retried_until_the_timeout(port):
    with FakeVehicle(port, refuse_commands={mavlink.MAV_CMD_COMPONENT_ARM_DISARM: 1}) as fv:
        t0 = time.monotonic()
        r = run_script("goto.py", "0", "0", "-1", "--connect", url(port), "--timeout", "2")
        took = time.monotonic() - t0
        arms = [c for c, _ in fv.commands if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM]
    line = one_line_error(r)
    assert "ARM_DISARM refused: TEMPORARILY_REJECTED for 2 s (command 400 refused by the fake)" in line
    assert len(arms) >= 2 and took < 2 + 5


def test_goto_reports_a_refused_mode_change(port):
    with FakeVehicle(port, refuse_commands={mavlink.MAV_CMD_DO_SET_MODE: 2}):
        r = run_script("goto.py", "0", "0", "-1", "--connect", url(port), "--timeout", "5")
    assert "DO_SET_MODE refused: DENIED" in one_line_error(r)


def test_goto_times_out_with_the_closest_approach(port):
    with FakeVehicle(port, speed=0.05):
        r = run_script("goto.py", "0", "0", "-3", "--connect", url(port), "--timeout", "5",
                       "--arrival-timeout", "1.5")
    assert re.search(r"goal not reached within 1.5 s \(closest [\d.]+ cm", one_line_error(r))


def test_goto_notices_a_vehicle_that_goes_silent(port):
    with FakeVehicle(port, speed=0.01, silent_after_goal=0.5):
        t0 = time.monotonic()
        r = run_script("goto.py", "0", "0", "-3", "--connect", url(port), "--timeout", "5",
                       "--arrival-timeout", "60")
        took = time.monotonic() - t0
    assert "vehicle lost: no heartbeat for 5 s" in one_line_error(r)
    assert took < 15


@pytest.mark.parametrize("name, args", [
    ("goto.py", ["0", "0", "-1"]),
    ("set_weight.py", ["0.5"]),
    ("telemetry_log.py", ["--duration", "5"]),
])
def test_no_vehicle_is_one_line_within_the_timeout(name, args, port, tmp_path):
    extra = ["--out", str(tmp_path / "x.tlog")] if name == "telemetry_log.py" else []
    t0 = time.monotonic()
    r = run_script(name, *args, *extra, "--connect", url(port), "--timeout", "1.5", timeout=20)
    took = time.monotonic() - t0
    line = one_line_error(r) if name != "telemetry_log.py" else r.stderr.splitlines()[-1]
    assert r.returncode == 1
    assert f"no vehicle: no heartbeat on {url(port)} within 1.5 s" in line
    assert took < 1.5 + 8  # the timeout plus Python's start-up on a busy 2-core CI machine


def test_a_port_in_use_is_one_line(port):
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as held:
        held.bind(("127.0.0.1", port))
        r = run_script("set_weight.py", "0.5", "--connect", url(port), "--timeout", "1")
    assert f"cannot open {url(port)}: Address already in use" in one_line_error(r)


def test_set_weight_waits_for_the_echo(port):
    with FakeVehicle(port) as fv:
        r = run_script("set_weight.py", "0.8", "--connect", url(port), "--timeout", "5")
        assert fv.params["SER_W"] == pytest.approx(0.8)
        sets = [m for m in fv.received if m.get_type() == "PARAM_SET"]
        assert sets and sets[0].param_type == mavlink.MAV_PARAM_TYPE_REAL32
    assert r.returncode == 0, r.stderr
    assert "SER_W = 0.8: echoed" in r.stdout


def test_set_weight_refused_is_non_zero_with_the_kept_value(port):
    with FakeVehicle(port) as fv:
        r = run_script("set_weight.py", "1.5", "--connect", url(port), "--timeout", "5")
        assert fv.params["SER_W"] == 0.5
    line = one_line_error(r)
    assert r.returncode == 1
    assert "SER_W=1.5 refused: the vehicle kept 0.5" in line


def test_set_weight_refused_in_range_too(port):
    # The echo, not our range check, decides: a vehicle may refuse for its own reasons.
    with FakeVehicle(port, refuse_params={"SER_W"}):
        r = run_script("set_weight.py", "0.3", "--connect", url(port), "--timeout", "5")
    assert "refused: the vehicle kept 0.5" in one_line_error(r)


def test_set_weight_unknown_parameter_returns_at_the_vehicles_refusal(port):
    # The vehicle says "unknown parameter NOPE" at once: the script must not wait out its timeout
    # (60 s here; the run is bounded at 20 s, so waiting it out fails the test).
    with FakeVehicle(port):
        r = run_script("set_weight.py", "1", "--param", "NOPE", "--connect", url(port), "--timeout", "60",
                       timeout=20)
    assert 'the vehicle says "unknown parameter NOPE"' in one_line_error(r)


def test_set_weight_a_silent_parameter_still_times_out(port):
    with FakeVehicle(port, answer_unknown=False):
        r = run_script("set_weight.py", "1", "--param", "NOPE", "--connect", url(port), "--timeout", "2")
    assert "no PARAM_VALUE echo for NOPE within 2 s" in one_line_error(r)


def test_argument_errors_exit_2_without_a_traceback():
    for args in (["goto.py", "0", "0"], ["goto.py", "0", "0", "nan"], ["set_weight.py", "heavy"],
                 ["goto.py", "0", "0", "1", "--timeout", "-1"]):
        r = run_script(*args, timeout=20)
        assert r.returncode == 2 and "Traceback" not in r.stderr, (args, r.stderr)


def test_mission_flies_waypoints_and_weight_changes(port, tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text("frame: enu\nsteps:\n  - goto: [0, 0, 0.5]\n  - ser_w: 0.9\n"
                 "  - goto: [0.3, 0, 0.5]\n  - name: corner\n    goto: [0.3, 0.3, 0.5]\n"
                 "  - param: {ARR_TOL: 0.02}\n  - land: true\n")
    with FakeVehicle(port) as fv:
        r = run_script("mission.py", str(f), "--connect", url(port), "--timeout", "5")
        assert fv.params == pytest.approx({"SER_W": 0.9, "ARR_TOL": 0.02})
        assert not fv.armed
    assert r.returncode == 0, r.stderr
    out = r.stdout
    for label in ("waypoint 1 (1/3 waypoints) reached", "waypoint 2 (2/3 waypoints) reached",
                  "corner (3/3 waypoints) reached", "SER_W = 0.9 (echoed)", "ARR_TOL = 0.02 (echoed)",
                  "landed and disarmed", "mission complete: 3 waypoints reached"):
        assert label in out, out
    assert out.index("waypoint 1 (") < out.index("SER_W = 0.9") < out.index("waypoint 2 (")


def test_mission_bad_file_never_connects(port, tmp_path):
    f = tmp_path / "m.json"
    f.write_text('[{"goto": [0, 0, -1]}, {"ser_w": 3}]')
    with FakeVehicle(port) as fv:
        r = run_script("mission.py", str(f), "--connect", url(port), "--timeout", "5")
        time.sleep(0.2)
        assert not any(m.get_type() == "HEARTBEAT" for m in fv.received)
    assert r.returncode == 2
    assert "m.json: step 2: ser_w must be a number in [0, 1], got 3" in one_line_error(r)


def test_mission_stops_at_a_refused_weight(port, tmp_path):
    f = tmp_path / "m.json"
    f.write_text('[{"goto": [0, 0, -0.5]}, {"ser_w": 0.7}, {"goto": [0.5, 0, -0.5]}]')
    with FakeVehicle(port, refuse_params={"SER_W"}) as fv:
        r = run_script("mission.py", str(f), "--connect", url(port), "--timeout", "5")
        assert fv.goal == pytest.approx([0, 0, -0.5])  # the third step never ran
    assert "waypoint 1 (1/2 waypoints) reached" in r.stdout
    assert "SER_W=0.7 refused" in one_line_error(r)


def test_telemetry_log_records_both_directions_and_plots(port, tmp_path, procs):
    out = tmp_path / "fake.tlog"
    with FakeVehicle(port):
        p = procs.script("telemetry_log.py", "--connect", url(port), "--out", out, "--rate", "5",
                         "--timeout", "5")
        # Fly something meanwhile through a second GCS on the same vehicle? The fake has one link;
        # let the logger see a few seconds of telemetry instead.
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and "SER_W 0.500" not in procs.log("telemetry_log"):
            time.sleep(0.1)
        assert procs.stop(p) == 0, procs.logs()
    log = procs.log("telemetry_log")
    assert re.search(r"pos NED\s+\+0\.000\s+\+0\.000\s+\+0\.000\s+att rpy\s+\+0\.6\s+-1\.1\s+\+28\.6 deg"
                     r"\s+STABILIZE disarmed\s+SER_W 0\.500", log), log
    assert re.search(r"wrote (\d+) records to", log)
    msgs = marqlink.read_tlog(str(out))
    kinds = {(m.get_type(), m.get_srcSystem()) for m in msgs}
    assert {("HEARTBEAT", 1), ("HEARTBEAT", 255), ("LOCAL_POSITION_NED", 1), ("ATTITUDE", 1),
            ("PARAM_REQUEST_READ", 255), ("PARAM_VALUE", 1)} <= kinds
    stamps = [m._timestamp for m in msgs]
    assert stamps == sorted(stamps) and abs(stamps[-1] - time.time()) < 60
    r = run_script("plot_tlog.py", str(out), "--enu", "--time", "wall", timeout=60)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "fake.png").read_bytes()[:4] == b"\x89PNG"


def test_plot_tlog_errors_are_one_line(tmp_path):
    # A bad input file exits 2, as mission.py's does.
    r = run_script("plot_tlog.py", str(tmp_path / "none.tlog"), timeout=30)
    assert "no such file" in one_line_error(r) and r.returncode == 2
    (tmp_path / "empty.tlog").write_bytes(b"")
    r = run_script("plot_tlog.py", str(tmp_path / "empty.tlog"), timeout=30)
    assert "nothing to plot" in one_line_error(r) and r.returncode == 2


def test_ctrl_c_is_one_line_and_exit_130(port):
    # A slow vehicle: the flight must still be under way when the signal comes, however late a
    # loaded machine schedules this thread.
    with FakeVehicle(port, speed=0.02) as fv:
        # As in a terminal, SIGINT starts at its default disposition: a test run started in the
        # background inherits it ignored, and Python then installs no KeyboardInterrupt handler.
        p = subprocess.Popen([sys.executable, str(SCRIPTS / "goto.py"), "0", "0", "-5",
                              "--connect", url(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        try:
            # Interrupt it once it is flying (the fake got its goal; `goal` itself clears on
            # arrival, `_goal_at` stays), as a user would.
            deadline = time.monotonic() + 20
            while fv._goal_at is None and time.monotonic() < deadline:
                time.sleep(0.05)
            p.send_signal(2)  # SIGINT, as Ctrl-C
            _, err = p.communicate(timeout=10)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
    assert p.returncode == 130 and err.strip() == "goto.py: interrupted", err


def test_telemetry_log_exits_130_on_ctrl_c_with_the_file_whole(port, tmp_path):
    out = tmp_path / "c.tlog"
    with FakeVehicle(port):
        p = subprocess.Popen([sys.executable, str(SCRIPTS / "telemetry_log.py"), "--connect", url(port),
                              "--out", str(out), "--timeout", "5"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        try:
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and (not out.exists() or out.stat().st_size < 2000):
                time.sleep(0.05)
            p.send_signal(2)
            _, err = p.communicate(timeout=10)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
    assert p.returncode == 130, err
    assert err.strip().endswith("telemetry_log.py: interrupted") and "Traceback" not in err, err
    assert marqlink.read_tlog(str(out)), "the records before the Ctrl-C are kept"


def test_scripts_started_by_a_python_without_pymavlink_use_the_venv_or_say_how_to_make_it(tmp_path):
    """The README's `gcs-scripts/goto.py ...` runs the system Python: without pymavlink there, the
    script re-runs itself under the repository's .venv, or says in one line how to make one."""
    bare = tmp_path / "bare"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(bare)], check=True, timeout=60)
    python = bare / "bin" / "python"
    assert subprocess.run([str(python), "-c", "import pymavlink"], capture_output=True).returncode != 0
    venv = SCRIPTS.parent / ".venv" / "bin" / "python"
    if venv.exists():
        r = subprocess.run([str(python), str(SCRIPTS / "set_weight.py"), "--help"], capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 0 and "SER_W" in r.stdout, r.stderr
    # A copy of the scripts with no .venv beside them: one line, exit 2, no traceback.
    lone = tmp_path / "repo" / "gcs-scripts"
    lone.mkdir(parents=True)
    for f in SCRIPTS.glob("*.py"):
        (lone / f.name).write_text(f.read_text())
    r = subprocess.run([str(python), str(lone / "goto.py"), "0", "0", "1"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.count("\n") == 1 and "pip install -r gcs-scripts/requirements.txt" in r.stderr
