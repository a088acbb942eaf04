"""Shared ground-control logic for the marq scripts: connect, wait, command/ack, parameters, frames, tlog.

The scripts in this folder (goto.py, set_weight.py, mission.py, telemetry_log.py, plot_tlog.py) stay
short by doing everything through this module. It talks plain MAVLink 2 through pymavlink, the way a
script talks to PX4 or ArduPilot SITL, and knows marq's contract (docs in README "Ground control"):

* the autopilot is system 1, component 1, an ArduPilot quadrotor: HEARTBEAT at 1 Hz with ArduCopter
  custom modes (AUTO 3, GUIDED 4, LOITER 5, LAND 9; STABILIZE 0 = idle on the ground);
* goals are SET_POSITION_TARGET_LOCAL_NED, mask 3576 (position only), MAV_FRAME_LOCAL_NED;
* the preference weight is the REAL32 parameter SER_W in [0, 1]; PARAM_VALUE's echo is the only ack.

Errors a user should see (no vehicle, a refused command, a timeout) are raised as `MarqError`, whose
message is one line; `run_main` turns it into ``name: error: ...`` on stderr and a non-zero exit, and
does the same for Ctrl-C, so no script ever prints a traceback.

Example::

    from marqlink import connect
    with connect("udpin:0.0.0.0:14550", timeout=10) as v:
        v.set_param("SER_W", 0.8)
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import struct
import sys
import time
from collections import deque
from typing import Callable, Iterable, Optional

# A Ctrl-C while pymavlink loads would be swallowed by one of its bare `except:` clauses (the script
# would carry on): hold it until the import is done, then raise it.
_held_sigint: list = []
try:
    _sigint = signal.signal(signal.SIGINT, lambda signum, frame: _held_sigint.append(signum))
except ValueError:  # not the main thread: nothing to hold
    _sigint = None



def _without_pymavlink() -> None:
    """Run by a Python that has no pymavlink (the system one, as `gcs-scripts/goto.py` starts it):
    re-run the script under the repository's venv if there is one, else say how to make it."""
    env = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), ".venv")
    venv = os.path.join(env, "bin", "python")
    # Compare environments, not interpreters: every venv's python links to the same base binary.
    inside = os.path.realpath(sys.prefix) == os.path.realpath(env)
    if os.path.exists(venv) and not inside and not os.environ.get("MARQ_REEXEC"):
        os.environ["MARQ_REEXEC"] = "1"
        os.execv(venv, [venv] + sys.argv)
    prog = os.path.basename(sys.argv[0])
    print(f"{prog}: error: pymavlink is not installed for {sys.executable}: in the repository run "
          f"`python3 -m venv .venv && .venv/bin/pip install -r gcs-scripts/requirements.txt`, "
          f"then run the script again", file=sys.stderr)
    sys.exit(2)


# pymavlink picks the wire version when it is imported: without this its first frames are MAVLink 1.
os.environ["MAVLINK20"] = "1"
try:
    from pymavlink import mavutil  # noqa: E402  (must follow the environment variable)
except ImportError:
    _without_pymavlink()

if _sigint is not None:
    signal.signal(signal.SIGINT, _sigint)
    if _held_sigint:
        raise KeyboardInterrupt

mavlink = mavutil.mavlink

DEFAULT_CONNECT = "udpin:0.0.0.0:14550"
# Position-only setpoint: ignore velocity, acceleration, yaw and yaw rate (a set bit means ignore).
POSITION_ONLY_MASK = 3576
# MAV_COMP_ID_MISSIONPLANNER: the component id GCSs conventionally use (never the vehicle's 1/1).
GCS_SYSTEM, GCS_COMPONENT = 255, 190
# ArduCopter custom-mode numbers, as the marq autopilot advertises them.
MODES = {"STABILIZE": 0, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9, "BRAKE": 17}
MODE_NAMES = {v: k for k, v in MODES.items()}
# MAV_RESULT names (pymavlink 2.4.50's bundled enum lacks some values, so keep our own table).
RESULTS = {
    0: "ACCEPTED",
    1: "TEMPORARILY_REJECTED",
    2: "DENIED",
    3: "UNSUPPORTED",
    4: "FAILED",
    5: "IN_PROGRESS",
    6: "CANCELLED",
    7: "COMMAND_LONG_ONLY",
    8: "COMMAND_INT_ONLY",
    9: "COMMAND_UNSUPPORTED_MAV_FRAME",
    10: "NOT_IN_CONTROL",
}
COMMAND_NAMES = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: "ARM_DISARM",
    mavlink.MAV_CMD_NAV_TAKEOFF: "NAV_TAKEOFF",
    mavlink.MAV_CMD_NAV_LAND: "NAV_LAND",
    mavlink.MAV_CMD_DO_SET_MODE: "DO_SET_MODE",
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: "SET_MESSAGE_INTERVAL",
    mavlink.MAV_CMD_REQUEST_MESSAGE: "REQUEST_MESSAGE",
}
# Messages only a vehicle sends: seeing one means a vehicle is there, before its heartbeat comes.
VEHICLE_TELEMETRY = {"LOCAL_POSITION_NED", "ATTITUDE", "GLOBAL_POSITION_INT", "SYS_STATUS",
                     "EXTENDED_SYS_STATE", "POSITION_TARGET_LOCAL_NED"}
# A vehicle silent this long is gone (QGroundControl says "communication lost" after 3.5 s).
LINK_LOST_S = 5.0


class MarqError(Exception):
    """A failure to report to the user as one line (no vehicle, refused command, timeout, bad input)."""

    def __init__(self, message: str, code: int = 1):
        super().__init__(message)
        self.code = code


# ----------------------------------------------------------------------------------------------- frames


def enu_to_ned(x: float, y: float, z: float) -> tuple[float, float, float]:
    """The paper's frame (x, y horizontal, z up) → MAVLink LOCAL_NED: swap x/y, negate z."""
    return (y, x, -z)


def ned_to_enu(x: float, y: float, z: float) -> tuple[float, float, float]:
    """LOCAL_NED → the paper's frame; the map is its own inverse."""
    return (y, x, -z)


def distance(a: Iterable[float], b: Iterable[float]) -> float:
    return math.sqrt(sum((p - q) ** 2 for p, q in zip(a, b)))


def as_float32(x: float) -> float:
    """`x` as it survives a trip through a MAVLink float field."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


# ------------------------------------------------------------------------------------------------- tlog


def encode_record(usec: int, frame: bytes) -> bytes:
    """One .tlog record: 8-byte big-endian microseconds since the Unix epoch, then the raw frame."""
    return struct.pack(">Q", usec) + bytes(frame)


class TlogWriter:
    """Appends .tlog records. We write them ourselves because pymavlink's `setup_logfile` logs
    nothing on UDP links. Flushes at least once a second so a killed logger loses little."""

    def __init__(self, path: str):
        try:
            self._f = open(path, "wb")
        except OSError as e:
            raise MarqError(f"cannot write {path}: {e.strerror}") from None
        self.path = path
        self.records = 0
        self._last_flush = time.monotonic()

    def write(self, frame: bytes, usec: Optional[int] = None) -> None:
        if usec is None:
            usec = int(time.time() * 1e6)
        self._f.write(encode_record(usec, frame))
        self.records += 1
        if time.monotonic() - self._last_flush > 1.0:
            self._f.flush()
            self._last_flush = time.monotonic()

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()


def read_tlog(path: str, types: Optional[Iterable[str]] = None) -> list:
    """Every message of a .tlog (optionally only some types), via pymavlink's own log reader.
    Each has `._timestamp` (s since the epoch), `get_type()`, `get_srcSystem()`."""
    if not os.path.isfile(path):
        raise MarqError(f"{path}: no such file", code=2)
    if os.path.getsize(path) == 0:
        return []
    try:
        log = mavutil.mavlink_connection(path, dialect="common")
    except Exception as e:  # pymavlink raises assorted errors on unreadable files
        raise MarqError(f"{path}: cannot open as a tlog: {e}", code=2) from None
    wanted = set(types) if types else None
    out = []
    try:
        while True:
            m = log.recv_match(type=list(wanted) if wanted else None)
            if m is None:
                break
            if m.get_type() == "BAD_DATA":
                continue
            out.append(m)
    finally:
        log.close()
    return out


# ---------------------------------------------------------------------------------------------- vehicle


class Vehicle:
    """One marq vehicle seen over a pymavlink connection, with its latest state.

    Every wait goes through `pump`, which reads messages, keeps the state below current, sends our
    GCS heartbeat once a second (the autopilot's link-loss failsafe watches for it) and notices a
    vehicle that went silent. Waits are bounded; none sleeps a fixed time.
    """

    def __init__(self, url: str, timeout: float = 10.0, on_frame: Optional[Callable[[bytes], None]] = None,
                 verbose: bool = False):
        self.url = url
        self.timeout = timeout
        self.verbose = verbose
        self.on_frame = on_frame
        try:
            self.conn = mavutil.mavlink_connection(
                url, source_system=GCS_SYSTEM, source_component=GCS_COMPONENT, dialect="common"
            )
        except OSError as e:
            raise MarqError(f"cannot open {url}: {e.strerror or e}") from None
        except Exception as e:
            raise MarqError(f"cannot open {url}: {e}") from None
        if on_frame is not None:
            # Frames we send, for a tlog of both directions (what MAVProxy and QGC log too).
            self.conn.mav.set_send_callback(lambda m: on_frame(m.get_msgbuf()))
        self.target_system = 0
        self.target_component = 0
        self.heartbeat = None
        self.last_heartbeat = 0.0  # monotonic time of the vehicle's latest heartbeat
        self.position = None  # LOCAL_POSITION_NED
        self.attitude = None  # ATTITUDE
        self.target = None  # POSITION_TARGET_LOCAL_NED
        self.params: dict[str, float] = {}
        self.statustext: deque = deque(maxlen=50)
        self.statustext_count = 0  # STATUSTEXTs seen so far, to pick out those after a request
        self._next_gcs_heartbeat = 0.0
        self._candidate = None  # (sys, comp) of a vehicle seen streaming before its heartbeat
        self._chunks: dict = {}  # STATUSTEXT id -> {chunk_seq: text} until the last chunk

    # -- plumbing

    def __enter__(self) -> "Vehicle":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:
            pass

    def send_gcs_heartbeat(self) -> None:
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self._next_gcs_heartbeat = time.monotonic() + 1.0

    def _is_vehicle_heartbeat(self, m) -> bool:
        # Other GCSs (MAVProxy, QGC) heartbeat on the same link; a vehicle is neither GCS nor INVALID.
        return m.type != mavlink.MAV_TYPE_GCS and m.autopilot != mavlink.MAV_AUTOPILOT_INVALID

    def _handle(self, m) -> None:
        t = m.get_type()
        if t == "HEARTBEAT":
            if not self._is_vehicle_heartbeat(m):
                return
            if self.target_system == 0:
                # Address it by what it says it is: pymavlink's wait_heartbeat would leave component 0.
                self.target_system, self.target_component = m.get_srcSystem(), m.get_srcComponent()
            if m.get_srcSystem() == self.target_system:
                self.heartbeat = m
                self.last_heartbeat = time.monotonic()
            return
        if self.target_system == 0 and t in VEHICLE_TELEMETRY and self._candidate is None:
            self._candidate = (m.get_srcSystem(), m.get_srcComponent())
        if self.target_system and m.get_srcSystem() != self.target_system:
            return
        if t == "LOCAL_POSITION_NED":
            self.position = m
        elif t == "ATTITUDE":
            self.attitude = m
        elif t == "POSITION_TARGET_LOCAL_NED":
            self.target = m
        elif t == "PARAM_VALUE":
            self.params[m.param_id] = m.param_value
        elif t == "STATUSTEXT":
            text = self._statustext(m)
            if text is None:
                return
            self.statustext.append(text)
            self.statustext_count += 1
            if self.verbose:
                print(f"vehicle: {text}", file=sys.stderr)

    def _statustext(self, m) -> Optional[str]:
        """A whole STATUSTEXT: texts longer than 50 bytes come in MAVLink 2 chunks sharing an `id`
        (chunk_seq 0, 1, ...; the last one shorter than 50 bytes). None until the last has come."""
        text = m.text
        msg_id = getattr(m, "id", 0)
        if not msg_id:
            return text
        parts = self._chunks.setdefault(msg_id, {})
        parts[getattr(m, "chunk_seq", 0)] = text
        if len(text.encode()) >= 50:
            return None
        whole = "".join(parts[i] for i in sorted(parts))
        del self._chunks[msg_id]
        return whole

    def pump(self, seconds: float) -> list:
        """Read and handle messages for up to `seconds`; returns them (vehicle's and others')."""
        got = []
        deadline = time.monotonic() + max(0.0, seconds)
        while True:
            now = time.monotonic()
            if now >= self._next_gcs_heartbeat:
                self.send_gcs_heartbeat()
            if self.heartbeat is not None and now - self.last_heartbeat > LINK_LOST_S:
                raise MarqError(f"vehicle lost: no heartbeat for {LINK_LOST_S:g} s on {self.url}")
            remaining = deadline - now
            if remaining <= 0 and got:
                return got
            m = self.conn.recv_match(blocking=True, timeout=min(max(remaining, 0.001), 0.1))
            if m is not None and m.get_type() != "BAD_DATA":
                if self.on_frame is not None:
                    self.on_frame(m.get_msgbuf())
                self._handle(m)
                got.append(m)
                continue
            if remaining <= 0:
                return got

    def wait_for(self, accept: Callable, timeout: float, what: str):
        """Pump until `accept(msg)` is truthy for a message from the vehicle; return that message."""
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise MarqError(f"timed out after {timeout:g} s waiting for {what}")
            for m in self.pump(min(remaining, 0.2)):
                if m.get_srcSystem() == self.target_system and accept(m):
                    return m

    def wait_vehicle(self, timeout: Optional[float] = None) -> None:
        """Wait for the vehicle's heartbeat; it tells us whom to address."""
        timeout = self.timeout if timeout is None else timeout
        self.send_gcs_heartbeat()  # the autopilot answers whoever talks to it
        deadline = time.monotonic() + timeout
        asked = False
        while self.heartbeat is None:
            if self._candidate is not None and not asked:
                # Heartbeats come once a second, telemetry ten times: once a vehicle shows up, ask
                # it for its heartbeat now (MAV_CMD_REQUEST_MESSAGE) rather than wait up to a second.
                self.conn.mav.command_long_send(*self._candidate, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                mavlink.MAVLINK_MSG_ID_HEARTBEAT, 0, 0, 0, 0, 0, 0)
                asked = True
            if time.monotonic() >= deadline:
                raise MarqError(f"no vehicle: no heartbeat on {self.url} within {timeout:g} s")
            self.pump(min(0.2, max(0.0, deadline - time.monotonic())))

    # -- state

    @property
    def armed(self) -> bool:
        return bool(self.heartbeat and self.heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> str:
        if self.heartbeat is None:
            return "UNKNOWN"
        return MODE_NAMES.get(self.heartbeat.custom_mode, f"MODE{self.heartbeat.custom_mode}")

    def position_ned(self) -> Optional[tuple[float, float, float]]:
        p = self.position
        return None if p is None else (p.x, p.y, p.z)

    def texts_since(self, count: int) -> list[str]:
        """The vehicle's STATUSTEXTs received after `statustext_count` was `count`."""
        n = min(self.statustext_count - count, len(self.statustext))
        return list(self.statustext)[len(self.statustext) - n:] if n > 0 else []

    # -- commands

    def command(self, command: int, *params: float, timeout: Optional[float] = None) -> int:
        """COMMAND_LONG and wait for its COMMAND_ACK; resend (confirmation+1) if no ACK within a second.
        Returns MAV_RESULT_ACCEPTED or raises MarqError naming the result and the vehicle's reason."""
        timeout = self.timeout if timeout is None else timeout
        p = list(params) + [0.0] * (7 - len(params))
        name = COMMAND_NAMES.get(command, str(command))
        deadline = time.monotonic() + timeout
        confirmation = 0
        last_refusal = None
        texts_before = self.statustext_count
        while time.monotonic() < deadline:
            self.conn.mav.command_long_send(self.target_system, self.target_component, command,
                                            confirmation, *p)
            resend_at = min(deadline, time.monotonic() + 1.0)
            while time.monotonic() < resend_at:
                for m in self.pump(min(0.2, resend_at - time.monotonic())):
                    if m.get_type() != "COMMAND_ACK" or m.command != command:
                        continue
                    if m.get_srcSystem() != self.target_system:
                        continue
                    if m.result == mavlink.MAV_RESULT_IN_PROGRESS:
                        resend_at = deadline  # the final ACK follows; do not resend meanwhile
                        continue
                    if m.result == mavlink.MAV_RESULT_ACCEPTED:
                        return m.result
                    if m.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED:
                        # "Not now" (e.g. the sim link is still coming up): ask again shortly.
                        last_refusal = m.result
                        self.pump(min(0.5, max(0.0, deadline - time.monotonic())))
                        resend_at = time.monotonic()
                        break
                    # The autopilot says why in a STATUSTEXT next to the ACK; give it a moment.
                    self.pump(0.1)
                    new = self.texts_since(texts_before)
                    why = f" ({new[-1]})" if new else ""
                    raise MarqError(f"{name} refused: {RESULTS.get(m.result, m.result)}{why}")
            confirmation = min(confirmation + 1, 255)
        if last_refusal is not None:
            new = self.texts_since(texts_before)
            why = f" ({new[-1]})" if new else ""
            raise MarqError(f"{name} refused: {RESULTS.get(last_refusal, last_refusal)} for "
                            f"{timeout:g} s{why}")
        raise MarqError(f"no COMMAND_ACK for {name} within {timeout:g} s")

    def set_mode(self, mode: str) -> None:
        mode = mode.upper()
        if mode not in MODES:
            raise MarqError(f"unknown mode {mode} (marq flies {', '.join(MODES)})", code=2)
        if self.mode == mode:
            return
        # The ACK is the answer (the next heartbeat, up to a second later, will show the mode too).
        self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODES[mode])

    def arm(self) -> None:
        if self.armed:
            return
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def land(self) -> None:
        self.command(mavlink.MAV_CMD_NAV_LAND)

    def request_interval(self, msg_id: int, hz: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL: `hz` messages a second (0 = the vehicle's default)."""
        self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz if hz > 0 else 0)

    # -- parameters

    @staticmethod
    def _param_answer(name: str) -> Callable:
        """The vehicle's answer about parameter `name`: its PARAM_VALUE, or the STATUSTEXT saying it
        has no such parameter (then there is no point waiting out the timeout)."""
        unknown = f"unknown parameter {name[:16]}"
        return lambda m: ((m.get_type() == "PARAM_VALUE" and m.param_id == name)
                          or (m.get_type() == "STATUSTEXT" and m.text == unknown))

    @staticmethod
    def _param_value(m, name: str) -> float:
        if m.get_type() == "STATUSTEXT":
            raise MarqError(f"{name}: the vehicle says \"{m.text}\" (see README \"Ground control\" "
                            f"for the parameter table)")
        return m.param_value

    def get_param(self, name: str, timeout: Optional[float] = None) -> float:
        timeout = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.conn.mav.param_request_read_send(self.target_system, self.target_component,
                                                  name.encode(), -1)
            try:
                m = self.wait_for(self._param_answer(name),
                                  min(1.0, max(0.01, deadline - time.monotonic())), "")
            except MarqError:
                continue
            return self._param_value(m, name)
        raise MarqError(f"no PARAM_VALUE for {name} within {timeout:g} s (unknown parameter?)")

    def set_param(self, name: str, value: float, timeout: Optional[float] = None) -> float:
        """PARAM_SET and wait for the PARAM_VALUE echo, the protocol's only acknowledgement. The echo
        carries the value the vehicle now has: if that is not what we asked for, the set was refused."""
        timeout = self.timeout if timeout is None else timeout
        if len(name) > 16:
            raise MarqError(f"parameter name {name} is longer than 16 characters", code=2)
        want = as_float32(value)
        deadline = time.monotonic() + timeout
        texts_before = self.statustext_count
        echoed = None
        while time.monotonic() < deadline and echoed is None:
            self.conn.mav.param_set_send(self.target_system, self.target_component, name.encode(),
                                         value, mavlink.MAV_PARAM_TYPE_REAL32)
            try:
                m = self.wait_for(self._param_answer(name),
                                  min(1.0, max(0.01, deadline - time.monotonic())), "")
            except MarqError:
                continue
            echoed = self._param_value(m, name)
        if echoed is None:
            raise MarqError(f"no PARAM_VALUE echo for {name} within {timeout:g} s (unknown parameter?)")
        if not _same(echoed, want):
            # Another GCS's parameter download may put an older PARAM_VALUE first: allow a moment
            # for ours before calling it a refusal.
            try:
                echoed = self.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name
                                       and _same(m.param_value, want), 0.3, "").param_value
            except MarqError:
                new = [t for t in self.texts_since(texts_before) if name in t]
                why = f" ({new[-1]})" if new else ""
                raise MarqError(f"{name}={value:g} refused: the vehicle kept {echoed:g}{why}") from None
        return echoed

    # -- goals

    def send_goal_ned(self, x: float, y: float, z: float) -> None:
        self.conn.mav.set_position_target_local_ned_send(
            0, self.target_system, self.target_component, mavlink.MAV_FRAME_LOCAL_NED,
            POSITION_ONLY_MASK, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0)

    def set_goal_ned(self, goal: tuple[float, float, float], timeout: Optional[float] = None) -> bool:
        """Send a goal until the vehicle echoes it in POSITION_TARGET_LOCAL_NED (True) or says it refused
        it (MarqError). A vehicle that never echoes targets gets the benefit of the doubt (False)."""
        timeout = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.send_goal_ned(*goal)
            resend_at = min(deadline, time.monotonic() + 0.5)
            while time.monotonic() < resend_at:
                for m in self.pump(min(0.1, resend_at - time.monotonic())):
                    if m.get_srcSystem() != self.target_system:
                        continue
                    t = m.get_type()
                    if t == "POSITION_TARGET_LOCAL_NED" and distance((m.x, m.y, m.z), goal) < 1e-3:
                        return True
                    if t == "STATUSTEXT" and "refused" in m.text and (
                            "goal" in m.text or "setpoint" in m.text):
                        raise MarqError(f"vehicle: {m.text}")
        return False

    def wait_arrival(self, goal: tuple[float, float, float], tolerance: float, settle: float,
                     timeout: float) -> float:
        """Wait until LOCAL_POSITION_NED has stayed within `tolerance` of `goal` for `settle` seconds
        of *vehicle* time (time_boot_ms: in lockstep the sim runs faster than the wall clock).
        Returns the final distance [m]; raises MarqError on timeout with the closest approach."""
        deadline = time.monotonic() + timeout
        inside_since = None
        inside_wall = 0.0
        best = math.inf
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                err = "no position received" if best == math.inf else f"closest {best * 100:.1f} cm"
                raise MarqError(f"goal not reached within {timeout:g} s ({err}, tolerance "
                                f"{tolerance * 100:.1f} cm)")
            for m in self.pump(min(remaining, 0.2)):
                if m.get_type() != "LOCAL_POSITION_NED" or m.get_srcSystem() != self.target_system:
                    continue
                d = distance((m.x, m.y, m.z), goal)
                best = min(best, d)
                if d > tolerance:
                    inside_since = None
                    continue
                if inside_since is None:
                    inside_since = m.time_boot_ms
                    inside_wall = time.monotonic()
                # Vehicle time normally; the wall clock as a fallback should the vehicle's clock
                # stall (a u32 of milliseconds saturates after 49.7 days of lockstep sim time).
                if ((m.time_boot_ms - inside_since) / 1000.0 >= settle
                        or time.monotonic() - inside_wall >= settle):
                    return d


def _same(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-6 * max(1.0, abs(b))


def connect(url: str = DEFAULT_CONNECT, timeout: float = 10.0, **kw) -> Vehicle:
    """Open the link and wait (at most `timeout` s) for the vehicle's heartbeat."""
    v = Vehicle(url, timeout, **kw)
    try:
        v.wait_vehicle()
    except BaseException:
        v.close()
        raise
    return v


# -------------------------------------------------------------------------------------------- CLI glue


def parser(doc: str) -> argparse.ArgumentParser:
    """A script's argument parser from its module docstring: the first paragraph is the
    description, the rest (usage examples) the epilog, laid out as written."""
    first, *rest = doc.split("\n\n")
    return argparse.ArgumentParser(description=first, epilog="\n\n".join(rest),
                                   formatter_class=argparse.RawDescriptionHelpFormatter)


def add_common_args(parser, timeout: float = 10.0) -> None:
    parser.add_argument("--connect", default=DEFAULT_CONNECT, metavar="URL",
                        help=f"pymavlink connection string (default {DEFAULT_CONNECT}: listen where the "
                             "autopilot sends)")
    parser.add_argument("--timeout", type=positive_float, default=timeout, metavar="S",
                        help=f"seconds to wait for the vehicle and for each reply (default {timeout:g})")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="print the vehicle's STATUSTEXT messages on stderr")


def positive_float(s: str) -> float:
    import argparse

    try:
        x = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{s!r} is not a number") from None
    if not math.isfinite(x) or x <= 0:
        raise argparse.ArgumentTypeError(f"{s!r} must be a positive number")
    return x


def finite_float(s: str) -> float:
    import argparse

    try:
        x = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{s!r} is not a number") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"{s!r} is not a finite number")
    return x


def run_main(main: Callable[[], int]) -> None:
    """Run a script's main: MarqError, Ctrl-C, SIGTERM and anything unexpected become one line on
    stderr and a non-zero exit code (1 error, 2 bad input, 130 interrupted, 143 terminated)."""
    prog = os.path.basename(sys.argv[0])

    def on_term(signum, frame):
        raise SystemExit(143)

    signal.signal(signal.SIGTERM, on_term)
    try:
        code = main()
    except MarqError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        code = e.code
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        code = 130
    except BrokenPipeError:
        code = 1
    except SystemExit:
        raise
    except Exception as e:  # a bug of ours: still one line, with the type to find it by
        print(f"{prog}: error: {type(e).__name__}: {e}", file=sys.stderr)
        code = 1
    sys.exit(code or 0)
