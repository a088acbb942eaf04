"""Sweeps end to end: a sweep file run on this machine by the `policy` binary (two jobs at once) and
by the Python package, on a local Ray head as Ray Tune trials, and as the generated Slurm array
script run as an array task would run it; the model directories are read by `policy eval` and
`policy report` as they are, and every runner trains the same weights for the same trial.

Costs about 40 s: Ray's start (~10 s) and `policy report` (~8 s) are most of it."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from conftest import RELEASE, ROOT, one_line_error, wait_until

POLICY = str(RELEASE / "policy")
SWEEP = """
out = "runs"
jobs = 2
[base]
steps = 1024
envs = 2
[base.ppo]
n_steps = 256
[grid]
agent = ["baseline", "dist-err"]
[slurm]
time = "00:10:00"
cpus_per_task = 1
"""


def run(argv, timeout=180, **kw):
    r = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, cwd=ROOT, **kw)
    return r


def sweep_file(tmp: Path, name: str = "s.toml") -> Path:
    f = tmp / name
    f.write_text(SWEEP)
    return f


def weights(out: Path) -> dict[str, bytes]:
    return {a: (out / a / "model.safetensors").read_bytes() for a in ("baseline", "dist-err")}


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The sweep trained by the binary on this machine: its directory."""
    tmp = tmp_path_factory.mktemp("local")
    f = sweep_file(tmp)
    r = run([POLICY, "sweep", str(f)])
    assert r.returncode == 0, r.stderr
    assert "trained" in r.stdout
    return tmp / "runs"


def test_the_binary_runs_a_sweep_here_and_eval_and_report_read_it(local, tmp_path):
    outcomes = json.loads((local / "sweep.json").read_text())
    assert [o["status"] for o in outcomes] == ["trained", "trained"]
    card = json.loads((local / "dist-err" / "card.json").read_text())
    assert card["steps"] == 1024 and card["training"]["envs"] == 2
    r = run([POLICY, "eval", "--models", str(local), "--out", str(tmp_path / "docs"), "--json"])
    assert r.returncode == 0, r.stderr
    assert {a["agent"] for a in json.loads(r.stdout)} == {"baseline", "dist-err"}
    r = run([POLICY, "report", "--models", str(local), "--out", str(tmp_path / "docs")])
    assert r.returncode == 0, r.stderr
    assert "dist-err" in (tmp_path / "docs" / "results.md").read_text()
    # Run again: finished trials are skipped.
    r = run([POLICY, "sweep", str(local.parent / "s.toml"), "--json"])
    assert [o["status"] for o in json.loads(r.stdout)] == ["skipped", "skipped"]


def test_the_python_package_runs_the_same_sweep_to_the_same_weights(local, tmp_path):
    f = sweep_file(tmp_path)
    r = run([sys.executable, "-m", "marq.sweep", str(f), "--jobs", "2", "--json"])
    assert r.returncode == 0, r.stderr
    assert [o["status"] for o in json.loads(r.stdout)] == ["trained", "trained"]
    assert weights(tmp_path / "runs") == weights(local)


def test_a_bad_sweep_file_fails_before_training_with_one_line(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('[base]\nagent = "dist"\n[grid]\n"ppo.learnin_rate" = [1e-4]\n')
    r = run([POLICY, "sweep", str(f)])
    assert r.returncode == 2
    assert "unknown setting `ppo.learnin_rate`" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "sweep").exists()
    r = run([sys.executable, "-m", "marq.sweep", str(f)])
    assert r.returncode == 2 and "ppo.learnin_rate" in r.stderr and "Traceback" not in r.stderr


def test_the_slurm_array_script_runs_a_trial_as_an_array_task_would(local, tmp_path):
    f = sweep_file(tmp_path)
    script = tmp_path / "sweep.sbatch"
    r = run([POLICY, "sweep", str(f), "--slurm", str(script)])
    assert r.returncode == 0, r.stderr
    text = script.read_text()
    for line in ["#SBATCH --array=0-1", "#SBATCH --cpus-per-task=1", "#SBATCH --time=00:10:00",
                 f"#SBATCH --output={tmp_path}/runs/logs/slurm-%A_%a.out"]:
        assert line in text.splitlines(), text
    assert run(["bash", "-n", str(script)]).returncode == 0
    # Outside Slurm it says how to run it.
    r = run(["bash", str(script)], env={k: v for k, v in os.environ.items() if not k.startswith("SLURM")})
    assert r.returncode != 0 and "run me with sbatch" in r.stderr
    env = dict(os.environ, SLURM_ARRAY_TASK_ID="1", SLURM_CPUS_PER_TASK="1")
    r = run(["bash", str(script)], env=env)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "runs" / "dist-err" / "model.safetensors").read_bytes() == weights(local)["dist-err"]
    assert not (tmp_path / "runs" / "baseline").exists(), "task 1 trains trial 1 only"


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_two_trial_sweep_on_a_local_ray_head(local, tmp_path, procs):
    import ray as _  # noqa: F401  (pinned in requirements-marq.txt: missing is a failure, not a skip)
    ray = shutil.which("ray", path=str(Path(sys.executable).parent))
    assert ray, "the ray CLI is installed with the ray package"
    # Everything on loopback (Ray otherwise advertises the machine's own address), and Ray's
    # per-user state (~/.ray, where a local Ray leaves its auth token) this test's own.
    env = dict(os.environ, RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER="0", RAY_USAGE_STATS_ENABLED="0",
               HOME=str(tmp_path / "home"))
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths must fit 107 bytes
    try:
        port = free_tcp_port()
        head = procs.start("ray-head", [ray, "start", "--head", "--block", "--node-ip-address=127.0.0.1",
                                        f"--port={port}", "--num-cpus=2", "--include-dashboard=false",
                                        "--disable-usage-stats", f"--temp-dir={temp}"], env=env)
        wait_until(lambda: "Ray runtime started" in procs.log("ray-head") or head.poll() is not None,
                   60, "the Ray head to start")
        assert head.poll() is None, procs.logs()
        f = sweep_file(tmp_path)
        r = run([sys.executable, "-m", "marq.sweep", str(f), "--ray", f"127.0.0.1:{port}", "--json"],
                timeout=300, env=env)
        assert r.returncode == 0, r.stderr[-3000:]
        assert [o["status"] for o in json.loads(r.stdout.strip().splitlines()[-1])] == ["trained", "trained"]
        assert weights(tmp_path / "runs") == weights(local)
        # Tune kept its own record of both trials, with the SB3-named metrics they reported.
        results = list((tmp_path / "runs" / "ray").rglob("result.json"))
        assert len(results) == 2
        for result in results:
            rows = [json.loads(line) for line in result.read_text().splitlines()]
            assert any("rollout/ep_rew_mean" in row for row in rows) and rows[-1].get("done")
            # Every row of the trial's progress.csv reached Tune, the last ones included.
            trial = rows[0]["config"]["trial"]
            agent = ["baseline", "dist-err"][trial]
            logged = (tmp_path / "runs" / agent / "progress.csv").read_text().splitlines()[1:]
            reported = [row for row in rows if "time/iterations" in row]
            assert [r["time/total_timesteps"] for r in reported] == [float(x.split(",")[1]) for x in logged]
        r = run([POLICY, "eval", "--models", str(tmp_path / "runs"), "--out", str(tmp_path / "docs"), "--json"])
        assert r.returncode == 0, r.stderr
    finally:
        procs.stop_all()
        shutil.rmtree(temp, ignore_errors=True)


def test_ray_with_no_cluster_says_how_to_get_one_and_no_address_starts_a_local_one(tmp_path):
    import ray as _  # noqa: F401
    f = sweep_file(tmp_path)
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    # Ray's per-user state (~/.ray: the local Ray's auth token) kept out of the user's home.
    env.update(RAY_USAGE_STATS_ENABLED="0", HOME=str(tmp_path / "home"))
    r = run([sys.executable, "-m", "marq.sweep", str(f), "--ray", "auto"], env=env)
    assert r.returncode == 2, r.stderr[-2000:]
    assert "Traceback" not in r.stderr and "--address" not in r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith("error: no Ray cluster on this node: start one with `ray start --head`"), line
    assert not (tmp_path / "runs" / "baseline").exists()
    # --ray alone: the cluster this node is in, here none, so a local Ray for the sweep.
    f.write_text(SWEEP.replace('agent = ["baseline", "dist-err"]', 'agent = ["dist"]'))
    r = run([sys.executable, "-m", "marq.sweep", str(f), "--ray", "--json"], timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert [o["status"] for o in json.loads(r.stdout.strip().splitlines()[-1])] == ["trained"]
