"""Time PyBullet and gym-pybullet-drones next to marq on this machine and print the ratios.

Run through scripts/bench-peers.sh, which builds the venv and marq. Every figure is one thread:
- physics steps/s: gym-pybullet-drones' CtrlAviary (CF2X, one drone hovering at 1 m, 240 Hz, one
  physics step per env.step) with PyBullet (PYB) and with its explicit model (DYN), and bare
  p.stepSimulation() of the same world;
- one closed-loop action: PyBullet + DSLPIDControl flying 2 s (96 control steps at 48 Hz, 5 physics
  steps each) toward a point 5 cm away, as marq's executor does;
- marq: `policy bench --json` in the same run (scalar and batched physics; closed-loop actions, 2 s,
  one thread and, batched, all threads).
"""

import argparse
import contextlib
import datetime
from importlib import metadata
import json
import os
import platform
import subprocess
import sys
import time


@contextlib.contextmanager
def stdout_to_stderr():
    """PyBullet's C code prints banners on stdout; keep stdout for the report."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def rate(step, seconds, chunk):
    """Calls of `step` per second, in chunks of `chunk`, for at least `seconds`."""
    step()  # warm-up
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(chunk):
            step()
        n += chunk
    return n / (time.perf_counter() - t0)


def physics_rates(seconds):
    import numpy as np
    import pybullet as p
    from gym_pybullet_drones.envs.CtrlAviary import CtrlAviary
    from gym_pybullet_drones.utils.enums import DroneModel, Physics

    out = {}
    for name, physics in [("pyb", Physics.PYB), ("dyn", Physics.DYN)]:
        env = CtrlAviary(drone_model=DroneModel.CF2X, num_drones=1,
                         initial_xyzs=np.array([[0.0, 0.0, 1.0]]), physics=physics,
                         pyb_freq=240, ctrl_freq=240, gui=False)
        env.reset(seed=0)
        hover = np.full((1, 4), env.HOVER_RPM)
        out[f"{name}_env_steps_per_s"] = rate(lambda: env.step(hover), seconds, 240)
        if physics == Physics.PYB:
            client = env.CLIENT
            out["pyb_step_simulation_per_s"] = rate(
                lambda: p.stepSimulation(physicsClientId=client), seconds, 1000)
        env.close()
    return out


def action_rate(seconds):
    import numpy as np
    from gym_pybullet_drones.control.DSLPIDControl import DSLPIDControl
    from gym_pybullet_drones.envs.CtrlAviary import CtrlAviary
    from gym_pybullet_drones.utils.enums import DroneModel, Physics

    env = CtrlAviary(drone_model=DroneModel.CF2X, num_drones=1,
                     initial_xyzs=np.array([[0.0, 0.0, 1.0]]), physics=Physics.PYB,
                     pyb_freq=240, ctrl_freq=48, gui=False)
    obs, _ = env.reset(seed=0)
    ctrl = DSLPIDControl(drone_model=DroneModel.CF2X)
    state = {"obs": obs, "k": 0}

    def one_action():
        k = state["k"]
        state["k"] += 1
        obs = state["obs"]
        delta = 0.05 * np.array([np.sin(k * 0.7), np.cos(k * 0.3), np.sin(k * 1.1)])
        target = obs[0][0:3] + delta
        vel = 0.25 * np.sign(delta)
        for _ in range(96):
            rpm, _, _ = ctrl.computeControlFromState(control_timestep=env.CTRL_TIMESTEP,
                                                     state=obs[0], target_pos=target,
                                                     target_vel=vel)
            obs, _, _, _, _ = env.step(rpm.reshape(1, 4))
        state["obs"] = obs

    r = rate(one_action, seconds, 1)
    env.close()
    return {"pyb_dsl_pid_actions_per_s": r, "pyb_dsl_pid_action_ms": 1e3 / r}


def machine():
    model = "?"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"cpu": model, "cores": os.cpu_count(), "python": platform.python_version(),
            "os": platform.platform()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--marq", required=True, help="path to marq's `policy` binary")
    ap.add_argument("--gpd-commit", default="?", help="the gym-pybullet-drones commit (for the record)")
    ap.add_argument("--seconds", type=float, default=5.0, help="seconds per peer figure")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    ap.add_argument("--readme", metavar="FILE",
                    help="also write the table into FILE between its peer-benchmark markers (README.md)")
    a = ap.parse_args()
    if a.seconds <= 0:
        ap.error(f"--seconds {a.seconds}: give a positive duration, e.g. 5")
    if a.readme:
        try:
            with open(a.readme) as f:
                splice(f.read(), "")
        except (OSError, ValueError) as e:
            ap.error(f"--readme {a.readme}: {e}")

    load_before = os.getloadavg()
    with stdout_to_stderr():
        import numpy
        peers = physics_rates(a.seconds)
        peers.update(action_rate(a.seconds))
    try:
        marq = json.loads(subprocess.run([a.marq, "bench", "--json", "--train", "0", "--train-lstm", "0"], check=True,
                                         capture_output=True, text=True).stdout)
    except (OSError, subprocess.CalledProcessError, ValueError) as e:
        sys.exit(f"bench-peers.py: error: `{a.marq} bench --json` failed ({e}); build it with "
                 "cargo build --release -p policy")
    load_after = os.getloadavg()

    ratios = {
        "physics_scalar_vs_pyb": marq["physics_steps_per_s"] / peers["pyb_env_steps_per_s"],
        "physics_scalar_vs_dyn": marq["physics_steps_per_s"] / peers["dyn_env_steps_per_s"],
        "physics_scalar_vs_bare_pybullet": marq["physics_steps_per_s"] / peers["pyb_step_simulation_per_s"],
        "physics_batched_vs_pyb": marq["batch_physics_steps_per_s"] / peers["pyb_env_steps_per_s"],
        "physics_batched_vs_dyn": marq["batch_physics_steps_per_s"] / peers["dyn_env_steps_per_s"],
        "action_scalar_vs_pyb_dsl_pid": marq["actions_per_s_full"] / peers["pyb_dsl_pid_actions_per_s"],
        "action_batched_1_thread_vs_pyb_dsl_pid":
            marq["batch_actions_per_s_1_thread"] / peers["pyb_dsl_pid_actions_per_s"],
    }
    report = {
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": machine(),
        "load_average_before_after": [round(load_before[0], 2), round(load_after[0], 2)],
        "versions": {"pybullet": metadata.version("pybullet"), "numpy": numpy.__version__,
                     "gym_pybullet_drones": a.gpd_commit},
        "peers": peers,
        "marq": marq,
        "ratios": ratios,
    }
    if a.json:
        print(json.dumps(report, indent=2))
        return
    text = "\n".join(table(report, load_before, load_after))
    print(text)
    if a.readme:
        with open(a.readme) as f:
            old = f.read()
        with open(a.readme, "w") as f:
            f.write(splice(old, text))
        print(f"wrote the table into {a.readme}", file=sys.stderr)


def table(report, load_before, load_after):
    """The report as markdown lines: a header line, the table, the per-action times."""
    m, marq, peers = report["machine"], report["marq"], report["peers"]
    out = [f"peer benchmark, {report['date']}, {m['cpu']} ({m['cores']} cores), one thread per "
           f"figure unless stated; load average {load_before[0]:.2f} before, {load_after[0]:.2f} after",
           "",
           "| what | marq | peer | marq / peer |",
           "|---|---|---|---|"]
    rows = [
        ("physics steps/s: marq scalar vs gym-pybullet-drones PYB (env.step)",
         marq["physics_steps_per_s"], peers["pyb_env_steps_per_s"]),
        ("physics steps/s: marq scalar vs gym-pybullet-drones DYN (env.step)",
         marq["physics_steps_per_s"], peers["dyn_env_steps_per_s"]),
        ("physics steps/s: marq scalar vs bare p.stepSimulation()",
         marq["physics_steps_per_s"], peers["pyb_step_simulation_per_s"]),
        ("physics steps/s: marq batched (256 drones) vs DYN",
         marq["batch_physics_steps_per_s"], peers["dyn_env_steps_per_s"]),
        ("closed-loop actions/s (2 s): marq scalar vs PyBullet + DSL PID",
         marq["actions_per_s_full"], peers["pyb_dsl_pid_actions_per_s"]),
        ("closed-loop actions/s (2 s): marq batched, 1 thread, vs PyBullet + DSL PID",
         marq["batch_actions_per_s_1_thread"], peers["pyb_dsl_pid_actions_per_s"]),
        (f"closed-loop actions/s (2 s): marq batched, {marq['threads']} threads, vs PyBullet + DSL PID (1 thread)",
         marq["batch_actions_per_s"], peers["pyb_dsl_pid_actions_per_s"]),
    ]
    for what, mine, theirs in rows:
        out.append(f"| {what} | {mine:,.0f} | {theirs:,.1f} | {mine / theirs:,.0f}× |")
    out.append("")
    out.append(f"one PyBullet + DSL PID action: {peers['pyb_dsl_pid_action_ms']:.1f} ms; "
               f"one marq action: {1e6 / marq['actions_per_s_full']:.0f} µs scalar, "
               f"{1e6 / marq['batch_actions_per_s_1_thread']:.1f} µs batched")
    return out


START, END = "<!-- peer-benchmark:start -->", "<!-- peer-benchmark:end -->"


def splice(text, block):
    """`text` with what lies between the peer-benchmark markers replaced by `block`."""
    i, j = text.find(START), text.find(END)
    if i < 0 or j < i:
        raise ValueError(f"no {START} … {END} block to write the table into")
    return text[:i + len(START)] + "\n" + block + "\n" + text[j:]


if __name__ == "__main__":
    main()
