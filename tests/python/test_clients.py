"""The ground stations people use, run against the real SIL: MAVSDK-Python (the gRPC binding, its
bundled mavsdk_server), pymavlink's mission protocol, MAVProxy scripted through its stdin, and
pymavlink's mavlogdump.py on the autopilot's tlog. Each flies a three-waypoint mission (home, takeoff,
three waypoints, land) and the basic actions a person would try. The pair runs lockstep at 20× real
time with the p-controller planner (as test_sil.py), so a mission takes seconds of wall time.
"""

from __future__ import annotations

import asyncio
import math
import queue
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

import marqlink
from conftest import RELEASE, SCRIPTS, free_udp_port, run_script, wait_until
from test_sil import _sil

mavlink = mavutil.mavlink
HOME = (47.397742, 8.545594, 488.0)
VENV_BIN = Path(sys.executable).parent
# Degrees per metre north and east at home (the autopilot's flat-earth plane).
DLAT = 1 / 111319.49
DLON = DLAT / math.cos(math.radians(HOME[0]))


def enu_to_latlon(x: float, y: float) -> tuple[float, float]:
    return HOME[0] + y * DLAT, HOME[1] + x * DLON


# home, takeoff to 1 m, three waypoints (acceptance radius 0.1 m), land: (command, x, y, z, p1, p2)
WAYPOINTS = [(1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]


def mission_rows() -> list[tuple]:
    rows = [(mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL, *HOME[:2], HOME[2], 0.0, 0.0),
            (mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, 0.0, 0.0, 1.0, 0.0, 0.0)]
    for x, y in WAYPOINTS:
        rows.append((mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                     *enu_to_latlon(x, y), 1.0, 0.0, 0.1))
    rows.append((mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, 0.0, 0.0, 0.0, 0.0, 0.0))
    return rows


@pytest.fixture
def parm(tmp_path) -> Path:
    return tmp_path / "marq.parm"


@pytest.fixture
def sil(procs, tmp_path, parm):
    """The SIL with a parameter file and the sim's wind endpoint on a free port, lockstep at 2×
    real time: the flight profile flies the mission's 1 m legs at up to 2 m/s, so it takes a few
    seconds of wall even so, slow enough for 1 Hz mode and progress reports."""
    wind = free_udp_port()
    s = _sil(procs, tmp_path, sim_args=("--gcs-listen", f"127.0.0.1:{wind}"),
             autopilot_args=("--params", str(parm), "--speed", "2"))
    s.wind_port = wind
    return s


# ------------------------------------------------------------------------------------ MAVSDK-Python


def test_mavsdk_decodes_the_mode_sets_a_parameter_flies_a_mission_and_the_actions(sil, parm):
    # Pinned in requirements.txt: a missing package is a failure, not a skip.
    import mavsdk_grpc as mavsdk
    from mavsdk_grpc.mission_raw import MissionItem
    from mavsdk_grpc.telemetry import FlightMode

    async def first(stream, pred=lambda _: True, timeout=30.0):
        async def go():
            async for x in stream:
                if pred(x):
                    return x
        return await asyncio.wait_for(go(), timeout)

    async def fly():
        # Its own gRPC port: another mavsdk_server on the machine (the default 50051) must not answer.
        drone = mavsdk.System(port=_free_tcp_port())
        await drone.connect(system_address=f"udpin://127.0.0.1:{sil.ports[0]}")
        await first(drone.core.connection_state(), lambda s: s.is_connected)
        assert await first(drone.telemetry.flight_mode()) == FlightMode.STABILIZED
        await drone.param.set_param_float("SER_W", 0.6)
        assert await drone.param.get_param_float("SER_W") == pytest.approx(0.6)
        # mission_raw, as ArduPilot users upload (MAVSDK's `mission` plugin does not put home at 0).
        items = [MissionItem(i, frame, cmd, int(i == 0), 1, 0.0, p2, 0.0, math.nan,
                             round(lat * 1e7), round(lon * 1e7), z, 0)
                 for i, (cmd, frame, lat, lon, z, _p1, p2) in enumerate(mission_rows())]
        await drone.mission_raw.upload_mission(items)
        down = await drone.mission_raw.download_mission()
        assert [(d.command, d.x, d.y) for d in down[1:]] == [(i.command, i.x, i.y) for i in items[1:]]
        await drone.action.arm()
        await drone.mission_raw.start_mission()
        assert await first(drone.telemetry.flight_mode(), lambda m: m != FlightMode.STABILIZED) \
            == FlightMode.MISSION
        done = await first(drone.mission_raw.mission_progress(), lambda p: p.current == p.total, 60)
        assert done.total == len(items)
        await first(drone.telemetry.armed(), lambda a: not a, 60)  # NAV_LAND landed and disarmed
        # The actions: arm, takeoff (GUIDED, NAV_TAKEOFF), goto_location (DO_REPOSITION), land.
        await drone.action.arm()
        await drone.action.set_takeoff_altitude(1.0)
        await drone.action.takeoff()
        await first(drone.telemetry.position(), lambda p: p.relative_altitude_m > 0.9)
        assert await first(drone.telemetry.flight_mode()) == FlightMode.OFFBOARD  # = GUIDED on APM
        lat, lon = enu_to_latlon(0.5, -0.5)
        await drone.action.goto_location(lat, lon, HOME[2] + 1.2, math.nan)
        await first(drone.telemetry.position(),
                    lambda p: abs(p.latitude_deg - lat) < 1e-6 and abs(p.longitude_deg - lon) < 1.5e-6
                    and abs(p.relative_altitude_m - 1.2) < 0.1)
        # MAVSDK always sends a yaw: north (0) and east (90) are accepted and flown.
        for (x, y, yaw) in ((0.0, 0.5, 0.0), (-0.5, 0.0, 90.0)):
            lat, lon = enu_to_latlon(x, y)
            await drone.action.goto_location(lat, lon, HOME[2] + 1.0, yaw)
            await first(drone.telemetry.position(),
                        lambda p: abs(p.latitude_deg - lat) < 1e-6 and abs(p.longitude_deg - lon) < 1.5e-6
                        and abs(p.relative_altitude_m - 1.0) < 0.1)
        await drone.action.land()
        await first(drone.telemetry.armed(), lambda a: not a, 60)

    asyncio.run(asyncio.wait_for(fly(), 180))
    sil.check_alive()
    assert re.search(r"^SER_W\s+0\.6$", parm.read_text(), re.M), parm.read_text()


def _free_tcp_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ------------------------------------------------------------------------------------------ pymavlink


class Link:
    """A pymavlink GCS that heartbeats while it waits."""

    def __init__(self, url: str):
        self.m = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self.next_hb = 0.0
        self.texts: list[str] = []
        self._chunks: dict = {}
        self.vehicle = self.recv("HEARTBEAT", lambda h: h.type != mavlink.MAV_TYPE_GCS, 20)

    def recv(self, kind, pred=lambda _: True, timeout=10.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if time.monotonic() >= self.next_hb:
                self.m.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                self.next_hb = time.monotonic() + 0.5
            msg = self.m.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            if msg.get_type() == "STATUSTEXT":
                self._text(msg)
            if kind and msg.get_type() in ((kind,) if isinstance(kind, str) else kind) and pred(msg):
                return msg
        if kind is None:
            return None
        pytest.fail(f"no {kind} within {timeout} s; vehicle said {self.texts}")

    def _text(self, msg) -> None:
        # A long text comes in MAVLink 2 chunks sharing `id`; the last is shorter than 50 bytes.
        if not msg.id:
            self.texts.append(msg.text)
            return
        self._chunks.setdefault(msg.id, {})[msg.chunk_seq] = msg.text
        if len(msg.text.encode()) < 50:
            parts = self._chunks.pop(msg.id)
            self.texts.append("".join(parts[i] for i in sorted(parts)))

    def drain(self, seconds: float) -> None:
        self.recv(None, timeout=seconds)

    def upload(self, rows) -> int:
        self.m.mav.mission_count_send(1, 1, len(rows))
        while True:
            msg = self.recv(("MISSION_REQUEST_INT", "MISSION_ACK"))
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            cmd, frame, lat, lon, z, p1, p2 = rows[msg.seq]
            self.m.mav.mission_item_int_send(1, 1, msg.seq, frame, cmd, int(msg.seq == 0), 1, p1, p2,
                                             0, math.nan, round(lat * 1e7), round(lon * 1e7), z)

    def download(self) -> list:
        self.m.mav.mission_request_list_send(1, 1)
        n = self.recv("MISSION_COUNT").count
        items = []
        for seq in range(n):
            self.m.mav.mission_request_int_send(1, 1, seq)
            items.append(self.recv("MISSION_ITEM_INT", lambda i, s=seq: i.seq == s))
        self.m.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_ACCEPTED)
        return items


def test_pymavlink_mission_upload_download_refusal_and_flight(sil):
    link = Link(sil.url(0))
    hb = link.vehicle
    assert (hb.autopilot, hb.type) == (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_QUADROTOR)
    assert link.m.flightmode == "STABILIZE", "pymavlink decodes the mode by ArduCopter's table"
    rows = mission_rows()
    # The preference per leg: SER_W 0.8 after the first waypoint, and a slower leg after it.
    rows.insert(3, (mavlink.MAV_CMD_USER_1, mavlink.MAV_FRAME_MISSION, 0, 0, 0, 0.8, 0.0))
    rows.insert(4, (mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, 0, 0, 0, 1.0, 0.4))
    assert link.upload(rows) == mavlink.MAV_MISSION_ACCEPTED
    down = link.download()
    assert len(down) == len(rows)
    for got, (cmd, frame, lat, lon, z, p1, p2) in zip(down[1:], rows[1:]):
        assert (got.command, got.frame, got.x, got.y, got.param1, got.param2) == \
               (cmd, frame, round(lat * 1e7), round(lon * 1e7), pytest.approx(p1), pytest.approx(p2))
    # A mission with one waypoint outside the fence is refused whole, with the reason, and the one
    # on board stays.
    bad = mission_rows()
    bad[3] = (bad[3][0], bad[3][1], *enu_to_latlon(20.0, 0.0), 1.0, 0.0, 0.1)
    assert link.upload(bad) == mavlink.MAV_MISSION_DENIED
    link.drain(0.5)
    assert "mission refused: item 3 outside the fence (5 m, 0-3 m up)" in link.texts, link.texts
    assert len(link.download()) == len(rows)
    # Fly it: AUTO, arm; every item is reached, SER_W changes on the way, NAV_LAND disarms.
    link.m.set_mode("AUTO")
    link.recv("HEARTBEAT", lambda h: h.get_srcSystem() == 1 and h.custom_mode == 3)
    link.m.arducopter_arm()
    reached = []
    ser_w = []
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        msg = link.recv(("MISSION_ITEM_REACHED", "PARAM_VALUE", "HEARTBEAT"), timeout=90)
        if msg.get_type() == "MISSION_ITEM_REACHED" and msg.seq not in reached:
            reached.append(msg.seq)
        elif msg.get_type() == "PARAM_VALUE" and msg.param_id == "SER_W":
            ser_w.append(msg.param_value)
        elif (msg.get_type() == "HEARTBEAT" and msg.get_srcSystem() == 1 and reached
              and not msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED):
            break
    assert reached == list(range(1, len(rows))), (reached, link.texts)
    assert ser_w and ser_w[-1] == pytest.approx(0.8)
    sil.check_alive()


# ------------------------------------------------------------------------------------------- MAVProxy


class Console:
    """MAVProxy under a pipe: lines it prints are queued; `send` types a command."""

    def __init__(self, procs, argv, log: Path):
        self.p = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True, start_new_session=True)
        procs.adopt("mavproxy", self.p)
        self.lines: queue.Queue = queue.Queue()
        self.seen: list[str] = []
        self.log = log
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.p.stdout:
            self.lines.put(line.rstrip("\n"))

    def send(self, cmd: str) -> None:
        self.p.stdin.write(cmd + "\n")
        self.p.stdin.flush()

    def expect(self, pattern: str, timeout: float, since: "int | None" = None) -> str:
        """The next line matching `pattern`; with `since`, a line already seen from that index on
        counts too (for lines whose order MAVProxy does not fix, as its once-a-second mode report
        against the vehicle's messages)."""
        deadline = time.monotonic() + timeout
        rx = re.compile(pattern)
        if since is not None:
            for line in self.seen[since:]:
                if rx.search(line):
                    return line
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                continue
            self.seen.append(line)
            if rx.search(line):
                return line
        self.log.write_text("\n".join(self.seen))
        pytest.fail(f"MAVProxy never printed /{pattern}/ within {timeout} s:\n" + "\n".join(self.seen[-40:]))


def test_mavproxy_loads_a_qgc_wpl_file_flies_auto_sets_a_parameter_and_mavlogdump_reads_the_tlog(
        sil, procs, tmp_path, parm):
    mavproxy = VENV_BIN / "mavproxy.py"
    if not mavproxy.exists():
        pytest.fail(f"{mavproxy} is missing: install tests/python/requirements-nodeps.txt (--no-deps)")
    wpl = tmp_path / "square.waypoints"
    lines = ["QGC WPL 110"]
    for i, (cmd, frame, lat, lon, z, p1, p2) in enumerate(mission_rows()):
        lines.append("\t".join(map(str, [i, int(i == 0), frame, cmd, p1, p2, 0, 0,
                                         f"{lat:.8f}", f"{lon:.8f}", f"{z:.6f}", 1])))
    wpl.write_text("\n".join(lines) + "\n")
    state = tmp_path / "mavproxy"
    state.mkdir()
    con = Console(procs, [sys.executable, str(mavproxy), f"--master=udpin:127.0.0.1:{sil.ports[1]}",
                          f"--state-basedir={state}", "--aircraft=marq",
                          "--default-modules=log,param,wp,mode,arm,cmdlong"], tmp_path / "mavproxy.log")
    con.expect(r"Detected vehicle 1:1 on link 0", 30)
    con.expect(r"Received \d+ parameters", 30)
    con.send(f"wp load {wpl}")
    con.expect(r"Loaded 6 waypoint", 20)
    con.expect(r"Sent all 6 waypoints", 20)
    con.send("param set SER_W 0.7")
    wait_until(lambda: re.search(r"^SER_W\s+0\.7$", parm.read_text() if parm.exists() else "", re.M), 10,
               "SER_W 0.7 in the parameter file")
    con.send("mode AUTO")
    con.expect(r"Got COMMAND_ACK: DO_SET_MODE: ACCEPTED", 10)
    armed_at = len(con.seen)
    con.send("arm throttle")
    # MAVProxy prints MISSION_CURRENT changes as "waypoint N" and STATUSTEXT as "AP: ..."; its
    # "Mode AUTO" comes with its next heartbeat report, which a fast mission can outrun.
    con.expect(r"Mode AUTO", 20, since=armed_at)
    con.expect(r"^waypoint 4$", 60, since=armed_at)
    con.expect(r"AP: mission: NAV_LAND", 60, since=armed_at)
    con.expect(r"^DISARMED$", 60, since=armed_at)
    sil.check_alive()
    # mavlogdump.py (pymavlink's) reads the autopilot's tlog: the mission's progress is in it.
    time.sleep(0.8)  # the autopilot flushes its tlog twice a second
    r = subprocess.run([sys.executable, str(VENV_BIN / "mavlogdump.py"), "--types",
                        "MISSION_ITEM_REACHED,MISSION_ACK", str(sil.autopilot_tlog())],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    seqs = [int(x) for x in re.findall(r"MISSION_ITEM_REACHED \{seq : (\d+)", r.stdout)]
    assert sorted(set(seqs)) == [1, 2, 3, 4, 5], r.stdout[-2000:]
    assert "MISSION_ACK" in r.stdout


# ---------------------------------------------------------------------------- sil and the wind endpoint


def test_sil_passes_the_ground_control_options_on(procs, tmp_path):
    sil_bin = RELEASE / "sil"
    if not sil_bin.is_file():
        pytest.fail(f"{sil_bin} is missing: build it with `cargo build --release --bins`")
    hil, wind, listen, a, b = (free_udp_port() for _ in range(5))
    parm = tmp_path / "sil.parm"
    procs.start("sil", [str(sil_bin), "--lockstep", "--policy", "p-controller", "--runs", str(tmp_path / "runs"),
                        "--sim", f"127.0.0.1:{hil}", "--sim-gcs-listen", f"127.0.0.1:{wind}",
                        "--gcs", f"udpout:127.0.0.1:{a}", "--gcs", f"127.0.0.1:{b}",
                        "--gcs-listen", f"127.0.0.1:{listen}", "--params", str(parm)])
    # Both udpout endpoints get telemetry.
    for port in (a, b):
        m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
        assert m.wait_heartbeat(timeout=20) is not None, procs.logs()
        m.close()
    # The listening socket answers whoever talks to it; a set there lands in the parameter file.
    r = run_script("set_weight.py", "0.3", "--connect", f"udpout:127.0.0.1:{listen}", "--timeout", "20")
    assert r.returncode == 0, r.stderr + procs.logs()
    assert re.search(r"^SER_W\s+0\.3$", parm.read_text(), re.M)
    # The sim's wind endpoint: SIM_WIND_X set mid-session, echoed, and the sim says so.
    r = run_script("set_weight.py", "0.02", "--param", "SIM_WIND_X", "--connect",
                   f"udpout:127.0.0.1:{wind}", "--timeout", "20")
    assert r.returncode == 0 and "SIM_WIND_X = 0.02" in r.stdout, r.stderr + procs.logs()
    wait_until(lambda: "wind set by a ground station: (0.020, 0.000, 0.000) N" in procs.log("sil"), 10,
               "the sim to report the new wind")
    r = run_script("set_weight.py", "5", "--param", "SIM_WIND_Y", "--connect", f"udpout:127.0.0.1:{wind}",
                   "--timeout", "20")
    assert "SIM_WIND_Y=5 refused: the vehicle kept 0" in r.stderr, r.stderr


def test_wind_set_mid_flight_pushes_the_hovering_vehicle(sil):
    link = Link(sil.url(0))
    link.m.set_mode("GUIDED")
    link.m.arducopter_arm()
    link.m.mav.command_long_send(1, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 1.0)
    link.recv("STATUSTEXT", lambda t: "goal reached" in t.text, 60)
    before = link.recv("LOCAL_POSITION_NED")
    r = run_script("set_weight.py", "0.08", "--param", "SIM_WIND_X", "--connect",
                   f"udpout:127.0.0.1:{sil.wind_port}", "--timeout", "20")
    assert r.returncode == 0, r.stderr
    # East (ENU x) is NED y: the wind pushes the vehicle east before the planner pulls it back.
    pushed = link.recv("LOCAL_POSITION_NED", lambda p: p.y > before.y + 0.02, 30)
    assert pushed.y > before.y + 0.02
