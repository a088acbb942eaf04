#!/usr/bin/env python3
"""Fly the marq vehicle to one position and report how close it got.

Coordinates are MAVLink LOCAL_NED metres from home by default (x north, y east, z down, so 1 m up is
z = -1); with --enu they are in the paper's frame (x, y horizontal, z up). Unless --no-prepare is
given, the script first does what the goal needs: switch to GUIDED and arm (marq's planner takes off
by itself toward a goal from the ground, so no NAV_TAKEOFF is needed). It then sends the goal,
waits for the vehicle to echo it, and waits until the vehicle has stayed within --tolerance of it
for --settle seconds of vehicle time. It prints the final error and exits 0; on no vehicle, a refused
command or goal, or a timeout it prints one line on stderr and exits non-zero.

Example (the paper's evaluation target, 1 m above home):

    ./goto.py --enu 0 0 1
    ./goto.py 0 0 -1 --connect udpin:127.0.0.1:14550 --tolerance 0.05
"""

import sys

try:  # Ctrl-C while pymavlink loads is a clean exit too, not a traceback
    import marqlink
    from marqlink import MarqError
except KeyboardInterrupt:
    print(f"{sys.argv[0].rsplit('/', 1)[-1]}: interrupted", file=sys.stderr)
    sys.exit(130)


def main() -> int:
    ap = marqlink.parser(__doc__)
    ap.add_argument("x", type=marqlink.finite_float, help="north (NED) or x (--enu) [m]")
    ap.add_argument("y", type=marqlink.finite_float, help="east (NED) or y (--enu) [m]")
    ap.add_argument("z", type=marqlink.finite_float, help="down (NED, negative is up) or up (--enu) [m]")
    ap.add_argument("--enu", action="store_true", help="X Y Z are in the paper's frame (z up)")
    ap.add_argument("--tolerance", type=marqlink.positive_float, default=0.10, metavar="M",
                    help="arrived when this close to the goal [m] (default 0.10)")
    ap.add_argument("--settle", type=float, default=0.5, metavar="S",
                    help="... for this long in vehicle time [s] (default 0.5)")
    ap.add_argument("--arrival-timeout", type=marqlink.positive_float, default=120.0, metavar="S",
                    help="give up if not arrived within this many wall-clock seconds (default 120)")
    ap.add_argument("--no-prepare", action="store_true",
                    help="do not switch to GUIDED or arm: fail if the vehicle is not ready")
    ap.add_argument("--no-wait", action="store_true", help="send the goal and exit without waiting")
    marqlink.add_common_args(ap)
    a = ap.parse_args()

    goal = marqlink.enu_to_ned(a.x, a.y, a.z) if a.enu else (a.x, a.y, a.z)
    with marqlink.connect(a.connect, a.timeout, verbose=a.verbose) as v:
        goto(v, goal, a.tolerance, a.settle, a.arrival_timeout, prepare=not a.no_prepare,
             wait=not a.no_wait, enu=a.enu)
    return 0


def make_ready(v: marqlink.Vehicle, allowed: bool = True) -> None:
    """GUIDED and armed, or an error saying what is missing."""
    if not allowed:
        if v.mode != "GUIDED" or not v.armed:
            raise MarqError(f"vehicle not ready for a goal (mode {v.mode}, "
                            f"{'armed' if v.armed else 'disarmed'}); drop --no-prepare to fix that")
        return
    v.set_mode("GUIDED")
    v.arm()


def goto(v: marqlink.Vehicle, goal, tolerance: float, settle: float, arrival_timeout: float,
         prepare: bool = True, wait: bool = True, enu: bool = False, label: str = "goal") -> float:
    """Make ready, send `goal` (NED), wait for arrival; print and return the final error [m]."""
    make_ready(v, prepare)
    shown = marqlink.ned_to_enu(*goal) if enu else goal
    frame = "ENU" if enu else "NED"
    if not v.set_goal_ned(goal):
        print(f"warning: the vehicle did not echo the {label} in POSITION_TARGET_LOCAL_NED",
              flush=True)
    if not wait:
        print(f"{label} sent: {frame} {fmt(shown)}", flush=True)
        return float("nan")
    err = v.wait_arrival(goal, tolerance, settle, arrival_timeout)
    pos = v.position_ned()
    here = marqlink.ned_to_enu(*pos) if enu else pos
    print(f"{label} reached: {frame} {fmt(shown)}, at {fmt(here)}, error {err * 100:.1f} cm",
          flush=True)
    return err


def fmt(p) -> str:
    return "(" + ", ".join(f"{c:+.3f}" for c in p) + ")"


if __name__ == "__main__":
    marqlink.run_main(main)
