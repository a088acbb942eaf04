"""A tiny fake marq vehicle on pymavlink, to test the scripts' behaviour without the Rust binaries.

It speaks the same contract as the autopilot (system 1/1, ArduCopter modes, COMMAND_ACK for every
command, PARAM_VALUE echo, POSITION_TARGET_LOCAL_NED echo of goals) from a `udpout` socket towards
the script's `udpin` port, and flies a point mass straight to its goal at 1 m/s of its own clock,
which runs 5x faster than the wall clock (as a lockstep sim does). Knobs let a test make it refuse
commands or parameters, or fall silent (after a time, or after the first goal).
"""

from __future__ import annotations

import math
import os
import threading
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink

MODES = {0: "STABILIZE", 4: "GUIDED", 5: "LOITER", 9: "LAND"}
PARAM_RANGES = {"SER_W": (0.0, 1.0), "ARR_TOL": (0.005, 1.0)}


class FakeVehicle:
    def __init__(self, port: int, *, refuse_commands: dict | None = None, refuse_params=(),
                 heartbeat_hz: float = 5.0, speed: float = 1.0, time_scale: float = 5.0,
                 silent_after: float | None = None, silent_after_goal: float | None = None,
                 answer_unknown: bool = True):
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                               source_component=1, dialect="common")
        self.refuse_commands = refuse_commands or {}
        self.refuse_params = set(refuse_params)
        self.heartbeat_hz = heartbeat_hz
        self.speed = speed
        self.time_scale = time_scale
        self.silent_after = silent_after
        self.silent_after_goal = silent_after_goal  # seconds after the first goal: fall silent
        self.answer_unknown = answer_unknown  # say "unknown parameter X" (marq does; a bare link may not)
        self._goal_at = None
        self.armed = False
        self.mode = 0
        self.pos = [0.0, 0.0, 0.0]  # NED
        self.goal = None
        self.params = {"SER_W": 0.5, "ARR_TOL": 0.05}
        self.received: list = []  # every message from the GCS side
        self.commands: list = []  # (command, target_component) in arrival order
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._t0 = time.monotonic()

    # -- lifecycle

    def __enter__(self) -> "FakeVehicle":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.conn.close()

    def sim_time(self) -> float:
        return (time.monotonic() - self._t0) * self.time_scale

    # -- behaviour

    def _statustext(self, text: str, severity: int = 4) -> None:
        self.conn.mav.statustext_send(severity, text.encode()[:50])

    def _ack(self, command: int, result: int) -> None:
        self.conn.mav.command_ack_send(command, result)

    def _param_value(self, name: str) -> None:
        names = list(self.params)
        self.conn.mav.param_value_send(name.encode(), self.params[name], mavlink.MAV_PARAM_TYPE_REAL32,
                                       len(names), names.index(name))

    def _handle(self, m) -> None:
        t = m.get_type()
        self.received.append(m)
        if t == "COMMAND_LONG":
            self.commands.append((m.command, m.target_component))
            if m.command in self.refuse_commands:
                self._statustext(f"command {m.command} refused by the fake")
                self._ack(m.command, self.refuse_commands[m.command])
                return
            if m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                self.armed = m.param1 == 1
            elif m.command == mavlink.MAV_CMD_DO_SET_MODE:
                if int(m.param2) not in MODES:
                    self._statustext(f"mode {int(m.param2)} not supported")
                    self._ack(m.command, mavlink.MAV_RESULT_DENIED)
                    return
                self.mode = int(m.param2)
            elif m.command == mavlink.MAV_CMD_REQUEST_MESSAGE and int(m.param1) == 0:
                self._ack(m.command, mavlink.MAV_RESULT_ACCEPTED)
                self._heartbeat()
                return
            elif m.command == mavlink.MAV_CMD_NAV_LAND:
                self.mode = 9
                self.goal = [self.pos[0], self.pos[1], 0.0]
            self._ack(m.command, mavlink.MAV_RESULT_ACCEPTED)
        elif t == "PARAM_SET":
            name = m.param_id
            if name not in self.params:
                if self.answer_unknown:
                    self._statustext(f"unknown parameter {name}")
                return  # like ArduPilot: no echo for a parameter that does not exist
            lo, hi = PARAM_RANGES.get(name, (-math.inf, math.inf))
            if name in self.refuse_params or not lo <= m.param_value <= hi:
                self._statustext(f"{name} refused: outside [{lo:g}, {hi:g}]")
            else:
                self.params[name] = m.param_value
            self._param_value(name)
        elif t == "PARAM_REQUEST_READ":
            if m.param_id in self.params:
                self._param_value(m.param_id)
        elif t == "SET_POSITION_TARGET_LOCAL_NED":
            if self.mode != 4:
                self._statustext("goal refused: not in GUIDED")
            elif not self.armed:
                self._statustext("goal refused: not armed")
            else:
                self.goal = [m.x, m.y, m.z]
                if self._goal_at is None:
                    self._goal_at = time.monotonic()

    def _step(self, dt: float) -> None:
        if self.goal is None or not self.armed:
            return
        d = [g - p for g, p in zip(self.goal, self.pos)]
        n = math.sqrt(sum(x * x for x in d))
        step = self.speed * dt
        if n <= step:
            self.pos = list(self.goal)
        else:
            self.pos = [p + x / n * step for p, x in zip(self.pos, d)]
        if self.mode == 9 and abs(self.pos[2]) < 1e-6:
            self.armed = False
            self.goal = None

    def _telemetry(self) -> None:
        ms = int(self.sim_time() * 1000)
        x, y, z = self.pos
        self.conn.mav.local_position_ned_send(ms, x, y, z, 0, 0, 0)
        self.conn.mav.attitude_send(ms, 0.01, -0.02, 0.5, 0, 0, 0)
        if self.goal is not None:
            gx, gy, gz = self.goal
            self.conn.mav.position_target_local_ned_send(ms, mavlink.MAV_FRAME_LOCAL_NED, 3576,
                                                         gx, gy, gz, 0, 0, 0, 0, 0, 0, 0, 0)

    def _heartbeat(self) -> None:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, base,
                                     self.mode, mavlink.MAV_STATE_ACTIVE if self.armed else
                                     mavlink.MAV_STATE_STANDBY)

    def _run(self) -> None:
        next_hb = 0.0
        last = self.sim_time()
        while not self._stop.is_set():
            now = time.monotonic()
            silent = self.silent_after is not None and now - self._t0 > self.silent_after
            silent |= (self.silent_after_goal is not None and self._goal_at is not None
                       and now - self._goal_at > self.silent_after_goal)
            if silent:
                self._stop.wait(0.05)
                continue
            while True:
                m = self.conn.recv_match(blocking=False)
                if m is None:
                    break
                if m.get_type() != "BAD_DATA":
                    self._handle(m)
            if now >= next_hb:
                self._heartbeat()
                next_hb = now + 1.0 / self.heartbeat_hz
            t = self.sim_time()
            self._step(t - last)
            last = t
            self._telemetry()
            self._stop.wait(0.02)
