#!/usr/bin/env python3
"""Plot a marq .tlog: trajectory, altitude, distance to goal and SER_W over time, as one PNG.

Reads any .tlog of the GCS link (the autopilot's own `--tlog DIR` files, telemetry_log.py's, or
MAVProxy's flight.tlog) with pymavlink. The vehicle's positions come from LOCAL_POSITION_NED, its
goals from POSITION_TARGET_LOCAL_NED (or, if the vehicle never echoed them, from the
SET_POSITION_TARGET_LOCAL_NED frames a GCS sent), SER_W from PARAM_VALUE. Time is the vehicle's own
clock (time_boot_ms; in lockstep the sim runs faster than the wall clock) unless --time wall.
A missing or unreadable file, or one with no positions, is one line on stderr and exit 2 (bad input,
as mission.py's bad mission file); a PNG that cannot be written exits 1.

Example:

    ./plot_tlog.py flight.tlog                 # writes flight.png
    ./plot_tlog.py runs/gcs.tlog --enu -o trajectory.png
"""

import os
import sys

try:  # Ctrl-C while pymavlink loads is a clean exit too, not a traceback
    import marqlink
    from marqlink import MarqError
except KeyboardInterrupt:
    print(f"{sys.argv[0].rsplit('/', 1)[-1]}: interrupted", file=sys.stderr)
    sys.exit(130)


GUIDED = marqlink.MODES["GUIDED"]
ARMED = marqlink.mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def extract(path: str) -> dict:
    """The series to plot, as numpy arrays (positions NED): wall and boot times, pos (n×3), goal_wall,
    goal (k×3), ser_w_wall, ser_w, dist (distance to the goal active at each position; NaN before any
    goal and whenever the vehicle's heartbeat says it is not flying GUIDED, armed)."""
    import numpy as np

    msgs = marqlink.read_tlog(path, types=["HEARTBEAT", "LOCAL_POSITION_NED", "POSITION_TARGET_LOCAL_NED",
                                           "SET_POSITION_TARGET_LOCAL_NED", "PARAM_VALUE"])
    vehicle = next((m.get_srcSystem() for m in msgs if m.get_type() == "HEARTBEAT"
                    and m.type != marqlink.mavlink.MAV_TYPE_GCS), None)
    if vehicle is None:
        vehicle = next((m.get_srcSystem() for m in msgs if m.get_type() == "LOCAL_POSITION_NED"), None)
    pos = [m for m in msgs if m.get_type() == "LOCAL_POSITION_NED" and m.get_srcSystem() == vehicle]
    if not pos:
        raise MarqError(f"{path}: no LOCAL_POSITION_NED from a vehicle: nothing to plot", code=2)
    wall = np.array([m._timestamp for m in pos])
    boot = np.array([m.time_boot_ms / 1000.0 for m in pos])
    p = np.array([(m.x, m.y, m.z) for m in pos])
    echoed = [m for m in msgs if m.get_type() == "POSITION_TARGET_LOCAL_NED" and m.get_srcSystem() == vehicle]
    sent = [m for m in msgs if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    goals = echoed or sent
    # Keep only changes of goal: the vehicle streams its target continuously.
    gw, g = [], []
    for m in goals:
        xyz = (m.x, m.y, m.z)
        if not g or marqlink.distance(xyz, g[-1]) > 1e-4:
            gw.append(m._timestamp)
            g.append(xyz)
    sw = [(m._timestamp, m.param_value) for m in msgs if m.get_type() == "PARAM_VALUE"
          and m.param_id == "SER_W" and m.get_srcSystem() == vehicle]
    dist = np.full(len(p), np.nan)
    if g:
        idx = np.searchsorted(np.array(gw), wall, side="right") - 1
        ga = np.array(g)
        ok = idx >= 0
        # A goal only means something while the vehicle flies to it: armed in GUIDED (its target
        # stays on the wire after a landing, say). Logs without vehicle heartbeats keep every sample.
        hb = [(m._timestamp, m.custom_mode == GUIDED and bool(m.base_mode & ARMED)) for m in msgs
              if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == vehicle]
        if hb:
            # Heartbeats come once a second: a sample between two of them counts only if both say
            # GUIDED and armed (in lockstep a whole landing fits between two heartbeats).
            ht = np.array([t for t, _ in hb])
            guided = np.array([f for _, f in hb])
            before = np.searchsorted(ht, wall, side="right") - 1
            after = np.minimum(before + 1, len(hb) - 1)
            ok &= (before < 0) | (guided[np.maximum(before, 0)] & guided[after])
        dist[ok] = np.linalg.norm(p[ok] - ga[idx[ok]], axis=1)
    return {
        "wall": wall, "boot": boot, "pos": p,
        "goal_wall": np.array(gw), "goal": np.array(g).reshape(-1, 3),
        "ser_w_wall": np.array([t for t, _ in sw]), "ser_w": np.array([w for _, w in sw]),
        "dist": dist,
    }


def plot(d: dict, out: str, enu: bool, clock: str, title: str, tolerance: float) -> None:
    import matplotlib

    matplotlib.use("Agg")  # files only: no display needed (CI, ssh)
    import matplotlib.pyplot as plt
    import numpy as np

    if clock == "vehicle" and len(d["boot"]) > 1 and np.ptp(d["boot"]) > 0:
        # Vehicle time for every series: positions carry it, the rest is interpolated by wall time.
        t0 = d["boot"][0]

        def tt(w):
            return np.interp(w, d["wall"], d["boot"]) - t0
        t, xlabel = d["boot"] - t0, "vehicle time [s]"
    else:
        w0 = d["wall"][0]

        def tt(w):
            return np.asarray(w) - w0
        t, xlabel = d["wall"] - w0, "wall time since first position [s]"

    p, g = d["pos"], d["goal"]
    if enu:
        p = p[:, [1, 0, 2]] * [1, 1, -1]
        g = g[:, [1, 0, 2]] * [1, 1, -1]
        h0, h1, hl0, hl1, up = p[:, 0], p[:, 1], "x [m]", "y [m]", p[:, 2]
        gh0, gh1, gup = g[:, 0], g[:, 1], g[:, 2]
    else:
        # Map convention: east to the right, north up.
        h0, h1, hl0, hl1, up = p[:, 1], p[:, 0], "east (y NED) [m]", "north (x NED) [m]", -p[:, 2]
        gh0, gh1, gup = g[:, 1], g[:, 0], -g[:, 2]

    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    a = ax[0, 0]
    a.plot(h0, h1, lw=1.2, label="vehicle")
    a.plot(h0[:1], h1[:1], "go", label="start")
    if len(g):
        a.plot(gh0, gh1, "rx", ms=10, mew=2, label="goals")
    a.set_xlabel(hl0)
    a.set_ylabel(hl1)
    # Equal scales on both axes, at least half a metre wide (a vertical flight is a dot otherwise).
    xs, ys = np.concatenate([h0, gh0]), np.concatenate([h1, gh1])
    half = max(0.25, 0.55 * max(np.ptp(xs), np.ptp(ys)))
    cx, cy = (xs.min() + xs.max()) / 2, (ys.min() + ys.max()) / 2
    a.set_xlim(cx - half, cx + half)
    a.set_ylim(cy - half, cy + half)
    a.set_aspect("equal", adjustable="box")
    a.set_title("trajectory (top view)")
    a.legend(loc="best", fontsize=8)
    a.grid(alpha=0.3)

    a = ax[0, 1]
    a.plot(t, up, lw=1.2, label="altitude")
    if len(g):
        gt = np.append(tt(d["goal_wall"]), t[-1])
        a.step(gt, np.append(gup, gup[-1]), where="post", color="r", ls="--", label="goal")
    a.set_xlabel(xlabel)
    a.set_ylabel("up [m]")
    a.set_title("altitude")
    a.legend(loc="best", fontsize=8)
    a.grid(alpha=0.3)

    a = ax[1, 0]
    a.plot(t, d["dist"], lw=1.2)
    a.axhline(tolerance, color="gray", ls=":", label=f"{tolerance * 100:g} cm")
    a.set_xlabel(xlabel)
    a.set_ylabel("distance to goal [m]")
    a.set_title("distance to goal")
    a.legend(loc="best", fontsize=8)
    a.grid(alpha=0.3)

    a = ax[1, 1]
    if len(d["ser_w"]):
        st = np.append(tt(d["ser_w_wall"]), t[-1])
        a.step(st, np.append(d["ser_w"], d["ser_w"][-1]), where="post", color="C2")
    else:
        a.text(0.5, 0.5, "no PARAM_VALUE SER_W in this log", ha="center", va="center",
               transform=a.transAxes)
    a.set_ylim(-0.05, 1.05)
    a.set_xlabel(xlabel)
    a.set_ylabel("SER_W")
    a.set_title("preference weight SER_W")
    a.grid(alpha=0.3)

    fig.suptitle(title)
    fig.tight_layout()
    try:
        fig.savefig(out, dpi=100)
    except OSError as e:
        raise MarqError(f"cannot write {out}: {e.strerror}") from None
    finally:
        plt.close(fig)


def main() -> int:
    ap = marqlink.parser(__doc__)
    ap.add_argument("file", help=".tlog to plot")
    ap.add_argument("-o", "--out", metavar="PNG", help="output (default: FILE with .png)")
    ap.add_argument("--enu", action="store_true", help="plot in the paper's frame (x, y, z up)")
    ap.add_argument("--time", choices=("vehicle", "wall"), default="vehicle",
                    help="time axis (default vehicle: time_boot_ms)")
    ap.add_argument("--tolerance", type=marqlink.positive_float, default=0.10, metavar="M",
                    help="arrival tolerance line on the distance plot [m] (default 0.10)")
    a = ap.parse_args()

    d = extract(a.file)
    out = a.out or os.path.splitext(a.file)[0] + ".png"
    finite = d["dist"][d["dist"] == d["dist"]]  # drop NaN
    title = f"{os.path.basename(a.file)}: {len(d['pos'])} positions, {len(d['goal'])} goals"
    if len(finite):
        title += f", last distance to a goal {finite[-1] * 100:.1f} cm"
    plot(d, out, a.enu, a.time, title, a.tolerance)
    print(f"wrote {out} ({title.split(': ', 1)[1]})", file=sys.stdout)
    return 0


if __name__ == "__main__":
    marqlink.run_main(main)
