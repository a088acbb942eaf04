#!/usr/bin/env python3
"""Fly a mission file: waypoints and weight changes, in order, reporting arrival per waypoint.

The file (JSON, or YAML for .yaml/.yml) is either a list of steps or a mapping with `steps` and
optional defaults. Each step does exactly one thing:

    goto: [X, Y, Z]      fly there (frame below) and wait for arrival; optional `tolerance: M`
    ser_w: W             set the preference weight SER_W (0..1), checked by its PARAM_VALUE echo
    param: {NAME: V}     set other REAL32 parameters the same way
    land: true           land and wait until the vehicle disarms on touchdown

and may carry a `name` used in the report. Defaults: `frame: ned` (or `enu`, the paper's frame, z
up), `tolerance: 0.10` m. The file is checked completely before anything is sent; a bad file is one
line on stderr naming the step and exit 2. Like goto.py the script switches to GUIDED and arms when
a goto needs it (unless --no-prepare).

Example (mission.yaml):

    frame: enu
    steps:
      - goto: [0, 0, 1]
      - ser_w: 0.9
      - goto: [0.5, 0, 1]
        tolerance: 0.05
      - land: true

    ./mission.py mission.yaml --connect udpin:127.0.0.1:14550
"""

import json
import math
import os
import sys

try:  # Ctrl-C while pymavlink loads is a clean exit too, not a traceback
    import marqlink
    from marqlink import MarqError
except KeyboardInterrupt:
    print(f"{sys.argv[0].rsplit('/', 1)[-1]}: interrupted", file=sys.stderr)
    sys.exit(130)

ACTIONS = ("goto", "ser_w", "param", "land")
STEP_KEYS = set(ACTIONS) | {"tolerance", "name"}
TOP_KEYS = {"steps", "frame", "tolerance"}


def _bad(source: str, msg: str) -> MarqError:
    return MarqError(f"{source}: {msg}", code=2)


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def load_mission(path: str) -> dict:
    """Read and validate a mission file; see `validate_mission` for the result."""
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise MarqError(f"{path}: {e.strerror}", code=2) from None
    ext = os.path.splitext(path)[1].lower()
    if ext in (".yaml", ".yml"):
        import yaml

        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            where = f" at line {mark.line + 1}" if mark is not None else ""
            problem = getattr(e, "problem", None) or str(e).splitlines()[0]
            raise MarqError(f"{path}: not valid YAML{where}: {problem}", code=2) from None
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise MarqError(f"{path}: not valid JSON at line {e.lineno}: {e.msg}", code=2) from None
    return validate_mission(data, path)


def validate_mission(data, source: str = "mission") -> dict:
    """Check a parsed mission and normalise it to {"frame", "steps": [dict(action, value, tolerance,
    name)]}; goto targets are converted to NED here. Raises MarqError (code 2) naming the step."""
    frame, tolerance = "ned", 0.10
    if isinstance(data, dict):
        unknown = sorted(set(data) - TOP_KEYS)
        if unknown:
            raise _bad(source, f"unknown key {unknown[0]!r} (allowed: {', '.join(sorted(TOP_KEYS))})")
        frame = data.get("frame", frame)
        if frame not in ("ned", "enu"):
            raise _bad(source, f"frame must be 'ned' or 'enu', got {frame!r}")
        tolerance = data.get("tolerance", tolerance)
        if not _number(tolerance) or tolerance <= 0:
            raise _bad(source, f"tolerance must be a positive number, got {tolerance!r}")
        if "steps" not in data:
            raise _bad(source, "no 'steps' list")
        steps = data["steps"]
    elif isinstance(data, list):
        steps = data
    elif data is None:
        raise _bad(source, "empty file")
    else:
        raise _bad(source, "must be a list of steps or a mapping with 'steps'")
    if not isinstance(steps, list):
        raise _bad(source, "'steps' must be a list")
    if not steps:
        raise _bad(source, "no steps")
    out = []
    waypoints = 0
    for i, step in enumerate(steps, 1):
        where = f"{source}: step {i}"
        if not isinstance(step, dict):
            raise MarqError(f"{where}: must be a mapping like {{goto: [x, y, z]}}, got {step!r}", code=2)
        unknown = sorted(set(step) - STEP_KEYS)
        if unknown:
            raise MarqError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(ACTIONS)}, "
                            "tolerance, name)", code=2)
        actions = [k for k in ACTIONS if k in step]
        if len(actions) != 1:
            raise MarqError(f"{where}: needs exactly one of {', '.join(ACTIONS)}, got "
                            f"{', '.join(actions) or 'none'}", code=2)
        action = actions[0]
        value = step[action]
        waypoints += action == "goto"
        name = step.get("name", f"waypoint {waypoints}" if action == "goto" else f"step {i}")
        if not isinstance(name, str):
            raise MarqError(f"{where}: name must be a string", code=2)
        tol = step.get("tolerance", tolerance)
        if "tolerance" in step and action != "goto":
            raise MarqError(f"{where}: tolerance only applies to goto", code=2)
        if not _number(tol) or tol <= 0:
            raise MarqError(f"{where}: tolerance must be a positive number, got {tol!r}", code=2)
        if action == "goto":
            if not (isinstance(value, list) and len(value) == 3 and all(_number(c) for c in value)):
                raise MarqError(f"{where}: goto needs three finite numbers [x, y, z], got {value!r}",
                                code=2)
            value = tuple(float(c) for c in value)
            value = marqlink.enu_to_ned(*value) if frame == "enu" else value
        elif action == "ser_w":
            if not _number(value) or not 0.0 <= value <= 1.0:
                raise MarqError(f"{where}: ser_w must be a number in [0, 1], got {value!r}", code=2)
            value = float(value)
        elif action == "param":
            if not isinstance(value, dict) or not value:
                raise MarqError(f"{where}: param needs a mapping {{NAME: value}}, got {value!r}", code=2)
            for k, x in value.items():
                if not isinstance(k, str) or not 0 < len(k) <= 16:
                    raise MarqError(f"{where}: parameter name {k!r} must be 1-16 characters", code=2)
                if not _number(x):
                    raise MarqError(f"{where}: parameter {k} needs a finite number, got {x!r}", code=2)
            value = {k: float(x) for k, x in value.items()}
        elif action == "land":
            if value is not True:
                raise MarqError(f"{where}: land takes true, got {value!r}", code=2)
        out.append({"action": action, "value": value, "tolerance": float(tol), "name": name})
    return {"frame": frame, "steps": out}


def fly(v: marqlink.Vehicle, mission: dict, settle: float, arrival_timeout: float,
        prepare: bool = True) -> list:
    """Run the steps; returns the arrival errors [m] of the waypoints."""
    import goto as goto_script

    enu = mission["frame"] == "enu"
    waypoints = [s for s in mission["steps"] if s["action"] == "goto"]
    errors = []
    for step in mission["steps"]:
        a, value = step["action"], step["value"]
        if a == "goto":
            label = f"{step['name']} ({len(errors) + 1}/{len(waypoints)} waypoints)"
            errors.append(goto_script.goto(v, value, step["tolerance"], settle, arrival_timeout,
                                           prepare=prepare, enu=enu, label=label))
        elif a == "ser_w":
            print(f"{step['name']}: SER_W = {v.set_param('SER_W', value):g} (echoed)", flush=True)
        elif a == "param":
            for k, x in value.items():
                print(f"{step['name']}: {k} = {v.set_param(k, x):g} (echoed)", flush=True)
        elif a == "land":
            v.land()
            v.wait_for(lambda m: m.get_type() == "HEARTBEAT"
                       and not m.base_mode & marqlink.mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
                       arrival_timeout, "the vehicle to land and disarm")
            print(f"{step['name']}: landed and disarmed", flush=True)
    return errors


def main() -> int:
    ap = marqlink.parser(__doc__)
    ap.add_argument("file", help="mission file (.json, .yaml or .yml)")
    ap.add_argument("--settle", type=float, default=0.5, metavar="S",
                    help="a waypoint counts once the vehicle stayed within tolerance this long "
                         "(vehicle time, default 0.5)")
    ap.add_argument("--arrival-timeout", type=marqlink.positive_float, default=120.0, metavar="S",
                    help="wall-clock seconds allowed per waypoint or landing (default 120)")
    ap.add_argument("--no-prepare", action="store_true",
                    help="do not switch to GUIDED or arm: fail if the vehicle is not ready")
    ap.add_argument("--check", action="store_true", help="only validate the file, fly nothing")
    marqlink.add_common_args(ap)
    a = ap.parse_args()

    mission = load_mission(a.file)  # before connecting: a bad file never moves the vehicle
    if a.check:
        n = sum(s["action"] == "goto" for s in mission["steps"])
        print(f"{a.file}: {len(mission['steps'])} steps, {n} waypoints, frame {mission['frame']}: ok")
        return 0
    with marqlink.connect(a.connect, a.timeout, verbose=a.verbose) as v:
        errors = fly(v, mission, a.settle, a.arrival_timeout, prepare=not a.no_prepare)
    if errors:
        worst = max(errors)
        print(f"mission complete: {len(errors)} waypoints reached, worst error {worst * 100:.1f} cm",
              flush=True)
    else:
        print("mission complete", flush=True)
    return 0


if __name__ == "__main__":
    marqlink.run_main(main)
