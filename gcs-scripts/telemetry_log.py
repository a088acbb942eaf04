#!/usr/bin/env python3
"""Record the ground-control link to a .tlog and print live position, attitude, mode and SER_W.

Every frame received from the link and every frame this script sends (its GCS heartbeat, the SER_W
requests) is written as a .tlog record, 8-byte big-endian microseconds since the Unix epoch followed
by the frame as on the wire, the format QGroundControl, MAVProxy and pymavlink read. (pymavlink's own
setup_logfile writes nothing on UDP links, so the records are written here.) Being a GCS it sends a
heartbeat once a second, which also keeps the autopilot's GCS-loss failsafe quiet. It stops on
Ctrl-C (exit 130), SIGTERM or after --duration (exit 0), flushes the file and prints how many records
it wrote; without a vehicle heartbeat within --timeout it exits 1 (the file keeps whatever arrived).

Example:

    ./telemetry_log.py --out flight.tlog
    ./telemetry_log.py --connect udpin:127.0.0.1:14551 --duration 30 --rate 2 --enu
"""

import math
import sys
import time

try:  # Ctrl-C while pymavlink loads is a clean exit too, not a traceback
    import marqlink
except KeyboardInterrupt:
    print(f"{sys.argv[0].rsplit('/', 1)[-1]}: interrupted", file=sys.stderr)
    sys.exit(130)


def main() -> int:
    ap = marqlink.parser(__doc__)
    ap.add_argument("--out", default=None, metavar="FILE",
                    help="tlog to write (default flight-YYYYmmdd-HHMMSS.tlog here)")
    ap.add_argument("--duration", type=marqlink.positive_float, default=None, metavar="S",
                    help="stop after this many seconds (default: until Ctrl-C or SIGTERM)")
    ap.add_argument("--rate", type=float, default=1.0, metavar="HZ",
                    help="status lines per second on stdout (0 = none; default 1)")
    ap.add_argument("--enu", action="store_true", help="print positions in the paper's frame (z up)")
    marqlink.add_common_args(ap)
    a = ap.parse_args()

    out = a.out or time.strftime("flight-%Y%m%d-%H%M%S.tlog")
    log = marqlink.TlogWriter(out)
    v = None
    stopped = 0  # 130 once a Ctrl-C ended the log, as every script exits on Ctrl-C
    try:
        v = marqlink.Vehicle(a.connect, a.timeout, on_frame=log.write, verbose=True)
        v.wait_vehicle()
        print(f"logging {a.connect} to {out} (vehicle {v.target_system}:{v.target_component})",
              flush=True)
        record(v, a.duration, a.rate, a.enu)
    except KeyboardInterrupt:
        stopped = 130  # a normal way to stop a logger: finish the file below, then say so
    except SystemExit:
        pass  # SIGTERM: the way a supervisor stops a logger; the file is whole, exit 0
    finally:
        if v is not None:
            v.close()
        log.close()
        print(f"wrote {log.records} records to {out}", file=sys.stderr, flush=True)
    if v is None or v.heartbeat is None:
        if stopped:
            raise marqlink.MarqError("stopped before any vehicle heartbeat arrived", code=130)
        raise marqlink.MarqError(f"no vehicle: no heartbeat on {a.connect} within {a.timeout:g} s")
    if stopped:
        print(f"{sys.argv[0].rsplit('/', 1)[-1]}: interrupted", file=sys.stderr, flush=True)
    return stopped


def record(v: marqlink.Vehicle, duration, rate: float, enu: bool) -> None:
    start = time.monotonic()
    next_line = start
    next_ser_w = start
    while duration is None or time.monotonic() - start < duration:
        v.pump(0.05)
        now = time.monotonic()
        if now >= next_ser_w and "SER_W" not in v.params:
            # Ask once a second until it comes; later changes arrive as PARAM_VALUE echoes anyway.
            v.conn.mav.param_request_read_send(v.target_system, v.target_component, b"SER_W", -1)
            next_ser_w = now + 1.0
        if rate > 0 and now >= next_line:
            print(status_line(v, enu), flush=True)
            next_line = now + 1.0 / rate


def status_line(v: marqlink.Vehicle, enu: bool) -> str:
    p = v.position
    if p is None:
        pos = "pos -"
    else:
        xyz = marqlink.ned_to_enu(p.x, p.y, p.z) if enu else (p.x, p.y, p.z)
        pos = f"t {p.time_boot_ms / 1000:8.2f} s  pos {'ENU' if enu else 'NED'} " + " ".join(
            f"{c:+7.3f}" for c in xyz)
    at = v.attitude
    att = "att -" if at is None else "att rpy " + " ".join(
        f"{math.degrees(x):+6.1f}" for x in (at.roll, at.pitch, at.yaw)) + " deg"
    w = v.params.get("SER_W")
    ser_w = "SER_W -" if w is None else f"SER_W {w:.3f}"
    return f"{pos}  {att}  {v.mode} {'armed' if v.armed else 'disarmed'}  {ser_w}"


if __name__ == "__main__":
    marqlink.run_main(main)
