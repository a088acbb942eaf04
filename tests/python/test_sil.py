"""End to end over real processes and real UDP: the `sim` and `autopilot` binaries from
target/release (built by `cargo build --release --bins`, which scripts/test.sh runs first), flown
through the gcs-scripts as a user would.

Each test gets its own SIL on its own free ports: sim's HIL server, the autopilot's GCS socket (an
ephemeral one), and three GCS endpoints (`--gcs udpout:127.0.0.1:P`), so that a command script, a
logger and the test's own monitor can listen at once, each on its `udpin:127.0.0.1:P`. Missing or broken binaries make
these tests fail, not skip. MARQ_BIN_DIR points them at binaries elsewhere (default target/release).
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

import marqlink
from conftest import RELEASE, SCRIPTS, Procs, free_udp_port, one_line_error, run_script, wait_until

mavlink = marqlink.mavlink
BIN = Path(os.environ.get("MARQ_BIN_DIR", RELEASE))
# These tests are about the ground-control path, not the policy's accuracy: fly the deterministic
# go-to planner unless told otherwise (MARQ_POLICY=models/NAME flies a trained one).
POLICY = os.environ.get("MARQ_POLICY", "p-controller")


class Sil:
    """sim + autopilot, wired on free loopback ports, stopped by the `procs` finaliser."""

    def __init__(self, procs: Procs, tmp: Path, start: str = "0,0,0", endpoints: int = 3,
                 realtime: bool = False, sim_args: tuple = (), autopilot_args: tuple = (),
                 policy: str = POLICY):
        for b in ("sim", "autopilot"):
            if not (BIN / b).is_file():
                pytest.fail(f"{BIN / b} is missing: build it with `cargo build --release --bins`")
        self.procs = procs
        self.hil = free_udp_port()
        self.ports = [free_udp_port() for _ in range(endpoints)]
        self.tlog_dir = tmp / "autopilot-tlog"
        # --die-with-parent: both binaries exit when their stdin (a pipe from us) closes, so even a
        # SIGKILLed pytest leaves no orphans; the finaliser stops them properly anyway.
        self.sim = procs.start("sim", [str(BIN / "sim"), "--listen", f"127.0.0.1:{self.hil}",
                                       "--start", start, "--die-with-parent", *sim_args]
                               + (["--realtime"] if realtime else []))
        argv = [str(BIN / "autopilot"), "--sim", f"127.0.0.1:{self.hil}",
                # Its own GCS socket on an ephemeral port: two SILs on one machine must not collide.
                "--gcs-listen", "127.0.0.1:0", "--tlog", str(self.tlog_dir),
                "--policy", policy, "--die-with-parent", *autopilot_args]
        for p in self.ports:
            argv += ["--gcs", f"udpout:127.0.0.1:{p}"]
        self.autopilot = procs.start("autopilot", argv)

    def url(self, i: int) -> str:
        return f"udpin:127.0.0.1:{self.ports[i]}"

    def check_alive(self) -> None:
        for name, p in (("sim", self.sim), ("autopilot", self.autopilot)):
            if p.poll() is not None:
                pytest.fail(f"{name} exited with {p.returncode}:\n{self.procs.logs()}")

    def autopilot_tlog(self) -> Path:
        logs = sorted(self.tlog_dir.glob("*.tlog"))
        assert len(logs) == 1, f"expected one autopilot tlog in {self.tlog_dir}, got {logs}"
        return logs[0]


def _sil(procs, tmp_path, **kw) -> Sil:
    s = Sil(procs, tmp_path, **kw)
    time.sleep(0.2)  # catch a binary that refuses its arguments at once, with its own message
    s.check_alive()
    return s


@pytest.fixture
def sil(procs, tmp_path):
    """Lockstep (the default): in flight the pair runs some thousand times faster than real time."""
    return _sil(procs, tmp_path)


@pytest.fixture
def sil_realtime(procs, tmp_path):
    """`sim --realtime`: a flight lasts seconds of wall time, so a person (or a test) can act in it."""
    return _sil(procs, tmp_path, realtime=True)


def script(sil: Sil, name: str, *args, i: int = 0, timeout: float = 120):
    r = run_script(name, *args, "--connect", sil.url(i), "--timeout", "20", timeout=timeout)
    sil.check_alive()
    return r


def reached_errors_cm(out: str) -> list[float]:
    return [float(x) for x in re.findall(r"reached: .*error ([\d.]+) cm", out)]


def pump_while(monitor: marqlink.Vehicle, proc: subprocess.Popen, timeout: float) -> int:
    """Keep the in-process monitor reading while a script runs; return the script's exit code."""
    deadline = time.monotonic() + timeout
    while proc.poll() is None:
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"script did not finish within {timeout} s")
        monitor.pump(0.05)
    return proc.returncode


# ------------------------------------------------------------------------------------------- tests


def test_goto_reaches_the_goal_within_10_cm(sil):
    r = script(sil, "goto.py", "--enu", "0", "0", "1", "--tolerance", "0.1")
    assert r.returncode == 0, r.stderr + sil.procs.logs()
    errs = reached_errors_cm(r.stdout)
    assert len(errs) == 1 and errs[0] <= 10.0, r.stdout
    # NED on the command line means the same goal: 1 m up is z = -1.
    r = script(sil, "goto.py", "0.3", "0", "-1", "--tolerance", "0.1")
    assert r.returncode == 0, r.stderr + sil.procs.logs()
    assert reached_errors_cm(r.stdout)[0] <= 10.0


def test_ser_w_changed_mid_flight_and_echoed(procs, tmp_path):
    # In lockstep a whole flight takes a fraction of a second of wall time: to change the weight
    # *during* one, fly in real time.
    # The flight profile's planners cross the arena in a second or two; a follower cruising at
    # 0.2 m/s makes the flight outlast the setter's start-up (a Python and pymavlink to load).
    sil = _sil(procs, tmp_path, realtime=True, policy="follower:cruise=0.2,accel=1,jerk=5")
    monitor = marqlink.connect(sil.url(2), timeout=20)
    try:
        start_w = monitor.get_param("SER_W")
        flight = subprocess.Popen(
            [sys.executable, str(SCRIPTS / "goto.py"), "--enu", "1", "0", "0.5", "--tolerance", "0.1",
             "--connect", sil.url(0), "--timeout", "20"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        sil.procs.adopt("goto", flight)
        # Mid-flight: the vehicle is armed, off the floor and still far from the goal.
        goal = marqlink.enu_to_ned(1, 0, 0.5)
        monitor.wait_for(lambda m: m.get_type() == "LOCAL_POSITION_NED" and -m.z > 0.04,
                         60, "the vehicle airborne")
        setter = subprocess.Popen(
            [sys.executable, str(SCRIPTS / "set_weight.py"), "0.9", "--connect", sil.url(1),
             "--timeout", "20"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            start_new_session=True)
        sil.procs.adopt("set_weight", setter)
        assert pump_while(monitor, setter, 60) == 0, setter.stderr.read()
        out = setter.stdout.read()
        assert "SER_W = 0.9: echoed" in out, out
        # The echo reached every GCS, the monitor too, while the vehicle was still on its way.
        assert flight.poll() is None, "the flight ended before the weight was set"
        assert monitor.params["SER_W"] == pytest.approx(0.9) != start_w
        assert monitor.armed and -monitor.position.z > 0.03
        assert marqlink.distance(monitor.position_ned(), goal) > 0.1, monitor.position_ned()
        # A refused value: non-zero exit, the vehicle keeps 0.9.
        r = script(sil, "set_weight.py", "1.5", i=1)
        assert "SER_W=1.5 refused: the vehicle kept 0.9" in one_line_error(r)
        assert pump_while(monitor, flight, 120) == 0, flight.stderr.read() + sil.procs.logs()
        assert reached_errors_cm(flight.stdout.read())[0] <= 10.0
        assert monitor.get_param("SER_W") == pytest.approx(0.9)
    finally:
        monitor.close()


def test_three_waypoint_mission_with_weight_changes_and_a_landing(sil, tmp_path):
    f = tmp_path / "mission.yaml"
    f.write_text(
        "frame: enu\n"
        "tolerance: 0.1\n"
        "steps:\n"
        "  - goto: [0, 0, 1]\n"
        "  - ser_w: 0.2\n"
        "  - goto: [0.5, 0, 1]\n"
        "  - ser_w: 0.8\n"
        "  - name: corner\n"
        "    goto: [0.5, 0.5, 0.8]\n"
        "  - land: true\n")
    r = script(sil, "mission.py", f, timeout=240)
    assert r.returncode == 0, r.stderr + sil.procs.logs()
    out = r.stdout
    errs = reached_errors_cm(out)
    assert len(errs) == 3 and max(errs) <= 10.0, out
    assert "waypoint 1 (1/3 waypoints) reached" in out and "corner (3/3 waypoints) reached" in out
    assert out.index("SER_W = 0.2 (echoed)") < out.index("waypoint 2 (2/3")
    assert "landed and disarmed" in out
    assert "mission complete: 3 waypoints reached" in out


def test_tlogs_of_autopilot_and_telemetry_log_agree(sil, tmp_path):
    gcs_tlog = tmp_path / "gcs.tlog"
    logger = sil.procs.script("telemetry_log.py", "--connect", sil.url(1), "--out", gcs_tlog,
                              "--rate", "2", "--timeout", "20")
    r = script(sil, "goto.py", "--enu", "0.3", "0", "0.8", "--tolerance", "0.1")
    assert r.returncode == 0, r.stderr + sil.procs.logs()
    r = script(sil, "set_weight.py", "0.7")
    assert r.returncode == 0, r.stderr
    # The logger prints twice a second: let it show the new weight before stopping it.
    pattern = re.compile(r"pos NED .* att rpy .* deg\s+GUIDED armed\s+SER_W 0\.700")
    wait_until(lambda: pattern.search(sil.procs.log("telemetry_log")), 10,
               "the logger to print SER_W 0.700")
    assert Procs.stop(logger) == 0, sil.procs.log("telemetry_log")
    time.sleep(1.0)  # the autopilot flushes its tlog twice a second; let it cover the logger's span
    Procs.stop(sil.autopilot)
    ap = marqlink.read_tlog(str(sil.autopilot_tlog()))
    gc = marqlink.read_tlog(str(gcs_tlog))
    assert gc, "telemetry_log wrote nothing"

    def frames(msgs, src):
        return [bytes(m.get_msgbuf()) for m in msgs if m.get_srcSystem() == src]

    # Every vehicle frame telemetry_log received is in the autopilot's log, byte for byte (the
    # autopilot sends one frame to every endpoint and logs it once), and in the same order.
    ap_vehicle = frames(ap, 1)
    gc_vehicle = frames(gc, 1)
    index = {f: i for i, f in enumerate(ap_vehicle)}
    missing = [f for f in gc_vehicle if f not in index]
    assert not missing, f"{len(missing)} of {len(gc_vehicle)} frames missing from the autopilot tlog"
    positions = [index[f] for f in gc_vehicle]
    assert positions == sorted(positions)
    # Over the overlapping span the autopilot logged nothing the logger did not get (UDP on
    # loopback loses nothing at these rates): the same positions, the same messages.
    span = ap_vehicle[positions[0]:positions[-1] + 1]
    assert len(span) - len(gc_vehicle) <= 0.01 * len(span) + 1
    ap_pos = [(m.time_boot_ms, m.x, m.y, m.z) for m in ap if m.get_type() == "LOCAL_POSITION_NED"]
    gc_pos = [(m.time_boot_ms, m.x, m.y, m.z) for m in gc if m.get_type() == "LOCAL_POSITION_NED"]
    assert len(gc_pos) >= 5 and set(gc_pos) <= set(ap_pos)
    # The logger's own frames (its heartbeats, SER_W requests) reached the autopilot and its log.
    gc_own = frames(gc, marqlink.GCS_SYSTEM)
    assert gc_own and sum(f in set(frames(ap, marqlink.GCS_SYSTEM)) for f in gc_own) >= len(gc_own) - 2
    # Timestamps of the same frame agree to well within a second (same clock, loopback).
    ap_t = {bytes(m.get_msgbuf()): m._timestamp for m in ap if m.get_srcSystem() == 1}
    lag = [m._timestamp - ap_t[bytes(m.get_msgbuf())] for m in gc if m.get_srcSystem() == 1]
    assert max(abs(x) for x in lag) < 0.5
    # The SER_W change is in both.
    for msgs in (ap, gc):
        assert any(m.get_type() == "PARAM_VALUE" and m.param_id == "SER_W"
                   and m.param_value == pytest.approx(0.7) for m in msgs)
    # And both plot.
    for path in (gcs_tlog, sil.autopilot_tlog()):
        out = tmp_path / (path.stem + ".png")
        r = run_script("plot_tlog.py", path, "-o", out, "--enu", timeout=60)
        assert r.returncode == 0, r.stderr
        assert out.read_bytes()[:4] == b"\x89PNG"
        assert "goals" in r.stdout


def test_a_second_script_after_the_first_left_flies_instead_of_sitting_in_the_failsafe(procs, tmp_path):
    # As a new user: goto.py, the script exits with the vehicle hovering, the GCS-loss failsafe holds
    # and lands it, then goto.py again, which arms and sends its goal within its first second (its
    # first heartbeat, sent before it knows where the vehicle is, goes nowhere). The failsafe must
    # count the new station's commands, not measure from the heartbeat of the one that left; before,
    # it held the new flight at once and never resumed the goal. (Short timeouts make it quick.)
    parm = tmp_path / "fs.parm"
    parm.write_text("FS_GCS_TMO 1\nFS_LAND_TMO 0\n")
    sil = _sil(procs, tmp_path, autopilot_args=("--params", str(parm)))
    r = script(sil, "goto.py", "--enu", "0", "0", "1", "--tolerance", "0.1")
    assert r.returncode == 0, r.stderr + sil.procs.logs()
    wait_until(lambda: "landed, disarmed" in procs.log("autopilot"), 30,
               "the failsafe to land the abandoned vehicle")
    r = run_script("goto.py", "--enu", "0", "0", "1", "--tolerance", "0.1", "-v", "--connect", sil.url(0),
                   "--timeout", "20", "--arrival-timeout", "30", timeout=60)
    assert r.returncode == 0, r.stderr + sil.procs.logs()
    assert reached_errors_cm(r.stdout)[0] <= 10.0
    # -v prints every STATUSTEXT the vehicle sent while the script was connected: none of them is
    # the failsafe. (After the script exits the failsafe rightly fires again, 1 s later by the
    # vehicle's clock; counting the autopilot's log after the exit raced that on a busy machine.)
    assert "vehicle: " in r.stderr, r.stderr
    assert "GCS heartbeat lost" not in r.stderr, r.stderr


def test_what_a_ground_station_reads_standby_on_the_floor_the_hud_the_gps_and_an_ftp_nak(sil_realtime):
    """QGroundControl's view of an ArduCopter: STANDBY while landed (armed or not), ACTIVE only in
    the air; VFR_HUD and GPS_RAW_INT streamed unasked; MAVLink FTP's parameter-file request
    answered at once with a NAK (FileNotFound), so a station falls back to PARAM_REQUEST_LIST
    instead of waiting out its timeout."""
    with marqlink.Vehicle(sil_realtime.url(0), timeout=20) as v:
        v.wait_vehicle()
        ts, tc = v.target_system, v.target_component
        hud = v.wait_for(lambda m: m.get_type() == "VFR_HUD", 5, "VFR_HUD")
        assert hud.groundspeed < 0.1 and hud.climb == pytest.approx(0.0, abs=0.1)
        gps = v.wait_for(lambda m: m.get_type() == "GPS_RAW_INT", 5, "GPS_RAW_INT")
        assert gps.fix_type == mavlink.GPS_FIX_TYPE_3D_FIX and gps.satellites_visible > 0
        assert gps.lat != 0 and gps.lon != 0

        path = b"@PARAM/param.pck"
        payload = bytearray(251)
        payload[0:2] = (41).to_bytes(2, "little")
        payload[3], payload[4] = 4, len(path)  # OpenFileRO
        payload[12:12 + len(path)] = path
        t0 = time.monotonic()
        v.conn.mav.file_transfer_protocol_send(0, ts, tc, list(payload))
        nak = v.wait_for(lambda m: m.get_type() == "FILE_TRANSFER_PROTOCOL", 2, "the FTP answer")
        assert time.monotonic() - t0 < 1.0
        p = bytes(nak.payload)
        assert int.from_bytes(p[0:2], "little") == 42, "seq + 1"
        assert (p[3], p[4], p[5], p[12]) == (129, 1, 4, 10), "NAK of OpenFileRO: FileNotFound"

        v.set_mode("GUIDED")
        v.arm()
        hb = v.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
                        5, "an armed heartbeat")
        assert hb.system_status == mavlink.MAV_STATE_STANDBY, "armed on the floor is not flying"
        assert v.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, 1.0) == \
            mavlink.MAV_RESULT_ACCEPTED
        hb = v.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.system_status == mavlink.MAV_STATE_ACTIVE,
                        15, "ACTIVE once in the air")
        hud = v.wait_for(lambda m: m.get_type() == "VFR_HUD" and m.alt > gps.alt / 1000 + 0.3, 15,
                         "the HUD's altitude climbing")
        v.land()
        v.wait_for(lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
                   30, "disarmed after landing")


def test_pause_and_return_as_qgroundcontrol_sends_them(procs, tmp_path):
    """QGroundControl's Pause is BRAKE (17): the vehicle stops where it is. Its Return is RTL (6):
    climb to RTL_ALT, fly home, land there and disarm. A takeoff from QGC's slider above the fence
    is lowered under it, not refused after the arm."""
    s = _sil(procs, tmp_path, realtime=True, start="1.5,1,0")
    with marqlink.Vehicle(s.url(0), timeout=20) as v:
        v.wait_vehicle()
        v.set_mode("GUIDED")
        v.arm()
        seen = v.statustext_count
        # 10 m: QGroundControl's slider minimum without PILOT_TKOFF_ALT; FENCE_ALT is 3 m.
        assert v.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, 10.0) == \
            mavlink.MAV_RESULT_ACCEPTED
        v.wait_for(lambda m: m.get_type() == "LOCAL_POSITION_NED" and m.z < -0.8, 20, "climbing")
        assert any("above the fence" in t for t in v.texts_since(seen)), list(v.statustext)
        # Pause on the way up: it stops climbing and holds.
        v.set_mode("BRAKE")
        v.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == 17, 5, "BRAKE")
        paused = v.wait_for(lambda m: m.get_type() == "LOCAL_POSITION_NED" and abs(m.vz) < 0.1, 5,
                            "the climb stopped")
        assert paused.z > -2.4, "held below where the takeoff was going"
        v.pump(1.0)
        assert abs(v.position.z - paused.z) < 0.15, (paused.z, v.position.z)
        seen = v.statustext_count
        v.set_mode("RTL")
        # The texts may come with the mode's ACK: read them from the vehicle's text history.
        for text, within in (("RTL: flying home", 15), ("RTL: home, landing", 20)):
            wait_until(lambda: (v.pump(0.1), any(text in t for t in v.texts_since(seen)))[1],
                       within, f"{text!r} (texts so far: {v.texts_since(seen)})", poll=0.0)
        v.wait_for(lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
                   30, "disarmed at home")
        x, y, z = v.position_ned()
        assert math.hypot(x, y) < 0.15 and z > -0.05, (x, y, z)
